"""What the stability tools need, built from a controller's gains.

Two mappings from an L1-family controller's gains (any controller whose
:meth:`~acrov_core.controllers.base.Controller.linearisation` is an
:class:`~acrov_core.controllers.l1.L1Linearisation`) to the analyses of this package:

L1 design (eq. 5.22-5.27)
    :func:`l1_design_from_gains` builds the :class:`~acrov_core.analysis.l1_condition.L1Design`
    the controller runs: ``A_m = A - B_m k_m`` with ``A = [[0, I], [0, -D/M]]``,
    ``B_m = [0; M^-1]`` from the gains' ``mz_kg``, ``mtheta_kgm2``, ``dz_nspm``,
    ``dtheta_nmsprad`` and ``k_m = [[depth_km_p, 0, depth_km_d, 0], [0, pitch_km_p, 0,
    pitch_km_d]]``; ``omega``; ``k = diag(depth_k, pitch_k)`` with ``D(s) = I/s``, i.e.
    ``C(s) = omega k / (s + omega k)`` per axis (the controller's :class:`FilteredControlLaw`).
    The bounds of eq. 5.27 are not gains: :class:`L1Bounds` holds them. Its defaults are App.
    C's numbers in SI: the listing's input unit is 0.01 N (``B_m`` times 0.01), so its
    ``B = 25`` and ``d_gx = 25`` are 0.25 N and 0.25 N per unit of state; ``rho_0 = 0.1``,
    ``gamma_1 = 0.1``, ``||r||_inf = 1`` (m and rad). The condition is invariant to a
    consistent input scaling (``||G||`` scales as 1/s, the bound as s), so App. C's design
    gives the same verdict in either unit. Note the vehicle's real floatability (1.2 N) is
    far above B = 0.25 N: an honest B would make the condition harder still.

Fixed-gain loop of the extended L1 (ch. 6.4 idea, vehicle axis)
    The adaptive part is nonlinear (projection, ``||X||`` regressor); what is linear is the
    fixed-gain feedback ``u_m + u_p`` the plant sees when the adaptation is frozen, e.g.
    held at its projection bound during an impact (ch. 8.6.2). :func:`fixed_gain_loop`
    builds that loop at the control period, broken at the plant input, exactly like
    :func:`acrov_core.analysis.margins.pid_loop` (ZOH plant, one-period computational
    delay, derivative filter ``alpha z / (z - (1 - alpha))`` on the augmentation's rate
    term; ``u_m``'s rate term is unfiltered, as in ``L1Family.step``). Each controller class
    linearises its own augmentation (``augmentation_feedback``): ``l1_ext_pid``'s is linear,
    ``l1_ext_sat``'s inside its error band and away from saturation (where it equals
    ``l1_ext_pid``), and ``l1_ext_np``'s in sector form, ``g(e)/e <= max(a1, a2) /
    delta_min^(1 - alpha)`` (eq. 6.3 with delta at its floor), evaluated at that largest gain
    (a worst linear case, not a circle-criterion proof).
"""

from __future__ import annotations

from typing import Any

import control as ct
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat

from ..controllers.base import Axis, Controller
from ..controllers.l1 import AxisFeedback, L1Gains, L1Linearisation, VehicleDesign
from acrov_core.plant.vehicle import VehicleParams
from .l1_condition import L1Design
from .margins import axis_plant

__all__ = [
    "L1Bounds",
    "reference_model",
    "l1_design_from_gains",
    "current_l1_design",
    "AxisFeedback",
    "fixed_gain_feedback",
    "fixed_gain_loop",
]


class L1Bounds(BaseModel):
    """The assumptions of eq. 5.27 that are not gains (defaults: App. C in SI, see module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    rho_0: PositiveFloat = Field(0.1, description="Bound on ||x_0||_inf [m, rad, m/s, rad/s]")
    g_bound: PositiveFloat = Field(0.25, description="B >= ||g(t, 0)||_inf [N, N m] (App. C: 25 x 0.01 N)")
    d_gx: PositiveFloat = Field(0.25, description="Bound on ||dg/dx||_inf [N per unit state] (App. C: 25 x 0.01)")
    gamma_1: PositiveFloat = Field(0.1, description="gamma_1 in rho_bar_r = rho_r + gamma_1")
    r_linf: float = Field(1.0, ge=0.0, description="||r||_Linf [m, rad] (App. C: 1)")
    rho_r_margin: PositiveFloat = Field(3.0, description="rho_r - rho_in (App. C: 3)")


def reference_model(gains: L1Gains) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_m, B_m, C) of eq. 5.29-5.31 for L1 gains (the controller's own ``VehicleDesign``)."""
    design = VehicleDesign.from_gains(gains)
    return design.am, design.bm, design.c


def l1_design_from_gains(gains: L1Gains, *, bounds: L1Bounds | None = None, name: str = "current") -> L1Design:
    """The L1 design (eq. 5.22-5.25) that a controller with these gains runs.

    Parameters
    ----------
    gains : acrov_core.controllers.l1.L1Gains
        Gains of ``l1`` or any extended variant (extra fields are ignored).
    bounds : L1Bounds, optional
        Assumptions of eq. 5.27; App. C's in SI by default.
    name : str
        Label of the design.

    Returns
    -------
    L1Design

    Raises
    ------
    ValueError
        If ``A_m`` is not Hurwitz, or ``C A_m^-1 B_m`` is singular (L1Design's checks).
    """
    bounds = bounds or L1Bounds()
    am, bm, c = reference_model(gains)
    return L1Design(
        name=name, a_m=am.tolist(), b_m=bm.tolist(), c_out=c.tolist(), omega=float(gains.omega),
        k=[[float(gains.depth_k), 0.0], [0.0, float(gains.pitch_k)]],
        **bounds.model_dump(),
    )


def current_l1_design(gains: L1Gains | None = None, *, bounds: L1Bounds | None = None) -> L1Design:
    """The design of our ``l1`` controller (``acrov analyze l1-condition --design current``).

    Parameters
    ----------
    gains : L1Gains, optional
        Default: the controller's default gains.
    bounds : L1Bounds, optional
    """
    return l1_design_from_gains(gains if gains is not None else L1Gains(), bounds=bounds, name="current")


def fixed_gain_feedback(controller: type[Controller[Any]], gains: BaseModel, axis: Axis) -> AxisFeedback | None:
    """The linear feedback ``u_m + u_p`` of an L1-family controller on one axis.

    Parameters
    ----------
    controller : type of Controller
        The controller class (e.g. ``controller_class("l1_ext_pid")``).
    gains : pydantic.BaseModel
        Its gains.
    axis : {"depth", "pitch"}

    Returns
    -------
    AxisFeedback or None
        None for a controller whose linearisation is no L1 design.
    """
    linearisation = controller.linearisation(gains)
    if not isinstance(linearisation, L1Linearisation):
        return None
    return linearisation.feedback(axis)


def fixed_gain_loop(feedback: AxisFeedback, *, period_s: float = 0.1,
                    vehicle: VehicleParams | None = None) -> ct.TransferFunction:
    """Discrete loop transfer function of a fixed-gain feedback, broken at the plant input.

    ``L(z) = z^-1 [(K_p + K_i T z / (z - 1)) P_y(z) + (K_d alpha z / (z - (1 - alpha)) + K_d,raw) P_v(z)]``,
    ``alpha = T / (T_f + T)``, ``P_y`` and ``P_v`` the exact ZOH models of the axis plant's
    position and rate (as :func:`acrov_core.analysis.margins.pid_loop`).

    Parameters
    ----------
    feedback : AxisFeedback
    period_s : float
        Control period T [s].
    vehicle : acrov_core.plant.vehicle.VehicleParams, optional

    Returns
    -------
    control.TransferFunction
    """
    plant = axis_plant(feedback.axis, vehicle=vehicle)
    s = ct.tf("s")
    position = ct.c2d(plant, period_s, "zoh")
    rate = ct.c2d(ct.minreal(s * plant, verbose=False), period_s, "zoh")
    z = ct.tf([1.0, 0.0], [1.0], period_s)
    alpha = period_s / (feedback.derivative_filter_s + period_s)
    law = ((feedback.kp + feedback.ki * period_s * z / (z - 1)) * position
           + (feedback.kd_filtered * alpha * z / (z - (1 - alpha)) + feedback.kd_raw) * rate)
    return ct.minreal(law / z, verbose=False)
