"""The emulated ArduSub's own controllers: ALT_HOLD's depth hold and the stabilised modes' attitude hold.

Written from ArduPilot's source (read, not copied; docs/ardusub.md names each function):

- ``libraries/AC_AttitudeControl/AC_PosControl.cpp`` ``init_U_controller`` and ``update_U_controller``
  with the Sub defaults at the top of that file (``POSCONTROL_POS_Z_P`` 3.0, ``_VEL_Z_P`` 8.0,
  ``_ACC_Z_P`` 0.5, ``_ACC_Z_I`` 0.1, ``_ACC_Z_IMAX`` 100 raised to the hover throttle x 1000,
  ``_ACC_Z_FILT_HZ`` 20): position error -> climb rate (``AC_P_1D``'s square-root controller),
  climb-rate error -> acceleration (P), acceleration error -> throttle (PID), plus the hover throttle;
  at the start the target is the current depth and the acceleration integrator is set so that the
  output is the throttle the attitude controller last had (``_attitude_control.get_throttle_in()``);
- ``AC_AttitudeControl_Sub.h``'s defaults (``AC_ATC_SUB_ANGLE_P`` 6.0, ``AC_ATC_SUB_RATE_RP_P`` 0.135,
  ``_I`` 0.09, ``_D`` 0.0036, ``_IMAX`` 0.444, ``AC_ATC_SUB_RATE_YAW_P`` 0.18, ``_I`` 0.018, ``_IMAX``
  0.222): the angle error times the angle P is the rate target, the rate PID's output the motors'
  roll, pitch or yaw input; ``relax_attitude_controllers`` (a mode's start, or disarmed) zeroes
  the integrators and holds the current attitude.

Units are ArduPilot's inside (cm, cm/s, cm/s^2, throttle in [0, 1] with 0.5 neutral, the
:data:`HOVER_THROTTLE` of the 6DOF frame), SI at the interface. The square-root controller's
acceleration limit is PILOT_ACCEL_Z; the vertical speed is held to PILOT_SPEED_UP / _DN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["HOVER_THROTTLE", "Pid", "DepthHold", "AttitudeHold", "sqrt_controller"]

#: The 6DOF frame's neutral throttle: 0.5 is no vertical thrust (AP_Motors6DOF's bidirectional throttle 2 (t - 0.5)).
HOVER_THROTTLE = 0.5


def sqrt_controller(error: float, p: float, accel_max: float) -> float:
    """``AP_Math`` ``sqrt_controller``: linear near zero, the square root of a constant deceleration beyond."""
    if accel_max <= 0.0 or p <= 0.0:
        return error * p
    linear = accel_max / (p * p)
    if error > linear:
        return math.sqrt(2.0 * accel_max * (error - linear / 2.0))
    if error < -linear:
        return -math.sqrt(2.0 * accel_max * (-error - linear / 2.0))
    return error * p


@dataclass
class Pid:
    """``AC_PID``: P on the filtered error, I clipped to +-imax (frozen while the output saturates), D."""

    p: float
    i: float
    d: float
    imax: float
    filt_hz: float
    integrator: float = 0.0
    _error: float | None = None
    _derivative: float = 0.0

    def reset(self, integrator: float = 0.0) -> None:
        self.integrator = max(-self.imax, min(self.imax, integrator))
        self._error, self._derivative = None, 0.0

    def update(self, target: float, measured: float, dt: float, *, limit: bool = False) -> float:
        raw = target - measured
        if self._error is None:
            self._error = raw
        else:
            alpha = dt / (dt + 1.0 / (2.0 * math.pi * self.filt_hz)) if self.filt_hz > 0 else 1.0
            previous = self._error
            self._error += alpha * (raw - self._error)
            self._derivative = (self._error - previous) / dt if dt > 0 else 0.0
        if not limit or (self.integrator * self._error < 0):  # AC_PID: only unwinding while limited
            self.integrator = max(-self.imax, min(self.imax, self.integrator + self._error * self.i * dt))
        return self.p * self._error + self.integrator + self.d * self._derivative


@dataclass
class DepthHold:
    """AC_PosControl's vertical (U) axis with ArduSub's defaults; positions up-positive as ArduPilot's."""

    pos_p: float = 3.0
    vel_p: float = 8.0
    accel: Pid = field(default_factory=lambda: Pid(0.5, 0.1, 0.0, max(100.0, HOVER_THROTTLE * 1000.0), 20.0))
    speed_up_cms: float = 50.0
    speed_down_cms: float = 50.0
    accel_max_cmss: float = 100.0
    target_up_cm: float = 0.0
    throttle: float = HOVER_THROTTLE

    def init(self, pos_up_cm: float, throttle_in: float) -> None:
        """``init_U_controller``: hold here, the acceleration integrator giving ``throttle_in`` [0..1]."""
        self.target_up_cm = pos_up_cm
        self.accel.reset((throttle_in - HOVER_THROTTLE) * 1000.0)
        self.throttle = throttle_in

    def update(self, dt: float, climb_rate_cms: float, pos_up_cm: float, vel_up_cms: float,
               accel_up_cmss: float) -> float:
        """``set_pos_target_U_from_climb_rate_cm`` + ``update_U_controller``: the throttle in [0, 1]."""
        climb = max(-self.speed_down_cms, min(self.speed_up_cms, climb_rate_cms))
        self.target_up_cm += climb * dt
        vel_target = sqrt_controller(self.target_up_cm - pos_up_cm, self.pos_p, self.accel_max_cmss) + climb
        vel_target = max(-self.speed_down_cms, min(self.speed_up_cms, vel_target))
        accel_target = self.vel_p * (vel_target - vel_up_cms)
        limited = self.throttle <= 0.0 or self.throttle >= 1.0
        out = HOVER_THROTTLE + 0.001 * self.accel.update(accel_target, accel_up_cmss, dt, limit=limited)
        self.throttle = max(0.0, min(1.0, out))
        return self.throttle


@dataclass
class AttitudeHold:
    """The roll, pitch and yaw angle P + rate PID of AC_AttitudeControl_Sub (radians inside)."""

    angle_p: float = 6.0
    roll: Pid = field(default_factory=lambda: Pid(0.135, 0.09, 0.0036, 0.444, 30.0))
    pitch: Pid = field(default_factory=lambda: Pid(0.135, 0.09, 0.0036, 0.444, 30.0))
    yaw: Pid = field(default_factory=lambda: Pid(0.18, 0.018, 0.0, 0.222, 5.0))
    heading_rad: float = 0.0

    def relax(self, yaw_rad: float) -> None:
        """``relax_attitude_controllers``: integrators zero, the current heading held."""
        for pid in (self.roll, self.pitch, self.yaw):
            pid.reset()
        self.heading_rad = yaw_rad

    def update(self, dt: float, target_roll_rad: float, target_pitch_rad: float, yaw_rate_rad_s: float,
               attitude: tuple[float, float, float], rates: tuple[float, float, float]) -> tuple[float, float, float]:
        """The motors' (roll, pitch, yaw) inputs in [-1, 1] for the target angles and yaw rate."""
        roll, pitch, yaw = attitude
        p, q, r = rates
        if yaw_rate_rad_s != 0.0:
            self.heading_rad = yaw
        yaw_error = math.remainder(self.heading_rad - yaw, 2.0 * math.pi)
        out = (self.roll.update(self.angle_p * (target_roll_rad - roll), p, dt),
               self.pitch.update(self.angle_p * (target_pitch_rad - pitch), q, dt),
               self.yaw.update(self.angle_p * yaw_error + yaw_rate_rad_s, r, dt))
        return (max(-1.0, min(1.0, out[0])), max(-1.0, min(1.0, out[1])), max(-1.0, min(1.0, out[2])))
