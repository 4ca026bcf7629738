"""The control loop: one asyncio task per vehicle, one :meth:`Vehicle.tick` per fixed period.

The period is in vehicle time (the backend's control period); the wall-clock period is that
divided by the time scale. Deadlines are absolute (no drift); a tick that ends past the next
deadline is an overrun: counted, alerted, and the schedule restarts from now rather than
bursting to catch up. The vehicle is stepped by exactly one period per tick whatever the
wall clock did, so the run is the same as ``acrov run``'s for the same inputs.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from typing import Callable

from .alerts import Severity
from .vehicle import Vehicle

__all__ = ["ControlLoop", "LoopStats", "percentile"]

log = logging.getLogger("acrov.server")

# asyncio's epoll timeout has 1 ms resolution and rounds up; wake this early and spin
# until the deadline so that the jitter stays well under a millisecond.
_EARLY_S = 0.0015


def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    k = min(len(s) - 1, max(0, int(round(q / 100.0 * (len(s) - 1)))))
    return s[k]


class LoopStats:
    """Recent tick start times and durations (wall clock), for jitter and load figures."""

    def __init__(self, keep: int = 20_000) -> None:
        self.steps = 0
        self.overruns = 0
        self.starts: deque[float] = deque(maxlen=keep)
        self.lateness: deque[float] = deque(maxlen=keep)
        self.durations: deque[float] = deque(maxlen=keep)

    def jitter_ms(self, period_s: float, window_s: float | None = None) -> tuple[float, float]:
        """p50 and p99 of |actual period - nominal period| [ms], over the last ``window_s`` of wall time."""
        starts = list(self.starts)
        if window_s is not None and starts:
            starts = [t for t in starts if t >= starts[-1] - window_s]
        dev = [abs(b - a - period_s) * 1e3 for a, b in zip(starts, starts[1:])]
        return percentile(dev, 50), percentile(dev, 99)

    def reset(self) -> None:
        self.starts.clear()
        self.lateness.clear()
        self.durations.clear()


class ControlLoop:
    def __init__(self, vehicle: Vehicle, *, time_scale: float, clock: Callable[[], float] = time.perf_counter) -> None:
        self.vehicle = vehicle
        self.time_scale = time_scale
        self.clock = clock
        self.stats = LoopStats()
        self._task: asyncio.Task[None] | None = None
        self._stopping = False

    @property
    def period_wall_s(self) -> float:
        return self.vehicle.backend.period_s / self.time_scale

    def start(self) -> asyncio.Task[None]:
        self._task = asyncio.get_running_loop().create_task(self.run(), name="acrov-control-loop")
        return self._task

    async def stop(self) -> None:
        self._stopping = True
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass

    async def _wait_until(self, deadline: float) -> None:
        delay = deadline - self.clock() - _EARLY_S
        # Always yield once, even when late or when the period is shorter than the spin
        # (high time scales): the loop must never starve the server's other tasks.
        await asyncio.sleep(max(0.0, delay))
        # The last moment is a blocking spin, not a yield: a request handler that started now
        # would make the period late by its whole duration. It costs at most _EARLY_S a period.
        clock = self.clock
        while clock() < deadline:
            pass

    async def run(self) -> None:
        clock = self.clock
        deadline = clock()
        while not self._stopping:
            await self._wait_until(deadline)
            start = clock()
            self.stats.starts.append(start)
            self.stats.lateness.append(start - deadline)
            self._tick()
            end = clock()
            self.stats.durations.append(end - start)
            self.stats.steps += 1
            deadline += self.period_wall_s
            if end > deadline:
                self.stats.overruns += 1
                self.vehicle.note_overrun(end - deadline)
                deadline = end  # restart the schedule: no burst of catch-up steps

    def _tick(self) -> None:
        try:
            self.vehicle.tick()
        except Exception as exc:  # a bug must not leave the thrusters running unattended
            log.exception("control tick failed")
            self.vehicle.alerts.raise_("loop_error", Severity.critical, f"control step failed: {exc!r}; e-stopped",
                                       t_s=self.vehicle.t_s)
            if self.vehicle.mode.active.value != "estop":
                self.vehicle.estop()
