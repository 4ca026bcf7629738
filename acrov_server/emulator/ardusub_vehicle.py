"""``acrov emulate --protocol ardusub``: a BlueROV2 Heavy that speaks ArduSub's MAVLink over UDP.

Our physics (the plant file's vehicle, eight T200s in ArduSub's motor order) behind the part of
ArduSub a ground station meets, written from ArduPilot's source (docs/ardusub.md names the file and
function behind each behaviour, and what is not emulated):

- HEARTBEAT (1 Hz) as ARDUPILOTMEGA / SUBMARINE, the mode and the armed bit; MANUAL at boot;
- arming and disarming by COMMAND_LONG (MAV_CMD_COMPONENT_ARM_DISARM), refused with
  ``PreArm: ...`` STATUSTEXT and MAV_RESULT_FAILED while a pre-arm check fails;
- MANUAL_CONTROL (joystick.cpp's scaling) and RC_CHANNELS_OVERRIDE (channels 1-6), the MANUAL mix of
  AP_Motors6DOF's vectored-6DOF frame and its PWM limits (:mod:`acrov_core.plant.ardusub_mixer`);
- FS_PILOT_INPUT / FS_PILOT_TIMEOUT and FS_GCS_ENABLE / FS_GCS_TIMEOUT with their default actions;
- PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET for the parameters a ground station reads;
- SET_MESSAGE_INTERVAL for ATTITUDE, SCALED_PRESSURE2, SYS_STATUS, SERVO_OUTPUT_RAW, VFR_HUD.

Threads: the physics (10 ms plant steps of vehicle time paced at ``time_scale``, which also runs the
autopilot's checks and sends the streams), the UDP receiver, and one delivery thread per direction
(:class:`~.faults.FaultyLine`: ``sensor`` is the vehicle's downlink, ``thrust`` the uplink).
"""

from __future__ import annotations

import logging
import math
import random
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from acrov_core.errors import UserError
from acrov_core.plant import ardusub_mixer as mixer
from acrov_core.plant.environment import EventSchedule
from acrov_core.plant.kinematics import T_Theta
from acrov_core.closed_loop.simulation import Plant, SimConfig
from acrov_core.sensing.sensor_faults import RANGE_DEPTH_M, RANGE_PITCH_RAD

from .ardusub_control import HOVER_THROTTLE, AttitudeHold, DepthHold
from .faults import FaultBoard, FaultKind, FaultyLine
from .vehicle import flip_random_bit

__all__ = ["ArdusubVehicle", "ARDUSUB_PARAMS", "MANUAL", "STABILIZE", "ALT_HOLD", "SURFACE", "MODE_NAMES",
           "check_vectored_6dof"]

log = logging.getLogger("acrov.emulator.ardusub")

MANUAL = 19
STABILIZE = 0
ALT_HOLD = 2
SURFACE = 9
#: The modes emulated (ArduSub/mode.h Mode::Number), by number.
MODE_NAMES = {MANUAL: "MANUAL", STABILIZE: "STABILIZE", ALT_HOLD: "ALT_HOLD", SURFACE: "SURFACE"}
_NEEDS_DEPTH = (ALT_HOLD, SURFACE)  # Mode::requires_altitude: refused without a healthy depth sensor
_THR_DZ = 0.1            # get_pilot_desired_climb_rate: THR_DZ 100 of the +-1000 throttle input
_MAX_BEHIND_S = 0.5
_LOCKSTEP_GUARD_S = 1.0   # lock step: wall time to wait for an answer before running on without it
_GRAVITY_WATER_PA_PER_M = 9800.0  # AP_Baro::update for BARO_TYPE_WATER: 9800 Pa per metre of fresh water
_SURFACE_PA = 101325.0
_PREARM_REPORT_S = 30.0   # AP_Arming::update reports failing pre-arm checks this often while disarmed
_LEAK_WARN_S = 20.0       # failsafe_leak_check: "Leak Detected" every 20 s
_GCS_WARN_S = 30.0        # failsafe_gcs_check: the warning every 30 s

#: The parameters a ground station reads, with ArduSub's defaults (Parameters.cpp, AP_Motors6DOF, AP_Baro,
#: RC_Channel); FRAME_CONFIG is a Heavy's (2, Vectored_6DOF) rather than the firmware default (1, Vectored).
ARDUSUB_PARAMS: dict[str, float] = {
    "SYSID_THISMAV": 1, "MAV_GCS_SYSID": 255, "FRAME_CONFIG": 2,
    "FS_GCS_ENABLE": 2, "FS_GCS_TIMEOUT": 5.0, "FS_PILOT_INPUT": 2, "FS_PILOT_TIMEOUT": 3.0,
    "FS_LEAK_ENABLE": 1, "FS_PRESS_ENABLE": 0, "FS_TEMP_ENABLE": 0, "FS_EKF_ACTION": 1, "FS_CRASH_CHECK": 0,
    "JS_GAIN_DEFAULT": 0.5, "JS_GAIN_MAX": 1.0, "JS_GAIN_MIN": 0.25, "JS_GAIN_STEPS": 4, "JS_THR_GAIN": 1.0,
    "ACRO_YAW_P": 4.5, "PILOT_THR_FILT": 0, "SURFACE_DEPTH": -10.0, "RC_OVERRIDE_TIME": 3.0,
    "MOT_PWM_MIN": 1100, "MOT_PWM_MAX": 1900, "MOT_FV_CPLNG_K": 1.0,
    **{f"MOT_{i}_DIRECTION": 1 for i in range(1, 9)},
    **{f"RC{i}_{k}": v for i in range(1, 7) for k, v in (("MIN", 1100), ("TRIM", 1500), ("MAX", 1900))},
    "BARO_SPEC_GRAV": 1.0, "BARO2_GND_PRESS": _SURFACE_PA, "ARMING_CHECK": 1,
    "PILOT_SPEED_UP": 50, "PILOT_SPEED_DN": 50, "PILOT_ACCEL_Z": 100, "ANGLE_MAX": 4500,
}
_INT_PARAMS = {k for k, v in ARDUSUB_PARAMS.items() if isinstance(v, int)}
#: Default stream intervals before a SET_MESSAGE_INTERVAL [s] (stand-ins for ArduSub's SRn_ rates).
_DEFAULT_INTERVALS_S = {mavlink2.MAVLINK_MSG_ID_ATTITUDE: 0.25, mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2: 1.0,
                        mavlink2.MAVLINK_MSG_ID_SYS_STATUS: 1.0, mavlink2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 1.0,
                        mavlink2.MAVLINK_MSG_ID_VFR_HUD: 0.25, mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.25}


def check_vectored_6dof(config: SimConfig) -> None:
    """The plant must have eight thrusters with curves, in ArduSub's motor order (a :class:`UserError` if not)."""
    units = config.thrusters.geometry_units
    if len(units) != 8 or any(u.curve is None for u in units):
        raise UserError("--protocol ardusub needs a plant with eight thrusters with thrust curves in ArduSub's "
                        "vectored-6DOF order (e.g. --plant bluerov2-heavy)")


@dataclass
class AutopilotState:
    """What ArduSub holds between two messages (vehicle times [s])."""

    armed: bool = False
    mode: int = MANUAL
    channels_us: list[int] = field(default_factory=lambda: [1500] * 6)
    override_t_s: float | None = None
    last_pilot_input_t_s: float = 0.0
    gcs_last_seen_t_s: float | None = None
    fs_pilot_input: bool = False
    fs_gcs: bool = False
    fs_leak: bool = False
    fs_depth: bool = False
    disarms: list[tuple[float, str]] = field(default_factory=list)
    arms: int = 0
    pwm_us: list[int] = field(default_factory=lambda: [1500] * 8)
    texts: list[tuple[float, int, str]] = field(default_factory=list)
    last_prearm_report_t_s: float = -1e9
    last_leak_warn_t_s: float = -1e9
    last_gcs_warn_t_s: float = -1e9
    #: AC_AttitudeControl's ``_throttle_in`` [0..1]: what ALT_HOLD's integrator starts from.
    throttle_in: float = HOVER_THROTTLE
    mode_changes: list[tuple[float, int, str]] = field(default_factory=list)


class ArdusubVehicle:
    """The emulated BlueROV2 Heavy under ArduSub (see the module docstring).

    Parameters
    ----------
    config : SimConfig
        The physics (a plant with eight T200s in ArduSub's order).
    events : EventSchedule or None
        The scenario's impacts and buoyancy changes.
    seed : int
        Sensor noise and the faults' draws.
    time_scale : float
        Vehicle seconds per wall-clock second.
    port : int
        UDP port the vehicle listens on (0: a free one); it answers the address that last wrote to it.
    host : str
        Address it binds (loop-back by default).
    bar30 : bool
        False: no external pressure sensor on the second baro (SCALED_PRESSURE2 refused and never
        sent); the depth is then only in VFR_HUD (ArduSub's estimate), and GLOBAL_POSITION_INT's
        altitudes are 0 (``Sub::get_alt_rel`` without ``depth_sensor_present``).
    withheld : iterable of str
        Streams that never reach the ground station (e.g. ``{"SCALED_PRESSURE2", "VFR_HUD"}``: a
        router that filters them, or SRn_ rates of 0): their SET_MESSAGE_INTERVAL is denied.
    lockstep : bool
        For tests and benchmarks in process: once the ground station answers (a pilot input), the
        physics waits for its answer to each ATTITUDE (up to 1 s of wall time) instead of the wall
        clock, so the vehicle's time runs as fast as both compute and no sample goes unanswered; each
        answer then acts one plant step (10 ms) after its ATTITUDE, the median measured in real time
        (``benchmarks/ardusub_gap_study.py``). Before the first answer, ``time_scale`` paces it. A
        real vehicle does not wait.
    """

    def __init__(self, config: SimConfig, *, events: EventSchedule | None = None, seed: int = 0,
                 time_scale: float = 1.0, port: int = 0, host: str = "127.0.0.1", bar30: bool = True,
                 withheld: Iterable[str] = (), lockstep: bool = False) -> None:
        check_vectored_6dof(config)
        self.config = config
        self.time_scale = time_scale
        self.plant = Plant(config, seed=seed, events=events)
        self.faults = FaultBoard(lambda: self.plant.t_s)
        self.params: dict[str, float] = dict(ARDUSUB_PARAMS)
        self.state = AutopilotState()
        self.depth = DepthHold()
        self.attitude = AttitudeHold()
        self._last_rate_mps: float | None = None
        self._seed = seed
        self._reset_wanted = threading.Event()
        self._reset_disarms = True
        self.resets = 0
        self.intervals_s = dict(_DEFAULT_INTERVALS_S)
        self.bar30 = bar30
        self.withheld = {getattr(mavlink2, f"MAVLINK_MSG_ID_{name}") for name in withheld}
        if not bar30:
            self.withheld.add(mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2)
        for mid in self.withheld:
            self.intervals_s.pop(mid, None)
        self._due: dict[int, float] = {m: 0.0 for m in self.intervals_s}
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._peer: tuple[str, int] | None = None
        self._stuck: dict[str, Any] | None = None
        self._rng = random.Random(seed)
        self._attitude_sent_t_s: float | None = None
        self._last_meas: dict[str, Any] | None = None
        #: Vehicle time of the last :meth:`reset_plant` [s] (its first ATTITUDE is the fresh plant's first sample).
        self.reset_t_s: float | None = None
        self.lockstep = lockstep
        self._answering = False  # a pilot input arrived (lock step starts)
        self._awaiting = False   # an ATTITUDE went out and its answer has not come
        self._answered = threading.Event()
        #: Vehicle time from the newest ATTITUDE sent to each pilot input's arrival [s] (the answer's delay:
        #: the physics applies it from its next step, ``benchmarks/ardusub_gap_study.py``).
        self.answer_delays_s: deque[float] = deque(maxlen=10_000)
        self.sent: dict[str, int] = {}
        self.received: dict[str, int] = {}
        self.bad_data = 0
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.udp.bind((host, port))
        self.udp.settimeout(0.1)
        self.port: int = self.udp.getsockname()[1]
        self.host = host
        self._out = mavlink2.MAVLink(None, srcSystem=int(self.params["SYSID_THISMAV"]), srcComponent=1)
        self._in = mavlink2.MAVLink(None)
        self._in.robust_parsing = True
        self.downlink = FaultyLine("sensor", self.faults, self._sendto, time_scale=time_scale,
                                   rng=random.Random(self._rng.random()), corrupt=flip_random_bit)
        self.uplink = FaultyLine("thrust", self.faults, self._receive_bytes, time_scale=time_scale,
                                 rng=random.Random(self._rng.random()), corrupt=flip_random_bit)
        self._threads = [threading.Thread(target=self._physics, name="ardusub-physics", daemon=True),
                         threading.Thread(target=self._udp_receive, name="ardusub-udp", daemon=True)]

    @property
    def url(self) -> str:
        """What ``acrov serve --backend ardusub --vehicle`` takes to fly this vehicle."""
        return f"udpout:{self.host}:{self.port}"

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> "ArdusubVehicle":
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._answered.set()
        for t in self._threads:
            if t.ident is not None:  # started (a vehicle made and never started stops too)
                t.join(timeout=2.0)
        self.downlink.close()
        self.uplink.close()
        self.udp.close()

    def reset_plant(self, *, disarm: bool = True) -> None:
        """Back to the start (floating at rest, MANUAL; disarmed unless told) at the next ATTITUDE's step; the clock runs on.

        For a benchmark that flies several controllers one after the other from the same start, as
        the simulator's reset does (a real vehicle has none: there, each flight starts where the last ended).
        """
        self._reset_disarms = disarm
        self._reset_wanted.set()

    def _attitude_due(self) -> bool:
        """An ATTITUDE goes out at this step (or none is streamed): where a reset lands, so that the fresh plant's
        first sample is its state at rest, whatever the phase of the request."""
        due = self._due.get(mavlink2.MAVLINK_MSG_ID_ATTITUDE)
        return mavlink2.MAVLINK_MSG_ID_ATTITUDE not in self.intervals_s or due is None or \
            self.plant.t_s + 1e-9 >= due

    def _apply_reset(self) -> None:
        with self._lock:
            fresh = Plant(self.config, seed=self._seed, events=self.plant.events)
            fresh.t_s, fresh._steps = self.plant.t_s, self.plant._steps
            if self._reset_disarms:
                self._disarm("reset")
            self._set_mode(MANUAL, "reset")
            self.plant = fresh
            self._last_rate_mps = None
            self.reset_t_s = fresh.t_s
            self.resets += 1

    # --- the wire -------------------------------------------------------------------------
    def _sendto(self, data: bytes) -> None:
        if self._peer is not None:
            try:
                self.udp.sendto(data, self._peer)
            except OSError:
                pass

    def _send(self, msg: Any) -> None:
        with self._lock:
            data = msg.pack(self._out)
        name = msg.get_type()
        self.sent[name] = self.sent.get(name, 0) + 1
        self.downlink.submit(bytes(data))

    def inject_garbage(self, data: bytes) -> None:
        """Raw bytes to the ground station (its parser must skip them)."""
        self.downlink.submit(data)

    def _udp_receive(self) -> None:
        while not self._stop.is_set():
            try:
                data, peer = self.udp.recvfrom(4096)
            except socket.timeout:
                continue
            except OSError:
                return
            self._peer = peer
            self.uplink.submit(data)

    def _receive_bytes(self, data: bytes) -> None:
        try:
            msgs = self._in.parse_buffer(data) or []
        except mavlink2.MAVError:
            self.bad_data += 1
            return
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self.bad_data += 1
                continue
            with self._lock:
                self._handle(msg)

    # --- GCS_MAVLink_Sub / GCS_Common: messages in ------------------------------------------
    def _from_gcs(self, msg: Any) -> bool:
        return bool(msg.get_srcSystem() == int(self.params["MAV_GCS_SYSID"]))

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        self.received[kind] = self.received.get(kind, 0) + 1
        t = self.plant.t_s
        if kind == "HEARTBEAT":
            if self._from_gcs(msg):
                self.state.gcs_last_seen_t_s = t
        elif kind == "MANUAL_CONTROL":
            if self._from_gcs(msg) and msg.target == int(self.params["SYSID_THISMAV"]):
                self._set_channels(list(mixer.manual_control_to_channels(
                    msg.x, msg.y, msg.z, msg.r, gain=self.params["JS_GAIN_DEFAULT"],
                    throttle_gain=self.params["JS_THR_GAIN"])), t)
                self.state.gcs_last_seen_t_s = t
        elif kind == "RC_CHANNELS_OVERRIDE":
            if self._from_gcs(msg):
                values = [msg.chan1_raw, msg.chan2_raw, msg.chan3_raw, msg.chan4_raw, msg.chan5_raw, msg.chan6_raw]
                channels = list(self.state.channels_us)
                for i, v in enumerate(values):
                    if v == 0:          # release: back to the (absent) radio, i.e. the trim
                        channels[i] = int(self.params[f"RC{i + 1}_TRIM"])
                    elif v != 65535:    # UINT16_MAX: leave this channel alone
                        channels[i] = v
                self._set_channels(channels, t)
                # GCS_MAVLINK_Sub::handle_rc_channels_override: "a RC override message is considered to
                # be a 'heartbeat' from the ground station for failsafe purposes".
                self.state.gcs_last_seen_t_s = t
        elif kind == "COMMAND_LONG":
            if msg.target_system in (0, int(self.params["SYSID_THISMAV"])):
                self._command(msg)
        elif kind == "SET_MODE":
            self._set_mode(int(msg.custom_mode))
        elif kind == "PARAM_REQUEST_LIST":
            for i, name in enumerate(self.params):
                self._param_value(name, i)
        elif kind == "PARAM_REQUEST_READ":
            self._param_read(msg)
        elif kind == "PARAM_SET":
            self._param_set(msg)

    def _set_channels(self, channels: list[int], t: float) -> None:
        if self._attitude_sent_t_s is not None:
            self.answer_delays_s.append(t - self._attitude_sent_t_s)
        self._answering = True
        self._answered.set()
        self.state.channels_us = channels
        self.state.override_t_s = t
        self.state.last_pilot_input_t_s = t

    def _ack(self, command: int, result: int) -> None:
        self._send(mavlink2.MAVLink_command_ack_message(command, result, 0, 0, 0, 0))

    def _command(self, msg: Any) -> None:
        cmd = int(msg.command)
        if cmd == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 == 1.0:
                self._ack(cmd, self._arm())
            else:
                self._disarm("gcs command")
                self._ack(cmd, mavlink2.MAV_RESULT_ACCEPTED)
        elif cmd == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._ack(cmd, self._set_interval(int(msg.param1), float(msg.param2)))
        elif cmd == mavlink2.MAV_CMD_DO_SET_MODE:
            self._ack(cmd, self._set_mode(int(msg.param2)))
        else:
            self._ack(cmd, mavlink2.MAV_RESULT_UNSUPPORTED)

    def _set_mode(self, mode: int, why: str = "gcs") -> int:
        """``Sub::set_mode`` (mode.cpp): unknown modes and a depth mode without a depth sensor refused; the mode's init."""
        s = self.state
        if mode == s.mode:
            return int(mavlink2.MAV_RESULT_ACCEPTED)
        if mode not in MODE_NAMES:
            self._text(mavlink2.MAV_SEVERITY_WARNING, f"Mode change to {mode} failed: not emulated")
            return int(mavlink2.MAV_RESULT_UNSUPPORTED)
        if mode in _NEEDS_DEPTH and (s.fs_depth or not self.bar30):  # Sub::control_check_barometer
            self._text(mavlink2.MAV_SEVERITY_WARNING, f"Mode change failed: {MODE_NAMES[mode]} need alt estimate")
            return int(mavlink2.MAV_RESULT_FAILED)
        tr = self.plant.truth()
        if mode in _NEEDS_DEPTH:  # ModeAlthold::init / ModeSurface::init: init_U_controller
            p = self.params
            self.depth.speed_up_cms, self.depth.accel_max_cmss = p["PILOT_SPEED_UP"], p["PILOT_ACCEL_Z"]
            self.depth.speed_down_cms = p["PILOT_SPEED_DN"] or p["PILOT_SPEED_UP"]  # get_pilot_speed_dn
            self.depth.init(-tr.depth_m * 100.0, s.throttle_in)
        if mode == MANUAL:
            s.channels_us = [1500] * 6  # ModeManual::init: set_neutral_controls
        self.attitude.relax(tr.yaw_rad)
        s.mode = mode
        s.mode_changes.append((self.plant.t_s, mode, why))
        del s.mode_changes[:-50]
        self._send(self._heartbeat())  # set_mode sends MSG_HEARTBEAT
        return int(mavlink2.MAV_RESULT_ACCEPTED)

    def mode_button(self, name: str) -> int:
        """A pilot's mode button (joystick.cpp ``handle_jsbutton_press``, ``k_mode_*``): ``set_mode`` by name.

        The vehicle changes mode by itself, as far as its ground station can tell (no command of
        its own asked it); the MAV_RESULT of :meth:`_set_mode`.
        """
        number = {v: k for k, v in MODE_NAMES.items()}[name]
        with self._lock:
            return self._set_mode(number, "joystick button")

    def _set_interval(self, message_id: int, interval_us: float) -> int:
        if message_id not in _DEFAULT_INTERVALS_S and message_id != mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
            return int(mavlink2.MAV_RESULT_DENIED)
        if message_id in self.withheld:
            return int(mavlink2.MAV_RESULT_DENIED)  # no such sensor, or a router that drops it
        if message_id == mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
            return int(mavlink2.MAV_RESULT_ACCEPTED)  # always 1 Hz
        if interval_us < 0:
            self.intervals_s.pop(message_id, None)
        else:
            every = _DEFAULT_INTERVALS_S[message_id] if interval_us == 0 else interval_us * 1e-6
            # On the scheduler's grid (one plant step): streams asked at the same rate go out on the same tick.
            dt = self.config.plant_dt_s
            self.intervals_s[message_id] = max(1, round(every / dt)) * dt
            # On the interval's own grid from boot (the scheduler's phase): streams asked at one rate
            # share their ticks, whenever each request arrived (the pressure goes with its ATTITUDE).
            self._due[message_id] = self._tick_time(math.ceil(self.plant.t_s / self.intervals_s[message_id] - 1e-6)
                                                    * self.intervals_s[message_id])
        return int(mavlink2.MAV_RESULT_ACCEPTED)

    def _tick_time(self, t: float) -> float:
        dt = self.config.plant_dt_s
        return round(t / dt) * dt

    def _param_value(self, name: str, index: int) -> None:
        ptype = mavlink2.MAV_PARAM_TYPE_INT32 if name in _INT_PARAMS else mavlink2.MAV_PARAM_TYPE_REAL32
        self._send(mavlink2.MAVLink_param_value_message(name.encode(), float(self.params[name]), ptype,
                                                        len(self.params), index))

    def _param_read(self, msg: Any) -> None:
        names = list(self.params)
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else ""
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self._param_value(names[msg.param_index], msg.param_index)
        elif name in self.params:
            self._param_value(name, names.index(name))

    def _param_set(self, msg: Any) -> None:
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else ""
        if name in self.params and math.isfinite(msg.param_value):
            self.params[name] = float(msg.param_value)
            self._param_value(name, list(self.params).index(name))

    # --- AP_Arming --------------------------------------------------------------------------
    def prearm_failures(self) -> list[str]:
        """The failing pre-arm checks, as ``PreArm: `` texts would name them (none: it may arm)."""
        if not self.params.get("ARMING_CHECK", 1):
            return []
        out = []
        if self._ahrs_bad():
            out.append("AHRS not healthy")  # AP_Arming_Sub::ins_checks
        if self.faults.find(FaultKind.depth_fault) is not None:
            out.append("Baro: Bad depth sensor")
        return out

    def _ahrs_bad(self) -> bool:
        return any(self.faults.find(k) is not None for k in (FaultKind.sensor_nan, FaultKind.sensor_range))

    def _arm(self) -> int:
        if self.state.armed:
            return int(mavlink2.MAV_RESULT_ACCEPTED)
        failures = self.prearm_failures()
        if failures:
            for reason in failures:
                self._text(mavlink2.MAV_SEVERITY_CRITICAL, f"PreArm: {reason}")
            return int(mavlink2.MAV_RESULT_FAILED)
        self.state.armed = True
        self.state.arms += 1
        self._text(mavlink2.MAV_SEVERITY_INFO, "Arming motors")
        return int(mavlink2.MAV_RESULT_ACCEPTED)

    def _disarm(self, why: str) -> None:
        if self.state.armed:
            self.state.armed = False
            self.state.disarms.append((self.plant.t_s, why))
            self._text(mavlink2.MAV_SEVERITY_INFO, "Disarming motors")

    def _text(self, severity: int, text: str) -> None:
        self.state.texts.append((self.plant.t_s, severity, text))
        del self.state.texts[:-50]
        self._send(mavlink2.MAVLink_statustext_message(severity, text.encode()[:50]))

    # --- failsafe.cpp -----------------------------------------------------------------------
    def _failsafes(self) -> None:
        s, p, t = self.state, self.params, self.plant.t_s
        self._pilot_input_check(t)
        override_s = p["RC_OVERRIDE_TIME"]
        if s.override_t_s is not None and override_s >= 0 and t - s.override_t_s > override_s:
            s.channels_us = [1500] * 6  # the override times out; there is no radio behind it
            s.override_t_s = None
        self._gcs_check(t)
        self._leak_check(t)
        depth_bad = self.faults.find(FaultKind.depth_fault) is not None
        if depth_bad and not s.fs_depth:
            self._text(mavlink2.MAV_SEVERITY_CRITICAL, "Depth sensor error!")
        s.fs_depth = depth_bad
        if not s.armed and t - s.last_prearm_report_t_s >= _PREARM_REPORT_S:
            failures = self.prearm_failures()
            if failures:
                s.last_prearm_report_t_s = t
                for reason in failures:
                    self._text(mavlink2.MAV_SEVERITY_CRITICAL, f"PreArm: {reason}")

    def _pilot_input_check(self, t: float) -> None:
        """``Sub::failsafe_pilot_input_check``: no pilot input for FS_PILOT_TIMEOUT -> neutral, then the action."""
        s, p = self.state, self.params
        if p["FS_PILOT_INPUT"] == 0 or t < s.last_pilot_input_t_s + p["FS_PILOT_TIMEOUT"]:
            s.fs_pilot_input = False
            return
        if s.fs_pilot_input:
            return
        s.fs_pilot_input = True
        self._text(mavlink2.MAV_SEVERITY_CRITICAL, "Lost manual control")
        s.channels_us = [1500] * 6  # set_neutral_controls
        if p["FS_PILOT_INPUT"] == 2:
            self._disarm("pilot input failsafe")

    def _gcs_check(self, t: float) -> None:
        """``Sub::failsafe_gcs_check``: armed only once a GCS was seen; no heartbeat for FS_GCS_TIMEOUT -> action."""
        s, p = self.state, self.params
        if p["FS_GCS_ENABLE"] == 0 or s.gcs_last_seen_t_s is None:
            return
        if t - s.gcs_last_seen_t_s < p["FS_GCS_TIMEOUT"]:
            s.fs_gcs = False
            return
        if t - s.last_gcs_warn_t_s > _GCS_WARN_S:
            s.last_gcs_warn_t_s = t
            self._text(mavlink2.MAV_SEVERITY_WARNING, f"MYGCS: {int(p['MAV_GCS_SYSID'])}, heartbeat lost")
        if s.fs_gcs or not s.armed:
            return
        s.fs_gcs = True
        action = int(p["FS_GCS_ENABLE"])
        if action == 2:
            self._disarm("gcs failsafe")
        elif action in (3, 4):
            # FS_GCS_ENABLE 3 holds depth, 4 surfaces; ArduSub disarms when that mode cannot be entered.
            mode = ALT_HOLD if action == 3 else SURFACE
            if self._set_mode(mode, "gcs failsafe") != mavlink2.MAV_RESULT_ACCEPTED:
                self._disarm("gcs failsafe (mode change failed)")

    def _leak_check(self, t: float) -> None:
        """``Sub::failsafe_leak_check``: "Leak Detected" every 20 s; FS_LEAK_ENABLE 2 surfaces, armed, once."""
        s = self.state
        leak = self.faults.find(FaultKind.leak) is not None
        if not leak or self.params["FS_LEAK_ENABLE"] == 0:
            s.fs_leak = False
            return
        if t > s.last_leak_warn_t_s + _LEAK_WARN_S:
            s.last_leak_warn_t_s = t
            self._text(mavlink2.MAV_SEVERITY_CRITICAL, "Leak Detected")
        if not s.fs_leak and s.armed and int(self.params["FS_LEAK_ENABLE"]) == 2:
            self._set_mode(SURFACE, "leak failsafe")
        s.fs_leak = True

    def any_failsafe(self) -> bool:
        s = self.state
        return s.fs_pilot_input or s.fs_gcs or s.fs_leak or s.fs_depth

    # --- motors.cpp / AP_Motors6DOF -----------------------------------------------------------
    def _motor_pwm(self, dt: float) -> list[int]:
        """This step's eight PWMs [us]: the mode's run (mode_*.cpp ``run``), the vectored-6DOF mix, calc_thrust_to_pwm."""
        s, p = self.state, self.params
        tr = self.plant.truth()
        accel = 0.0 if self._last_rate_mps is None or dt <= 0 else -(tr.depth_rate_mps - self._last_rate_mps) / dt
        self._last_rate_mps = tr.depth_rate_mps
        if not s.armed:
            # Each mode's disarmed branch: relax_attitude_controllers, the throttle at neutral, outputs off.
            self.attitude.relax(tr.yaw_rad)
            s.throttle_in = HOVER_THROTTLE
            if s.mode in _NEEDS_DEPTH:
                self.depth.init(-tr.depth_m * 100.0, HOVER_THROTTLE)  # relax_U_controller
            return [1500] * 8
        if s.mode == MANUAL:
            # ModeManual::run hands the channels to the motors (the attitude controller's throttle is not set).
            inputs = mixer.inputs_from_channels(s.channels_us, acro_yaw_p=p["ACRO_YAW_P"])
        else:
            inputs = self._stabilised_inputs(dt, tr, accel)
        direction = [p[f"MOT_{i}_DIRECTION"] for i in range(1, 9)]
        out = mixer.mix_vectored_6dof(inputs, direction=direction)
        return [mixer.thrust_to_pwm(float(o), pwm_min_us=int(p["MOT_PWM_MIN"]), pwm_max_us=int(p["MOT_PWM_MAX"]))
                for o in out]

    def _stabilised_inputs(self, dt: float, tr: Any, accel_up_mss: float) -> mixer.PilotInputs:
        """STABILIZE, ALT_HOLD, SURFACE: attitude hold from the sticks, and the throttle (the pilot's or the depth hold's)."""
        s, p = self.state, self.params
        sticks = mixer.inputs_from_channels(s.channels_us, acro_yaw_p=ARDUSUB_PARAMS["ACRO_YAW_P"])
        lean = math.radians(p["ANGLE_MAX"] / 100.0)
        yaw_rate = sticks.yaw * math.radians(45.0) * p["ACRO_YAW_P"]  # get_pilot_desired_yaw_rate: 4500 cd x ACRO_YAW_P
        roll, pitch, yaw = self.attitude.update(dt, sticks.roll * lean, sticks.pitch * lean, yaw_rate,
                                                (tr.roll_rad, tr.pitch_rad, tr.yaw_rad),
                                                self._body_rates(tr))
        if s.mode == STABILIZE:
            throttle = (sticks.throttle + 1.0) / 2.0  # the pilot's throttle, through the attitude controller
        else:
            if s.mode == SURFACE:
                if tr.depth_m <= -p["SURFACE_DEPTH"] / 100.0:  # ap.at_surface: ModeSurface hands over to ALT_HOLD
                    self._set_mode(ALT_HOLD, "surface complete")
                climb = self.depth.speed_up_cms
            else:
                climb = self._climb_rate_cms(sticks.throttle)
            throttle = self.depth.update(dt, climb, -tr.depth_m * 100.0, -tr.depth_rate_mps * 100.0,
                                         accel_up_mss * 100.0)
        s.throttle_in = throttle
        return mixer.PilotInputs(roll=roll, pitch=pitch, yaw=yaw, throttle=2.0 * (throttle - HOVER_THROTTLE),
                                 forward=sticks.forward, lateral=sticks.lateral)

    def _climb_rate_cms(self, throttle_norm: float) -> float:
        """``get_pilot_desired_climb_rate``: zero in the dead zone, then linear to PILOT_SPEED_UP / _DN."""
        if abs(throttle_norm) <= _THR_DZ:
            return 0.0
        scaled = (abs(throttle_norm) - _THR_DZ) / (1.0 - _THR_DZ)
        return math.copysign(scaled * (self.depth.speed_up_cms if throttle_norm > 0 else self.depth.speed_down_cms),
                             throttle_norm)

    @staticmethod
    def _body_rates(tr: Any) -> tuple[float, float, float]:
        """The gyros' body rates p, q, r [rad/s] (the true state's nu)."""
        return float(tr.nu[3]), float(tr.nu[4]), float(tr.nu[5])

    def _thrust_n(self, pwm: list[int]) -> list[float]:
        units = self.config.thrusters.geometry_units
        return [u.curve.force(mixer.pwm_to_output(w)) if u.curve is not None else 0.0 for u, w in zip(units, pwm)]

    # --- streams ----------------------------------------------------------------------------
    def _measurements(self) -> dict[str, Any]:
        s = self.plant.sample()
        # ATTITUDE carries body rates: the sample's Euler-angle rates back through T_Theta's inverse.
        body = np.linalg.solve(T_Theta(s.roll_rad, s.pitch_rad),
                               [s.roll_rate_radps, s.pitch_rate_radps, s.yaw_rate_radps])
        m = {"depth_m": s.depth_m, "roll": s.roll_rad, "pitch": s.pitch_rad, "yaw": s.yaw_rad,
             "p": float(body[0]), "q": float(body[1]), "r": float(body[2])}
        if self.faults.find(FaultKind.sensor_stuck) is not None:
            self._stuck = self._stuck or m
            m = dict(self._stuck)
        else:
            self._stuck = None
        if self._hit(FaultKind.sensor_nan):
            m = {k: math.nan for k in m}
        if self._hit(FaultKind.sensor_range):
            m["depth_m"], m["pitch"] = RANGE_DEPTH_M, RANGE_PITCH_RAD
        return m

    def _hit(self, kind: FaultKind) -> bool:
        f = self.faults.find(kind)
        return f is not None and (f.rate >= 1.0 or self._rng.random() < f.rate)

    def _streams(self, t: float) -> None:
        due = [m for m, every in self.intervals_s.items() if t + 1e-9 >= self._due.get(m, 0.0)]
        if not due:
            return
        # The sensors are read once per ATTITUDE (the loop's rate once asked); the streams between
        # report that reading, as ArduSub's report its latest: one noise draw per period, as the
        # simulator's, so that a seed is the same noise on both.
        if mavlink2.MAVLINK_MSG_ID_ATTITUDE in due or self._last_meas is None:
            self._last_meas = self._measurements()
        meas = self._last_meas
        ms = int(t * 1000) & 0xFFFFFFFF
        # Pressure before attitude: a ground station that paces itself on ATTITUDE has the depth of the same tick.
        for mid in sorted(due, key=lambda m: m != mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2):
            self._due[mid] = max(self._due.get(mid, 0.0) + self.intervals_s[mid], self._tick_time(t))
            msg = self._stream_message(mid, meas, ms)
            if msg is not None:
                if mid == mavlink2.MAVLINK_MSG_ID_ATTITUDE:
                    self._attitude_sent_t_s = t
                    self._answered.clear()  # under the lock: an answer cannot come in between
                    self._awaiting = self.lockstep
                self._send(msg)

    def _stream_message(self, mid: int, m: dict[str, Any], ms: int) -> Any:
        s = self.state
        if mid == mavlink2.MAVLINK_MSG_ID_ATTITUDE:
            return mavlink2.MAVLink_attitude_message(ms, m["roll"], m["pitch"], m["yaw"], m["p"], m["q"], m["r"])
        if mid == mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2:
            if s.fs_depth:
                return None  # an unhealthy Bar30 is not reported
            pa = self.params["BARO2_GND_PRESS"] + m["depth_m"] * _GRAVITY_WATER_PA_PER_M * self.params["BARO_SPEC_GRAV"]
            return mavlink2.MAVLink_scaled_pressure2_message(ms, pa / 100.0, 0.0, 1500)
        if mid == mavlink2.MAVLINK_MSG_ID_VFR_HUD:
            heading = int(math.degrees(m["yaw"]) % 360) if math.isfinite(m["yaw"]) else 0
            return mavlink2.MAVLink_vfr_hud_message(0.0, 0.0, heading, 50, -m["depth_m"], 0.0)
        if mid == mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            return self._global_position_int(m, ms)
        if mid == mavlink2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW:
            return mavlink2.MAVLink_servo_output_raw_message(ms * 1000, 0, *s.pwm_us)
        if mid == mavlink2.MAVLINK_MSG_ID_SYS_STATUS:
            present = mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | \
                mavlink2.MAV_SYS_STATUS_PREARM_CHECK | mavlink2.MAV_SYS_STATUS_AHRS
            health = present
            if self.prearm_failures():
                health &= ~mavlink2.MAV_SYS_STATUS_PREARM_CHECK
            if self._ahrs_bad():
                health &= ~(mavlink2.MAV_SYS_STATUS_AHRS | mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO)
            if s.fs_depth:
                health &= ~mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            return mavlink2.MAVLink_sys_status_message(present, present, health, 100, 16000, 100, 90, 0, 0, 0, 0, 0, 0)
        return None

    def _global_position_int(self, m: dict[str, Any], ms: int) -> Any:
        """``GCS_MAVLINK::send_global_position_int`` with ArduSub's altitudes (GCS_MAVLink_Sub.cpp).

        ``relative_alt`` is ``int32(Sub::get_alt_rel() x 1000)``: millimetres up from home (set at the
        surface, where BARO2_GND_PRESS was read), so negative below it, truncated toward zero as the
        C++ cast does; 0 without a depth sensor. ``alt`` (``get_alt_msl``) is the same with the EKF
        origin at 0 m MSL. No GPS: latitude and longitude 0; ``vz`` the depth rate [cm/s, down].
        """
        depth = m["depth_m"]
        usable = self.bar30 and not self.state.fs_depth and math.isfinite(depth)
        rel_mm = int(math.trunc(-depth * 1000.0)) if usable else 0
        rate = self.plant.truth().depth_rate_mps
        vz = int(math.trunc(rate * 100.0)) if usable else 0
        heading = int(math.degrees(m["yaw"]) * 100.0) % 36000 if math.isfinite(m["yaw"]) else 0
        return mavlink2.MAVLink_global_position_int_message(ms, 0, 0, rel_mm, rel_mm, 0, 0, vz, heading)

    def _heartbeat(self) -> Any:
        s = self.state
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | \
            (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if s.armed else 0)
        if self.any_failsafe():
            status = mavlink2.MAV_STATE_CRITICAL  # GCS_MAVLINK_Sub::vehicle_system_status
        else:
            status = mavlink2.MAV_STATE_ACTIVE if s.armed else mavlink2.MAV_STATE_STANDBY
        return mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                  base, s.mode, status, 3)

    # --- physics ----------------------------------------------------------------------------
    def _physics(self) -> None:
        dt = self.config.plant_dt_s
        wall_dt = dt / self.time_scale
        steps = 0
        next_heartbeat = 0.0
        start = time.monotonic()
        try:
            while not self._stop.is_set():
                if self._reset_wanted.is_set() and self._attitude_due():
                    self._reset_wanted.clear()
                    self._apply_reset()
                lockstep = self._await_answer()
                t = self.plant.t_s
                with self._lock:
                    self._failsafes()
                    if t + 1e-9 >= next_heartbeat:
                        next_heartbeat = t + 1.0
                        self._send(self._heartbeat())
                    self._streams(t)
                    pwm = self._motor_pwm(dt)
                    self.state.pwm_us = pwm
                self.plant.advance(dt, self._thrust_n(pwm))
                steps += 1
                rest = start + steps * wall_dt - time.monotonic()
                if lockstep:
                    start = time.monotonic() - steps * wall_dt  # paced by the answers, not the clock
                elif rest > 0:
                    time.sleep(rest)
                elif -rest * self.time_scale > _MAX_BEHIND_S:
                    start = time.monotonic() - steps * wall_dt
        except Exception:  # the emulator's own bug: say so, the control API still answers
            log.exception("ardusub emulator physics failed")

    def _await_answer(self) -> bool:
        """In lock step, once the ground station answers: wait for its answer to the last ATTITUDE.

        True while paced so (the wall clock is not); up to :data:`_LOCKSTEP_GUARD_S` of wall time,
        after which the vehicle runs on as a real one does without an answer.
        """
        if not (self.lockstep and self._answering):
            return False
        if self._awaiting:
            self._answered.wait(_LOCKSTEP_GUARD_S)
            self._awaiting = False
        return True

    # --- what the control API reads -------------------------------------------------------
    def truth(self) -> dict[str, Any]:
        """The plant's true state and the autopilot's (``GET /truth``)."""
        tr = self.plant.truth()
        with self._lock:
            s = self.state
            autopilot = {"armed": s.armed, "mode": s.mode, "mode_name": MODE_NAMES.get(s.mode, str(s.mode)),
                         "throttle_in": s.throttle_in,
                         "mode_changes": [{"t_s": t, "mode": m, "why": w} for t, m, w in s.mode_changes], "channels_us": list(s.channels_us), "pwm_us": list(s.pwm_us),
                         "failsafe": {"pilot_input": s.fs_pilot_input, "gcs": s.fs_gcs, "leak": s.fs_leak,
                                      "depth": s.fs_depth},
                         "disarms": [{"t_s": t, "why": w} for t, w in s.disarms], "arms": s.arms,
                         "prearm_failures": self.prearm_failures(),
                         "statustext": [{"t_s": t, "severity": sev, "text": x} for t, sev, x in s.texts],
                         "gcs_last_seen_t_s": s.gcs_last_seen_t_s, "last_pilot_input_t_s": s.last_pilot_input_t_s,
                         "intervals_s": {mavlink2.mavlink_map[m].msgname: v for m, v in self.intervals_s.items()}}
        return {"t_s": tr.t_s, "depth_m": tr.depth_m, "pitch_rad": tr.pitch_rad, "roll_rad": tr.roll_rad,
                "yaw_rad": tr.yaw_rad, "x_m": tr.x_m, "y_m": tr.y_m, "depth_rate_mps": tr.depth_rate_mps,
                "pitch_rate_radps": tr.pitch_rate_radps, "thrust_n": list(self.plant.thrust_n),
                "autopilot": autopilot, "sent": dict(self.sent), "received": dict(self.received),
                "bad_data": self.bad_data,
                "lines": {"downlink": dict(self.downlink.counts), "uplink": dict(self.uplink.counts)}}
