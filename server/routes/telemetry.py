"""WebSocket /ws/telemetry: one JSON frame per control period, at most ``?rate=`` per wall-clock second."""

from __future__ import annotations

import asyncio
import math

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from ..auth import token_matches
from ..runtime import Runtime

router = APIRouter(tags=["telemetry"])

_POLICY_VIOLATION = 1008


@router.websocket("/ws/telemetry")
async def telemetry(ws: WebSocket, rate: float | None = None, token: str | None = None) -> None:
    runtime: Runtime = ws.app.state.runtime
    settings = runtime.settings
    hz = settings.telemetry_default_hz if rate is None else rate
    problem = None
    if not (math.isfinite(hz) and 0.0 < hz <= 1000.0):
        problem = "rate: must be in (0, 1000] Hz"
    elif settings.reads_need_token and not (token_matches(f"Bearer {token}", settings.token) if token else
                                            token_matches(ws.headers.get("authorization"), settings.token)):
        problem = "telemetry needs the token (?token= or Authorization: Bearer)"
    await ws.accept()
    if problem is not None:  # accepted first so that the client can read the reason
        await ws.close(code=_POLICY_VIOLATION, reason=problem)
        return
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
            except (asyncio.CancelledError, WebSocketDisconnect, RuntimeError, OSError):
                pass
            except Exception:  # the connection died mid-send: nothing to tell anyone
                pass
        if runtime.stopping.is_set():
            try:
                await ws.close(code=1001)
            except Exception:
                pass
