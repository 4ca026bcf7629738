"""WebSocket fan-out: each client has a bounded queue; a slow one skips frames, and they are counted.

The control loop hands each frame over with ``call_soon_threadsafe(hub.publish, frame)`` and
never waits; the web side encodes it once and offers it to every client that is due. A client
loses its oldest frame when its queue is full, and a frame older than ``max_age_s`` when it
gets to send it is skipped: a client that stalled never receives stale frames, and its
``dropped`` says how many it skipped.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from typing import Awaitable, Callable

from acrov_server.control.telemetry_frame import TelemetryFrame, encode_frame

__all__ = ["Subscriber", "TelemetryHub"]

log = logging.getLogger("acrov.server")


class Subscriber:
    """One client: up to ``rate_hz`` frames per wall-clock second, at most ``maxlen`` queued."""

    def __init__(self, rate_hz: float, maxlen: int, clock: Callable[[], float] = time.monotonic) -> None:
        self.interval = 1.0 / rate_hz
        self.queue: deque[tuple[float, str]] = deque(maxlen=maxlen)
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

    def offer(self, encoded: str, stamp: float) -> None:
        if len(self.queue) == self.queue.maxlen:
            self.dropped += 1  # deque(maxlen) drops the oldest on append
        self.queue.append((stamp, encoded))
        self.event.set()

    def next_fresh(self, now: float, max_age_s: float) -> str | None:
        """The oldest queued frame that is not too old (older ones are skipped and counted)."""
        while self.queue:
            stamp, encoded = self.queue.popleft()
            if now - stamp <= max_age_s:
                return encoded
            self.dropped += 1
        return None

    def message(self, encoded: str) -> str:
        return f'{encoded},"dropped":{self.dropped}}}'


class TelemetryHub:
    def __init__(self, *, queue_len: int, max_age_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.queue_len = queue_len
        self.max_age_s = max_age_s
        self.subscribers: set[Subscriber] = set()
        self._clock = clock

    def publish(self, frame: TelemetryFrame) -> None:
        if not self.subscribers:
            return
        now = self._clock()
        encoded: str | None = None
        for sub in self.subscribers:
            if sub.due(now):
                if encoded is None:
                    encoded = encode_frame(frame)
                sub.offer(encoded, now)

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
            while True:
                encoded = sub.next_fresh(self._clock(), self.max_age_s)
                if encoded is None:
                    break
                await send(sub.message(encoded))
                sub.sent += 1

    def close_all(self) -> None:
        for sub in list(self.subscribers):
            sub.event.set()
