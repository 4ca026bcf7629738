"""The alerts the control loop raises from what it sees: saturation, surfacing, limit cycles, overruns, the lease.

Every method runs on the control loop's thread, once per period or on an event; none waits.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Callable

from acrov_core.sensing.oscillation import OscillationDetector
from acrov_core.closed_loop.simulation import Frame

from .alerts import AlertBoard, Severity
from .lease import LeaseManager
from .modes import Active, Mode, axes_driven

__all__ = ["FlightMonitor", "OVERRUN_WINDOW_S", "OVERRUN_ALERT_COUNT"]

_SATURATION_CLEAR_S = 1.0  # vehicle time without saturation before its alert clears
_SUBMERGED_M = 0.05  # deeper than this under auto depth, the vehicle counts as submerged
_OSCILLATION_DEPTH_M = 0.015  # a limit cycle swings the depth error across +-1.5 cm...
_OSCILLATION_PITCH_RAD = math.radians(1.5)  # ...or the pitch error across +-1.5 deg
OVERRUN_WINDOW_S = 10.0  # wall clock: overruns within it make a pattern worth an alert
OVERRUN_ALERT_COUNT = 3
_HEARTBEAT_ACTIONS = {  # what the ground-station failsafe does, by FS_GCS_ENABLE
    "hold": "the stick is neutral and the vehicle holds its depth and pitch",
    "surface": "the stick is neutral and the vehicle surfaces",
    "disarm": "thrusters off, disarmed",
}


class FlightMonitor:
    def __init__(self, alerts: AlertBoard, leases: LeaseManager, *, thrust_limit_n: float, period_wall_s: float,
                 lease_expiry_s: float, heartbeat_timeout_s: float, heartbeat_action: str = "warn",
                 clock: Callable[[], float] = time.monotonic, vertical: tuple[int, ...] = (4, 5),
                 limits_n: tuple[tuple[float, float], ...] | None = None) -> None:
        """``vertical``: the thrusters with a heave component (``vertical_thrusters``), whose saturation
        under an auto axis is alerted; ``limits_n`` each thruster's (reverse, forward) limit [N]
        (default +-``thrust_limit_n``), named in the alert."""
        self.alerts = alerts
        self.leases = leases
        self.thrust_limit_n = thrust_limit_n
        self.vertical = vertical
        self.limits_n = limits_n
        self.period_wall_s = period_wall_s
        self.lease_expiry_s = lease_expiry_s
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self._heartbeat_text = _HEARTBEAT_ACTIONS.get(heartbeat_action, "the stick is neutral")
        self.clock = clock
        self.overruns = 0
        self._recent_overruns: deque[float] = deque()
        self._overrun_wall = -math.inf
        self._last_saturation_t_s = -math.inf
        self._submerged = False
        self._oscillation = (OscillationDetector(_OSCILLATION_DEPTH_M), OscillationDetector(_OSCILLATION_PITCH_RAD))

    def reset(self) -> None:
        """A fresh vehicle: forget what was seen of the last one."""
        self._last_saturation_t_s = -math.inf
        self._submerged = False
        for code in ("surfaced", "saturation"):
            self.alerts.clear(code)
        self.forget_oscillation()

    # --- before each period --------------------------------------------------------------
    def housekeeping(self, t_s: float) -> None:
        expired = self.leases.pop_expired()
        if expired is not None:
            self.alerts.raise_("lease_expired", Severity.warning,
                               f"the pilot lease of {expired.client!r} expired (no heartbeat for "
                               f"{self.lease_expiry_s:g} s)", t_s=t_s)
        if self.leases.heartbeat_lost():
            holder = self.leases.view()
            who = "the pilot's console" if holder is None else repr(holder.client)  # a console or a ground station
            self.alerts.raise_("heartbeat_lost", Severity.warning,
                               f"no heartbeat from {who} for {self.heartbeat_timeout_s:g} s: "
                               f"{self._heartbeat_text} (FS_GCS_ENABLE)", t_s=t_s)
        else:
            self.alerts.clear("heartbeat_lost")
        if self.alerts.is_active("overrun") and self.clock() - self._overrun_wall > OVERRUN_WINDOW_S:
            self.alerts.clear("overrun")

    @property
    def heartbeat_lost(self) -> bool:
        return self.alerts.is_active("heartbeat_lost")

    def note_overrun(self, late_s: float, t_s: float) -> None:
        """The loop missed a deadline by ``late_s`` of wall time.

        Every overrun is counted; the alert rises on a pattern, not on one scheduling hiccup of a
        busy machine: several within the window, or one longer than a whole period (a stall).
        It clears after a window without any.
        """
        now = self.clock()
        self.overruns += 1
        self._overrun_wall = now
        recent = self._recent_overruns
        recent.append(now)
        while recent and now - recent[0] > OVERRUN_WINDOW_S:
            recent.popleft()
        if len(recent) >= OVERRUN_ALERT_COUNT or late_s > self.period_wall_s:
            self.alerts.raise_("overrun", Severity.warning,
                               f"the control loop overran its period {len(recent)} times in "
                               f"{OVERRUN_WINDOW_S:g} s (last by {late_s * 1e3:.1f} ms; count in GET /api/health)",
                               t_s=t_s)

    # --- after each period ---------------------------------------------------------------
    def after_step(self, frame: Frame, mode: Mode, controller: str) -> None:
        self._watch_saturation(frame, mode)
        self._watch_surface(frame, mode)
        self._watch_oscillation(frame, mode, controller)

    def _watch_saturation(self, frame: Frame, mode: Mode) -> None:
        t, sat = frame.t_s, frame.allocation.saturated
        # Fully manual, a thruster at its limit is the pilot's own full stick: what was asked
        # for, not news (the thrust bars still show it). The alert is for a controller asking
        # more than the thrusters give.
        hit = [i for i in self.vertical if i < len(sat) and sat[i]]
        if hit and any(axes_driven(mode)):
            which = " and ".join(str(i + 1) for i in hit)
            self.alerts.raise_("saturation", Severity.warning, f"thruster {which} at its {self._limit_text(hit)} "
                               "limit", t_s=t)
            self._last_saturation_t_s = t
        elif t - self._last_saturation_t_s > _SATURATION_CLEAR_S:
            self.alerts.clear("saturation")

    def _limit_text(self, hit: list[int]) -> str:
        """The saturated thrusters' limit: ``1.1 N``, or ``+51.5 / -39.9 N`` where forward and reverse differ."""
        if self.limits_n is None:
            return f"{self.thrust_limit_n:g} N"
        low, high = self.limits_n[hit[0]]
        return f"{high:g} N" if low == -high else f"+{high:g} / {low:g} N"

    def _watch_surface(self, frame: Frame, mode: Mode) -> None:
        if mode.active is Active.surface:
            return  # the supervisor says when the ascent it asked for is over
        depth, driven = frame.sample.depth_m, axes_driven(mode)[0]
        if depth > _SUBMERGED_M and driven:
            self._submerged = True
            self.alerts.clear("surfaced")
        elif self._submerged and depth < 0.0 and driven:
            # Once under, coming back through the surface in auto depth is a failure (Table 8.3's "surfaces").
            self._submerged = False
            self.alerts.raise_("surfaced", Severity.warning, "the vehicle broke the surface under auto depth",
                               t_s=frame.t_s)

    def _watch_oscillation(self, frame: Frame, mode: Mode, controller: str) -> None:
        """Raise ``oscillation`` while a driven axis limit-cycles around its reference."""
        s, r = frame.sample, frame.reference
        errors = (s.depth_m - r.depth_m, s.pitch_rad - r.pitch_rad)
        for detector, driven, error in zip(self._oscillation, axes_driven(mode), errors):
            if driven:
                detector.update(frame.t_s, error)
            else:
                detector.reset()
        depth, pitch = self._oscillation
        if not (depth.oscillating or pitch.oscillating):
            self.alerts.clear("oscillation")
            return
        # A fixed message per cause: a changing one would log an "updated" alert every period.
        what = " and ".join(name for name, d in (("depth", depth), ("pitch", pitch)) if d.oscillating)
        self.alerts.raise_("oscillation", Severity.warning,
                           f"{what} keeps swinging across the target (3 cycles in 20 s) under "
                           f"{controller}: its gains may not suit this vehicle; try pid or l1_ext_sat, "
                           "or lower the gains", t_s=frame.t_s)

    def forget_oscillation(self) -> None:
        for detector in self._oscillation:
            detector.reset()
        self.alerts.clear("oscillation")
