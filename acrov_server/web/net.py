"""The listening socket (bound by us, so that accepted connections inherit a bounded send buffer) and uvicorn's settings.

Linux autotunes a socket's send buffer up to megabytes: for a stalled telemetry client that is
many seconds of stale frames queued in the kernel. Bounding it makes a stalled client show as
frames dropped (and counted) by its own queue after a fraction of a second instead.
"""

from __future__ import annotations

import socket
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import uvicorn

    from acrov_server.settings import Settings

__all__ = ["bind_socket", "uvicorn_config"]


def bind_socket(host: str, port: int, *, sndbuf_bytes: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # IPPROTO_TCP explicitly: asyncio sets TCP_NODELAY on accepted sockets only when the listening
    # socket says it is TCP; without it each small answer on a kept-alive connection waits ~40 ms
    # for Nagle's algorithm and the peer's delayed ACK.
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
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


def uvicorn_config(app: Any, settings: "Settings") -> "uvicorn.Config":
    """uvicorn's settings for the operator server: h11 with header deadlines, shallow WebSocket buffers,
    connections bounded per source address.

    No ``limit_concurrency``: that is one pool for every client, which one script could fill
    (every request a 503, E-STOP included). The bounds are per source and per pool instead
    (:mod:`acrov_server.admission`), kept by the protocols and the app's middleware.
    """
    import uvicorn

    from .protocol import guarded_protocol, shallow_ws_protocol

    admission = getattr(getattr(getattr(app, "state", None), "runtime", None), "admission", None)
    header_timeout_s = min(settings.header_timeout_s, settings.request_timeout_s)
    protocol = guarded_protocol(idle_timeout_s=settings.idle_timeout_s, header_timeout_s=header_timeout_s,
                                admission=admission)
    return uvicorn.Config(app, host=settings.host, port=settings.port, log_level="warning",
                          ws=shallow_ws_protocol(admission=admission), http=protocol, lifespan="on",
                          limit_concurrency=None, timeout_keep_alive=5, ws_max_size=64 * 1024)
