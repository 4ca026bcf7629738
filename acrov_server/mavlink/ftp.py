"""MAVLink FTP, which this vehicle does not serve: every request is answered with a NAK at once.

Ground stations try FTP first for what ArduPilot serves as files (MAVProxy fetches the
parameters as ``@PARAM/param.pck``; QGroundControl and MAVSDK the component metadata) and
fall back when the vehicle refuses; a request left unanswered costs them their timeout
(MAVProxy: "FTP: request timed out" after some 4 s, then the parameter protocol). The NAK
is the reply a MAVLink FTP server sends to an operation it does not implement:
``ERR_UnknownCommand``, with the request's sequence number + 1, its session and its opcode
(https://mavlink.io/en/services/ftp.html). A NAK reads or changes nothing, so it goes to
every peer that may read, signed or not.
"""

from __future__ import annotations

import struct
from typing import Any

__all__ = ["OP_NAK", "ERR_UNKNOWN_COMMAND", "PAYLOAD_LEN", "nak_payload", "parse_request"]

OP_NAK = 129
ERR_UNKNOWN_COMMAND = 7
PAYLOAD_LEN = 251  # FILE_TRANSFER_PROTOCOL.payload
_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset


def parse_request(payload: Any) -> tuple[int, int, int]:
    """(seq, session, opcode) of a request's payload (short payloads are read as zero-padded)."""
    data = bytes(payload)[: _HEADER.size].ljust(_HEADER.size, b"\0")
    seq, session, opcode, *_ = _HEADER.unpack(data)
    return seq, session, opcode


def nak_payload(payload: Any) -> list[int]:
    """The payload of the NAK answering the request ``payload``: ERR_UnknownCommand for its opcode."""
    seq, session, opcode = parse_request(payload)
    header = _HEADER.pack((seq + 1) & 0xFFFF, session, OP_NAK, 1, opcode, 0, 0, 0)
    return list((header + bytes([ERR_UNKNOWN_COMMAND])).ljust(PAYLOAD_LEN, b"\0"))
