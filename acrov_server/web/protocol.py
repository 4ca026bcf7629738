"""uvicorn's HTTP/1.1 protocol with deadlines for a request's headers and a bound on connections per source.

uvicorn closes a connection that stays idle after a response (``timeout_keep_alive``), but not
one that never completes its request: a client that opens a socket and sends nothing, or
sends its headers a byte every few seconds, holds it forever. Here, until a request's headers
are complete, a connection that sends nothing for ``idle_timeout_s``, or whose headers are not
complete ``header_timeout_s`` after the connection opened (or its previous answer ended), is
closed. (The body has its own deadlines in :class:`acrov_server.web.access.GuardedRoute`.)

Each connection takes a slot of its source address in :class:`acrov_server.web.admission.Admission`
when it opens (one over the bound is closed before a byte is read) and gives it back when it
closes, as an HTTP connection or, after an upgrade, as a WebSocket.
"""

from __future__ import annotations

import asyncio
import socket
import time

from uvicorn.protocols.http.h11_impl import H11Protocol
from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol

from .admission import Admission, source_of

__all__ = ["guarded_protocol", "shallow_ws_protocol", "GuardedH11Protocol", "ShallowWebSocketProtocol",
           "WS_BUFFER_BYTES"]

#: What a WebSocket may have waiting in our process, and the kernel's send buffer (Linux doubles
#: it) [bytes]: with ~1.3 kB frames about 18 in all, under a second at 20 Hz, so that a client
#: that stalls receives at most that many old frames when it reads again (the others are
#: skipped, and counted, by its queue).
WS_BUFFER_BYTES = 8 * 1024


class GuardedH11Protocol(H11Protocol):
    idle_timeout_s = 10.0
    header_timeout_s = 5.0
    admission: Admission | None = None
    closed_slow = 0  # connections closed for it, in this process

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._guard: asyncio.TimerHandle | None = None
        self._source = source_of(transport.get_extra_info("peername"))
        self._admitted = self.admission is None or self.admission.open_connection(self._source)
        if not self._admitted:
            transport.abort()  # over its source's share: closed before a byte is read
            return
        self._headers_due = time.monotonic() + self.header_timeout_s
        self._arm(min(self.idle_timeout_s, self.header_timeout_s))

    def data_received(self, data: bytes) -> None:
        if not self._admitted:
            return
        super().data_received(data)
        if self.transport.get_protocol() is not self or not self._awaiting_headers():
            self._disarm()  # headers complete (or upgraded to a WebSocket): the request's own deadlines rule
            return
        remaining = self._headers_due - time.monotonic()
        self._arm(max(0.0, min(self.idle_timeout_s, remaining)))

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if not self.transport.is_closing():  # a kept-alive connection: the next headers are due in time too
            self._headers_due = time.monotonic() + self.header_timeout_s
            self._arm(min(self.idle_timeout_s, self.header_timeout_s))

    def handle_websocket_upgrade(self, event: object) -> None:
        self._disarm()
        self._admitted = False  # the connection's slot goes with the transport to the WebSocket protocol
        super().handle_websocket_upgrade(event)  # type: ignore[arg-type]

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        if self._admitted and self.admission is not None:
            self.admission.close_connection(self._source)
            self._admitted = False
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
            if self.admission is not None:
                self.admission.note_slow_headers()
            self.transport.close()


class ShallowWebSocketProtocol(WebSocketsSansIOProtocol):
    """uvicorn's WebSocket protocol with shallow send buffers (see :data:`WS_BUFFER_BYTES`).

    By default a stalled client's frames would pile up in 64 kB of transport buffer plus the
    kernel's send buffer: seconds of frames that reach it stale when it reads again.
    """

    admission: Admission | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        super().connection_made(transport)
        # The slot its HTTP connection took (always made by an upgrade): given back in connection_lost.
        self._source = source_of(transport.get_extra_info("peername"))
        if isinstance(transport, asyncio.WriteTransport):
            transport.set_write_buffer_limits(high=WS_BUFFER_BYTES)
        sock = transport.get_extra_info("socket")
        if sock is not None:
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, WS_BUFFER_BYTES)
            except OSError:
                pass


    def connection_lost(self, exc: Exception | None) -> None:
        if self.admission is not None:
            self.admission.close_connection(self._source)
        super().connection_lost(exc)


def guarded_protocol(*, idle_timeout_s: float, header_timeout_s: float,
                     admission: Admission | None = None) -> type[GuardedH11Protocol]:
    """The protocol class for ``uvicorn.Config(http=...)`` with these deadlines and this admission."""
    return type("GuardedH11", (GuardedH11Protocol,),
                {"idle_timeout_s": idle_timeout_s, "header_timeout_s": header_timeout_s, "admission": admission})


def shallow_ws_protocol(*, admission: Admission | None = None) -> type[ShallowWebSocketProtocol]:
    """The protocol class for ``uvicorn.Config(ws=...)`` that gives the connection's slot back."""
    return type("ShallowWebSocket", (ShallowWebSocketProtocol,), {"admission": admission})
