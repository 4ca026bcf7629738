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
from acrov_core.plant.heave_pitch_reach import reach_interval
from acrov_core.plant.vertical_pair import VerticalPair, pair_heave_room_n, pair_pitch_room_nm
from .base import Axis, AuthorityTerm, Estimate
from .feedforward import model_following_force_n
from .kernel import entry, kernel, py_max, py_min
from .l1 import L1Family, L1Gains, LinearAugmentation, NonNeg, Positive
from .l1.family import O_L1, O_LIMIT, O_POLY, T_AUX, T_U_P
from .pid import PIDAxis, integral_authority
from .pid_axis import AXIS_SIZE, INTEGRAL, OUTPUT, pid_axis_update

__all__ = [
    "pitch_hold_moment_nm",
    "scheduled_reserve",
    "reserve_nm",
    "pair_reserve_cap_n",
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
    "sat_feedforward_n",
]

Gain = Annotated[float, Field(ge=0, le=1e5, allow_inf_nan=False)]

kernel(pair_heave_room_n)  # the vertical pair's rooms (plant/), compiled into l1_ext_sat's from their own source
kernel(pair_pitch_room_nm)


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


@kernel
def pitch_hold_moment_nm(ref_pitch_rad: float, righting_moment_nm: float, margin_rad: float) -> float:
    """``righting_moment_nm sin(|ref_pitch_rad| - margin_rad)`` [N m], 0 within the margin.

    The moment that holds the hull within ``margin_rad`` [rad] of its target pitch
    ``ref_pitch_rad`` [rad] against the metacentric restoring moment W zG sin(theta) [N m] (the
    pitch row of g(eta), App. E). A kernel: its arguments positional in kernels, by name elsewhere.
    """
    return righting_moment_nm * math.sin(py_min(0.5 * math.pi, py_max(0.0, abs(ref_pitch_rad) - margin_rad)))


@kernel
def pair_reserve_cap_n(heave_reach_n: float, hold_moment_nm: float, l1_m: float) -> float:
    """The heave [N] the vertical pair leaves beside ``hold_moment_nm`` [N m]: ``heave_reach_n - hold / l1_m``."""
    return heave_reach_n - hold_moment_nm / l1_m


@kernel
def reserve_nm(hold_moment_nm: float, depth_error_m: float, heave_need_n: float, cap_n: float, depth_lag_m: float,
               tolerance_n: float) -> float:
    """:func:`scheduled_reserve` with its cap [N] given: the kernel the augmentation calls (positional arguments).

    ``hold_moment_nm`` [N m], ``depth_error_m`` [m], ``heave_need_n`` [N], ``cap_n`` [N],
    ``depth_lag_m`` [m], ``tolerance_n`` [N] as there; Python's ``min`` and ``max`` written out
    as they order their arguments.
    """
    if hold_moment_nm <= 0.0:
        return 0.0
    fits = py_min(1.0, py_max(0.0, 0.5 + (cap_n - heave_need_n) / (2.0 * tolerance_n)))
    on_track = py_min(1.0, py_max(0.0, 2.0 - abs(depth_error_m) / depth_lag_m))
    return hold_moment_nm * fits * on_track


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
    ``heave_need_n`` is then the need's magnitude); None: the pair's ``heave_reach_n - hold_moment_nm / l1_m``
    (:func:`pair_reserve_cap_n`). The arithmetic is the kernels' (:func:`reserve_nm`).
    """
    cap = pair_reserve_cap_n(heave_reach_n, hold_moment_nm, l1_m) if cap_n is None else cap_n
    return float(reserve_nm(hold_moment_nm, depth_error_m, heave_need_n, cap, depth_lag_m, tolerance_n))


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
# l1_ext_sat's after them (L1ExtSatController._aug_param_values): the authority per axis [N, N m];
# whether the depth comes first, the pitch reserve and the feedforward are on (1.0 / 0.0); the design
# model's mass [kg] and damping dz + km_d [N s/m] (the feedforward's); u_m's depth gain km_p [N/m]; the
# heave need estimate's share per period; the righting moment [N m], the reserve's margin [rad] and
# tolerance [N]; the pair's heave reach [N]. The pair's limit and lever arm are the L1 output vector's.
_SAT_AUTHORITY, _SAT_DEPTH_FIRST, _SAT_RESERVE_ON, _SAT_FEEDFORWARD_ON = 13, 15, 16, 17
_SAT_MASS, _SAT_DAMPING, _SAT_KM_P, _SAT_HOLD_SHARE = 18, 19, 20, 21
_SAT_RIGHTING, _SAT_MARGIN, _SAT_TOLERANCE, _SAT_REACH = 22, 23, 24, 25
_SAT_PARAM_SIZE = 26
# Inputs: e = y - r and e_dot per axis; the output u_p. l1_ext_sat's inputs after them: whether each
# axis was limited last period (shaped here or cut by the allocation), the reference's depth [m],
# pitch [rad], depth rate [m/s] and depth acceleration [m/s^2], u_a's depth term [N] and u_m + u_a
# per axis [N, N m] (earth frame).
_E, _E_DOT, _U_P, _LIMITED, _REF, _U_A, _U_L1 = 0, 2, 4, 6, 8, 12, 13
_AUG_IO_SIZE = 15
# State: the two channels (PIDAugmentation's, each channel's output the unclipped u_p), then
# l1_ext_sat's: whether each axis' last output was clipped (1.0 / 0.0), the pitch reserve [N m],
# the feedforward [N], whether the heave need was estimated yet and that estimate [N].
_S_CLIPPED, _S_RESERVE, _S_FEEDFORWARD, _S_HAS_HOLD, _S_HOLD = 6, 8, 9, 10, 11
_SAT_STATE_SIZE = 12
#: l1_ext_sat's internal_state beyond l1_ext_pid's, by its slot in the state (per period and per run alike).
_SAT_COLUMNS = (("aug_u_p_unclipped_depth_n", OUTPUT), ("aug_u_p_unclipped_pitch_nm", AXIS_SIZE + OUTPUT),
                ("aug_clipped_depth", _S_CLIPPED), ("aug_clipped_pitch", _S_CLIPPED + 1),
                ("aug_feedforward_depth_n", _S_FEEDFORWARD), ("aug_pitch_reserve_nm", _S_RESERVE))


@entry("void(float64[::1], float64[::1], float64[::1])")
def pid_augmentation_step(s: np.ndarray, p: np.ndarray, io: np.ndarray) -> None:
    """u_p = -KP e - KI int(e) - KD e_dot per axis (eq. 6.2) into ``io[_U_P:_U_P + 2]``; the channels at ``s[0:6]``."""
    for i in range(2):
        g = _AUG_GAINS + 4 * i
        io[_U_P + i] = pid_axis_update(s, AXIS_SIZE * i, -io[_E + i], -io[_E_DOT + i], p[g], p[g + 1], p[g + 2],
                                       p[_AUG_DT], p[_AUG_FILTER], p[g + 3], False, False, True)


@kernel
def sat_feedforward_n(p: np.ndarray, ref_rate_mps: float, ref_acc_mps2: float) -> float:
    """l1_ext_sat's depth feedforward [N] (:func:`~.feedforward.model_following_force_n`; 0 when off).

    ``p`` its parameters (``_SAT_*``), the depth reference's rate [m/s] and acceleration [m/s^2].
    """
    if p[_SAT_FEEDFORWARD_ON] == 0.0:
        return 0.0
    return model_following_force_n(ref_rate_mps, ref_acc_mps2, p[_SAT_MASS], p[_SAT_DAMPING])


@kernel
def _sat_pitch_reserve(s: np.ndarray, p: np.ndarray, io: np.ndarray, o: np.ndarray, feedforward_n: float) -> float:
    """This period's :func:`scheduled_reserve` [N m], the heave need estimated at the last hold (in ``s``).

    At a constant reference the L1 filter's equilibrium is omega u_a = k_g r - sigma_hat, and
    u_a - km_p r (u_m at the reference) is the heave that holds the hull there: its floatability,
    as the L1 loop sees it. While the reference moves it also holds the plant's damping of the
    motion, so it is only followed at holds. ``o`` is the L1 output vector: a general geometry's
    polygon at ``O_POLY`` (no edges: the vertical pair).
    """
    hold = io[_U_A] - p[_SAT_KM_P] * io[_REF]
    if s[_S_HAS_HOLD] == 0.0:
        s[_S_HAS_HOLD], s[_S_HOLD] = 1.0, hold
    elif io[_REF + 2] == 0.0 and io[_REF + 3] == 0.0:
        s[_S_HOLD] += p[_SAT_HOLD_SHARE] * (hold - s[_S_HOLD])
    pitch = io[_REF + 1]
    moment = pitch_hold_moment_nm(pitch, p[_SAT_RIGHTING], p[_SAT_MARGIN])
    need = s[_S_HOLD] + feedforward_n
    edges = int(o[O_POLY])
    if edges == 0:
        return reserve_nm(moment, io[_E], need, pair_reserve_cap_n(p[_SAT_REACH], moment, o[O_L1]), p[_AUG_BAND],
                          p[_SAT_TOLERANCE])
    # A general geometry: the room its polygon leaves beside the moment, in the need's direction.
    low, high = reach_interval(o[O_POLY + 1:O_POLY + 1 + edges], o[O_POLY + 1 + edges:O_POLY + 1 + 2 * edges],
                               math.copysign(moment, pitch))
    return reserve_nm(moment, io[_E], abs(need), high if need >= 0.0 else -low, p[_AUG_BAND], p[_SAT_TOLERANCE])


@kernel
def _sat_room(p: np.ndarray, o: np.ndarray, reserve: float, u_z: float,
              u_theta: float) -> tuple[float, float, float, float]:
    """The interval of u_p per axis that keeps the total command within the thrusters' reach.

    ``u_z`` [N], ``u_theta`` [N m] the L1 command u_m + u_a, ``reserve`` the pitch reserve [N m];
    returns (low depth, low pitch, high depth, high pitch). With depth priority (the L1 default)
    the heave may use the range the kept pitch moment (the reserve, of the moment's sign) leaves,
    else the range the whole moment leaves; the pitch what is left at the heave asked. On the
    vertical pair (``o`` has no polygon) those ranges are its diamond's, a general geometry's are
    its polygon's. Never deepen a saturation (0 stays allowed), never beyond the authority.
    """
    edges = int(o[O_POLY])
    depth_first = p[_SAT_DEPTH_FIRST] != 0.0
    if edges == 0:
        limit, l1 = o[O_LIMIT], o[O_L1]
        if depth_first:
            heave = p[_SAT_REACH] - py_min(abs(u_theta), reserve) / l1
        else:
            heave = pair_heave_room_n(limit, l1, u_theta)
        pitch = pair_pitch_room_nm(limit, l1, u_z)
        heave_low, heave_high, pitch_low, pitch_high = -heave, heave, -pitch, pitch
    else:
        a, b = o[O_POLY + 1:O_POLY + 1 + edges], o[O_POLY + 1 + edges:O_POLY + 1 + 2 * edges]
        moment = math.copysign(py_min(abs(u_theta), reserve), u_theta) if depth_first else u_theta
        heave_low, heave_high = reach_interval(a, b, moment)
        pitch_low, pitch_high = reach_interval(b, a, u_z)
    auth_z, auth_theta = p[_SAT_AUTHORITY], p[_SAT_AUTHORITY + 1]
    return (py_max(py_min(heave_low - u_z, 0.0), -auth_z), py_max(py_min(pitch_low - u_theta, 0.0), -auth_theta),
            py_min(py_max(heave_high - u_z, 0.0), auth_z), py_min(py_max(pitch_high - u_theta, 0.0), auth_theta))


@entry("void(float64[::1], float64[::1], float64[::1], float64[::1])")
def saturated_augmentation_step(s: np.ndarray, p: np.ndarray, io: np.ndarray, o: np.ndarray) -> None:
    """l1_ext_sat's augmentation, one period: u_p into ``io[_U_P:_U_P + 2]``, its state in ``s``.

    The feedforward and the pitch reserve (:func:`sat_feedforward_n`, :func:`_sat_pitch_reserve`),
    the room they leave (:func:`_sat_room`), then the PID per axis: P on the error saturated at
    its band, I frozen outside it or when the last output was clipped or the axis limited, the
    output clipped to the room, the integral bled back (:func:`bleed_integral`); the feedforward
    added last. ``s`` (``_SAT_STATE_SIZE``), ``p`` (``_SAT_PARAM_SIZE``), ``io`` (``_AUG_IO_SIZE``),
    ``o`` the L1 output vector (the pair's limit and lever arm, a geometry's polygon).
    """
    feedforward = sat_feedforward_n(p, io[_REF + 2], io[_REF + 3])
    reserve = _sat_pitch_reserve(s, p, io, o, feedforward) if p[_SAT_RESERVE_ON] != 0.0 else 0.0
    s[_S_FEEDFORWARD], s[_S_RESERVE] = feedforward, reserve
    room = _sat_room(p, o, reserve, io[_U_L1], io[_U_L1 + 1])
    for i in range(2):
        g, c = _AUG_GAINS + 4 * i, AXIS_SIZE * i
        e, band = io[_E + i], p[_AUG_BAND + i]
        inside = abs(e) <= band
        integrate = inside and s[_S_CLIPPED + i] == 0.0 and io[_LIMITED + i] == 0.0
        e_p = py_min(py_max(e, -band), band)     # P sees the error saturated at the band
        raw = pid_axis_update(s, c, -e_p, -io[_E_DOT + i], p[g], p[g + 1], p[g + 2], p[_AUG_DT], p[_AUG_FILTER],
                              p[g + 3], False, False, integrate)
        out = py_min(room[2 + i], py_max(room[i], raw))
        s[c + INTEGRAL] = bleed_integral(s[c + INTEGRAL], raw - out, p[_AUG_BLEED])
        s[_S_CLIPPED + i] = 1.0 if out != s[c + OUTPUT] else 0.0
        io[_U_P + i] = out
    # The feedforward is the reference's, not the error's: outside the PID's bounds and room
    # (the depth-first shaping fits the total), and no part of its anti-windup.
    io[_U_P] += feedforward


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
    #: The augmentation state's size: the two channels (l1_ext_sat keeps its own after them).
    _aug_state_size: ClassVar[int] = 2 * AXIS_SIZE

    def reset_augmentation(self) -> None:
        self._aug_state = np.zeros(self._aug_state_size)
        self._aug_io = np.zeros(_AUG_IO_SIZE)
        self.aug = (PIDAugmentation(self._aug_state, 0), PIDAugmentation(self._aug_state, AXIS_SIZE))

    def _aug_params(self) -> np.ndarray:
        """The augmentation kernels' parameters of the active gains (one vector per gains object)."""
        g = self.gains
        cached = self._aug_params_of
        if cached is None or cached[0] is not g:
            cached = self._aug_params_of = (g, np.array(self._aug_param_values(g), dtype=np.float64))
        return cached[1]

    def _aug_param_values(self, g: PG) -> list[float]:
        """:meth:`_aug_params`' values (``_AUG_PARAM_SIZE``): the PID's, then l1_ext_sat's bands and bleed share."""
        band = (getattr(g, "depth_error_band_m", 0.0), getattr(g, "pitch_error_band_rad", 0.0))
        bleed = min(1.0, self.context.period_s / g.tracking_s) if isinstance(g, L1ExtSatGains) else 0.0
        return [g.aug_depth_kp, g.aug_depth_ki, g.aug_depth_kd, g.aug_depth_integral_limit_n,
                g.aug_pitch_kp, g.aug_pitch_ki, g.aug_pitch_kd, g.aug_pitch_integral_limit_nm,
                self.context.period_s, g.aug_derivative_filter_s, *band, bleed]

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

    def _load_errors(self, sample: SensorSample, reference: Reference) -> np.ndarray:
        """The augmentation kernels' in-out vector with e = y - r and e_dot per axis loaded."""
        io = self._aug_io
        io[:_U_P] = (sample.depth_m - reference.depth_m, sample.pitch_rad - reference.pitch_rad,
                     sample.depth_rate_mps - reference.depth_rate_mps,
                     sample.pitch_rate_radps - reference.pitch_rate_radps)
        return io

    def augmentation(self, sample: SensorSample, reference: Reference, u_l1: list[float]) -> list[float]:
        io = self._load_errors(sample, reference)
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

    # --- a compiled loop's access ------------------------------------------------------------
    def loop_augmentation(self) -> tuple[int, np.ndarray, np.ndarray]:
        """Kind 1, :func:`pid_augmentation_step`: its channels (this controller's own array) and parameters."""
        return 1, self._aug_state, self._aug_params()

    def augmentation_aux(self) -> tuple[float, float]:
        """The integral terms (the loop writes them each period from the channels)."""
        return self.aug[0].integral, self.aug[1].integral

    def augmentation_columns(self, terms: np.ndarray, aug: np.ndarray) -> dict[str, np.ndarray]:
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

    def augmentation_columns(self, terms: np.ndarray, aug: np.ndarray) -> dict[str, np.ndarray]:
        return {"aug_u_p_depth_n": terms[:, T_U_P].copy(), "aug_u_p_pitch_nm": terms[:, T_U_P + 1].copy(),
                "aug_delta_depth_m": terms[:, T_AUX].copy(), "aug_delta_pitch_rad": terms[:, T_AUX + 1].copy()}


class L1ExtSatController(PIDAugmentedL1[L1ExtSatGains]):
    """Extended L1 with a bounded, saturation-aware PID augmentation (ours; see module docstring)."""

    name = "l1_ext_sat"
    Gains = L1ExtSatGains
    description = "Extended L1, ours: PID augmentation with bounded authority, thrust room and anti-windup"
    colour = "tab:red"
    linear_zone = " inside the error band, unsaturated"
    _aug_state_size = _SAT_STATE_SIZE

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

        Set each period by :func:`scheduled_reserve` (:func:`reserve_nm`) from the pitch target and
        the depth error (0 for a level target or with ``pitch_reserve`` off).
        """
        return float(self._aug_state[_S_RESERVE])

    def _aug_param_values(self, g: L1ExtSatGains) -> list[float]:
        """The PID's parameters, then the room's, the reserve's and the feedforward's (``_SAT_*``)."""
        return [*super()._aug_param_values(g), g.depth_authority_n, g.pitch_authority_nm, float(g.depth_priority),
                float(g.pitch_reserve), float(g.depth_feedforward), g.mz_kg, g.dz_nspm + g.depth_km_d, g.depth_km_p,
                min(1.0, self.context.period_s / g.pitch_reserve_estimate_s), self.context.vehicle.righting_moment_nm,
                g.pitch_reserve_margin_rad, g.pitch_reserve_tolerance_n, self.pair.reach.heave_n]

    def augmentation(self, sample: SensorSample, reference: Reference, u_l1: list[float]) -> list[float]:
        io = self._load_errors(sample, reference)
        io[_LIMITED:] = (*self.axis_limited, reference.depth_m, reference.pitch_rad, reference.depth_rate_mps,
                         reference.depth_acc_mps2, self._u_a[0], *u_l1)
        self._k.saturated_augmentation_step(self._aug_state, self._aug_params(), io, self._out)
        out: list[float] = io[_U_P:_U_P + 2].tolist()
        return out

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
        feedforward = float(sat_feedforward_n(self._aug_params(), reference.depth_rate_mps, reference.depth_acc_mps2))
        self._aug_state[_S_FEEDFORWARD] = feedforward
        return np.array([feedforward, 0.0])

    def augmentation_state(self) -> dict[str, float]:
        out = super().augmentation_state()
        s = self._aug_state.tolist()
        out.update((name, s[i]) for name, i in _SAT_COLUMNS)
        return out

    # --- a compiled loop's access ------------------------------------------------------------
    def loop_augmentation(self) -> tuple[int, np.ndarray, np.ndarray]:
        """Kind 3, :func:`saturated_augmentation_step`: its state (this controller's own array) and parameters."""
        return 3, self._aug_state, self._aug_params()

    def augmentation_columns(self, terms: np.ndarray, aug: np.ndarray) -> dict[str, np.ndarray]:
        out = super().augmentation_columns(terms, aug)
        out.update((name, aug[:, i].copy()) for name, i in _SAT_COLUMNS)
        return out
