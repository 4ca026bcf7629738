"""Propeller shaft dynamics (ch. 3.4.1): Yoerger's one-state model, integrated exactly.

Yoerger, Cooke and Slotine (1990), thesis eq. 3.14-3.15, with the thrust of eq. 3.22:

    J_m n_dot + K_n|n| n |n| = tau_m        (3.14)
    T = C_T n |n|                          (3.15 with 3.22, axial flow u_p = 0)

n the shaft speed [rad/s], J_m the rotor plus propeller inertia [kg m^2], K_n|n| the
quadratic damping of the shaft [N m s^2/rad^2], tau_m the motor torque [N m], T the thrust
[N] and C_T the thrust coefficient [N s^2/rad^2]. Its steady state is T = (C_T / K_n|n|) tau_m,
so a force command F maps to the torque tau_m = (K_n|n| / C_T) F (:meth:`YoergerPropeller.torque_for_thrust`).
Unlike a first-order lag, the response time depends on the amplitude: linearised about a
steady speed n0 the thrust has the time constant J_m / (2 K_n|n| |n0|), slow near zero thrust.

For a constant torque the equation has a closed-form solution (tanh, coth, tan and the
hyperbolic decay 1 / (1 + k t) branches, :func:`yoerger_speed`), so a step of any length is exact:
no stiffness, no sub-steps. The defaults are App. A's Table A.1 (J_m = 5.7e-7 + 1.59e-6 kg m^2
rotor plus propeller, K = 9.25e-8) and our C_T (1.1 N at about 300 rad/s): a thrust time constant near
0.04 s at 1.1 N and 0.13 s at 0.1 N. App. A's roll study reuses :class:`YoergerPropeller`.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["YoergerParams", "YoergerPropeller", "yoerger_speed"]


class YoergerParams(BaseModel):
    """Parameters of Yoerger's one-state model (eq. 3.14) and the thrust map (eq. 3.22)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    shaft_inertia_kgm2: float = Field(
        2.16e-6, gt=0, le=1.0, allow_inf_nan=False,
        description="J_m, rotor plus propeller inertia [kg m^2] (Table A.1: 5.7e-7 + 1.59e-6)")
    shaft_damping_nms2prad2: float = Field(
        9.25e-8, gt=0, le=1.0, allow_inf_nan=False,
        description="K_n|n|, quadratic shaft damping [N m s^2/rad^2] (Table A.1's Kq)")
    thrust_coefficient_ns2prad2: float = Field(
        1.2e-5, gt=0, le=1.0, allow_inf_nan=False,
        description="C_T of T = C_T n|n| (eq. 3.22) [N s^2/rad^2] (ours: 1.1 N at about 300 rad/s)")

    def thrust_time_constant_s(self, thrust_n: float) -> float:
        """Time constant J_m / (2 K |n0|) of the thrust linearised at a steady ``thrust_n`` [s] (inf at 0)."""
        n0 = math.sqrt(abs(thrust_n) / self.thrust_coefficient_ns2prad2)
        return math.inf if n0 == 0.0 else self.shaft_inertia_kgm2 / (2.0 * self.shaft_damping_nms2prad2 * n0)


def _towards(x0: float, a: float, rate: float, t: float) -> float:
    """x(t) of x_dot = rate (a^2 - x^2), x0 >= 0, a >= 0 (the same-sign branch of eq. 3.14)."""
    if a == 0.0:
        return x0 / (1.0 + rate * x0 * t)  # free spin-down: hyperbolic decay
    ratio = x0 / a if x0 < a else a / x0
    if ratio >= 1.0:  # at the steady speed (to rounding: atanh(1) is infinite)
        return a
    s = a * rate * t
    if x0 < a:
        return a * math.tanh(s + math.atanh(ratio))
    return a / math.tanh(s + math.atanh(ratio))  # coth branch: spinning down to a from above


def yoerger_speed(speed_radps: float, torque_nm: float, dt_s: float, params: YoergerParams) -> float:
    """Exact shaft speed after ``dt_s`` of eq. 3.14 with the torque held [rad/s].

    Parameters
    ----------
    speed_radps : float
        Shaft speed n at the start [rad/s].
    torque_nm : float
        Motor torque tau_m, constant over the step [N m].
    dt_s : float
        Step [s], >= 0.
    params : YoergerParams
    """
    k, j = params.shaft_damping_nms2prad2, params.shaft_inertia_kgm2
    rate = k / j
    sign = 1.0 if torque_nm >= 0.0 else -1.0
    a = math.sqrt(abs(torque_nm) / k)  # |steady speed|
    x = sign * speed_radps  # speed along the torque's direction
    if x < 0.0:
        # Turning against the torque: y = -x obeys y_dot = -rate (a^2 + y^2), y = a tan(atan(y0/a) - a rate t)
        # (or y0 / (1 + rate y0 t) with no torque) until it stops, then it spins up with the torque.
        y0 = -x
        if a == 0.0:
            return sign * -(y0 / (1.0 + rate * y0 * dt_s))
        t_stop = math.atan(y0 / a) / (a * rate)
        if dt_s < t_stop:
            return sign * -(a * math.tan(math.atan(y0 / a) - a * rate * dt_s))
        dt_s, x = dt_s - t_stop, 0.0
    return sign * _towards(x, a, rate, dt_s)


class YoergerPropeller:
    """One propeller of Yoerger's model: the shaft speed as a state, thrust from eq. 3.22.

    Parameters
    ----------
    params : YoergerParams
    speed_radps : float
        Initial shaft speed [rad/s].
    """

    __slots__ = ("params", "speed_radps")

    def __init__(self, params: YoergerParams, speed_radps: float = 0.0) -> None:
        self.params = params
        self.speed_radps = speed_radps

    def thrust_at(self, speed_radps: float) -> float:
        """T = C_T n |n| [N] (eq. 3.22)."""
        return self.params.thrust_coefficient_ns2prad2 * speed_radps * abs(speed_radps)

    @property
    def thrust_n(self) -> float:
        """The thrust now [N]."""
        return self.thrust_at(self.speed_radps)

    def torque_for_thrust(self, thrust_n: float) -> float:
        """The motor torque whose steady state is ``thrust_n``: (K_n|n| / C_T) T [N m]."""
        p = self.params
        return p.shaft_damping_nms2prad2 / p.thrust_coefficient_ns2prad2 * thrust_n

    def set_thrust(self, thrust_n: float) -> None:
        """Put the shaft at the steady speed of ``thrust_n`` [N]: n = sign(T) sqrt(|T| / C_T)."""
        n = math.sqrt(abs(thrust_n) / self.params.thrust_coefficient_ns2prad2)
        self.speed_radps = n if thrust_n >= 0.0 else -n

    def shaft_acceleration(self, torque_nm: float) -> float:
        """n_dot = (tau_m - K n|n|) / J_m now [rad/s^2] (eq. 3.14; App. A's counter torque J_m n_dot)."""
        p, n = self.params, self.speed_radps
        return (torque_nm - p.shaft_damping_nms2prad2 * n * abs(n)) / p.shaft_inertia_kgm2

    def advance(self, torque_nm: float, dt_s: float) -> float:
        """Advance by ``dt_s`` with the torque held; returns the *mean* thrust over the step [N].

        The speed is exact (:func:`yoerger_speed`); the mean thrust is Simpson's rule on the
        exact thrust at the start, middle and end (the plant holds it over its RK4 step, as
        the first-order lag's exact mean).
        """
        n0 = self.speed_radps
        n_mid = yoerger_speed(n0, torque_nm, 0.5 * dt_s, self.params)
        n1 = yoerger_speed(n_mid, torque_nm, 0.5 * dt_s, self.params)
        self.speed_radps = n1
        return (self.thrust_at(n0) + 4.0 * self.thrust_at(n_mid) + self.thrust_at(n1)) / 6.0
