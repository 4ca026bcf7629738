"""uvicorn's HTTP/1.1 protocol with deadlines for a request's headers (slow clients are closed).

uvicorn closes a connection that stays idle after a response (``timeout_keep_alive``), but not
one that never completes its request: a client that opens a socket and sends nothing, or
sends its headers a byte every few seconds, holds it forever. Here, until a request's headers
are complete, a connection that sends nothing for ``idle_timeout_s``, or whose headers take
over ``request_timeout_s`` from their first byte, is closed. (The body has the same two
deadlines in :class:`acrov_server.web.access.AccessMiddleware`.)
"""

from __future__ import annotations

import asyncio
import time

import socket

from uvicorn.protocols.http.h11_impl import H11Protocol
from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol

__all__ = ["guarded_protocol", "GuardedH11Protocol", "ShallowWebSocketProtocol", "WS_BUFFER_BYTES"]

#: What a WebSocket may have waiting in our process, and the kernel's send buffer (Linux doubles
#: it) [bytes]: with ~1.3 kB frames about 18 in all, under a second at 20 Hz, so that a client
#: that stalls receives at most that many old frames when it reads again (the others are
#: skipped, and counted, by its queue).
WS_BUFFER_BYTES = 8 * 1024


class GuardedH11Protocol(H11Protocol):
    idle_timeout_s = 10.0
    request_timeout_s = 30.0
    closed_slow = 0  # connections closed for it, in this process

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._first_byte: float | None = None
        self._guard: asyncio.TimerHandle | None = None
        self._arm(self.idle_timeout_s)

    def data_received(self, data: bytes) -> None:
        if self._first_byte is None and self._awaiting_headers():
            self._first_byte = time.monotonic()
        super().data_received(data)
        if self.transport.get_protocol() is not self or not self._awaiting_headers():
            self._disarm()  # headers complete (or upgraded to a WebSocket): the request's own deadlines rule
            self._first_byte = None
            return
        if self._first_byte is not None:
            remaining = self.request_timeout_s - (time.monotonic() - self._first_byte)
            self._arm(max(0.0, min(self.idle_timeout_s, remaining)))

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        super().connection_lost(exc)

    def _awaiting_headers(self) -> bool:
        return self.cycle is None or self.cycle.response_complete

    def _arm(self, delay_s: float) -> None:
        self._disarm()
        self._guard = self.loop.call_later(delay_s, self._expire)

    def _disarm(self) -> None:
        if self._guard is not None:
            self._guard.cancel()
            self._guard = None

    def _expire(self) -> None:
        self._guard = None
        if self._awaiting_headers() and not self.transport.is_closing():
            GuardedH11Protocol.closed_slow += 1
            self.transport.close()


class ShallowWebSocketProtocol(WebSocketsSansIOProtocol):
    """uvicorn's WebSocket protocol with shallow send buffers (see :data:`WS_BUFFER_BYTES`).

    By default a stalled client's frames would pile up in 64 kB of transport buffer plus the
    kernel's send buffer: seconds of frames that reach it stale when it reads again.
    """

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        super().connection_made(transport)
        if isinstance(transport, asyncio.WriteTransport):
            transport.set_write_buffer_limits(high=WS_BUFFER_BYTES)
        sock = transport.get_extra_info("socket")
        if sock is not None:
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, WS_BUFFER_BYTES)
            except OSError:
                pass


def guarded_protocol(*, idle_timeout_s: float, request_timeout_s: float) -> type[GuardedH11Protocol]:
    """The protocol class for ``uvicorn.Config(http=...)`` with these deadlines."""
    return type("GuardedH11", (GuardedH11Protocol,),
                {"idle_timeout_s": idle_timeout_s, "request_timeout_s": request_timeout_s})
