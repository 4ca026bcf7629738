"""What the vehicle sends: the telemetry frame as ArduSub's messages, and the rate of each.

Pure functions of the published :class:`~acrov_server.control.telemetry_frame.TelemetryFrame` (never
a second builder of it): each returns pymavlink message objects, packed per peer by the
endpoint. Units follow each MAVLink field (docs/mavlink.md has the table).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from acrov_server.control.alerts import Severity
from acrov_server.control.modes import Mode, axes_driven
from acrov_server.control.telemetry_frame import TelemetryFrame
from .mode_map import custom_mode_of

__all__ = ["StreamRates", "VehicleInfo", "heartbeat", "sys_status", "attitude", "depth_messages", "servo_output",
           "named_values", "statustexts", "SENSOR_OWNERS", "SENSORS_PRESENT", "HEALTHY_ABSENT", "alert_texts", "pwm_of", "short_name", "SEVERITY", "PWM_NEUTRAL_US", "PWM_SPAN_US",
           "FLUID_DENSITY_KGPM3", "SURFACE_PRESSURE_PA"]

_M = mavlink2.MAVLink(None)  # a message factory only: messages are packed by each peer's own parser

#: Alert severity -> MAV_SEVERITY.
SEVERITY = {Severity.critical.value: mavlink2.MAV_SEVERITY_CRITICAL, Severity.warning.value:
            mavlink2.MAV_SEVERITY_WARNING, Severity.info.value: mavlink2.MAV_SEVERITY_INFO}
#: Thruster force -> PWM: 1500 µs is zero, +-400 µs is the thruster's force limit (1100-1900 µs, Blue Robotics' ESCs).
PWM_NEUTRAL_US = 1500
PWM_SPAN_US = 400
#: Pressure as ArduSub computes depth from it (fresh water: a pool; ArduSub's default is salt 1025).
FLUID_DENSITY_KGPM3 = 1000.0
SURFACE_PRESSURE_PA = 101_325.0
_G = 9.80665
_TEXT_LEN = 50  # STATUSTEXT's text field
_MAX_CHUNKS = 4


@dataclass(frozen=True, slots=True)
class StreamRates:
    """Messages per second to each peer (ATTITUDE follows the frames, up to its rate)."""

    heartbeat_hz: float = 1.0
    sys_status_hz: float = 1.0
    attitude_hz: float = 25.0
    depth_hz: float = 5.0
    servo_hz: float = 5.0
    named_hz: float = 2.0


@dataclass(frozen=True, slots=True)
class VehicleInfo:
    """What the streams need beside the frame."""

    thrust_limit_n: float
    boot_monotonic: float
    #: The thrusters with a heave component (``vertical_thrusters``): VFR_HUD's throttle is theirs.
    vertical: tuple[int, ...] = (4, 5)


def _ms(info: VehicleInfo, now: float) -> int:
    return int((now - info.boot_monotonic) * 1000) & 0xFFFFFFFF


def heartbeat(frame: TelemetryFrame | None, *, guided: bool) -> Any:
    """HEARTBEAT of an ArduSub submarine: custom mode, armed flag, MAV_STATE (emergency during an e-stop)."""
    base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if frame is None:
        return _M.heartbeat_encode(mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, base, 19,
                                   mavlink2.MAV_STATE_BOOT)
    mode = frame.mode
    if frame.armed:
        base |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    custom = custom_mode_of(Mode(mode.active, mode.auto_depth, mode.auto_pitch, mode.vehicle_mode), guided=guided)
    if mode.active.value == "estop":
        state = mavlink2.MAV_STATE_EMERGENCY
    elif any(a.severity == "critical" for a in frame.alerts):
        state = mavlink2.MAV_STATE_CRITICAL
    else:
        state = mavlink2.MAV_STATE_ACTIVE if frame.armed else mavlink2.MAV_STATE_STANDBY
    return _M.heartbeat_encode(mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, base, int(custom),
                               state)


_S = mavlink2
#: SYS_STATUS: each bit this vehicle has -> the alerts (failsafe rows, docs/failsafes.md) that make it unhealthy.
#: The sensor link is the packet that carries both sensors: its loss makes them all unhealthy.
SENSOR_OWNERS: dict[int, tuple[str, ...]] = {
    _S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE: ("depth_sensor", "sensor_link_lost"),  # FS_DEPTH_*, FS_SENSOR_TMO
    _S.MAV_SYS_STATUS_SENSOR_3D_GYRO: ("sensor_link_lost",),  # the IMU's rates
    _S.MAV_SYS_STATUS_AHRS: ("sensor_link_lost",),  # the attitude the board estimates
    _S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL: ("depth_sensor", "sensor_link_lost"),  # the depth loop
    _S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION: ("sensor_link_lost",),  # the pitch loop
    _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS: ("power_stage", "estop"),  # FS_PWR_TMO; the e-stop cuts them
}
#: Every bit SYS_STATUS says is present (no geofence, GPS, compass, RC receiver, battery or logging bit).
SENSORS_PRESENT = sum(SENSOR_OWNERS) | _S.MAV_SYS_STATUS_PREARM_CHECK
#: Health bits of what the vehicle does not have, set as ArduPilot sets them: a health bit of 0 is an error,
#: and ArduPilot reports a fence it does not have as not breached (MAVProxy says "fence breach" on a 0,
#: present or not).
HEALTHY_ABSENT = _S.MAV_SYS_STATUS_GEOFENCE


def sys_status(frame: TelemetryFrame, *, prearm_ok: bool, prearm_enabled: bool = True) -> Any:
    """SYS_STATUS: what the vehicle has (:data:`SENSOR_OWNERS`), what is in use, and its health.

    Enabled: the sensors always; a control loop while its axis is held; the motor outputs
    while armed; the pre-arm bit while any arming check runs (ARMING_CHECK non-zero).
    Healthy: no owning alert up; the pre-arm bit while no arming check the frame shows is failing.
    """
    codes = {a.code for a in frame.alerts}
    if frame.mode.active.value == "estop":
        codes.add("estop")
    present = SENSORS_PRESENT if prearm_enabled else SENSORS_PRESENT & ~_S.MAV_SYS_STATUS_PREARM_CHECK
    health = HEALTHY_ABSENT
    for bit, owners in SENSOR_OWNERS.items():
        if not codes.intersection(owners):
            health |= bit
    depth_held, pitch_held = axes_driven(Mode(frame.mode.active, frame.mode.auto_depth, frame.mode.auto_pitch))
    enabled = (_S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | _S.MAV_SYS_STATUS_SENSOR_3D_GYRO | _S.MAV_SYS_STATUS_AHRS)
    if depth_held:
        enabled |= _S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    if pitch_held:
        enabled |= _S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    if frame.armed:
        enabled |= _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    if prearm_enabled:
        enabled |= _S.MAV_SYS_STATUS_PREARM_CHECK
        if prearm_ok:
            health |= _S.MAV_SYS_STATUS_PREARM_CHECK
    # No battery is measured: voltage UINT16_MAX, current and remaining -1 ("unknown" in MAVLink).
    return _M.sys_status_encode(present, enabled, health, 0, 0xFFFF, -1, -1, 0, 0, 0, 0, 0, 0)


def attitude(frame: TelemetryFrame, info: VehicleInfo, now: float) -> Any:
    """ATTITUDE [rad, rad/s]; the rates are the Euler-angle rates the sensor packet carries."""
    s = frame.state
    return _M.attitude_encode(_ms(info, now), s.roll_rad, s.pitch_rad, s.yaw_rad, s.roll_rate_radps,
                              s.pitch_rate_radps, s.yaw_rate_radps)


def depth_messages(frame: TelemetryFrame, info: VehicleInfo, now: float) -> list[Any]:
    """Depth as ArduSub reports it: VFR_HUD.alt and GLOBAL_POSITION_INT.relative_alt are minus the depth."""
    s = frame.state
    depth, rate = s.depth_m, s.depth_rate_mps
    heading = int(round(math.degrees(s.yaw_rad))) % 360
    ms = _ms(info, now)
    gauge_pa = FLUID_DENSITY_KGPM3 * _G * depth
    return [
        _M.vfr_hud_encode(0.0, 0.0, heading, _throttle_pct(frame, info), -depth, -rate),
        # No position fix: lat = lon = 0; the surface is altitude 0 (AMSL and relative alike).
        _M.global_position_int_encode(ms, 0, 0, int(round(-depth * 1000)), int(round(-depth * 1000)), 0, 0,
                                      int(round(rate * 100)), (heading * 100) % 36000),
        # Temperature is not measured: 0.
        _M.scaled_pressure2_encode(ms, (SURFACE_PRESSURE_PA + gauge_pa) / 100.0, gauge_pa / 100.0, 0),
    ]


def _throttle_pct(frame: TelemetryFrame, info: VehicleInfo) -> int:
    vertical = [frame.thrust_n[i] for i in info.vertical if i < len(frame.thrust_n)] or [0.0]
    return int(round(100 * min(1.0, max(abs(t) for t in vertical) / info.thrust_limit_n)))


def pwm_of(thrust_n: float, limit_n: float) -> int:
    """The PWM [µs] that stands for ``thrust_n``: 1500 + 400 * thrust / limit, within 1100-1900."""
    if not math.isfinite(thrust_n) or limit_n <= 0:
        return PWM_NEUTRAL_US
    ratio = max(-1.0, min(1.0, thrust_n / limit_n))
    return int(round(PWM_NEUTRAL_US + PWM_SPAN_US * ratio))


def servo_output(frame: TelemetryFrame, info: VehicleInfo, now: float) -> Any:
    """SERVO_OUTPUT_RAW: thrusters 1-8 on servos 1-8 (commanded force after saturation as PWM; 0: no thruster)."""
    pwm = [pwm_of(t, info.thrust_limit_n) for t in frame.thrust_n[:8]] + [0] * max(0, 8 - len(frame.thrust_n))
    return _M.servo_output_raw_encode(int((now - info.boot_monotonic) * 1e6) & 0xFFFFFFFF, 0, *pwm)


_SHORT = {"depth": "D", "pitch": "P", "integral": "I", "derivative": "DR", "theta": "TH", "sigma": "SG",
          "eta": "ET", "hat": "", "predicted": "PR", "unclipped": "UC", "clipped": "CL", "delta": "DL",
          "aug": "A", "nasf": "N", "pid": "", "l1": "L"}
_UNITS = {"n", "nm", "m", "s", "rad", "kg", "kgm2", "nspm", "nmsprad"}


def short_name(key: str) -> str:
    """An estimate's NAMED_VALUE_FLOAT name (at most 10 characters; docs/mavlink.md lists them)."""
    words = key.split("_")
    while len(words) > 1 and words[-1] in _UNITS:  # the unit suffix only: "u_m" is a name
        words.pop()
    return "".join(_SHORT.get(w, w).upper() for w in words)[:10] or key[:10].upper()


def named_values(frame: TelemetryFrame, info: VehicleInfo, now: float) -> list[Any]:
    """NAMED_VALUE_FLOAT: the held targets (TGT_DEPTH [m], TGT_PITCH [rad]) and the controller's estimates."""
    ms = _ms(info, now)
    out = []
    r = frame.reference
    for name, value in (("TGT_DEPTH", r.target_depth_m), ("TGT_PITCH", r.target_pitch_rad),
                        ("REF_DEPTH", r.depth_m), ("REF_PITCH", r.pitch_rad)):
        out.append(_M.named_value_float_encode(ms, name.encode(), math.nan if value is None else float(value)))
    for key, value in frame.estimates.items():
        out.append(_M.named_value_float_encode(ms, short_name(key).encode(),
                                               math.nan if value is None else float(value)))
    return out


def statustexts(severity: int, text: str, *, chunk_id: int) -> list[Any]:
    """STATUSTEXT of ``text``: one message, or MAVLink 2 chunks (``chunk_id``) of 50 characters, at most 4."""
    data = text.encode("ascii", "replace")
    if len(data) <= _TEXT_LEN:
        return [_M.statustext_encode(severity, data)]
    limit = _TEXT_LEN * _MAX_CHUNKS
    if len(data) > limit:
        data = data[: limit - 3] + b"..."
    chunks = [data[i:i + _TEXT_LEN] for i in range(0, len(data), _TEXT_LEN)]
    return [_M.statustext_encode(severity, chunk, chunk_id & 0xFFFF or 1, seq) for seq, chunk in enumerate(chunks)]


def alert_texts(previous: dict[str, str], frame: TelemetryFrame) -> Iterable[tuple[int, str, str, bool]]:
    """(severity, text, code, raised) for every alert raised or changed since ``previous`` (code -> message),
    and every one cleared (``raised`` False for a change of message and for a clearing)."""
    now = {a.code: a.message for a in frame.alerts}
    for alert in frame.alerts:
        if previous.get(alert.code) != alert.message:
            yield (SEVERITY.get(alert.severity, mavlink2.MAV_SEVERITY_INFO), f"{alert.code}: {alert.message}",
                   alert.code, alert.code not in previous)
    for code in previous:
        if code not in now:
            yield mavlink2.MAV_SEVERITY_INFO, f"{code} cleared", code, False
