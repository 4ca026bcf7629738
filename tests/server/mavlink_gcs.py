"""A ground station written with pymavlink, for the MAVLink tests (the endpoint's peer)."""

from __future__ import annotations

import time
from typing import Any, Callable

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from acrov_server.mavlink import signing_key

__all__ = ["Gcs", "mavlink2"]


class Gcs:
    """A pymavlink connection to the server's endpoint (``udpout:`` to its ``udpin:``, or ``tcp:``)."""

    def __init__(self, url: str, *, system_id: int = 255, component_id: int = 190) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=system_id, source_component=component_id,
                                               dialect="ardupilotmega")

    @property
    def mav(self) -> Any:
        # Not cached: mavutil replaces its MAVLink object when it sees the peer's protocol version.
        return self.conn.mav

    def sign(self, token: str) -> "Gcs":
        """Sign everything from now on with the key of ``token`` (unsigned messages from the vehicle still read)."""
        self.conn.setup_signing(signing_key(token), sign_outgoing=True, allow_unsigned_callback=lambda *_: True)
        return self

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, kind: str | list[str], where: Callable[[Any], bool] = lambda m: True,
             timeout_s: float = 5.0) -> Any:
        """The first message of ``kind`` satisfying ``where`` (None after ``timeout_s``: the guard of a hung test)."""
        deadline = time.monotonic() + timeout_s
        kinds = [kind] if isinstance(kind, str) else kind
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(type=kinds, blocking=True, timeout=0.1)
            if msg is not None and where(msg):
                return msg
        return None

    def collect(self, seconds: float) -> list[Any]:
        """Every message received for ``seconds``."""
        out = []
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is not None and msg.get_type() != "BAD_DATA":
                out.append(msg)
        return out

    def drain(self) -> None:
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def command(self, command: int, *params: float, timeout_s: float = 5.0) -> Any:
        """COMMAND_LONG to system 1 and its COMMAND_ACK (None if none came)."""
        self.drain()
        values = [*params, *[0.0] * (7 - len(params))]
        self.mav.command_long_send(1, 1, command, 0, *values)
        return self.recv("COMMAND_ACK", lambda m: m.command == command, timeout_s)

    def set_mode(self, custom_mode: int) -> Any:
        return self.command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)

    def text(self, contains: str, timeout_s: float = 5.0) -> Any:
        return self.recv("STATUSTEXT", lambda m: contains in m.text, timeout_s)

    def close(self) -> None:
        self.conn.close()
