"""The control loop: an asyncio task on an event loop of its own, in a thread of its own.

No request handler runs on this event loop, so nothing the web side does (parsing, encoding,
waiting on a client) is scheduled in front of a period; what it could still take is the
interpreter lock, which is why big inputs are parsed in worker processes (see
:mod:`acrov_server.jobs.offload` and docs/server.md, "Threads and processes").

The period is in vehicle time (the backend's control period); the wall-clock period is that
divided by the time scale. Deadlines are absolute (no drift); a tick that ends past the next
deadline is an overrun: counted, alerted, and the schedule restarts from now rather than
bursting to catch up. The vehicle is stepped by exactly one period per tick whatever the
wall clock did, so the run is the same as ``acrov run``'s for the same inputs.

A backend whose sensor packets set the pace (``Backend.paced``: the hardware link) is ticked
when its packet arrives: no sooner than half a period after the previous tick (a burst of
late packets cannot run the vehicle's clock ahead) and no later than 1.25 periods after it
(a lost packet costs a quarter period, then the period runs on the last sample). Without
this, a packet would wait up to a whole period for the next tick (the thesis' testbed
computes each command on its packet's arrival too).

An E-STOP wakes the loop from its wait (:meth:`EstopFlag.wait`): that period starts at once,
applies the stop and publishes it, and the schedule restarts from it (as after an overrun),
so the stop never waits for the next deadline. Not while latched: the stop is already in
effect, and a flood of requests must not set the loop's pace (the request is then taken, and
answered, at the next period as before).

Each period: pending E-STOP, then the commands that arrived (in order, an E-STOP received
before a command applied before it), then one :meth:`Supervisor.tick`, then the frame and
the state snapshot are published (``publish`` must not wait).
"""

from __future__ import annotations

import asyncio
import logging
import os
import threading
import time
from collections import deque
from typing import Callable

from .alerts import Severity
from .handoff import CommandQueue, EstopFlag
from .supervisor import StateSnapshot, Supervisor
from .telemetry_frame import TelemetryFrame

__all__ = ["ControlLoop", "LoopStats", "percentile", "LOOP_NICE", "LOOP_RT_PRIORITY"]

log = logging.getLogger("acrov.server")

#: Real-time priority asked for the loop's thread (SCHED_RR, 1-99), else this niceness; both
#: need CAP_SYS_NICE, without it the loop runs at the default priority.
LOOP_RT_PRIORITY = 10
LOOP_NICE = -10
_REALTIME_MIN_PERIOD_S = 0.005
#: A paced backend's tick window, in periods after the previous tick (see the module docstring).
_PACED_EARLIEST = 0.5
_PACED_LATEST = 1.25
_ESTOP_SLICE_S = 0.005  # a paced wait looks at the E-STOP flag this often


def percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    s = sorted(values)
    k = min(len(s) - 1, max(0, int(round(q / 100.0 * (len(s) - 1)))))
    return s[k]


class LoopStats:
    """Recent tick start times and durations (wall clock), for jitter, gap and load figures."""

    def __init__(self, keep: int = 20_000) -> None:
        self.steps = 0
        self.overruns = 0
        self.starts: deque[float] = deque(maxlen=keep)
        self.lateness: deque[float] = deque(maxlen=keep)
        self.durations: deque[float] = deque(maxlen=keep)

    def _recent_starts(self, window_s: float | None) -> list[float]:
        starts = list(self.starts)
        if window_s is not None and starts:
            starts = [t for t in starts if t >= starts[-1] - window_s]
        return starts

    def gaps_ms(self, window_s: float | None = None) -> list[float]:
        """Time between consecutive tick starts [ms] over the last ``window_s`` of wall time."""
        starts = self._recent_starts(window_s)
        return [(b - a) * 1e3 for a, b in zip(starts, starts[1:])]

    def jitter_ms(self, period_s: float, window_s: float | None = None) -> tuple[float, float]:
        """p50 and p99 of |actual period - nominal period| [ms], over the last ``window_s`` of wall time."""
        dev = [abs(g - period_s * 1e3) for g in self.gaps_ms(window_s)]
        return percentile(dev, 50), percentile(dev, 99)


class ControlLoop:
    """Runs ``supervisor`` every period in the thread ``acrov-control-loop`` (:meth:`start`, :meth:`stop`)."""

    def __init__(self, supervisor: Supervisor, *, time_scale: float, commands: CommandQueue[Supervisor],
                 estop: EstopFlag, publish: Callable[[TelemetryFrame, StateSnapshot], None],
                 estop_published: Callable[[int], None] | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.supervisor = supervisor
        self.time_scale = time_scale
        self.commands = commands
        self.estop = estop
        self.publish = publish
        self.estop_published = estop_published  # told the E-STOP tickets applied up to the period just published
        self._estops_told = 0
        self.clock = clock
        self.stats = LoopStats()
        self.priority: str | None = None  # what the OS granted the loop thread
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._started = threading.Event()

    @property
    def period_wall_s(self) -> float:
        return self.supervisor.backend.period_s / self.time_scale

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        self._thread = threading.Thread(target=self._main, name="acrov-control-loop", daemon=True)
        self._thread.start()
        self._started.wait(timeout=10.0)

    def stop(self, timeout_s: float = 10.0) -> None:
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)
            if self._thread.is_alive():
                log.error("the control loop did not stop within %g s", timeout_s)

    def _main(self) -> None:
        # Real-time only when the loop sleeps most of each period: a loop run flat out (high
        # time scales) at real-time priority would keep a core from everything else.
        self.priority = _raise_priority(realtime=self.period_wall_s >= _REALTIME_MIN_PERIOD_S)
        asyncio.run(self.run())

    def _estop_wakes(self) -> bool:
        """Whether an E-STOP request ends the wait: not while latched (see the module docstring)."""
        return self.supervisor.mode.active.value != "estop"

    async def _wait_until(self, deadline: float, *, wake: bool = True) -> bool:
        """Sleep until ``deadline`` or (``wake``) an E-STOP, whichever comes first; True if woken by one.

        A timed wait on a condition (tens of microseconds late, the interpreter lock released),
        not asyncio's sleep (1 ms resolution, rounded up). It blocks only this thread's own event
        loop, which has nothing else to do.
        """
        while True:
            rest = deadline - self.clock()
            if rest <= 0:
                return False
            if not wake:
                time.sleep(rest)
            elif self.estop.wait(rest):
                return True

    async def _wait_for_packet(self, previous_start: float, *, wake: bool = True) -> None:
        """A paced backend's window: from half a period after the last tick, up to 1.25 periods after it."""
        period = self.period_wall_s
        await self._wait_until(previous_start + _PACED_EARLIEST * period, wake=wake)
        end = previous_start + _PACED_LATEST * period
        # In slices, so that an E-STOP never waits for a packet that may not come (a cut link):
        # it is taken at the next slice, within _ESTOP_SLICE_S. Blocks only this thread's own
        # event loop, with the interpreter lock released.
        while not (wake and self.estop.pending):
            rest = end - self.clock()
            if rest <= 0 or self.supervisor.backend.wait_for_sample(min(rest, _ESTOP_SLICE_S)):
                return

    async def run(self) -> None:
        clock = self.clock
        deadline = clock()
        previous = deadline - self.period_wall_s
        paced = self.supervisor.backend.paced
        self._started.set()
        while not self._stopping.is_set():
            wake = self._estop_wakes()
            if paced:
                await self._wait_for_packet(previous, wake=wake)
                deadline = previous + self.period_wall_s
            elif await self._wait_until(deadline, wake=wake):
                deadline = clock()  # woken by an E-STOP: this period now, the schedule from it
            start = previous = clock()
            self.stats.starts.append(start)
            self.stats.lateness.append(start - deadline)
            if paced and start - deadline > self.period_wall_s * _PACED_LATEST:
                # A paced tick may start up to a quarter period late by design; a whole period more
                # is a stall of the loop (its end is measured from its own start below).
                self.stats.overruns += 1
                self.supervisor.note_overrun(start - deadline)
            self._period()
            end = clock()
            self.stats.durations.append(end - start)
            self.stats.steps += 1
            deadline = (start if paced else deadline) + self.period_wall_s
            if end > deadline:
                self.stats.overruns += 1
                self.supervisor.note_overrun(end - deadline)
                deadline = end  # restart the schedule: no burst of catch-up steps

    def _period(self) -> None:
        try:
            self._run_period()
        finally:
            self.commands.answer()  # after the publication: an answer comes with the state it made
            seen = self.estop.seen
            if seen != self._estops_told and self.estop_published is not None:
                self._estops_told = seen
                try:
                    self.estop_published(seen)  # must not wait (call_soon_threadsafe)
                except Exception:
                    log.exception("answering an E-STOP failed")

    def _run_period(self) -> None:
        sup = self.supervisor
        try:
            self._take_estop()
            self.commands.run_pending(sup, self.estop, self._apply_estop)
            self._take_estop()
            frame = sup.tick()
        except Exception as exc:  # a bug must not leave the thrusters running unattended
            log.exception("control period failed")
            self._fail_safe(exc)
            return
        try:
            self.publish(frame, sup.snapshot())
        except Exception:  # a consumer's bug must never stop the vehicle
            log.exception("publishing the frame failed")

    def _take_estop(self) -> None:
        received = self.estop.take()
        if received is not None:
            self._apply_estop(received)

    def _apply_estop(self, received_at: float) -> None:
        self.supervisor.estop(received_at=received_at)

    def _fail_safe(self, exc: Exception) -> None:
        sup = self.supervisor
        sup.alerts.raise_("loop_error", Severity.critical, f"control step failed: {exc!r}; e-stopped", t_s=sup.t_s)
        try:
            if sup.mode.active.value != "estop":
                sup.estop()
        except Exception:
            log.exception("e-stop after a failed period failed")


def _raise_priority(*, realtime: bool) -> str | None:
    """Ask the OS to run the loop's thread before any other (Linux, per thread; needs CAP_SYS_NICE).

    First real-time round-robin scheduling (the thread sleeps most of each period, so it
    cannot starve the machine), else a nice value of -10; without the capability, neither.
    """
    tid = threading.get_native_id()
    if realtime:
        try:
            os.sched_setscheduler(tid, os.SCHED_RR, os.sched_param(LOOP_RT_PRIORITY))
            return f"SCHED_RR {LOOP_RT_PRIORITY}"
        except (OSError, AttributeError):
            pass
    try:
        os.setpriority(os.PRIO_PROCESS, tid, LOOP_NICE)
    except (OSError, AttributeError):
        log.info("control loop at the default priority (raising it needs CAP_SYS_NICE)")
        return None
    return f"nice {LOOP_NICE}"
