"""The listening socket, bound by us so that accepted connections inherit a bounded send buffer.

Linux autotunes a socket's send buffer up to megabytes: for a stalled telemetry client that is
many seconds of stale frames queued in the kernel. Bounding it makes a stalled client show as
frames dropped (and counted) by its own queue after a fraction of a second instead.
"""

from __future__ import annotations

import socket

__all__ = ["bind_socket"]


def bind_socket(host: str, port: int, *, sndbuf_bytes: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    if sndbuf_bytes:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, sndbuf_bytes)  # inherited by accepted sockets
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    sock.set_inheritable(True)
    return sock
