"""Who may send what, decided from the headers before a single body byte is read.

For each HTTP request, in order:

1. :class:`AccessMiddleware` (pure ASGI, outermost): ``Host`` must name this machine (a
   loop-back name) or one given with ``--allowed-host`` (else 400 ``host_not_allowed``): a
   DNS-rebinding page cannot reach the API.
2. :class:`GuardedRoute` (every API route's class), in front of FastAPI's handler: the route's
   access level (declared by its ``ReaderDep`` / ``TokenDep`` / ``PilotDep``, see
   :mod:`acrov_server.web.deps`): the token (401), then the lease (409).
3. Its body limit (``body_limit(n)`` in the route's declaration, else 16 kB): a
   ``Content-Length`` over it is 413 at once; a chunked body is counted while it streams.
4. The body is read there, within ``idle_timeout_s`` between chunks and ``request_timeout_s``
   in all (else 408 and the connection is closed), and handed to FastAPI whole.

So an unauthenticated 50 MB body costs its headers, and nothing reaches a parser unchecked.
For a WebSocket: the same ``Host`` rule, and an ``Origin`` (sent by browsers, not by scripts)
must name an allowed host, else the socket is closed with 1008.
"""

from __future__ import annotations

import asyncio
import ipaddress
import json
import re
import time
from dataclasses import dataclass
from typing import Any, Awaitable, Callable, Coroutine, Literal, MutableMapping
from http.cookies import CookieError, SimpleCookie
from urllib.parse import parse_qs, urlsplit

from fastapi import Request, Response
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute

from acrov_server.control.lease import LeaseConflict, LeaseManager

from .auth import token_matches
from .deps import ACCESS_MARKERS, Level
from acrov_server.settings import Settings

__all__ = ["AccessMiddleware", "PAGE_COOKIE", "GuardedRoute", "body_limit", "DEFAULT_BODY_LIMIT", "BODY_LIMIT_KEY", "host_allowed",
           "origin_allowed", "WS_POLICY_VIOLATION"]

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]

#: Every write without a limit of its own [bytes].
DEFAULT_BODY_LIMIT = 16 * 1024
BODY_LIMIT_KEY = "x-body-limit-bytes"
WS_POLICY_VIOLATION = 1008
_RANK: dict[Level, int] = {"open": 0, "reader": 1, "token": 2, "pilot": 3}


def body_limit(limit_bytes: int) -> dict[str, Any]:
    """A route's ``openapi_extra`` that sets (and documents) its body limit."""
    return {BODY_LIMIT_KEY: limit_bytes}


@dataclass(frozen=True, slots=True)
class Policy:
    level: Level
    body_limit: int


#: RFC 9110 7.2 / RFC 3986 3.2.2: ``Host = uri-host [ ":" port ]``, ``uri-host`` an IP literal in
#: brackets or a reg-name (unreserved and sub-delims; no percent-encoding accepted here).
_HOST_SYNTAX = re.compile(r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._~!$&'()*+,;=-]+)(?::(?P<port>[0-9]{0,5}))?")


def host_name(host_header: str | None) -> str | None:
    """The host of a ``Host`` header, lower case (an IPv6 literal in brackets); None if the value is not one.

    Parsed by its grammar, not cut at a colon: ``127.0.0.1:80@evil.example`` (user info), a
    port that is not a number in 0-65535, a path or a bare IPv6 address are refused.
    """
    if not host_header:
        return None
    match = _HOST_SYNTAX.fullmatch(host_header)
    if match is None:
        return None
    port = match.group("port")
    if port and int(port) > 65535:
        return None
    host = match.group("host").lower()
    if host.startswith("["):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            return None
    return host


def host_allowed(host_header: str | None, names: frozenset[str]) -> bool:
    """Whether a ``Host`` header (``name[:port]``) names an allowed host."""
    host = host_name(host_header)
    return host is not None and (host in names or host.strip("[]") in names)


def origin_allowed(origin: str | None, names: frozenset[str]) -> bool:
    """No ``Origin`` (a script) is allowed; a browser's must name an allowed host."""
    if origin is None:
        return True
    try:
        host = urlsplit(origin).hostname
    except ValueError:
        return False
    return host is not None and (host.lower() in names or f"[{host.lower()}]" in names)


def _level_of(dependant: Dependant, markers: dict[Callable[..., Any], Level]) -> Level:
    level: Level = markers.get(dependant.call, "open") if dependant.call is not None else "open"
    for sub in dependant.dependencies:
        inner = _level_of(sub, markers)
        if _RANK[inner] > _RANK[level]:
            level = inner
    return level


def _json(status: int, code: str, detail: str, headers: dict[str, str] | None = None,
          close: bool = False) -> tuple[int, list[tuple[bytes, bytes]], bytes]:
    body = json.dumps({"detail": detail, "code": code}).encode()
    raw = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    raw += [(k.lower().encode(), v.encode()) for k, v in (headers or {}).items()]
    if close:
        raw.append((b"connection", b"close"))
    return status, raw, body


class _Refusal(Exception):
    def __init__(self, status: int, code: str, detail: str, *, headers: dict[str, str] | None = None,
                 close: bool = False) -> None:
        super().__init__(detail)
        self.answer = _json(status, code, detail, headers, close)


#: The cookie that lets a browser that opened the console's URL (``/?token=...``) load the page's
#: files, the docs and the OpenAPI document on a network bind. It opens no API route: those need
#: the ``Authorization`` header, so the cookie cannot be used by another site to send a command.
PAGE_COOKIE = "acrov_page_token"


def _page_token_ok(headers: dict[str, str], query: bytes, token: str) -> tuple[bool, bool]:
    """(allowed, set the cookie): the header, the cookie or ``?token=`` carries the pilot token."""
    if token_matches(headers.get("authorization"), token):
        return True, False
    cookie = SimpleCookie()
    try:
        cookie.load(headers.get("cookie", ""))
    except CookieError:
        pass
    held = cookie.get(PAGE_COOKIE)
    if held is not None and token_matches(f"Bearer {held.value}", token):
        return True, False
    presented = parse_qs(query.decode("latin-1")).get("token")
    if presented and token_matches(f"Bearer {presented[0]}", token):
        return True, True
    return False, False


class AccessMiddleware:
    """The ``Host`` rule for every request and the ``Origin`` rule for WebSockets (pure ASGI, outermost).

    On a network bind without ``--public-reads`` the page, its files, ``/docs`` and
    ``/openapi.json`` need the token like the API's reads: the ``Authorization`` header, the
    console URL's ``?token=`` (which sets :data:`PAGE_COOKIE` for the page's other files) or that
    cookie; else 401.
    """

    def __init__(self, app: Callable[[Scope, Receive, Send], Awaitable[None]], *, settings: Settings,
                 refused: dict[int, int] | None = None) -> None:
        self.app = app
        self.names = settings.host_names
        self.pages_need_token = settings.reads_need_token
        self.token = settings.token
        self.refused = {} if refused is None else refused  # by status, for GET /api/health

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = _headers(scope)
        if kind == "http":
            if host_allowed(headers.get("host"), self.names):
                scope.setdefault("state", {})["received_at"] = time.monotonic()
                if self.pages_need_token and not str(scope.get("path", "")).startswith("/api/"):
                    await self._page(scope, receive, send, headers)
                    return
                await self.app(scope, receive, send)
                return
            self.refused[400] = self.refused.get(400, 0) + 1
            await _answer(send, _json(400, "host_not_allowed", "this server answers to loop-back names and the "
                                                               "hosts given with --allowed-host only (the Host "
                                                               "header named another)", close=True))
            return
        problem = None
        if not host_allowed(headers.get("host"), self.names):
            problem = "the Host header names a host this server does not answer to"
        elif not origin_allowed(headers.get("origin"), self.names):
            problem = "a page from another site may not open this socket (Origin)"
        if problem is None:
            await self.app(scope, receive, send)
            return
        message = await receive()  # websocket.connect
        if message["type"] != "websocket.connect":
            return
        await send({"type": "websocket.accept"})  # accepted first so that the client can read the reason
        await send({"type": "websocket.close", "code": WS_POLICY_VIOLATION, "reason": problem})


    async def _page(self, scope: Scope, receive: Receive, send: Send, headers: dict[str, str]) -> None:
        allowed, set_cookie = _page_token_ok(headers, scope.get("query_string", b""), self.token)
        if not allowed:
            self.refused[401] = self.refused.get(401, 0) + 1
            await _answer(send, _json(401, "unauthorized", "this server listens on the network: its page and docs "
                                                           "need the pilot token too (open the console with the "
                                                           "URL acrov serve printed, .../?token=...)",
                                      headers={"WWW-Authenticate": "Bearer"}))
            return
        if not set_cookie:
            await self.app(scope, receive, send)
            return
        cookie = f"{PAGE_COOKIE}={self.token}; HttpOnly; SameSite=Strict; Path=/".encode()

        async def with_cookie(message: Message) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), (b"set-cookie", cookie)]}
            await send(message)

        await self.app(scope, receive, with_cookie)


class GuardedRoute(APIRoute):
    """An API route that applies its access level and body limit before FastAPI reads the body.

    FastAPI reads and parses a body before it solves the route's dependencies, so the checks
    run here, in front of its handler: token (401), lease (409), ``Content-Length`` (413), then
    the body is read within the deadlines and the limit (408, 413) and handed over whole.
    """

    _policy: Policy | None = None

    def policy(self) -> Policy:
        if self._policy is None:
            limit = (self.openapi_extra or {}).get(BODY_LIMIT_KEY, DEFAULT_BODY_LIMIT)
            self._policy = Policy(_level_of(self.dependant, ACCESS_MARKERS), int(limit))
        return self._policy

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def guarded(request: Request) -> Response:
            runtime = request.app.state.runtime
            try:
                policy = _admit(request, self.policy(), runtime.settings, runtime.leases)
                body = await _read_body(request, policy.body_limit, runtime.settings)
            except _Refusal as refusal:
                status = refusal.answer[0]
                runtime.access_refused[status] = runtime.access_refused.get(status, 0) + 1
                return _response(refusal.answer)
            if body is None:  # the client went away
                return Response(status_code=499)
            request._body = body  # what Request.body() returns from now on (Starlette's cache)
            return await handler(request)

        return guarded


def _admit(request: Request, policy: Policy, settings: Settings, leases: LeaseManager) -> Policy:
    headers = request.headers
    length = headers.get("content-length")
    if length is not None and (not length.isdigit() or len(length) > 18):
        raise _Refusal(400, "invalid_input", "Content-Length: not a whole number of bytes", close=True)
    _authorise(policy.level, headers.get("authorization"), headers.get("x-lease"), settings, leases)
    if length is not None and int(length) > policy.body_limit:
        raise _Refusal(413, "body_too_large", f"the body is {int(length)} bytes; this endpoint takes at most "
                                              f"{policy.body_limit} bytes", close=True)
    return policy


def _authorise(level: Level, authorization: str | None, lease_id: str | None, settings: Settings,
               leases: LeaseManager) -> None:
    needs_token = level in ("token", "pilot") or (level == "reader" and settings.reads_need_token)
    if needs_token and not token_matches(authorization, settings.token):
        what = "this write" if level in ("token", "pilot") else "reading this server (it listens on the network)"
        raise _Refusal(401, "unauthorized", f"{what} needs Authorization: Bearer <pilot token>",
                       headers={"WWW-Authenticate": "Bearer"}, close=True)
    if level == "pilot":
        try:
            leases.check(lease_id)
        except LeaseConflict as exc:
            raise _Refusal(409, exc.code, str(exc)) from None


async def _read_body(request: Request, limit: int, settings: Settings) -> bytes | None:
    """The whole body, within the limit and the deadlines; None if the client went away."""
    started = request.scope.get("state", {}).get("received_at") or time.monotonic()
    chunks = bytearray()
    while True:
        remaining = settings.request_timeout_s - (time.monotonic() - started)
        try:
            message = await asyncio.wait_for(request.receive(), timeout=max(0.0, min(settings.idle_timeout_s,
                                                                                     remaining)))
        except asyncio.TimeoutError:
            raise _Refusal(408, "request_timeout", f"the body did not arrive in time (at most "
                                                   f"{settings.idle_timeout_s:g} s between chunks, "
                                                   f"{settings.request_timeout_s:g} s in all)", close=True) from None
        if message["type"] == "http.disconnect":
            return None
        chunks += message.get("body", b"")
        if len(chunks) > limit:
            raise _Refusal(413, "body_too_large", f"the body is over {limit} bytes, the most this endpoint takes",
                           close=True)
        if not message.get("more_body", False):
            return bytes(chunks)


def _response(answer: tuple[int, list[tuple[bytes, bytes]], bytes]) -> Response:
    status, headers, body = answer
    response = Response(content=body, status_code=status, media_type="application/json")
    for key, value in headers:
        if key not in (b"content-type", b"content-length"):
            response.headers[key.decode()] = value.decode()
    return response


def _headers(scope: Scope) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in scope.get("headers", ()):
        out.setdefault(key.decode("latin-1").lower(), value.decode("latin-1"))
    return out


async def _answer(send: Send, answer: tuple[int, list[tuple[bytes, bytes]], bytes]) -> None:
    status, headers, body = answer
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})
