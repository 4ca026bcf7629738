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

__all__ = [
    "DEFAULT_BOUND",
    "DEFAULT_EPSILON",
    "convex_f",
    "proj",
    "proj_elementwise",
    "projected_step",
    "clip_to_ball",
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
    t = np.asarray(theta, dtype=float)
    yy = np.asarray(y, dtype=float)
    tt = float(t @ t)
    f = ((epsilon + 1.0) * tt - bound * bound) / (epsilon * bound * bound)
    if f <= 0.0:
        return yy.copy()
    # grad_f is parallel to theta: the outward component of y is along theta.
    outward = float(t @ yy)
    if outward <= 0.0:
        return yy.copy()
    return yy - t * (outward * f / tt)


def proj_elementwise(theta: np.ndarray, y: np.ndarray, bound: float | np.ndarray = DEFAULT_BOUND,
                     epsilon: float = DEFAULT_EPSILON) -> np.ndarray:
    """Eq. D.6 applied to each element as its own one-dimensional parameter.

    In one dimension grad_f grad_f^T / ||grad_f||^2 = 1, so an outward update is scaled by
    (1 - f). ``bound`` may be an array (one bound per element).
    """
    t = np.asarray(theta, dtype=float)
    yy = np.asarray(y, dtype=float)
    b = np.broadcast_to(np.asarray(bound, dtype=float), t.shape)
    if np.any(~(b > 0.0)) or not (epsilon > 0.0):
        raise ValueError("projection bounds and tolerance must be positive")
    f = ((epsilon + 1.0) * t * t - b * b) / (epsilon * b * b)
    outward = (np.sign(t) * np.sign(yy)) > 0.0
    scale = np.where((f > 0.0) & outward, 1.0 - f, 1.0)
    return yy * scale


def clip_to_ball(theta: np.ndarray, bound: float | np.ndarray, *, elementwise: bool) -> np.ndarray:
    """Radial projection onto the ball(s) of radius ``bound`` (the discrete-time safeguard)."""
    t = np.asarray(theta, dtype=float)
    if elementwise:
        b = np.broadcast_to(np.asarray(bound, dtype=float), t.shape)
        result: np.ndarray = np.clip(t, -b, b)
        return result
    norm = math.sqrt(float(t @ t))
    radius = float(bound)
    return t * (radius / norm) if norm > radius else t.copy()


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
    yy = np.asarray(y, dtype=float)
    if not np.isfinite(yy).all():
        yy = np.where(np.isfinite(yy), yy, 0.0)
    with np.errstate(over="ignore", invalid="ignore"):
        if elementwise:
            direction = proj_elementwise(t, yy, bound, epsilon)
        else:
            direction = proj(t, yy, float(bound), epsilon)
    with np.errstate(over="ignore", invalid="ignore"):
        new = t + dt_s * np.asarray(gain, dtype=float) * direction
    if not np.isfinite(new).all():  # an overflowing step keeps the old estimate
        new = np.where(np.isfinite(new), new, t)
    return clip_to_ball(new, bound, elementwise=elementwise)
