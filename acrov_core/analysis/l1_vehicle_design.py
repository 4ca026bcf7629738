"""The L1 family's gains for another vehicle: the AC-ROV's design carried over by its design rules.

The four L1 controllers (``l1``, ``l1_ext_pid``, ``l1_ext_np``, ``l1_ext_sat``) are designed
on a model of the vehicle (eq. 5.22-5.27): the reference model ``A_m = A - B_m k_m`` with
``A = [[0, I], [0, -D/M]]`` and ``B_m = [0; M^-1]`` per axis, the filter
``C(s) = omega k / (s + omega k)``, the projection bounds on the estimates, and (extended
variants) a fixed-gain augmentation. The AC-ROV's defaults are one such design for App. E's
heave and pitch model (Mz 3 kg, Dz 12 N s/m, Mtheta 0.0117 kg m^2, Dtheta 0.17 N m s/rad).
:func:`scaled_l1_gains` makes the same design for another vehicle's model:

- **design model** (certainty equivalence, as NASF's start): ``mz_kg = m + Z_wdot``,
  ``mtheta_kgm2 = Iy + M_qdot`` of the vehicle (:class:`~acrov_core.plant.reduced_model.ReducedModel`);
  ``dz_nspm`` and ``dtheta_nmsprad`` the vehicle's damping times the default's fraction of
  App. E's (1 for ``l1``; ``l1_ext_sat`` designs on a sixth of it);
- **stiffness** of each axis' feedback (``km_p``, the augmentation's ``aug_*_kp/ki/kd``, the
  non-linear law's ``np_*_a1/a2``): depth scaled by the heave mass Mz, so that the reference
  model keeps its natural frequency (the same error gives the same acceleration); pitch scaled by
  the righting moment W zG, so that it keeps its stiffness relative to the vehicle's own
  (``km_p / W zG``: 0.5 on the AC-ROV). Scaling pitch by the inertia instead (31 x on the
  BlueROV2, whose W zG is only 2.2 x the AC-ROV's) put the reference model's fast pole at
  12.5 rad/s and left the extended controllers' fixed-gain pitch loop unstable at 10 Hz;
- **damping**: ``km_d`` such that each axis' reference model keeps the default's damping ratio,
  ``(D + km_d) / M = 2 zeta omega_n`` (at least 0): depth keeps its poles exactly. The depth
  rate gains (``depth_km_d``, ``aug_depth_kd``) multiply the estimated depth rate, whose noise is
  the sensor's, not the vehicle's: at their full scaled values (96 and 54 N s/m on the
  BlueROV2) they made 6-29 N of RMS force noise and a limit cycle on bluerov2-nominal. So
  :func:`designed_l1_gains` takes the smallest fraction of them, from 0 up, that the validator
  accepts (A_m, the L1 condition) with the fixed-gain loop's margins at their floors (30 deg,
  6 dB: no margin warning);
- **filter**: ``omega``, ``depth_k``, ``pitch_k`` kept (a bandwidth in rad/s: the same
  fraction of the uncertainty is passed in the same time);
- **force bounds** (projection bounds, the augmentation's integral limits, ``l1_ext_sat``'s
  authorities): scaled by the weight (depth) and by W zG (pitch), the forces the vehicle's
  uncertainty is made of (the floatability is a fraction of the weight);
- everything in metres, radians and seconds (error bands, the non-linear law's delta,
  tracking times, the derivative filter) kept.

The result is then checked by the validator (:func:`~acrov_core.analysis.validation.validate_gain_change`:
A_m Hurwitz and within the control period's Nyquist frequency, the L1 condition of eq. 5.27,
the fixed-gain loop's margins on the vehicle's own axis plants): ``acrov analyze gains
--controller C --plant P --set ...``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel

from ..controllers.base import ControllerContext
from ..controllers.registry import controller_class
from acrov_core.plant.reduced_model import ReducedModel
from acrov_core.plant.vehicle import VehicleParams

if TYPE_CHECKING:
    from ..experiments.metrics import RunMetrics
    from ..experiments.scenarios import Scenario
    from .validation import GainVerdict

__all__ = ["L1_FAMILY", "RATE_FRACTIONS", "DEPTH_RATE_GAINS", "designed_l1_gains", "DEPTH_MASS_SCALED", "PITCH_STIFFNESS_SCALED", "WEIGHT_SCALED", "RIGHTING_SCALED",
           "scaled_l1_gains", "AUGMENTATION_GAINS", "AUGMENTATION_FRACTIONS", "FlownDesign", "candidate_gains", "flown_l1_gains",
           "flight_score"]

#: The controllers this design covers.
L1_FAMILY: tuple[str, ...] = ("l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat")
#: Gains per unit of depth error, rate or integral [N/m, N s/m, N/(m s), N/m^alpha]: times Mz' / Mz.
DEPTH_MASS_SCALED: tuple[str, ...] = ("depth_km_p", "aug_depth_kp", "aug_depth_ki", "aug_depth_kd", "np_depth_a1",
                                      "np_depth_a2")
#: The same for pitch [N m/rad, ...]: times (W zG)' / (W zG).
PITCH_STIFFNESS_SCALED: tuple[str, ...] = ("pitch_km_p", "aug_pitch_kp", "aug_pitch_ki", "aug_pitch_kd",
                                           "np_pitch_a1", "np_pitch_a2")
#: Heave forces [N]: times W' / W.
WEIGHT_SCALED: tuple[str, ...] = ("depth_bound_n", "aug_depth_integral_limit_n", "depth_authority_n")
#: Pitch moments [N m]: times (W zG)' / (W zG).
RIGHTING_SCALED: tuple[str, ...] = ("pitch_bound_nm", "aug_pitch_integral_limit_nm", "pitch_authority_nm")
#: The depth rate gains :func:`designed_l1_gains` scales down (see the module docstring).
DEPTH_RATE_GAINS: tuple[str, ...] = ("depth_km_d", "aug_depth_kd")
#: The fractions of them tried, smallest first.
RATE_FRACTIONS: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0)
#: The augmentation's depth gains (the extended controllers' fixed-gain PID) :func:`flown_l1_gains` scales down.
AUGMENTATION_GAINS: tuple[str, ...] = ("aug_depth_kp", "aug_depth_ki", "aug_depth_kd")
#: The fractions of them tried, largest first.
AUGMENTATION_FRACTIONS: tuple[float, ...] = (1.0, 0.5, 0.35, 0.2, 0.1, 0.05)
#: Significant digits of the gains written (a plant file is read by people).
_DIGITS = 4


def _round(x: float) -> float:
    return float(f"{x:.{_DIGITS}g}")


def _same_damping_ratio(kp_old: float, m_old: float, damping_old: float, kp_new: float, m_new: float,
                        d_new: float) -> float:
    """The rate gain km_d [N s/m or N m s/rad] that gives the new reference model the old one's damping ratio.

    Per axis ``M s^2 + (D + km_d) s + km_p``: zeta = (D + km_d) / (2 sqrt(km_p M)); at least 0.
    """
    if kp_old <= 0.0 or kp_new <= 0.0:
        raise ValueError("km_p: the reference model needs a positive position gain on each axis")
    zeta = damping_old / (2.0 * math.sqrt(kp_old * m_old))
    return max(0.0, 2.0 * zeta * math.sqrt(kp_new * m_new) - d_new)


def scaled_l1_gains(controller: str, vehicle: VehicleParams, *,
                    reference: VehicleParams | None = None) -> dict[str, float]:
    """The gains of an L1-family controller for ``vehicle``, its default design carried over (module docstring).

    Parameters
    ----------
    controller : str
        One of :data:`L1_FAMILY`.
    vehicle : VehicleParams
        The vehicle the gains are for.
    reference : VehicleParams, optional
        The vehicle the defaults were designed on (default: App. E's, ``VehicleParams()``).

    Returns
    -------
    dict of str to float
        Only the gains that differ from the controller's defaults, rounded to 4 significant
        digits (a plant file's ``[gains.<controller>]`` table).

    Raises
    ------
    ValueError
        If ``controller`` is not of the L1 family, or a model has no mass, inertia, weight or
        righting moment to scale by.
    """
    if controller not in L1_FAMILY:
        raise ValueError(f"controller: the L1 design rules cover {', '.join(L1_FAMILY)}, not {controller!r}")
    ref = reference if reference is not None else VehicleParams()
    old, new = ReducedModel.from_vehicle(ref), ReducedModel.from_vehicle(vehicle)
    if min(old.damping_heave_nspm, old.damping_pitch_nmsprad, ref.weight_n, old.righting_moment_nm,
           vehicle.weight_n, new.righting_moment_nm) <= 0.0:
        raise ValueError("vehicle: the design rules scale by the heave and pitch damping, the weight and the "
                         "righting moment W zG, which must be positive")
    defaults: BaseModel = controller_class(controller).Gains()
    g: dict[str, Any] = defaults.model_dump()
    mass = new.mass_kg / g["mz_kg"]
    weight, righting = vehicle.weight_n / ref.weight_n, new.righting_moment_nm / old.righting_moment_nm
    out: dict[str, float] = {"mz_kg": new.mass_kg, "mtheta_kgm2": new.inertia_kgm2}
    # The design damping as the default's fraction of its vehicle's.
    out["dz_nspm"] = g["dz_nspm"] / old.damping_heave_nspm * new.damping_heave_nspm
    out["dtheta_nmsprad"] = g["dtheta_nmsprad"] / old.damping_pitch_nmsprad * new.damping_pitch_nmsprad
    for names, factor in ((DEPTH_MASS_SCALED, mass), (PITCH_STIFFNESS_SCALED, righting), (WEIGHT_SCALED, weight),
                          (RIGHTING_SCALED, righting)):
        for name in names:
            if name in g:
                out[name] = g[name] * factor
    for axis, m, d in (("depth", "mz_kg", "dz_nspm"), ("pitch", "mtheta_kgm2", "dtheta_nmsprad")):
        out[f"{axis}_km_d"] = _same_damping_ratio(g[f"{axis}_km_p"], g[m], g[d] + g[f"{axis}_km_d"],
                                                  out[f"{axis}_km_p"], out[m], out[d])
    rounded = {k: _round(v) for k, v in out.items()}
    return {k: v for k, v in rounded.items() if v != g[k]}


def designed_l1_gains(controller: str, context: ControllerContext, *,
                      reference: VehicleParams | None = None) -> tuple[dict[str, float], float, GainVerdict]:
    """:func:`scaled_l1_gains` with the depth rate gains cut to the smallest fraction the validator accepts.

    Accepted: no error, and no warning of the fixed-gain loop's margins (an L1-condition
    warning that the default design has too does not count).

    Parameters
    ----------
    controller : str
        One of :data:`L1_FAMILY`.
    context : ControllerContext
        The vehicle, its thrusters and the control period (``SimConfig.controller_context()``).
    reference : VehicleParams, optional
        As :func:`scaled_l1_gains`.

    Returns
    -------
    (dict, float, GainVerdict)
        The gains that differ from the defaults, the fraction of :data:`DEPTH_RATE_GAINS` kept
        (of :data:`RATE_FRACTIONS`) and the validator's verdict on them (when no fraction
        passes: the full scaled gains with their verdict).
    """
    from ..controllers.registry import make_controller
    from .validation import validate_gain_change

    scaled = scaled_l1_gains(controller, context.vehicle, reference=reference)
    defaults: dict[str, Any] = controller_class(controller).Gains().model_dump()
    verdict: GainVerdict | None = None
    gains = scaled
    for fraction in RATE_FRACTIONS:
        gains = {**scaled, **{k: _round(fraction * scaled.get(k, defaults[k])) for k in DEPTH_RATE_GAINS
                              if k in defaults}}
        verdict = validate_gain_change(make_controller(controller, context=context), gains)
        if verdict.ok and not any("fixed-gain loop" in w for w in verdict.warnings):  # the margins' floors met
            return {k: v for k, v in gains.items() if v != defaults[k]}, fraction, verdict
    assert verdict is not None
    return scaled, 1.0, verdict


class FlownDesign(BaseModel):
    """A design :func:`flown_l1_gains` chose, and why."""

    gains: dict[str, float]
    augmentation_fraction: float
    rate_fraction: float
    #: Steady-state depth RMSE / the carried-over defaults' plus pitch RMSE / theirs (2: as good as them).
    score: float
    depth_ss_rmse_m: float
    pitch_ss_rmse_rad: float
    depth_settling_s: float
    #: How many candidates the validator accepted and were flown.
    flown: int


def candidate_gains(scaled: dict[str, float], defaults: dict[str, Any], *, augmentation: float,
                    rate: float) -> dict[str, float]:
    """``scaled`` with the augmentation's depth gains times ``augmentation`` and the depth rate gains times ``rate``.

    ``aug_depth_kd`` is both: it takes the product. Rounded as a plant file is written.
    """
    gains = dict(scaled)
    for k in AUGMENTATION_GAINS:
        if k in defaults:
            gains[k] = _round(augmentation * scaled.get(k, defaults[k]))
    for k in DEPTH_RATE_GAINS:
        if k in defaults:
            gains[k] = _round(rate * gains.get(k, defaults[k]))
    return gains


def flight_score(metrics: RunMetrics, defaults: RunMetrics) -> float | None:
    """Both axes' steady-state RMSE relative to the defaults' flight; None if a run never settles in depth."""
    d, p, d0, p0 = (metrics.depth.ss_rmse_m, metrics.pitch.ss_rmse_rad, defaults.depth.ss_rmse_m,
                    defaults.pitch.ss_rmse_rad)
    if metrics.depth.settling_time_s is None or None in (d, p, d0, p0) or not (d0 and p0):
        return None
    assert d is not None and p is not None and d0 is not None and p0 is not None
    return d / d0 + p / p0


def flown_l1_gains(controller: str, scenario: Scenario, *,
                   reference: VehicleParams | None = None) -> FlownDesign | None:
    """:func:`designed_l1_gains`, checked in flight on ``scenario``; where it fails there, the best design that flies.

    The validator's linear loop has neither the thrusters' lag nor the loop's latency, so a
    design it accepts may limit-cycle on the vehicle (``l1_ext_pid`` on the BlueROV2 Heavy:
    2.8 cm of depth RMSE, never settled). The rule's design is flown on ``scenario`` (the
    vehicle's nominal, compiled engine) against the carried-over defaults: if it settles and
    scores at most 2 (both axes' steady-state RMSE relative to the defaults', summed) it is the
    design. Otherwise every candidate of :data:`AUGMENTATION_FRACTIONS` x :data:`RATE_FRACTIONS`
    (the augmentation's depth gains and the depth rate gains times each fraction) that the
    validator accepts with the margins at their floors is flown, and the one that settles with the
    lowest score is the design.

    Parameters
    ----------
    controller : str
        One of :data:`L1_FAMILY`.
    scenario : Scenario
        The flight the candidates are judged on; its plant is the vehicle designed for.
    reference : VehicleParams, optional
        As :func:`scaled_l1_gains`.

    Returns
    -------
    FlownDesign or None
        None when no candidate settles with a score of at most 2 (the defaults then stay).
    """
    from ..controllers.registry import make_controller
    from ..experiments.runner import run_scenario
    from .validation import validate_gain_change

    context = scenario.config().controller_context()
    defaults: dict[str, Any] = controller_class(controller).Gains().model_dump()

    def fly(gains: dict[str, float]) -> RunMetrics:  # every gain given: the plant file's table plays no part
        return run_scenario(scenario, controller, gains={**defaults, **gains}, engine="auto").metrics

    def design(gains: dict[str, float], augmentation: float, rate: float, metrics: RunMetrics,
               score: float, flown: int) -> FlownDesign:
        assert metrics.depth.ss_rmse_m is not None and metrics.pitch.ss_rmse_rad is not None
        assert metrics.depth.settling_time_s is not None
        return FlownDesign(gains={k: v for k, v in gains.items() if v != defaults[k]}, augmentation_fraction=augmentation,
                           rate_fraction=rate, score=score, depth_ss_rmse_m=metrics.depth.ss_rmse_m,
                           pitch_ss_rmse_rad=metrics.pitch.ss_rmse_rad,
                           depth_settling_s=metrics.depth.settling_time_s, flown=flown)

    base = fly({})
    ruled, rate, _ = designed_l1_gains(controller, context, reference=reference)
    ruled_metrics = fly(ruled)
    score = flight_score(ruled_metrics, base)
    if score is not None and score <= 2.0:
        return design(ruled, 1.0, rate, ruled_metrics, score, 1)
    scaled = scaled_l1_gains(controller, context.vehicle, reference=reference)
    best: FlownDesign | None = None
    flown = 1
    has_augmentation = any(k in defaults for k in AUGMENTATION_GAINS)
    for augmentation in AUGMENTATION_FRACTIONS if has_augmentation else (1.0,):
        for rate in RATE_FRACTIONS:
            gains = candidate_gains(scaled, defaults, augmentation=augmentation, rate=rate)
            verdict = validate_gain_change(make_controller(controller, context=context), gains)
            if not verdict.ok or any("fixed-gain loop" in w for w in verdict.warnings):
                continue
            metrics = fly(gains)
            flown += 1
            score = flight_score(metrics, base)
            if score is not None and score <= 2.0 and (best is None or score < best.score):
                best = design(gains, augmentation, rate, metrics, score, flown)
    return best if best is None else best.model_copy(update={"flown": flown})
