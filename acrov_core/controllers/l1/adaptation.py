"""The L1 adaptation laws: the gradient law with projection (eq. 5.14, 5.24) and H&C's piecewise-constant law.

Each law is kernels over the law's buffer (:mod:`.layout`) and a class that owns views of it.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import null_space

from ..kernel import kernel
from ..projection import DEFAULT_BOUND, DEFAULT_EPSILON, clip_to_ball, projected_step_into
from .layout import (BOUNDS, ELEMENTWISE, EPSILON, GAIN, GAMMA, HELD, M, N, P, PB, UNBIASED, UNBIASED_GAIN, W,
                     W_BOUND, Buffer)
from .linear_algebra import all_finite, clip_symmetric, product, put_matrix, zoh

__all__ = ["gradient_direction", "gradient_step", "gradient_eta", "piecewise_update", "GradientAdaptation",
           "PiecewiseConstantAdaptation"]


@kernel
def gradient_direction(buf: np.ndarray, lay: np.ndarray, x_tilde: np.ndarray, phi: np.ndarray,
                       y: np.ndarray) -> None:
    """y = -phi (x_tilde^T P Bm), the unprojected update direction, row-major (p, m) into ``y``."""
    n, m, p = lay[N], lay[M], lay[P]
    v = np.dot(x_tilde, buf[lay[PB]:lay[PB] + n * m].reshape((n, m)))
    for k in range(p):
        for j in range(m):
            y[k * m + j] = -(phi[k] * v[j])


@kernel
def gradient_step(buf: np.ndarray, lay: np.ndarray, x_tilde: np.ndarray, phi: np.ndarray, dt_s: float) -> None:
    """W += dt Gamma Proj(W, y) (:func:`~..projection.projected_step_into`): per element, or a ball per channel."""
    m, p = lay[M], lay[P]
    y = np.empty(p * m)
    gradient_direction(buf, lay, x_tilde, phi, y)
    w = buf[lay[W]:lay[W] + p * m]
    gamma = buf[lay[GAMMA]:lay[GAMMA] + p * m]
    bound = buf[lay[W_BOUND]:lay[W_BOUND] + p * m]
    epsilon = buf[lay[EPSILON]]
    if lay[ELEMENTWISE] != 0:
        projected_step_into(w, y, gamma, dt_s, bound, epsilon, True, w)
        return
    column, y_j, gamma_j, out = np.empty(p), np.empty(p), np.empty(p), np.empty(p)
    ball = np.empty(1)
    for j in range(m):  # one Euclidean ball per channel (the book's theta in R^n: one channel)
        for k in range(p):
            column[k], y_j[k], gamma_j[k] = w[k * m + j], y[k * m + j], gamma[k * m + j]
        ball[0] = bound[j]
        projected_step_into(column, y_j, gamma_j, dt_s, ball, epsilon, False, out)
        for k in range(p):
            w[k * m + j] = out[k]


@kernel
def gradient_eta(buf: np.ndarray, lay: np.ndarray, phi: np.ndarray, eta: np.ndarray) -> None:
    """eta_hat = W^T phi (m,) into ``eta``."""
    m, p = lay[M], lay[P]
    eta[:] = np.dot(buf[lay[W]:lay[W] + p * m].reshape((p, m)).T, phi)


@kernel
def piecewise_update(buf: np.ndarray, lay: np.ndarray, x_tilde: np.ndarray) -> None:
    """Both piecewise estimates from the predictor error x_tilde, bounded; kept unless not finite."""
    n = lay[N]
    held = np.empty(n)
    unbiased = np.empty(n)
    product(buf, lay[GAIN], lay[GAIN + 1], n, n, x_tilde, held)
    product(buf, lay[UNBIASED_GAIN], lay[UNBIASED_GAIN + 1], n, n, x_tilde, unbiased)
    if all_finite(held) and all_finite(unbiased):
        bounds = buf[lay[BOUNDS]:lay[BOUNDS] + n]
        clip_symmetric(held, bounds, buf[lay[HELD]:lay[HELD] + n])
        clip_symmetric(unbiased, bounds, buf[lay[UNBIASED]:lay[UNBIASED] + n])


class GradientAdaptation:
    """The gradient law of eq. 5.14 / 5.24 with projection, for any linear regressor.

    Estimates W (p x m): eta_hat = W^T phi, with phi the regressor (p,) and m matched
    channels. For the vehicle phi = [||X||_inf, 1], so row 0 is theta_hat and row 1
    sigma_hat; for the book phi = x and W = theta_hat. Update:

        W_dot = Gamma Proj(W, -phi (x_tilde^T P Bm))

    integrated with forward Euler steps kept inside the bounds by
    :func:`~acrov_core.controllers.projection.projected_step`.
    """

    def __init__(self, p: np.ndarray, bm: np.ndarray, n_regressors: int, gamma: np.ndarray | float,
                 bound: np.ndarray | float = DEFAULT_BOUND, epsilon: float = DEFAULT_EPSILON,
                 *, elementwise: bool = True, buffer: Buffer | None = None) -> None:
        self.pb = p @ bm                                   # (n, m)
        m = bm.shape[1]
        self.gamma = np.broadcast_to(np.asarray(gamma, dtype=float), (n_regressors, m)).copy()
        self.bound = np.broadcast_to(np.asarray(bound, dtype=float), (n_regressors, m)).copy()
        if not (np.all(self.bound > 0.0) and epsilon > 0.0):
            raise ValueError("projection bounds and tolerance must be positive")
        self.epsilon = epsilon
        self.elementwise = elementwise
        own = buffer is None
        self.buffer = Buffer(N=p.shape[0], M=m, P=n_regressors, ELEMENTWISE=int(elementwise)) if buffer is None \
            else buffer
        self.buffer.put(W, np.zeros((n_regressors, m)))
        self.buffer.put(PB, self.pb)
        self.buffer.put(GAMMA, self.gamma)
        # Row-major: the ball of channel j (elementwise False) has the radius bound[0, j], entry j.
        self.buffer.put(W_BOUND, self.bound)
        self.buffer.put(EPSILON, epsilon)
        if own:
            self.buffer.seal()

    @property
    def w(self) -> np.ndarray:
        """W (p, m): a view of the kernels' array."""
        return self.buffer.view(W)

    def reset(self, w0: np.ndarray | None = None) -> None:
        self.w[:] = 0.0 if w0 is None else clip_to_ball(np.asarray(w0, float), self.bound, elementwise=True)

    def direction(self, x_tilde: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """-phi (x_tilde^T P Bm): the unprojected update direction (p, m)."""
        y = np.empty(self.gamma.size)
        gradient_direction(self.buffer.buf, self.buffer.layout, np.asarray(x_tilde, dtype=np.float64),
                           np.asarray(phi, dtype=np.float64), y)
        return y.reshape(self.gamma.shape)

    def step(self, x_tilde: np.ndarray, phi: np.ndarray, dt_s: float) -> np.ndarray:
        gradient_step(self.buffer.buf, self.buffer.layout, np.asarray(x_tilde, dtype=np.float64),
                      np.asarray(phi, dtype=np.float64), dt_s)
        return self.w

    def eta(self, phi: np.ndarray) -> np.ndarray:
        """eta_hat = W^T phi (m,)."""
        out = np.empty(self.gamma.shape[1])
        gradient_eta(self.buffer.buf, self.buffer.layout, np.asarray(phi, dtype=np.float64), out)
        return out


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
                 unmatched_bound: float = 10.0, *, buffer: Buffer | None = None) -> None:
        m = bm.shape[1]
        self.bum = null_space(bm.T)
        self.bbar = np.hstack([bm, self.bum])
        ad, bd = zoh(am, self.bbar, dt_s)
        self.bd = bd
        self.bd_inv = np.linalg.inv(bd)
        self.gain = -self.bd_inv @ ad                           # (n, n), H&C's law
        self.bound = np.concatenate([np.broadcast_to(np.asarray(bound, dtype=float), (m,)),
                                     np.full(self.bum.shape[1], unmatched_bound)])
        self.m = m
        n = self.bbar.shape[1]
        own = buffer is None
        self.buffer = Buffer(N=n, M=m) if buffer is None else buffer
        self.buffer.put(HELD, np.zeros(n))          # H&C's estimate, held in the predictor
        self.buffer.put(UNBIASED, np.zeros(n))      # the unbiased one, for the control law
        self.buffer.put(BOUNDS, self.bound)
        put_matrix(self.buffer, GAIN, self.gain)
        put_matrix(self.buffer, UNBIASED_GAIN, -self.bd_inv)   # sigma_bar = -Bd^-1 x_tilde
        if own:
            self.buffer.seal()

    @property
    def held(self) -> np.ndarray:
        """H&C's estimate (n,): a view of the kernels' array."""
        return self.buffer.view(HELD)

    @property
    def unbiased(self) -> np.ndarray:
        """The unbiased one-period estimate (n,): a view of the kernels' array."""
        return self.buffer.view(UNBIASED)

    @property
    def estimate(self) -> np.ndarray:
        """H&C's estimate (n,), held in the predictor (a copy)."""
        return self.held.copy()

    @property
    def uncertainty(self) -> np.ndarray:
        """The unbiased one-period estimate sigma_bar (n,) (a copy)."""
        return self.unbiased.copy()

    @property
    def sigma(self) -> np.ndarray:
        """The matched uncertainty estimate sigma_bar_1 (m,) the control law cancels."""
        return self.unbiased[: self.m].copy()

    @property
    def unmatched(self) -> np.ndarray:
        """The unmatched estimate (n - m,)."""
        return self.unbiased[self.m:].copy()

    def reset(self, sigma0: np.ndarray | None = None) -> None:
        self.held[:] = 0.0
        unbiased = self.unbiased
        unbiased[:] = 0.0
        if sigma0 is not None:
            unbiased[: self.m] = np.clip(sigma0, -self.bound[: self.m], self.bound[: self.m])

    def error_for(self, uncertainty: np.ndarray) -> np.ndarray:
        """The predictor error x_tilde whose update gives ``uncertainty`` (for bumpless engage)."""
        result: np.ndarray = -self.bd @ uncertainty
        return result

    def update(self, x_tilde: np.ndarray | list[float]) -> np.ndarray:
        """Both estimates from the predictor error x_tilde (n,); returns :attr:`sigma`."""
        piecewise_update(self.buffer.buf, self.buffer.layout, np.asarray(x_tilde, dtype=np.float64))
        return self.sigma
