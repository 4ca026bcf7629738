"""App. A.4's control scheme: nonlinear state feedback on pitch and yaw, roll by the disk, feed-forward.

1. **Nonlinear state feedback** (eq. A.5-A.7, Fossen 2002) on theta and psi:
   a_n = eta_dd_des - Kp e - Ki int(e) - Kd e_dot, a_b = T_Theta^-1 (a_n - T_Theta_dot nu),
   tau_des = M a_b + D nu + g(eta) (C neglected, as A.3.1), its pitch and yaw rows (roll is
   not actuated). The thrusters make tau_des through A.1: T1 = -T2 = tau_yaw / (2 L2),
   T4 = -T3 = tau_pitch / (2 L1); each motor's drive runs a speed loop to the speed of its
   thrust (``speed_loop_time_constant_s``) over the steady torque of eq. 3.14.
2. **Roll compensation** (A.4.2): from the torques the drives are about to apply and the
   motors' speeds, the predicted accelerations w_dot = (tau - K w|w|) / J give the thrusters'
   counter torques and load torques (:mod:`.dynamics`); the disk's motor is given the
   acceleration whose counter torque cancels their roll, -H_disk,x w_dot_disk + d_x = 0.
3. **Feed-forward** (A.4.3): minus the pitch and yaw of the same disturbances, the disk's
   counter torque included, added to tau_des (tau_desf = tau_des + tau_ff), predicted, as
   A.4.3 says, from the motors that tau_des alone would drive. The roll compensation then
   answers the torques of tau_desf. (Predicting the feed-forward again with its own effect
   does not converge near zero thrust: pitch motors -> their rotors' counter torque on roll
   -> the disk -> its pitch torque -> the pitch feed-forward has a loop gain above one at
   low pitch-motor speeds; docs/roll-disk.md.)

Each part is switchable (:class:`RollDiskControl`). Like the thesis' simulation (Matlab, mss),
the controller reads the true attitude, rates and motor speeds. The gyroscopic torques are not
compensated (A.3.2 neglects them; scenario 4 shows what that costs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from pydantic import BaseModel, ConfigDict, Field

from acrov_core.plant.kinematics import euler_rates
from .config import DISK, RollDiskParams, Rotor, Vec3, rotors
from .dynamics import clip_motor_torque, counter_torque, load_torque

__all__ = ["FeedbackGains", "RollDiskControl", "AttitudeReference", "ControlDecision", "RollDiskController"]

#: The feedback's triple closed-loop pole [rad/s] (docs/roll-disk.md: a decade below the drives' speed loop).
_POLE_RADPS = 2.5


class FeedbackGains(BaseModel):
    """PID of a_n (eq. A.5), the same on pitch and yaw: a triple pole at 2.5 rad/s, (s + 2.5)^3."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kp: float = Field(3 * _POLE_RADPS ** 2, ge=0, le=1e4, allow_inf_nan=False, description="K_P [1/s^2]")
    ki: float = Field(_POLE_RADPS ** 3, ge=0, le=1e4, allow_inf_nan=False, description="K_I [1/s^3]")
    kd: float = Field(3 * _POLE_RADPS, ge=0, le=1e4, allow_inf_nan=False, description="K_D [1/s]")
    integral_limit_rad_s: float = Field(0.5, gt=0, le=100, allow_inf_nan=False,
                                        description="|int(e) dt| is held within this [rad s] (anti-windup)")


class RollDiskControl(BaseModel):
    """Which parts of App. A.4's scheme run, and their tuning."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    roll_compensation: bool = Field(False, description="A.4.2: cancel the thrusters' roll with the disk")
    feedforward: bool = Field(False, description="A.4.3: add minus the predicted pitch and yaw disturbances")
    gains: FeedbackGains = FeedbackGains()
    speed_loop_time_constant_s: float = Field(
        0.04, gt=0, le=10, allow_inf_nan=False, description="Time constant of each motor drive's speed loop [s]")
    period_s: float = Field(0.01, gt=0, le=0.1, allow_inf_nan=False, description="Control period [s]")


@dataclass(frozen=True, slots=True)
class AttitudeReference:
    """Desired pitch and yaw with their first and second derivatives [rad, rad/s, rad/s^2]."""

    pitch_rad: float
    pitch_rate_radps: float
    pitch_acc_radps2: float
    yaw_rad: float
    yaw_rate_radps: float
    yaw_acc_radps2: float


@dataclass(frozen=True, slots=True)
class ControlDecision:
    """One period's motor torques [N m] (thrusters 1-4, disk) and what led to them."""

    torques_nm: tuple[float, ...]
    tau_des_nm: tuple[float, float]
    tau_ff_nm: tuple[float, float]
    disk_saturated: bool


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _t_theta_dot_nu(phi: float, theta: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """(d/dt T_Theta) nu for the Euler-rate matrix T_Theta(phi, theta) (eq. 3.5) [rad/s^2]."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    dphi, dtheta, _ = euler_rates(phi, theta, p, q, r)
    # d T / d phi and d T / d theta, times nu
    a = (cphi * tth * q - sphi * tth * r, -sphi * q - cphi * r, (cphi * q - sphi * r) / cth)
    b = ((sphi * q + cphi * r) / (cth * cth), 0.0, (sphi * q + cphi * r) * tth / cth)
    return (a[0] * dphi + b[0] * dtheta, a[1] * dphi + b[1] * dtheta, a[2] * dphi + b[2] * dtheta)


class RollDiskController:
    """App. A.4's scheme for one :class:`~.config.RollDiskParams` vehicle.

    Parameters
    ----------
    params : RollDiskParams
        The vehicle (the feedback cancels its hull's M, D and g, the compensation uses its rotors).
    control : RollDiskControl
    """

    def __init__(self, params: RollDiskParams, control: RollDiskControl) -> None:
        self.params = params
        self.control = control
        self.rotors: tuple[Rotor, ...] = rotors(params)
        self.integral = [0.0, 0.0]

    def step(self, eta: Sequence[float], nu: Sequence[float], speeds_radps: Sequence[float],
             ref: AttitudeReference) -> ControlDecision:
        """One period: the motor torques for the attitude ``eta`` (phi, theta, psi) and rates ``nu`` (p, q, r)."""
        tau_des = self._feedback(eta, nu, ref)
        ff = (0.0, 0.0)
        if self.control.feedforward:
            # A.4.3 as the thesis computes it: from the motors that tau_des alone would drive.
            first = self._thruster_torques(tau_des[0], tau_des[1], speeds_radps)
            d0 = self._thruster_disturbance(first, speeds_radps)
            _, disk_ct0, _ = self._disk(d0, speeds_radps[DISK])
            ff = (-(d0[1] + disk_ct0[1]), -(d0[2] + disk_ct0[2]))
        torques = self._thruster_torques(tau_des[0] + ff[0], tau_des[1] + ff[1], speeds_radps)
        # The disk answers the torques the thrusters will really get (tau_desf's).
        disk_torque, _, saturated = self._disk(self._thruster_disturbance(torques, speeds_radps), speeds_radps[DISK])
        torques.append(disk_torque)
        return ControlDecision(tuple(torques), tau_des, ff, saturated)

    # --- A.5-A.7 ---------------------------------------------------------------------
    def _feedback(self, eta: Sequence[float], nu: Sequence[float], ref: AttitudeReference) -> tuple[float, float]:
        g, hull, h = self.control.gains, self.params.hull, self.control.period_s
        phi, theta, psi = eta
        p, q, r = nu
        _, dtheta, dpsi = euler_rates(phi, theta, p, q, r)
        e = (theta - ref.pitch_rad, _wrap(psi - ref.yaw_rad))
        e_dot = (dtheta - ref.pitch_rate_radps, dpsi - ref.yaw_rate_radps)
        lim = g.integral_limit_rad_s
        self.integral = [max(-lim, min(lim, i + ei * h)) for i, ei in zip(self.integral, e)]
        a_theta = ref.pitch_acc_radps2 - g.kp * e[0] - g.ki * self.integral[0] - g.kd * e_dot[0]
        a_psi = ref.yaw_acc_radps2 - g.kp * e[1] - g.ki * self.integral[1] - g.kd * e_dot[1]
        tdn = _t_theta_dot_nu(phi, theta, p, q, r)
        v1, v2 = a_theta - tdn[1], a_psi - tdn[2]
        # The q and r rows of T_Theta^-1 (its first column is (1, 0, 0): the roll acceleration asked does not matter).
        sphi, cphi, cth = math.sin(phi), math.cos(phi), math.cos(theta)
        a_q = cphi * v1 + sphi * cth * v2
        a_r = -sphi * v1 + cphi * cth * v2
        _, _, _, _, iy, iz = hull.total_mass_diag
        d = hull.damping_diag
        g5 = hull.righting_moment_nm * math.sin(theta)  # App. E's g(eta), as vehicle.state_derivative
        return (iy * a_q + d[4] * q + g5, iz * a_r + d[5] * r)

    # --- A.1 and the drives ----------------------------------------------------------
    def _thruster_torques(self, tau_pitch: float, tau_yaw: float, speeds: Sequence[float]) -> list[float]:
        p = self.params
        t_yaw = tau_yaw / (2.0 * p.yaw_lever_m)
        t_pitch = tau_pitch / (2.0 * p.pitch_lever_m)
        thrusts = (t_yaw, -t_yaw, -t_pitch, t_pitch)
        out = []
        for rot, t, w in zip(self.rotors, thrusts, speeds):
            y = rot.yoerger
            w_des = math.copysign(math.sqrt(abs(t) / y.thrust_coefficient_ns2prad2), t)
            tau = (y.shaft_damping_nms2prad2 * w_des * abs(w_des)
                   + y.shaft_inertia_kgm2 * (w_des - w) / self.control.speed_loop_time_constant_s)
            out.append(clip_motor_torque(w, tau, p))
        return out

    def _thruster_disturbance(self, torques: Sequence[float], speeds: Sequence[float]) -> Vec3:
        """Predicted counter plus load torques of thrusters 1-4 with these torques [N m]."""
        thr = self.rotors[:DISK]
        accel = [(t - r.yoerger.shaft_damping_nms2prad2 * w * abs(w)) / r.yoerger.shaft_inertia_kgm2
                 for r, t, w in zip(thr, torques, speeds)]
        thrusts = [r.yoerger.thrust_coefficient_ns2prad2 * w * abs(w) for r, w in zip(thr, speeds)]
        ct = counter_torque(thr, accel)
        lt = load_torque(thr, self.params, thrusts)
        return (ct[0] + lt[0], ct[1] + lt[1], ct[2] + lt[2])

    # --- A.4.2 -----------------------------------------------------------------------
    def _disk(self, disturbance: Vec3, w: float) -> tuple[float, Vec3, bool]:
        """The disk motor's torque, the counter torque it makes, and whether it fell short."""
        rot = self.rotors[DISK]
        y = rot.yoerger
        drag = y.shaft_damping_nms2prad2 * w * abs(w)
        if self.control.roll_compensation:
            accel_asked = disturbance[0] / rot.momentum_axis[0]
            asked = y.shaft_inertia_kgm2 * accel_asked + drag
            torque = clip_motor_torque(w, asked, self.params)
            saturated = abs(torque - asked) > 1e-12
        else:
            torque, saturated = 0.0, False
        accel = (torque - drag) / y.shaft_inertia_kgm2
        return torque, counter_torque((rot,), (accel,)), saturated
