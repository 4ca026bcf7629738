"""Who gets a connection, a socket and a request slot: bounded per source address, token holders apart.

uvicorn's ``limit_concurrency`` is one pool for everybody: 512 slow or silent connections
from one script made every request a 503, E-STOP included. Here instead (numbers in
:class:`AdmissionLimits`, documented in docs/server.md, shown in ``GET /api/health``):

- **connections** (the transport, :mod:`acrov_server.protocol`): at most
  ``connections_per_source`` open from one address and ``connections_total`` in all; one
  over is closed at once, before a byte is read. A request's headers must be complete within
  ``header_timeout_s`` of the connection opening (or of the previous answer on a kept-alive
  one), else the connection is closed: a slow-header client holds its slot seconds, not forever;
- **requests in flight** (:class:`AdmissionMiddleware`, ASGI): a request that carries the
  pilot token is in the token holders' pool (``token_requests_per_source``), any other in the
  unauthenticated pool (``anon_requests_per_source``, ``anon_requests_total``), which cannot
  take the token holders' slots. Over the bound: 503 ``busy`` with ``Retry-After``. A
  ``POST /api/estop`` with the token is never refused here (it costs a flag). The console's
  own files (a GET or HEAD outside ``/api/``) have a pool of their own (``page_requests_*``):
  a browser cannot put the token on a module import, and one console load is two dozen files
  over up to a dozen connections (two of Chromium's socket pools): in the unauthenticated
  pool of 8 a page load crowded itself out (a module refused, the console never started);
- **WebSockets without the token** (:meth:`Admission.open_anon_socket`, the telemetry route):
  ``anon_sockets_per_source`` and ``anon_sockets_total``; one over must present the token
  (``{"token": ...}``) within the authentication timeout or is closed with 1013.

A source is the peer's IP address. All the counts live on the web's event loop (uvicorn's
protocols and the ASGI app run there): no lock.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any, Awaitable, Callable, MutableMapping

from .auth import token_matches
from acrov_server.jobs.fair_share import JOB_OWNER, JobOwner

__all__ = ["AdmissionLimits", "Admission", "AdmissionMiddleware", "source_of", "is_console_file", "ESTOP_PATH"]

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]

ESTOP_PATH = "/api/estop"


@dataclass(frozen=True, slots=True)
class AdmissionLimits:
    """The bounds (counts, and seconds for the deadline); see the module docstring and docs/server.md."""

    #: One address: a console (a telemetry socket, a few kept-alive fetch connections), a script
    #: or two, and a MAVLink bridge's REST use fit well inside it.
    connections_per_source: int = 48
    #: All addresses: under uvicorn's and the kernel's comfortable range for one process.
    connections_total: int = 1024
    #: From a connection's opening (or its previous answer) to its request's last header byte [s].
    header_timeout_s: float = 5.0
    #: Requests in flight from one address with the pilot token (the console's own calls).
    token_requests_per_source: int = 64
    #: Requests in flight from one address without the token (reads, the gain validator...).
    anon_requests_per_source: int = 8
    #: Requests in flight without the token from every address together.
    anon_requests_total: int = 32
    #: The console's files (GET/HEAD outside /api/) in flight from one address, and from all:
    #: a page load is about 25 small files over at most 12 connections.
    page_requests_per_source: int = 32
    page_requests_total: int = 128
    #: Telemetry sockets without the token from one address, and from all addresses.
    anon_sockets_per_source: int = 8
    anon_sockets_total: int = 64
    #: Commands sent over one WebSocket that may be in flight at once (E-STOP is never counted).
    socket_commands_in_flight: int = 8


def source_of(client: Any) -> str:
    """The source address of an ASGI ``client`` (host, port) or a transport's peername."""
    if isinstance(client, (tuple, list)) and client:
        return str(client[0])
    return "?"


@dataclass(slots=True)
class Admission:
    """The counts against :class:`AdmissionLimits` (web event loop only)."""

    limits: AdmissionLimits = field(default_factory=AdmissionLimits)
    connections: Counter[str] = field(default_factory=Counter)
    token_requests: Counter[str] = field(default_factory=Counter)
    anon_requests: Counter[str] = field(default_factory=Counter)
    page_requests: Counter[str] = field(default_factory=Counter)
    anon_sockets: Counter[str] = field(default_factory=Counter)
    refused: Counter[str] = field(default_factory=Counter)  # by reason, for GET /api/health

    # --- connections (the transport) -------------------------------------------------------
    def open_connection(self, source: str) -> bool:
        lim = self.limits
        if self.connections[source] >= lim.connections_per_source:
            self.refused["connections_per_source"] += 1
            return False
        if sum(self.connections.values()) >= lim.connections_total:
            self.refused["connections_total"] += 1
            return False
        self.connections[source] += 1
        return True

    def close_connection(self, source: str) -> None:
        _drop(self.connections, source)

    def note_slow_headers(self) -> None:
        self.refused["header_timeout"] += 1

    # --- requests in flight ----------------------------------------------------------------
    def start_request(self, source: str, *, authenticated: bool, estop: bool) -> str | None:
        """Take a request slot; None when admitted, else the reason of the refusal."""
        lim = self.limits
        if authenticated:
            if not estop and self.token_requests[source] >= lim.token_requests_per_source:
                return self._refuse("token_requests_per_source")
            self.token_requests[source] += 1
            return None
        if self.anon_requests[source] >= lim.anon_requests_per_source:
            return self._refuse("anon_requests_per_source")
        if sum(self.anon_requests.values()) >= lim.anon_requests_total:
            return self._refuse("anon_requests_total")
        self.anon_requests[source] += 1
        return None

    def end_request(self, source: str, *, authenticated: bool) -> None:
        _drop(self.token_requests if authenticated else self.anon_requests, source)

    def start_page_request(self, source: str) -> str | None:
        """Take a slot of the console files' pool; None when admitted, else the reason of the refusal."""
        if self.page_requests[source] >= self.limits.page_requests_per_source:
            return self._refuse("page_requests_per_source")
        if sum(self.page_requests.values()) >= self.limits.page_requests_total:
            return self._refuse("page_requests_total")
        self.page_requests[source] += 1
        return None

    def end_page_request(self, source: str) -> None:
        _drop(self.page_requests, source)

    # --- WebSockets without the token ------------------------------------------------------
    def open_anon_socket(self, source: str) -> bool:
        lim = self.limits
        if self.anon_sockets[source] >= lim.anon_sockets_per_source:
            self._refuse("anon_sockets_per_source")
            return False
        if sum(self.anon_sockets.values()) >= lim.anon_sockets_total:
            self._refuse("anon_sockets_total")
            return False
        self.anon_sockets[source] += 1
        return True

    def close_anon_socket(self, source: str) -> None:
        _drop(self.anon_sockets, source)

    def _refuse(self, reason: str) -> str:
        self.refused[reason] += 1
        return reason

    def view(self) -> dict[str, Any]:
        """The limits, the counts now and the refusals so far (``GET /api/health``'s ``admission``)."""
        return {"limits": asdict(self.limits), "connections": sum(self.connections.values()),
                "sources": len(self.connections), "token_requests": sum(self.token_requests.values()),
                "anon_requests": sum(self.anon_requests.values()),
                "page_requests": sum(self.page_requests.values()), "anon_sockets": sum(self.anon_sockets.values()),
                "refused": dict(self.refused)}


def _drop(counts: Counter[str], source: str) -> None:
    counts[source] -= 1
    if counts[source] <= 0:
        del counts[source]


_REASONS = {
    "token_requests_per_source": "{n} requests with the token are already in flight from this address",
    "anon_requests_per_source": "{n} requests without the token are already in flight from this address",
    "anon_requests_total": "{n} requests without the token are already in flight (from every address): "
                           "requests with the pilot token have slots of their own",
    "page_requests_per_source": "{n} reads of the console's files are already in flight from this address",
    "page_requests_total": "{n} reads of the console's files are already in flight (from every address)",
}


class AdmissionMiddleware:
    """Requests in flight per source and pool (pure ASGI, outermost: before the ``Host`` check)."""

    def __init__(self, app: Callable[[Scope, Receive, Send], Awaitable[None]], *, admission: Admission,
                 token: str) -> None:
        self.app = app
        self.admission = admission
        self.token = token

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        authorization = next((v.decode("latin-1") for k, v in scope.get("headers", ())
                              if k.lower() == b"authorization"), None)
        authenticated = token_matches(authorization, self.token)
        source = source_of(scope.get("client"))
        if is_console_file(scope) and not authenticated:
            await self._page_request(scope, receive, send, source)
            return
        estop = scope.get("path") == ESTOP_PATH and scope.get("method") == "POST"
        refusal = self.admission.start_request(source, authenticated=authenticated, estop=estop)
        if refusal is not None:
            await _busy(send, refusal, self.admission.limits)
            return
        owner = JOB_OWNER.set(JobOwner(source, authenticated))  # whose turn its offloaded work waits for
        try:
            await self.app(scope, receive, send)
        finally:
            JOB_OWNER.reset(owner)
            self.admission.end_request(source, authenticated=authenticated)

    async def _page_request(self, scope: Scope, receive: Receive, send: Send, source: str) -> None:
        refusal = self.admission.start_page_request(source)
        if refusal is not None:
            await _busy(send, refusal, self.admission.limits)
            return
        try:
            await self.app(scope, receive, send)
        finally:
            self.admission.end_page_request(source)


def is_console_file(scope: Scope) -> bool:
    """A read of the console's files (the static mount): a GET or HEAD outside ``/api/``."""
    path = str(scope.get("path", ""))
    return scope.get("method") in ("GET", "HEAD") and not (path == "/api" or path.startswith("/api/"))


async def _busy(send: Send, reason: str, limits: AdmissionLimits) -> None:
    import json

    detail = _REASONS[reason].format(n=getattr(limits, reason)) + ": try again in a second"
    body = json.dumps({"detail": detail, "code": "busy"}).encode()
    await send({"type": "http.response.start", "status": 503,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            (b"retry-after", b"1")]})
    await send({"type": "http.response.body", "body": body})
