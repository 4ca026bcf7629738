"""MAVLink 2 signing: the key (SHA-256 of the pilot token) and a parser that checks signatures safely.

The key is what MAVProxy's ``signing key PASSPHRASE`` derives from its passphrase
(``MAVProxy/modules/mavproxy_signing.py``: ``hashlib.sha256(passphrase.encode('ascii'))``), so
a pilot types the pilot token there. The vehicle never learns a key over the link
(SETUP_SIGNING is refused: it carries the key in clear).

pymavlink's own check records a message's timestamp for its stream *before* it compares the
signature, so a single forged packet with a far-future timestamp would make every genuine
packet of that stream look replayed. :class:`SigningParser` compares the signature first.
Its streams' timestamps are shared by every peer of the server (:class:`SignedStreams`), so a
signed packet replayed from another address is refused too.
"""

from __future__ import annotations

import hashlib
import hmac
import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

__all__ = ["signing_key", "signing_timestamp", "SigningParser", "SignedStreams", "SIGNING_EPOCH", "bad_signature",
           "FUTURE_SLACK"]

#: MAVLink's signing clock: 10 µs units since 2015-01-01 00:00 UTC.
SIGNING_EPOCH = 1420070400
_NEW_STREAM_SLACK = 6000 * 1000  # a new stream may be at most a minute behind the clock (MAVLink's rule)
#: A timestamp more than this ahead of the stream's last accepted one (or of this station's clock,
#: if later) is refused, and moves nothing: MAVLink's signing spec lets a system refuse a packet
#: from more than a minute in the future. Without it, one genuine-key packet 10^7 s ahead (a
#: ground station with a wrong clock, a replay tool) made every later packet of that station a replay.
FUTURE_SLACK = 6000 * 1000  # [10 us] = 60 s


def signing_key(token: str) -> bytes:
    """The 32-byte secret key: SHA-256 of the pilot token (UTF-8; the same bytes as ASCII for a generated token)."""
    return hashlib.sha256(token.encode("utf-8")).digest()


def signing_timestamp(now_unix: float | None = None) -> int:
    """The signing clock now [10 µs since 2015-01-01]."""
    now = time.time() if now_unix is None else now_unix
    return int(max(0.0, now - SIGNING_EPOCH) * 100_000)


class SignedStreams:
    """The last timestamp of each signed stream (link id, system, component), shared by every peer."""

    def __init__(self) -> None:
        self.timestamps: dict[tuple[int, int, int], int] = {}


class SigningParser(mavlink2.MAVLink):  # type: ignore[misc]  # pymavlink ships no types
    """A MAVLink 2 parser and packer for one peer: checks signatures with ``key``, signs once told to.

    Unsigned messages are accepted by the parser (``msg._signed`` is False): the endpoint
    decides what an unsigned message may do (reads only). A message that carries a signature
    that does not verify is accepted as unsigned too; :func:`bad_signature` tells it apart.
    """

    def __init__(self, *, key: bytes, streams: SignedStreams, system_id: int, component_id: int) -> None:
        super().__init__(None, srcSystem=system_id, srcComponent=component_id)
        self.robust_parsing = True  # garbage becomes MAVLink_bad_data, never an exception
        self.signing.secret_key = key
        self.signing.allow_unsigned_callback = lambda _mav, _msg_id: True
        self.signing.timestamp = signing_timestamp()
        self.signing.link_id = 0
        self.signing.stream_timestamps = streams.timestamps

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        signing = self.signing
        link_id = msgbuf[-13]
        tlow, thigh = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = tlow + (thigh << 32)
        digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            return False
        stream = (link_id, srcSystem, srcComponent)
        last = signing.stream_timestamps.get(stream)
        if last is not None and timestamp <= last:
            return False  # replayed (or out of order)
        if timestamp > max(last or 0, signing.timestamp, signing_timestamp()) + FUTURE_SLACK:
            return False  # over a minute ahead: refused, and neither the stream's window nor our clock moves
        if last is None and timestamp + _NEW_STREAM_SLACK < signing.timestamp:
            return False  # a new stream from more than a minute ago: a recording replayed
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True

    def pack(self, msg: Any) -> bytes:
        """``msg`` as bytes from this vehicle (signed once :meth:`sign_from_now` was called)."""
        if self.signing.sign_outgoing:  # the signing clock follows the wall clock (a reconnecting ground
            # station sees a new stream, refused if it is more than a minute behind its clock)
            self.signing.timestamp = max(self.signing.timestamp, signing_timestamp())
        buf: bytes = msg.pack(self)
        self.seq: int = (int(self.seq) + 1) % 256
        return buf

    def sign_from_now(self) -> None:
        """Sign every message packed for this peer from now on (it has shown it holds the key)."""
        self.signing.sign_outgoing = True


def bad_signature(msg: Any) -> bool:
    """``msg`` carried a signature that did not verify (wrong key, or replayed)."""
    header = getattr(msg, "_header", None)
    return header is not None and bool(header.incompat_flags & mavlink2.MAVLINK_IFLAG_SIGNED) \
        and not getattr(msg, "_signed", False)
