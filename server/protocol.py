"""uvicorn's HTTP/1.1 protocol with deadlines for a request's headers (slow clients are closed).

uvicorn closes a connection that stays idle after a response (``timeout_keep_alive``), but not
one that never completes its request: a client that opens a socket and sends nothing, or
sends its headers a byte every few seconds, holds it forever. Here, until a request's headers
are complete, a connection that sends nothing for ``idle_timeout_s``, or whose headers take
over ``request_timeout_s`` from their first byte, is closed. (The body has the same two
deadlines in :class:`acrov_server.access.AccessMiddleware`.)
"""

from __future__ import annotations

import asyncio
import time

from uvicorn.protocols.http.h11_impl import H11Protocol

__all__ = ["guarded_protocol", "GuardedH11Protocol"]


class GuardedH11Protocol(H11Protocol):
    idle_timeout_s = 10.0
    request_timeout_s = 30.0
    closed_slow = 0  # connections closed for it (all instances of this class)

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
            type(self).closed_slow += 1
            self.transport.close()


def guarded_protocol(*, idle_timeout_s: float, request_timeout_s: float) -> type[GuardedH11Protocol]:
    """The protocol class for ``uvicorn.Config(http=...)`` with these deadlines."""
    return type("GuardedH11", (GuardedH11Protocol,),
                {"idle_timeout_s": idle_timeout_s, "request_timeout_s": request_timeout_s})
