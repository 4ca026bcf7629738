"""Nonlinear adaptive state feedback, NASF (Fossen 2002; thesis eq. 4.6-4.18, Table 8.1).

The control law is linear in the model parameters (eq. 4.7, 4.12):

    tau_r = Phi_r(a_b, nu, eta) theta_hat,  theta_hat = [Mz, Dz, W-B, Mtheta, Dtheta, zG W]   (4.13)

    Phi_r = [[a_bz, w, -cos(theta) cos(phi), 0,       0, 0         ],
             [0,    0, 0,                   a_btheta, q, sin(theta)]]                       (4.14)

with the commanded acceleration in the earth frame (eq. 4.15)

    a_n = eta_dd_des - Kp e - Ki int(e) - Kd e_dot,   e = eta - eta_des,

mapped to the body frame (eq. 4.8, 4.16). With the reduced inverse kinematics
nu_r = J_r^-1 eta_dot_r, J_r^-1 = diag(cos(phi) cos(theta), cos(phi)) (the z and theta rows of
Fossen's J^-1 with the horizontal rates left out, as the thesis does), a_b = d/dt(J_r^-1 eta_dot)
gives

    a_bz     = cos(phi) cos(theta) a_nz - (sin(theta) cos(phi) theta_dot + cos(theta) sin(phi) phi_dot) z_dot
    a_btheta = cos(phi) a_ntheta - sin(phi) phi_dot theta_dot,

which is eq. 4.16 written with the exact derivative of J_r^-1 (the printed J_dot term drops a
cos(phi) factor; the difference is second order in roll). The update law (eq. 4.10, 4.17)

    theta_hat_dot = -Gamma Phi_r^T diag(cos(phi) cos(theta), cos(phi)) y_A,  y_A = c0 e + c1 e_dot   (4.11, 4.18)

is integrated with forward Euler at the control period (Gamma = 1 is slow against 100 ms).
Which parameters adapt is configurable; the thesis' experiments adapted W-B and zG W only.

Our additions, all documented: the estimates are kept inside physical safety ranges (Fossen's
law has no projection: a bounded estimate is what keeps a dropout or a saturation from ever
producing an infinite command), the integrator stops growing while its axis saturates
(conditional integration), and an invalid sample holds the output and freezes the state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from acrov_core.plant.kinematics import reduced_J_inv
from ..signals import Reference, SensorSample, Wrench
from .base import AuthorityTerm, Controller, DepthLaw, Estimate, Linearisation

__all__ = ["NASFGains", "NASFController", "NASFLinearisation", "PARAMETER_NAMES", "SAFETY_BOUNDS", "regressor",
           "body_acceleration", "combined_error"]

#: Order of theta_hat (eq. 4.13) and the telemetry names (units in the names).
PARAMETER_NAMES = ("mz_kg", "dz_nspm", "wmb_n", "mtheta_kgm2", "dtheta_nmsprad", "zgw_nm")
_STATE_KEYS = tuple(f"nasf_{name}" for name in PARAMETER_NAMES)

#: Safety ranges of the estimates (ours; physical orders of magnitude, wide).
SAFETY_BOUNDS = (
    (0.3, 30.0),     # Mz [kg]
    (0.0, 120.0),    # Dz [N s/m]
    (-10.0, 10.0),   # W - B [N]
    (1e-3, 1.0),     # Mtheta [kg m^2]
    (0.0, 5.0),      # Dtheta [N m s/rad]
    (-5.0, 5.0),     # zG W [N m]
)

Gain = Annotated[float, Field(ge=0, le=1e4, allow_inf_nan=False)]


class NASFGains(BaseModel):
    """NASF gains and initial estimates (Table 8.1), SI units."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    c0: Gain = Field(0.3, description="Combined-error weight on e, y_A = c0 e + c1 e_dot (eq. 4.11) [1/s]")
    c1: Gain = Field(0.1, description="Combined-error weight on e_dot (eq. 4.11) [-]")
    depth_kp: Gain = Field(1.0, description="Kp_z of a_n (eq. 4.15) [1/s^2]")
    depth_ki: Gain = Field(0.042, description="Ki_z of a_n [1/s^3]")
    depth_kd: Gain = Field(1.0, description="Kd_z of a_n [1/s]")
    pitch_kp: Gain = Field(0.4, description="Kp_theta of a_n [1/s^2]")
    pitch_ki: Gain = Field(2.0, description="Ki_theta of a_n [1/s^3]")
    pitch_kd: Gain = Field(0.6, description="Kd_theta of a_n [1/s]")
    gamma: Gain = Field(1.0, description="Adaptation gain Gamma (eq. 4.10), the same for every parameter")
    mz0_kg: float = Field(3.0, gt=0, le=100, allow_inf_nan=False, description="Initial Mz [kg]")
    dz0_nspm: float = Field(0.2, ge=0, le=120, allow_inf_nan=False, description="Initial Dz [N s/m]")
    wmb0_n: float = Field(-1.2, ge=-10, le=10, allow_inf_nan=False, description="Initial W - B [N]")
    mtheta0_kgm2: float = Field(0.1, gt=0, le=1, allow_inf_nan=False, description="Initial Mtheta [kg m^2]")
    dtheta0_nmsprad: float = Field(0.01, ge=0, le=5, allow_inf_nan=False, description="Initial Dtheta [N m s/rad]")
    zgw0_nm: float = Field(0.05, ge=-5, le=5, allow_inf_nan=False, description="Initial zG W [N m]")
    adapt: tuple[bool, bool, bool, bool, bool, bool] = Field(
        (False, False, True, False, False, True),
        description="Which of [Mz, Dz, W-B, Mtheta, Dtheta, zGW] adapt (thesis: W-B and zGW)",
    )
    depth_integral_limit_m_s: float = Field(40.0, gt=0, le=1000, allow_inf_nan=False,
                                            description="Bound on int(e_z) [m s] (Ki Mz x 40 = 5 N, beyond the thrusters)")
    pitch_integral_limit_rad_s: float = Field(2.0, gt=0, le=100, allow_inf_nan=False,
                                              description="Bound on int(e_theta) [rad s] (Ki Mtheta x 2 = 0.4 N m)")

    def initial_estimates(self) -> np.ndarray:
        return np.array([self.mz0_kg, self.dz0_nspm, self.wmb0_n, self.mtheta0_kgm2, self.dtheta0_nmsprad,
                         self.zgw0_nm])


def combined_error(e: np.ndarray, e_dot: np.ndarray, c0: float, c1: float) -> np.ndarray:
    """y_A = c0 e + c1 e_dot (eq. 4.11, 4.18)."""
    return c0 * e + c1 * e_dot


def body_acceleration(a_n: np.ndarray, roll: float, pitch: float, roll_rate: float, pitch_rate: float,
                      depth_rate: float) -> np.ndarray:
    """Commanded body acceleration a_b = d/dt(J_r^-1 eta_dot) with eta_dd = a_n (eq. 4.8, 4.16).

    Parameters
    ----------
    a_n : array_like
        Commanded earth-frame acceleration [z_dd, theta_dd] [m/s^2, rad/s^2].
    roll, pitch : float
        phi, theta [rad].
    roll_rate, pitch_rate : float
        Euler rates phi_dot, theta_dot [rad/s].
    depth_rate : float
        z_dot [m/s].
    """
    cphi, sphi = math.cos(roll), math.sin(roll)
    cth, sth = math.cos(pitch), math.sin(pitch)
    a_bz = cphi * cth * a_n[0] - (sth * cphi * pitch_rate + cth * sphi * roll_rate) * depth_rate
    a_bt = cphi * a_n[1] - sphi * roll_rate * pitch_rate
    return np.array([a_bz, a_bt])


def regressor(a_b: np.ndarray, w: float, q: float, roll: float, pitch: float) -> np.ndarray:
    """The 2x6 regressor Phi_r of eq. 4.14 (body frame)."""
    cc = math.cos(pitch) * math.cos(roll)
    return np.array([
        [a_b[0], w, -cc, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, a_b[1], q, math.sin(pitch)],
    ])


def _finite_sample(s: SensorSample) -> bool:
    return s.valid and all(math.isfinite(v) for v in (s.depth_m, s.pitch_rad, s.roll_rad, s.depth_rate_mps,
                                                       s.pitch_rate_radps, s.roll_rate_radps))


def _finite_reference(r: Reference) -> bool:
    return all(math.isfinite(v) for v in (r.depth_m, r.pitch_rad, r.depth_rate_mps, r.pitch_rate_radps,
                                          r.depth_acc_mps2, r.pitch_acc_radps2))


@dataclass(frozen=True)
class NASFLinearisation(Linearisation):
    """The NASF error dynamics: a_n's PID (eq. 4.15) and the combined error y_A = c0 e + c1 e_dot (eq. 4.11).

    What App. B's gain conditions are about (checked per axis, depth then pitch). Gains per
    axis as (depth, pitch): ``kp`` [1/s^2], ``ki`` [1/s^3], ``kd`` [1/s]; ``c0`` [1/s], ``c1`` [-].
    """

    c0: float
    c1: float
    kp: tuple[float, float]
    ki: tuple[float, float]
    kd: tuple[float, float]


class NASFController(Controller[NASFGains]):
    """Fossen's nonlinear adaptive state feedback on depth and pitch (see module docstring)."""

    name = "nasf"
    Gains = NASFGains
    description = "NASF (eq. 4.6-4.18): Fossen's adaptive state feedback, Table 8.1 gains"
    colour = "tab:green"
    estimates = (Estimate("nasf_wmb_n", "NASF W-B", "N"), Estimate("nasf_zgw_nm", "NASF zG W", "N m"))

    @classmethod
    def linearisation(cls, gains: NASFGains) -> NASFLinearisation:
        return NASFLinearisation(c0=gains.c0, c1=gains.c1, kp=(gains.depth_kp, gains.pitch_kp),
                                 ki=(gains.depth_ki, gains.pitch_ki), kd=(gains.depth_kd, gains.pitch_kd))

    @classmethod
    def depth_authority_terms(cls, gains: NASFGains, *, error_m: float, horizon_s: float,
                              floats_up: bool) -> DepthLaw:
        """Level: ``Mz0 (Kp e + Ki min(e T, limit))`` plus the W - B adaptation ``Gamma c0 e T``.

        ``tau_z = Mz_hat a_bz + Dz_hat w - (W - B)_hat`` with ``a_n = -Kp e - Ki int(e)`` (eq.
        4.15); at a constant error ``w = 0`` and ``(W - B)_hat`` moves at ``Gamma c0 e`` (eq. 4.17,
        y_A = c0 e), within its safety range (towards its lower end when the vehicle floats up).
        ``Mz0`` is a lower bound (an adapting Mz_hat only grows for a constant error). The initial
        estimate ``wmb0_n`` is a model term, not authority: it is not counted (a wrong estimate, or
        a change of buoyancy, is what the loop must correct).
        """
        mz = gains.mz0_kg
        built = min(error_m * horizon_s, gains.depth_integral_limit_m_s)
        capped = error_m * horizon_s > gains.depth_integral_limit_m_s
        terms = [AuthorityTerm("P", mz * gains.depth_kp * error_m, ("depth_kp",)),
                 AuthorityTerm(f"I {'at its bound' if capped else f'over {horizon_s:g} s'}",
                               mz * gains.depth_ki * built,
                               ("depth_integral_limit_m_s",) if capped else ("depth_ki",))]
        if gains.adapt[2]:
            lo, hi = SAFETY_BOUNDS[2]
            room = gains.wmb0_n - lo if floats_up else hi - gains.wmb0_n
            terms.append(AuthorityTerm(f"W - B adaptation over {horizon_s:g} s",
                                       min(gains.gamma * gains.c0 * error_m * horizon_s, room), ("gamma",)))
        else:
            terms.append(AuthorityTerm("W - B adaptation (off)", 0.0, ("adapt (W - B)",)))
        return DepthLaw(tuple(terms),
                        f"only the model term wmb0_n = {gains.wmb0_n:g} N, not counted as authority, may offset it")

    def reset(self) -> None:
        g = self.gains
        self.theta_hat = g.initial_estimates()
        self.integral = np.zeros(2)   # int(e) [m s, rad s]
        self.output = Wrench(0.0, 0.0)
        self._last_ya = np.zeros(2)

    # --- the law ---------------------------------------------------------------------
    def _errors(self, s: SensorSample, r: Reference) -> tuple[np.ndarray, np.ndarray]:
        e = np.array([s.depth_m - r.depth_m, s.pitch_rad - r.pitch_rad])
        e_dot = np.array([s.depth_rate_mps - r.depth_rate_mps, s.pitch_rate_radps - r.pitch_rate_radps])
        return e, e_dot

    def _regressor(self, s: SensorSample, r: Reference, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        g = self.gains
        kp = np.array([g.depth_kp, g.pitch_kp])
        ki = np.array([g.depth_ki, g.pitch_ki])
        kd = np.array([g.depth_kd, g.pitch_kd])
        a_n = np.array([r.depth_acc_mps2, r.pitch_acc_radps2]) - kp * e - ki * self.integral - kd * e_dot
        a_b = body_acceleration(a_n, s.roll_rad, s.pitch_rad, s.roll_rate_radps, s.pitch_rate_radps,
                                s.depth_rate_mps)
        to_w, to_q = reduced_J_inv(s.roll_rad, s.pitch_rad)
        w = to_w * s.depth_rate_mps
        q = to_q * s.pitch_rate_radps
        return regressor(a_b, w, q, s.roll_rad, s.pitch_rad)

    def _adapt(self, phi: np.ndarray, s: SensorSample, y_a: np.ndarray) -> None:
        g = self.gains
        j_inv = np.array(reduced_J_inv(s.roll_rad, s.pitch_rad))
        rate = (-g.gamma * (phi.T @ (j_inv * y_a))).tolist()        # eq. 4.17
        # The rest on six floats, numpy's operations one by one (np.where, +, np.clip: the same
        # numbers; numpy's per-call cost on six elements was a tenth of a period).
        dt = self.context.period_s
        new = [t + dt * (r if adapt else 0.0) for t, r, adapt in zip(self.theta_hat.tolist(), rate, g.adapt)]
        if all(map(math.isfinite, new)):
            self.theta_hat = np.array([lo if v < lo else (hi if v > hi else v)
                                       for v, (lo, hi) in zip(new, SAFETY_BOUNDS)])

    def _integrate(self, e: np.ndarray) -> None:
        g = self.gains
        dt = self.context.period_s
        out = []
        for error, held, saturated, limit in zip(e.tolist(), self.integral.tolist(), self._saturated,
                                                 (g.depth_integral_limit_m_s, g.pitch_integral_limit_rad_s)):
            step = error * dt
            # Conditional integration: a saturated axis may only unwind (e > 0 asks for upward/nose-down
            # force, which is the sign of -int(e) in a_n).
            if saturated and step * held >= 0.0:
                step = 0.0
            v = held + step
            out.append(-limit if v < -limit else (limit if v > limit else v))
        self.integral = np.array(out)

    def step(self, sample: SensorSample, reference: Reference) -> Wrench:
        if not (_finite_sample(sample) and _finite_reference(reference)):
            return self.output
        e, e_dot = self._errors(sample, reference)
        self._integrate(e)
        phi = self._regressor(sample, reference, e, e_dot)
        tau_z, tau_theta = (phi @ self.theta_hat).tolist()   # eq. 4.12
        if not (math.isfinite(tau_z) and math.isfinite(tau_theta)):
            return self.output
        y_a = combined_error(e, e_dot, self.gains.c0, self.gains.c1)
        self._last_ya = y_a
        self._adapt(phi, sample, y_a)
        self.output = Wrench(tau_z, tau_theta)
        return self.output

    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None:
        """Bumpless: choose int(e) so that the next output equals ``current_output``.

        tau = Phi theta_hat is affine in int(e) through a_b (the Mz and Mtheta columns), so
        the integral that gives ``current_output`` is solved for per axis; what the integral
        bounds cannot absorb is left as a step.
        """
        self.reset()
        ref = reference or Reference.hold(sample.depth_m, sample.pitch_rad)
        if not (_finite_sample(sample) and _finite_reference(ref)):
            self.output = current_output
            return
        e, e_dot = self._errors(sample, ref)
        g = self.gains
        self.integral = np.zeros(2)
        tau0 = self._regressor(sample, ref, e, e_dot) @ self.theta_hat
        # d tau / d int(e): a_b depends on int(e) through -Ki cos(.) and tau through M_hat.
        to_w, to_q = reduced_J_inv(sample.roll_rad, sample.pitch_rad)
        slope = np.array([-g.depth_ki * to_w * self.theta_hat[0], -g.pitch_ki * to_q * self.theta_hat[3]])
        target = np.array([current_output.tau_z_n, current_output.tau_theta_nm])
        limits = np.array([g.depth_integral_limit_m_s, g.pitch_integral_limit_rad_s])
        with np.errstate(divide="ignore", invalid="ignore"):
            wanted = np.where(np.abs(slope) > 1e-12, (target - tau0) / slope, 0.0)
        # The first step integrates e once more: pre-compensate it.
        wanted = wanted - e * self.context.period_s
        self.integral = np.clip(wanted, -limits, limits)
        self.output = current_output

    def _on_gains_changed(self, old: NASFGains, new: NASFGains) -> None:
        # Keep the estimates and integrator (a gain edit must not reset what was learnt);
        # restart from the new initial estimates only for the parameters that stop adapting.
        mask = np.asarray(new.adapt)
        self.theta_hat = np.where(mask, self.theta_hat, new.initial_estimates())

    def internal_state(self) -> dict[str, float]:
        # Every period, for the recorder: tolist() once, not a numpy scalar per entry.
        out = dict(zip(_STATE_KEYS, self.theta_hat.tolist()))
        out["nasf_depth_integral_m_s"], out["nasf_pitch_integral_rad_s"] = self.integral.tolist()
        out["nasf_ya_depth_m"], out["nasf_ya_pitch_rad"] = self._last_ya.tolist()
        return out
