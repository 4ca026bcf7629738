"""The L1 state predictor X_hat_dot = Am X_hat + Bm v (eq. 5.13, 5.23), as a kernel and its owner."""

from __future__ import annotations

import numpy as np

from ..kernel import kernel
from .layout import AD, BD, N, NB, X_HAT, Buffer
from .linear_algebra import all_finite, product, put_matrix, zoh

__all__ = ["predict", "StatePredictor"]


@kernel
def predict(buf: np.ndarray, lay: np.ndarray, v: np.ndarray) -> None:
    """X_hat+ = Ad X_hat + Bd v, kept unless it is not finite (v held over the step)."""
    n, nb = lay[N], lay[NB]
    x = buf[lay[X_HAT]:lay[X_HAT] + n]
    a = np.empty(n)
    b = np.empty(n)
    product(buf, lay, AD, n, n, x, a)
    product(buf, lay, BD, n, nb, v, b)
    for k in range(n):
        a[k] += b[k]
    if all_finite(a):
        x[:] = a


class StatePredictor:
    """X_hat_dot = Am X_hat + Bm v with v held over each step (eq. 5.13, 5.23).

    ``exact`` uses the zero-order-hold matrices; otherwise forward Euler (for the study).
    Its arrays lie in ``buffer`` (the law's) or in a buffer of its own.
    """

    def __init__(self, am: np.ndarray, bm: np.ndarray, dt_s: float, *, exact: bool = True,
                 buffer: Buffer | None = None) -> None:
        self.am, self.bm, self.dt_s = am, bm, dt_s
        if exact:
            self.ad, self.bd = zoh(am, bm, dt_s)
        else:
            self.ad, self.bd = np.eye(am.shape[0]) + dt_s * am, dt_s * bm
        own = buffer is None
        self.buffer = Buffer(N=am.shape[0], NB=bm.shape[1]) if buffer is None else buffer
        put_matrix(self.buffer, AD, self.ad)
        put_matrix(self.buffer, BD, self.bd)
        self.buffer.put(X_HAT, np.zeros(am.shape[0]))
        if own:
            self.buffer.seal()

    @property
    def state(self) -> np.ndarray:
        """X_hat (n,): a view of the kernels' array."""
        return self.buffer.view(X_HAT)

    @property
    def x_hat(self) -> np.ndarray:
        """The predicted state X_hat (n,), a copy."""
        return self.state.copy()

    def reset(self, x0: np.ndarray | list[float]) -> None:
        self.state[:] = x0

    def propagate(self, v: np.ndarray | list[float]) -> np.ndarray:
        """Advance one step with the input v = omega u_a + eta_hat (matched channels)."""
        predict(self.buffer.buf, self.buffer.layout, np.asarray(v, dtype=np.float64))
        return self.x_hat
