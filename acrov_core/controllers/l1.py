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

The building blocks (:class:`StatePredictor`, :class:`GradientAdaptation`,
:class:`PiecewiseConstantAdaptation`, :class:`FilteredControlLaw`, :class:`L1Law`) take plain
matrices, so :mod:`acrov_core.experiments.book_example` runs the book's single-input L1 on them.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal, NamedTuple, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.linalg import expm, null_space, solve_continuous_lyapunov

from acrov_core.plant.heave_pitch_reach import heave_pitch_reach
from acrov_core.plant.kinematics import reduced_J_inv
from ..signals import Reference, SensorSample, Wrench
from .base import Axis, AuthorityTerm, Controller, DepthLaw, Estimate, Linearisation
from .projection import DEFAULT_BOUND, DEFAULT_EPSILON, clip_to_ball, projected_step

__all__ = [
    "zoh",
    "lyapunov_p",
    "feedforward_gain",
    "StatePredictor",
    "GradientAdaptation",
    "PiecewiseConstantAdaptation",
    "FilteredControlLaw",
    "L1Law",
    "VehicleDesign",
    "L1Gains",
    "AxisFeedback",
    "LinearAugmentation",
    "L1Linearisation",
    "gradient_depth_fraction",
    "L1Family",
    "L1Controller",
    "measured_state",
    "sample_is_usable",
    "reference_is_usable",
    "earth_to_body",
    "body_to_earth",
    "body_to_earth_floats",
]

AdaptationLaw = Literal["piecewise", "gradient"]


# --------------------------------------------------------------------------------------
# Linear-algebra helpers
# --------------------------------------------------------------------------------------
def zoh(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: x+ = Ad x + Bd v for x_dot = a x + b v, v held.

    Returns (Ad, Bd) with Ad = e^{a dt} and Bd = int_0^dt e^{a s} ds b (one matrix exponential
    of the augmented matrix, valid for singular ``a``). Remembered per (a, b, dt): a campaign
    builds the same design for every run, and scipy's ``expm`` wakes its BLAS threads, which
    then spin on the other core for some 0.1 s (docs/simulator.md, "Cheaper controller steps").
    """
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    ad, bd = _zoh_of(a.tobytes(), a.shape, b.tobytes(), b.shape, float(dt_s))
    return ad.copy(), bd.copy()


@functools.lru_cache(maxsize=64)
def _zoh_of(a_bytes: bytes, a_shape: tuple[int, ...], b_bytes: bytes, b_shape: tuple[int, ...],
            dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.frombuffer(a_bytes).reshape(a_shape)
    b = np.frombuffer(b_bytes).reshape(b_shape)
    n, m = a.shape[0], b.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * dt_s)
    return e[:n, :n], e[:n, n:]


def lyapunov_p(am: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
    """P = P^T > 0 solving Am^T P + P Am = -Q (eq. 5.24's P; Q = I unless given)."""
    q = np.eye(am.shape[0]) if q is None else q
    p = solve_continuous_lyapunov(am.T, -q)
    result: np.ndarray = 0.5 * (p + p.T)
    return result


def feedforward_gain(am: np.ndarray, bm: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The prefilter k_g = -(C Am^-1 Bm)^-1 (eq. 5.25): unit DC gain from r to y."""
    return -np.linalg.inv(c @ np.linalg.solve(am, bm))


class MatrixProduct:
    """y = A x for a constant matrix A, on lists of floats (the per-period products of the L1 law).

    The vehicle's matrices (eq. 5.29-5.31, their exponentials and inverses) act on decoupled
    axes: every row has at most two nonzero entries, and is summed here as ``a x_i + b x_j``.
    numpy's product (OpenBLAS: one rounded product per vector lane, then a tree of additions)
    gives the same numbers for such rows whatever its order, and costs some 1.3 us a call on a
    4 x 4 matrix against 0.1 us per row here (docs/simulator.md, "Cheaper controller steps").
    A matrix with a denser row (the book example's) goes through numpy unchanged.

    Parameters
    ----------
    a : numpy.ndarray
        The matrix (n, m).
    """

    __slots__ = ("matrix", "_rows")

    def __init__(self, a: np.ndarray) -> None:
        self.matrix = np.array(a, dtype=float)
        rows: list[tuple[int, float, int, float]] | None = []
        # Beyond four columns a vector lane would hold two products of a row (fused adds).
        for row in self.matrix.tolist() if self.matrix.shape[1] <= 4 else []:
            nonzero = [(j, v) for j, v in enumerate(row) if v != 0.0] + [(0, 0.0), (0, 0.0)]
            if rows is None or len(nonzero) > 4:
                rows = None
                break
            (i, a_i), (j, a_j) = nonzero[:2]
            rows.append((i, a_i, j, a_j))
        self._rows = rows if self.matrix.shape[1] <= 4 else None

    @property
    def sparse(self) -> bool:
        """Every row has at most two nonzero entries (the products run on floats)."""
        return self._rows is not None

    def __call__(self, x: list[float]) -> list[float]:
        """A x for x given as a list of m floats; a list of n floats."""
        if self._rows is None:
            result: list[float] = (self.matrix @ np.array(x, dtype=float)).tolist()
            return result
        return [a_i * x[i] + a_j * x[j] for i, a_i, j, a_j in self._rows]


def _floats(v: np.ndarray | list[float]) -> list[float]:
    """A vector as a list of floats."""
    return v.tolist() if isinstance(v, np.ndarray) else [float(e) for e in v]


def _all_finite(values: list[float]) -> bool:
    """Every entry finite (a list of floats: cheaper than numpy's isfinite on a 2-4 vector)."""
    return all(map(math.isfinite, values))


def _clip_symmetric(values: list[float], bounds: list[float]) -> list[float]:
    """``np.clip(values, -bounds, bounds)`` on floats, the same numbers for finite values.

    The per-period estimates are 2-4 entries long, where numpy's per-call overhead is
    most of the cost (docs/simulator.md, "Cheaper controller steps").
    """
    # min(max(v, -b), b) as conditionals: the same result (NaN passes through, -0.0 kept).
    return [-b if v < -b else (b if v > b else v) for v, b in zip(values, bounds)]


# --------------------------------------------------------------------------------------
# The three L1 blocks
# --------------------------------------------------------------------------------------
class StatePredictor:
    """X_hat_dot = Am X_hat + Bm v with v held over each step (eq. 5.13, 5.23).

    ``exact`` uses the zero-order-hold matrices; otherwise forward Euler (for the study).
    """

    def __init__(self, am: np.ndarray, bm: np.ndarray, dt_s: float, *, exact: bool = True) -> None:
        self.am, self.bm, self.dt_s = am, bm, dt_s
        if exact:
            self.ad, self.bd = zoh(am, bm, dt_s)
        else:
            self.ad, self.bd = np.eye(am.shape[0]) + dt_s * am, dt_s * bm
        self._ad, self._bd = MatrixProduct(self.ad), MatrixProduct(self.bd)
        self.state = [0.0] * am.shape[0]
        """X_hat as floats (what the per-period arithmetic reads)."""

    @property
    def x_hat(self) -> np.ndarray:
        """The predicted state X_hat (n,)."""
        return np.array(self.state)

    def reset(self, x0: np.ndarray | list[float]) -> None:
        self.state = _floats(x0)

    def propagate(self, v: np.ndarray | list[float]) -> np.ndarray:
        """Advance one step with the input v = omega u_a + eta_hat (matched channels)."""
        self.propagate_floats(_floats(v))
        return self.x_hat

    def propagate_floats(self, v: list[float]) -> None:
        """:meth:`propagate` on floats: X_hat+ = Ad X_hat + Bd v (kept unless it is not finite)."""
        new = [p + q for p, q in zip(self._ad(self.state), self._bd(v))]
        if _all_finite(new):
            self.state = new


class GradientAdaptation:
    """The gradient law of eq. 5.14 / 5.24 with projection, for any linear regressor.

    Estimates W (p x m): eta_hat = W^T phi, with phi the regressor (p,) and m matched
    channels. For the vehicle phi = [||X||_inf, 1], so row 0 is theta_hat and row 1
    sigma_hat; for the book phi = x and W = theta_hat. Update:

        W_dot = Gamma Proj(W, -phi (x_tilde^T P Bm))

    integrated with forward Euler steps kept inside the bounds by :func:`projected_step`.
    """

    def __init__(self, p: np.ndarray, bm: np.ndarray, n_regressors: int, gamma: np.ndarray | float,
                 bound: np.ndarray | float = DEFAULT_BOUND, epsilon: float = DEFAULT_EPSILON,
                 *, elementwise: bool = True) -> None:
        self.pb = p @ bm                                   # (n, m)
        m = bm.shape[1]
        self.gamma = np.broadcast_to(np.asarray(gamma, dtype=float), (n_regressors, m)).copy()
        self.bound = np.broadcast_to(np.asarray(bound, dtype=float), (n_regressors, m)).copy()
        self.epsilon = epsilon
        self.elementwise = elementwise
        self.w = np.zeros((n_regressors, m))

    def reset(self, w0: np.ndarray | None = None) -> None:
        self.w = np.zeros_like(self.w) if w0 is None else clip_to_ball(np.asarray(w0, float), self.bound,
                                                                       elementwise=True)

    def direction(self, x_tilde: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """-phi (x_tilde^T P Bm): the unprojected update direction (p, m)."""
        return -np.outer(phi, x_tilde @ self.pb)

    def step(self, x_tilde: np.ndarray, phi: np.ndarray, dt_s: float) -> np.ndarray:
        y = self.direction(x_tilde, phi)
        if self.elementwise:
            self.w = projected_step(self.w, y, self.gamma, dt_s, self.bound, self.epsilon, elementwise=True)
        elif self.w.shape[1] == 1:  # one Euclidean ball (the book's theta in R^n)
            self.w[:, 0] = projected_step(self.w[:, 0], y[:, 0], self.gamma[:, 0], dt_s, float(self.bound[0, 0]),
                                          self.epsilon, elementwise=False)
        else:  # one Euclidean ball per channel
            cols = [projected_step(self.w[:, j], y[:, j], self.gamma[:, j], dt_s, float(self.bound[0, j]),
                                   self.epsilon, elementwise=False) for j in range(self.w.shape[1])]
            self.w = np.stack(cols, axis=1)
        return self.w

    def eta(self, phi: np.ndarray) -> np.ndarray:
        """eta_hat = W^T phi (m,)."""
        result: np.ndarray = self.w.T @ phi
        return result


class PiecewiseConstantAdaptation:
    """Hovakimyan & Cao's piecewise-constant adaptation law (2010, sec. 3.3).

    With B_bar = [Bm, Bum] (Bum spans the complement of Bm: here the kinematic rows
    z_dot = w, theta_dot = q), the estimate held over the next period is the one that
    cancels the predictor error propagated from this sample:

        [sigma_hat_1; sigma_hat_2]_k = -(Phi(T) B_bar)^-1 e^{Am T} x_tilde_k,
        Phi(T) = int_0^T e^{Am s} ds,

    so the predictor becomes the one-period prediction from the last measurement with the
    known input only (x_hat_k = e^{Am T} x_{k-1} + Phi(T) B_bar v_{k-1}) and x_tilde is driven
    back in one period at any sample rate. That estimate, held in the predictor, is biased as
    an estimate of the uncertainty itself: in steady state it equals
    (Phi B_bar)^-1 e^{Am T} (Phi B_bar) sigma, about (1 - T (D + k_d) / (2 M)) sigma on the matched
    channel, 20 % low for the AC-ROV's depth at T = 0.1 s (measured: the vehicle settled 9 cm
    shallow). So the control law uses the unbiased one-period estimate

        sigma_bar_k = -(Phi(T) B_bar)^-1 x_tilde_k,

    the exact zero-order-hold disturbance that explains what the last period did, while the
    predictor keeps the H&C estimate. sigma_bar_1 (matched, m) is clipped to the projection
    bound. The unmatched part (here the disagreement between the measured depth and the
    *estimated* depth rate) only keeps the predictor consistent; the control law does not
    compensate it (that would feed the estimator's noise to the thrusters). Without it the
    predictor's position error is unobservable from the matched channels and the matched
    estimate absorbs it with the wrong sign (the vehicle then never dives): both failures
    are recorded in ``docs/l1-discretisation.md``.
    """

    def __init__(self, am: np.ndarray, bm: np.ndarray, dt_s: float, bound: np.ndarray | float = DEFAULT_BOUND,
                 unmatched_bound: float = 10.0) -> None:
        m = bm.shape[1]
        self.bum = null_space(bm.T)
        self.bbar = np.hstack([bm, self.bum])
        ad, bd = zoh(am, self.bbar, dt_s)
        self.bd = bd
        self.bd_inv = np.linalg.inv(bd)
        self.gain = -self.bd_inv @ ad                           # (n, n), H&C's law
        self._gain = MatrixProduct(self.gain)
        self._unbiased = MatrixProduct(-self.bd_inv)            # sigma_bar = -Bd^-1 x_tilde
        self.bound = np.concatenate([np.broadcast_to(np.asarray(bound, dtype=float), (m,)),
                                     np.full(self.bum.shape[1], unmatched_bound)])
        self._bounds = self.bound.tolist()
        self.m = m
        n = self.bbar.shape[1]
        self.held = [0.0] * n          # H&C's estimate, held in the predictor (floats)
        self.unbiased = [0.0] * n      # the unbiased one, for the control law (floats)

    @property
    def estimate(self) -> np.ndarray:
        """H&C's estimate (n,), held in the predictor."""
        return np.array(self.held)

    @property
    def uncertainty(self) -> np.ndarray:
        """The unbiased one-period estimate sigma_bar (n,)."""
        return np.array(self.unbiased)

    @property
    def sigma(self) -> np.ndarray:
        """The matched uncertainty estimate sigma_bar_1 (m,) the control law cancels."""
        return np.array(self.unbiased[: self.m])

    @property
    def unmatched(self) -> np.ndarray:
        """The unmatched estimate (n - m,)."""
        return np.array(self.unbiased[self.m:])

    def reset(self, sigma0: np.ndarray | None = None) -> None:
        n = len(self.held)
        self.held = [0.0] * n
        self.unbiased = [0.0] * n
        if sigma0 is not None:
            self.unbiased[: self.m] = np.clip(sigma0, -self.bound[: self.m], self.bound[: self.m]).tolist()

    def error_for(self, uncertainty: np.ndarray) -> np.ndarray:
        """The predictor error x_tilde whose update gives ``uncertainty`` (for bumpless engage)."""
        result: np.ndarray = -self.bd @ uncertainty
        return result

    def update(self, x_tilde: np.ndarray | list[float]) -> np.ndarray:
        """Both estimates from the predictor error x_tilde (n,); returns :attr:`sigma`."""
        self.update_floats(_floats(x_tilde))
        return self.sigma

    def update_floats(self, x_tilde: list[float]) -> list[float]:
        """:meth:`update` on floats; returns sigma_bar_1 as a list."""
        est = self._gain(x_tilde)
        unc = self._unbiased(x_tilde)
        if _all_finite(est) and _all_finite(unc):
            self.held = _clip_symmetric(est, self._bounds)
            self.unbiased = _clip_symmetric(unc, self._bounds)
        return self.unbiased[: self.m]


class FilteredControlLaw:
    """u_a(s) = -k D(s) (eta_hat(s) - k_g r(s)) with D(s) = 1/s (eq. 5.25, App. C eq. C.3).

    Per channel u_a_dot = -k (omega u_a + eta_hat - k_g r): a first-order filter of bandwidth
    omega k, C(s) = omega k / (s + omega k). Discretised exactly for inputs held over a step;
    :meth:`update` returns the state at the end of the step (the command for this period).
    """

    def __init__(self, k: np.ndarray | float, omega: np.ndarray | float, dt_s: float, m: int) -> None:
        self.k = np.broadcast_to(np.asarray(k, dtype=float), (m,)).copy()
        self.omega = np.broadcast_to(np.asarray(omega, dtype=float), (m,)).copy()
        self.decay = np.exp(-self.k * self.omega * dt_s)
        # The update on floats, term by term as numpy would (same numbers, no per-call overhead).
        self._terms = list(zip(self.decay.tolist(), (1.0 - self.decay).tolist(), self.omega.tolist()))
        self.state = [0.0] * m
        """u_a as floats."""

    @property
    def u(self) -> np.ndarray:
        """The filter's output u_a (m,)."""
        return np.array(self.state)

    def reset(self, u0: np.ndarray | None = None) -> None:
        self.state = [0.0] * len(self.state) if u0 is None else _floats(u0)

    def target(self, eta_hat: np.ndarray, kg_r: np.ndarray) -> np.ndarray:
        """The filter's equilibrium (k_g r - eta_hat) / omega."""
        result: np.ndarray = (kg_r - eta_hat) / self.omega
        return result

    def update(self, eta_hat: np.ndarray | list[float], kg_r: np.ndarray | list[float]) -> np.ndarray:
        """u+ = decay u + (1 - decay) (k_g r - eta_hat) / omega per channel (exact ZOH, decay = e^{-k omega T})."""
        return np.array(self.update_floats(_floats(eta_hat), _floats(kg_r)))

    def update_floats(self, eta_hat: list[float], kg_r: list[float]) -> list[float]:
        """:meth:`update` on floats (the numbers numpy gives, term by term)."""
        new = [decay * u + rest * (target - eta) / omega
               for (decay, rest, omega), u, target, eta in zip(self._terms, self.state, kg_r, eta_hat)]
        if _all_finite(new):
            self.state = new
        return self.state


@dataclass
class L1Law:
    """Predictor + adaptation + filter wired together (the dashed box of Fig. 5.6 / 6.2).

    The caller passes the gradient law's regressor phi with each sample (the piecewise law
    ignores it). Call order per sample: :meth:`observe` (error, adaptation), :meth:`command` (u_a), then
    :meth:`propagate` with the input actually applied (in the matched channels, minus u_m).
    """

    am: np.ndarray
    bm: np.ndarray
    c: np.ndarray
    dt_s: float
    k: np.ndarray
    omega: np.ndarray
    law: AdaptationLaw = "piecewise"
    gamma: np.ndarray | float = 0.0
    bound: np.ndarray | float = DEFAULT_BOUND
    epsilon: float = DEFAULT_EPSILON
    n_regressors: int = 2
    substeps: int = 1
    exact_predictor: bool = True
    elementwise: bool = True
    q: np.ndarray | None = None

    def __post_init__(self) -> None:
        m = self.bm.shape[1]
        self.p = lyapunov_p(self.am, self.q)
        self.kg = feedforward_gain(self.am, self.bm, self.c)
        self.filter = FilteredControlLaw(self.k, self.omega, self.dt_s, m)
        self.piecewise: PiecewiseConstantAdaptation | None
        self.gradient: GradientAdaptation | None
        if self.law == "piecewise":
            self.piecewise = PiecewiseConstantAdaptation(self.am, self.bm, self.dt_s,
                                                         np.max(np.broadcast_to(self.bound, (self.n_regressors, m)),
                                                                axis=0))
            self.predictor = StatePredictor(self.am, self.piecewise.bbar, self.dt_s, exact=self.exact_predictor)
            self.gradient = None
            self._unmatched_zeros = [0.0] * self.piecewise.bum.shape[1]
        else:
            self.predictor = StatePredictor(self.am, self.bm, self.dt_s / self.substeps, exact=self.exact_predictor)
            self.piecewise = None
            self.gradient = GradientAdaptation(self.p, self.bm, self.n_regressors, self.gamma, self.bound,
                                               self.epsilon, elementwise=self.elementwise)
        self._kg = MatrixProduct(self.kg)
        self.eta = [0.0] * m
        """eta_hat as floats."""
        self._x_prev: np.ndarray | None = None
        self._phi = np.zeros(self.n_regressors)

    @property
    def eta_hat(self) -> np.ndarray:
        """The uncertainty estimate the filter cancels, eta_hat (m,)."""
        return np.array(self.eta)

    @eta_hat.setter
    def eta_hat(self, value: np.ndarray) -> None:
        self.eta = _floats(value)

    # --- state ---------------------------------------------------------------------------
    def reset(self, x0: np.ndarray | list[float]) -> None:
        self.predictor.reset(x0)
        self.filter.reset()
        if self.piecewise is not None:
            self.piecewise.reset()
        if self.gradient is not None:
            self.gradient.reset()
        self.eta = [0.0] * self.bm.shape[1]
        self._x_prev = np.array(x0, dtype=float)

    @property
    def theta_hat(self) -> np.ndarray:
        """Rows of W but the last (the gradient law's theta_hat); zeros for the piecewise law."""
        if self.gradient is None:
            return np.zeros((self.n_regressors - 1, self.bm.shape[1]))
        return self.gradient.w[:-1]

    @property
    def sigma_hat(self) -> np.ndarray:
        """sigma_hat (m,): the gradient law's last row, or the piecewise law's lumped estimate."""
        if self.piecewise is not None:
            return self.piecewise.sigma
        result: np.ndarray = self.gradient_law().w[-1]
        return result

    def gradient_law(self) -> GradientAdaptation:
        """The gradient law; only with ``law="gradient"`` (exactly one of the two laws is built)."""
        if self.gradient is None:
            raise RuntimeError("this L1 law adapts piecewise-constantly: it has no gradient law")
        return self.gradient

    # --- one sample ----------------------------------------------------------------------
    def observe(self, x: np.ndarray | list[float], phi: np.ndarray) -> np.ndarray:
        """Measured state x and regressor phi at this sample: adapt, return eta_hat."""
        self.observe_floats(x, phi)
        return self.eta_hat

    def observe_floats(self, x: np.ndarray | list[float], phi: np.ndarray) -> None:
        """:meth:`observe` without building the returned array."""
        if self.piecewise is not None:
            measured = x if isinstance(x, list) else _floats(x)
            self.eta = self.piecewise.update_floats([h - m for h, m in zip(self.predictor.state, measured)])
        else:
            # Gradient: the sub-steps of the last period ran in propagate(); one more
            # semi-implicit step at the sample itself (estimate first, then predictor).
            gradient = self.gradient_law()
            gradient.step(self.predictor.x_hat - x, phi, self.dt_s / self.substeps)
            self.eta_hat = gradient.eta(phi)
            self._x_prev = np.array(x, dtype=float)     # the sub-steps interpolate from it
        self._phi = phi

    def command(self, r: np.ndarray) -> np.ndarray:
        """u_a for this period from eta_hat and the reference r (m,)."""
        return np.array(self.command_floats(_floats(r)))

    def command_floats(self, r: list[float]) -> list[float]:
        """:meth:`command` on floats."""
        return self.filter.update_floats(self.eta, self._kg(r))

    def propagate(self, u_known: np.ndarray | list[float], x_next: np.ndarray | list[float] | None = None,
                  phi_next: np.ndarray | None = None) -> None:
        """Advance the predictor over the period with the known matched input ``u_known``.

        ``u_known`` is omega u_a (+ the augmentation) as actually applied. With the gradient
        law and ``substeps > 1`` the estimates are updated at each sub-step against the
        measured state interpolated between this sample and ``x_next`` (semi-implicit:
        estimate first, then predictor); the first of those sub-steps happened in
        :meth:`observe`.
        """
        n = self.substeps
        if self.piecewise is not None:
            # [u_known, 0] + estimate: the unmatched channels have no known input.
            known = _floats(u_known) + self._unmatched_zeros
            self.predictor.propagate_floats([u + e for u, e in zip(known, self.piecewise.held)])
            return
        u_known = np.asarray(u_known, dtype=float)
        if n == 1 or x_next is None or self._x_prev is None:
            self.predictor.propagate(u_known + self.eta_hat)
            return
        phi_next = self._phi if phi_next is None else phi_next
        x0, x_next = self._x_prev, np.asarray(x_next, dtype=float)
        gradient = self.gradient_law()
        for i in range(n):
            if i > 0:
                a = i / n
                x_i = (1.0 - a) * x0 + a * x_next
                phi_i = (1.0 - a) * self._phi + a * phi_next
                gradient.step(self.predictor.x_hat - x_i, phi_i, self.dt_s / n)
                self.eta_hat = gradient.eta(phi_i)
            self.predictor.propagate(u_known + self.eta_hat)


# --------------------------------------------------------------------------------------
# The vehicle's L1 controller
# --------------------------------------------------------------------------------------
Positive = Annotated[float, Field(gt=0, le=1e9, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, le=1e9, allow_inf_nan=False)]


class L1Gains(BaseModel):
    """L1 design parameters (SI; the mapping to Table 8.2 / App. C is in docs/thesis-comparison.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    depth_km_p: NonNeg = Field(4.5, description="u_m depth position gain k_m [N/m] (App. C: 150 x 0.01 = 1.5)")
    depth_km_d: NonNeg = Field(0.0, description="u_m depth rate gain [N s/m] (App. C: 20 x 0.01 = 0.2)")
    pitch_km_p: NonNeg = Field(0.3, description="u_m pitch position gain [N m/rad] (App. C: 10 x 0.01 = 0.1)")
    pitch_km_d: NonNeg = Field(0.0, description="u_m pitch rate gain [N m s/rad] (App. C: 15 x 0.01 = 0.15)")
    depth_k: Positive = Field(2.0, description="Filter gain k_z; C(s) bandwidth omega k [rad/s] (Table 8.2: 0.141)")
    pitch_k: Positive = Field(4.0, description="Filter gain k_theta [rad/s] (Table 8.2: 0.15)")
    omega: Positive = Field(1.0, description="Known input gain omega (SI forces: 1; App. C: 100/156.6)")
    adaptation: AdaptationLaw = Field("piecewise", description="'piecewise' (H&C sec. 3.3) or 'gradient' (eq. 5.24)")
    depth_gamma: NonNeg = Field(1e3, description="Gradient law: Gamma_z (Q = I) (Table 8.2: 7e5 in scaled units)")
    pitch_gamma: NonNeg = Field(1e2, description="Gradient law: Gamma_theta (Q = I) (Table 8.2: 7e4)")
    substeps: int = Field(20, ge=1, le=1000, description="Gradient law: adaptation sub-steps per period")
    depth_bound_n: Positive = Field(2.0, description="Projection bound on depth theta_hat, sigma_hat [N] "
                                                     "(ch. 8.6.2: 200 in App. C's scaling = 2 N)")
    pitch_bound_nm: Positive = Field(0.3, description="Projection bound on pitch theta_hat, sigma_hat [N m]")
    epsilon: Positive = Field(DEFAULT_EPSILON, le=10, description="Projection tolerance eps (eq. D.5)")
    mz_kg: Positive = Field(3.0, description="Mz in Am, Bm [kg] (Remark 2: constant body-frame value)")
    dz_nspm: NonNeg = Field(12.0, description="Dz in A [N s/m] (App. E)")
    mtheta_kgm2: Positive = Field(0.0117, description="Mtheta in Am, Bm [kg m^2] (App. E: Iy)")
    dtheta_nmsprad: NonNeg = Field(0.17, description="Dtheta in A [N m s/rad] (App. E)")
    depth_priority: bool = Field(True, description="Shape the wrench so the vertical pair never clips, heave "
                                                   "first (ours; the thesis' allocation clips each thruster)")


def measured_state(sample: SensorSample) -> np.ndarray:
    """X = [z, theta, z_dot, theta_dot] from a sensor packet (depth of the top of the hull)."""
    return np.array([sample.depth_m, sample.pitch_rad, sample.depth_rate_mps, sample.pitch_rate_radps])


def sample_is_usable(sample: SensorSample) -> bool:
    """A valid packet with finite values (else the controller holds its output)."""
    isfinite = math.isfinite   # checked every period: a chain of calls, not a generator
    return (sample.valid and isfinite(sample.depth_m) and isfinite(sample.pitch_rad) and isfinite(sample.roll_rad)
            and isfinite(sample.depth_rate_mps) and isfinite(sample.pitch_rate_radps))


def reference_is_usable(r: Reference) -> bool:
    """Every value of the reference finite."""
    isfinite = math.isfinite
    return (isfinite(r.depth_m) and isfinite(r.pitch_rad) and isfinite(r.depth_rate_mps)
            and isfinite(r.pitch_rate_radps) and isfinite(r.depth_acc_mps2) and isfinite(r.pitch_acc_radps2))


@dataclass(frozen=True)
class VehicleDesign:
    """The continuous-time matrices of eq. 5.29-5.31 for given gains."""

    a: np.ndarray
    bm: np.ndarray
    km: np.ndarray
    am: np.ndarray
    c: np.ndarray

    @classmethod
    def from_gains(cls, g: L1Gains) -> "VehicleDesign":
        m = np.array([g.mz_kg, g.mtheta_kgm2])
        d = np.array([g.dz_nspm, g.dtheta_nmsprad])
        a = np.zeros((4, 4))
        a[0, 2] = a[1, 3] = 1.0
        a[2, 2], a[3, 3] = -d / m
        bm = np.zeros((4, 2))
        bm[2, 0], bm[3, 1] = 1.0 / m
        km = np.array([[g.depth_km_p, 0.0, g.depth_km_d, 0.0], [0.0, g.pitch_km_p, 0.0, g.pitch_km_d]])
        c = np.zeros((2, 4))
        c[0, 0] = c[1, 1] = 1.0
        return cls(a=a, bm=bm, km=km, am=a - bm @ km, c=c)


def earth_to_body(u_earth: np.ndarray | Sequence[float], roll: float, pitch: float) -> tuple[float, float]:
    """tau = J^T u for the reduced depth-pitch rows: (cos(phi)cos(theta) u_z, cos(phi) u_theta)."""
    j_z, j_theta = reduced_J_inv(roll, pitch)
    return j_z * float(u_earth[0]), j_theta * float(u_earth[1])


def body_to_earth(tau: Wrench, roll: float, pitch: float) -> np.ndarray:
    """Inverse of :func:`earth_to_body` (the applied wrench back in the earth frame)."""
    return np.array(body_to_earth_floats(tau, roll, pitch))


def body_to_earth_floats(tau: Wrench, roll: float, pitch: float) -> tuple[float, float]:
    """:func:`body_to_earth` as two floats (u_z [N], u_theta [N m])."""
    j_z, j_theta = reduced_J_inv(roll, pitch)
    return tau.tau_z_n / max(j_z, 1e-3), tau.tau_theta_nm / max(j_theta, 1e-3)


# --------------------------------------------------------------------------------------
# What the gain check reads: the L1 design and its fixed-gain loop
# --------------------------------------------------------------------------------------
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


L1G = TypeVar("L1G", bound=L1Gains)

#: What the piecewise law gets for the regressor it ignores.
_NO_REGRESSOR = np.array([0.0, 1.0])
_NO_REGRESSOR.flags.writeable = False


class L1Family(Controller[L1G]):
    """The L1 adaptive depth-pitch loop (ch. 5.5) for any gains model derived from :class:`L1Gains`.

    :class:`L1Controller` runs it with :class:`L1Gains`; the extended variants
    (:mod:`.l1_extended`) add an augmentation u_p outside the filter by overriding
    :meth:`augmentation` (and describe it to the gain check through
    :meth:`augmentation_feedback` and :meth:`augmentation_authority`).
    """

    estimates: ClassVar[tuple[Estimate, ...]] = (Estimate("l1_sigma_hat_depth_n", "sigma_hat z", "N"),
                                                 Estimate("l1_sigma_hat_pitch_nm", "sigma_hat theta", "N m"))

    # --- what the tools read -------------------------------------------------------------
    @classmethod
    def augmentation_feedback(cls, gains: L1G, axis: Axis) -> LinearAugmentation | None:
        """The augmentation linearised on one axis for the fixed-gain loop; None (plain L1): no u_p."""
        return None

    @classmethod
    def fixed_gain_feedback(cls, gains: L1G, axis: Axis) -> AxisFeedback:
        """``u_m + u_p`` on one axis with the adaptation frozen (u_m's rate term unfiltered, as in :meth:`step`)."""
        depth = axis == "depth"
        km_p = float(gains.depth_km_p if depth else gains.pitch_km_p)
        km_d = float(gains.depth_km_d if depth else gains.pitch_km_d)
        aug = cls.augmentation_feedback(gains, axis) or LinearAugmentation(0.0, 0.0, 0.0, 0.0, "none (u_m only)")
        return AxisFeedback(axis=axis, kp=km_p + aug.kp, ki=aug.ki, kd_filtered=aug.kd, kd_raw=km_d,
                            derivative_filter_s=aug.derivative_filter_s, augmentation=aug.how)

    @classmethod
    def linearisation(cls, gains: L1G) -> L1Linearisation:
        """The design these gains set and its fixed-gain loops (checked when there is an augmentation)."""
        return L1Linearisation(gains=gains, depth=cls.fixed_gain_feedback(gains, "depth"),
                               pitch=cls.fixed_gain_feedback(gains, "pitch"),
                               augmented=cls.augmentation_feedback(gains, "depth") is not None)

    @classmethod
    def augmentation_authority(cls, gains: L1G, error_m: float, horizon_s: float) -> tuple[AuthorityTerm, ...]:
        """The augmentation's thrust for a constant depth error ``error_m`` [m]; plain L1: none."""
        return ()

    @classmethod
    def depth_authority_terms(cls, gains: L1G, *, error_m: float, horizon_s: float,
                              floats_up: bool) -> DepthLaw:
        """``depth_km_p e`` (u_m with k_g r) + u_p + the adaptation at its bound, ``depth_bound_n / omega``.

        ``u = u_m + u_a + u_p`` with ``omega u_a = k_g r - sigma_hat`` at the filter's equilibrium and
        ``k_g = km_p`` on depth, so a constant error e gets ``km_p e - sigma_hat / omega + u_p``. The
        adaptation estimates the uncertainty (the floatability first), not the error: what it can
        supply is its projection bound, which the piecewise law reaches within one period (it
        explains the last period exactly); the gradient law's share within the horizon is
        :func:`gradient_depth_fraction`.
        """
        terms = [AuthorityTerm("u_m", gains.depth_km_p * error_m, ("depth_km_p",)),
                 *cls.augmentation_authority(gains, error_m, horizon_s)]
        reach = gains.depth_bound_n / gains.omega
        if gains.adaptation == "gradient":
            fraction = gradient_depth_fraction(gains, horizon_s)
            terms.append(AuthorityTerm(f"sigma_hat (gradient, {100 * fraction:.3g} % of its bound in {horizon_s:g} s)",
                                       reach * fraction, ("depth_bound_n", "depth_gamma")))
        else:
            terms.append(AuthorityTerm("sigma_hat at its bound", reach, ("depth_bound_n",)))
        return DepthLaw(tuple(terms))

    # --- construction ------------------------------------------------------------------
    def _build(self) -> None:
        g = self.gains
        self.design = VehicleDesign.from_gains(g)
        bound = np.array([[g.depth_bound_n, g.pitch_bound_nm]] * 2)
        self.law = L1Law(
            am=self.design.am, bm=self.design.bm, c=self.design.c, dt_s=self.context.period_s,
            k=np.array([g.depth_k, g.pitch_k]), omega=np.array([g.omega, g.omega]), law=g.adaptation,
            gamma=np.array([[g.depth_gamma, g.pitch_gamma]] * 2), bound=bound, epsilon=g.epsilon,
            n_regressors=2, substeps=g.substeps if g.adaptation == "gradient" else 1,
        )
        self._km = MatrixProduct(-self.design.km)          # u_m = -k_m X
        thrusters = self.context.thrusters
        self.pair = thrusters.vertical_pair()
        #: A general geometry's heave-pitch polygon (None: the AC-ROV, whose pair's diamond it is).
        self.reach = None if thrusters.units is None else heave_pitch_reach(thrusters.units)

    def reset(self) -> None:
        self._build()
        self.output = Wrench(0.0, 0.0)
        # This period's terms as floats (the per-period arithmetic); the arrays are properties.
        self._u_m = [0.0, 0.0]
        self._u_a = [0.0, 0.0]
        self._u_p = [0.0, 0.0]
        self._x: list[float] | None = None        # the last usable X
        self._attitude = (0.0, 0.0)
        # The wrench applied over the last period; its known input (:meth:`_known_input`) is
        # computed when the predictor propagates, once, with that period's attitude and u_m.
        self._pending: Wrench | None = None
        self._shaped = (False, False)
        self.reset_augmentation()

    # --- augmentation hooks (plain L1: none) -------------------------------------------
    def reset_augmentation(self) -> None:
        """Forget the augmentation's state."""

    def augmentation(self, sample: SensorSample, reference: Reference, u_l1: list[float]) -> list[float]:
        """u_p in the earth frame [N, N m] as two floats; ``u_l1`` is u_m + u_a (floats). Plain L1: zero."""
        return [0.0, 0.0]

    def engage_augmentation(self, sample: SensorSample, reference: Reference) -> np.ndarray:
        """Prepare the augmentation for a bumpless start; returns its first output."""
        return np.zeros(2)

    def augmentation_state(self) -> dict[str, float]:
        return {}

    @property
    def u_m(self) -> np.ndarray:
        """This period's u_m = -k_m X, earth frame (2,) [N, N m]."""
        return np.array(self._u_m)

    @property
    def u_a(self) -> np.ndarray:
        """This period's adaptive term u_a, the filter's output (2,) [N, N m]."""
        return np.array(self._u_a)

    @property
    def u_p(self) -> np.ndarray:
        """This period's augmentation u_p (2,) [N, N m] (zero for plain L1)."""
        return np.array(self._u_p)

    @property
    def known_input(self) -> np.ndarray | None:
        """The matched known input the predictor takes over the period now running (None before one)."""
        return None if self._pending is None else np.array(self._known_input(self._pending))

    # --- the loop ------------------------------------------------------------------------
    @staticmethod
    def _phi(x: np.ndarray | list[float]) -> np.ndarray:
        """The gradient law's regressor [||X||_inf, 1] (eq. 5.24)."""
        return np.array([max(map(abs, _floats(x))), 1.0])

    def _regressor(self, x: list[float]) -> np.ndarray:
        """:meth:`_phi` for the gradient law; the piecewise law ignores it (not computed)."""
        return self._phi(x) if self.law.gradient is not None else _NO_REGRESSOR

    def _catch_up(self, x: list[float]) -> None:
        """Propagate the predictor over the period that just ended (input known since feedback)."""
        if self._x is None:
            self.law.reset(x)
            return
        if self._pending is not None:
            self.law.propagate(self._known_input(self._pending), x_next=x, phi_next=self._regressor(x))
        self._pending = None

    def step(self, sample: SensorSample, reference: Reference) -> Wrench:
        if not (sample_is_usable(sample) and reference_is_usable(reference)):
            # Hold the output; the predictor keeps running open loop on the held input.
            if self._x is not None and self._pending is not None:
                self.law.propagate(self._known_input(self._pending))
            return self.output
        # X as floats (measured_state's order): the law's per-period arithmetic runs on floats.
        x = [sample.depth_m, sample.pitch_rad, sample.depth_rate_mps, sample.pitch_rate_radps]
        self._catch_up(x)
        self._x = x
        self._last_reference = reference
        self._attitude = (sample.roll_rad, sample.pitch_rad)
        self.law.observe_floats(x, self._regressor(x))
        self._u_a = u_a = self.law.command_floats([reference.depth_m, reference.pitch_rad])
        self._u_m = u_m = self._km(x)
        u_l1 = [u_m[0] + u_a[0], u_m[1] + u_a[1]]
        self._u_p = u_p = self.augmentation(sample, reference, u_l1)
        tau_z, tau_t = earth_to_body((u_l1[0] + u_p[0], u_l1[1] + u_p[1]), sample.roll_rad, sample.pitch_rad)
        if not (math.isfinite(tau_z) and math.isfinite(tau_t)):
            return self.output
        if self.gains.depth_priority:
            tau_z, tau_t = self._depth_first(tau_z, tau_t)
        self.output = Wrench(tau_z, tau_t)
        self._pending = self.output
        return self.output

    def _depth_first(self, tau_z: float, tau_t: float) -> tuple[float, float]:
        """Fit the wrench inside the vertical pair's reach, heave first (as SaturationPriority.depth).

        Depth precision is the assistant's job (a dam scan at constant depth); when the pair
        cannot give both, the pitch moment yields. Records which axis was shaped.
        """
        fit = (self.pair if self.reach is None else self.reach).fit_depth_first(tau_z, tau_t, self.pitch_reserve_nm)
        self._shaped = (fit.heave_limited, fit.pitch_limited)
        return fit.tau_z_n, fit.tau_theta_nm

    @property
    def pitch_reserve_nm(self) -> float:
        """Pitch moment [N m] the depth-first shaping keeps for the pitch (0: heave first, no reserve)."""
        return 0.0

    @property
    def axis_limited(self) -> tuple[bool, bool]:
        """(depth, pitch): the last command was shaped here or clipped by the allocation."""
        return (self._shaped[0] or self._saturated[0], self._shaped[1] or self._saturated[1])

    def _known_input(self, applied: Wrench) -> list[float]:
        """The matched known input of the predictor: omega (u - u_m) with u in the earth frame.

        With the attitude and u_m of the period ``applied`` was computed in (they change at the
        next usable sample, after the predictor has propagated).
        """
        u_z, u_theta = body_to_earth_floats(applied, *self._attitude)
        u_m = self._u_m
        omega = self.gains.omega
        return [omega * (u_z - u_m[0]), omega * (u_theta - u_m[1])]

    def feedback(self, applied: Wrench, saturated: tuple[bool, bool]) -> None:
        super().feedback(applied, saturated)
        if self._x is not None:
            self._pending = applied

    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None:
        """Bumpless take-over: X_hat = X, and the filter and sigma_hat at the equilibrium that
        reproduces ``current_output`` (so the next output equals it)."""
        self.reset()
        ref = reference or Reference.hold(sample.depth_m, sample.pitch_rad)
        self.output = current_output
        if not (sample_is_usable(sample) and reference_is_usable(ref)):
            return
        x = measured_state(sample)
        self.law.reset(x)
        self._x = x.tolist()
        self._attitude = (sample.roll_rad, sample.pitch_rad)
        u_p0 = self.engage_augmentation(sample, ref)
        u_earth = body_to_earth(current_output, sample.roll_rad, sample.pitch_rad)
        u_m = -self.design.km @ x
        u_a = u_earth - u_m - u_p0
        omega = self.law.filter.omega
        kg_r = self.law.kg @ np.array([ref.depth_m, ref.pitch_rad])
        sigma = kg_r - omega * u_a          # filter equilibrium: omega u_a = k_g r - eta_hat
        self.law.filter.reset(u_a)
        if self.law.piecewise is not None:
            # The piecewise law recomputes sigma from x_tilde: shift the predictor so that its
            # error at the next sample yields this sigma (x_tilde = gain^+ sigma).
            self.law.piecewise.reset(sigma)
            self.law.predictor.reset(x + self.law.piecewise.error_for(self.law.piecewise.uncertainty))
        else:
            gradient = self.law.gradient_law()
            w0 = np.zeros_like(gradient.w)
            w0[-1] = sigma
            gradient.reset(w0)
            self.law.eta_hat = gradient.eta(self._phi(x))
        self._pending = None

    def _on_gains_changed(self, old: L1G, new: L1G) -> None:
        # The matrices depend on the gains: rebuild, then re-engage on the last state so the
        # output stays continuous.
        if self._x is None:
            self._gains = new
            self._build()
            return
        output, x, att = self.output, self._x, self._attitude
        self._gains = new
        sample = SensorSample(t_s=0.0, depth_m=float(x[0]), roll_rad=att[0], pitch_rad=float(x[1]), yaw_rad=0.0,
                              depth_rate_mps=float(x[2]), roll_rate_radps=0.0, pitch_rate_radps=float(x[3]),
                              yaw_rate_radps=0.0)
        self.engage(sample, output, self._last_reference)

    _last_reference: Reference | None = None

    def internal_state(self) -> dict[str, float]:
        # Read every period by the recorder: the law's own floats, no arrays built.
        law = self.law
        th = law.theta_hat[0].tolist() if law.gradient is not None else [0.0, 0.0]
        sg = law.piecewise.unbiased if law.piecewise is not None else law.sigma_hat.tolist()
        eta, u_a, u_m, x_hat = law.eta, self._u_a, self._u_m, law.predictor.state
        out = {
            "l1_theta_hat_depth_n": th[0],
            "l1_theta_hat_pitch_nm": th[1],
            "l1_sigma_hat_depth_n": sg[0],
            "l1_sigma_hat_pitch_nm": sg[1],
            "l1_eta_hat_depth_n": eta[0],
            "l1_eta_hat_pitch_nm": eta[1],
            "l1_u_a_depth_n": u_a[0],
            "l1_u_a_pitch_nm": u_a[1],
            "l1_u_m_depth_n": u_m[0],
            "l1_u_m_pitch_nm": u_m[1],
            "l1_predicted_depth_m": x_hat[0],
            "l1_predicted_pitch_rad": x_hat[1],
        }
        out.update(self.augmentation_state())
        return out


class L1Controller(L1Family[L1Gains]):
    """The thesis' L1 adaptive depth-pitch controller (ch. 5.5), zero initial estimates (Table 8.2)."""

    name = "l1"
    Gains = L1Gains
    description = "L1 adaptive (eq. 5.20-5.31): predictor, projection, low-pass D(s) = 1/s"
    colour = "tab:blue"
