"""WebSocket fan-out: each client has a bounded queue; a slow one loses its oldest frames, counted.

The loop calls :meth:`TelemetryHub.publish` once per period and never waits: the frame is
encoded once, and each client's ``dropped`` count is spliced in when it is sent.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import time
from collections import deque
from typing import Any, Awaitable, Callable

__all__ = ["Subscriber", "TelemetryHub", "encode_frame"]

log = logging.getLogger("acrov.server")


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def encode_frame(frame: dict[str, Any]) -> str:
    """Strict JSON without the closing brace (``dropped`` is appended per client)."""
    try:
        text = json.dumps(frame, allow_nan=False, separators=(",", ":"))
    except ValueError:  # a NaN slipped in (e.g. an estimate not yet initialised): send null
        text = json.dumps(_finite(frame), allow_nan=False, separators=(",", ":"))
    return text[:-1]


class Subscriber:
    """One client: up to ``rate_hz`` frames per wall-clock second, at most ``maxlen`` queued."""

    def __init__(self, rate_hz: float, maxlen: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.interval = 1.0 / rate_hz
        self.queue: deque[str] = deque(maxlen=maxlen)
        self.event = asyncio.Event()
        self.dropped = 0
        self.sent = 0
        self._next_due = clock()

    def due(self, now: float) -> bool:
        # A quarter-interval of slack so that a 100 Hz client of a 100 Hz loop gets every frame
        # despite the loop's jitter; the schedule never runs ahead of the wall clock.
        if now + 0.25 * self.interval < self._next_due:
            return False
        self._next_due = max(self._next_due + self.interval, now - self.interval)
        return True

    def offer(self, encoded: str) -> None:
        if len(self.queue) == self.queue.maxlen:
            self.dropped += 1  # deque(maxlen) drops the oldest on append
        self.queue.append(encoded)
        self.event.set()

    def message(self, encoded: str) -> str:
        return f'{encoded},"dropped":{self.dropped}}}'


class TelemetryHub:
    def __init__(self, *, queue_len: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.queue_len = queue_len
        self.subscribers: set[Subscriber] = set()
        self._clock = clock

    def publish(self, frame: dict[str, Any]) -> None:
        if not self.subscribers:
            return
        now = self._clock()
        encoded: str | None = None
        for sub in self.subscribers:
            if sub.due(now):
                if encoded is None:
                    encoded = encode_frame(frame)
                sub.offer(encoded)

    def subscribe(self, rate_hz: float) -> Subscriber:
        sub = Subscriber(rate_hz, self.queue_len, self._clock)
        self.subscribers.add(sub)
        return sub

    def unsubscribe(self, sub: Subscriber) -> None:
        self.subscribers.discard(sub)

    async def pump(self, sub: Subscriber, send: Callable[[str], Awaitable[None]],
                   stopping: asyncio.Event) -> None:
        """Send ``sub``'s frames until ``send`` fails or the server stops."""
        while not stopping.is_set():
            await sub.event.wait()
            sub.event.clear()
            while sub.queue:
                await send(sub.message(sub.queue.popleft()))
                sub.sent += 1
