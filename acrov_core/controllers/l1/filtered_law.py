"""The L1 low-pass control law u_a(s) = -k D(s) (eta_hat(s) - k_g r(s)), D(s) = 1/s (eq. 5.25, App. C eq. C.3)."""

from __future__ import annotations

import numpy as np

from ..kernel import kernel
from .layout import DECAY, M, OMEGA, REST, U_A, Buffer
from .linear_algebra import all_finite

__all__ = ["filter_update", "FilteredControlLaw"]


@kernel
def filter_update(buf: np.ndarray, lay: np.ndarray, eta: np.ndarray, kg_r: np.ndarray) -> None:
    """u_a+ = decay u_a + (1 - decay) (k_g r - eta_hat) / omega per channel, kept unless not finite."""
    m = lay[M]
    u = buf[lay[U_A]:lay[U_A] + m]
    new = np.empty(m)
    for i in range(m):
        new[i] = buf[lay[DECAY] + i] * u[i] + buf[lay[REST] + i] * (kg_r[i] - eta[i]) / buf[lay[OMEGA] + i]
    if all_finite(new):
        u[:] = new


class FilteredControlLaw:
    """u_a(s) = -k D(s) (eta_hat(s) - k_g r(s)) with D(s) = 1/s (eq. 5.25, App. C eq. C.3).

    Per channel u_a_dot = -k (omega u_a + eta_hat - k_g r): a first-order filter of bandwidth
    omega k, C(s) = omega k / (s + omega k). Discretised exactly for inputs held over a step;
    :meth:`update` returns the state at the end of the step (the command for this period).
    """

    def __init__(self, k: np.ndarray | float, omega: np.ndarray | float, dt_s: float, m: int, *,
                 buffer: Buffer | None = None) -> None:
        self.k = np.broadcast_to(np.asarray(k, dtype=float), (m,)).copy()
        self.omega = np.broadcast_to(np.asarray(omega, dtype=float), (m,)).copy()
        self.decay = np.exp(-self.k * self.omega * dt_s)
        own = buffer is None
        self.buffer = Buffer(M=m) if buffer is None else buffer
        self.buffer.put(U_A, np.zeros(m))
        self.buffer.put(DECAY, self.decay)
        self.buffer.put(REST, 1.0 - self.decay)
        self.buffer.put(OMEGA, self.omega)
        if own:
            self.buffer.seal()

    @property
    def state(self) -> np.ndarray:
        """u_a (m,): a view of the kernels' array."""
        return self.buffer.view(U_A)

    @property
    def u(self) -> np.ndarray:
        """The filter's output u_a (m,), a copy."""
        return self.state.copy()

    def reset(self, u0: np.ndarray | None = None) -> None:
        self.state[:] = 0.0 if u0 is None else u0

    def target(self, eta_hat: np.ndarray, kg_r: np.ndarray) -> np.ndarray:
        """The filter's equilibrium (k_g r - eta_hat) / omega."""
        result: np.ndarray = (kg_r - eta_hat) / self.omega
        return result

    def update(self, eta_hat: np.ndarray | list[float], kg_r: np.ndarray | list[float]) -> np.ndarray:
        """u+ = decay u + (1 - decay) (k_g r - eta_hat) / omega per channel (exact ZOH, decay = e^{-k omega T})."""
        filter_update(self.buffer.buf, self.buffer.layout, np.asarray(eta_hat, dtype=np.float64),
                      np.asarray(kg_r, dtype=np.float64))
        return self.u
