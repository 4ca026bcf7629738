"""The L1 design rules: an L1-family controller's design model set from an identified plant.

An L1 controller (:mod:`acrov_core.controllers.l1`, eq. 5.22-5.30) carries a model of the vehicle,
``A = [[0, I], [0, -D/M]]`` and ``B_m = [0; M^-1]`` from its gains ``mz_kg``, ``dz_nspm``,
``mtheta_kgm2``, ``dtheta_nmsprad``, and a reference model ``A_m = A - B_m k_m``. Given the plant a
recording identified, the rules are:

1. **Design model from the plant** (certainty equivalence): ``M`` is the rigid-body mass (inertia)
   plus the added mass (inertia) of the axis; ``D`` is the linear damping plus the linear term that
   best fits (least squares) the quadratic damping over the speeds the recording flew,
   ``D_n E|v|^3 / E v^2`` (the L1 model has no quadratic term). A controller class whose defaults
   deliberately under-model the damping keeps that margin: its default ``D`` over App. E's (e.g.
   ``l1_ext_sat``'s depth model assumes a sixth of App. E's 12 N s/m, so that a better damped hull
   is the benign side of the uncertainty) multiplies the identified value.
2. **Feedback kept**: ``k_m`` (the u_m gains), the bandwidth ``omega k`` of ``C(s)`` and an extended
   law's augmentation gains stay the pilot's. Rescaling ``k_m`` so that ``A_m`` keeps its poles on
   the new ``M`` and ``D`` was tried and measured worse: on the ``pool`` plant's nominal dive its
   depth rate gain went to 22.7 N s/m and the simulated depth RMSE from 1.51 cm to 2.07 cm (l1) and
   from 0.18 to 0.63 cm (l1_ext_sat), against 1.53 and 0.35 cm with ``k_m`` kept. The filter
   is set by the control period and the sensor noise, not by the plant.

All of it is checked by the validator on the new design (the L1 condition, and the fixed-gain
loop's margins for the extended laws). The proposal is only a design:
:func:`acrov_core.assistant.retune.retune` validates it and flies it in simulation beside the
current gains; nothing is applied.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from acrov_core.controllers.l1 import L1Gains
from acrov_core.plant.vehicle import VehicleParams

__all__ = ["L1Proposal", "equivalent_damping", "l1_design"]

#: The index of heave and of pitch in the 6-DOF diagonals (surge, sway, heave, roll, pitch, yaw).
_HEAVE, _PITCH = 2, 4


class L1Proposal(NamedTuple):
    """The design rules' gains (a partial edit of the L1 gains) and how each was obtained."""

    changes: dict[str, float]
    """Gain name to its new value (only the ones the rules set) [SI, the gains' own units]."""
    notes: list[str]
    """One line per axis for the report."""


def equivalent_damping(linear: float, quadratic: float, speeds: np.ndarray) -> float:
    """The linear damping equivalent to ``linear v + quadratic v|v|`` over the recorded ``speeds``.

    Parameters
    ----------
    linear : float
        Linear damping [N s/m or N m s/rad].
    quadratic : float
        Quadratic damping [N s^2/m^2 or N m s^2/rad^2].
    speeds : ndarray
        The axis' recorded speeds [m/s or rad/s]; non-finite samples are ignored.

    Returns
    -------
    float
        ``linear + quadratic E|v|^3 / E v^2``, the least-squares linear fit of the quadratic term over
        those speeds; ``linear`` alone when the recording never moved on the axis.
    """
    v = speeds[np.isfinite(speeds)]
    power = float(np.sum(v * v))
    if quadratic == 0.0 or power <= 0.0:
        return float(linear)
    return float(linear + quadratic * float(np.sum(np.abs(v) ** 3)) / power)


def _default(gains_model: type[L1Gains], name: str) -> float:
    value = gains_model.model_fields[name].default
    return float(value)


def _axis(current: L1Gains, axis: str, mass: float, damping: float) -> tuple[dict[str, float], str]:
    """One axis' design model (rule 1), and its note."""
    m_name, d_name = ("mz_kg", "dz_nspm") if axis == "depth" else ("mtheta_kgm2", "dtheta_nmsprad")
    m0, d0 = float(getattr(current, m_name)), float(getattr(current, d_name))
    return {m_name: mass, d_name: damping}, f"{axis}: design model M {mass:.4g}, D {damping:.4g} (was {m0:.4g}, {d0:.4g})"


def l1_design(current: L1Gains, vehicle: VehicleParams, *, heave_speeds_mps: np.ndarray,
              pitch_rates_radps: np.ndarray) -> L1Proposal:
    """The design rules (module docstring) applied to ``current`` on the identified ``vehicle``.

    Parameters
    ----------
    current : L1Gains
        The gains flown (any L1-family gains model: its class' defaults give the damping margin).
    vehicle : VehicleParams
        The identified vehicle.
    heave_speeds_mps, pitch_rates_radps : ndarray
        The recording's heave speed [m/s] and pitch rate [rad/s], for the quadratic dampings' linear fit.

    Returns
    -------
    L1Proposal
        The changed gains and one note per axis (k_m, the filter and the augmentation are left as they are).
    """
    model = type(current)
    app_e = VehicleParams()
    masses, linear, quadratic = vehicle.total_mass_diag, vehicle.damping_diag, vehicle.quadratic_damping_diag
    margins = {"depth": _default(model, "dz_nspm") / app_e.damping_heave_nspm,
               "pitch": _default(model, "dtheta_nmsprad") / app_e.damping_pitch_nmsprad}
    changes: dict[str, float] = {}
    notes: list[str] = []
    for axis, index, speeds in (("depth", _HEAVE, heave_speeds_mps), ("pitch", _PITCH, pitch_rates_radps)):
        damping = margins[axis] * equivalent_damping(linear[index], quadratic[index], speeds)
        axis_changes, note = _axis(current, axis, float(masses[index]), damping)
        if abs(margins[axis] - 1.0) > 1e-9:
            note += f"; D is {margins[axis]:.3g} x the plant's, the controller's own design margin"
        changes.update(axis_changes)
        notes.append(note)
    notes.append(f"k_m, the filter bandwidths omega k ({current.omega * current.depth_k:.3g}, "
                 f"{current.omega * current.pitch_k:.3g} rad/s) and any augmentation gains kept")
    return L1Proposal(changes=changes, notes=notes)
