"""The L1 law's arrays in one float64 buffer, and where each lies (an int64 layout vector).

The kernels of the L1 blocks (:mod:`.predictor`, :mod:`.adaptation`, :mod:`.filtered_law`,
:mod:`.law`) take the buffer and the layout, two arguments whatever the law, so the whole
period is one compiled call with two arrays to check (numba's call costs per argument). A
block owns views of its arrays in the buffer: the law's, when it builds its blocks on one
:class:`Buffer`, else its own.

The layout holds the dimensions at ``N`` ... ``ELEMENTWISE`` and, at each key, the offset of
that array in the buffer (-1: absent). A matrix is stored row-major; the key after a matrix's
is that of its sparse row table (:func:`~.linear_algebra.sparse_rows`), -1 when it is dense.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Buffer", "N", "M", "NB", "P", "SUBSTEPS", "ELEMENTWISE", "X_HAT", "AD", "BD", "HELD", "UNBIASED",
           "BOUNDS", "GAIN", "UNBIASED_GAIN", "U_A", "DECAY", "REST", "OMEGA", "ETA", "KG", "X_PREV", "PHI", "DT",
           "HAS_PREV", "W", "PB", "GAMMA", "W_BOUND", "EPSILON", "KM", "FAMILY", "LAYOUT_SIZE"]

# Dimensions: the state, the matched channels, the predictor's inputs, the regressors; flags.
N, M, NB, P, SUBSTEPS, ELEMENTWISE = range(6)
# The predictor (X_hat, e^{Am T} and its table, the input matrix and its table).
X_HAT, AD, BD = 8, 9, 11
# The piecewise-constant adaptation (H&C's estimate, the unbiased one, their bounds, the two gains).
HELD, UNBIASED, BOUNDS, GAIN, UNBIASED_GAIN = 13, 14, 15, 16, 18
# The filter (u_a, e^{-k omega T}, 1 - that, omega).
U_A, DECAY, REST, OMEGA = 20, 21, 22, 23
# The law (eta_hat, k_g, the last measured state and regressor, dt, whether there is a last state).
ETA, KG, X_PREV, PHI, DT, HAS_PREV = 24, 25, 27, 28, 29, 30
# The gradient adaptation (W, P Bm, Gamma, the bounds, eps).
W, PB, GAMMA, W_BOUND, EPSILON = 31, 32, 33, 34, 35
# The vehicle's family (-k_m and its table, the family's state: see family.py).
KM, FAMILY = 36, 38
LAYOUT_SIZE = 40


class Buffer:
    """Arrays registered by key, then sealed into one float64 buffer with their layout.

    Parameters
    ----------
    dims : dict
        Dimension key (``N``, ``M``, ...) -> its value.
    """

    def __init__(self, **dims: int) -> None:
        self.layout = np.full(LAYOUT_SIZE, -1, dtype=np.int64)
        self._parts: list[tuple[int, np.ndarray]] = []
        self._shapes: dict[int, tuple[int, ...]] = {}
        self.buf = np.zeros(0)
        self.sealed = False
        self._views: dict[int, np.ndarray] = {}
        for key, value in dims.items():
            self.layout[globals()[key]] = value

    def put(self, key: int, values: np.ndarray | float) -> None:
        """Register ``values`` (any shape; stored flat) under ``key``; before :meth:`seal`."""
        if self.sealed:
            raise RuntimeError("the buffer is sealed")
        array = np.array(values, dtype=np.float64)
        self._parts.append((key, array.reshape(-1)))
        self._shapes[key] = array.shape

    def seal(self) -> None:
        """Lay the registered arrays out one after the other (idempotent)."""
        if self.sealed:
            return
        offset = 0
        for key, flat in self._parts:
            self.layout[key] = offset
            offset += flat.size
        self.buf = np.zeros(offset)
        for key, flat in self._parts:
            self.buf[self.layout[key]:self.layout[key] + flat.size] = flat
        self.sealed = True

    def has(self, key: int) -> bool:
        """Whether an array was registered under ``key``."""
        return key in self._shapes

    def view(self, key: int) -> np.ndarray:
        """The array under ``key`` in its shape: a view into the buffer (writes reach the kernels)."""
        view = self._views.get(key)
        if view is None:  # made once: read every period by the recorder
            self.seal()
            shape = self._shapes[key]
            start = int(self.layout[key])
            view = self._views[key] = self.buf[start:start + int(np.prod(shape, dtype=np.int64))].reshape(shape)
        return view
