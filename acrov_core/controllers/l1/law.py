"""The L1 law: predictor, adaptation and filter wired together (the dashed box of Fig. 5.6 / 6.2).

Its kernels (:func:`observe`, :func:`command`, :func:`propagate`, :func:`reset_law`) run the
blocks' kernels on the one buffer the law lays its blocks out in (:mod:`.layout`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..kernel import Kernels, compiled, entry, interpreted, kernel
from ..projection import DEFAULT_BOUND, DEFAULT_EPSILON
from .adaptation import GradientAdaptation, PiecewiseConstantAdaptation, gradient_eta, gradient_step, piecewise_update
from .filtered_law import FilteredControlLaw, filter_update
from .layout import DT, ETA, HAS_PREV, HELD, KG, M, N, P, PHI, SUBSTEPS, U_A, UNBIASED, W, X_HAT, X_PREV, Buffer
from .linear_algebra import feedforward_gain, lyapunov_p, product, put_matrix
from .predictor import StatePredictor, predict

__all__ = ["AdaptationLaw", "observe", "command", "propagate", "reset_law", "law_observe", "law_command",
           "law_propagate", "L1Law"]

AdaptationLaw = Literal["piecewise", "gradient"]


@kernel
def observe(buf: np.ndarray, lay: np.ndarray, x: np.ndarray, phi: np.ndarray) -> None:
    """Measured state x and regressor phi at this sample: adapt, leaving eta_hat at ``ETA``.

    Gradient: the sub-steps of the last period ran in :func:`propagate`; one more semi-implicit
    step at the sample itself (estimate first, then predictor).
    """
    n, m, p = lay[N], lay[M], lay[P]
    x_tilde = np.empty(n)
    for k in range(n):
        x_tilde[k] = buf[lay[X_HAT] + k] - x[k]
    eta = buf[lay[ETA]:lay[ETA] + m]
    if lay[HELD] >= 0:
        piecewise_update(buf, lay, x_tilde)
        eta[:] = buf[lay[UNBIASED]:lay[UNBIASED] + m]
    else:
        gradient_step(buf, lay, x_tilde, phi, buf[lay[DT]] / lay[SUBSTEPS])
        gradient_eta(buf, lay, phi, eta)
        buf[lay[X_PREV]:lay[X_PREV] + n] = x       # the sub-steps interpolate from it
        buf[lay[HAS_PREV]] = 1.0
    buf[lay[PHI]:lay[PHI] + p] = phi


@kernel
def command(buf: np.ndarray, lay: np.ndarray, r: np.ndarray) -> None:
    """u_a for this period from eta_hat and the reference r (m,), left at ``U_A``."""
    m = lay[M]
    kg_r = np.empty(m)
    product(buf, lay[KG], lay[KG + 1], m, m, r, kg_r)
    filter_update(buf, lay, buf[lay[ETA]:lay[ETA] + m], kg_r)


@kernel
def propagate(buf: np.ndarray, lay: np.ndarray, u_known: np.ndarray, x_next: np.ndarray, has_next: bool,
              phi_next: np.ndarray) -> None:
    """Advance the predictor over the period with the known matched input ``u_known``.

    ``u_known`` is omega u_a (+ the augmentation) as actually applied. With the gradient law
    and ``SUBSTEPS > 1`` the estimates are updated at each sub-step against the measured state
    interpolated between the last sample and ``x_next`` (semi-implicit: estimate first, then
    predictor); the first of those sub-steps happened in :func:`observe`.
    """
    n, m, p = lay[N], lay[M], lay[P]
    v = np.empty(n)
    if lay[HELD] >= 0:
        # [u_known, 0] + estimate: the unmatched channels have no known input.
        for k in range(n):
            v[k] = (u_known[k] if k < m else 0.0) + buf[lay[HELD] + k]
        predict(buf, lay, v)
        return
    eta = buf[lay[ETA]:lay[ETA] + m]
    steps = lay[SUBSTEPS]
    if steps == 1 or not has_next or buf[lay[HAS_PREV]] == 0.0:
        for k in range(m):
            v[k] = u_known[k] + eta[k]
        predict(buf, lay, v[:m])
        return
    x0 = buf[lay[X_PREV]:lay[X_PREV] + n]
    phi0 = buf[lay[PHI]:lay[PHI] + p]
    x_i, x_tilde, phi_i = np.empty(n), np.empty(n), np.empty(p)
    for i in range(steps):
        if i > 0:
            a = i / steps
            for k in range(n):
                x_i[k] = (1.0 - a) * x0[k] + a * x_next[k]
                x_tilde[k] = buf[lay[X_HAT] + k] - x_i[k]
            for k in range(p):
                phi_i[k] = (1.0 - a) * phi0[k] + a * phi_next[k]
            gradient_step(buf, lay, x_tilde, phi_i, buf[lay[DT]] / steps)
            gradient_eta(buf, lay, phi_i, eta)
        for k in range(m):
            v[k] = u_known[k] + eta[k]
        predict(buf, lay, v[:m])


@kernel
def reset_law(buf: np.ndarray, lay: np.ndarray, x0: np.ndarray) -> None:
    """X_hat = x0, the filter and the estimates at zero."""
    n, m = lay[N], lay[M]
    buf[lay[X_HAT]:lay[X_HAT] + n] = x0
    buf[lay[U_A]:lay[U_A] + m] = 0.0
    buf[lay[ETA]:lay[ETA] + m] = 0.0
    if lay[HELD] >= 0:
        buf[lay[HELD]:lay[HELD] + n] = 0.0
        buf[lay[UNBIASED]:lay[UNBIASED] + n] = 0.0
    else:
        buf[lay[W]:lay[W] + lay[P] * m] = 0.0
    buf[lay[X_PREV]:lay[X_PREV] + n] = x0
    buf[lay[HAS_PREV]] = 1.0


_ARRAYS = "void(float64[::1], int64[::1], float64[::1], float64[::1])"


@entry(_ARRAYS)
def law_observe(buf: np.ndarray, lay: np.ndarray, x: np.ndarray, phi: np.ndarray) -> None:
    """:func:`observe` for Python callers."""
    observe(buf, lay, x, phi)


@entry("void(float64[::1], int64[::1], float64[::1])")
def law_command(buf: np.ndarray, lay: np.ndarray, r: np.ndarray) -> None:
    """:func:`command` for Python callers."""
    command(buf, lay, r)


@entry("void(float64[::1], int64[::1], float64[::1], float64[::1], boolean, float64[::1])")
def law_propagate(buf: np.ndarray, lay: np.ndarray, u_known: np.ndarray, x_next: np.ndarray, has_next: bool,
                  phi_next: np.ndarray) -> None:
    """:func:`propagate` for Python callers."""
    propagate(buf, lay, u_known, x_next, has_next, phi_next)


@dataclass
class L1Law:
    """Predictor + adaptation + filter wired together (the dashed box of Fig. 5.6 / 6.2).

    The caller passes the gradient law's regressor phi with each sample (the piecewise law
    ignores it). Call order per sample: :meth:`observe` (error, adaptation), :meth:`command` (u_a), then
    :meth:`propagate` with the input actually applied (in the matched channels, minus u_m).
    All of its blocks lie in one :attr:`buffer`; a caller may register arrays of its own in it
    (the vehicle's family does) before the first call seals it.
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
        n, m = self.am.shape[0], self.bm.shape[1]
        self.p = lyapunov_p(self.am, self.q)
        self.kg = feedforward_gain(self.am, self.bm, self.c)
        piecewise = self.law == "piecewise"
        self.buffer = Buffer(N=n, M=m, NB=n if piecewise else m, P=self.n_regressors,
                             SUBSTEPS=1 if piecewise else self.substeps, ELEMENTWISE=int(self.elementwise))
        self.filter = FilteredControlLaw(self.k, self.omega, self.dt_s, m, buffer=self.buffer)
        self.piecewise: PiecewiseConstantAdaptation | None
        self.gradient: GradientAdaptation | None
        if piecewise:
            self.piecewise = PiecewiseConstantAdaptation(self.am, self.bm, self.dt_s,
                                                         np.max(np.broadcast_to(self.bound, (self.n_regressors, m)),
                                                                axis=0), buffer=self.buffer)
            self.predictor = StatePredictor(self.am, self.piecewise.bbar, self.dt_s, exact=self.exact_predictor,
                                            buffer=self.buffer)
            self.gradient = None
        else:
            self.predictor = StatePredictor(self.am, self.bm, self.dt_s / self.substeps, exact=self.exact_predictor,
                                            buffer=self.buffer)
            self.piecewise = None
            self.gradient = GradientAdaptation(self.p, self.bm, self.n_regressors, self.gamma, self.bound,
                                               self.epsilon, elementwise=self.elementwise, buffer=self.buffer)
        put_matrix(self.buffer, KG, self.kg)
        self.buffer.put(ETA, np.zeros(m))
        self.buffer.put(X_PREV, np.zeros(n))
        self.buffer.put(PHI, np.zeros(self.n_regressors))
        self.buffer.put(DT, self.dt_s)
        self.buffer.put(HAS_PREV, 0.0)
        self._k: Kernels = interpreted()

    def use_compiled_kernels(self, on: bool = True) -> None:
        """Run :meth:`observe`, :meth:`command` and :meth:`propagate` compiled (``on``) or interpreted: the same floats.

        Raises
        ------
        ModuleNotFoundError
            If ``on`` and numba is not installed.
        """
        self._k = compiled() if on else interpreted()

    @property
    def eta(self) -> np.ndarray:
        """eta_hat (m,): a view of the kernels' array."""
        return self.buffer.view(ETA)

    @property
    def eta_hat(self) -> np.ndarray:
        """The uncertainty estimate the filter cancels, eta_hat (m,), a copy."""
        return self.eta.copy()

    @eta_hat.setter
    def eta_hat(self, value: np.ndarray) -> None:
        self.eta[:] = value

    # --- state ---------------------------------------------------------------------------
    def reset(self, x0: np.ndarray | list[float]) -> None:
        self.buffer.seal()
        reset_law(self.buffer.buf, self.buffer.layout, np.asarray(x0, dtype=np.float64))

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
        self.buffer.seal()
        self._k.law_observe(self.buffer.buf, self.buffer.layout, np.asarray(x, dtype=np.float64),
                    np.asarray(phi, dtype=np.float64))
        return self.eta_hat

    def command(self, r: np.ndarray) -> np.ndarray:
        """u_a for this period from eta_hat and the reference r (m,)."""
        self.buffer.seal()
        self._k.law_command(self.buffer.buf, self.buffer.layout, np.asarray(r, dtype=np.float64))
        return self.filter.u

    def propagate(self, u_known: np.ndarray | list[float], x_next: np.ndarray | list[float] | None = None,
                  phi_next: np.ndarray | None = None) -> None:
        """Advance the predictor over the period with the known matched input ``u_known`` (:func:`propagate`)."""
        self.buffer.seal()
        buf, lay = self.buffer.buf, self.buffer.layout
        phi = self.buffer.view(PHI) if phi_next is None else np.asarray(phi_next, dtype=np.float64)
        self._k.law_propagate(buf, lay, np.asarray(u_known, dtype=np.float64),
                      np.asarray(x_next if x_next is not None else np.zeros(self.am.shape[0]), dtype=np.float64),
                      x_next is not None, phi.copy())
