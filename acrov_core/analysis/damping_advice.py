"""A gain change that damps an oscillating PID axis, accepted by the validator, with the margins before and after.

When an axis limit-cycles (the oscillation detector), its loop has too little phase or gain
margin for the vehicle as it flies. The change proposed is the smallest, in the order below,
that the stability validator (:func:`~acrov_core.analysis.validation.validate_gain_change`)
accepts *without* a margin warning (every margin at or above the soft floors) and that raises
the axis' phase margin: the proportional and integral gains scaled down together (the
crossover moves down, where the plant's lag is smaller), then the same with more derivative
(phase lead). Only controllers whose class linearises to PID loops have a change proposed;
for the others :func:`damping_suggestion` returns None and the advice is the switch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from acrov_core.controllers.base import Controller
from acrov_core.controllers.pid import PIDLinearisation

from .margins import Axis
from .validation import validate_gain_change

__all__ = ["DampingSuggestion", "damping_suggestion", "SCALES", "DERIVATIVE_FACTORS", "DERIVATIVE_LEADS_S"]

#: The factors tried on the axis' kp and ki, mildest first.
SCALES = (0.8, 0.65, 0.5, 0.35, 0.25)
#: The factors tried on its kd with each (1: unchanged)...
DERIVATIVE_FACTORS = (1.0, 1.5, 2.0)
#: ...then kd as a lead of this many seconds times the new kp (kd = kp T_d; App. E's depth PID has T_d near 3 s).
DERIVATIVE_LEADS_S = (1.0, 2.0, 3.0)


@dataclass(frozen=True)
class DampingSuggestion:
    """The change, and the axis' margins before and after (as the validator's details give them).

    Attributes
    ----------
    axis : {"depth", "pitch"}
    changes : dict
        Gain name to its new value: a partial edit for ``PATCH /api/controller/gains``.
    margins_before, margins_after : dict
        ``gain_margin_db``, ``phase_margin_deg`` (None: infinite), ``closed_loop_stable``, ...
    warnings : list of str
        The validator's warnings on the change (none about this axis' margins).
    """

    axis: Axis
    changes: dict[str, float]
    margins_before: dict[str, Any]
    margins_after: dict[str, Any]
    warnings: list[str] = field(default_factory=list)


def _phase(margins: dict[str, Any]) -> float:
    value = margins.get("phase_margin_deg")
    if not margins.get("closed_loop_stable", False):
        return -1e9
    return 1e9 if value is None else float(value)


def _candidates(kp: float, ki: float, kd: float, names: tuple[str, str, str]) -> list[dict[str, float]]:
    """Mildest first: each scale of kp and ki, with kd as it is, then more of it (a factor, or a lead in seconds)."""
    kp_name, ki_name, kd_name = names
    out: list[dict[str, float]] = []
    for scale in SCALES:
        new_kp = kp * scale
        options = [kd * f for f in DERIVATIVE_FACTORS] + [new_kp * lead for lead in DERIVATIVE_LEADS_S]
        seen: set[float] = set()
        for new_kd in options:
            new_kd = round(new_kd, 6)
            if new_kd in seen or new_kd < kd * 0.999:
                continue
            seen.add(new_kd)
            change = {kp_name: round(new_kp, 6), ki_name: round(ki * scale, 6)}
            if new_kd != round(kd, 6):
                change[kd_name] = new_kd
            out.append(change)
    return out


def damping_suggestion(controller: Controller[Any], axis: Axis) -> DampingSuggestion | None:
    """The mildest change of ``axis``' PID gains that the validator accepts with its margins above the floors.

    Parameters
    ----------
    controller : Controller
        The active controller, with its gains and context (vehicle, period).
    axis : {"depth", "pitch"}
        The oscillating axis.

    Returns
    -------
    DampingSuggestion or None
        None when the controller is no PID (no linearisation to PID loops) or no candidate passes.
    """
    lin = type(controller).linearisation(controller.gains)
    if not isinstance(lin, PIDLinearisation):
        return None
    before = validate_gain_change(controller, {}).details.get(f"{axis}_margins")
    if before is None:
        return None
    loop = lin.loop(axis)
    for change in _candidates(loop.kp, loop.ki, loop.kd, loop.names):
        verdict = validate_gain_change(controller, change)
        after = verdict.details.get(f"{axis}_margins")
        if not verdict.ok or after is None:
            continue
        if any(w.startswith(f"{axis} ") and "margin" in w for w in verdict.warnings):
            continue
        if _phase(after) <= _phase(before):
            continue
        return DampingSuggestion(axis, change, before, after, list(verdict.warnings))
    return None
