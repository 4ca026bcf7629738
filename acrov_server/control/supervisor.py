"""The supervisor of one vehicle: modes, arming, pilot input, controllers and one control period.

Everything here runs on the control loop's thread only: commands arrive through the loop's
hand-off (:mod:`acrov_server.control.handoff`) and are applied between two periods, whole, so a
command takes effect at the next period (e-stop included) and a refused command changes
nothing. Its parts have one job each: the mode machine (:mod:`.modes`), the stick
(:mod:`.pilot_input`), the references (:mod:`.reference_source`), the alerts it derives
(:mod:`.flight_monitor`) and the frame (:mod:`.telemetry_frame`).

Armed state (ArduSub's): disarmed means thrusters zero whatever the mode. E-STOP latches
(mode ``estop``) and disarms; ``PUT /api/mode {"active": "manual"}`` is the re-arm: it clears
the latch and arms in manual. Arming and re-arming discard the stick's input, and a stick
that is not neutral must return to neutral before it acts.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from acrov_core.controllers.base import Controller
from acrov_core.plant.environment import BuoyancyChange, Impact
from acrov_core.plant.thruster_geometry import axis_reach
from acrov_core.plant.thrusters import vertical_thrusters
from acrov_core.sensing.sensor_faults import SensorFault
from acrov_core.signals import Reference, Wrench
from acrov_core.closed_loop.simulation import Frame
from acrov_core.trajectories import envelope

from .alerts import FLIGHT_ALERTS, Alert, AlertBoard, Severity
from .disk_space import DiskGuard, DiskReading
from .lease import LeaseManager
from acrov_server.backends import Backend, LinkStats, NotSupported
from acrov_server.control.controllers import AxisMixer, ControllerBank
from .refusals import Conflict, InputError, PrearmRefused
from .prearm import CheckResult, LoopInputs, failed, loop_checks
from .failsafes import Action, Failsafes, FailsafeTrigger
from .flight_monitor import FlightMonitor
from .modes import Active, Mode, ModeMachine, axes_driven, latched
from .pilot_input import NEUTRAL, Ignored, PilotCommand, PilotInput
from .recording import Recorder, event_record, recording_row
from .topic_feed import TopicFeed
from .reference_source import ReferenceSource
from acrov_server.settings import Settings
from .store import FlyingPlan
from .telemetry_frame import LeaseState, ModeChangeOut, ModeOut, TelemetryFrame, build_frame
from .validity import frame_validity

__all__ = ["Supervisor", "StateSnapshot", "GainsStamp"]

log = logging.getLogger("acrov.server")

ZERO = Wrench(0.0, 0.0)
NO_HORIZONTAL = (0.0, 0.0, 0.0)
_C45 = math.cos(math.pi / 4)
_SURFACED_BAND_M = 0.02  # the ascent is over when the top of the hull is this close to the surface


@dataclass(frozen=True, slots=True)
class GainsStamp:
    """The gains a validation was run against: an edit applies only if they are still the active ones."""

    controller: str
    gains: Mapping[str, Any]


@dataclass(frozen=True, slots=True)
class StateSnapshot:
    """What the web side may read of the supervisor, published after every period (never mutated)."""

    t_s: float
    seq: int
    mode: ModeOut
    controller: str
    gains: dict[str, Any]
    bank_gains: dict[str, dict[str, Any]]
    last_good: dict[str, dict[str, Any]]
    flying_plan: str | None
    targets: tuple[float | None, float | None]
    run_id: str | None
    recording: bool
    alerts_active: list[dict[str, Any]]
    alerts_history: tuple[dict[str, Any], ...]
    overruns: int
    estop_latency_s: float | None
    estops: int
    sensor_faults: tuple[SensorFault, ...] = ()
    link: LinkStats | None = None
    #: The loop-side pre-dive checks while disarmed (empty while armed).
    prearm: tuple[CheckResult, ...] = ()
    depth_offset_m: float = 0.0


class Supervisor:
    """The operator server's model of one vehicle (see the module docstring)."""

    def __init__(self, settings: Settings, backend: Backend, bank: ControllerBank, controller: Controller[Any], *,
                 scenario: str, leases: LeaseManager, instance_id: str, period_wall_s: float,
                 clock: Callable[[], float] = time.monotonic, wall: Callable[[], float] = time.time) -> None:
        self.settings = settings
        self.backend = backend
        self.bank = bank
        self.scenario = scenario
        self.leases = leases
        self.instance_id = instance_id
        self.clock = clock
        self.wall = wall
        self.mixer = AxisMixer(controller)
        backend.set_controller(self.mixer, reference=None)
        self.machine = ModeMachine()
        self.armed = backend.simulated and not settings.start_disarmed
        self.alerts = AlertBoard(on_change=self._alert_changed)
        cfg = backend.config
        self.envelope = envelope(cfg.vehicle, cfg.thrusters, environment=cfg.environment,
                                 depth_min_m=settings.depth_min_m, depth_max_m=settings.depth_max_m)
        self.refs = ReferenceSource(settings, self.envelope, period_s=backend.period_s, record=self.record)
        vertical = vertical_thrusters(cfg.thrusters)
        limits = tuple((u.reverse_n, u.forward_n) for u in cfg.thrusters.geometry_units)
        self.monitor = FlightMonitor(self.alerts, leases, thrust_limit_n=cfg.thrusters.limit_n,
                                     vertical=vertical, limits_n=limits,
                                     period_wall_s=period_wall_s, lease_expiry_s=settings.lease_expiry_s,
                                     heartbeat_timeout_s=settings.heartbeat_timeout_s,
                                     heartbeat_action=settings.fs_gcs_enable, clock=clock)
        self.pilot = PilotInput(stale_s=settings.stale_input_s)
        self.failsafes = Failsafes(settings, self.alerts, record=self.record, vertical=vertical)
        limit, t = cfg.thrusters.limit_n, cfg.thrusters
        # Full pilot input = what the thrusters give on that axis alone.
        self.full_heave_n, self.full_pitch_nm = t.vertical_pair().reach
        if t.units is None:
            self.full_surge_n = 4.0 * limit * _C45
            self.full_yaw_nm = 4.0 * limit * t.l2_m * _C45
        else:  # a general geometry: the reach on that axis, the others at 0 (both ways: the weaker)
            self.full_surge_n = axis_reach(t.units, 0)
            self.full_yaw_nm = axis_reach(t.units, 5)
        self.surfaced = False
        self.seq = 0
        self.recorder: Recorder | None = None
        #: The data folder's free-space guard (set with the recorder), None without it.
        self.disk_guard: DiskGuard | None = None
        #: The live Foxglove server's feed (``acrov serve --foxglove-port``), None without it.
        self.live: TopicFeed | None = None
        self.on_plan: Callable[[FlyingPlan | None], None] | None = None
        self.estops = 0
        self.estop_latency_s: float | None = None
        self._estop_received: float | None = None
        # Edits made while the E-STOP is latched: allowed (a pilot retunes after a stop, before flying
        # again), and listed by the re-arm's answer, since they fly from the re-arm on.
        self._latched_edits: list[str] = []
        self._targets: tuple[float | None, float | None] = (None, None)
        self._driven = (False, False)
        self._last_bad_t_s = -math.inf  # vehicle time of the last missing or invalid sensor packet
        self._prearm: tuple[CheckResult, ...] = ()
        bank.adopt(controller, backend.t_s)
        for warning in bank.profile_warnings:
            self.alerts.raise_("profile", Severity.warning, warning, t_s=0.0)

    # --- small views -------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return self.machine.mode

    @property
    def controller(self) -> Controller[Any]:
        return self.mixer.inner

    @property
    def t_s(self) -> float:
        return self.backend.t_s

    @property
    def depth_min_m(self) -> float:
        return self.envelope.depth_min_m

    @property
    def depth_max_m(self) -> float:
        return self.envelope.depth_max_m

    @property
    def run_id(self) -> str | None:
        return None if self.recorder is None else self.recorder.run_id

    def held_targets(self) -> tuple[float | None, float | None]:
        """Where the held axes are heading (None for an axis that is not held)."""
        m = self.mode
        return (self.refs.depth.target if m.auto_depth else None, self.refs.pitch.target if m.auto_pitch else None)

    def mode_out(self) -> ModeOut:
        m = self.mode
        return ModeOut(auto_depth=m.auto_depth, auto_pitch=m.auto_pitch, active=m.active, armed=self.armed,
                       vehicle_mode=m.vehicle_mode)

    def _measured(self) -> tuple[float, float]:
        frame = self.backend.last_frame
        return (frame.sample.depth_m, frame.sample.pitch_rad) if frame is not None else (0.0, 0.0)

    def _reference_now(self) -> tuple[float, float]:
        frame = self.backend.last_frame
        return (frame.reference.depth_m, frame.reference.pitch_rad) if frame is not None else self._measured()

    def record(self, kind: str, **data: Any) -> None:
        if self.recorder is not None:
            self.recorder.event(kind, self.t_s, **data)
        if self.live is not None:
            self.live.event(event_record(kind, self.t_s, data))

    # --- mode transitions --------------------------------------------------------------
    def _transition(self, prev: Mode, new: Mode, *, hold_reference: bool = False) -> None:
        """Side effects of a mode change: engage newly driven axes bumplessly, clear latches."""
        before, after = axes_driven(prev), axes_driven(new)
        if hold_reference:  # leaving a plan or re-targeting: hold where the reference is
            self.refs.hold(*self._reference_now())
        self._engage((after[0] and not before[0], after[1] and not before[1]), after)
        if prev.active is Active.trajectory and new.active is not Active.trajectory:
            self.refs.stop()
            self._announce(None)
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
        if (prev.active is Active.vehicle) != (new.active is Active.vehicle):
            # Who flies changes hands: the thrust at the switch, from which the next one starts.
            applied = self.backend.applied
            self.record("handoff", to=new.vehicle_mode or "ours", since=prev.vehicle_mode or "ours",
                        applied_tau_z_n=applied.tau_z_n, applied_tau_theta_nm=applied.tau_theta_nm)

    def _engage(self, fresh: tuple[bool, bool], driven: tuple[bool, bool]) -> None:
        """Axes that start being driven start from the measurement and the thrust applied now (bumpless)."""
        if not any(fresh):
            return
        measured = self._measured()
        if fresh[0]:
            self.refs.depth.reset(measured[0])
        if fresh[1]:
            self.refs.pitch.reset(measured[1])
        ref = Reference.hold(self.refs.depth.pos if driven[0] else measured[0],
                             self.refs.pitch.pos if driven[1] else measured[1])
        self.backend.set_controller(self.mixer, reference=ref)

    def set_mode(self, *, active: Active | None, auto_depth: bool | None,
                 auto_pitch: bool | None, vehicle_mode: str | None = None) -> ModeChangeOut:
        prev = self.mode
        if active is Active.vehicle and vehicle_mode is not None and vehicle_mode not in self.backend.vehicle_modes:
            offered = ", ".join(self.backend.vehicle_modes)
            raise Conflict(f"vehicle_mode '{vehicle_mode}': the {self.backend.name} backend's vehicle "
                           + (f"offers {offered}" if offered else "has no modes of its own (the ardusub backend has)"),
                           code="not_supported")
        if prev.active is Active.estop and active is Active.manual:
            # The re-arm after an e-stop may be under water, a leak or a tilt among the reasons to
            # drive home: only the sensor link is checked (the pre-dive checks are the arm's).
            bad = [r for r in failed(self.prearm_checks()) if r.name == "sensor_link"]
            if bad:
                raise PrearmRefused([r.as_dict() for r in bad])
        new = self.machine.put(active=active, auto_depth=auto_depth, auto_pitch=auto_pitch, vehicle_mode=vehicle_mode)
        if axes_driven(new)[0] and not axes_driven(prev)[0] and self.failsafes.depth_bad:
            self.machine.mode = prev  # refused: nothing changes
            self._require_depth_sensor("auto depth")
        self._transition(prev, new)
        if new != prev:
            self.alerts.clear("vehicle_took_mode")  # the pilot decided who flies
        changed: list[str] = []
        if prev.active is Active.estop and new.active is Active.manual:
            changed, self._latched_edits = self._latched_edits, []
            self._arm(reason="re-arm")
            if changed:
                self.record("rearm", changed_while_latched=changed)
        return ModeChangeOut(**self.mode_out().model_dump(), changed_while_latched=changed)

    def _note_edit(self, what: str) -> None:
        if self.mode.active is Active.estop:
            self._latched_edits.append(what)

    def set_setpoint(self, *, depth_m: float | None, pitch_rad: float | None) -> ModeOut:
        if depth_m is None and pitch_rad is None:
            raise InputError(("depth_m",), "give depth_m, pitch_rad or both")
        self._check_setpoint(depth_m, pitch_rad)
        if depth_m is not None:
            self._require_depth_sensor("a depth setpoint")
        prev = self.mode
        new = self.machine.setpoint(depth=depth_m is not None, pitch=pitch_rad is not None)
        self._transition(prev, new)
        self.refs.set_targets(depth_m, pitch_rad)
        self.record("setpoint", depth_m=depth_m, pitch_rad=pitch_rad)
        return self.mode_out()

    def _check_setpoint(self, depth_m: float | None, pitch_rad: float | None) -> None:
        env = self.envelope
        if depth_m is not None and not env.depth_min_m <= depth_m <= env.depth_max_m:
            raise InputError(("depth_m",), f"depth_m: {depth_m:g} m is outside the depth limits "
                                           f"[{env.depth_min_m:g}, {env.depth_max_m:.3f}] m")
        if pitch_rad is not None and abs(pitch_rad) > env.max_pitch_rad:
            raise InputError(("pitch_rad",), f"pitch_rad: {pitch_rad:g} rad is outside the vehicle's envelope "
                                             f"+-{env.max_pitch_rad:.3f} rad ({math.degrees(env.max_pitch_rad):.1f} "
                                             "deg the thrusters can hold at depth)")

    def manual(self, cmd: PilotCommand) -> Ignored | None:
        """Take the pilot's input; the reason it has no effect, if it has none.

        During an e-stop the input is not kept at all; while disarmed it is kept only as the
        stick's position, which arming checks (a deflected stick may not arm).
        """
        if self.mode.active is Active.estop:
            return Ignored.estop_latched
        if not self.armed:
            self.pilot.latest = cmd
            return Ignored.not_armed
        self.alerts.clear("input_stale")
        return self.pilot.accept(cmd)

    # --- arming and e-stop ---------------------------------------------------------------
    def estop(self, *, received_at: float | None = None) -> ModeOut:
        """Latch the e-stop and disarm: thrusters zero from this period on."""
        prev = self.mode
        new = self.machine.estop()
        self._transition(prev, new)
        self.armed = False
        self.pilot.discard()
        self.estops += 1
        self._estop_received = self.clock() if received_at is None else received_at
        if prev.active is not Active.estop:
            self._latched_edits = []  # a new latch: nothing changed in it yet
        return self.mode_out()

    def arm(self, web_checks: tuple[CheckResult, ...] = (), *, force: bool = False) -> ModeOut:
        """Thrusters may run again: no latched e-stop, the pre-dive checks pass, a neutral stick.

        ``web_checks`` are the checks the web side computed (the validator's, the plan's);
        ``force`` arms past failed checks, on the simulator only, and records which were overridden.
        """
        if self.mode.active is Active.estop:
            raise latched()
        if self.armed:
            return self.mode_out()
        if force and not self.backend.simulated:
            raise Conflict(f"a forced arm is for the simulator only; the {self.backend.name} backend arms when its "
                           "pre-dive checks pass", code="not_supported")
        refusal = self.backend.arm_refusal()  # the vehicle's own (ArduSub's failsafe or pre-arm failure)
        if refusal is not None:
            raise Conflict(f"the vehicle refuses to arm: {refusal}", code="vehicle_refuses_arming")
        results = (*self.prearm_checks(), *web_checks)
        bad = failed(results)
        if bad and not force:
            self.record("arm_refused", checks=[r.as_dict() for r in bad])
            raise PrearmRefused([r.as_dict() for r in bad])
        if not self.pilot.is_neutral(self.clock()):
            raise Conflict("the pilot's stick is not neutral: centre it (or stop sending input) before arming",
                           code="input_not_neutral")
        if bad:
            names = [r.name for r in bad]
            self.alerts.raise_("prearm_forced", Severity.warning, "armed with failed pre-dive checks overridden "
                               f"(simulator): {', '.join(names)}", t_s=self.t_s)
        self._arm(reason="forced" if bad else "arm", overridden=[r.as_dict() for r in bad])
        return self.mode_out()

    def prearm_checks(self) -> list[CheckResult]:
        """The loop-side pre-dive checks now (a few comparisons of what the loop holds)."""
        s = self.settings
        frame = self.backend.last_frame
        guard, recorder = self.disk_guard, self.recorder
        link = self.backend.link_stats()
        inputs = LoopInputs(
            t_s=self.t_s, status=self.backend.sensor_status, last_bad_t_s=self._last_bad_t_s,
            link_lost=self.failsafes.link_lost, sample=None if frame is None else frame.sample,
            depth_offset_m=self.backend.depth_offset_m, simulated=self.backend.simulated,
            power_stage_silent=None if link is None or link.status_age_s is None else self.failsafes.power_stage_silent,
            disk=None if guard is None or recorder is None else guard.last,
            recording_stopped=recorder is not None and recorder.closed and guard is not None
            and guard.last is not None and guard.last.level == "stop",
            wall_s=self.wall())
        return loop_checks(inputs, s.prearm_settings(), link_window_s=s.prearm_link_window_s,
                           depth_tolerance_m=s.prearm_depth_tolerance_m, level_rad=s.prearm_level_rad,
                           still_radps=s.prearm_still_radps)

    def zero_depth(self) -> float:
        """Take the depth read now as the surface's (disarmed only); the new offset [m]."""
        if self.armed:
            raise Conflict("zero the depth at the surface, disarmed: disarm first (POST /api/disarm)",
                           code="conflict")
        status = self.backend.sensor_status
        frame = self.backend.last_frame
        if frame is None or not status.received or not status.depth_ok:
            raise Conflict("the depth sensor gives no valid reading to zero: check the sensor board",
                           code="depth_sensor_failed")
        offset = self.backend.depth_offset_m + frame.sample.depth_m
        limit = self.settings.depth_zero_max_m
        if abs(offset) > limit:
            raise Conflict(f"the depth reads {offset * 100:.1f} cm from the sensor's zero, more than the "
                           f"{limit * 100:g} cm a surface offset may be (depth_zero_max_m): the vehicle is under "
                           "water; zero it at the surface", code="conflict")
        previous = self.backend.depth_offset_m
        self.backend.zero_depth(offset)
        self.record("depth_zero", offset_m=offset, previous_offset_m=previous)
        return offset

    def _arm(self, *, reason: str, overridden: list[dict[str, str]] | None = None) -> None:
        self.armed = True
        self.alerts.clear("vehicle_refused_arming")
        self.pilot.discard()
        driven = axes_driven(self.mode)
        self._engage(driven, driven)  # thrust was zero: every driven axis starts from here
        if overridden:
            self.record("arm", reason=reason, overridden=overridden)
        else:
            self.record("arm", reason=reason)

    def disarm(self) -> ModeOut:
        """Thrusters zero whatever the mode; a plan in flight ends (its clock cannot run without thrust)."""
        if self.mode.active is Active.trajectory:
            prev = self.mode
            self._transition(prev, self.machine.stop_trajectory(), hold_reference=True)
        self.armed = False
        self.pilot.discard()
        self.alerts.clear("prearm_forced")
        self.record("disarm")
        return self.mode_out()

    def _require_armed(self, what: str) -> None:
        if self.mode.active is Active.estop:
            raise latched()
        if not self.armed:
            raise Conflict(f"{what} needs thrust: arm first (POST /api/arm)", code="not_armed")

    def _require_depth_sensor(self, what: str) -> None:
        if self.failsafes.depth_bad:
            raise Conflict(f"{what} needs the depth sensor, which has failed: fly the heave by hand (or disarm to "
                           "float up)", code="depth_sensor_failed")

    def surface(self) -> ModeOut:
        prev = self.mode
        if prev.active is Active.surface:
            return self.mode_out()
        self._require_armed("surfacing")
        self._require_depth_sensor("the controlled ascent")
        self._force_surface()
        return self.mode_out()

    # --- trajectories ------------------------------------------------------------------
    def start_trajectory(self, plan: FlyingPlan) -> ModeOut:
        self._require_armed("flying a trajectory")
        self._require_depth_sensor("flying a trajectory")
        prev = self.mode
        new = self.machine.start_trajectory()
        self._transition(prev, new, hold_reference=prev.active is Active.trajectory)
        self.refs.start(plan)
        self._announce(plan)
        self.record("trajectory_start", id=plan.id, name=plan.name)
        return self.mode_out()

    def stop_trajectory(self) -> ModeOut:
        prev = self.mode
        new = self.machine.stop_trajectory()
        self._transition(prev, new, hold_reference=True)
        self.record("trajectory_stop")
        return self.mode_out()

    def _announce(self, plan: FlyingPlan | None) -> None:
        if self.on_plan is not None:
            self.on_plan(plan)

    # --- controllers and gains -----------------------------------------------------------
    def switch_controller(self, new: Controller[Any]) -> None:
        """Fly ``new`` from the next period, bumplessly (it starts from the thrust applied now)."""
        self.mixer.inner = new
        if any(axes_driven(self.mode)):
            self.backend.set_controller(self.mixer, reference=Reference.hold(*self._reference_now()))
        self.bank.adopt(new, self.t_s)
        self.monitor.forget_oscillation()
        self.record("controller", name=new.name, gains=new.gains.model_dump(mode="json"))
        self._note_edit(f"controller switched to {new.name}")

    def stamp(self) -> GainsStamp:
        return GainsStamp(self.controller.name, self.controller.gains.model_dump(mode="json"))

    def apply_gains(self, changes: Mapping[str, Any], *, checked: GainsStamp, warnings: list[str]) -> None:
        """Apply a change validated against ``checked``; refused if the gains changed since."""
        if self.stamp() != checked:
            raise Conflict("the gains changed while this edit was being checked: check it again", code="gains_changed")
        self.controller.set_gains(dict(changes))
        self.bank.gains_changed(self.controller, self.t_s)
        self.monitor.forget_oscillation()
        self.record("gains", controller=self.controller.name, changes=dict(changes),
                    gains=self.controller.gains.model_dump(mode="json"), warnings=warnings)
        self._note_edit(f"{self.controller.name} gains: " + ", ".join(f"{k}={v}" for k, v in changes.items()))

    def revert_gains(self) -> dict[str, Any]:
        good = self.bank.last_good(self.controller.name)
        if good is None:
            raise Conflict("no gains have held yet for this controller", code="no_good_gains")
        self.controller.set_gains(good)
        self.bank.gains_changed(self.controller, self.t_s)
        self.record("gains_revert", controller=self.controller.name, gains=good)
        self._note_edit(f"{self.controller.name} gains reverted to the last that held")
        return good

    def advise(self, code: str, advice: Mapping[str, Any] | None) -> None:
        """The advisor's ``code`` now (None: it no longer holds): the alert ``advice_<code>``, and its evidence recorded."""
        alert = f"advice_{code}"
        if advice is None:
            if self.alerts.clear(alert):
                self.record("advice_end", code=code)
            return
        self.alerts.raise_(alert, Severity.info, str(advice["message"]), t_s=self.t_s)
        self.record("advice", **advice)

    # --- simulated events --------------------------------------------------------------
    def add_impact(self, impact: Impact) -> None:
        self.backend.add_impact(impact)
        self.note_impacts()
        data = impact.model_dump(mode="json")
        self.record("impact", at_s=data.pop("t_s"), **data)

    def add_sensor_fault(self, fault: SensorFault) -> None:
        self.backend.add_sensor_fault(fault)
        self.record("sensor_fault", fault=fault.kind.value, at_s=fault.start_t_s, duration_s=fault.duration_s)

    def clear_sensor_faults(self) -> int:
        """End every injected sensor fault; how many there were."""
        count = len(self.backend.sensor_faults)
        self.backend.clear_sensor_faults()
        self.record("sensor_faults_cleared", count=count)
        return count

    def add_buoyancy_change(self, change: BuoyancyChange) -> None:
        self.backend.add_buoyancy_change(change)
        data = change.model_dump(mode="json")
        self.record("buoyancy", at_s=data.pop("t_s"), **data)

    def note_impacts(self) -> None:
        impacts = getattr(self.backend, "impacts", None)
        if self.recorder is not None and impacts is not None:
            self.recorder.update_meta(impacts=[i.model_dump(mode="json") for i in impacts])

    def reset(self, *, seed: int | None, controller: Controller[Any], plan: FlyingPlan | None, default_gains: bool,
              recorder_factory: Callable[["Supervisor"], Recorder | None]) -> None:
        """A fresh simulated vehicle at t = 0 (as ``acrov run`` starts), optionally flying a plan from t = 0."""
        if not self.backend.simulated:
            raise NotSupported(f"the {self.backend.name} backend cannot be reset")
        if self.mode.active is Active.estop:
            raise latched()
        if plan is not None and not self.armed:
            raise Conflict("flying a trajectory needs thrust: arm first (POST /api/arm)", code="not_armed")
        self.mixer = AxisMixer(controller)
        seed = getattr(self.backend, "seed", 0) if seed is None else seed
        self.backend.reset(seed=seed, controller=self.mixer)
        self.bank.adopt(controller, 0.0)
        self.machine.mode = Mode(Active.trajectory, True, True) if plan else Mode()
        self.monitor.reset()
        self.failsafes.reset()
        self._last_bad_t_s = -math.inf  # a fresh vehicle: its sensor's past is not this one's
        self.surfaced = False
        self.pilot.latest = NEUTRAL
        # A plan started on the fresh vehicle runs from t = 0 with no transition: the very
        # sequence ``acrov run`` computes for this scenario, controller and seed.
        if plan is not None:
            self.refs.start(plan, at_t_s=0.0)
        else:
            self.refs.stop()
        self._announce(plan)
        if self.recorder is not None:
            self.recorder.close(wait=False)  # its MCAP writer finishes the file on its own thread
        self.recorder = recorder_factory(self)
        self.note_impacts()
        self.record("reset", seed=seed, controller=controller.name, default_gains=default_gains,
                    trajectory_id=None if plan is None else plan.id)

    # --- one control period ------------------------------------------------------------
    def tick(self) -> TelemetryFrame:
        now = self.clock()
        self.monitor.housekeeping(self.t_s)
        cmd, went_stale = self.pilot.now(now)
        if went_stale:
            self.alerts.raise_("input_stale", Severity.info, "pilot input older than "
                               f"{self.settings.stale_input_s:g} s: neutral", t_s=self.t_s)
        if self.monitor.heartbeat_lost:
            cmd = NEUTRAL
        self._act(self.failsafes.before_step(now=now, t_s=self.t_s, armed=self.armed, went_stale=went_stale,
                                             last_input=self.pilot.last_stamp,
                                             heartbeat_lost=self.monitor.heartbeat_lost))
        mode = self.mode
        frame = self._step(mode, cmd)
        if self._estop_received is not None:  # the first period with zero thrust since the e-stop
            self.estop_latency_s, self._estop_received = now - self._estop_received, None
        self.seq += 1
        refused = self.backend.take_arm_refusal()
        if refused is not None and self.armed:
            # The vehicle's own checks said no after ours said yes: the server must not show armed.
            self.armed = False
            self.pilot.discard()
            self.alerts.raise_("vehicle_refused_arming", Severity.warning, f"the vehicle refused to arm: {refused}",
                               t_s=frame.t_s)
            self.record("disarm", reason="vehicle_refused_arming", text=refused)
        taken = self.backend.take_vehicle_mode_change()
        if taken is not None:
            self._follow_vehicle(*taken, t_s=frame.t_s)
        self._watch_ascent(frame, mode)
        self.monitor.after_step(frame, mode, self.controller.name)
        status = self.backend.sensor_status
        # A packet that came and was bad, or none for the sensor failsafe's timeout: a period without
        # a fresh packet (a link's occasional loss) is neither.
        if (status.received and not (status.depth_ok and status.attitude_ok)) or self.failsafes.link_lost:
            self._last_bad_t_s = frame.t_s
        triggered = self.failsafes.after_step(self.backend.sensor_status, frame, now=now,
                                              link=self.backend.link_stats(), controlled=any(axes_driven(mode)),
                                              armed=self.armed)
        self.bank.tick(self.controller, frame.t_s, self.alerts.any_active(FLIGHT_ALERTS))
        out = self._frame(frame, mode)
        values = None
        if self.recorder is not None and not self.recorder.closed:
            values = self.recorder.row(out, driven=self._driven, fresh=self.backend.sensor_status.received)
            self.recorder.maybe_flush(now)
            if self.disk_guard is not None:
                self._watch_disk(self.disk_guard.check(now))
        if self.live is not None:  # the same row, to the live view's thread (one queue put)
            self.live.row(values if values is not None else
                          recording_row(out, driven=self._driven, fresh=self.backend.sensor_status.received))
        # After the frame, so that it tells this period as it ran (its alert already up); the
        # action shows from the next one, when it takes effect.
        self._act(triggered)
        return out

    def _follow_vehicle(self, vehicle_mode: str, why: str, *, t_s: float) -> None:
        """The vehicle changed mode by itself: it flies from the next period, shown, recorded and alerted.

        Our autopilot stops commanding (the ``vehicle`` state: no controller output, the pilot's
        sticks passed to the vehicle's mode), a running plan stops; not while disarmed (the backend
        puts a disarmed vehicle back in MANUAL) nor in e-stop (which disarms it). The pilot takes it
        back with PUT /api/mode, bumplessly from the thrust the vehicle outputs.
        """
        if not self.armed or self.mode.active is Active.estop:
            return
        prev = self.mode
        new = self.machine.follow_vehicle(vehicle_mode)
        self._transition(prev, new)
        self.record("vehicle_mode_taken", vehicle_mode=vehicle_mode, why=why)
        self.alerts.raise_("vehicle_took_mode", Severity.warning,
                           f"the vehicle switched itself to {vehicle_mode.upper()} ({why}): our autopilot stopped "
                           "commanding; take it back with PUT /api/mode", t_s=t_s)
        log.warning("the vehicle switched itself to %s (%s): followed", vehicle_mode.upper(), why)

    def _watch_disk(self, reading: DiskReading | None) -> None:
        """The free-space guard's reading: the ``disk_low`` alert; below the stop level, recording ends."""
        if reading is None:
            return
        guard = self.disk_guard
        assert guard is not None
        if reading.level == "ok":
            self.alerts.clear("disk_low")
            return
        free_mb = reading.free_bytes / 1e6
        if reading.level == "low":
            self.alerts.raise_("disk_low", Severity.warning,
                               f"{free_mb:.0f} MB free for the recordings (recording stops below "
                               f"{guard.stop_free_bytes / 1e6:.0f} MB): delete old recordings or set retention_days "
                               "or retention_gb", t_s=self.t_s)
            return
        self.alerts.raise_("disk_low", Severity.critical,
                           f"{free_mb:.0f} MB free, under {guard.stop_free_bytes / 1e6:.0f} MB: recording stopped "
                           "(the vehicle is still controlled); free space, then restart the session to record",
                           t_s=self.t_s)
        recorder = self.recorder
        if recorder is not None and not recorder.closed:
            recorder.event("recording_stopped", self.t_s, reason="disk_low", free_bytes=reading.free_bytes)
            recorder.update_meta(stopped="disk_low")
            recorder.close(wait=False)  # run.mcap's writer finishes the file on its own thread
            log.warning("recording %s stopped: %.0f MB free on the data folder's disk", recorder.run_id, free_mb)

    def _step(self, mode: Mode, cmd: PilotCommand) -> Frame:
        active = mode.active
        self.backend.set_output(armed=self.armed, estop=active is Active.estop)
        # The vehicle's own mode, with the sticks as they are (neutral when stale); None: ours fly.
        self.backend.set_vehicle_mode(mode.vehicle_mode if active is Active.vehicle else None,
                                      sticks=(cmd.heave, cmd.pitch, cmd.surge, cmd.sway, cmd.yaw))
        self._driven = (False, False)  # recorded: which axes the controller's output drove this period
        if active is Active.estop or not self.armed:
            return self.backend.step(reference=None, manual=ZERO, horizontal=NO_HORIZONTAL)
        if active is Active.vehicle:
            return self.backend.step(reference=Reference.hold(*self._measured()), manual=ZERO,
                                     horizontal=NO_HORIZONTAL)
        horizontal = self._horizontal(cmd)
        measured = self._measured()
        if active is Active.manual or (active is Active.surface and self.surfaced):
            manual = ZERO if active is Active.surface else Wrench(cmd.heave * self.full_heave_n,
                                                                  cmd.pitch * self.full_pitch_nm)
            return self.backend.step(reference=Reference.hold(*measured), manual=manual, horizontal=horizontal)
        self.mixer.override = (None, None)
        self._driven = axes_driven(mode)
        if active is Active.auto:
            ref = self.refs.auto(mode, cmd, measured)
            self.mixer.override = (None if mode.auto_depth else cmd.heave * self.full_heave_n,
                                   None if mode.auto_pitch else cmd.pitch * self.full_pitch_nm)
        elif active is Active.trajectory:
            ref = self.refs.from_plan(self.t_s)
        else:
            ref = self.refs.shaped(vmax_depth=self.settings.surface_rate_mps)
        return self.backend.step(reference=ref, manual=None, horizontal=horizontal)

    def _horizontal(self, cmd: PilotCommand) -> tuple[float, float, float]:
        if not (cmd.surge or cmd.sway or cmd.yaw):
            return NO_HORIZONTAL
        return cmd.surge * self.full_surge_n, cmd.sway * self.full_surge_n, cmd.yaw * self.full_yaw_nm

    def _watch_ascent(self, frame: Frame, mode: Mode) -> None:
        """POST /api/surface is over when the hull's top is at the surface: thrusters off from then on."""
        if mode.active is Active.surface and not self.surfaced \
                and frame.sample.depth_m <= self.depth_min_m + _SURFACED_BAND_M:
            self.surfaced = True
            self.alerts.raise_("surfaced", Severity.info, "at the surface: thrusters off", t_s=frame.t_s)

    def _frame(self, f: Frame, mode: Mode) -> TelemetryFrame:
        lease = self.leases.view()
        run = self.refs.run
        self._targets = self.refs.targets(f.reference, axes_driven(mode), surfaced=self.surfaced)
        link = self.backend.link_stats()
        return build_frame(
            f, wall=self.wall(), seq=self.seq, instance_id=self.instance_id, mode=mode, armed=self.armed,
            lease=None if lease is None else LeaseState.model_construct(client=lease.client, since_s=lease.since_s,
                                                                        expires_s=lease.expires_s),
            controller=self.controller.name, simulated=self.backend.simulated,
            targets=self._targets, trajectory=None if run is None else run.progress(f.t_s),
            alerts=self.alerts.active(), link=link,
            validity=frame_validity(self.backend.sensor_status, link_lost=self.failsafes.link_lost,
                                    power_stage_silent=self.failsafes.power_stage_silent, link=link))

    def note_overrun(self, late_s: float) -> None:
        self.monitor.note_overrun(late_s, self.t_s)
        self.failsafes.note_stall(late_s, self.t_s, self.clock())

    # --- failsafes ---------------------------------------------------------------------
    def _act(self, triggers: list[FailsafeTrigger]) -> None:
        """Do what the failsafes ask (from the next period on: this period's frame is already built)."""
        for trigger in triggers:
            action = trigger.action
            if action is Action.disarm and self.armed:
                self.disarm()
            elif action is Action.surface and self.armed and self.mode.active is not Active.surface:
                if self.failsafes.depth_bad:  # no controlled ascent without a depth: float up
                    self.disarm()
                else:
                    self._force_surface()
            elif action is Action.hold and self.armed:
                self._force_axes(depth=not self.failsafes.depth_bad, pitch=True)
            elif action is Action.manual_depth and axes_driven(self.mode)[0]:
                self._force_axes(depth=False, pitch=axes_driven(self.mode)[1])
            self.failsafes.tell_outcome(trigger, armed=self.armed, surfacing=self.mode.active is Active.surface)

    def _force_surface(self) -> None:
        prev = self.mode
        if prev.active is Active.estop:
            raise latched()
        self._transition(prev, self.machine.surface(), hold_reference=prev.active is Active.trajectory)
        self.refs.set_targets(self.depth_min_m, 0.0)
        self.surfaced = False

    def _force_axes(self, *, depth: bool, pitch: bool) -> None:
        prev = self.mode
        if prev.active is Active.estop:
            return
        new = self.machine.failsafe(depth=depth, pitch=pitch)
        self._transition(prev, new, hold_reference=prev.active in (Active.trajectory, Active.surface))

    def snapshot(self) -> StateSnapshot:
        """What the web side may read after this period (the targets are the period's frame's)."""
        run = self.refs.run
        return StateSnapshot(
            t_s=self.t_s, seq=self.seq, mode=self.mode_out(), controller=self.controller.name,
            gains=self.controller.gains.model_dump(mode="json"), bank_gains=dict(self.bank.gains),
            last_good=dict(self.bank.good), flying_plan=None if run is None else run.plan.id,
            targets=self._targets,
            run_id=None if self.recorder is None else self.recorder.run_id,
            recording=self.recorder is not None and not self.recorder.closed,
            alerts_active=self.alerts.active(), alerts_history=self.alerts.history(),
            overruns=self.monitor.overruns, estop_latency_s=self.estop_latency_s, estops=self.estops,
            sensor_faults=self.backend.sensor_faults, link=self.backend.link_stats(),
            prearm=() if self.armed else tuple(self.prearm_checks()), depth_offset_m=self.backend.depth_offset_m)

    def _alert_changed(self, kind: str, alert: Alert) -> None:
        self.record("alert", event=kind, **alert.as_dict())
        if kind != "updated":  # saturation comes and goes in normal flight: keep it out of the log
            level = {Severity.critical: logging.WARNING, Severity.warning: logging.INFO}.get(alert.severity,
                                                                                            logging.DEBUG)
            log.log(logging.DEBUG if alert.code == "saturation" else level, "alert %s %s: %s", kind, alert.code,
                    alert.message)
