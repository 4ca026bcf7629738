"""Interpolation of a plan's points: one interpolator per axis, value, rate and acceleration.

Interpolation (the ``interpolation`` field)
-------------------------------------------
``"smoothstep"`` (default)
    The points describe a piecewise-linear plan, as the thesis writes its ramps (ch. 8.2).
    Each axis is interpolated on its own *breakpoints*: the points where that axis's slope
    changes. A point lying within ``THROUGH_POINT_TOLERANCE`` (1e-4 m or rad) of the straight
    line between the axis's surrounding breakpoints is a through-point of that straight piece
    and not a breakpoint. Between consecutive breakpoints the axis follows the quintic
    smoothstep ``s(u) = 10 u^3 - 15 u^4 + 6 u^5`` from one value to the next: monotone, no
    overshoot, C2, zero rate and acceleration at every breakpoint; the peak rate is 15/8 of
    the straight piece's slope. So in the thesis profile the depth ramp 45..60 s is one
    smoothed ramp although the pitch ramp adds a point at 55 s; the curve does not pass
    exactly through such through-points (it lags or leads the straight line by up to 15 %
    of the piece's change). This smoothing of the thesis' plain ramps is our decision.
``"pchip"``
    Monotone piecewise-cubic Hermite interpolation (Fritsch-Carlson slopes, scipy) through
    every point, with zero slope at the first and last points so that holding before and
    after is continuous in rate. Meant for dense point sets (recorded or drawn paths): no
    overshoot between points, C1 (the acceleration jumps at the points).

Before the first point and after the last the values are held (zero rate and acceleration).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from enum import Enum
from typing import Protocol

import numpy as np
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator

from ..signals import Reference

__all__ = [
    "THROUGH_POINT_TOLERANCE",
    "SMOOTHSTEP_PEAK_RATE_FACTOR",
    "Interpolation",
    "ReferenceArrays",
    "PlanReference",
]

#: A point this close (m or rad) to its axis's straight piece is a through-point (smoothstep).
THROUGH_POINT_TOLERANCE = 1e-4
#: Peak of s'(u) = 30 u^2 (1-u)^2 of the quintic smoothstep (at u = 1/2): peak rate / mean rate.
SMOOTHSTEP_PEAK_RATE_FACTOR = 15.0 / 8.0


class Interpolation(str, Enum):
    """How the points are joined: ``smoothstep`` (default) or monotone ``pchip``."""

    smoothstep = "smoothstep"
    pchip = "pchip"


@dataclass(frozen=True, slots=True)
class ReferenceArrays:
    """References sampled at ``t_s`` (arrays of the same shape; m, rad, s)."""

    t_s: np.ndarray
    depth_m: np.ndarray
    pitch_rad: np.ndarray
    depth_rate_mps: np.ndarray
    pitch_rate_radps: np.ndarray
    depth_acc_mps2: np.ndarray
    pitch_acc_radps2: np.ndarray


# --- interpolation of one axis ------------------------------------------------------------

def _breakpoints(t: np.ndarray, v: np.ndarray, tol: float) -> list[int]:
    """Indices where the piecewise-linear plan changes slope (first and last always).

    Greedy cone method, O(n): a straight piece from breakpoint ``a`` extends to ``j`` while
    every point in between lies within ``tol`` of the line from ``a`` to ``j``.
    """
    n = len(t)
    if n <= 2:
        return list(range(n))
    keep = [0]
    a = 0
    lo, hi = -math.inf, math.inf
    j = 1
    while j < n:
        dt = t[j] - t[a]
        slope = (v[j] - v[a]) / dt
        if lo <= slope <= hi:
            lo = max(lo, (v[j] - tol - v[a]) / dt)
            hi = min(hi, (v[j] + tol - v[a]) / dt)
            j += 1
        else:
            a = j - 1
            keep.append(a)
            lo, hi = -math.inf, math.inf
    if keep[-1] != n - 1:
        keep.append(n - 1)
    return keep


class _AxisInterpolator(Protocol):
    """One axis's interpolation: scalar and vectorised (value, rate, acceleration)."""

    def at(self, x: float) -> tuple[float, float, float]: ...

    def sample(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def at_each(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def breakpoints_t(self) -> list[float]: ...


class _SmoothstepAxis:
    """Quintic smoothstep between consecutive breakpoints of one axis."""

    __slots__ = ("t", "v", "_ta", "_va")

    def __init__(self, t: np.ndarray, v: np.ndarray) -> None:
        keep = _breakpoints(t, v, THROUGH_POINT_TOLERANCE)
        self.t = [float(t[i]) for i in keep]
        self.v = [float(v[i]) for i in keep]
        self._ta = np.asarray(self.t)
        self._va = np.asarray(self.v)

    def at(self, x: float) -> tuple[float, float, float]:
        t, v = self.t, self.v
        if x <= t[0]:
            return v[0], 0.0, 0.0
        if x >= t[-1]:
            return v[-1], 0.0, 0.0
        i = bisect.bisect_right(t, x) - 1
        d = v[i + 1] - v[i]
        if d == 0.0:
            return v[i], 0.0, 0.0
        h = t[i + 1] - t[i]
        u = (x - t[i]) / h
        w = 1.0 - u
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        return v[i] + d * s, d * 30.0 * u * u * w * w / h, d * 60.0 * u * w * (1.0 - 2.0 * u) / (h * h)

    def at_each(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`at` of every time of ``x``: its very operations elementwise, so the same floats."""
        t, v = self._ta, self._va
        val, rate, acc = np.full_like(x, v[0]), np.zeros_like(x), np.zeros_like(x)
        if len(t) > 1:
            val[x >= t[-1]] = v[-1]
            inside = (x > t[0]) & (x < t[-1])
            xi = x[inside]
            i = np.searchsorted(t, xi, side="right") - 1
            d = v[i + 1] - v[i]
            moving = d != 0.0  # at() returns (v[i], 0, 0) for a flat segment: no -0.0 from (1 - 2u) < 0
            h = t[i + 1] - t[i]
            u = (xi - t[i]) / h
            w = 1.0 - u
            s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
            val[inside] = np.where(moving, v[i] + d * s, v[i])
            rate[inside] = np.where(moving, d * 30.0 * u * u * w * w / h, 0.0)
            acc[inside] = np.where(moving, d * 60.0 * u * w * (1.0 - 2.0 * u) / (h * h), 0.0)
        return val, rate, acc

    def sample(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t, v = self._ta, self._va
        if len(t) == 1:
            return np.full_like(x, v[0]), np.zeros_like(x), np.zeros_like(x)
        i = np.clip(np.searchsorted(t, x, side="right") - 1, 0, len(t) - 2)
        h = t[i + 1] - t[i]
        d = v[i + 1] - v[i]
        u = np.clip((x - t[i]) / h, 0.0, 1.0)
        w = 1.0 - u
        s = u ** 3 * (10.0 + u * (-15.0 + 6.0 * u))
        inside = (x > t[0]) & (x < t[-1])
        val = v[i] + d * s
        rate = np.where(inside, d * 30.0 * u * u * w * w / h, 0.0)
        acc = np.where(inside, d * 60.0 * u * w * (1.0 - 2.0 * u) / (h * h), 0.0)
        return val, rate, acc

    def breakpoints_t(self) -> list[float]:
        return list(self.t)


class _PchipAxis:
    """Monotone cubic Hermite through every point, zero slope at both ends."""

    __slots__ = ("t", "_c", "_spline", "_v0", "_v1")

    def __init__(self, t: np.ndarray, v: np.ndarray) -> None:
        self.t = [float(x) for x in t]
        self._v0, self._v1 = float(v[0]), float(v[-1])
        self._spline = None
        self._c: list[tuple[float, float, float, float]] = []
        if len(t) < 2:
            return
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            slopes = PchipInterpolator(t, v).derivative()(t)
        # A zero slope never breaks monotonicity: the safe value for degenerate (tiny) steps.
        slopes[~np.isfinite(slopes)] = 0.0
        # Zero end slopes keep the Fritsch-Carlson monotonicity (alpha = 0 is in its region)
        # and make the hold outside the points continuous in rate.
        slopes[0] = slopes[-1] = 0.0
        spline = CubicHermiteSpline(t, v, slopes)
        self._spline = spline
        self._c = [(float(c3), float(c2), float(c1), float(c0)) for c3, c2, c1, c0 in spline.c.T]

    def at(self, x: float) -> tuple[float, float, float]:
        t = self.t
        if x <= t[0]:
            return self._v0, 0.0, 0.0
        if x >= t[-1]:
            return self._v1, 0.0, 0.0
        i = bisect.bisect_right(t, x) - 1
        c3, c2, c1, c0 = self._c[i]
        tau = x - t[i]
        return (((c3 * tau + c2) * tau + c1) * tau + c0, (3.0 * c3 * tau + 2.0 * c2) * tau + c1,
                6.0 * c3 * tau + 2.0 * c2)

    def at_each(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`at` of every time of ``x``: its very operations elementwise (not the spline's), so the same floats."""
        t = np.asarray(self.t)
        val, rate, acc = np.full_like(x, self._v0), np.zeros_like(x), np.zeros_like(x)
        if len(t) > 1:
            val[x >= t[-1]] = self._v1
            inside = (x > t[0]) & (x < t[-1])
            xi = x[inside]
            i = np.searchsorted(t, xi, side="right") - 1
            c3, c2, c1, c0 = np.asarray(self._c).T[:, i]
            tau = xi - t[i]
            val[inside] = ((c3 * tau + c2) * tau + c1) * tau + c0
            rate[inside] = (3.0 * c3 * tau + 2.0 * c2) * tau + c1
            acc[inside] = 6.0 * c3 * tau + 2.0 * c2
        return val, rate, acc

    def sample(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._spline is None:
            return np.full_like(x, self._v0), np.zeros_like(x), np.zeros_like(x)
        xc = np.clip(x, self.t[0], self.t[-1])
        inside = (x > self.t[0]) & (x < self.t[-1])
        return (self._spline(xc), np.where(inside, self._spline(xc, 1), 0.0),
                np.where(inside, self._spline(xc, 2), 0.0))

    def breakpoints_t(self) -> list[float]:
        return list(self.t)


class PlanReference:
    """A plan's references from its point arrays alone: value, rate and acceleration per axis.

    What :class:`Trajectory` evaluates, built without point objects, so that a server can keep
    plans as arrays (t_s [s], depth_m [m], pitch_rad [rad]) and build this only for the one
    it flies. Building it is O(n) (about 0.1 s for 100 000 points): do it off any control loop.
    """

    __slots__ = ("depth", "pitch", "duration_s")

    def __init__(self, t_s: np.ndarray, depth_m: np.ndarray, pitch_rad: np.ndarray,
                 interpolation: "Interpolation") -> None:
        kind: type[_SmoothstepAxis] | type[_PchipAxis] = (
            _SmoothstepAxis if interpolation is Interpolation.smoothstep else _PchipAxis)
        self.depth: _AxisInterpolator = kind(t_s, depth_m)
        self.pitch: _AxisInterpolator = kind(t_s, pitch_rad)
        self.duration_s = float(t_s[-1])

    def reference(self, t_s: float) -> Reference:
        """The reference at ``t_s`` [s] with rates and accelerations (fast scalar path)."""
        z, zd, zdd = self.depth.at(t_s)
        th, thd, thdd = self.pitch.at(t_s)
        return Reference(depth_m=z, pitch_rad=th, depth_rate_mps=zd, pitch_rate_radps=thd,
                         depth_acc_mps2=zdd, pitch_acc_radps2=thdd)

    def references(self, t_s: np.ndarray) -> ReferenceArrays:
        """:meth:`reference` at every time of ``t_s`` [s], the same floats (not :meth:`sample`'s, which may
        differ from them by an ulp): what a compiled loop is fed up front instead of calling :meth:`reference`."""
        x = np.asarray(t_s, dtype=float)
        z, zd, zdd = self.depth.at_each(x)
        th, thd, thdd = self.pitch.at_each(x)
        return ReferenceArrays(t_s=x, depth_m=z, pitch_rad=th, depth_rate_mps=zd, pitch_rate_radps=thd,
                               depth_acc_mps2=zdd, pitch_acc_radps2=thdd)

    def sample(self, t_s: np.ndarray | list[float] | float) -> ReferenceArrays:
        """The references at every time of ``t_s`` [s] (vectorised)."""
        x = np.asarray(t_s, dtype=float)
        z, zd, zdd = self.depth.sample(x)
        th, thd, thdd = self.pitch.sample(x)
        return ReferenceArrays(t_s=x, depth_m=z, pitch_rad=th, depth_rate_mps=zd, pitch_rate_radps=thd,
                               depth_acc_mps2=zdd, pitch_acc_radps2=thdd)
