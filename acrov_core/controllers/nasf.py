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
from .kernel import entry, kernel

__all__ = ["NASFGains", "NASFController", "NASFLinearisation", "PARAMETER_NAMES", "SAFETY_BOUNDS", "regressor",
           "body_acceleration", "combined_error", "nasf_params", "nasf_load", "nasf_step", "nasf_engage",
           "PARAM_SIZE", "STATE_SIZE", "IO_SIZE", "OUTPUT"]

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


kernel(reduced_J_inv)  # the kernels below call it: compiled with them, from its own source


@kernel
def _body_acceleration(a_nz: float, a_ntheta: float, roll: float, pitch: float, roll_rate: float, pitch_rate: float,
                       depth_rate: float) -> tuple[float, float]:
    """:func:`body_acceleration` on floats (the kernels' form)."""
    cphi, sphi = math.cos(roll), math.sin(roll)
    cth, sth = math.cos(pitch), math.sin(pitch)
    a_bz = cphi * cth * a_nz - (sth * cphi * pitch_rate + cth * sphi * roll_rate) * depth_rate
    a_bt = cphi * a_ntheta - sphi * roll_rate * pitch_rate
    return a_bz, a_bt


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
    return np.array(_body_acceleration(float(a_n[0]), float(a_n[1]), roll, pitch, roll_rate, pitch_rate, depth_rate))


@kernel
def _fill_regressor(phi: np.ndarray, a_bz: float, a_bt: float, w: float, q: float, roll: float, pitch: float) -> None:
    """Phi_r of eq. 4.14 into ``phi`` (2, 6)."""
    cc = math.cos(pitch) * math.cos(roll)
    phi[0, 0], phi[0, 1], phi[0, 2], phi[0, 3], phi[0, 4], phi[0, 5] = a_bz, w, -cc, 0.0, 0.0, 0.0
    phi[1, 0], phi[1, 1], phi[1, 2], phi[1, 3], phi[1, 4], phi[1, 5] = 0.0, 0.0, 0.0, a_bt, q, math.sin(pitch)


def regressor(a_b: np.ndarray, w: float, q: float, roll: float, pitch: float) -> np.ndarray:
    """The 2x6 regressor Phi_r of eq. 4.14 (body frame)."""
    phi = np.empty((2, 6))
    _fill_regressor(phi, float(a_b[0]), float(a_b[1]), w, q, roll, pitch)
    return phi


# --------------------------------------------------------------------------------------
# The law as kernels over arrays (:mod:`.kernel`)
# --------------------------------------------------------------------------------------
# Parameters (nasf_params): y_A's weights, a_n's gains per axis, Gamma, the adapt flags, the
# integral bounds, dt, the safety ranges (lower, upper per parameter).
_C0, _C1, _DKP, _DKI, _DKD, _PKP, _PKI, _PKD, _GAMMA = range(9)
_ADAPT, _DLIM, _PLIM, _DT, _LOW, _HIGH = 9, 15, 16, 17, 18, 24
PARAM_SIZE = 30
# State: theta_hat (eq. 4.13's order), int(e) [m s, rad s], the output [N, N m], the last y_A.
_THETA, _INTEGRAL, _OUT, _YA = 0, 6, 8, 10
STATE_SIZE = 12
#: Where the output (heave [N], pitch [N m]) is left in the state.
OUTPUT = _OUT
# Inputs: the packet, the reference, the axes' saturation, the output to take over (engage).
_VALID, _Z, _PITCH, _ROLL, _Z_RATE, _PITCH_RATE, _ROLL_RATE = range(7)
_R_Z, _R_PITCH, _R_Z_RATE, _R_PITCH_RATE, _R_Z_ACC, _R_PITCH_ACC = range(7, 13)
_SAT_Z, _SAT_PITCH, _TAKE_Z, _TAKE_PITCH = 13, 14, 15, 16
IO_SIZE = 17


def nasf_params(gains: NASFGains, period_s: float) -> np.ndarray:
    """The kernels' parameter vector of ``gains`` at the control period ``period_s`` [s]."""
    return np.array([gains.c0, gains.c1, gains.depth_kp, gains.depth_ki, gains.depth_kd, gains.pitch_kp,
                     gains.pitch_ki, gains.pitch_kd, gains.gamma, *map(float, gains.adapt),
                     gains.depth_integral_limit_m_s, gains.pitch_integral_limit_rad_s, period_s,
                     *(lo for lo, _ in SAFETY_BOUNDS), *(hi for _, hi in SAFETY_BOUNDS)], dtype=np.float64)


@kernel
def _usable(io: np.ndarray) -> bool:
    """A valid packet and a reference with finite values (else the output holds)."""
    if io[_VALID] == 0.0:
        return False
    for i in range(_Z, _SAT_Z):
        if not math.isfinite(io[i]):
            return False
    return True


@kernel
def _regressor_of(p: np.ndarray, s: np.ndarray, io: np.ndarray, ez: float, et: float, ez_dot: float,
                  et_dot: float) -> np.ndarray:
    """Phi_r (2, 6) of this period from a_n (eq. 4.15) mapped to the body frame (eq. 4.16)."""
    a_nz = io[_R_Z_ACC] - p[_DKP] * ez - p[_DKI] * s[_INTEGRAL] - p[_DKD] * ez_dot
    a_nt = io[_R_PITCH_ACC] - p[_PKP] * et - p[_PKI] * s[_INTEGRAL + 1] - p[_PKD] * et_dot
    roll, pitch = io[_ROLL], io[_PITCH]
    a_bz, a_bt = _body_acceleration(a_nz, a_nt, roll, pitch, io[_ROLL_RATE], io[_PITCH_RATE], io[_Z_RATE])
    to_w, to_q = reduced_J_inv(roll, pitch)
    phi = np.empty((2, 6))
    _fill_regressor(phi, a_bz, a_bt, to_w * io[_Z_RATE], to_q * io[_PITCH_RATE], roll, pitch)
    return phi


@kernel
def _integrate(p: np.ndarray, s: np.ndarray, io: np.ndarray, ez: float, et: float) -> None:
    """int(e) += e dt per axis, bounded; a saturated axis may only unwind (conditional integration).

    e > 0 asks for upward / nose-down force, which is the sign of -int(e) in a_n.
    """
    dt = p[_DT]
    for i in range(2):
        error = ez if i == 0 else et
        held = s[_INTEGRAL + i]
        limit = p[_DLIM + i]
        step = error * dt
        if io[_SAT_Z + i] != 0.0 and step * held >= 0.0:
            step = 0.0
        v = held + step
        s[_INTEGRAL + i] = -limit if v < -limit else (limit if v > limit else v)


@kernel
def _adapt(p: np.ndarray, s: np.ndarray, io: np.ndarray, phi: np.ndarray, ya_z: float, ya_t: float) -> None:
    """theta_hat += dt theta_hat_dot (eq. 4.17) for the adapting parameters, within the safety ranges."""
    j_z, j_theta = reduced_J_inv(io[_ROLL], io[_PITCH])
    weighted = np.empty(2)
    weighted[0], weighted[1] = j_z * ya_z, j_theta * ya_t
    rate = -p[_GAMMA] * np.dot(phi.T, weighted)
    dt = p[_DT]
    new = np.empty(6)
    for k in range(6):
        new[k] = s[_THETA + k] + dt * (rate[k] if p[_ADAPT + k] != 0.0 else 0.0)
    for k in range(6):
        if not math.isfinite(new[k]):
            return
    for k in range(6):
        v, lo, hi = new[k], p[_LOW + k], p[_HIGH + k]
        s[_THETA + k] = lo if v < lo else (hi if v > hi else v)


@kernel
def nasf_load(io: np.ndarray, valid: float, depth_m: float, pitch_rad: float, roll_rad: float,
              depth_rate_mps: float, pitch_rate_radps: float, roll_rate_radps: float, ref_depth_m: float,
              ref_pitch_rad: float, ref_depth_rate_mps: float, ref_pitch_rate_radps: float, ref_depth_acc_mps2: float,
              ref_pitch_acc_radps2: float, saturated_z: float, saturated_pitch: float) -> None:
    """:meth:`NASFController._load` in a kernel: a period's packet, reference and cut axes (1.0 / 0.0) into ``io``."""
    io[_VALID], io[_Z], io[_PITCH], io[_ROLL] = valid, depth_m, pitch_rad, roll_rad
    io[_Z_RATE], io[_PITCH_RATE], io[_ROLL_RATE] = depth_rate_mps, pitch_rate_radps, roll_rate_radps
    io[_R_Z], io[_R_PITCH], io[_R_Z_RATE], io[_R_PITCH_RATE] = (ref_depth_m, ref_pitch_rad, ref_depth_rate_mps,
                                                                 ref_pitch_rate_radps)
    io[_R_Z_ACC], io[_R_PITCH_ACC] = ref_depth_acc_mps2, ref_pitch_acc_radps2
    io[_SAT_Z], io[_SAT_PITCH] = saturated_z, saturated_pitch


@entry("void(float64[::1], float64[::1], float64[::1])")
def nasf_step(p: np.ndarray, s: np.ndarray, io: np.ndarray) -> None:
    """One period: tau = Phi_r theta_hat (eq. 4.12) left at ``s[8:10]``; then the adaptation.

    An unusable packet or reference, or a non-finite tau, holds the output and the estimates.
    """
    if not _usable(io):
        return
    ez, et = io[_Z] - io[_R_Z], io[_PITCH] - io[_R_PITCH]
    ez_dot, et_dot = io[_Z_RATE] - io[_R_Z_RATE], io[_PITCH_RATE] - io[_R_PITCH_RATE]
    _integrate(p, s, io, ez, et)
    phi = _regressor_of(p, s, io, ez, et, ez_dot, et_dot)
    tau = np.dot(phi, s[_THETA:_THETA + 6])   # eq. 4.12 (numpy's product: BLAS' order of the sums)
    if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
        return
    ya_z = p[_C0] * ez + p[_C1] * ez_dot
    ya_t = p[_C0] * et + p[_C1] * et_dot
    s[_YA], s[_YA + 1] = ya_z, ya_t
    _adapt(p, s, io, phi, ya_z, ya_t)
    s[_OUT], s[_OUT + 1] = tau[0], tau[1]


@entry("void(float64[::1], float64[::1], float64[::1])")
def nasf_engage(p: np.ndarray, s: np.ndarray, io: np.ndarray) -> None:
    """Bumpless: the int(e) that makes the next output ``io``'s take-over wrench (the state reset before).

    tau = Phi theta_hat is affine in int(e) through a_b (the Mz and Mtheta columns), so the
    integral that gives the take-over output is solved for per axis; what the integral
    bounds cannot absorb is left as a step.
    """
    s[_OUT], s[_OUT + 1] = io[_TAKE_Z], io[_TAKE_PITCH]
    if not _usable(io):
        return
    ez, et = io[_Z] - io[_R_Z], io[_PITCH] - io[_R_PITCH]
    ez_dot, et_dot = io[_Z_RATE] - io[_R_Z_RATE], io[_PITCH_RATE] - io[_R_PITCH_RATE]
    s[_INTEGRAL], s[_INTEGRAL + 1] = 0.0, 0.0
    tau0 = np.dot(_regressor_of(p, s, io, ez, et, ez_dot, et_dot), s[_THETA:_THETA + 6])
    # d tau / d int(e): a_b depends on int(e) through -Ki cos(.) and tau through M_hat.
    to_w, to_q = reduced_J_inv(io[_ROLL], io[_PITCH])
    slope_z = -p[_DKI] * to_w * s[_THETA]
    slope_t = -p[_PKI] * to_q * s[_THETA + 3]
    for i in range(2):
        slope = slope_z if i == 0 else slope_t
        wanted = (io[_TAKE_Z + i] - tau0[i]) / slope if abs(slope) > 1e-12 else 0.0
        # The first step integrates e once more: pre-compensate it.
        wanted = wanted - (ez if i == 0 else et) * p[_DT]
        limit = p[_DLIM + i]
        s[_INTEGRAL + i] = -limit if wanted < -limit else (limit if wanted > limit else wanted)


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
        self._p = nasf_params(self.gains, self.context.period_s)
        self._s = np.zeros(STATE_SIZE)
        self._s[_THETA:_THETA + 6] = self.gains.initial_estimates()
        self._io = np.zeros(IO_SIZE)

    @property
    def theta_hat(self) -> np.ndarray:
        """The estimates theta_hat (6,) in eq. 4.13's order (a copy)."""
        return self._s[_THETA:_THETA + 6].copy()

    @property
    def integral(self) -> np.ndarray:
        """int(e) per axis (2,) [m s, rad s] (a copy)."""
        return self._s[_INTEGRAL:_INTEGRAL + 2].copy()

    @property
    def output(self) -> Wrench:
        """The last output."""
        return Wrench(self._s.item(_OUT), self._s.item(_OUT + 1))

    def _load(self, s: SensorSample, r: Reference) -> np.ndarray:
        """The kernels' inputs of this period (one numpy call: a tuple into the slice)."""
        io = self._io
        sat_z, sat_t = self._saturated
        io[:_TAKE_Z] = (s.valid, s.depth_m, s.pitch_rad, s.roll_rad, s.depth_rate_mps, s.pitch_rate_radps,
                        s.roll_rate_radps, r.depth_m, r.pitch_rad, r.depth_rate_mps, r.pitch_rate_radps,
                        r.depth_acc_mps2, r.pitch_acc_radps2, sat_z, sat_t)
        return io

    def step(self, sample: SensorSample, reference: Reference) -> Wrench:
        self._k.nasf_step(self._p, self._s, self._load(sample, reference))
        return self.output

    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None:
        """Bumpless: choose int(e) so that the next output equals ``current_output`` (:func:`nasf_engage`)."""
        self.reset()
        io = self._load(sample, reference or Reference.hold(sample.depth_m, sample.pitch_rad))
        io[_TAKE_Z], io[_TAKE_PITCH] = current_output.tau_z_n, current_output.tau_theta_nm
        self._k.nasf_engage(self._p, self._s, io)

    def _on_gains_changed(self, old: NASFGains, new: NASFGains) -> None:
        # Keep the estimates and integrator (a gain edit must not reset what was learnt);
        # restart from the new initial estimates only for the parameters that stop adapting.
        theta = self._s[_THETA:_THETA + 6]
        theta[:] = np.where(np.asarray(new.adapt), theta, new.initial_estimates())
        self._p = nasf_params(new, self.context.period_s)

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The parameter and state vectors :func:`nasf_step` runs on (the state is this controller's own)."""
        return self._p, self._s

    @staticmethod
    def internal_columns(states: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`internal_state` of each row of ``states`` (periods, STATE_SIZE), as columns, in its order."""
        out = {key: states[:, _THETA + k].copy() for k, key in enumerate(_STATE_KEYS)}
        out["nasf_depth_integral_m_s"] = states[:, _INTEGRAL].copy()
        out["nasf_pitch_integral_rad_s"] = states[:, _INTEGRAL + 1].copy()
        out["nasf_ya_depth_m"], out["nasf_ya_pitch_rad"] = states[:, _YA].copy(), states[:, _YA + 1].copy()
        return out

    def internal_state(self) -> dict[str, float]:
        # Every period, for the recorder: tolist() once, not a numpy scalar per entry.
        values = self._s.tolist()
        out = dict(zip(_STATE_KEYS, values[_THETA:_THETA + 6]))
        out["nasf_depth_integral_m_s"], out["nasf_pitch_integral_rad_s"] = values[_INTEGRAL:_INTEGRAL + 2]
        out["nasf_ya_depth_m"], out["nasf_ya_pitch_rad"] = values[_YA:_YA + 2]
        return out
