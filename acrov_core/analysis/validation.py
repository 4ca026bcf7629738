"""Is a proposed gain change safe? The one check the operator server runs on every gain edit.

:func:`validate_gain_change` takes the active controller and a partial change of its gains
and returns a :class:`GainVerdict`: ``ok`` (may be applied), ``errors`` (why not),
``warnings`` (applied, but the pilot should know), the merged ``gains`` when acceptable,
and ``details`` with the numbers behind every message.

Checks, in order
----------------
1. Values: unknown field names, non-finite numbers (NaN, inf) and every rule of the
   controller's pydantic ``Gains`` model (sign, range). Each error names the field and the
   rule. Nothing else runs if one fails.
2. Per controller:

   ``pid``
       Discrete-time margins of the depth and pitch loops at the control period
       (:func:`~acrov_core.analysis.margins.pid_loop_margins`: ZOH plant, one-period delay,
       derivative filter). Depth with neither P nor I is an error (the heave axis integrates:
       a zero loop has "infinite" margins), depth without I a warning with the steady error
       the floatability leaves.
   ``nasf``
       The recovered App. B conditions (i), (i'), (ii), (iii) and the Hurwitz condition of
       the error dynamics, per axis (:func:`~acrov_core.analysis.nasf_conditions.nasf_conditions`).
   ``l1``, ``l1_ext_pid``, ``l1_ext_np``, ``l1_ext_sat``
       ``A_m`` Hurwitz, and its poles and the filter's within what the controller can run at
       its period (none beyond the Nyquist frequency pi/T, no time constant over 20 s: both
       errors); the L1 sufficient condition eq. 5.27 for the design the gains imply
       (:func:`~acrov_core.analysis.controller_designs.l1_design_from_gains`); for the
       extended variants, the margins of the fixed-gain loop ``u_m + u_p`` (adaptation
       frozen) per axis (:func:`~acrov_core.analysis.controller_designs.fixed_gain_loop`).
   anything else
       Values only, and a warning that no stability check exists for it.

Severity policy
---------------
Margins (PID loops, extended-L1 fixed-gain loops) against fixed floors
(:class:`MarginFloors`): an unstable closed loop, a phase margin under 15 deg or a gain
margin under 3 dB is an error; under 30 deg or 6 dB a warning. (6 dB and 30 deg are the
usual design minima; the hard floors leave a factor 1.4 of gain and 15 deg of phase for
what the linear model leaves out: thruster lag, saturation, latency jitter.)

The App. B and eq. 5.27 conditions are sufficient conditions, and the shipped defaults
fail some of them: Table 8.1's pitch gains fail every NASF condition, Hurwitz included
(``Kd Kp = 0.24 < Ki = 2``), Table 8.1's ``c0 = 0.3, c1 = 0.1`` fail (iii) on depth too, and
our default L1 design exceeds the L1 bound about ninefold. A pilot must be able to fly the
defaults, so the defaults are the baseline: a condition that fails is an **error** when
the change makes it fail by more than the controller's default gains do (margin
``lhs - rhs`` lower for NASF; ratio ``||G||_L1 / bound`` higher for L1), or when the defaults
satisfy it; otherwise (fails, but no worse than the defaults) it is a **warning** that says
so. A condition that holds is silent. So the defaults, and every change at least as well
covered by the proofs, are accepted with warnings; changes that leave the proven region
the defaults were in, or go further from it, are refused.

Speed: every analysis is cached on the numbers it depends on (``functools.lru_cache``), so
an edit that leaves them unchanged costs microseconds, and the baselines of the defaults
are computed once per process. Measured on this 2-core machine (median of 5 new changes):
PID 6 ms (60 ms for the first call of a process), NASF under 1 ms, a new L1 design 16 ms
(the L1 norms at rtol 1e-3; up to 0.25 s for the slowest designs accepted), an
extended-L1 augmentation edit 6 ms; cached: under 0.2 ms.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, Mapping

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..errors import format_validation_error
from .controller_designs import (
    L1_FAMILY,
    L1Bounds,
    reference_model,
    fixed_gain_feedback,
    fixed_gain_loop,
    l1_design_from_gains,
)
from .l1_condition import l1_condition
from .margins import Margins, loop_margins, pid_loop_margins
from .nasf_conditions import DEFAULT_BETA, nasf_conditions

__all__ = [
    "GainVerdict",
    "MarginFloors",
    "DEFAULT_FLOORS",
    "L1_VALIDATION_RTOL",
    "SLOWEST_TIME_CONSTANT_S",
    "validate_gain_change",
    "margin_findings",
    "meets_floors",
]

AXES = ("depth", "pitch")
L1_VALIDATION_RTOL = 1e-3
"""Relative tolerance of the L1 norms in validation (the verdicts move at the 1e-3 level only near the bound)."""


class GainVerdict(BaseModel):
    """Outcome of :func:`validate_gain_change`."""

    model_config = ConfigDict(frozen=True)

    ok: bool = Field(description="True if the change may be applied (no errors)")
    errors: list[str] = Field(default_factory=list, description="Why the change is refused")
    warnings: list[str] = Field(default_factory=list, description="Accepted, but worth the pilot's attention")
    gains: dict[str, Any] | None = Field(None, description="The merged gains when ok, else None")
    details: dict[str, Any] = Field(default_factory=dict, description="The numbers behind the messages")


class MarginFloors(BaseModel):
    """Floors on the stability margins: below ``hard_*`` an error, below ``soft_*`` a warning."""

    model_config = ConfigDict(frozen=True)

    soft_phase_margin_deg: float = 30.0
    soft_gain_margin_db: float = 6.0
    hard_phase_margin_deg: float = 15.0
    hard_gain_margin_db: float = 3.0


DEFAULT_FLOORS = MarginFloors()


# --------------------------------------------------------------------------------------
# Margins against floors
# --------------------------------------------------------------------------------------
def margin_findings(label: str, margins: Margins, floors: MarginFloors = DEFAULT_FLOORS
                    ) -> tuple[list[str], list[str]]:
    """Errors and warnings for one loop's margins.

    Parameters
    ----------
    label : str
        Loop name used in the messages, e.g. ``"pitch"``.
    margins : Margins
        ``None`` margins are infinite (always fine).
    floors : MarginFloors

    Returns
    -------
    (errors, warnings) : tuple of list of str
        E.g. ``"pitch phase margin 12.0 deg is 18.0 deg below the 30 deg floor"``.
    """
    if not margins.closed_loop_stable:
        loop = label if "loop" in label else f"{label} loop"
        return [f"{loop} is unstable (closed-loop pole outside the unit circle)"], []
    errors: list[str] = []
    warnings: list[str] = []
    checks = (("phase margin", margins.phase_margin_deg, "deg", floors.hard_phase_margin_deg,
               floors.soft_phase_margin_deg),
              ("gain margin", margins.gain_margin_db, "dB", floors.hard_gain_margin_db, floors.soft_gain_margin_db))
    for what, value, unit, hard, soft in checks:
        if value is None:
            continue
        if value < hard:
            errors.append(f"{label} {what} {value:.1f} {unit} is {hard - value:.1f} {unit} below the "
                          f"{hard:g} {unit} hard floor")
        elif value < soft:
            warnings.append(f"{label} {what} {value:.1f} {unit} is {soft - value:.1f} {unit} below the "
                            f"{soft:g} {unit} floor")
    return errors, warnings


def meets_floors(margins: Margins, floors: MarginFloors = DEFAULT_FLOORS) -> bool:
    """Stable and every finite margin at or above the soft floors."""
    errors, warnings = margin_findings("loop", margins, floors)
    return not errors and not warnings


# --------------------------------------------------------------------------------------
# Step 1: values
# --------------------------------------------------------------------------------------
def _rule(error: Mapping[str, Any]) -> str:
    msg = str(error.get("msg", "invalid"))
    return msg[0].lower() + msg[1:] if msg else "invalid"


def _value_errors(controller, changes: Mapping[str, Any]) -> tuple[list[str], BaseModel | None]:
    known = set(controller.Gains.model_fields)
    errors = [f"{key}: unknown gain for controller {controller.name!r} (known: {', '.join(sorted(known))})"
              for key in changes if key not in known]
    # Non-finite numbers get one plain message (some fields may accept them by their model).
    bad = {key for key, value in changes.items()
           if key in known and isinstance(value, float) and not math.isfinite(value)}
    errors += [f"{key}: must be a finite number, got {changes[key]}" for key in sorted(bad)]
    rest = {key: value for key, value in changes.items() if key in known and key not in bad}
    try:
        gains = controller.proposed_gains(rest)
    except ValidationError as exc:
        gains = None
        for err in exc.errors():
            loc = ".".join(str(x) for x in err.get("loc", ())) or "(gains)"
            errors.append(f"{loc}: {_rule(err)}, got {err.get('input')!r}")
    return errors, (gains if not errors else None)


# --------------------------------------------------------------------------------------
# Step 2: per controller (cached on the numbers each analysis depends on)
# --------------------------------------------------------------------------------------
# Frozen pydantic models (VehicleParams, AxisFeedback) hash by value: they are cache keys as they are.
@lru_cache(maxsize=512)
def _pid_margins(kp: float, ki: float, kd: float, axis: str, period_s: float, filter_s: float, vehicle) -> Margins:
    return pid_loop_margins(kp, ki, kd, axis=axis, period_s=period_s, derivative_filter_s=filter_s, vehicle=vehicle)


def _check_pid(controller, gains, report: _Report) -> None:
    ctx = controller.context
    # The depth plant integrates: with neither P nor I nothing holds the depth, and the loop
    # transfer function is zero, so its "infinite margins" would read as safe.
    if gains.depth_kp == 0 and gains.depth_ki == 0:
        report.errors.append("depth_kp and depth_ki are both 0: nothing holds the depth (the heave axis "
                             "integrates the floatability)")
        return
    if gains.depth_ki == 0:
        offset = abs(ctx.vehicle.floatability_n) / gains.depth_kp
        report.warnings.append(f"depth_ki = 0: the floatability ({abs(ctx.vehicle.floatability_n):g} N) leaves a "
                               f"steady depth error of {100 * offset:.3g} cm")
    for axis in AXES:
        m = _pid_margins(*(float(getattr(gains, f"{axis}_{g}")) for g in ("kp", "ki", "kd")), axis,
                         float(ctx.period_s), float(gains.derivative_filter_s), ctx.vehicle)
        report.details[f"{axis}_margins"] = m.model_dump(mode="json")
        report.add(*margin_findings(axis, m))


def _nasf_result(gains):
    return nasf_conditions(gains.c0, gains.c1, [gains.depth_kp, gains.pitch_kp], [gains.depth_ki, gains.pitch_ki],
                           [gains.depth_kd, gains.pitch_kd], beta=DEFAULT_BETA)


@lru_cache(maxsize=4)
def _nasf_default_margins(gains_cls) -> dict[tuple[str, str], float]:
    result = _nasf_result(gains_cls())
    return {(a.axis, q.name): q.margin for a in result.axes for q in a.inequalities}


def _nasf_label(name: str) -> str:
    return "Hurwitz error dynamics" if name == "hurwitz" else f"({name})"


def _check_nasf(controller, gains, report: _Report) -> None:
    c0, c1 = float(gains.c0), float(gains.c1)
    if c0 <= 0 or c1 <= 0:
        report.errors.append(f"c0 and c1 must be positive for the App. B conditions (y_A = c0 e + c1 e_dot), "
                             f"got c0 = {c0:g}, c1 = {c1:g}")
        return
    result = _nasf_result(gains)
    baseline = _nasf_default_margins(type(gains))
    report.details["nasf_conditions"] = result.model_dump(mode="json")
    for axis in result.axes:
        tolerated = []
        for q in axis.inequalities:
            if q.satisfied:
                continue
            text = f"NASF {axis.axis} {_nasf_label(q.name)} fails: {q.expression} by {-q.margin:.4g}"
            default = baseline.get((axis.axis, q.name))
            if default is None or default > 0:
                report.errors.append(f"{text} (the default gains satisfy it)")
            elif q.margin < default - 1e-12 * max(1.0, abs(default)):
                report.errors.append(f"{text}, worse than the default gains ({-default:.4g})")
            else:
                tolerated.append(f"{_nasf_label(q.name)} by {-q.margin:.4g}")
        if tolerated:
            # One line per axis: these fail for the shipped defaults too (see the severity policy).
            report.warnings.append(f"NASF {axis.axis}: App. B conditions not met, no worse than with the default "
                                   f"gains: {', '.join(tolerated)}; stability of this axis is not proven")


@lru_cache(maxsize=128)
def _l1_condition_cached(design_json: str):
    from .l1_condition import L1Design

    return l1_condition(L1Design.model_validate_json(design_json), rtol=L1_VALIDATION_RTOL)


def _l1_ratio(gains) -> tuple[float, Any]:
    result = _l1_condition_cached(l1_design_from_gains(gains, bounds=L1Bounds()).model_dump_json())
    return result.g_l1_norm / result.bound if result.bound > 0 else math.inf, result


@lru_cache(maxsize=8)
def _l1_default_ratio(gains_cls) -> float:
    return _l1_ratio(gains_cls())[0]


@lru_cache(maxsize=512)
def _fixed_margins(feedback, period_s: float, vehicle) -> Margins:
    return loop_margins(fixed_gain_loop(feedback, period_s=period_s, vehicle=vehicle))


def _check_l1(controller, gains, report: _Report) -> None:
    am = reference_model(gains)[0]
    poles = np.linalg.eigvals(am)
    if np.any(poles.real >= 0.0):
        report.errors.append("L1 reference model A_m = A - B_m k_m is not Hurwitz (eq. 5.22): eigenvalues "
                             f"{', '.join(f'{p.real:.3g}' for p in sorted(poles, key=lambda p: p.real))}; "
                             "each axis needs km_p > 0 and some damping, dz_nspm + depth_km_d > 0 "
                             "(dtheta_nmsprad + pitch_km_d > 0 for pitch)")
        return
    problem = _l1_out_of_range(poles, gains, float(controller.context.period_s))
    if problem:
        report.errors.append(problem)
        return
    try:
        ratio, result = _l1_ratio(gains)
    except ValueError as exc:  # singular k_g, unstable filter
        report.errors.append(f"L1 design invalid: {format_validation_error(exc)}")
        return
    report.details["l1_condition"] = result.model_dump(mode="json")
    if not result.satisfied:
        default = _l1_default_ratio(type(gains))
        if result.bound > 0:
            text = (f"L1 condition (eq. 5.27) violated: ||G||_L1 = {result.g_l1_norm:.4g} exceeds the bound "
                    f"{result.bound:.4g} (x{ratio:.3g})")
        else:
            text = (f"L1 condition (eq. 5.27) violated: its bound is not positive (||H C k_g||_L1 ||r|| = "
                    f"{result.kg_c_h_l1_norm * L1Bounds().r_linf:.4g} >= rho_r - rho_in), no ||G||_L1 satisfies it")
        if default < 1.0:
            report.errors.append(f"{text}; the default design satisfies it")
        elif ratio > default * (1.0 + 1e-6):
            report.errors.append(f"{text}, worse than the default design (x{default:.3g})")
        else:
            report.warnings.append(f"{text}; the default design exceeds it too (x{default:.3g}): "
                                   "the sufficient condition does not prove this design stable")
    if controller.name == "l1":
        return
    ctx = controller.context
    for axis in AXES:
        feedback = fixed_gain_feedback(controller.name, gains, axis)
        m = _fixed_margins(feedback, float(ctx.period_s), ctx.vehicle)
        report.details[f"{axis}_fixed_gain_margins"] = {**m.model_dump(mode="json"),
                                                        "augmentation": feedback.augmentation}
        report.add(*margin_findings(f"{axis} fixed-gain loop (u_m + u_p, adaptation frozen)", m))


SLOWEST_TIME_CONSTANT_S = 20.0
"""Slowest L1 reference-model or filter time constant the check accepts [s] (see _l1_out_of_range)."""


def _l1_out_of_range(am_poles: np.ndarray, gains, period_s: float) -> str | None:
    """Why an L1 design is outside what the controller can run and the check can evaluate, or None.

    Poles beyond the Nyquist frequency pi/T cannot be realised at the control period (a
    filter that fast is C(z) = 1, no filter at all), and a time constant over 20 s is no
    reference model for a loop that must settle a depth level within 45 s (the default
    design's slowest is 2.4 s, App. C's 7.9 s). Both also bound the L1 norms' impulse
    responses (horizon 12 time constants, step 0.2 / fastest pole), which keeps a new
    design's check near 0.1-0.25 s at worst on this machine.
    """
    nyquist = math.pi / period_s
    filter_poles = -float(gains.omega) * np.array([float(gains.depth_k), float(gains.pitch_k)])
    for label, poles in (("reference model A_m", am_poles), ("filter C(s) = omega k / (s + omega k)", filter_poles)):
        fast, slow = float(np.max(np.abs(poles))), float(np.min(-np.real(poles)))
        if fast > nyquist:
            return (f"L1 {label} has a pole at {fast:.4g} rad/s, beyond the Nyquist frequency pi/T = "
                    f"{nyquist:.3g} rad/s of the {period_s:g} s control period")
        if slow * SLOWEST_TIME_CONSTANT_S < 1.0:
            return (f"L1 {label} has a time constant of {1.0 / slow:.3g} s, over the "
                    f"{SLOWEST_TIME_CONSTANT_S:g} s this check accepts")
    return None


class _Report:
    __slots__ = ("errors", "warnings", "details")

    def __init__(self) -> None:
        self.errors: list[str] = []
        self.warnings: list[str] = []
        self.details: dict[str, Any] = {}

    def add(self, errors: list[str], warnings: list[str]) -> None:
        self.errors += errors
        self.warnings += warnings


_CHECKS = {"pid": _check_pid, "nasf": _check_nasf, **{name: _check_l1 for name in L1_FAMILY}}


def validate_gain_change(controller, changes: Mapping[str, Any]) -> GainVerdict:
    """Check a proposed (partial) change of the active controller's gains.

    Parameters
    ----------
    controller : acrov_core.controllers.base.Controller
        The active controller (``.name``, ``.gains``, ``.proposed_gains``, ``.context``).
    changes : mapping of str to value
        Field name to new value; the other gains keep their active values.

    Returns
    -------
    GainVerdict
        ``ok`` False with ``errors`` if the change must not be applied; see the module
        docstring for the checks and the severity policy.
    """
    report = _Report()
    value_errors, gains = _value_errors(controller, changes)
    if gains is None:
        return GainVerdict(ok=False, errors=value_errors)
    check = _CHECKS.get(controller.name)
    if check is None:
        report.warnings.append(f"no stability check exists for controller {controller.name!r}: "
                               "only the values were validated")
    else:
        check(controller, gains, report)
    ok = not report.errors
    return GainVerdict(ok=ok, errors=report.errors, warnings=report.warnings,
                       gains=gains.model_dump(mode="json") if ok else None, details=report.details)
