"""The heave force and pitch moment a thruster geometry can give: a convex polygon, computed exactly.

With the other actuated axes held at 0 (surge, sway and yaw are the pilot's, roll is held
level) and every thruster within its limits, the wrenches (tau_z [N], tau_theta [N m]) the
thrusters give are the projection of a box cut by linear equalities: a convex polygon.
:class:`HeavePitchReach` finds its vertices by linear programmes (the support point in a
direction, then, for each edge found, the support point along its outward normal until no
edge moves: exact to the solver's tolerance, no sampling of directions) and keeps it as
half-planes ``a tau_z + b tau_theta <= 1``.

On the AC-ROV this is the vertical pair's diamond ``|c| + |d| <= limit``
(:class:`~acrov_core.plant.vertical_pair.VerticalPair`); on a general geometry it is what the
equivalent pair (:func:`~acrov_core.plant.thruster_geometry.equivalent_pair`) approximates from
inside: the BlueROV2 Heavy's T200s push 51.5 N forward but 39.9 N in reverse, so its polygon
reaches 206 N of heave down and 160 N up, where the pair gives 160 N both ways.
:func:`~acrov_core.trajectories.feasibility.envelope` and
:func:`~acrov_core.trajectories.feasibility.check_feasibility` read it on a general geometry.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import linprog

from .thruster_geometry import ThrusterUnit, geometry_matrix

__all__ = ["HeavePitchReach", "WrenchFit", "heave_pitch_reach", "reach_interval", "reach_fit_depth_first"]

#: Relative tolerance of a support point beyond an edge (the LP solver's is about 1e-9).
_TOL = 1e-7
#: Bound on the vertices (a polygon of n thrusters has at most 2n; a guard against round-off loops).
_MAX_VERTICES = 64


class WrenchFit(NamedTuple):
    """A wrench fitted inside the polygon, heave first (:meth:`HeavePitchReach.fit_depth_first`).

    ``tau_z_n`` [N] and ``tau_theta_nm`` [N m] the fitted wrench; ``heave_limited`` and
    ``pitch_limited`` which axis was cut to fit.
    """

    tau_z_n: float
    tau_theta_nm: float
    heave_limited: bool
    pitch_limited: bool


class HeavePitchReach:
    """The polygon of (tau_z, tau_theta) a geometry gives, the other actuated axes at 0.

    Parameters
    ----------
    units : tuple of ThrusterUnit
        The thrusters (their geometry and their forward and reverse limits).

    Raises
    ------
    ValueError
        If the polygon does not hold the origin in its interior (no heave or no pitch).
    """

    def __init__(self, units: tuple[ThrusterUnit, ...]) -> None:
        b = geometry_matrix(units)
        self._rows = b[[2, 4]]
        others = [i for i in (0, 1, 3, 5) if np.any(np.abs(b[i]) > 1e-12)]
        self._a_eq = b[others] if others else None
        self._b_eq = np.zeros(len(others)) if others else None
        self._bounds = [(u.reverse_n, u.forward_n) for u in units]
        # Pitch in N m over this length [m] is commensurate with heave in N: balanced directions.
        heave = self._support(np.array([1.0, 0.0]))[0] - self._support(np.array([-1.0, 0.0]))[0]
        pitch = self._support(np.array([0.0, 1.0]))[1] - self._support(np.array([0.0, -1.0]))[1]
        if heave <= 1e-9 or pitch <= 1e-9:
            raise ValueError("units: the geometry cannot produce both heave and a pitch moment")
        self._scale = pitch / heave
        self.vertices = self._hull()
        self._a, self._b = self._half_planes()

    # --- construction -----------------------------------------------------------------
    def _support(self, direction: np.ndarray) -> np.ndarray:
        """The point of the polygon farthest along ``direction`` (tau_z, tau_theta)."""
        res = linprog(-(direction @ self._rows), A_eq=self._a_eq, b_eq=self._b_eq, bounds=self._bounds,
                      method="highs")
        if res.status != 0:
            raise ValueError("units: no thrust within the limits holds surge, sway, roll and yaw at 0")
        point: np.ndarray = self._rows @ np.asarray(res.x)
        return point

    def _hull(self) -> np.ndarray:
        """The vertices, counter-clockwise in (tau_z, tau_theta / scale), as (tau_z, tau_theta)."""
        s = self._scale
        to_plane = np.array([1.0, 1.0 / s])
        start = [self._support(d * np.array([1.0, s])) * to_plane
                 for d in (np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([-1.0, 0.0]), np.array([0.0, -1.0]))]
        hull = _dedupe(start)
        k = 0
        while k < len(hull) and len(hull) < _MAX_VERTICES:
            p, q = hull[k], hull[(k + 1) % len(hull)]
            edge = q - p
            normal = np.array([edge[1], -edge[0]])  # outward for a counter-clockwise polygon
            norm = math.hypot(*normal)
            if norm < 1e-12:
                k += 1
                continue
            normal /= norm
            r = self._support(normal * np.array([1.0, s])) * to_plane
            if normal @ (r - p) > _TOL * max(1.0, float(np.max(np.abs(hull)))):
                hull.insert(k + 1, r)  # a vertex beyond the edge: look again at both new edges
            else:
                k += 1
        return np.array([v / to_plane for v in hull])

    def _half_planes(self) -> tuple[np.ndarray, np.ndarray]:
        """Each edge as ``a tau_z + b tau_theta <= 1`` (the origin inside: every offset positive)."""
        v = self.vertices
        a, b = [], []
        for p, q in zip(v, np.roll(v, -1, axis=0)):
            normal = np.array([q[1] - p[1], -(q[0] - p[0])])
            offset = float(normal @ p)
            if offset <= 1e-12 * max(1.0, float(np.max(np.abs(v)))):
                raise ValueError("units: the heave and pitch the geometry gives do not surround zero thrust")
            a.append(normal[0] / offset)
            b.append(normal[1] / offset)
        return np.array(a), np.array(b)

    # --- queries ----------------------------------------------------------------------
    def load(self, tau_z: np.ndarray | float, tau_theta: np.ndarray | float) -> np.ndarray:
        """How much of the reach a wrench uses (elementwise): <= 1 inside the polygon, 1 on its edge.

        The polygon's gauge: the wrench scaled by 1/load is on the edge, so 1.2 asks 20 % more
        than the thrusters give in that direction.
        """
        z = np.asarray(tau_z, dtype=float)[..., None]
        t = np.asarray(tau_theta, dtype=float)[..., None]
        out: np.ndarray = np.maximum(np.max(z * self._a + t * self._b, axis=-1), 0.0)
        return out

    def heave_range_n(self, tau_theta: float = 0.0) -> tuple[float, float]:
        """(lowest, highest) tau_z [N] the thrusters give with ``tau_theta`` [N m]; (0, 0) beyond the pitch reach."""
        return _interval(self._a, self._b, tau_theta)

    def pitch_range_nm(self, tau_z: float = 0.0) -> tuple[float, float]:
        """(lowest, highest) tau_theta [N m] the thrusters give with ``tau_z`` [N]; (0, 0) beyond the heave reach."""
        return _interval(self._b, self._a, tau_z)


    def fit_depth_first(self, tau_z: float, tau_theta: float, pitch_reserve_nm: float = 0.0) -> WrenchFit:
        """Fit a wrench inside the polygon keeping the heave force first (the pair's fit on any geometry).

        The heave is clipped to the range the thrusters give while producing the kept pitch
        moment, ``min(|tau_theta|, pitch_reserve_nm)`` of its sign (0: heave first without a
        reserve), then the pitch moment to the range left at that heave. A wrench within
        reach is returned unchanged; neither axis ever changes sign.
        """
        out = np.empty(4)
        reach_fit_depth_first(self._a, self._b, float(tau_z), float(tau_theta), float(pitch_reserve_nm), out)
        z, t, heave, pitch = out.tolist()
        return WrenchFit(tau_z_n=z, tau_theta_nm=t, heave_limited=heave != 0.0, pitch_limited=pitch != 0.0)

    @property
    def half_planes(self) -> tuple[np.ndarray, np.ndarray]:
        """The edges' (a, b) of ``a tau_z + b tau_theta <= 1`` [1/N, 1/(N m)] (copies), for :func:`reach_fit_depth_first`."""
        return self._a.copy(), self._b.copy()


def reach_fit_depth_first(a: np.ndarray, b: np.ndarray, tau_z: float, tau_theta: float, pitch_reserve_nm: float,
                          out: np.ndarray) -> None:
    """:meth:`HeavePitchReach.fit_depth_first` over the polygon's half-planes ``a``, ``b``, into ``out``.

    Written in the subset numba compiles (a controller kernel registers it: the L1 family's
    output, compiled or not, fits with this very function): ``out`` gets the fitted heave [N] and
    pitch [N m], then whether each was cut (1.0 / 0.0). Python's ``min`` and ``max`` written out as
    they order their arguments.
    """
    reserve = pitch_reserve_nm if pitch_reserve_nm > 0.0 else 0.0
    kept = math.copysign(reserve if reserve < abs(tau_theta) else abs(tau_theta), tau_theta)
    low, high = reach_interval(a, b, kept)
    z = low if low > tau_z else tau_z
    z = high if high < z else z
    p_low, p_high = reach_interval(b, a, z)
    t = p_low if p_low > tau_theta else tau_theta
    t = p_high if p_high < t else t
    scale = abs(tau_theta) if abs(tau_theta) > 1.0 else 1.0
    if abs(t - tau_theta) <= 1e-12 * scale:
        t = tau_theta  # the kept moment is inside by construction: a cut of round-off is no cut
    out[0], out[1] = z, t
    out[2], out[3] = (1.0 if z != tau_z else 0.0), (1.0 if t != tau_theta else 0.0)


def _dedupe(points: list[np.ndarray]) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for p in points:
        if not any(np.allclose(p, q, rtol=0.0, atol=1e-9 * max(1.0, float(np.max(np.abs(p))))) for q in out):
            out.append(p)
    return out


def reach_interval(a: np.ndarray, b: np.ndarray, fixed: float) -> tuple[float, float]:
    """The x of a x + b y <= 1 for every edge, y = ``fixed``: an interval, (0, 0) if empty (numba-compatible)."""
    low, high = -math.inf, math.inf
    for i in range(a.shape[0]):
        ai, bi = a[i], b[i]
        room = 1.0 - bi * fixed
        if abs(ai) < 1e-15:
            if room < 0.0:
                return 0.0, 0.0
        elif ai > 0.0:
            x = room / ai
            high = x if x < high else high
        else:
            x = room / ai
            low = x if x > low else low
    return (low, high) if low <= high else (0.0, 0.0)


def _interval(a: np.ndarray, b: np.ndarray, fixed: float) -> tuple[float, float]:
    """:func:`reach_interval` as Python floats."""
    low, high = reach_interval(a, b, float(fixed))
    return float(low), float(high)


@functools.lru_cache(maxsize=16)
def heave_pitch_reach(units: tuple[ThrusterUnit, ...]) -> HeavePitchReach:
    """The :class:`HeavePitchReach` of a geometry (built once per geometry)."""
    return HeavePitchReach(units)
