"""The projection operator of the L1 adaptation laws (thesis App. D.3, eq. D.5-D.6).

With the smooth convex function (eq. D.5; Hovakimyan & Cao 2010, Def. B.3)

    f(theta) = ((eps + 1) theta^T theta - theta_max^2) / (eps theta_max^2)

the operator (eq. D.6) lets the update y through while f < 0 or while y points inwards,
and otherwise removes the share ``f`` of its outward normal component:

    Proj(theta, y) = y - grad_f grad_f^T y f(theta) / ||grad_f||^2   if f > 0 and grad_f^T y > 0
                     y                                                 otherwise.

f = 0 on the sphere ||theta|| = theta_max / sqrt(1 + eps) and f = 1 on ||theta|| = theta_max,
so in continuous time an estimate that starts inside the ball of radius ``theta_max`` never
leaves it. ``eps`` (the projection tolerance; the thesis does not give it) sets how early the
operator starts to act: with our default ``eps = 0.1`` it acts from 95.3 % of the bound.

A *discrete* update ``theta + dt Gamma Proj(theta, y)`` can still step past the bound when
``dt Gamma |y|`` is large (the L1 gains are very large), so :func:`projected_step` finishes
with the radial projection onto the ball: in discrete time too, every estimate stays inside
its bound, whatever the input sequence.

Two forms: :func:`proj` treats a vector as one parameter (a Euclidean ball, as the book),
:func:`proj_elementwise` treats each element as its own one-dimensional ball (the vehicle's
theta and sigma per axis, whose scales differ).
"""

from __future__ import annotations

import math

import numpy as np

from .kernel import kernel

__all__ = [
    "DEFAULT_BOUND",
    "DEFAULT_EPSILON",
    "convex_f",
    "proj",
    "proj_elementwise",
    "projected_step",
    "clip_to_ball",
    "proj_into",
    "proj_elementwise_into",
    "clip_to_ball_into",
    "projected_step_into",
]

#: Projection bound theta_max of ch. 8.6.2 (estimates in the thesis' scaled units; see docs).
DEFAULT_BOUND = 200.0
#: Projection tolerance epsilon of eq. D.5: the operator acts from theta_max / sqrt(1 + eps).
DEFAULT_EPSILON = 0.1


def _check(bound: float, epsilon: float) -> None:
    if not (bound > 0.0 and np.isfinite(bound)):
        raise ValueError(f"projection bound must be positive and finite, got {bound}")
    if not (epsilon > 0.0 and np.isfinite(epsilon)):
        raise ValueError(f"projection tolerance must be positive and finite, got {epsilon}")


def convex_f(theta: np.ndarray, bound: float = DEFAULT_BOUND, epsilon: float = DEFAULT_EPSILON) -> float:
    """The convex function f(theta) of eq. D.5 (0 at ||theta|| = bound/sqrt(1+eps), 1 at bound)."""
    _check(bound, epsilon)
    t = np.asarray(theta, dtype=float)
    return float(((epsilon + 1.0) * t @ t - bound * bound) / (epsilon * bound * bound))


@kernel
def proj_into(t: np.ndarray, y: np.ndarray, bound: float, epsilon: float, out: np.ndarray) -> None:
    """:func:`proj` into ``out`` (the kernel; 1-d arrays)."""
    tt = np.dot(t, t)
    f = ((epsilon + 1.0) * tt - bound * bound) / (epsilon * bound * bound)
    # grad_f is parallel to theta: the outward component of y is along theta.
    outward = np.dot(t, y) if f > 0.0 else 0.0
    if outward <= 0.0:
        out[:] = y
        return
    c = outward * f / tt
    for k in range(t.shape[0]):
        out[k] = y[k] - t[k] * c


@kernel
def proj_elementwise_into(t: np.ndarray, y: np.ndarray, b: np.ndarray, epsilon: float, out: np.ndarray) -> None:
    """:func:`proj_elementwise` into ``out`` (the kernel; 1-d arrays, one bound per element)."""
    for k in range(t.shape[0]):
        f = ((epsilon + 1.0) * t[k] * t[k] - b[k] * b[k]) / (epsilon * b[k] * b[k])
        outward = (t[k] > 0.0 and y[k] > 0.0) or (t[k] < 0.0 and y[k] < 0.0)
        out[k] = y[k] * (1.0 - f if f > 0.0 and outward else 1.0)


@kernel
def clip_to_ball_into(t: np.ndarray, bound: np.ndarray, elementwise: bool, out: np.ndarray) -> None:
    """:func:`clip_to_ball` into ``out`` (the kernel; ``bound`` per element, or its first entry for the ball)."""
    if elementwise:
        for k in range(t.shape[0]):
            v, b = t[k], bound[k]
            v = -b if v < -b else v
            out[k] = b if v > b else v
        return
    norm = math.sqrt(np.dot(t, t))
    radius = bound[0]
    scale = radius / norm if norm > radius else 1.0
    for k in range(t.shape[0]):
        out[k] = t[k] * scale if norm > radius else t[k]


@kernel
def projected_step_into(theta: np.ndarray, y: np.ndarray, gain: np.ndarray, dt_s: float, bound: np.ndarray,
                        epsilon: float, elementwise: bool, out: np.ndarray) -> None:
    """:func:`projected_step` into ``out`` (the kernel; 1-d arrays, ``gain`` and ``bound`` per element)."""
    n = theta.shape[0]
    finite_y = np.empty(n)
    for k in range(n):
        finite_y[k] = y[k] if math.isfinite(y[k]) else 0.0
    direction = np.empty(n)
    if elementwise:
        proj_elementwise_into(theta, finite_y, bound, epsilon, direction)
    else:
        proj_into(theta, finite_y, bound[0], epsilon, direction)
    new = np.empty(n)
    for k in range(n):
        v = theta[k] + dt_s * gain[k] * direction[k]
        new[k] = v if math.isfinite(v) else theta[k]  # an overflowing step keeps the old estimate
    clip_to_ball_into(new, bound, elementwise, out)


def _flat(values: np.ndarray | float, shape: tuple[int, ...]) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=float), shape)).reshape(-1)


def proj(theta: np.ndarray, y: np.ndarray, bound: float = DEFAULT_BOUND,
         epsilon: float = DEFAULT_EPSILON) -> np.ndarray:
    """Proj(theta, y) of eq. D.6 for one vector parameter (Euclidean ball of radius ``bound``).

    Parameters
    ----------
    theta : array_like
        Current estimate (n,).
    y : array_like
        Proposed update direction (n,), e.g. ``-x_tilde^T P b x``.
    bound : float
        theta_max, the radius of the ball the estimate must stay in (units of theta).
    epsilon : float
        Projection tolerance eps of eq. D.5 (dimensionless, > 0).

    Returns
    -------
    numpy.ndarray
        The projected direction (n,).
    """
    t = np.ascontiguousarray(theta, dtype=float)
    out = np.empty_like(t)
    proj_into(t, np.ascontiguousarray(y, dtype=float), float(bound), float(epsilon), out)
    return out


def proj_elementwise(theta: np.ndarray, y: np.ndarray, bound: float | np.ndarray = DEFAULT_BOUND,
                     epsilon: float = DEFAULT_EPSILON) -> np.ndarray:
    """Eq. D.6 applied to each element as its own one-dimensional parameter.

    In one dimension grad_f grad_f^T / ||grad_f||^2 = 1, so an outward update is scaled by
    (1 - f). ``bound`` may be an array (one bound per element).
    """
    t = np.asarray(theta, dtype=float)
    b = _flat(bound, t.shape)
    if np.any(~(b > 0.0)) or not (epsilon > 0.0):
        raise ValueError("projection bounds and tolerance must be positive")
    out = np.empty(t.size)
    proj_elementwise_into(_flat(t, t.shape), _flat(y, t.shape), b, float(epsilon), out)
    return out.reshape(t.shape)


def clip_to_ball(theta: np.ndarray, bound: float | np.ndarray, *, elementwise: bool) -> np.ndarray:
    """Radial projection onto the ball(s) of radius ``bound`` (the discrete-time safeguard)."""
    t = np.asarray(theta, dtype=float)
    out = np.empty(t.size)
    clip_to_ball_into(_flat(t, t.shape), _flat(bound, t.shape) if elementwise else _flat(bound, (1,)),
                      elementwise, out)
    return out.reshape(t.shape)


def projected_step(theta: np.ndarray, y: np.ndarray, gain: float | np.ndarray, dt_s: float,
                   bound: float | np.ndarray = DEFAULT_BOUND, epsilon: float = DEFAULT_EPSILON, *,
                   elementwise: bool = True) -> np.ndarray:
    """One discrete gradient step theta + dt Gamma Proj(theta, y), kept inside the bound.

    Non-finite entries of ``y`` are treated as zero (a NaN never reaches an estimate).

    Parameters
    ----------
    theta : array_like
        Current estimate.
    y : array_like
        Update direction, same shape as ``theta``.
    gain : float or array_like
        Adaptation gain Gamma (per element if an array).
    dt_s : float
        Step [s].
    bound, epsilon : see :func:`proj`.
    elementwise : bool
        One ball per element (True) or one ball for the whole vector (False).
    """
    t = np.asarray(theta, dtype=float)
    b = _flat(bound, t.shape) if elementwise else _flat(bound, (1,))
    if elementwise and (np.any(~(b > 0.0)) or not (epsilon > 0.0)):
        raise ValueError("projection bounds and tolerance must be positive")
    out = np.empty(t.size)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflowing step keeps the old estimate
        projected_step_into(_flat(t, t.shape), _flat(y, t.shape), _flat(gain, t.shape), float(dt_s), b,
                            float(epsilon), elementwise, out)
    return out.reshape(t.shape)
