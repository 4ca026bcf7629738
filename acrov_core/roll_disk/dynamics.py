"""The roll-disk vehicle's dynamics: App. A.3.2's disturbance torques and the plant that feels them.

The hull is the project's 6-DOF plant (:func:`~acrov_core.plant.vehicle.state_derivative`, Fossen's
eq. 3.6-3.9); the five motors add one state each, their speed w relative to the hull, with
Yoerger's one-state model (eq. 3.14, :func:`~acrov_core.plant.propellers.yoerger_speed`, exact for
the torque held over a step). Each rotor's angular momentum is H w (:class:`~.config.Rotor`),
so the hull's equation gains, as App. A.3.2's w_d = -tau_ct - Q - tau_gyro,

- the inertial counter torques -sum H_i w_dot_i (:func:`counter_torque`: tau_ctm and tau_ctp
  of A.3.2 at once: H = J_m a + J_p / G b);
- the propellers' load torques -sum Kq n_i|n_i| b_i (:func:`load_torque`), the water's
  torque on each propeller, which the gear and the motor pass to the hull;
- the gyroscopic torques -nu x sum H_i w_i (:func:`gyroscopic_torque`), switchable.

Derived from d/dt (I nu + sum H_i w_i) + nu x (I nu + sum H_i w_i) = external torques
(Euler's equation of the hull and its rotors, the rotors' spin relative to the hull): the
motors' own torques are internal and cancel, so with no water and no gravity the angular
momentum R (I nu + sum H w) is constant (a test checks it). The thesis writes the gyroscopic
term as + J w ^ nu with w_d = -tau_gyro; the sign above is Euler's, checked by that test.
The disk's air drag is internal too (the air is inside the hull): it only slows the disk.
"""

from __future__ import annotations

from typing import Sequence

from acrov_core.plant.propellers import yoerger_speed
from acrov_core.plant.vehicle import DynamicsConstants, state_derivative
from .config import DISK, RollDiskParams, Rotor, Vec3, rotors

__all__ = [
    "counter_torque",
    "load_torque",
    "gyroscopic_torque",
    "thrust_wrench",
    "motor_torque_limit",
    "clip_motor_torque",
    "RollDiskPlant",
]


def _cross(a: Sequence[float], b: Sequence[float]) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def counter_torque(rots: Sequence[Rotor], accelerations_radps2: Sequence[float]) -> Vec3:
    """-sum H_i w_dot_i: the inertial counter torques of the motors and what they drive [N m] (A.3.2)."""
    x = y = z = 0.0
    for rot, a in zip(rots, accelerations_radps2):
        hx, hy, hz = rot.momentum_axis
        x -= hx * a
        y -= hy * a
        z -= hz * a
    return (x, y, z)


def load_torque(rots: Sequence[Rotor], params: RollDiskParams, thrusts_n: Sequence[float]) -> Vec3:
    """The water's load torque on the propellers, -(Kq / C_T) T_i b_i, felt by the hull [N m] (A.3.2's -Q).

    Q_i = Kq n_i|n_i| at the propeller's speed n_i, and T_i = C_T n_i|n_i|, so Q_i = (Kq / C_T) T_i.
    """
    k = params.load_coefficient_nms2prad2 / params.thrust_coefficient_ns2prad2
    x = y = z = 0.0
    for rot, t in zip(rots, thrusts_n):
        if rot.pushes:
            bx, by, bz = rot.driven_axis
            x -= k * t * bx
            y -= k * t * by
            z -= k * t * bz
    return (x, y, z)


def gyroscopic_torque(rots: Sequence[Rotor], speeds_radps: Sequence[float], pqr: Sequence[float]) -> Vec3:
    """-nu x sum H_i w_i: the rotors' gyroscopic torques on the hull [N m] (A.3.2)."""
    hx = hy = hz = 0.0
    for rot, w in zip(rots, speeds_radps):
        hx += rot.momentum_axis[0] * w
        hy += rot.momentum_axis[1] * w
        hz += rot.momentum_axis[2] * w
    cx, cy, cz = _cross(pqr, (hx, hy, hz))
    return (-cx, -cy, -cz)


def thrust_wrench(rots: Sequence[Rotor], thrusts_n: Sequence[float]) -> tuple[float, ...]:
    """Forces and moments of the thrusts about the centre of buoyancy [N, N m] (A.1's T K w|w|)."""
    out = [0.0] * 6
    for rot, t in zip(rots, thrusts_n):
        if not rot.pushes:
            continue
        f = (t * rot.thrust_axis[0], t * rot.thrust_axis[1], t * rot.thrust_axis[2])
        m = _cross(rot.position_m, f)
        for i in range(3):
            out[i] += f[i]
            out[3 + i] += m[i]
    return tuple(out)


def motor_torque_limit(speed_radps: float, torque_nm: float, params: RollDiskParams) -> float:
    """The largest |torque| the motor gives at this speed in the torque's direction [N m].

    A DC motor's torque-speed line: driving (torque along the speed) at most
    tau_s (1 - |w| / w0), zero at the no-load speed w0; braking at most tau_s (the drive's
    current limit, that of stall).
    """
    tau_s = params.motor_stall_torque_nm
    if torque_nm * speed_radps > 0.0:
        return tau_s * max(0.0, 1.0 - abs(speed_radps) / params.motor_no_load_speed_radps)
    return tau_s


def clip_motor_torque(speed_radps: float, torque_nm: float, params: RollDiskParams) -> float:
    """``torque_nm`` within :func:`motor_torque_limit` [N m]."""
    limit = motor_torque_limit(speed_radps, torque_nm, params)
    return max(-limit, min(limit, torque_nm))


class RollDiskPlant:
    """The four-thruster vehicle with its disk: the 6-DOF hull plus five motor speeds.

    Starts at rest, level, at ``yaw_rad``, deep (no free surface, no bottom: App. A studies
    orientation only), every motor stopped.

    Parameters
    ----------
    params : RollDiskParams
    yaw_rad : float
        Initial yaw [rad].
    """

    #: Depth of the start [m]: far from the surface and the bottom.
    START_DEPTH_M = 50.0

    def __init__(self, params: RollDiskParams, *, yaw_rad: float = 0.0) -> None:
        self.params = params
        self.rotors = rotors(params)
        self.constants = DynamicsConstants.build(params.hull, pool_depth_m=1e6, bottom_stiffness_npm=0.0,
                                                 bottom_damping_nspm=0.0)
        self.state: list[float] = [0.0] * 12
        self.state[2] = self.START_DEPTH_M
        self.state[5] = yaw_rad
        self.speeds_radps: list[float] = [0.0] * len(self.rotors)
        self.torques_nm: list[float] = [0.0] * len(self.rotors)
        self.thrusts_n: list[float] = [0.0] * len(self.rotors)
        self.t_s = 0.0

    def thrust_at(self, i: int, speed_radps: float) -> float:
        """Thrust of rotor ``i`` at motor speed w: C_T (w / G)|w / G| [N] (0 for the disk)."""
        rot = self.rotors[i]
        return rot.yoerger.thrust_coefficient_ns2prad2 * speed_radps * abs(speed_radps) if rot.pushes else 0.0

    def angular_momentum(self) -> Vec3:
        """I nu + sum H_i w_i in the earth frame [N m s] (constant without external torques)."""
        from acrov_core.plant.kinematics import R

        ix, iy, iz = self.constants.mass[3:6]
        p, q, r = self.state[9:12]
        h = [ix * p, iy * q, iz * r]
        for rot, w in zip(self.rotors, self.speeds_radps):
            for k in range(3):
                h[k] += rot.momentum_axis[k] * w
        rot_m = R(self.state[3], self.state[4], self.state[5])
        return (float(rot_m[0] @ h), float(rot_m[1] @ h), float(rot_m[2] @ h))

    def advance(self, torques_nm: Sequence[float], dt_s: float) -> None:
        """Integrate ``dt_s`` with the motor torques held (clipped to each motor's torque-speed line).

        The motor speeds are exact (eq. 3.14 for a held torque, at the start, middle and end
        of the step); the hull's RK4 sees the step's mean counter torque and thrust, and the
        gyroscopic torque at each stage's speeds.
        """
        rots, p = self.rotors, self.params
        n = len(rots)
        applied = [clip_motor_torque(w, t, p) for w, t in zip(self.speeds_radps, torques_nm)]
        w0 = self.speeds_radps
        w_mid = [yoerger_speed(w, t, 0.5 * dt_s, r.yoerger) for w, t, r in zip(w0, applied, rots)]
        w1 = [yoerger_speed(w, t, 0.5 * dt_s, r.yoerger) for w, t, r in zip(w_mid, applied, rots)]
        # Simpson's mean of T = C_T w|w| over the step (as YoergerPropeller.advance).
        thrusts = [(self.thrust_at(i, w0[i]) + 4.0 * self.thrust_at(i, w_mid[i]) + self.thrust_at(i, w1[i])) / 6.0
                   for i in range(n)]
        accel = [(b - a) / dt_s for a, b in zip(w0, w1)]
        wrench = list(thrust_wrench(rots, thrusts))
        ct = counter_torque(rots, accel)
        lt = load_torque(rots, p, thrusts)
        for k in range(3):
            wrench[3 + k] += ct[k] + lt[k]
        self.state = self._rk4(self.state, wrench, (w0, w_mid, w_mid, w1), dt_s)
        self.speeds_radps = w1
        self.torques_nm = applied
        self.thrusts_n = thrusts
        self.t_s += dt_s

    def _rk4(self, state: list[float], wrench: list[float], stage_speeds: tuple[list[float], ...],
             dt: float) -> list[float]:
        c, gyro = self.constants, self.params.gyroscopic
        zero = (0.0, 0.0, 0.0)

        def f(s: list[float], speeds: list[float]) -> list[float]:
            tau = wrench
            if gyro:
                g = gyroscopic_torque(self.rotors, speeds, s[9:12])
                tau = [*wrench[:3], wrench[3] + g[0], wrench[4] + g[1], wrench[5] + g[2]]
            return state_derivative(s, tau, zero, c)

        k1 = f(state, stage_speeds[0])
        k2 = f([x + 0.5 * dt * k for x, k in zip(state, k1)], stage_speeds[1])
        k3 = f([x + 0.5 * dt * k for x, k in zip(state, k2)], stage_speeds[2])
        k4 = f([x + dt * k for x, k in zip(state, k3)], stage_speeds[3])
        h = dt / 6.0
        return [x + h * (a + 2.0 * b + 2.0 * cc + d) for x, a, b, cc, d in zip(state, k1, k2, k3, k4)]

    @property
    def disk_speed_radps(self) -> float:
        """The disk motor's speed [rad/s]."""
        return self.speeds_radps[DISK]

    @property
    def orientation_rad(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) [rad]."""
        return (self.state[3], self.state[4], self.state[5])

