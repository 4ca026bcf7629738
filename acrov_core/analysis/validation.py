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
2. Stability, by what the controller class says its gains linearise to
   (:meth:`~acrov_core.controllers.base.Controller.linearisation`), one check per kind:

   :class:`~acrov_core.controllers.pid.PIDLinearisation` (``pid``)
       Discrete-time margins of the depth and pitch loops at the control period
       (:func:`~acrov_core.analysis.margins.pid_loop_margins`: ZOH plant, one-period delay,
       derivative filter). Depth with neither P nor I is an error (the heave axis integrates:
       a zero loop has "infinite" margins), depth without I a warning with the steady error
       the floatability leaves.
   :class:`~acrov_core.controllers.nasf.NASFLinearisation` (``nasf``)
       The recovered App. B conditions (i), (i'), (ii), (iii) and the Hurwitz condition of
       the error dynamics, per axis (:func:`~acrov_core.analysis.nasf_conditions.nasf_conditions`).
   :class:`~acrov_core.controllers.l1.L1Linearisation` (``l1``, ``l1_ext_pid``, ``l1_ext_np``, ``l1_ext_sat``)
       ``A_m`` Hurwitz, and its poles and the filter's within what the controller can run at
       its period (none beyond the Nyquist frequency pi/T, no time constant over 20 s: both
       errors); the L1 sufficient condition eq. 5.27 for the design the gains imply
       (:func:`~acrov_core.analysis.controller_designs.l1_design_from_gains`); for the
       augmented variants, the margins of the fixed-gain loop ``u_m + u_p`` (adaptation
       frozen) per axis (:func:`~acrov_core.analysis.controller_designs.fixed_gain_loop`).
   no linearisation (``None``)
       Values only, and on every edit the warning that no stability check exists for the
       controller: its gains are not checked against the margins. The edit is accepted (a
       controller may be flown without a model of its law), but never silently.
3. Depth authority, for every controller whose class gives its depth law
   (:meth:`~acrov_core.controllers.base.Controller.depth_authority_terms`: ``pid``, ``nasf``
   and the L1 family), on changes the checks above accept: the steady heave thrust the depth
   loop commands for a sustained 10 cm depth error (:func:`depth_authority`) against the
   magnitude of the vehicle's floatability W - B
   (``controller.context.vehicle``). Below it, a **warning**: the vehicle cannot hold depth
   against its own buoyancy (it floats up, or sinks), naming the figure, the floatability
   and the gains to raise. Integral and adaptive actions count what they build within
   :data:`AUTHORITY_HORIZON_S` (30 s). The defaults clear it (PID 1.87 N, NASF 1.58 N,
   ``l1`` 2.45 N, ``l1_ext_pid`` 6.95 N, ``l1_ext_np`` 2.83 N, ``l1_ext_sat`` 2.48 N against
   the nominal 1.2 N); an edit to ``depth_kp = 1e-4, depth_ki = 1e-300, depth_kd = 0``
   commands 1e-5 N and warns.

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

Depth authority is only ever a warning: too little of it is a loop that drifts, not one that
diverges (the stability checks above say that), the figure is a static estimate over a
chosen horizon, and a pilot may mean it (the NASF model term ``wmb0_n`` can hold a
well-known vehicle on its own).

Speed: every analysis is cached on the numbers it depends on (``functools.lru_cache``), so
an edit that leaves them unchanged costs microseconds, and the baselines of the defaults
are computed once per process. Measured on this 2-core machine (median of 5 new changes):
PID 6 ms (60 ms for the first call of a process), NASF under 1 ms, a new L1 design 16 ms
(the L1 norms at rtol 1e-3; up to 0.25 s for the slowest designs accepted), an
extended-L1 augmentation edit 6 ms; cached: under 0.2 ms.
"""

from __future__ import annotations

import math
from functools import lru_cache, singledispatch
from typing import Any, Mapping

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..controllers.base import AXES, Axis, Controller, Linearisation
from ..controllers.l1 import AxisFeedback, L1Gains, L1Linearisation
from ..controllers.nasf import NASFLinearisation
from ..controllers.pid import PIDLinearisation
from ..errors import error_location, error_message, format_validation_error
from acrov_core.plant.vehicle import VehicleParams
from .controller_designs import L1Bounds, fixed_gain_loop, l1_design_from_gains, reference_model
from .l1_condition import L1ConditionResult, l1_condition
from .margins import Margins, loop_margins, pid_loop_margins
from .nasf_conditions import DEFAULT_BETA, NasfConditions, nasf_conditions

__all__ = [
    "GainVerdict",
    "MarginFloors",
    "DEFAULT_FLOORS",
    "L1_VALIDATION_RTOL",
    "SLOWEST_TIME_CONSTANT_S",
    "AUTHORITY_ERROR_M",
    "AUTHORITY_HORIZON_S",
    "DepthAuthority",
    "depth_authority",
    "authority_warning",
    "validate_gain_change",
    "no_check_warning",
    "margin_findings",
    "meets_floors",
]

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
def _value_errors(controller: Controller[Any], changes: Mapping[str, Any]) -> tuple[list[str], BaseModel | None]:
    known = set(controller.Gains.model_fields)
    errors = [f"{key}: unknown gain for controller {controller.name!r} (known: {', '.join(sorted(known))})"
              for key in changes if key not in known]
    # Non-finite numbers get one plain message (some fields may accept them by their model).
    bad = {key for key, value in changes.items()
           if key in known and isinstance(value, float) and not math.isfinite(value)}
    errors += [f"{key}: must be a finite number, got {changes[key]}" for key in sorted(bad)]
    rest = {key: value for key, value in changes.items() if key in known and key not in bad}
    gains: BaseModel | None
    try:
        gains = controller.proposed_gains(rest)
    except ValidationError as exc:
        gains = None
        for err in exc.errors():
            where = error_location(err.get("loc", ()), default="(gains)")
            errors.append(f"{where}: {error_message(err, lowercase=True)}, got {err.get('input')!r}")
    return errors, (gains if not errors else None)


# --------------------------------------------------------------------------------------
# Step 2: stability, one check per kind of linearisation (cached on the numbers each
# analysis depends on)
# --------------------------------------------------------------------------------------
class _Report:
    __slots__ = ("errors", "warnings", "details")

    def __init__(self) -> None:
        self.errors: list[str] = []
        self.warnings: list[str] = []
        self.details: dict[str, Any] = {}

    def add(self, errors: list[str], warnings: list[str]) -> None:
        self.errors += errors
        self.warnings += warnings


def no_check_warning(name: str) -> str:
    """The warning every edit of a controller without a linearisation gets."""
    return f"no stability check exists for controller {name!r}: its gains are not checked against the margins"


@lru_cache(maxsize=16)
def _default_linearisation(controller: type[Controller[Any]]) -> Linearisation | None:
    """The linearisation of a controller's default gains: the baseline of the severity policy."""
    return controller.linearisation(controller.Gains())


@singledispatch
def _check(linearisation: Linearisation, controller: Controller[Any], report: _Report) -> None:
    """Check one kind of linearisation; a kind without a check is a programming error, never a pass."""
    raise TypeError(f"no stability check for {type(linearisation).__name__} (controller {controller.name!r})")


# Frozen pydantic models (VehicleParams, AxisFeedback) hash by value: they are cache keys as they are.
@lru_cache(maxsize=512)
def _pid_margins(kp: float, ki: float, kd: float, axis: Axis, period_s: float, filter_s: float,
                 vehicle: VehicleParams) -> Margins:
    return pid_loop_margins(kp, ki, kd, axis=axis, period_s=period_s, derivative_filter_s=filter_s, vehicle=vehicle)


@_check.register
def _check_pid(linearisation: PIDLinearisation, controller: Controller[Any], report: _Report) -> None:
    ctx = controller.context
    depth = linearisation.depth
    kp_name, ki_name, _ = depth.names
    # The depth plant integrates: with neither P nor I nothing holds the depth, and the loop
    # transfer function is zero, so its "infinite margins" would read as safe.
    if depth.kp == 0 and depth.ki == 0:
        report.errors.append(f"{kp_name} and {ki_name} are both 0: nothing holds the depth (the heave axis "
                             "integrates the floatability)")
        return
    if depth.ki == 0:
        offset = abs(ctx.vehicle.floatability_n) / depth.kp
        report.warnings.append(f"{ki_name} = 0: the floatability ({abs(ctx.vehicle.floatability_n):g} N) leaves a "
                               f"steady depth error of {100 * offset:.3g} cm")
    for axis in AXES:
        loop = linearisation.loop(axis)
        m = _pid_margins(loop.kp, loop.ki, loop.kd, axis, float(ctx.period_s), loop.derivative_filter_s, ctx.vehicle)
        report.details[f"{axis}_margins"] = m.model_dump(mode="json")
        report.add(*margin_findings(axis, m))


def _nasf_result(lin: NASFLinearisation) -> NasfConditions:
    return nasf_conditions(lin.c0, lin.c1, list(lin.kp), list(lin.ki), list(lin.kd), beta=DEFAULT_BETA)


@lru_cache(maxsize=4)
def _nasf_default_margins(controller: type[Controller[Any]]) -> dict[tuple[str, str], float]:
    default = _default_linearisation(controller)
    if not isinstance(default, NASFLinearisation):
        return {}
    result = _nasf_result(default)
    return {(a.axis, q.name): q.margin for a in result.axes for q in a.inequalities}


def _nasf_label(name: str) -> str:
    return "Hurwitz error dynamics" if name == "hurwitz" else f"({name})"


@_check.register
def _check_nasf(linearisation: NASFLinearisation, controller: Controller[Any], report: _Report) -> None:
    c0, c1 = float(linearisation.c0), float(linearisation.c1)
    if c0 <= 0 or c1 <= 0:
        report.errors.append(f"c0 and c1 must be positive for the App. B conditions (y_A = c0 e + c1 e_dot), "
                             f"got c0 = {c0:g}, c1 = {c1:g}")
        return
    result = _nasf_result(linearisation)
    baseline = _nasf_default_margins(type(controller))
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
def _l1_condition_cached(design_json: str) -> L1ConditionResult:
    from .l1_condition import L1Design

    return l1_condition(L1Design.model_validate_json(design_json), rtol=L1_VALIDATION_RTOL)


def _l1_ratio(gains: L1Gains) -> tuple[float, L1ConditionResult]:
    result = _l1_condition_cached(l1_design_from_gains(gains, bounds=L1Bounds()).model_dump_json())
    return result.g_l1_norm / result.bound if result.bound > 0 else math.inf, result


@lru_cache(maxsize=8)
def _l1_default_ratio(controller: type[Controller[Any]]) -> float:
    default = _default_linearisation(controller)
    if not isinstance(default, L1Linearisation):
        return math.inf
    return _l1_ratio(default.gains)[0]


@lru_cache(maxsize=512)
def _fixed_margins(feedback: AxisFeedback, period_s: float, vehicle: VehicleParams) -> Margins:
    return loop_margins(fixed_gain_loop(feedback, period_s=period_s, vehicle=vehicle))


@_check.register
def _check_l1(linearisation: L1Linearisation, controller: Controller[Any], report: _Report) -> None:
    gains = linearisation.gains
    am = reference_model(gains)[0]
    if not np.all(np.isfinite(am)):  # e.g. a design mass of 5e-324 kg: no model to check
        report.errors.append("L1 reference model A_m is not finite: the design's masses and inertias "
                             "(mz_kg, mtheta_kgm2) are too small for the damping and gains they divide")
        return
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
        default = _l1_default_ratio(type(controller))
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
    if not linearisation.augmented:
        return
    ctx = controller.context
    for axis in AXES:
        feedback = linearisation.feedback(axis)
        m = _fixed_margins(feedback, float(ctx.period_s), ctx.vehicle)
        report.details[f"{axis}_fixed_gain_margins"] = {**m.model_dump(mode="json"),
                                                        "augmentation": feedback.augmentation}
        report.add(*margin_findings(f"{axis} fixed-gain loop (u_m + u_p, adaptation frozen)", m))


SLOWEST_TIME_CONSTANT_S = 20.0
"""Slowest L1 reference-model or filter time constant the check accepts [s] (see _l1_out_of_range)."""


def _l1_out_of_range(am_poles: np.ndarray, gains: L1Gains, period_s: float) -> str | None:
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


# --------------------------------------------------------------------------------------
# Step 3: depth authority (every controller with a depth loop)
# --------------------------------------------------------------------------------------
AUTHORITY_ERROR_M = 0.1
"""The sustained depth error of the authority check [m]: 10 cm, five times the 2 cm settling band."""

AUTHORITY_HORIZON_S = 30.0
"""How long integral and adaptive actions may build thrust in the authority check [s].

An integrator's command for a constant error grows without bound in theory, so the check
counts what it builds within this horizon: 30 s is how long the thesis' profile holds its
first depth level (15-45 s, ch. 8.2). A loop that needs longer to supply the floatability
at 10 cm of error has not held that level at all. (The defaults need 15.5 s, PID, and
21 s, NASF, the slowest.)
"""


class DepthAuthority(BaseModel):
    """What a depth loop commands for a sustained error, term by term (see :func:`depth_authority`)."""

    model_config = ConfigDict(frozen=True)

    thrust_n: float = Field(description="Steady heave thrust for the sustained error [N] (sum of the terms)")
    floatability_n: float = Field(description="The vehicle's W - B [N]; negative floats")
    error_m: float = Field(description="The sustained depth error [m]")
    horizon_s: float = Field(description="What integral and adaptive actions build within [s]")
    terms: dict[str, float] = Field(description="Thrust of each part of the law [N]")
    raise_gains: list[str] = Field(description="The fields that raise the thrust")
    note: str = Field("", description="What the figure leaves out, if the pilot should know")

    @property
    def sufficient(self) -> bool:
        """The thrust reaches the magnitude of the floatability."""
        return self.thrust_n >= abs(self.floatability_n)


def depth_authority(controller: type[Controller[Any]], gains: BaseModel, vehicle: VehicleParams, *,
                    error_m: float = AUTHORITY_ERROR_M,
                    horizon_s: float = AUTHORITY_HORIZON_S) -> DepthAuthority | None:
    """The steady heave thrust a depth loop commands for a sustained depth error.

    Parameters
    ----------
    controller : type of Controller
        The controller class; its
        :meth:`~acrov_core.controllers.base.Controller.depth_authority_terms` gives the terms.
    gains : pydantic.BaseModel
        That controller's (validated) gains.
    vehicle : acrov_core.plant.vehicle.VehicleParams
        Its floatability W - B is what the thrust is compared with; its sign gives the
        direction (negative: the vehicle floats up, the loop must push down).
    error_m : float
        The sustained error [m] (:data:`AUTHORITY_ERROR_M`).
    horizon_s : float
        What integral and adaptive actions build within [s] (:data:`AUTHORITY_HORIZON_S`).

    Returns
    -------
    DepthAuthority or None
        None for a controller without a known depth law. Per controller, at a level attitude:

        ``pid``
            ``Kp e + min(Ki e T, depth_integral_limit_n)``.
        ``nasf``
            ``Mz0 (Kp e + Ki min(e T, depth_integral_limit_m_s)) + min(Gamma c0 e T, room)``,
            the last term the W - B adaptation (if it adapts) within its safety range; the
            initial estimate ``wmb0_n`` is not counted.
        ``l1`` and the extended variants
            ``depth_km_p e + u_p(e) + depth_bound_n / omega`` with the adaptation at its
            projection bound (piecewise law; the gradient law's share within T, quasi-static),
            ``u_p`` the augmentation for a constant error: ``l1_ext_pid`` ``KP e + min(KI e T,
            limit)``; ``l1_ext_np`` ``g(e)`` at delta's floor (references shallower than
            ``delta_min / frac``; deeper, the linear zone widens and g shrinks);
            ``l1_ext_sat`` the same PID with P on the error clipped to its band, I frozen
            outside it, the sum clipped to its authority.
    """
    law = controller.depth_authority_terms(gains, error_m=error_m, horizon_s=horizon_s,
                                           floats_up=vehicle.floatability_n <= 0.0)
    if law is None:
        return None
    raise_gains = list(dict.fromkeys(field for term in law.terms for field in term.raise_gains))
    return DepthAuthority(thrust_n=float(sum(term.thrust_n for term in law.terms)),
                          floatability_n=float(vehicle.floatability_n), error_m=error_m, horizon_s=horizon_s,
                          terms={term.label: float(term.thrust_n) for term in law.terms}, raise_gains=raise_gains,
                          note=law.note)


def authority_warning(authority: DepthAuthority) -> str | None:
    """The pilot's warning when the depth loop cannot hold against the floatability, else None."""
    if authority.sufficient:
        return None
    drift = "floats up" if authority.floatability_n < 0 else "sinks"
    parts = ", ".join(f"{label} {value:.3g} N" for label, value in authority.terms.items())
    note = f" ({authority.note})" if authority.note else ""
    *first, last = authority.raise_gains
    fields = f"{', '.join(first)} or {last}" if first else last
    return (f"depth loop authority: a sustained {100 * authority.error_m:g} cm depth error commands "
            f"{authority.thrust_n:.3g} N of heave thrust ({parts}), below the vehicle's "
            f"{abs(authority.floatability_n):g} N floatability: the vehicle cannot hold depth against its own "
            f"buoyancy, it {drift}{note}; raise {fields}")


def _check_depth_authority(controller: Controller[Any], gains: BaseModel, report: _Report) -> None:
    authority = depth_authority(type(controller), gains, controller.context.vehicle)
    if authority is None:
        return
    report.details["depth_authority"] = authority.model_dump(mode="json")
    warning = authority_warning(authority)
    if warning:
        report.warnings.append(warning)


def validate_gain_change(controller: Controller[Any], changes: Mapping[str, Any]) -> GainVerdict:
    """Check a proposed (partial) change of the active controller's gains.

    Parameters
    ----------
    controller : acrov_core.controllers.base.Controller
        The active controller (``.name``, ``.gains``, ``.proposed_gains``, ``.context``, and
        its class' ``linearisation`` and ``depth_authority_terms``).
    changes : mapping of str to value
        Field name to new value; the other gains keep their active values.

    Returns
    -------
    GainVerdict
        ``ok`` False with ``errors`` if the change must not be applied; see the module
        docstring for the checks and the severity policy. A controller without a
        linearisation gets :func:`no_check_warning` on every accepted edit.
    """
    report = _Report()
    value_errors, gains = _value_errors(controller, changes)
    if gains is None:
        return GainVerdict(ok=False, errors=value_errors)
    linearisation = type(controller).linearisation(gains)
    if linearisation is None:
        report.warnings.append(no_check_warning(controller.name))
    else:
        _check(linearisation, controller, report)
    if not report.errors:
        _check_depth_authority(controller, gains, report)
    ok = not report.errors
    return GainVerdict(ok=ok, errors=report.errors, warnings=report.warnings,
                       gains=gains.model_dump(mode="json") if ok else None, details=report.details)
