"""One vehicle on the server: modes, references, pilot input, controllers, alerts, recording.

Every command is a plain (synchronous) method, and so is :meth:`Vehicle.tick`, one control
period. They all run on the event loop's thread, so a command is applied between two
periods, whole: it takes effect at the next period at the latest (e-stop included), and a
refused command changes nothing.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Literal

from pydantic import ValidationError

from acrov_core.controllers.base import Controller
from acrov_core.controllers.registry import CONTROLLERS
from acrov_core.environment import BuoyancyChange, Impact
from acrov_core.oscillation import OscillationDetector
from acrov_core.signals import Reference, Wrench
from acrov_core.simulation import Frame
from acrov_core.trajectories import Trajectory, envelope

from .alerts import FLIGHT_ALERTS, Alert, AlertBoard, Severity
from .auth import LeaseManager
from .backends import Backend, NotSupported
from .control import AxisMixer, ControllerBank, Verdict, describe_errors, validate_gain_change
from .errors import Conflict, GainRefused, InputError, NotFound
from .modes import Active, Mode, ModeMachine, axes_driven
from .recording import Recorder
from .settings import Settings
from .shaping import Shaper
from .store import StoredTrajectory, TrajectoryStore

__all__ = ["Vehicle", "PilotCommand", "TrajectoryRun"]

log = logging.getLogger("acrov.server")

ZERO = Wrench(0.0, 0.0)
NO_HORIZONTAL = (0.0, 0.0, 0.0)
_C45 = math.cos(math.pi / 4)
_SURFACED_BAND_M = 0.02  # the ascent is over when the top of the hull is this close to the surface
_SATURATION_CLEAR_S = 1.0  # vehicle time without saturation before its alert clears
_PITCH_INPUT_RATE_RADPS = 0.1  # full pitch input moves an auto-pitch setpoint this fast
_SUBMERGED_M = 0.05  # deeper than this under auto depth, the vehicle counts as submerged
_OSCILLATION_DEPTH_M = 0.015  # a limit cycle swings the depth error across +-1.5 cm...
_OSCILLATION_PITCH_RAD = math.radians(1.5)  # ...or the pitch error across +-1.5 deg
_OVERRUN_WINDOW_S = 10.0  # wall clock: overruns within it make a pattern worth an alert
_OVERRUN_ALERT_COUNT = 3


@dataclass(slots=True)
class PilotCommand:
    """Pilot input in [-1, 1] per axis: heave positive down (dive), pitch positive nose-up."""

    heave: float = 0.0
    pitch: float = 0.0
    surge: float = 0.0
    sway: float = 0.0
    yaw: float = 0.0
    stamp: float = 0.0  # monotonic wall clock

    @property
    def neutral(self) -> bool:
        return not (self.heave or self.pitch or self.surge or self.sway or self.yaw)


NEUTRAL = PilotCommand()


@dataclass(slots=True)
class TrajectoryRun:
    item: StoredTrajectory
    phase: Literal["transition", "running", "finished"] = "transition"
    started_t_s: float | None = None

    @property
    def trajectory(self) -> Trajectory:
        return self.item.trajectory


class Vehicle:
    """The operator server's model of one vehicle (see the module docstring)."""

    def __init__(self, settings: Settings, backend: Backend, bank: ControllerBank, controller: Controller, *,
                 scenario: str, store: TrajectoryStore, clock: Callable[[], float] = time.monotonic) -> None:
        self.settings = settings
        self.backend = backend
        self.bank = bank
        self.scenario = scenario
        self.store = store
        self.clock = clock
        self.mixer = AxisMixer(controller)
        backend.set_controller(self.mixer, reference=None)  # type: ignore[arg-type]
        self.machine = ModeMachine()
        self.alerts = AlertBoard(on_change=self._alert_changed)
        self.leases = LeaseManager(expiry_s=settings.lease_expiry_s, heartbeat_timeout_s=settings.heartbeat_timeout_s,
                                   clock=clock)
        cfg = backend.config
        env = envelope(cfg.vehicle, cfg.thrusters, depth_min_m=settings.depth_min_m, depth_max_m=settings.depth_max_m)
        self.envelope = env
        self.depth_min_m, self.depth_max_m, self.pitch_max_rad = env.depth_min_m, env.depth_max_m, env.max_pitch_rad
        limit, t = cfg.thrusters.limit_n, cfg.thrusters
        # Full pilot input = what the thrusters give on that axis alone.
        self.full_heave_n = 2.0 * limit
        self.full_pitch_nm = 2.0 * limit * t.l1_m
        self.full_surge_n = 4.0 * limit * _C45
        self.full_yaw_nm = 4.0 * limit * t.l2_m * _C45
        self.depth = Shaper(settings.depth_rate_limit_mps, settings.depth_acc_limit_mps2, snap=0.002)
        self.pitch = Shaper(settings.pitch_rate_limit_radps, settings.pitch_acc_limit_radps2, snap=0.002)
        self.pilot = NEUTRAL
        self.traj: TrajectoryRun | None = None
        self.surfaced = False
        self.seq = 0
        self.latest: dict[str, Any] | None = None
        self.sinks: list[Callable[[dict[str, Any]], None]] = []
        self.on_trajectory: Callable[[Trajectory | None], None] | None = None
        self.recorder: Recorder | None = None
        self._last_saturation_t_s = -math.inf
        self._submerged = False
        self._oscillation = (OscillationDetector(_OSCILLATION_DEPTH_M), OscillationDetector(_OSCILLATION_PITCH_RAD))
        self._overrun_wall = -math.inf
        self._recent_overruns: deque[float] = deque()
        self.overruns = 0
        bank.adopt(controller, backend.t_s)
        for warning in bank.profile_warnings:
            self.alerts.raise_("profile", Severity.warning, warning, t_s=0.0)

    # --- small views -------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return self.machine.mode

    @property
    def controller(self) -> Controller:
        return self.mixer.inner

    @property
    def t_s(self) -> float:
        return self.backend.t_s

    def _measured(self) -> tuple[float, float]:
        frame = self.backend.last_frame
        return (frame.sample.depth_m, frame.sample.pitch_rad) if frame is not None else (0.0, 0.0)

    def _reference_now(self) -> tuple[float, float]:
        frame = self.backend.last_frame
        return (frame.reference.depth_m, frame.reference.pitch_rad) if frame is not None else self._measured()

    def record(self, kind: str, **data: Any) -> None:
        if self.recorder is not None:
            self.recorder.event(kind, self.t_s, **data)

    # --- mode transitions --------------------------------------------------------------
    def _transition(self, prev: Mode, new: Mode, *, hold_reference: bool = False) -> None:
        """Side effects of a mode change: engage newly driven axes bumplessly, clear latches."""
        before, after = axes_driven(prev), axes_driven(new)
        measured = self._measured()
        if hold_reference:  # leaving a plan or re-targeting: hold where the reference is
            ref_d, ref_p = self._reference_now()
            self.depth.reset(ref_d)
            self.pitch.reset(ref_p)
        fresh = (after[0] and not before[0], after[1] and not before[1])
        if fresh[0]:
            self.depth.reset(measured[0])
        if fresh[1]:
            self.pitch.reset(measured[1])
        if any(fresh):
            ref = Reference.hold(self.depth.pos if after[0] else measured[0], self.pitch.pos if after[1] else measured[1])
            self.backend.set_controller(self.mixer, reference=ref)  # type: ignore[arg-type]
        if prev.active is Active.trajectory and new.active is not Active.trajectory:
            self.traj = None
            if self.on_trajectory:
                self.on_trajectory(None)
        if prev.active is Active.surface and new.active is not Active.surface:
            self.surfaced = False
            self.alerts.clear("surfaced")
        if new.active is Active.estop:
            self.alerts.raise_("estop", Severity.critical, "e-stop: all thrusters off (latched; re-arm with manual)",
                               t_s=self.t_s)
        elif prev.active is Active.estop:
            self.alerts.clear("estop")
        if new != prev:
            self.record("mode", **new.as_dict())

    def set_mode(self, *, active: Active | None, auto_depth: bool | None, auto_pitch: bool | None) -> Mode:
        prev = self.mode
        new = self.machine.put(active=active, auto_depth=auto_depth, auto_pitch=auto_pitch)
        self._transition(prev, new)
        return new

    def set_setpoint(self, *, depth_m: float | None, pitch_rad: float | None) -> Mode:
        if depth_m is None and pitch_rad is None:
            raise InputError(("depth_m",), "give depth_m, pitch_rad or both")
        self._check_setpoint(depth_m, pitch_rad)
        prev = self.mode
        new = self.machine.setpoint(depth=depth_m is not None, pitch=pitch_rad is not None)
        self._transition(prev, new)
        if depth_m is not None:
            self.depth.target = depth_m
        if pitch_rad is not None:
            self.pitch.target = pitch_rad
        self.record("setpoint", depth_m=depth_m, pitch_rad=pitch_rad)
        return new

    def _check_setpoint(self, depth_m: float | None, pitch_rad: float | None) -> None:
        if depth_m is not None and not self.depth_min_m <= depth_m <= self.depth_max_m:
            raise InputError(("depth_m",), f"depth_m: {depth_m:g} m is outside the depth limits "
                                           f"[{self.depth_min_m:g}, {self.depth_max_m:.3f}] m")
        if pitch_rad is not None and abs(pitch_rad) > self.pitch_max_rad:
            raise InputError(("pitch_rad",), f"pitch_rad: {pitch_rad:g} rad is outside the vehicle's envelope "
                                             f"+-{self.pitch_max_rad:.3f} rad ({math.degrees(self.pitch_max_rad):.1f} "
                                             "deg the thrusters can hold at depth)")

    def manual(self, cmd: PilotCommand) -> bool:
        """Store the pilot's input; False when it has no effect (e-stop)."""
        cmd.stamp = self.clock()
        self.pilot = cmd
        self.alerts.clear("input_stale")
        return self.mode.active is not Active.estop

    def estop(self) -> Mode:
        prev = self.mode
        new = self.machine.estop()
        self._transition(prev, new)
        return new

    def surface(self) -> Mode:
        prev = self.mode
        if prev.active is Active.surface:
            return prev
        new = self.machine.surface()
        self._transition(prev, new, hold_reference=prev.active is Active.trajectory)
        self.depth.target = self.depth_min_m
        self.pitch.target = 0.0
        self.surfaced = False
        return new

    # --- trajectories ------------------------------------------------------------------
    def start_trajectory(self, id: str) -> TrajectoryRun:
        item = self._stored(id)
        prev = self.mode
        new = self.machine.start_trajectory()
        self._transition(prev, new, hold_reference=prev.active is Active.trajectory)
        first = item.trajectory.points[0]
        self.depth.target, self.pitch.target = first.depth_m, first.pitch_rad
        self.traj = TrajectoryRun(item)
        self._announce(item)
        self.record("trajectory_start", id=item.id, name=item.trajectory.name)
        return self.traj

    def stop_trajectory(self) -> Mode:
        prev = self.mode
        new = self.machine.stop_trajectory()
        self._transition(prev, new, hold_reference=True)
        self.record("trajectory_stop")
        return new

    def _stored(self, id: str) -> StoredTrajectory:
        item = self.store.get(id)
        if item is None:
            raise NotFound(f"no trajectory {id!r}: GET /api/trajectories lists them")
        return item

    def _announce(self, item: StoredTrajectory | None) -> None:
        if self.on_trajectory:
            self.on_trajectory(item.trajectory if item else None)

    # --- controllers and gains ---------------------------------------------------------
    def switch_controller(self, name: str, gains: dict[str, Any] | None) -> Verdict:
        if name not in CONTROLLERS:
            raise InputError(("name",), f"name: unknown controller {name!r}: choose one of {', '.join(CONTROLLERS)}")
        try:
            new = self.bank.make(name, gains)
        except ValidationError as exc:
            raise GainRefused(describe_errors(exc, "gains."), []) from None
        verdict = validate_gain_change(new, gains or {})
        if not verdict.ok:
            raise GainRefused(verdict.errors, verdict.warnings)
        self.mixer.inner = new
        if any(axes_driven(self.mode)):
            self.backend.set_controller(self.mixer, reference=Reference.hold(*self._reference_now()))  # type: ignore[arg-type]
        self.bank.adopt(new, self.t_s)
        self._forget_oscillation()
        self.record("controller", name=name, gains=new.gains.model_dump(mode="json"))
        return verdict

    def validate_gains(self, changes: dict[str, Any]) -> Verdict:
        return validate_gain_change(self.controller, changes)

    def patch_gains(self, changes: dict[str, Any]) -> Verdict:
        verdict = validate_gain_change(self.controller, changes)
        if not verdict.ok:
            raise GainRefused(verdict.errors, verdict.warnings)
        self.controller.set_gains(changes)
        self.bank.gains_changed(self.controller, self.t_s)
        self._forget_oscillation()
        self.record("gains", controller=self.controller.name, changes=changes,
                    gains=self.controller.gains.model_dump(mode="json"), warnings=verdict.warnings)
        return verdict

    def revert_gains(self) -> dict[str, Any]:
        good = self.bank.last_good(self.controller.name)
        if good is None:
            raise Conflict("no gains have held yet for this controller")
        self.controller.set_gains(good)
        self.bank.gains_changed(self.controller, self.t_s)
        self.record("gains_revert", controller=self.controller.name, gains=good)
        return good

    def save_gains(self) -> str:
        path = self.bank.save_profile(self.controller.name)
        self.record("gains_save", controller=self.controller.name, path=str(path))
        return str(path)

    # --- simulated events --------------------------------------------------------------
    def add_impact(self, impact: Impact) -> None:
        self.backend.add_impact(impact)
        self._note_impacts()
        data = impact.model_dump(mode="json")
        self.record("impact", at_s=data.pop("t_s"), **data)

    def add_buoyancy_change(self, change: BuoyancyChange) -> None:
        self.backend.add_buoyancy_change(change)
        data = change.model_dump(mode="json")
        self.record("buoyancy", at_s=data.pop("t_s"), **data)

    def _note_impacts(self) -> None:
        impacts = getattr(self.backend, "impacts", None)
        if self.recorder is not None and impacts is not None:
            self.recorder.update_meta(impacts=[i.model_dump(mode="json") for i in impacts])

    def reset(self, *, seed: int | None, controller: str | None, default_gains: bool,
              trajectory_id: str | None, recorder_factory: Callable[["Vehicle"], Recorder | None]) -> None:
        """A fresh simulated vehicle at t = 0 (as ``acrov run`` starts), optionally flying a plan from t = 0."""
        if not self.backend.simulated:
            raise NotSupported(f"the {self.backend.name} backend cannot be reset")
        name = controller or self.controller.name
        if name not in CONTROLLERS:
            raise InputError(("controller",), f"controller: unknown controller {name!r}: choose one of "
                                              f"{', '.join(CONTROLLERS)}")
        item = self._stored(trajectory_id) if trajectory_id is not None else None
        new = self.bank.make(name, defaults=default_gains)
        self.mixer = AxisMixer(new)
        seed = getattr(self.backend, "seed", 0) if seed is None else seed
        self.backend.reset(seed=seed, controller=self.mixer)  # type: ignore[arg-type]
        self.bank.adopt(new, 0.0)
        self.machine.mode = Mode(Active.trajectory, True, True) if item else Mode()
        for code in ("estop", "surfaced", "saturation"):
            self.alerts.clear(code)
        self._forget_oscillation()
        self.surfaced, self.pilot, self._submerged = False, NEUTRAL, False
        self._last_saturation_t_s = -math.inf
        # A plan started on the fresh vehicle runs from t = 0 with no transition: the very
        # sequence ``acrov run`` computes for this scenario, controller and seed.
        self.traj = TrajectoryRun(item, phase="running", started_t_s=0.0) if item else None
        self._announce(item)
        if self.recorder is not None:
            self.recorder.close()
        self.recorder = recorder_factory(self)
        self._note_impacts()
        self.record("reset", seed=seed, controller=name, default_gains=default_gains, trajectory_id=trajectory_id)

    # --- one control period ------------------------------------------------------------
    def tick(self) -> dict[str, Any]:
        now = self.clock()
        self._housekeeping(now)
        mode = self.mode
        frame = self._step(mode, self._pilot_now(now))
        self.seq += 1
        self._after_step(frame, mode)
        out = self._telemetry(frame, mode)
        self.latest = out
        if self.recorder is not None:
            self.recorder.row(frame, mode.active.value, self.controller.name)
            self.recorder.maybe_flush(now)
        for sink in self.sinks:
            try:
                sink(out)
            except Exception:  # a consumer's bug must never stop the vehicle
                log.exception("telemetry consumer failed")
        return out

    def _pilot_now(self, now: float) -> PilotCommand:
        cmd = self.pilot
        if cmd.neutral:
            return NEUTRAL
        if now - cmd.stamp > self.settings.stale_input_s:
            self.alerts.raise_("input_stale", Severity.info, "pilot input older than "
                               f"{self.settings.stale_input_s:g} s: neutral", t_s=self.t_s)
            self.pilot = NEUTRAL
            return NEUTRAL
        if self.alerts.is_active("heartbeat_lost"):
            return NEUTRAL
        return cmd

    def _horizontal(self, cmd: PilotCommand) -> tuple[float, float, float]:
        if not (cmd.surge or cmd.sway or cmd.yaw):
            return NO_HORIZONTAL
        return cmd.surge * self.full_surge_n, cmd.sway * self.full_surge_n, cmd.yaw * self.full_yaw_nm

    def _step(self, mode: Mode, cmd: PilotCommand) -> Frame:
        active = mode.active
        if active is Active.estop:
            return self.backend.step(reference=None, manual=ZERO, horizontal=NO_HORIZONTAL)
        horizontal = self._horizontal(cmd)
        meas_d, meas_p = self._measured()
        if active is Active.manual or (active is Active.surface and self.surfaced):
            manual = ZERO if active is Active.surface else Wrench(cmd.heave * self.full_heave_n,
                                                                  cmd.pitch * self.full_pitch_nm)
            return self.backend.step(reference=Reference.hold(meas_d, meas_p), manual=manual, horizontal=horizontal)
        self.mixer.override = (None, None)
        if active is Active.auto:
            ref = self._auto_reference(mode, cmd, meas_d, meas_p)
        elif active is Active.trajectory:
            ref = self._trajectory_reference()
        else:
            ref = self._shaped(vmax_depth=self.settings.surface_rate_mps)
        return self.backend.step(reference=ref, manual=None, horizontal=horizontal)

    def _shaped(self, *, vmax_depth: float | None = None) -> Reference:
        dt = self.backend.period_s
        d, dv, da = self.depth.step(dt, vmax=vmax_depth)
        p, pv, pa = self.pitch.step(dt)
        return Reference(d, p, dv, pv, da, pa)

    def _auto_reference(self, mode: Mode, cmd: PilotCommand, meas_d: float, meas_p: float) -> Reference:
        dt = self.backend.period_s
        if mode.auto_depth:  # heave input moves the held depth at up to the slew rate
            self.depth.target = min(self.depth_max_m, max(self.depth_min_m, self.depth.target
                                                          + cmd.heave * self.settings.depth_rate_limit_mps * dt))
            d, dv, da = self.depth.step(dt)
        else:
            d, dv, da = meas_d, 0.0, 0.0
        if mode.auto_pitch:
            self.pitch.target = min(self.pitch_max_rad, max(-self.pitch_max_rad, self.pitch.target
                                                            + cmd.pitch * _PITCH_INPUT_RATE_RADPS * dt))
            p, pv, pa = self.pitch.step(dt)
        else:
            p, pv, pa = meas_p, 0.0, 0.0
        self.mixer.override = (None if mode.auto_depth else cmd.heave * self.full_heave_n,
                               None if mode.auto_pitch else cmd.pitch * self.full_pitch_nm)
        return Reference(d, p, dv, pv, da, pa)

    def _trajectory_reference(self) -> Reference:
        run = self.traj
        assert run is not None
        if run.phase == "transition":
            ref = self._shaped()
            if not (self.depth.settled and self.pitch.settled):
                return ref
            run.phase, run.started_t_s = "running", self.t_s
            self.record("trajectory_running", id=run.item.id)
        assert run.started_t_s is not None
        elapsed = self.t_s - run.started_t_s
        if run.phase == "running" and elapsed >= run.trajectory.duration_s:
            run.phase = "finished"
            self.record("trajectory_finished", id=run.item.id)
        return run.trajectory.reference(elapsed)

    # --- bookkeeping -------------------------------------------------------------------
    def _housekeeping(self, now: float) -> None:
        expired = self.leases.pop_expired()
        if expired is not None:
            self.alerts.raise_("lease_expired", Severity.warning,
                               f"the pilot lease of {expired.client!r} expired (no heartbeat for "
                               f"{self.settings.lease_expiry_s:g} s)", t_s=self.t_s)
        if self.leases.heartbeat_lost():
            self.alerts.raise_("heartbeat_lost", Severity.warning,
                               f"no heartbeat from the pilot's console for {self.settings.heartbeat_timeout_s:g} s: "
                               "manual axes neutral, auto axes holding", t_s=self.t_s)
        else:
            self.alerts.clear("heartbeat_lost")
        if self.alerts.is_active("overrun") and time.monotonic() - self._overrun_wall > _OVERRUN_WINDOW_S:
            self.alerts.clear("overrun")

    def note_overrun(self, late_s: float) -> None:
        """The loop missed a deadline by ``late_s`` of wall time.

        Every overrun is counted; the alert rises on a pattern, not on one scheduling hiccup of a
        busy machine: several within the window, or one longer than a whole period (a stall).
        It clears after a window without any.
        """
        now = time.monotonic()
        self.overruns += 1
        self._overrun_wall = now
        recent = self._recent_overruns
        recent.append(now)
        while recent and now - recent[0] > _OVERRUN_WINDOW_S:
            recent.popleft()
        period_wall_s = self.backend.period_s / max(self.settings.time_scale, 1e-9)
        if len(recent) >= _OVERRUN_ALERT_COUNT or late_s > period_wall_s:
            self.alerts.raise_("overrun", Severity.warning,
                               f"the control loop overran its period {len(recent)} times in "
                               f"{_OVERRUN_WINDOW_S:g} s (last by {late_s * 1e3:.1f} ms; count in GET /api/health)",
                               t_s=self.t_s)

    def lease_acquired(self) -> None:
        self.alerts.clear("lease_expired")

    def _after_step(self, frame: Frame, mode: Mode) -> None:
        t = frame.t_s
        sat = frame.allocation.saturated
        if sat[4] or sat[5]:
            which = " and ".join(str(i + 5) for i in (0, 1) if sat[4 + i])
            self.alerts.raise_("saturation", Severity.warning, f"thruster {which} at its "
                               f"{self.backend.config.thrusters.limit_n:g} N limit", t_s=t)
            self._last_saturation_t_s = t
        elif t - self._last_saturation_t_s > _SATURATION_CLEAR_S:
            self.alerts.clear("saturation")
        depth = frame.sample.depth_m
        if mode.active is Active.surface:
            if not self.surfaced and depth <= self.depth_min_m + _SURFACED_BAND_M:
                self.surfaced = True
                self.alerts.raise_("surfaced", Severity.info, "at the surface: thrusters off", t_s=t)
        elif depth > _SUBMERGED_M and axes_driven(mode)[0]:
            self._submerged = True
            if self.alerts.is_active("surfaced"):
                self.alerts.clear("surfaced")
        elif self._submerged and depth < 0.0 and axes_driven(mode)[0]:
            # Once under, coming back through the surface in auto depth is a failure (Table 8.3's "surfaces").
            self._submerged = False
            self.alerts.raise_("surfaced", Severity.warning, "the vehicle broke the surface under auto depth", t_s=t)
        self._watch_oscillation(frame, mode)
        self.bank.tick(self.controller, t, self.alerts.any_active(FLIGHT_ALERTS))

    def _watch_oscillation(self, frame: Frame, mode: Mode) -> None:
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
                           f"{self.controller.name}: its gains may not suit this vehicle; try pid or l1_ext_sat, "
                           "or lower the gains", t_s=frame.t_s)

    def _forget_oscillation(self) -> None:
        for detector in self._oscillation:
            detector.reset()
        self.alerts.clear("oscillation")

    def _alert_changed(self, kind: str, alert: Alert) -> None:
        self.record("alert", event=kind, **alert.as_dict())
        if kind != "updated":  # saturation comes and goes in normal flight: keep it out of the log
            level = {Severity.critical: logging.WARNING, Severity.warning: logging.INFO}.get(alert.severity,
                                                                                            logging.DEBUG)
            log.log(logging.DEBUG if alert.code == "saturation" else level, "alert %s %s: %s", kind, alert.code,
                    alert.message)

    def _telemetry(self, f: Frame, mode: Mode) -> dict[str, Any]:
        s, tr, r = f.sample, f.truth, f.reference
        drive_d, drive_p = axes_driven(mode)
        run = self.traj
        truth = None
        if self.backend.simulated:
            truth = {"depth_m": tr.depth_m, "pitch_rad": tr.eta[4], "roll_rad": tr.eta[3], "yaw_rad": tr.eta[5],
                     "x_m": tr.eta[0], "y_m": tr.eta[1], "depth_rate_mps": tr.depth_rate_mps,
                     "pitch_rate_radps": tr.pitch_rate_radps, "thrust_n": list(f.thrust_n)}
        if run is not None and run.phase != "transition":
            target_d, target_p = r.depth_m, r.pitch_rad
        else:
            target_d = self.depth.target if drive_d and not self.surfaced else None
            target_p = self.pitch.target if drive_p and not self.surfaced else None
        return {
            "t": f.t_s,
            "wall": time.time(),
            "seq": self.seq,
            "mode": mode.as_dict(),
            "controller": self.controller.name,
            "state": {"depth_m": s.depth_m, "pitch_rad": s.pitch_rad, "roll_rad": s.roll_rad, "yaw_rad": s.yaw_rad,
                      "x_m": s.x_m, "y_m": s.y_m, "depth_rate_mps": s.depth_rate_mps,
                      "pitch_rate_radps": s.pitch_rate_radps},
            "truth": truth,
            "reference": {"depth_m": r.depth_m, "pitch_rad": r.pitch_rad, "depth_rate_mps": r.depth_rate_mps,
                          "pitch_rate_radps": r.pitch_rate_radps, "target_depth_m": target_d,
                          "target_pitch_rad": target_p},
            "thrust_n": f.allocation.thrust_n.tolist(),
            "saturated": f.allocation.saturated.tolist(),
            "applied": {"tau_z_n": f.applied.tau_z_n, "tau_theta_nm": f.applied.tau_theta_nm},
            "estimates": f.internals,
            "trajectory": None if run is None else {
                "id": run.item.id, "name": run.trajectory.name, "phase": run.phase,
                "elapsed_s": 0.0 if run.started_t_s is None else min(f.t_s - run.started_t_s,
                                                                      run.trajectory.duration_s),
                "duration_s": run.trajectory.duration_s, "started_t_s": run.started_t_s},
            "alerts": self.alerts.active(),
        }
