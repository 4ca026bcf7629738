"""What the gain check reads of an L1 controller: its design and its fixed-gain loop."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..base import Axis, Linearisation
from .design import L1Gains, VehicleDesign
from .linear_algebra import lyapunov_p

__all__ = ["AxisFeedback", "LinearAugmentation", "L1Linearisation", "gradient_depth_fraction"]


class AxisFeedback(BaseModel):
    """Linear fixed-gain feedback on one axis: ``u = -(kp e + ki int e) - kd_filtered e_dot - kd_raw e_dot``."""

    model_config = ConfigDict(frozen=True)

    axis: Axis
    kp: float = Field(description="Position gain, u_m + augmentation [N/m or N m/rad]")
    ki: float = Field(description="Integral gain of the augmentation [N/(m s) or N m/(rad s)]")
    kd_filtered: float = Field(description="Augmentation rate gain, through the derivative filter")
    kd_raw: float = Field(description="u_m rate gain, unfiltered")
    derivative_filter_s: float = Field(description="Augmentation derivative filter time constant [s]")
    augmentation: str = Field(description="How the augmentation was linearised")


class LinearAugmentation(NamedTuple):
    """An augmentation u_p linearised on one axis (:meth:`L1Family.augmentation_feedback`)."""

    kp: float
    """Position gain [N/m or N m/rad]."""
    ki: float
    """Integral gain [N/(m s) or N m/(rad s)]."""
    kd: float
    """Rate gain through the derivative filter [N s/m or N m s/rad]."""
    derivative_filter_s: float
    """Time constant of that filter [s]."""
    how: str
    """How it was linearised, for the pilot."""


@dataclass(frozen=True)
class L1Linearisation(Linearisation):
    """An L1 design (eq. 5.22-5.25) and its fixed-gain loop ``u_m + u_p`` with the adaptation frozen.

    Parameters
    ----------
    gains : L1Gains
        The gains that set the design: ``A_m``, ``B_m``, ``C`` (:meth:`VehicleDesign.from_gains`),
        ``omega`` and the filter gains ``k`` (any subclass of :class:`L1Gains`).
    depth, pitch : AxisFeedback
        The fixed-gain feedback per axis.
    augmented : bool
        The controller adds an augmentation u_p outside the filter, so its fixed-gain loops
        are checked (plain L1's are ``u_m`` alone and are not).
    """

    gains: L1Gains
    depth: AxisFeedback
    pitch: AxisFeedback
    augmented: bool

    def feedback(self, axis: Axis) -> AxisFeedback:
        """The fixed-gain feedback on ``axis``."""
        return self.depth if axis == "depth" else self.pitch


def gradient_depth_fraction(gains: L1Gains, horizon_s: float) -> float:
    """Share of its bound the gradient law's depth sigma_hat reaches within ``horizon_s`` [s].

    Quasi-static (an adaptation slower than A_m): x_tilde = -A_m^-1 B_m (sigma_hat - sigma), so
    eq. 5.24 gives sigma_hat_dot = -Gamma_z b (sigma_hat - sigma) with
    b = -[(A_m^-1 B_m)^T P B_m]_zz = 1 / (2 km_p^2): time constant 2 km_p^2 / Gamma_z. theta_hat
    (regressor ||X||) is left out.
    """
    design = VehicleDesign.from_gains(gains)
    try:
        b = -float((np.linalg.solve(design.am, design.bm).T @ lyapunov_p(design.am) @ design.bm)[0, 0])
    except np.linalg.LinAlgError:
        return 0.0
    return -math.expm1(-max(b, 0.0) * float(gains.depth_gamma) * horizon_s)

