"""The failsafe matrix: what the vehicle does by itself when the pilot, the link or a sensor fails.

One row per failsafe (docs/failsafes.md has the table, ArduSub's defaults beside ours). Each
row watches one condition, raises its named alert when it starts, asks the supervisor for its
action once (an edge, not a level: the pilot may take over again) and records it; the alert
clears when the condition does. Everything runs on the control loop's thread.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Callable, Literal

from acrov_core.sensing.sample_check import SensorStatus
from acrov_core.closed_loop.simulation import Frame

from .alerts import AlertBoard, Severity
from acrov_server.backends.link import LinkStats
from acrov_server.settings import Settings

__all__ = ["Action", "Failsafes", "FailsafeTrigger", "Latch"]

_LOCKUP_ALERT_S = 30.0  # wall clock: the stall's alert stays up this long after control is back


class Action(str, Enum):
    """What a failsafe asks of the supervisor."""

    warn = "warn"  # the alert only
    hold = "hold"  # auto depth and pitch where the vehicle is (a plan in flight ends)
    surface = "surface"  # the controlled ascent of POST /api/surface
    disarm = "disarm"  # thrusters zero: the vehicle floats up by its buoyancy
    manual_depth = "manual_depth"  # auto depth hands the heave back to the pilot


@dataclass(frozen=True, slots=True)
class FailsafeTrigger:
    code: str  # the alert's code
    action: Action


class Latch:
    """One row's condition as edges: :meth:`update` says whether it has just started or just ended.

    A row acts on the start (raise its alert, ask for its action once) and clears on the end,
    so the pilot may take over while the condition lasts without the row acting again.
    """

    __slots__ = ("on",)

    def __init__(self) -> None:
        self.on = False

    def update(self, on: bool) -> Literal["raised", "cleared"] | None:
        """The condition now: ``"raised"`` (it was off), ``"cleared"`` (it was on), else None."""
        was, self.on = self.on, on
        if on == was:
            return None
        return "raised" if on else "cleared"

    def reset(self) -> None:
        self.on = False


def _action(setting: str) -> Action | None:
    return None if setting == "disabled" else Action("manual_depth" if setting == "manual" else setting)


class Failsafes:
    """The rows' states; :meth:`before_step` and :meth:`after_step` return what to do this period."""

    def __init__(self, settings: Settings, alerts: AlertBoard, *, record: Callable[..., None],
                 vertical: tuple[int, ...] = (4, 5)) -> None:
        """``vertical``: the thrusters with a heave component (``vertical_thrusters``: 5 and 6 on the AC-ROV)."""
        self.settings = settings
        self.vertical = vertical
        self.alerts = alerts
        self.record = record
        self._pilot_lost_stamp: float | None = None  # the stick's last input, when it went stale deflected
        self._pilot_acted = False
        self._gcs_lost = Latch()  # the lease holder's heartbeat lost
        self._link_lost = Latch()
        self._depth_bad = Latch()
        self._leak = Latch()
        self._power_stage_silent = Latch()
        self._saturated_since: float | None = None
        self._stall_at = -math.inf  # wall clock of the last stall
        self._last_good_wall: float | None = None  # the last usable sensor packet
        self._armed = True  # the vehicle's, at the latest after_step

    def reset(self) -> None:
        """A fresh vehicle: every row back to watching."""
        self._pilot_lost_stamp, self._pilot_acted = None, False
        for latch in (self._gcs_lost, self._link_lost, self._depth_bad, self._leak, self._power_stage_silent):
            latch.reset()
        self._saturated_since = None
        self._last_good_wall = None
        for code in ("fs_pilot_input", "sensor_link_lost", "depth_sensor", "leak", "saturation_sustained",
                     "power_stage"):
            self.alerts.clear(code)

    @property
    def link_lost(self) -> bool:
        return self._link_lost.on

    @property
    def depth_bad(self) -> bool:
        return self._depth_bad.on

    @property
    def power_stage_silent(self) -> bool:
        return self._power_stage_silent.on

    # --- before the period: the pilot and the ground station -------------------------------
    def before_step(self, *, now: float, t_s: float, armed: bool, went_stale: bool, last_input: float,
                    heartbeat_lost: bool) -> list[FailsafeTrigger]:
        out: list[FailsafeTrigger] = []
        if now - self._stall_at > _LOCKUP_ALERT_S:
            self.alerts.clear("loop_lockup")
        self._pilot(out, now=now, t_s=t_s, armed=armed, went_stale=went_stale, last_input=last_input)
        self._gcs(out, t_s=t_s, armed=armed, lost=heartbeat_lost)
        return out

    def _pilot(self, out: list[FailsafeTrigger], *, now: float, t_s: float, armed: bool, went_stale: bool,
               last_input: float) -> None:
        if went_stale and armed:
            self._pilot_lost_stamp, self._pilot_acted = last_input, False
        lost = self._pilot_lost_stamp
        if lost is None:
            return
        if last_input > lost:  # the pilot is back
            self._pilot_lost_stamp = None
            self.alerts.clear("fs_pilot_input")
            return
        if not armed and not self._pilot_acted:  # disarmed meanwhile: nothing left to protect
            self._pilot_lost_stamp = None
            return
        timeout = self.settings.fs_pilot_timeout_s
        action = _action(self.settings.fs_pilot_input)
        if self._pilot_acted or action is None or now - lost < timeout:
            return
        self._pilot_acted = True
        what = {Action.hold: "holding depth and pitch", Action.disarm: "disarmed"}.get(action, "the axes are neutral")
        self._trigger(out, "fs_pilot_input", Severity.warning, action, t_s,
                      f"no pilot input for {timeout:g} s after a deflected stick: {what} (FS_PILOT_INPUT)")

    def _gcs(self, out: list[FailsafeTrigger], *, t_s: float, armed: bool, lost: bool) -> None:
        """The lease holder's heartbeat (the monitor raises ``heartbeat_lost``); act once per loss."""
        if self._gcs_lost.update(lost) == "raised" and armed:
            action = _action(self.settings.fs_gcs_enable)
            if action is not None:
                out.append(FailsafeTrigger("heartbeat_lost", action))
                self.record("failsafe", code="heartbeat_lost", action=action.value)

    # --- after the period: the sensors and the thrusters --------------------------------------
    def after_step(self, status: SensorStatus, frame: Frame, *, now: float,
                   link: LinkStats | None = None, controlled: bool = True, armed: bool = True) -> list[FailsafeTrigger]:
        """``controlled``: a controller drives an axis (else a thruster at its limit is the pilot's full stick).

        ``armed``: the vehicle's armed state now, so that an alert says what the vehicle will do,
        not what the row would ask of an armed one (a disarmed vehicle does not surface: it floats up).
        """
        self._armed = armed
        out: list[FailsafeTrigger] = []
        self._link(out, status, now)
        self._depth(out, status)
        self._leak_row(out, status)
        self._saturation(frame, controlled)
        if link is not None:
            self._power_stage(out, link, status.t_s)
        return out

    def _power_stage(self, out: list[FailsafeTrigger], link: LinkStats, t_s: float) -> None:
        """Thrust packets go out, and a power stage that answered before stopped answering: it may hold its outputs.

        Nothing the server sends reaches a hung power stage (its own watchdog may be hung too),
        so the action is the alert: the pilot cuts its power at the vehicle. A power stage that
        never sends status packets (none received yet) is not watched.
        """
        age = link.status_age_s
        silent = age is not None and age >= self.settings.fs_power_stage_timeout_s and link.thrust_sent > 0 \
            and not self._link_lost.on  # a cut tether is the sensor link's row (nothing comes up it at all)
        edge = self._power_stage_silent.update(silent)
        if edge == "raised":
            self._trigger(out, "power_stage", Severity.critical, Action.warn, t_s,
                          f"the power stage has confirmed no thrust packet for {age:.1f} s while they go out: it "
                          "may be holding its last outputs; cut its power at the vehicle if it does not answer again")
        elif edge == "cleared":
            self._clear("power_stage")

    def _link(self, out: list[FailsafeTrigger], status: SensorStatus, now: float) -> None:
        # Wall clock, like the pilot's timeouts: at a test's time scale a vehicle-time timeout would be
        # a few wall milliseconds, which any scheduling hiccup of a loaded machine exceeds.
        if status.received and status.attitude_ok:
            self._last_good_wall = now
        elif self._last_good_wall is None:
            self._last_good_wall = now  # nothing yet: the timeout runs from the first period
        edge = self._link_lost.update(now - self._last_good_wall >= self.settings.fs_sensor_timeout_s)
        if edge == "raised":
            self._trigger(out, "sensor_link_lost", Severity.critical, Action.disarm, status.t_s,
                          f"no valid sensor packet for {self.settings.fs_sensor_timeout_s:g} s "
                          f"({', '.join(status.reasons) or 'none received'}): thrusters off and disarmed, the "
                          "vehicle floats up; re-arm once the link is back")
        elif edge == "cleared":
            self._clear("sensor_link_lost")

    def _depth(self, out: list[FailsafeTrigger], status: SensorStatus) -> None:
        # Only a received packet says anything of the depth sensor: none leaves the row as it is.
        edge = self._depth_bad.update(not status.depth_ok) if status.received else None
        if edge == "raised":
            action = _action(self.settings.fs_depth_enable) or Action.warn
            what = "auto depth off, heave back to the pilot" if action is Action.manual_depth else "auto depth stays on"
            reasons = ", ".join(r for r in status.reasons if r.startswith("depth")) or "fault"
            self._trigger(out, "depth_sensor", Severity.critical, action, status.t_s,
                          f"depth sensor failed ({reasons}): {what}; the depth shown is the last good one")
        elif edge == "cleared":
            self._clear("depth_sensor")

    def _leak_row(self, out: list[FailsafeTrigger], status: SensorStatus) -> None:
        edge = self._leak.update(status.leak)
        if edge == "raised":
            action = _action(self.settings.fs_leak_enable)
            if action is not None:
                what = self._leak_outcome(action, armed=self._armed, surfacing=False)
                self._trigger(out, "leak", Severity.critical, action, status.t_s,
                              f"leak detected: {what} (FS_LEAK_ENABLE)")
        elif edge == "cleared":
            self.alerts.clear("leak")  # (no failsafe_clear record: as before, the leak row records its raise only)

    def _leak_outcome(self, action: Action, *, armed: bool, surfacing: bool) -> str:
        if surfacing:
            return "surfacing under control; recover the vehicle at the surface"
        if not armed:
            return "the vehicle is disarmed and floats up by its buoyancy; recover it"
        if action is Action.surface and not self._depth_bad:
            return "surfacing"
        return "still armed: surface and recover the vehicle"

    def tell_outcome(self, trigger: FailsafeTrigger, *, armed: bool, surfacing: bool) -> None:
        """After the supervisor acted on ``trigger``: its alert says what the vehicle does now."""
        if trigger.code == "leak" and self.alerts.is_active("leak"):
            action = _action(self.settings.fs_leak_enable) or Action.warn
            self.alerts.raise_("leak", Severity.critical, f"leak detected: "
                               f"{self._leak_outcome(action, armed=armed, surfacing=surfacing)} (FS_LEAK_ENABLE)",
                               t_s=self.alerts.get("leak").t_s)  # type: ignore[union-attr]

    def _saturation(self, frame: Frame, controlled: bool) -> None:
        sat = frame.allocation.saturated
        # The pilot's own full stick is what was asked for.
        if not (controlled and any(sat[i] for i in self.vertical if i < len(sat))):
            self._saturated_since = None
            self.alerts.clear("saturation_sustained")
            return
        if self._saturated_since is None:
            self._saturated_since = frame.t_s
        held = frame.t_s - self._saturated_since
        if held >= self.settings.fs_saturation_s:
            self.alerts.raise_("saturation_sustained", Severity.warning,
                               f"a vertical thruster has been at its limit for {self.settings.fs_saturation_s:g} s: "
                               "the vehicle cannot do what is asked; ask for a shallower target or slower "
                               "trajectory, or check its trim and buoyancy", t_s=frame.t_s)

    # --- the loop itself ----------------------------------------------------------------------
    def note_stall(self, late_s: float, t_s: float, now: float) -> None:
        """A period ran ``late_s`` late: past ``fs_lockup_s`` the power stage's TTL had zeroed the thrust."""
        if late_s < self.settings.fs_lockup_s or not math.isfinite(late_s):
            return
        self._stall_at = now
        self.alerts.raise_("loop_lockup", Severity.critical,
                           f"the control loop stalled for {late_s:.1f} s: the thrusters were off meanwhile (the "
                           "power stage's time-to-live), and control is back now; check the server's machine",
                           t_s=t_s)
        self.record("failsafe", code="loop_lockup", action=Action.warn.value, late_s=late_s)

    def _clear(self, code: str) -> None:
        self.alerts.clear(code)
        self.record("failsafe_clear", code=code)

    def _trigger(self, out: list[FailsafeTrigger], code: str, severity: Severity, action: Action, t_s: float,
                 message: str) -> None:
        self.alerts.raise_(code, severity, message, t_s=t_s)
        self.record("failsafe", code=code, action=action.value)
        out.append(FailsafeTrigger(code, action))
