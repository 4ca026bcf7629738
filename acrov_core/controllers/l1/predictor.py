"""The L1 state predictor X_hat_dot = Am X_hat + Bm v (eq. 5.13, 5.23), as a kernel and its owner."""

from __future__ import annotations

import numpy as np

from ..kernel import kernel
from .layout import AD, BD, N, NB, X_HAT, Buffer
from .linear_algebra import all_finite, product, put_matrix, sparse_rows, zoh

__all__ = ["predict", "StatePredictor"]


@kernel
def predict(buf: np.ndarray, lay: np.ndarray, v: np.ndarray) -> None:
    """X_hat+ = Ad X_hat + Bd v, kept unless it is not finite (v held over the step)."""
    n, nb = lay[N], lay[NB]
    x = buf[lay[X_HAT]:lay[X_HAT] + n]
    a = np.empty(n)
    b = np.empty(n)
    product(buf, lay[AD], lay[AD + 1], n, n, x, a)
    product(buf, lay[BD], lay[BD + 1], n, nb, v, b)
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
        self.ad, self.bd = self._matrices(exact)
        own = buffer is None
        self.buffer = Buffer(N=am.shape[0], NB=bm.shape[1]) if buffer is None else buffer
        put_matrix(self.buffer, AD, self.ad)
        put_matrix(self.buffer, BD, self.bd)
        self.buffer.put(X_HAT, np.zeros(am.shape[0]))
        if own:
            self.buffer.seal()

    def _matrices(self, exact: bool) -> tuple[np.ndarray, np.ndarray]:
        if exact:
            return zoh(self.am, self.bm, self.dt_s)
        return np.eye(self.am.shape[0]) + self.dt_s * self.am, self.dt_s * self.bm

    def discretise(self, *, exact: bool) -> None:
        """Replace the discretisation in place: zero-order hold (``exact``) or forward Euler (the study's).

        Raises
        ------
        ValueError
            If the new matrices' rows are not as sparse as the old ones' (their tables are laid out).
        """
        ad, bd = self._matrices(exact)
        for key, matrix in ((AD, ad), (BD, bd)):
            table = sparse_rows(matrix)
            if (table is None) == self.buffer.has(key + 1):
                raise ValueError("the new discretisation's rows are not as sparse as the old one's")
            self.buffer.view(key)[:] = matrix
            if table is not None:
                self.buffer.view(key + 1)[:] = table
        self.ad, self.bd = ad, bd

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
