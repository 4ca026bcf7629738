"""A BlueROV2 under ArduSub, flown in MANUAL through MAVLink: the server as the vehicle's ground station.

One :meth:`ArdusubBackend.step` is one control period, as on the other backends: the newest ATTITUDE
and SCALED_PRESSURE2 -> the sample check (age, range, stuck) -> the very
:func:`~acrov_core.closed_loop.simulation.control_period` of ``acrov run`` -> the thrusts our
allocation asks -> each through the plant file's T200 curve to a normalised motor output -> ArduSub's
mixing inverted (:func:`~acrov_core.plant.ardusub_mixer.channels_for_outputs`) -> one
RC_CHANNELS_OVERRIDE. SERVO_OUTPUT_RAW is read back: the thrusts of the PWMs the vehicle outputs are
the frame's ``thrust_n``, and their difference from the asked ones is in the link statistics.

Nothing here waits on the network: the socket is read by :class:`~.ardusub_link.VehicleLink`'s thread.
Arming follows the supervisor's armed state (COMMAND_LONG, at most once a second while it differs);
disarmed or in e-stop the override is neutral every period and a disarm is sent until the vehicle's
HEARTBEAT says it is disarmed.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from acrov_core.closed_loop.plant_outputs import TrueState
from acrov_core.closed_loop.simulation import Frame, SimConfig, control_period
from acrov_core.controllers.base import ControlLaw
from acrov_core.errors import UserError
from acrov_core.plant import ardusub_mixer as mixer
from acrov_core.plant.kinematics import euler_rates
from acrov_core.plant.thrusters import allocation_matrix
from acrov_core.sensing.sample_check import SampleCheck, SensorStatus
from acrov_core.sensing.sensors import DepthRateEstimator, alpha_beta_gains
from acrov_core.signals import Reference, SensorSample, Wrench

from .ardusub_link import VehicleLink
from .base import Backend
from .link import LinkStats

__all__ = ["ARDUSUB_MODE_NAMES", "ArdusubBackend", "DEFAULT_VEHICLE_URL", "DEPTH_SOURCES", "ardusub_mode_name",
           "ardusub_mode_number", "STREAMS", "VEHICLE_MODE_NUMBERS", "default_vehicle_url"]

DEFAULT_VEHICLE_URL = "udpin:0.0.0.0:14550"
#: BlueOS routes the vehicle's MAVLink to the topside computer's UDP port 14550.
VEHICLE_PORT = 14550


def default_vehicle_url(host: str) -> str:
    """``--vehicle``'s default: listen on the server's own ``--host`` (its exposure rule), port 14550.

    Loop-back by default, as the web server: nothing listens on the network unless the operator
    says so, with ``--host`` (``0.0.0.0``: BlueOS' routing reaches it) or ``--vehicle udpin:ADDRESS:PORT``.
    """
    return f"udpin:[{host}]:{VEHICLE_PORT}" if ":" in host else f"udpin:{host}:{VEHICLE_PORT}"
#: Requested by SET_MESSAGE_INTERVAL: (message, at the loop rate?) - the others once a second.
STREAMS = ((mavlink2.MAVLINK_MSG_ID_ATTITUDE, True), (mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2, True),
           (mavlink2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, True), (mavlink2.MAVLINK_MSG_ID_SYS_STATUS, False),
           (mavlink2.MAVLINK_MSG_ID_VFR_HUD, False))
_READ_PARAMS = ("BARO_SPEC_GRAV", "BARO2_GND_PRESS", "ACRO_YAW_P", "FS_GCS_ENABLE", "FS_PILOT_INPUT",
                "FRAME_CONFIG", *(f"MOT_{i}_DIRECTION" for i in range(1, 9)))
_HEARTBEAT_LOST_S = 3.0   # no vehicle HEARTBEAT this long (wall clock): every sample counts as missing
_ARM_RETRY_S = 1.0
_PRESSURE_MISSES = 3      # periods in a row without a new SCALED_PRESSURE2 before the depth counts as failed
_FORCE_DISARM = 21196.0   # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm whatever the vehicle's state
_WATER_PA_PER_M = 9800.0  # AP_Baro: the depth ArduSub itself computes, (p - p_ground) / 9800 / BARO_SPEC_GRAV
_MANUAL, _STABILIZE, _ALT_HOLD = 19, 0, 2
#: Our names of the vehicle modes offered, and their ArduSub numbers (ArduSub/mode.h Mode::Number).
VEHICLE_MODE_NUMBERS = {"alt_hold": _ALT_HOLD, "stabilize": _STABILIZE}
#: Every ArduSub mode by number (ArduSub/mode.h ``Mode::Number``), by our name: the vehicle may enter
#: any of them by itself (its failsafes, a joystick's mode button), and the server follows it there.
ARDUSUB_MODE_NAMES = {0: "stabilize", 1: "acro", 2: "alt_hold", 3: "auto", 4: "guided", 7: "circle", 9: "surface",
                      16: "poshold", 19: "manual", 20: "motor_detect", 21: "surftrak"}


def ardusub_mode_name(number: int) -> str:
    """Our name of ArduSub's mode ``number`` (``mode_N`` for a number mode.h does not have)."""
    return ARDUSUB_MODE_NAMES.get(number, f"mode_{number}")


_MODE_NUMBERS = {name: number for number, name in ARDUSUB_MODE_NAMES.items()}


def ardusub_mode_number(name: str) -> int | None:
    """ArduSub's number of our mode ``name`` (:func:`ardusub_mode_name`'s inverse; None if it is none)."""
    number = _MODE_NUMBERS.get(name)
    if number is None and name.startswith("mode_") and name[5:].isdigit():
        return int(name[5:])
    return number


_DEPTH_WAIT_S = 2.0       # vehicle time to wait for each depth source before trying the next
#: Where the depth may come from, in order of preference (:func:`_depth_source`).
DEPTH_SOURCES = ("SCALED_PRESSURE2", "VFR_HUD", "GLOBAL_POSITION_INT")
_LEAK_TEXT_S = 25.0       # "Leak Detected" comes every 20 s while the leak lasts (failsafe_leak_check)
#: Periods of our thrust whose mean ALT_HOLD starts from (2 s at 10 Hz): a hold that limit-cycles in
#: the T200 dead band passes on the thrust that held the vehicle, not one period's swing.
_HANDOFF_MEAN_PERIODS = 20
_MODE_RETRY_S = 0.2       # DO_SET_MODE again if the vehicle's HEARTBEAT does not show the mode after this long


def _expect_vehicle(link: VehicleLink, timeout_s: float) -> None:
    """Wait for the vehicle's HEARTBEAT; a :class:`UserError` for silence or anything but an ArduSub sub."""
    if not link.wait_for("HEARTBEAT", 0, timeout_s):
        raise UserError(f"--vehicle {link.url}: no HEARTBEAT in {timeout_s:g} s (is the vehicle on, and BlueOS "
                        "routing MAVLink to this address?)")
    hb = link.latest("HEARTBEAT")
    assert hb is not None
    msg = hb.msg
    if msg.autopilot != mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA or msg.type != mavlink2.MAV_TYPE_SUBMARINE:
        raise UserError(f"--vehicle {link.url}: the vehicle is autopilot {msg.autopilot}, type {msg.type}; the "
                        "ardusub backend flies ArduSub only (autopilot 3 ARDUPILOTMEGA, type 12 SUBMARINE)")


def _depth_source(link: VehicleLink, period_us: float, wait_s: float) -> str:
    """The first of :data:`DEPTH_SOURCES` that arrives within ``wait_s`` (wall) each, asked at the loop rate.

    SCALED_PRESSURE2 is the Bar30 itself; without it (no external sensor on the second baro, or a
    router that drops it) the depth ArduSub's EKF gives: VFR_HUD's ``alt``, else GLOBAL_POSITION_INT's
    ``relative_alt``. A :class:`UserError` if none arrives: there is no depth to hold.
    """
    for i, name in enumerate(DEPTH_SOURCES):
        if i:  # SCALED_PRESSURE2 is asked with the streams already
            link.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(mavlink2, f"MAVLINK_MSG_ID_{name}"),
                         period_us)
        if link.wait_for(name, 0, wait_s):
            return name
    raise UserError(f"--vehicle {link.url}: no depth arrives: neither {', '.join(DEPTH_SOURCES[:-1])} nor "
                    f"{DEPTH_SOURCES[-1]} came after SET_MESSAGE_INTERVAL (is a depth sensor connected?)")


class ArdusubBackend(Backend):
    """The vehicle behind ArduSub (see the module docstring).

    Parameters
    ----------
    config : SimConfig
        The plant file's vehicle (eight thrusters with curves, ArduSub's motor order).
    controller : ControlLaw
        The depth-pitch controller.
    link : VehicleLink
        The MAVLink connection (started, the vehicle's HEARTBEAT seen: :meth:`open`).
    params : dict
        The vehicle parameters read at start (BARO_SPEC_GRAV, BARO2_GND_PRESS, ACRO_YAW_P, MOT_n_DIRECTION).
    stuck_s : float
        A depth repeated this long (vehicle time) is a frozen sensor [s].
    """

    name = "ardusub"
    simulated = False
    paced = True
    vehicle_modes = tuple(VEHICLE_MODE_NUMBERS)

    def __init__(self, config: SimConfig, controller: ControlLaw, *, link: VehicleLink, params: dict[str, float],
                 stuck_s: float = 2.0, clock: Callable[[], float] = time.perf_counter) -> None:
        units = config.thrusters.geometry_units
        if len(units) != 8 or any(u.curve is None for u in units):
            raise UserError("--backend ardusub needs a plant with eight thrusters with thrust curves in ArduSub's "
                            "vectored-6DOF order (--plant bluerov2-heavy)")
        self._config = config
        self.controller: ControlLaw | None = controller
        self.link = link
        self.clock = clock
        self.pair = config.thrusters.vertical_pair()
        self.specific_gravity = params.get("BARO_SPEC_GRAV", 1.0) or 1.0
        self.ground_pa = params.get("BARO2_GND_PRESS", 101325.0) or 101325.0
        self.acro_yaw_p = params.get("ACRO_YAW_P", mixer.ACRO_YAW_P_DEFAULT)
        self.direction = [params.get(f"MOT_{i}_DIRECTION", 1.0) or 1.0 for i in range(1, 9)]
        self.estimator = self._fresh_estimator()
        self.check = SampleCheck(depth_limits_m=(-0.5, config.environment.pool_depth_m + 0.5), stuck_s=stuck_s)
        self._t = 0.0
        self._steps = 0
        self._applied = Wrench(0.0, 0.0)
        self._last_frame: Frame | None = None
        self._last_sample: SensorSample | None = None
        self._seen_attitude = 0
        self._seen_pressure = 0
        self._pressure_missed = 0
        self._depth_m: float | None = None
        self._output = (False, False)
        self._last_arm_cmd = -1e9
        self._acks_seen_s = -1e9
        self._refused: str | None = None
        self.channels_us: tuple[int, ...] = (1500,) * 6
        self.expected_pwm_us: list[int] = [1500] * 8
        self.thrust_error_n: float | None = None
        self.overrides_sent = 0
        self.stale_periods = 0
        self.sample_age_s: float | None = None
        self.fresh = False
        self._good_arrivals: deque[float] = deque(maxlen=20)
        self._last_good_arrival: float | None = None
        #: (when sent, wall time from the ATTITUDE's arrival to the override that answers it) [s].
        self.latencies_s: deque[tuple[float, float]] = deque(maxlen=4_000)
        self.link_stats_now = LinkStats()
        #: Where the depth comes from: SCALED_PRESSURE2 (the Bar30), else VFR_HUD (-alt, ArduSub's estimate),
        #: else GLOBAL_POSITION_INT (-relative_alt, the same estimate in mm).
        self.depth_source = "SCALED_PRESSURE2"
        self._wrench_rows = allocation_matrix(config.thrusters)[[2, 4]]  # heave [N] and pitch [N m] of the thrusts
        self._want_mode: str | None = None
        self._sticks = (0.0, 0.0, 0.0, 0.0, 0.0)
        self._mode_sent: tuple[int, float] | None = None  # the last DO_SET_MODE (number, when)
        self._mode_goal, self._mode_confirmed = _MANUAL, False  # the mode we asked, and whether the vehicle showed it
        self._mode_from: int | None = None  # the vehicle's mode when we asked it (None: not known yet)
        self._primed_at: int | None = None  # the step STABILIZE was seen on the way to ALT_HOLD
        self._taken: tuple[str, str] | None = None  # a mode the vehicle entered by itself, not yet taken
        #: The hand-offs, newest last: (vehicle time [s], to, heave [N] and pitch [N m] of the thrusts before).
        self.handoffs: deque[tuple[float, str, float, float]] = deque(maxlen=50)
        self._recent_thrust_n: deque[list[float]] = deque(maxlen=_HANDOFF_MEAN_PERIODS)  # ours, while we fly

    @classmethod
    def open(cls, config: SimConfig, controller: ControlLaw, *, url: str = DEFAULT_VEHICLE_URL,
             wait_s: float = 10.0, stuck_s: float = 2.0, time_scale: float = 1.0) -> "ArdusubBackend":
        """Connect, check the vehicle, read its parameters, ask its streams, MANUAL, disarmed.

        ``time_scale`` is the vehicle's seconds per wall second (1 for a real one): the GCS
        HEARTBEAT goes at 1 Hz of its time.
        """
        link = VehicleLink(url, heartbeat_s=1.0 / max(time_scale, 1e-3))
        link.start()
        try:
            _expect_vehicle(link, wait_s)
            params = cls._read_params(link, wait_s)
            period_us = config.control_period_s * 1e6
            for mid, fast in STREAMS:
                link.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mid, period_us if fast else 1e6)
            link.command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 19)
            link.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, _FORCE_DISARM)
            if not link.wait_for("ATTITUDE", link.count("ATTITUDE"), wait_s):
                raise UserError(f"--vehicle {url}: the vehicle sends no ATTITUDE after SET_MESSAGE_INTERVAL")
            source = _depth_source(link, period_us, _DEPTH_WAIT_S / max(time_scale, 1e-3))
            backend = cls(config, controller, link=link, params=params, stuck_s=stuck_s)
            backend.depth_source = source
            return backend
        except Exception:
            link.close()
            raise

    @staticmethod
    def _read_params(link: VehicleLink, wait_s: float) -> dict[str, float]:
        deadline = time.monotonic() + wait_s
        for name in _READ_PARAMS:
            link.send(mavlink2.MAVLink_param_request_read_message(link.target, 1, name.encode(), -1))
        while time.monotonic() < deadline and not all(n in link.params for n in _READ_PARAMS[:3]):
            time.sleep(0.01)
        frame = link.params.get("FRAME_CONFIG")
        if frame is not None and int(frame) != 2:
            raise UserError(f"--vehicle {link.url}: FRAME_CONFIG is {int(frame)}; the ardusub backend inverts the "
                            "vectored-6DOF mix (FRAME_CONFIG 2, the BlueROV2 Heavy)")
        return dict(link.params)

    # --- the Backend interface ------------------------------------------------------------
    @property
    def config(self) -> SimConfig:
        return self._config

    @property
    def t_s(self) -> float:
        return self._t

    @property
    def applied(self) -> Wrench:
        return self._applied

    @property
    def last_frame(self) -> Frame | None:
        return self._last_frame

    @property
    def sensor_status(self) -> SensorStatus:
        return self.check.status

    def link_stats(self) -> LinkStats | None:
        return self.link_stats_now

    def set_output(self, *, armed: bool, estop: bool) -> None:
        self._output = (armed, estop)

    def set_vehicle_mode(self, name: str | None, *, sticks: tuple[float, float, float, float, float]) -> None:
        if name != self._want_mode:
            heave, pitch = self._commanded_wrench()
            self.handoffs.append((self._t, name or "ours", heave, pitch))
            self._primed_at = None
        self._want_mode = name
        self._sticks = sticks

    def vehicle_mode(self) -> int | None:
        """The mode the vehicle's newest HEARTBEAT reports (ArduSub's number), None before one."""
        hb = self.link.latest("HEARTBEAT")
        return None if hb is None else int(hb.msg.custom_mode)

    def _fresh_estimator(self) -> DepthRateEstimator:
        p = self._config.sensors
        return DepthRateEstimator(*alpha_beta_gains(p.depth_rate_accel_std_mps2, p.depth_noise_m, p.period_s),
                                  p.period_s)

    def restart_estimate(self) -> None:
        """Forget the depth rate's past: the next depth starts the estimate afresh, as at the start.

        For a vehicle put back under the link (an emulator's reset to its start): the depths before
        are another place's, and the jump would read as a rate.
        """
        self.estimator = self._fresh_estimator()

    @property
    def seen_attitude(self) -> int:
        """The link's count of the last ATTITUDE a period took (a newer one is the next period's sample)."""
        return self._seen_attitude

    def wait_for_sample(self, timeout_s: float) -> bool:
        return self.link.wait_for("ATTITUDE", self._seen_attitude, timeout_s)

    def set_controller(self, controller: ControlLaw, *, reference: Reference | None) -> None:
        if self._last_sample is not None:
            controller.engage(self._last_sample, self._applied, reference)
        self.controller = controller

    def close(self) -> None:
        self.link.close()

    def latencies_ms(self, window_s: float | None = None) -> list[float]:
        recent = list(self.latencies_s)
        if window_s is not None and recent:
            recent = [x for x in recent if x[0] >= recent[-1][0] - window_s]
        return [lat * 1e3 for _, lat in recent]

    # --- the vehicle's own state ----------------------------------------------------------
    def vehicle_armed(self) -> bool | None:
        hb = self.link.latest("HEARTBEAT")
        return None if hb is None else bool(hb.msg.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)

    def _heartbeat_fresh(self) -> bool:
        hb = self.link.latest("HEARTBEAT")
        return hb is not None and self.clock() - hb.arrival_s < _HEARTBEAT_LOST_S

    def last_text(self, prefix: str = "") -> str | None:
        for _, _, text in reversed(self.link.texts):
            if text.startswith(prefix):
                return text
        return None

    def arm_refusal(self) -> str | None:
        """The vehicle's failsafe (HEARTBEAT MAV_STATE_CRITICAL) or failing pre-arm checks (SYS_STATUS), with its text."""
        hb, sys = self.link.latest("HEARTBEAT"), self.link.latest("SYS_STATUS")
        if hb is not None and hb.msg.system_status in (mavlink2.MAV_STATE_CRITICAL, mavlink2.MAV_STATE_EMERGENCY):
            return f"it reports a failsafe ({self.last_text() or 'no text'})"
        if sys is not None and sys.msg.onboard_control_sensors_present & mavlink2.MAV_SYS_STATUS_PREARM_CHECK \
                and not sys.msg.onboard_control_sensors_health & mavlink2.MAV_SYS_STATUS_PREARM_CHECK:
            return f"its pre-arm checks fail ({self.last_text('PreArm:') or 'no PreArm text yet'})"
        return None

    def take_vehicle_mode_change(self) -> tuple[str, str] | None:
        taken, self._taken = self._taken, None
        return taken

    def _watch_vehicle_mode(self) -> None:
        """A mode the vehicle shows that it did not get from us: its own change.

        Neither the mode we last asked nor, until the vehicle showed that one, the mode it was in
        when we asked (the way there). Followed, not fought: the mode it took becomes the one we
        expect (nothing is sent to undo it), until the pilot hands it back.
        """
        mode = self.vehicle_mode()
        if mode is None or mode == self._mode_goal or \
                (not self._mode_confirmed and self._mode_from in (None, mode)):
            return  # where we asked, or still where it was when we asked (on the way; None: not known)
        before = ardusub_mode_name(self._mode_goal)
        self._mode_goal, self._mode_confirmed, self._mode_sent = mode, True, None
        self._taken = (ardusub_mode_name(mode), f"from {before.upper()}: {self.last_text() or 'no text from it'}")

    def take_arm_refusal(self) -> str | None:
        """An arm command the vehicle answered with anything but ACCEPTED since the last call (its text), once."""
        refused, self._refused = self._refused, None
        for at, command, result in list(self.link.acks):
            if at > self._acks_seen_s and command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM and \
                    at >= self._last_arm_cmd and result != mavlink2.MAV_RESULT_ACCEPTED:
                refused = self.last_text("PreArm:") or f"MAV_RESULT {result}"
            self._acks_seen_s = max(self._acks_seen_s, at)
        return refused

    # --- one period -----------------------------------------------------------------------
    def step(self, *, reference: Reference | None, manual: Wrench | None,
             horizontal: tuple[float, float, float]) -> Frame:
        """One period: the newest samples, the controller, one RC override (never waits)."""
        att = self.link.latest("ATTITUDE")
        arrival = att.arrival_s if att is not None else None
        sample = self._sample()
        self._last_sample = sample
        if reference is None:
            reference = Reference.hold(0.0, 0.0) if self._last_frame is None else self._last_frame.reference
        out = control_period(self.controller, sample, reference, manual=manual, horizontal=horizontal,
                             thrusters=self._config.thrusters, pair=self.pair)
        asked = out.allocation.thrust_n.tolist()
        self._watch_vehicle_mode()
        theirs = self._flying_theirs()
        self._drive(asked, arrival if self.fresh else None)
        commanded = self._commanded_thrust(asked)
        if theirs:
            # The vehicle's own controller flies: what it outputs is the applied wrench, from which ours
            # starts again (bumpless), and there is no asked thrust to compare it with.
            self._applied = Wrench(*self._commanded_wrench(commanded))
            self.thrust_error_n = None
            wrench = applied = self._applied
        else:
            self._applied = out.applied
            self.thrust_error_n = max(abs(a - c) for a, c in zip(asked, commanded))
            wrench, applied = out.wrench, out.applied
        mode = self.vehicle_mode()
        frame = Frame(t_s=self._t, sample=sample, truth=self._measured_state(sample), reference=reference,
                      wrench=wrench, applied=applied, allocation=out.allocation, thrust_n=commanded,
                      internals={**out.internals, "ardusub_thrust_error_n": self.thrust_error_n or 0.0,
                                 "ardusub_mode": float(-1 if mode is None else mode)})
        self._last_frame = frame
        self.link_stats_now = self._stats()
        self._steps += 1
        self._t = self._steps * self.period_s
        return frame

    def _sample(self) -> SensorSample:
        """The newest ATTITUDE and depth through the sample check (none new, or no HEARTBEAT: missing)."""
        att, press = self.link.latest("ATTITUDE"), self.link.latest(self.depth_source)
        t = self._t
        new = att is not None and att.count > self._seen_attitude and self._heartbeat_fresh()
        self.fresh = new
        if att is not None:
            self.sample_age_s = self.clock() - att.arrival_s
        if not new or att is None:
            self.stale_periods += 1
            self.estimator.update(None)
            return self.check.admit(None, t)
        self._seen_attitude = att.count
        m = att.msg
        new_depth = press is not None and press.count > self._seen_pressure
        if press is not None and new_depth:
            self._seen_pressure = press.count
            self._pressure_missed = 0
            self._depth_m = self._depth_of(press.msg)
        else:
            self._pressure_missed += 1
        # The two streams are separate messages: a pressure a period late holds the last depth; only
        # _PRESSURE_MISSES periods in a row without one make the depth failed.
        depth_fault = self._depth_m is None or self._pressure_missed >= _PRESSURE_MISSES
        depth = math.nan if self._depth_m is None else self._depth_m
        rate = self.estimator.update(depth if new_depth else None)
        droll, dpitch, dyaw = euler_rates(m.roll, m.pitch, m.rollspeed, m.pitchspeed, m.yawspeed)
        raw = SensorSample(t_s=t, depth_m=depth if not depth_fault else 0.0, roll_rad=m.roll, pitch_rad=m.pitch,
                           yaw_rad=m.yaw, depth_rate_mps=rate, roll_rate_radps=droll, pitch_rate_radps=dpitch,
                           yaw_rate_radps=dyaw, depth_fault=depth_fault, leak=self._leak())
        checked = self.check.admit(raw, t)
        if self.check.status.attitude_ok:
            self._last_good_arrival = att.arrival_s
            self._good_arrivals.append(att.arrival_s)
        return checked

    def _depth_of(self, msg: object) -> float:
        """The depth [m] a depth message says: SCALED_PRESSURE2's pressure as ArduSub converts it, VFR_HUD's
        -alt [m], or GLOBAL_POSITION_INT's -relative_alt [mm up from home, ArduSub's ``get_alt_rel``]."""
        if self.depth_source == "VFR_HUD":
            return -float(getattr(msg, "alt"))
        if self.depth_source == "GLOBAL_POSITION_INT":
            return -float(getattr(msg, "relative_alt")) / 1000.0
        return (float(getattr(msg, "press_abs")) * 100.0 - self.ground_pa) / (_WATER_PA_PER_M * self.specific_gravity)

    def _leak(self) -> bool:
        """ArduSub's leak detector, as it tells a ground station: "Leak Detected" (failsafe_leak_check repeats
        it every 20 s while the leak lasts) with the HEARTBEAT's MAV_STATE_CRITICAL; our ``leak`` row acts on it."""
        hb = self.link.latest("HEARTBEAT")
        if hb is None or hb.msg.system_status != mavlink2.MAV_STATE_CRITICAL:
            return False
        now = self.clock()
        return any(text == "Leak Detected" and now - at < _LEAK_TEXT_S for at, _, text in self.link.texts)

    def _outputs_for(self, thrust_n: list[float]) -> list[float]:
        """Each asked thrust [N] as the motor output u in [-1, 1] that the T200 curve gives it for."""
        out = []
        for unit, f, d in zip(self._config.thrusters.geometry_units, thrust_n, self.direction):
            u = mixer.output_for_thrust(unit.curve, f) if unit.curve is not None else 0.0
            out.append(u * d)  # MOT_n_DIRECTION: the mixer multiplies by it, so the inverse does too
        return out

    def _flying_theirs(self) -> bool:
        """The pilot handed the vehicle to its own mode (armed, no e-stop)."""
        armed, estop = self._output
        return self._want_mode is not None and armed and not estop

    def _commanded_wrench(self, thrust_n: list[float] | None = None) -> tuple[float, float]:
        """Heave [N] and pitch moment [N m] of the thrusts the vehicle outputs (SERVO_OUTPUT_RAW)."""
        f = thrust_n if thrust_n is not None else self._commanded_thrust([0.0] * 8)
        heave, pitch = self._wrench_rows @ f
        return float(heave), float(pitch)

    def _ask_mode(self, number: int, now: float) -> None:
        """DO_SET_MODE ``number`` until the vehicle's HEARTBEAT shows it once (again after :data:`_MODE_RETRY_S`).

        Asked once per change of ours: a mode the vehicle enters on its own afterwards (its GCS or leak
        failsafe holding depth or surfacing) is not fought; the next hand-off asks again.
        """
        if self._mode_goal != number:
            self._mode_from = self.vehicle_mode()
            self._mode_goal, self._mode_confirmed, self._mode_sent = number, False, None
        if self._mode_confirmed:
            return
        if self.vehicle_mode() == number:
            self._mode_confirmed = True
            return
        if self._mode_sent is None or now - self._mode_sent[1] >= _MODE_RETRY_S:
            self._mode_sent = (number, now)
            self.link.command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)

    def _vehicle_channels(self, ours: tuple[int, ...], now: float) -> tuple[int, ...]:
        """The override while the vehicle's own mode flies, and the mode changes that lead there.

        ALT_HOLD starts its depth hold's integrator from the attitude controller's last throttle
        (AC_PosControl ``init_U_controller``), which MANUAL never sets: the way there is through
        STABILIZE, with the throttle channel of our mean thrust over the last 2 s, for at least one
        period after the vehicle reports it, so that ALT_HOLD starts from the thrust that held the
        vehicle (a hold in the T200 dead band swings about it from period to period).
        """
        target = ardusub_mode_number(self._want_mode or "stabilize")
        if target is None:
            target = _STABILIZE
        mode = self.vehicle_mode()
        heave, pitch, surge, sway, yaw = self._sticks
        sticks = tuple(int(round(1500 + 400 * max(-1.0, min(1.0, v)))) for v in (pitch, 0.0, -heave, yaw, surge, sway))
        if mode == target:
            self._recent_thrust_n.clear()  # handed over: a later hand-off starts from our thrust after this one
            return sticks
        if target == _ALT_HOLD and mode != _STABILIZE and self._primed_at is None:
            self._ask_mode(_STABILIZE, now)
            return self._primer(ours)
        if target == _ALT_HOLD and mode == _STABILIZE:
            if self._primed_at is None:
                self._primed_at = self._steps
            if self._steps - self._primed_at < 1:
                return self._primer(ours)
        self._ask_mode(target, now)
        return sticks if target != _ALT_HOLD else (1500, 1500, 1500, 1500, 1500, 1500)

    def _primer(self, last: tuple[int, ...]) -> tuple[int, ...]:
        """STABILIZE's override on the way to ALT_HOLD: the throttle, forward and lateral channels of our
        mean thrust over the last periods we flew (``last``'s before any), the attitude sticks centred."""
        held = last
        if self._recent_thrust_n:
            mean = [math.fsum(unit) / len(self._recent_thrust_n) for unit in zip(*self._recent_thrust_n)]
            held = mixer.channels_for_outputs(self._outputs_for(mean), acro_yaw_p=self.acro_yaw_p)
        return (1500, 1500, held[2], 1500, held[4], held[5])

    def _drive(self, thrust_n: list[float], arrival: float | None) -> None:
        armed, estop = self._output
        want = armed and not estop
        vehicle_armed = self.vehicle_armed()
        now = self.clock()
        if want and self._taken is not None:
            # The vehicle took a mode of its own this period: none of ours any more, and nothing that
            # undoes it; neutral sticks until the supervisor follows it (the next period).
            self.channels_us = (1500,) * 6
        elif want and self._want_mode is not None:
            self.channels_us = self._vehicle_channels(self.channels_us, now)
        elif want:
            self._ask_mode(_MANUAL, now)
            self.channels_us = mixer.channels_for_outputs(self._outputs_for(thrust_n), acro_yaw_p=self.acro_yaw_p)
            self._recent_thrust_n.append(list(thrust_n))
        if want:
            if vehicle_armed is False:
                refusal = self.arm_refusal()
                if refusal is not None:
                    self._refused = refusal  # not asked: the vehicle says it would refuse (the supervisor disarms)
                elif now - self._last_arm_cmd >= _ARM_RETRY_S:
                    self._last_arm_cmd = now
                    self.link.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        else:
            self._ask_mode(_MANUAL, now)
            self.channels_us = (1500,) * 6
            self._recent_thrust_n.clear()
            if vehicle_armed is not False or now - self._last_arm_cmd < 2 * _ARM_RETRY_S:
                # Every period until its HEARTBEAT says disarmed (and just after an arm we sent, in case it lands late).
                self.link.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, _FORCE_DISARM if estop else 0.0)
        c = self.channels_us
        # Channels 7 and 8 (camera pan and tilt): UINT16_MAX leaves them to the vehicle.
        if self.link.send(mavlink2.MAVLink_rc_channels_override_message(self.link.target, 1, *c, 65535, 65535)):
            self.overrides_sent += 1
            if arrival is not None:
                sent = self.clock()
                self.latencies_s.append((sent, sent - arrival))
        manual = want and self._want_mode is None
        self.expected_pwm_us = mixer.pwm_for_channels(c, acro_yaw_p=self.acro_yaw_p) if manual else [1500] * 8

    def _commanded_thrust(self, asked: list[float]) -> list[float]:
        """The thrusts of the PWMs the vehicle last reported (SERVO_OUTPUT_RAW), through the T200 curve."""
        servo = self.link.latest("SERVO_OUTPUT_RAW")
        if servo is None:
            return asked
        m = servo.msg
        pwm = [m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw, m.servo5_raw, m.servo6_raw, m.servo7_raw,
               m.servo8_raw]
        return [u.curve.force(mixer.pwm_to_output(w)) if u.curve is not None else 0.0
                for u, w in zip(self._config.thrusters.geometry_units, pwm)]

    def servo_pwm_us(self) -> list[int] | None:
        servo = self.link.latest("SERVO_OUTPUT_RAW")
        if servo is None:
            return None
        m = servo.msg
        return [m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw, m.servo5_raw, m.servo6_raw, m.servo7_raw,
                m.servo8_raw]

    def _measured_state(self, s: SensorSample) -> TrueState:
        # No truth on a real vehicle: the frame carries the measurement (never shown as truth).
        return TrueState(t_s=s.t_s, eta=(0.0, 0.0, s.depth_m, s.roll_rad, s.pitch_rad, s.yaw_rad), nu=(0.0,) * 6,
                         depth_m=s.depth_m, depth_rate_mps=s.depth_rate_mps, pitch_rate_radps=s.pitch_rate_radps)

    def _stats(self) -> LinkStats:
        now = self.clock()
        arrivals = list(self._good_arrivals)
        rate = (len(arrivals) - 1) / (arrivals[-1] - arrivals[0]) if len(arrivals) > 1 and \
            arrivals[-1] > arrivals[0] else None
        servo = self.link.latest("SERVO_OUTPUT_RAW")
        hb = self.link.latest("HEARTBEAT")
        return LinkStats(
            received=self.link.count("ATTITUDE"), accepted=self.link.count("ATTITUDE"), good=len(arrivals),
            crc_errors=self.link.bad_data, rate_hz=rate,
            last_good_age_s=None if self._last_good_arrival is None else now - self._last_good_arrival,
            sample_age_s=self.sample_age_s, fresh=self.fresh, stale_periods=self.stale_periods,
            thrust_sent=self.overrides_sent, thrust_send_errors=self.link.send_errors,
            status_received=self.link.count("SERVO_OUTPUT_RAW"),
            status_age_s=None if servo is None else now - servo.arrival_s,
            vehicle_armed=self.vehicle_armed(), vehicle_mode=None if hb is None else int(hb.msg.custom_mode),
            vehicle_state=None if hb is None else int(hb.msg.system_status),
            vehicle_text=self.last_text(), thrust_error_n=self.thrust_error_n,
            rc_channels_us=list(self.channels_us), pwm_expected_us=list(self.expected_pwm_us),
            servo_us=self.servo_pwm_us())
