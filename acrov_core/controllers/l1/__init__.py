"""L1 adaptive control (thesis ch. 5, eq. 5.20-5.31; App. C), and its reusable pieces.

The plant in the earth frame (eq. 5.28-5.30), state X = [z, theta, z_dot, theta_dot]:

    X_dot = Am X + Bm (omega u_a + theta ||X||_inf + sigma),   u = u_m + u_a,  u_m = -k_m X
    A = [[0, I], [0, -D/M]],  Bm = [[0], [M^-1]],  Am = A - Bm k_m                          (5.22, 5.30)

with the constant body-frame M and D (Remark 2), theta the damping uncertainties and sigma
the lumped gravity, buoyancy and disturbances. The L1 controller is

- the state predictor (eq. 5.23)  X_hat_dot = Am X_hat + Bm (omega u_a + theta_hat ||X|| + sigma_hat);
- the adaptation (eq. 5.24) of theta_hat and sigma_hat with the projection operator (App. D.3);
- the control law with the low-pass filter (eq. 5.25)
  u_a(s) = -k D(s) (eta_hat(s) - k_g r(s)),  D(s) = 1/s,  eta_hat = omega u_a + theta_hat ||X|| + sigma_hat,
  k_g = -(C Am^-1 Bm)^-1, i.e. C(s) = omega k / (s + omega k) per axis;
- the mapping of the earth-frame command to the body frame, tau = J^T (u_m + u_a) (ch. 5.5).

Discretisation at the 100 ms control period (see ``docs/l1-discretisation.md`` for the study
that chose it): the predictor and the filter are discretised exactly (zero-order hold,
matrix exponential), and the default adaptation is Hovakimyan & Cao's piecewise-constant
law (2010, sec. 3.3), whose estimate cancels the predictor's error over one period and is
stable at any sample rate; the thesis' gradient law (eq. 5.24) is available with
projection-bounded, semi-implicit sub-steps. The predictor's input is what the thrusters
really applied (reported by :meth:`~acrov_core.controllers.base.Controller.feedback`), so a
saturated period does not teach the estimates a wrong lesson.

The package, one concept a module:

:mod:`.linear_algebra`
    Zero-order hold, Lyapunov, the prefilter, and the per-period products (a kernel).
:mod:`.layout`
    The law's arrays in one buffer, which the kernels take with its layout.
:mod:`.predictor`, :mod:`.adaptation`, :mod:`.filtered_law`, :mod:`.law`
    The L1 blocks (:class:`StatePredictor`, :class:`GradientAdaptation`,
    :class:`PiecewiseConstantAdaptation`, :class:`FilteredControlLaw`) and their wiring
    (:class:`L1Law`): kernels and the classes that own their arrays. They take plain matrices,
    so :mod:`acrov_core.experiments.book_example` runs the book's single-input L1 on them.
:mod:`.design`
    The vehicle's gains, matrices, measured state and frame mapping.
:mod:`.linearisation`
    What the gain check reads.
:mod:`.family`
    The vehicle's L1 loop (:class:`L1Family`, one kernel a period) and the thesis' :class:`L1Controller`.
"""

from __future__ import annotations

from .adaptation import GradientAdaptation, PiecewiseConstantAdaptation
from .design import (L1Gains, NonNeg, Positive, VehicleDesign, body_to_earth, earth_to_body, measured_state,
                     reference_is_usable, sample_is_usable)
from .family import L1G, L1Controller, L1Family
from .filtered_law import FilteredControlLaw
from .law import AdaptationLaw, L1Law
from .linear_algebra import MatrixProduct, feedforward_gain, lyapunov_p, zoh
from .linearisation import AxisFeedback, L1Linearisation, LinearAugmentation, gradient_depth_fraction
from .predictor import StatePredictor

__all__ = [
    "zoh",
    "lyapunov_p",
    "feedforward_gain",
    "MatrixProduct",
    "StatePredictor",
    "GradientAdaptation",
    "PiecewiseConstantAdaptation",
    "FilteredControlLaw",
    "AdaptationLaw",
    "L1Law",
    "VehicleDesign",
    "L1Gains",
    "Positive",
    "NonNeg",
    "AxisFeedback",
    "LinearAugmentation",
    "L1Linearisation",
    "gradient_depth_fraction",
    "L1G",
    "L1Family",
    "L1Controller",
    "measured_state",
    "sample_is_usable",
    "reference_is_usable",
    "earth_to_body",
    "body_to_earth",
]
