"""Linear-algebra helpers of the L1 law: zero-order hold, Lyapunov, prefilter, and the per-period products.

The design's matrices come from scipy once per design (:func:`zoh`, :func:`lyapunov_p`,
:func:`feedforward_gain`); the per-period products ``A x`` are the kernel :func:`product`.
The vehicle's matrices (eq. 5.29-5.31, their exponentials and inverses) act on decoupled axes:
every row has at most two nonzero entries, and :func:`product` sums it as ``a x_i + b x_j`` from
its sparse row table (:func:`sparse_rows`). numpy's product (OpenBLAS: one rounded product per
vector lane, then a tree of additions) gives the same numbers for such rows whatever its order,
and costs some 1.3 us a call on a 4 x 4 matrix against 0.1 us per row here (docs/simulator.md,
"Cheaper controller steps"). A matrix with a denser row (the book example's) goes through
``np.dot``, numpy's own product, compiled or not.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from ..kernel import entry, kernel
from .layout import GAIN, Buffer

__all__ = ["zoh", "lyapunov_p", "feedforward_gain", "sparse_rows", "put_matrix", "product", "all_finite",
           "clip_symmetric", "MatrixProduct", "matrix_product"]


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


def sparse_rows(a: np.ndarray) -> np.ndarray | None:
    """Each row of ``a`` as ``(i, a_i, j, a_j)`` (its two nonzero entries, padded with ``(0, 0.0)``); None if denser.

    Beyond four columns a vector lane of numpy's product would hold two products of a row
    (fused adds), so a wider matrix is dense here whatever its rows.
    """
    matrix = np.asarray(a, dtype=float)
    if matrix.ndim != 2 or matrix.shape[1] > 4:
        return None
    rows = []
    for row in matrix.tolist():
        nonzero = [(j, v) for j, v in enumerate(row) if v != 0.0]
        if len(nonzero) > 2:
            return None
        (i, a_i), (j, a_j) = (nonzero + [(0, 0.0), (0, 0.0)])[:2]
        rows.append((float(i), a_i, float(j), a_j))
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


def put_matrix(buffer: Buffer, key: int, a: np.ndarray) -> None:
    """Register the matrix ``a`` under ``key`` and its sparse row table under ``key + 1`` (none if dense)."""
    buffer.put(key, a)
    table = sparse_rows(a)
    if table is not None:
        buffer.put(key + 1, table)


@kernel
def product(buf: np.ndarray, a: int, t: int, rows: int, cols: int, x: np.ndarray, out: np.ndarray) -> None:
    """``out = A x``, A (rows x cols) at offset ``a``: two terms a row from its table at ``t``, else ``np.dot``.

    The callers pass ``lay[key], lay[key + 1]``: offsets read at run time, not the keys (numba would
    compile one copy per constant key).
    """
    if t < 0:
        out[:] = np.dot(buf[a:a + rows * cols].reshape((rows, cols)), x)
        return
    for r in range(rows):
        k = t + 4 * r
        out[r] = buf[k + 1] * x[int(buf[k])] + buf[k + 3] * x[int(buf[k + 2])]


@kernel
def all_finite(v: np.ndarray) -> bool:
    """Every entry finite."""
    for value in v:
        if not math.isfinite(value):
            return False
    return True


@kernel
def clip_symmetric(v: np.ndarray, bounds: np.ndarray, out: np.ndarray) -> None:
    """``out = clip(v, -bounds, bounds)`` entry by entry (NaN passes through, -0.0 kept)."""
    for i in range(v.shape[0]):
        b, value = bounds[i], v[i]
        out[i] = -b if value < -b else (b if value > b else value)


@entry("void(float64[::1], int64[::1], float64[::1], float64[::1])")
def matrix_product(buf: np.ndarray, lay: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """:func:`product` of a :class:`MatrixProduct`'s matrix (its buffer's ``GAIN`` key)."""
    product(buf, lay[GAIN], lay[GAIN + 1], out.shape[0], x.shape[0], x, out)


class MatrixProduct:
    """y = A x for a constant matrix A (:func:`product`), for Python callers.

    Parameters
    ----------
    a : numpy.ndarray
        The matrix (n, m).
    """

    __slots__ = ("matrix", "_buffer")

    def __init__(self, a: np.ndarray) -> None:
        self.matrix = np.array(a, dtype=float)
        self._buffer = Buffer()
        put_matrix(self._buffer, GAIN, self.matrix)
        self._buffer.seal()

    @property
    def sparse(self) -> bool:
        """Every row has at most two nonzero entries (summed as two terms)."""
        return self._buffer.has(GAIN + 1)

    def __call__(self, x: np.ndarray | list[float]) -> list[float]:
        """A x as a list of n floats."""
        out = np.empty(self.matrix.shape[0])
        matrix_product(self._buffer.buf, self._buffer.layout, np.asarray(x, dtype=np.float64), out)
        result: list[float] = out.tolist()
        return result
