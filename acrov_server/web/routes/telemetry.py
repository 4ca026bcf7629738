"""WebSocket /ws/telemetry: one JSON frame per control period, at most ``?rate=`` per wall-clock second.

When reads need the token (a network bind), the client authenticates with an
``Authorization: Bearer`` header (scripts) or with its first message ``{"token": "..."}``
within 5 s (the console: a token in a URL ends up in logs and histories). Its messages are
otherwise ignored. ``Host`` and ``Origin`` are checked before this runs (the access middleware).
"""

from __future__ import annotations

import asyncio
import json
import math

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from ..access import WS_POLICY_VIOLATION
from ..auth import token_matches
from ..runtime import Runtime

router = APIRouter(tags=["telemetry"])

_AUTH_TIMEOUT_S = 5.0


async def _first_message_token(ws: WebSocket) -> str | None:
    try:
        text = await asyncio.wait_for(ws.receive_text(), timeout=_AUTH_TIMEOUT_S)
        data = json.loads(text)
    except (asyncio.TimeoutError, ValueError, KeyError, WebSocketDisconnect, RuntimeError):
        return None
    token = data.get("token") if isinstance(data, dict) else None
    return token if isinstance(token, str) else None


async def _authorised(ws: WebSocket, runtime: Runtime) -> bool:
    settings = runtime.settings
    if not settings.reads_need_token or token_matches(ws.headers.get("authorization"), settings.token):
        return True
    token = await _first_message_token(ws)
    return token is not None and token_matches(f"Bearer {token}", settings.token)


@router.websocket("/ws/telemetry")
async def telemetry(ws: WebSocket, rate: float | None = None) -> None:
    runtime: Runtime = ws.app.state.runtime
    hz = runtime.settings.telemetry_default_hz if rate is None else rate
    await ws.accept()  # accepted first so that the client can read the reason of a refusal
    if not (math.isfinite(hz) and 0.0 < hz <= 1000.0):
        await ws.close(code=WS_POLICY_VIOLATION, reason="rate: must be in (0, 1000] Hz")
        return
    if not await _authorised(ws, runtime):
        await ws.close(code=WS_POLICY_VIOLATION, reason='telemetry needs the token: send {"token": "..."} first '
                                                        "(or Authorization: Bearer)")
        return
    await _stream(ws, runtime, hz)


async def _stream(ws: WebSocket, runtime: Runtime, hz: float) -> None:
    hub = runtime.hub
    sub = hub.subscribe(hz)

    async def drain_incoming() -> None:  # notices the client leaving; its messages are ignored
        while True:
            await ws.receive_text()

    pump = asyncio.create_task(hub.pump(sub, ws.send_text, runtime.stopping))
    reader = asyncio.create_task(drain_incoming())
    try:
        await asyncio.wait({pump, reader}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        hub.unsubscribe(sub)
        for task in (pump, reader):
            task.cancel()
        for task in (pump, reader):
            try:
                await task
            except BaseException:  # noqa: BLE001 - the connection died mid-send: nothing to tell anyone
                pass
        if runtime.stopping.is_set():
            try:
                await ws.close(code=1001)
            except Exception:
                pass
