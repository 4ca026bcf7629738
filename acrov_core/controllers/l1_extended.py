"""Extended L1 adaptive control (thesis ch. 6, eq. 6.2-6.3; ch. 6.5): L1 plus an augmentation.

The augmentation u_p is added to the L1 command *outside* the low-pass filter (Fig. 6.2),
u = J^T (u_m + u_a + u_p) (ch. 6.5). The predictor sees the input really applied, u_p
included, so the estimates keep describing the plant rather than learning to cancel u_p.
Three variants, selectable by name:

``l1_ext_pid``
    The thesis' experimental controller: a PID on e = y - r (eq. 6.2),
    u_p = -KP e - KI int(e) - KD e_dot, with no anti-windup (the thesis' plain PID).
``l1_ext_np``
    The nonlinear proportional of eq. 6.3, u_p = -g(e), g = a1 |e|^alpha sgn(e) for |e| > delta,
    a2 e / delta^(1 - alpha) otherwise, with delta = delta_frac |r(t)| floored at ``delta_min``
    (where r crosses zero the linear zone would vanish and its slope a2 / delta^(1-alpha)
    would grow without bound; the floor caps it).
``l1_ext_sat``
    Ours, for the thesis' future work (ch. 8.7-8.8: a "saturated PID" that neither drives
    the thrusters into saturation nor surfaces the vehicle under large impacts). The same PID
    law as ``l1_ext_pid`` for tracking (with gains of its own), plus:

    1. *Bounded authority*: |u_p| <= ``authority`` per axis, and the proportional term sees
       the error saturated at ``error_band`` (beyond it, an impact, the L1 loop alone rejects
       the disturbance, which it does well).
    2. *Saturation-aware room*: u_p is clipped to the thrust the L1 command leaves free on
       the vertical pair (from the thruster limit, the lever arm and the pitch demand), and
       never in the direction that would deepen a saturation.
    3. *Anti-windup*: the integrator is frozen while the error is outside ``error_band``
       or the output was clipped or the axis saturated (conditional integration), and
       while clipped it may only shrink towards zero (back-calculation with time constant
       ``tracking_s``, limited by :func:`bleed_integral`).
    4. *A pitch reserve*: with a pitched target the depth-first shaping keeps the moment
       that holds the pitch within ``pitch_reserve_margin_rad``, as long as the hull's predicted
       heave need fits beside it and the depth does not lag beyond the error band
       (:func:`scheduled_reserve`).
    5. *A model-following feedforward*: M r_ddot + (Dz + km_d) r_dot added to u_p, so that the
       design model follows the depth reference without a ramp's lag
       (:mod:`acrov_core.controllers.feedforward`).

    4 and 5 together keep the pitch in its band through the thesis' pitched dive, each is
    needed (docs/thesis-comparison.md). Inside the band, away from saturation and at a constant
    reference, u_p is exactly ``l1_ext_pid``'s law. Its depth defaults are its own
    (:class:`L1ExtSatGains`): a conservative design model and a gentler augmentation that keep
    the tracking when the hull is far less damped than App. E's.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, TypedDict, TypeVar

import numpy as np
from pydantic import ConfigDict, Field

from ..signals import Reference, SensorSample
from acrov_core.plant.vertical_pair import VerticalPair
from .base import Axis, AuthorityTerm, Estimate
from .feedforward import model_following_force_n
from .kernel import entry, kernel, py_max, py_min
from .l1 import L1Family, L1Gains, LinearAugmentation, NonNeg, Positive
from .l1.family import T_AUX, T_U_P
from .pid import PIDAxis, integral_authority
from .pid_axis import AXIS_SIZE, INTEGRAL, pid_axis_update

__all__ = [
    "pitch_hold_moment_nm",
    "scheduled_reserve",
    "nonlinear_p",
    "np_delta",
    "PIDAugmentation",
    "L1ExtPIDGains",
    "L1ExtNPGains",
    "L1ExtSatGains",
    "PIDAugmentedL1",
    "L1ExtPIDController",
    "L1ExtNPController",
    "L1ExtSatController",
    "vertical_heave_room",
    "bleed_integral",
    "pid_augmentation_step",
    "saturated_augmentation_step",
]

Gain = Annotated[float, Field(ge=0, le=1e5, allow_inf_nan=False)]


# --------------------------------------------------------------------------------------
# The augmentation laws
# --------------------------------------------------------------------------------------
@kernel
def np_delta(r: float, frac: float, minimum: float) -> float:
    """delta = frac |r|, floored at ``minimum`` (eq. 6.4's delta = 0.1 r with our floor)."""
    return py_max(frac * abs(r), minimum)


@kernel
def nonlinear_p(e: float, a1: float, a2: float, alpha: float, delta: float) -> float:
    """g(e, alpha, delta) of eq. 6.3 (the augmentation is u_p = -g).

    Parameters
    ----------
    e : float
        Tracking error y - r.
    a1, a2 : float
        Gains of the outer (|e| > delta) and inner zones.
    alpha : float
        Exponent, 0 < alpha <= 1.
    delta : float
        Threshold between the zones, > 0.
    """
    if not math.isfinite(e):
        return 0.0
    if abs(e) > delta:
        outer: float = a1 * abs(e) ** alpha * math.copysign(1.0, e)
        return outer
    inner: float = a2 * e / delta ** (1.0 - alpha)
    return inner


class PIDAugmentation(PIDAxis):
    """One axis of u_p = -KP e - KI int(e) - KD e_dot (eq. 6.2) with e = y - r.

    The PID autopilot's channel fed with -e: the same filtered derivative, integral stored
    as its term (gain edits never jump the output), bounds and NaN guard.
    """

    __slots__ = ()

    def update(self, e: float, e_dot: float, *, kp: float, ki: float, kd: float, dt: float,  # type: ignore[override]
               filter_s: float, integral_limit: float, integrate: bool = True) -> float:
        return super().update(-e, -e_dot, kp=kp, ki=ki, kd=kd, dt=dt, filter_s=filter_s,
                              integral_limit=integral_limit, integrate=integrate)

    def zero_next(self, e: float, e_dot: float, *, kp: float, ki: float, kd: float, dt: float,
                  integral_limit: float) -> None:
        """Set the state so that the next :meth:`update` with (e, e_dot) returns 0 (bumpless)."""
        self.prime(0.0, -e, -e_dot, kp=kp, ki=ki, kd=kd, dt=dt, integral_limit=integral_limit)


@kernel
def bleed_integral(integral: float, excess: float, fraction: float) -> float:
    """Back-calculation that may only shrink the integral term (AC_PID's rule).

    Parameters
    ----------
    integral : float
        The integral term [N or N m].
    excess : float
        Unclipped minus applied augmentation [N or N m].
    fraction : float
        Share of the excess removed this period, dt / tracking time, in [0, 1].

    Only when the integral pushes the same way as the excess does it move, towards zero and
    never past it. Steering it to cancel the whole excess would also wind it up against
    clips caused by the P and D terms or by a saturation the L1 loop makes, and the integral
    would then hold the vehicle off the reference long after the cause has gone.
    """
    if excess * integral <= 0.0:
        return integral
    return integral - math.copysign(py_min(abs(excess) * fraction, abs(integral)), integral)


def pitch_hold_moment_nm(ref_pitch_rad: float, *, righting_moment_nm: float, margin_rad: float) -> float:
    """``righting_moment_nm sin(|ref_pitch_rad| - margin_rad)`` [N m], 0 within the margin.

    The moment that holds the hull within ``margin_rad`` of its target pitch against the
    metacentric restoring moment W zG sin(theta) (the pitch row of g(eta), App. E).
    """
    return righting_moment_nm * math.sin(min(0.5 * math.pi, max(0.0, abs(ref_pitch_rad) - margin_rad)))


def scheduled_reserve(hold_moment_nm: float, depth_error_m: float, heave_need_n: float, *, depth_lag_m: float,
                      heave_reach_n: float, l1_m: float, tolerance_n: float, cap_n: float | None = None) -> float:
    """Pitch moment [N m] the depth-first shaping keeps for the pitch (of ``hold_moment_nm``).

    With a pitched target the rear (or front) thruster works close to its limit: at the thesis'
    5 deg the pair needs F6 - F5 = 0.87 N for the moment beside F5 + F6 = 1.2 N for the
    floatability. Heave first without a reserve, every peak of the heave command's noise (0.3 N)
    and every dive takes its thrust from the pitch moment, and the pitch leaves its 1 deg band.
    Keeping ``hold_moment_nm`` (:func:`pitch_hold_moment_nm`) caps the heave at
    ``heave_reach_n - hold_moment_nm / l1_m`` instead (1.48 N at 5 deg): the heave loses noise
    peaks, the pitch at most its margin, and a dive lags a little in depth (as the thesis' PID
    lets it lag). A level target keeps nothing (heave first, a dam scan's rows).

    Two fades, so that the depth is not sacrificed to a pitch the pair cannot afford:

    - *the heave need*: ``heave_need_n`` [N] is what the hull is predicted to need to follow the
      reference (the controller's estimate at the last constant-depth hold, plus the feedforward
      of the reference's motion). All of the reserve while the need fits under the cap by
      ``tolerance_n``, none when it exceeds it by ``tolerance_n``, linear between. A hull more
      buoyant than nominal (scenario 2: 0.2 N) then dives depth first, where the nominal hull keeps
      its pitch (its need stays 0.13 N under the cap);
    - *the depth lag*: all of it up to a depth error of ``depth_lag_m``, none at twice that, so an
      impact gets the whole heave back.

    ``cap_n`` [N], when given, is the heave the thrusters leave beside the hold moment in the
    need's direction (a general geometry's polygon, :class:`~acrov_core.plant.heave_pitch_reach.HeavePitchReach`;
    ``heave_need_n`` is then the need's magnitude); None: the pair's ``heave_reach_n - hold_moment_nm / l1_m``.
    """
    if hold_moment_nm <= 0.0:
        return 0.0
    cap = heave_reach_n - hold_moment_nm / l1_m if cap_n is None else cap_n
    fits = min(1.0, max(0.0, 0.5 + (cap - heave_need_n) / (2.0 * tolerance_n)))
    on_track = min(1.0, max(0.0, 2.0 - abs(depth_error_m) / depth_lag_m))
    return hold_moment_nm * fits * on_track


def vertical_heave_room(tau_theta_nm: float, limit_n: float, l1_m: float) -> float:
    """Largest |tau_z| the vertical pair can give while producing ``tau_theta_nm`` [N].

    F5,6 = tau_z / 2 -+ tau_theta / (2 L1), each within +-limit (eq. 7.4;
    :meth:`acrov_core.plant.vertical_pair.VerticalPair.heave_room_n`).
    """
    return VerticalPair(l1_m=l1_m, limit_n=limit_n).heave_room_n(tau_theta_nm)


# --------------------------------------------------------------------------------------
# Gains
# --------------------------------------------------------------------------------------
class L1ExtPIDGains(L1Gains):
    """L1 plus the PID augmentation (eq. 6.2). Thesis (scaled units x 0.01): depth 15/2/5, pitch 0.05/0.001/0.035."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    aug_depth_kp: Gain = Field(15.0, description="Augmentation KP depth [N/m] (thesis 1500 x 0.01)")
    aug_depth_ki: Gain = Field(1.0, description="Augmentation KI depth [N/(m s)] (thesis 200 x 0.01 = 2, halved: tuned on nominal)")
    aug_depth_kd: Gain = Field(5.0, description="Augmentation KD depth [N s/m] (thesis 500 x 0.01)")
    aug_pitch_kp: Gain = Field(0.3, description="Augmentation KP pitch [N m/rad] (thesis 5 x 0.01 = 0.05)")
    aug_pitch_ki: Gain = Field(0.1, description="Augmentation KI pitch [N m/(rad s)] (thesis 0.1 x 0.01)")
    aug_pitch_kd: Gain = Field(0.035, description="Augmentation KD pitch [N m s/rad] (thesis 3.5 x 0.01)")
    aug_derivative_filter_s: float = Field(0.1, ge=0, le=5, allow_inf_nan=False,
                                           description="Time constant of the derivative filter [s]")
    aug_depth_integral_limit_n: float = Field(5.0, gt=0, le=50, allow_inf_nan=False,
                                              description="Bound on the depth integral term [N] (a safety bound)")
    aug_pitch_integral_limit_nm: float = Field(0.5, gt=0, le=10, allow_inf_nan=False,
                                               description="Bound on the pitch integral term [N m]")


class L1ExtNPGains(L1Gains):
    """L1 plus the nonlinear proportional augmentation (eq. 6.3), per axis."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    np_depth_a1: Gain = Field(1.2, description="a1 depth [N/m^alpha]")
    np_depth_a2: Gain = Field(1.2, description="a2 depth [N/m^alpha] (a1 = a2: continuous g)")
    np_pitch_a1: Gain = Field(0.08, description="a1 pitch [N m/rad^alpha]")
    np_pitch_a2: Gain = Field(0.08, description="a2 pitch [N m/rad^alpha]")
    np_alpha: float = Field(0.5, gt=0, le=1, allow_inf_nan=False, description="Exponent alpha (0 < alpha <= 1)")
    np_delta_frac: float = Field(0.1, ge=0, le=10, allow_inf_nan=False, description="delta = frac |r(t)| (eq. 6.4)")
    np_depth_delta_min_m: float = Field(0.02, gt=0, le=1, allow_inf_nan=False,
                                        description="Floor of delta, depth [m] (the 2 cm settling band)")
    np_pitch_delta_min_rad: float = Field(0.0175, gt=0, le=1, allow_inf_nan=False,
                                          description="Floor of delta, pitch [rad] (the 1 deg band)")


class L1ExtSatGains(L1ExtPIDGains):
    """l1_ext_pid's gains plus the bounds of the saturation-aware augmentation.

    The depth defaults differ from l1_ext_pid's: the design model assumes a sixth of App. E's
    heave damping, u_m adds a real rate feedback and the augmentation is gentler. Tuned on the
    nominal scenario like the others, but required to hold on ``light-damping`` as well: with
    l1_ext_pid's depth gains the loop limit-cycles when the hull is less damped than App. E's
    estimate (docs/thesis-comparison.md, "Robustness to the heave damping").
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    dz_nspm: NonNeg = Field(2.0, description="Dz in A [N s/m]: a sixth of App. E's 12, so a better damped "
                                             "hull is the benign side of the uncertainty (Table 8.1: 0.2)")
    depth_km_d: NonNeg = Field(4.0, description="u_m depth rate gain [N s/m]: the damping the design model lacks")
    depth_km_p: NonNeg = Field(3.0, description="u_m depth position gain k_m [N/m]")
    depth_k: Positive = Field(3.0, description="Filter gain k_z; C(s) bandwidth omega k [rad/s]")
    aug_depth_kp: Gain = Field(6.0, description="Augmentation KP depth [N/m]")
    aug_depth_ki: Gain = Field(0.5, description="Augmentation KI depth [N/(m s)]")
    aug_depth_kd: Gain = Field(1.0, description="Augmentation KD depth [N s/m]")
    depth_authority_n: float = Field(1.0, gt=0, le=20, allow_inf_nan=False,
                                     description="Largest |u_p| on depth [N]")
    pitch_authority_nm: float = Field(0.05, gt=0, le=2, allow_inf_nan=False,
                                      description="Largest |u_p| on pitch [N m]")
    depth_error_band_m: float = Field(0.03, gt=0, le=2, allow_inf_nan=False,
                                      description="Depth error beyond which P saturates and I freezes [m]")
    pitch_error_band_rad: float = Field(0.07, gt=0, le=2, allow_inf_nan=False,
                                        description="Pitch error beyond which P saturates and I freezes [rad]")
    tracking_s: float = Field(2.0, gt=0, le=100, allow_inf_nan=False,
                              description="Back-calculation time constant of the integrator [s]")
    pitch_reserve: bool = Field(True, description="Keep the pitch moment of a pitched target from the heave in the "
                                                  "depth-first shaping (scheduled_reserve); False: heave first always")
    pitch_reserve_margin_rad: float = Field(
        0.0157, ge=0, le=0.5, allow_inf_nan=False,
        description="The reserve holds the pitch within this margin of its target [rad] (0.9 deg: inside the 1 deg "
                    "settling band; scheduled_reserve)")
    pitch_reserve_tolerance_n: float = Field(
        0.05, gt=0, le=1, allow_inf_nan=False,
        description="The reserve fades out as the predicted heave need goes from this much under the heave it "
                    "leaves to this much over it [N] (scheduled_reserve)")
    pitch_reserve_estimate_s: float = Field(
        1.0, gt=0, le=60, allow_inf_nan=False,
        description="Time constant of the heave the hull needs, estimated at constant-depth holds [s]")
    depth_feedforward: bool = Field(True, description="Add M r_ddot + (Dz + km_d) r_dot so the design model follows "
                                                      "the depth reference without lag (controllers.feedforward)")


# --------------------------------------------------------------------------------------
# The PID augmentations as kernels (:mod:`.kernel`)
# --------------------------------------------------------------------------------------
# Parameters (PIDAugmentedL1._aug_params): per axis (depth, pitch) KP, KI, KD and the integral
# bound; the period, the derivative filter; l1_ext_sat's error bands and back-calculation share.
_AUG_GAINS, _AUG_DT, _AUG_FILTER, _AUG_BAND, _AUG_BLEED = 0, 8, 9, 10, 12
_AUG_PARAM_SIZE = 13
# Inputs: e = y - r and e_dot per axis; l1_ext_sat's room (lows, highs), whether the last output
# was clipped, whether the axis was limited; the outputs.
_E, _E_DOT, _LOW, _HIGH, _CLIPPED, _LIMITED, _U_P = 0, 2, 4, 6, 8, 10, 12
_AUG_IO_SIZE = 14


@entry("void(float64[::1], float64[::1], float64[::1])")
def pid_augmentation_step(s: np.ndarray, p: np.ndarray, io: np.ndarray) -> None:
    """u_p = -KP e - KI int(e) - KD e_dot per axis (eq. 6.2) into ``io[12:14]``; the channels at ``s[0:6]``."""
    for i in range(2):
        g = _AUG_GAINS + 4 * i
        io[_U_P + i] = pid_axis_update(s, AXIS_SIZE * i, -io[_E + i], -io[_E_DOT + i], p[g], p[g + 1], p[g + 2],
                                       p[_AUG_DT], p[_AUG_FILTER], p[g + 3], False, False, True)


@entry("void(float64[::1], float64[::1], float64[::1])")
def saturated_augmentation_step(s: np.ndarray, p: np.ndarray, io: np.ndarray) -> None:
    """l1_ext_sat's PID per axis: P on the error saturated at its band, I frozen outside it or when
    clipped or limited, the output clipped to the room, the integral bled back (:func:`bleed_integral`)."""
    for i in range(2):
        g, o = _AUG_GAINS + 4 * i, AXIS_SIZE * i
        e, band = io[_E + i], p[_AUG_BAND + i]
        inside = abs(e) <= band
        integrate = inside and io[_CLIPPED + i] == 0.0 and io[_LIMITED + i] == 0.0
        e_p = py_min(py_max(e, -band), band)     # P sees the error saturated at the band
        raw = pid_axis_update(s, o, -e_p, -io[_E_DOT + i], p[g], p[g + 1], p[g + 2], p[_AUG_DT], p[_AUG_FILTER],
                              p[g + 3], False, False, integrate)
        out = py_min(io[_HIGH + i], py_max(io[_LOW + i], raw))
        s[o + INTEGRAL] = bleed_integral(s[o + INTEGRAL], raw - out, p[_AUG_BLEED])
        io[_U_P + i] = out


# --------------------------------------------------------------------------------------
# Controllers
# --------------------------------------------------------------------------------------
def _errors(sample: SensorSample, ref: Reference) -> tuple[tuple[float, float], tuple[float, float]]:
    """e = y - r and e_dot per axis (depth, pitch), as floats."""
    e = (sample.depth_m - ref.depth_m, sample.pitch_rad - ref.pitch_rad)
    e_dot = (sample.depth_rate_mps - ref.depth_rate_mps, sample.pitch_rate_radps - ref.pitch_rate_radps)
    return e, e_dot


#: The extended variants plot the L1 estimates and the depth augmentation.
_EXTENDED_ESTIMATES = L1Family.estimates + (Estimate("aug_u_p_depth_n", "u_p z", "N"),)


class _AxisGains(TypedDict):
    """One axis' PID augmentation gains, as :meth:`PIDAugmentation.update` takes them."""

    kp: float
    ki: float
    kd: float
    integral_limit: float


PG = TypeVar("PG", bound=L1ExtPIDGains)


class PIDAugmentedL1(L1Family[PG]):
    """L1 plus the PID augmentation u_p = -KP e - KI int(e) - KD e_dot (eq. 6.2).

    For any gains derived from :class:`L1ExtPIDGains`: :class:`L1ExtPIDController` runs it as
    the thesis did, :class:`L1ExtSatController` bounded and saturation-aware.
    """

    estimates = _EXTENDED_ESTIMATES
    linear_zone: ClassVar[str] = ""
    """Where u_p is that linear PID, for the gain check's message (empty: everywhere)."""

    # --- what the tools read -------------------------------------------------------------
    @classmethod
    def augmentation_feedback(cls, gains: PG, axis: Axis) -> LinearAugmentation:
        """The PID of eq. 6.2 on ``axis`` through the augmentation's derivative filter."""
        if axis == "depth":
            kp, ki, kd = gains.aug_depth_kp, gains.aug_depth_ki, gains.aug_depth_kd
        else:
            kp, ki, kd = gains.aug_pitch_kp, gains.aug_pitch_ki, gains.aug_pitch_kd
        return LinearAugmentation(float(kp), float(ki), float(kd), float(gains.aug_derivative_filter_s),
                                  "PID (eq. 6.2)" + cls.linear_zone)

    @classmethod
    def augmentation_authority(cls, gains: PG, error_m: float, horizon_s: float) -> tuple[AuthorityTerm, ...]:
        """``KP e + min(KI e T, aug_depth_integral_limit_n)`` for a constant depth error e."""
        return (AuthorityTerm("u_p P", gains.aug_depth_kp * error_m, ("aug_depth_kp",)),
                integral_authority("u_p I", gains.aug_depth_ki, error_m, horizon_s, gains.aug_depth_integral_limit_n,
                                   "aug_depth_ki", "aug_depth_integral_limit_n"))

    # --- the loop ------------------------------------------------------------------------
    def reset_augmentation(self) -> None:
        self._aug_state = np.zeros(2 * AXIS_SIZE)
        self._aug_io = np.zeros(_AUG_IO_SIZE)
        self.aug = (PIDAugmentation(self._aug_state, 0), PIDAugmentation(self._aug_state, AXIS_SIZE))

    def _aug_params(self) -> np.ndarray:
        """The augmentation kernels' parameters of the active gains (one vector per gains object)."""
        g = self.gains
        cached = self._aug_params_of
        if cached is None or cached[0] is not g:
            band = (getattr(g, "depth_error_band_m", 0.0), getattr(g, "pitch_error_band_rad", 0.0))
            bleed = min(1.0, self.context.period_s / g.tracking_s) if isinstance(g, L1ExtSatGains) else 0.0
            cached = self._aug_params_of = (g, np.array([
                g.aug_depth_kp, g.aug_depth_ki, g.aug_depth_kd, g.aug_depth_integral_limit_n,
                g.aug_pitch_kp, g.aug_pitch_ki, g.aug_pitch_kd, g.aug_pitch_integral_limit_nm,
                self.context.period_s, g.aug_derivative_filter_s, *band, bleed], dtype=np.float64))
        return cached[1]

    _aug_params_of: tuple[PG, np.ndarray] | None = None

    def _axis_gains(self, i: int) -> _AxisGains:
        g = self.gains
        cached = self._axis_gains_of
        if cached is None or cached[0] is not g:   # gains are frozen: one pair per gains object
            cached = self._axis_gains_of = (g, (
                _AxisGains(kp=g.aug_depth_kp, ki=g.aug_depth_ki, kd=g.aug_depth_kd,
                           integral_limit=g.aug_depth_integral_limit_n),
                _AxisGains(kp=g.aug_pitch_kp, ki=g.aug_pitch_ki, kd=g.aug_pitch_kd,
                           integral_limit=g.aug_pitch_integral_limit_nm)))
        return cached[1][i]

    _axis_gains_of: tuple[PG, tuple[_AxisGains, _AxisGains]] | None = None

    def augmentation(self, sample: SensorSample, reference: Reference, u_l1: list[float]) -> list[float]:
        io = self._aug_io
        io[:_LOW] = (sample.depth_m - reference.depth_m, sample.pitch_rad - reference.pitch_rad,
                     sample.depth_rate_mps - reference.depth_rate_mps,
                     sample.pitch_rate_radps - reference.pitch_rate_radps)
        self._k.pid_augmentation_step(self._aug_state, self._aug_params(), io)
        u_p: list[float] = io[_U_P:_U_P + 2].tolist()
        return u_p

    def engage_augmentation(self, sample: SensorSample, reference: Reference) -> np.ndarray:
        e, e_dot = _errors(sample, reference)
        for i in range(2):
            g = self._axis_gains(i)
            self.aug[i].zero_next(e[i], e_dot[i], kp=g["kp"], ki=g["ki"], kd=g["kd"],
                                  dt=self.context.period_s, integral_limit=g["integral_limit"])
        return np.zeros(2)

    def augmentation_state(self) -> dict[str, float]:
        return {
            "aug_u_p_depth_n": float(self._u_p[0]),
            "aug_u_p_pitch_nm": float(self._u_p[1]),
            "aug_depth_integral_n": self.aug[0].integral,
            "aug_pitch_integral_nm": self.aug[1].integral,
        }

    # --- a compiled loop's access (l1_ext_pid's; l1_ext_sat's room and reserve are Python) ----
    def loop_augmentation(self) -> tuple[int, np.ndarray, np.ndarray]:
        """Kind 1, :func:`pid_augmentation_step`: its channels (this controller's own array) and parameters."""
        return 1, self._aug_state, self._aug_params()

    def augmentation_aux(self) -> tuple[float, float]:
        """The integral terms (the loop writes them each period from the channels)."""
        return self.aug[0].integral, self.aug[1].integral

    def augmentation_columns(self, terms: np.ndarray) -> dict[str, np.ndarray]:
        return {"aug_u_p_depth_n": terms[:, T_U_P].copy(), "aug_u_p_pitch_nm": terms[:, T_U_P + 1].copy(),
                "aug_depth_integral_n": terms[:, T_AUX].copy(), "aug_pitch_integral_nm": terms[:, T_AUX + 1].copy()}


class L1ExtPIDController(PIDAugmentedL1[L1ExtPIDGains]):
    """Extended L1 with the PID augmentation (eq. 6.2): the thesis' experimental controller."""

    name = "l1_ext_pid"
    Gains = L1ExtPIDGains
    description = "Extended L1 (eq. 6.2): L1 + PID augmentation outside the filter"
    colour = "black"


class L1ExtNPController(L1Family[L1ExtNPGains]):
    """Extended L1 with the nonlinear proportional augmentation (eq. 6.3)."""

    name = "l1_ext_np"
    Gains = L1ExtNPGains
    description = "Extended L1 (eq. 6.3): L1 + nonlinear proportional, delta = 0.1 |r| floored"
    colour = "tab:purple"
    estimates = _EXTENDED_ESTIMATES

    @classmethod
    def augmentation_feedback(cls, gains: L1ExtNPGains, axis: Axis) -> LinearAugmentation:
        """g in sector form: ``g(e)/e <= max(a1, a2) / delta_min^(1 - alpha)`` (eq. 6.3, delta at its floor).

        The fixed-gain loop is evaluated at that largest gain: a worst linear case, not a
        circle-criterion proof.
        """
        if axis == "depth":
            a1, a2, delta_min = gains.np_depth_a1, gains.np_depth_a2, gains.np_depth_delta_min_m
        else:
            a1, a2, delta_min = gains.np_pitch_a1, gains.np_pitch_a2, gains.np_pitch_delta_min_rad
        kp = max(float(a1), float(a2)) / float(delta_min) ** (1.0 - float(gains.np_alpha))
        return LinearAugmentation(kp, 0.0, 0.0, 0.0, f"nonlinear P (eq. 6.3) at its sector bound {kp:.4g}")

    @classmethod
    def augmentation_authority(cls, gains: L1ExtNPGains, error_m: float,
                               horizon_s: float) -> tuple[AuthorityTerm, ...]:
        """``g(e)`` at delta's floor (references shallower than ``delta_min / frac``; deeper, the
        linear zone widens and g shrinks)."""
        delta = float(gains.np_depth_delta_min_m)
        outer = error_m > delta
        return (AuthorityTerm(f"u_p nonlinear P (delta {delta:g} m)",
                              nonlinear_p(error_m, gains.np_depth_a1, gains.np_depth_a2, gains.np_alpha, delta),
                              ("np_depth_a1",) if outer else ("np_depth_a2",)),)

    def augmentation(self, sample: SensorSample, reference: Reference, u_l1: list[float]) -> list[float]:
        g = self.gains
        e, _ = _errors(sample, reference)
        dz = np_delta(reference.depth_m, g.np_delta_frac, g.np_depth_delta_min_m)
        dt = np_delta(reference.pitch_rad, g.np_delta_frac, g.np_pitch_delta_min_rad)
        self._delta = (dz, dt)
        return [-nonlinear_p(e[0], g.np_depth_a1, g.np_depth_a2, g.np_alpha, dz),
                -nonlinear_p(e[1], g.np_pitch_a1, g.np_pitch_a2, g.np_alpha, dt)]

    def reset_augmentation(self) -> None:
        self._delta = (0.0, 0.0)

    def engage_augmentation(self, sample: SensorSample, reference: Reference) -> np.ndarray:
        # Memoryless: its first output is whatever g gives now; the L1 filter takes the rest.
        return np.array(self.augmentation(sample, reference, [0.0, 0.0]))

    def augmentation_state(self) -> dict[str, float]:
        return {
            "aug_u_p_depth_n": float(self._u_p[0]),
            "aug_u_p_pitch_nm": float(self._u_p[1]),
            "aug_delta_depth_m": float(self._delta[0]),
            "aug_delta_pitch_rad": float(self._delta[1]),
        }

    # --- a compiled loop's access ------------------------------------------------------------
    def loop_augmentation(self) -> tuple[int, np.ndarray, np.ndarray]:
        """Kind 2, eq. 6.3 (:func:`nonlinear_p`, :func:`np_delta`): no state; the gains per axis, alpha, the fraction."""
        g = self.gains
        params = np.array([g.np_depth_a1, g.np_depth_a2, g.np_depth_delta_min_m, g.np_pitch_a1, g.np_pitch_a2,
                           g.np_pitch_delta_min_rad, g.np_alpha, g.np_delta_frac], dtype=np.float64)
        return 2, np.zeros(0), params

    def augmentation_aux(self) -> tuple[float, float]:
        """delta per axis."""
        return self._delta

    def resume_augmentation(self, aux: list[float]) -> None:
        self._delta = (aux[0], aux[1])

    def augmentation_columns(self, terms: np.ndarray) -> dict[str, np.ndarray]:
        return {"aug_u_p_depth_n": terms[:, T_U_P].copy(), "aug_u_p_pitch_nm": terms[:, T_U_P + 1].copy(),
                "aug_delta_depth_m": terms[:, T_AUX].copy(), "aug_delta_pitch_rad": terms[:, T_AUX + 1].copy()}


class L1ExtSatController(PIDAugmentedL1[L1ExtSatGains]):
    """Extended L1 with a bounded, saturation-aware PID augmentation (ours; see module docstring)."""

    name = "l1_ext_sat"
    Gains = L1ExtSatGains
    description = "Extended L1, ours: PID augmentation with bounded authority, thrust room and anti-windup"
    colour = "tab:red"
    linear_zone = " inside the error band, unsaturated"

    @classmethod
    def augmentation_authority(cls, gains: L1ExtSatGains, error_m: float,
                               horizon_s: float) -> tuple[AuthorityTerm, ...]:
        """l1_ext_pid's PID, with P on the error clipped to its band, I frozen outside it, the sum
        clipped to its authority."""
        band = float(gains.depth_error_band_m)
        p_error = min(error_m, band)
        clipped = p_error < error_m
        p = AuthorityTerm(f"u_p P (error clipped to {band:g} m)" if clipped else "u_p P",
                          gains.aug_depth_kp * p_error,
                          ("aug_depth_kp", "depth_error_band_m") if clipped else ("aug_depth_kp",))
        if error_m > band:
            i = AuthorityTerm("u_p I (frozen outside the band)", 0.0, ("depth_error_band_m",))
        else:
            i = integral_authority("u_p I", gains.aug_depth_ki, error_m, horizon_s, gains.aug_depth_integral_limit_n,
                                   "aug_depth_ki", "aug_depth_integral_limit_n")
        authority = float(gains.depth_authority_n)
        if p.thrust_n + i.thrust_n > authority:
            return (AuthorityTerm(f"u_p at its {authority:g} N authority", authority, ("depth_authority_n",)),)
        return (p, i)

    @property
    def pitch_reserve_nm(self) -> float:
        """Pitch moment [N m] the depth-first shaping keeps for the pitch this period.

        Set each period by :func:`scheduled_reserve` from the pitch target and the depth error
        (0 for a level target or with ``pitch_reserve`` off).
        """
        return self._reserve_nm

    def reset_augmentation(self) -> None:
        super().reset_augmentation()
        self._clipped = (False, False)
        self._unclipped = (0.0, 0.0)
        self._reserve_nm = 0.0
        self._feedforward_n = 0.0
        self._hold_heave_n: float | None = None
        # Read every period: the pair's heave reach, and the hold moment of the last pitch target
        # (a target holds for seconds; the moment is a sine).
        self._heave_reach_n = self.pair.reach.heave_n
        self._hold_moment: tuple[float, float] | None = None

    def _room(self, u_l1: list[float], sample: SensorSample) -> tuple[list[float], list[float]]:
        """Interval of u_p per axis (lows, highs) that keeps the total command within the thrusters' reach."""
        pair = self.pair
        g = self.gains
        u_z, u_theta = u_l1
        if self.reach is not None:
            return self._room_on_geometry(u_z, u_theta)
        # The pair's reach: with depth priority (the L1 default) heave may use both thrusters
        # fully and the pitch gets what is left; otherwise the pitch demand comes first.
        if g.depth_priority:
            kept = min(abs(u_theta), self._reserve_nm)
            heave = self._heave_reach_n - kept / pair.l1_m
        else:
            heave = pair.heave_room_n(u_theta)
        pitch_room = pair.pitch_room_nm(u_z)
        # Never deepen a saturation: 0 stays allowed; and never beyond the authority.
        auth_z, auth_theta = g.depth_authority_n, g.pitch_authority_nm
        lo = [max(min(-heave - u_z, 0.0), -auth_z), max(min(-pitch_room - u_theta, 0.0), -auth_theta)]
        hi = [min(max(heave - u_z, 0.0), auth_z), min(max(pitch_room - u_theta, 0.0), auth_theta)]
        return lo, hi

    def _room_on_geometry(self, u_z: float, u_theta: float) -> tuple[list[float], list[float]]:
        """:meth:`_room` on a general geometry: the heave-pitch polygon's ranges, each way its own.

        With depth priority the heave gets the range left by the kept pitch moment (the
        reserve, of the moment's sign), else by the whole moment; the pitch what is left at
        the heave asked. The pair's bounds are these on the AC-ROV's diamond.
        """
        assert self.reach is not None
        g = self.gains
        moment = math.copysign(min(abs(u_theta), self._reserve_nm), u_theta) if g.depth_priority else u_theta
        heave_low, heave_high = self.reach.heave_range_n(moment)
        pitch_low, pitch_high = self.reach.pitch_range_nm(u_z)
        auth_z, auth_theta = g.depth_authority_n, g.pitch_authority_nm
        lo = [max(min(heave_low - u_z, 0.0), -auth_z), max(min(pitch_low - u_theta, 0.0), -auth_theta)]
        hi = [min(max(heave_high - u_z, 0.0), auth_z), min(max(pitch_high - u_theta, 0.0), auth_theta)]
        return lo, hi

    def augmentation(self, sample: SensorSample, reference: Reference, u_l1: list[float]) -> list[float]:
        g = self.gains
        e, e_dot = _errors(sample, reference)
        self._feedforward_n = self._model_following(reference)
        self._reserve_nm = self._pitch_reserve(reference, float(e[0])) if g.pitch_reserve else 0.0
        lo, hi = self._room(u_l1, sample)
        io = self._aug_io
        io[:_U_P] = (*e, *e_dot, *lo, *hi, *self._clipped, *self.axis_limited)
        self._k.saturated_augmentation_step(self._aug_state, self._aug_params(), io)
        out: list[float] = io[_U_P:_U_P + 2].tolist()
        self._unclipped = unclipped = (self.aug[0].output, self.aug[1].output)
        self._clipped = (out[0] != unclipped[0], out[1] != unclipped[1])
        # The feedforward is the reference's, not the error's: outside the PID's bounds and room
        # (the depth-first shaping fits the total), and no part of its anti-windup.
        out[0] += self._feedforward_n
        return out

    def _pitch_reserve(self, reference: Reference, depth_error_m: float) -> float:
        """:func:`scheduled_reserve` for this period, its heave need estimated at the last hold."""
        g = self.gains
        # At a constant reference the L1 filter's equilibrium is omega u_a = k_g r - sigma_hat, and
        # u_a - km_p r (u_m at the reference) is the heave that holds the hull there: its
        # floatability, as the L1 loop sees it. While the reference moves it also holds the
        # plant's damping of the motion, so it is only followed at holds.
        hold = self._u_a[0] - g.depth_km_p * reference.depth_m
        if self._hold_heave_n is None:
            self._hold_heave_n = hold
        elif reference.depth_rate_mps == 0.0 and reference.depth_acc_mps2 == 0.0:
            self._hold_heave_n += min(1.0, self.context.period_s / g.pitch_reserve_estimate_s) * (
                hold - self._hold_heave_n)
        held = self._hold_moment
        if held is None or held[0] != reference.pitch_rad:
            held = self._hold_moment = (reference.pitch_rad, pitch_hold_moment_nm(
                reference.pitch_rad, righting_moment_nm=self.context.vehicle.righting_moment_nm,
                margin_rad=g.pitch_reserve_margin_rad))
        need = self._hold_heave_n + self._feedforward_n
        if self.reach is not None:  # a general geometry: the room its polygon leaves, in the need's direction
            low, high = self.reach.heave_range_n(math.copysign(held[1], held[0]))
            return scheduled_reserve(held[1], depth_error_m, abs(need), depth_lag_m=g.depth_error_band_m,
                                     heave_reach_n=self._heave_reach_n, l1_m=self.pair.l1_m,
                                     tolerance_n=g.pitch_reserve_tolerance_n, cap_n=high if need >= 0.0 else -low)
        return scheduled_reserve(held[1], depth_error_m, need,
                                 depth_lag_m=g.depth_error_band_m, heave_reach_n=self._heave_reach_n,
                                 l1_m=self.pair.l1_m, tolerance_n=g.pitch_reserve_tolerance_n)

    def _model_following(self, reference: Reference) -> float:
        """The depth feedforward [N] (:func:`~.feedforward.model_following_force_n`; 0 when off)."""
        g = self.gains
        if not g.depth_feedforward:
            return 0.0
        return model_following_force_n(reference.depth_rate_mps, reference.depth_acc_mps2, mass_kg=g.mz_kg,
                                       damping_nspm=g.dz_nspm + g.depth_km_d)

    def engage_augmentation(self, sample: SensorSample, reference: Reference) -> np.ndarray:
        g = self.gains
        e, e_dot = _errors(sample, reference)
        band = (g.depth_error_band_m, g.pitch_error_band_rad)
        for i in range(2):
            kw = self._axis_gains(i)
            inside = abs(e[i]) <= band[i]
            e_p = min(max(e[i], -band[i]), band[i])
            self.aug[i].zero_next(e_p, e_dot[i], kp=kw["kp"], ki=kw["ki"] if inside else 0.0,
                                  kd=kw["kd"], dt=self.context.period_s, integral_limit=kw["integral_limit"])
        # The PID starts at 0; the feedforward is part of the first output, which the L1 filter
        # takes up (L1Family.engage: u_a = u - u_m - u_p), so the take-over stays bumpless.
        self._feedforward_n = self._model_following(reference)
        return np.array([self._feedforward_n, 0.0])

    def augmentation_state(self) -> dict[str, float]:
        out = super().augmentation_state()
        out["aug_u_p_unclipped_depth_n"] = float(self._unclipped[0])
        out["aug_u_p_unclipped_pitch_nm"] = float(self._unclipped[1])
        out["aug_clipped_depth"] = float(self._clipped[0])
        out["aug_clipped_pitch"] = float(self._clipped[1])
        out["aug_feedforward_depth_n"] = self._feedforward_n
        out["aug_pitch_reserve_nm"] = self._reserve_nm
        return out
