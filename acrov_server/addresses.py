"""Addresses: which hosts are this machine, and MAVLink endpoints in pymavlink's syntax (``udpout:``, ``udpin:``, ``tcpin:``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, cast

__all__ = ["LOOPBACK_NAMES", "is_loopback", "EndpointUrl", "parse_endpoint", "KINDS"]

#: Host names that are always this machine (``Host`` header and WebSocket ``Origin`` checks).
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1", "[::1]"})


def is_loopback(host: str) -> bool:
    """Whether a bind address or host name is this machine only (127.0.0.0/8, ::1, localhost)."""
    host = host.strip("[]").lower()
    return host in LOOPBACK_NAMES or host.startswith("127.") or host == "localhost.localdomain"


Kind = Literal["udpout", "udpin", "tcpin"]
#: The connection kinds the server opens, with what each does.
KINDS: dict[str, str] = {
    "udpout": "send to a ground station listening at HOST:PORT (QGroundControl listens on UDP 14550)",
    "udpin": "listen for ground stations on UDP HOST:PORT",
    "tcpin": "listen for ground stations on TCP HOST:PORT",
}


@dataclass(frozen=True, slots=True)
class EndpointUrl:
    """One ``--mavlink`` URL: its kind, host and port (0: any free port, for the listening kinds)."""

    kind: Kind
    host: str
    port: int

    @property
    def listening(self) -> bool:
        return self.kind != "udpout"

    @property
    def loopback(self) -> bool:
        """Only this machine can reach it (a listening endpoint) or receives it (udpout)."""
        return is_loopback(self.host)

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.kind}:{host}:{self.port}"


def parse_endpoint(url: str) -> EndpointUrl:
    """Parse ``KIND:HOST:PORT``; raises ValueError saying what is wrong and what is allowed."""
    allowed = "udpout:HOST:PORT, udpin:HOST:PORT or tcpin:HOST:PORT"
    kind, sep, rest = url.strip().partition(":")
    if not sep or kind not in KINDS:
        raise ValueError(f"{url!r} is not {allowed} (pymavlink's connection syntax)")
    host, sep, port_text = rest.rpartition(":")
    host = host.strip("[]")
    if not sep or not host:
        raise ValueError(f"{url!r}: give a host and a port, e.g. {kind}:127.0.0.1:14550")
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ValueError(f"{url!r}: the port must be a whole number in [0, 65535] (got {port_text!r})")
    port = int(port_text)
    if kind == "udpout" and port == 0:
        raise ValueError(f"{url!r}: udpout needs the ground station's port (0 is for the listening kinds)")
    if kind == "udpout" and host in ("0.0.0.0", "::"):
        raise ValueError(f"{url!r}: udpout needs the ground station's address, not a wildcard")
    return EndpointUrl(cast(Kind, kind), host, port)
