"""WebSocket /ws/telemetry: one JSON frame per control period, at most ``?rate=`` per wall-clock second,
and the pilot's commands (E-STOP first of all) over the same, already-open socket.

Authentication: an ``Authorization: Bearer`` header (scripts) or a message ``{"token": "..."}``
(the console: a token in a URL ends up in logs and histories), not answered (the stream
stays frames only: a command's reply says 401 when the socket has no token). When reads need the token (a network bind), it must come within 5 s, else the
socket is closed with 1008. A socket without the token is in the unauthenticated pool
(:mod:`acrov_server.admission`); when that pool is full for its address, it must present the
token within 5 s or it is closed with 1013 (try again later).

Commands: ``{"id": 7, "method": "POST", "path": "/api/estop", "body": {...}, "lease": "..."}``
on an authenticated socket is the REST request ``POST /api/estop`` with the socket's token
and ``X-Lease: lease``: the same route, the same checks, the same answer, sent back as
``{"reply": 7, "status": 200, "body": {...}}``. So a pilot whose console is connected never
needs a new connection to stop the vehicle, whoever else holds the server's connections.
Commands run concurrently (at most ``socket_commands_in_flight`` per socket, E-STOP never
counted); each reply names its id. ``Host`` and ``Origin`` are checked before this runs (the
access middleware).
"""

from __future__ import annotations

import asyncio
import json
import math
from typing import Any
from urllib.parse import urlsplit

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from ..access import WS_POLICY_VIOLATION
from ..admission import ESTOP_PATH, source_of
from ..auth import token_matches
from ..runtime import Runtime

router = APIRouter(tags=["telemetry"])

_AUTH_TIMEOUT_S = 5.0
WS_TRY_AGAIN_LATER = 1013
_METHODS = frozenset({"GET", "POST", "PUT", "PATCH", "DELETE"})


def parse_rate(raw: str | None, default_hz: float) -> float | None:
    """``?rate=`` in Hz, or None when it is not a number in (0, 1000]."""
    if raw is None:
        return default_hz
    try:
        hz = float(raw)
    except ValueError:
        return None
    return hz if math.isfinite(hz) and 0.0 < hz <= 1000.0 else None


def _message_token(text: str) -> tuple[bool, str | None]:
    """(whether the message is an authentication message, its token if it is a string)."""
    try:
        data = json.loads(text)
    except ValueError:
        return False, None
    if not isinstance(data, dict) or "token" not in data or "id" in data:
        return False, None
    token = data["token"]
    return True, token if isinstance(token, str) else None


@router.websocket("/ws/telemetry")
async def telemetry(ws: WebSocket) -> None:
    runtime: Runtime = ws.app.state.runtime
    # Parsed here, not by FastAPI: its refusal of a bad query parameter is an HTTP 403 before the
    # handshake, which a client cannot tell from a refused Origin; this is a 1008 with the reason.
    hz = parse_rate(ws.query_params.get("rate"), runtime.settings.telemetry_default_hz)
    await ws.accept()  # accepted first so that the client can read the reason of a refusal
    if hz is None:
        await ws.close(code=WS_POLICY_VIOLATION, reason="rate: must be a number in (0, 1000] Hz")
        return
    session = _Session(ws, runtime)
    try:
        if await session.admit():
            await session.stream(hz)
    finally:
        session.release()


class _Session:
    """One socket: its authentication, its pool slot, its frames and its commands."""

    def __init__(self, ws: WebSocket, runtime: Runtime) -> None:
        self.ws = ws
        self.runtime = runtime
        self.source = source_of(ws.scope.get("client"))
        self.authenticated = token_matches(ws.headers.get("authorization"), runtime.settings.token)
        self.anon_slot = False
        self.send_lock = asyncio.Lock()
        self.commands: set[asyncio.Task[None]] = set()
        self.in_flight = 0

    async def admit(self) -> bool:
        """Whether the socket may stay open (closed with the reason when not)."""
        settings, admission = self.runtime.settings, self.runtime.admission
        if self.authenticated:
            return True
        if not settings.reads_need_token:
            self.anon_slot = admission.open_anon_socket(self.source)
            if self.anon_slot:
                return True
        if await self._first_message_authenticates():
            return True
        if settings.reads_need_token:
            await self.ws.close(code=WS_POLICY_VIOLATION, reason='telemetry needs the token: send {"token": "..."} '
                                                                 "first (or Authorization: Bearer)")
        else:
            limits = admission.limits
            await self.ws.close(code=WS_TRY_AGAIN_LATER, reason=f"{limits.anon_sockets_per_source} sockets without "
                                                                "the token are open from this address (or "
                                                                f"{limits.anon_sockets_total} in all): send "
                                                                '{"token": "..."} first, or try again later')
        return False

    async def _first_message_authenticates(self) -> bool:
        try:
            text = await asyncio.wait_for(self.ws.receive_text(), timeout=_AUTH_TIMEOUT_S)
        except (asyncio.TimeoutError, KeyError, WebSocketDisconnect, RuntimeError):
            return False
        _, token = _message_token(text)
        if token is not None and token_matches(f"Bearer {token}", self.runtime.settings.token):
            self.authenticated = True
        return self.authenticated

    def release(self) -> None:
        if self.anon_slot:
            self.anon_slot = False
            self.runtime.admission.close_anon_socket(self.source)
        for task in self.commands:
            task.cancel()

    async def _send(self, data: dict[str, Any]) -> None:
        await self._send_text(json.dumps(data))

    async def _send_text(self, text: str) -> None:
        async with self.send_lock:  # frames and replies from several tasks: one message at a time
            await self.ws.send_text(text)

    async def stream(self, hz: float) -> None:
        runtime = self.runtime
        hub = runtime.hub
        sub = hub.subscribe(hz)
        pump = asyncio.create_task(hub.pump(sub, self._send_text, runtime.stopping))
        reader = asyncio.create_task(self._read())
        try:
            await asyncio.wait({pump, reader}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            hub.unsubscribe(sub)
            for task in (pump, reader, *self.commands):
                task.cancel()
            for task in (pump, reader, *self.commands):
                try:
                    await task
                except BaseException:  # noqa: BLE001 - the connection died mid-send: nothing to tell anyone
                    pass
            if runtime.stopping.is_set():
                try:
                    await self.ws.close(code=1001)
                except Exception:
                    pass

    async def _read(self) -> None:
        """Authentication and command messages; anything else is ignored (as before commands existed)."""
        while True:
            text = await self.ws.receive_text()
            is_auth, token = _message_token(text)
            if is_auth:
                await self._authenticate(token)
                continue
            try:
                data = json.loads(text)
            except ValueError:
                continue
            if isinstance(data, dict) and "id" in data and "path" in data:
                self._start_command(data)

    async def _authenticate(self, token: str | None) -> None:
        ok = token is not None and token_matches(f"Bearer {token}", self.runtime.settings.token)
        if ok and not self.authenticated:
            self.authenticated = True
            if self.anon_slot:  # it leaves the unauthenticated pool
                self.anon_slot = False
                self.runtime.admission.close_anon_socket(self.source)

    def _start_command(self, data: dict[str, Any]) -> None:
        request_id = data["id"]
        problem = _command_problem(data)
        is_estop = data.get("method") == "POST" and data.get("path") == ESTOP_PATH
        if problem is None and not self.authenticated:
            problem = (401, "unauthorized", 'commands on this socket need the token: send {"token": "..."} first')
        if problem is None and not is_estop and self.in_flight >= self.runtime.admission.limits.socket_commands_in_flight:
            problem = (503, "busy", f"{self.in_flight} commands of this socket are in flight: wait for their replies")
        if problem is not None:
            status, code, detail = problem
            task = asyncio.create_task(self._send({"reply": request_id, "status": status,
                                                   "body": {"detail": detail, "code": code}}))
        else:
            task = asyncio.create_task(self._run_command(request_id, data, counted=not is_estop))
        self.commands.add(task)
        task.add_done_callback(self.commands.discard)

    async def _run_command(self, request_id: Any, data: dict[str, Any], *, counted: bool) -> None:
        if counted:
            self.in_flight += 1
        try:
            status, body = await _call_app(self.ws, self.runtime.settings.token, data)
        finally:
            if counted:
                self.in_flight -= 1
        await self._send({"reply": request_id, "status": status, "body": body})


def _command_problem(data: dict[str, Any]) -> tuple[int, str, str] | None:
    request_id, method, path = data.get("id"), data.get("method"), data.get("path")
    if not isinstance(request_id, (int, str)) or isinstance(request_id, bool):
        return 422, "invalid_input", "id: must be an integer or a string (the reply names it)"
    if method not in _METHODS:
        return 422, "invalid_input", f"method: must be one of {', '.join(sorted(_METHODS))}"
    if not isinstance(path, str) or not path.startswith("/api/") or len(path) > 2048:
        return 422, "invalid_input", "path: must be an /api/ path (as for REST)"
    lease = data.get("lease")
    if lease is not None and not isinstance(lease, str):
        return 422, "invalid_input", "lease: must be the lease id (a string) or absent"
    return None


async def _call_app(ws: WebSocket, token: str, data: dict[str, Any]) -> tuple[int, Any]:
    """The REST request a command message stands for, run through the app; its status and JSON body."""
    parts = urlsplit(data["path"])
    body = b"" if data.get("body") is None else json.dumps(data["body"]).encode()
    headers = [(b"host", (ws.headers.get("host") or "127.0.0.1").encode("latin-1")),
               (b"authorization", f"Bearer {token}".encode()), (b"content-length", str(len(body)).encode())]
    if body:
        headers.append((b"content-type", b"application/json"))
    if isinstance(data.get("lease"), str):
        headers.append((b"x-lease", data["lease"].encode("utf-8")))
    scope: dict[str, Any] = {"type": "http", "asgi": {"version": "3.0", "spec_version": "2.3"}, "http_version": "1.1",
                             "method": data["method"], "scheme": "http", "path": parts.path,
                             "raw_path": parts.path.encode(), "query_string": parts.query.encode(), "root_path": "",
                             "headers": headers, "client": ws.scope.get("client"), "server": ws.scope.get("server"),
                             "state": dict(ws.scope.get("state") or {})}
    sent = False
    answer: dict[str, Any] = {"status": 500, "body": bytearray()}

    async def receive() -> dict[str, Any]:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        await asyncio.Event().wait()  # no disconnect while the socket is open; cancelled with it
        return {"type": "http.disconnect"}

    async def send(message: Any) -> None:
        if message["type"] == "http.response.start":
            answer["status"] = message["status"]
        elif message["type"] == "http.response.body":
            answer["body"] += message.get("body", b"")

    await ws.scope["app"](scope, receive, send)
    raw = bytes(answer["body"])
    try:
        parsed: Any = json.loads(raw) if raw else None
    except ValueError:
        parsed = raw.decode("utf-8", "replace")
    return int(answer["status"]), parsed
