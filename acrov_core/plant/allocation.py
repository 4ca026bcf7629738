"""Thrust allocation from a geometry: weighted pseudo-inverse, and saturation by an ordered list of axes.

The wrench asked of the thrusters, ``tau`` over :data:`~acrov_core.plant.thruster_geometry.WRENCH_AXES`
(the autopilot's heave force and pitch moment, the pilot's surge, sway and yaw, roll held at
0), is distributed by the weighted pseudo-inverse of the geometry matrix's actuated rows
(the rows a thruster can act on):

    f = W^-1 B^T (B W^-1 B^T)^-1 tau        (the least-weighted-squares thrusts that give tau)

When that leaves every thruster within its limits it is the answer. When it does not, the
wrench is fitted by priority (``saturation_order``, e.g. heave, pitch, roll, yaw, surge,
sway: depth first): axis by axis, the largest fraction ``alpha_k`` in [0, 1] of the asked
component that the thrusters can give *while every axis before it keeps what it got*, the
axes after it left free; each is a small linear programme over the thrusts' box (exact, so
the thrusters' null space is used before anything is cut). The applied wrench is then
``alpha_k tau_k`` on every axis: no axis ever gets a force of the wrong sign, and an axis is
only cut when all the axes before it are served. The thrusts finally chosen are those of
the fitted wrench nearest the pseudo-inverse's (least sum of absolute differences, one more programme).

``clip`` (the thesis) clips each thruster of the pseudo-inverse's solution instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from .thruster_geometry import WRENCH_AXES, ThrusterUnit, geometry_matrix

__all__ = ["GeometryAllocation", "GeometryAllocator"]

_TOL = 1e-9


@dataclass(frozen=True, slots=True)
class GeometryAllocation:
    """What :meth:`GeometryAllocator.allocate` gives.

    ``thrust_n`` [N] within the limits, ``requested_n`` the pseudo-inverse's thrusts before
    saturation, ``saturated`` per thruster (requested beyond a limit), ``applied`` the wrench
    the thrusts give (:data:`~acrov_core.plant.thruster_geometry.WRENCH_AXES`), ``fraction`` the
    fitted fraction of each asked component (1 where nothing was cut).
    """

    thrust_n: np.ndarray
    requested_n: np.ndarray
    saturated: np.ndarray
    applied: np.ndarray
    fraction: np.ndarray


class GeometryAllocator:
    """The allocation of one geometry (built once per plant; :meth:`allocate` every control period).

    Parameters
    ----------
    units : tuple of ThrusterUnit
        The thrusters.
    order : sequence of str
        Saturation priorities, axes of :data:`WRENCH_AXES` most important first; the actuated
        axes left out follow in :data:`WRENCH_AXES` order. Empty: ``clip`` each thruster.
    weights : sequence of float, optional
        Per thruster, the cost of its force in the pseudo-inverse (default 1: least squares).
    """

    def __init__(self, units: tuple[ThrusterUnit, ...], order: tuple[str, ...], *,
                 weights: tuple[float, ...] | None = None) -> None:
        self.units = units
        self.n = len(units)
        self.matrix = geometry_matrix(units)
        self.actuated = tuple(i for i in range(6) if np.any(np.abs(self.matrix[i]) > 1e-12))
        self.low = np.array([u.reverse_n for u in units])
        self.high = np.array([u.forward_n for u in units])
        w = np.ones(self.n) if weights is None else np.asarray(weights, dtype=float)
        b = self.matrix[list(self.actuated)]
        winv = np.diag(1.0 / w)
        self.pinv = np.zeros((self.n, 6))
        self.pinv[:, list(self.actuated)] = winv @ b.T @ np.linalg.pinv(b @ winv @ b.T)
        self.clip = not order
        ordered = [WRENCH_AXES.index(a) for a in order if WRENCH_AXES.index(a) in self.actuated]
        self.order = tuple(dict.fromkeys([*ordered, *self.actuated]))
        # The null space of the actuated rows: where the thrusts can move without changing the wrench.
        _, sv, vt = np.linalg.svd(b)
        rank = int(np.sum(sv > 1e-10 * sv[0]))
        self.null = vt[rank:].T
        self._pinv_rows = self.pinv.tolist()
        self._matrix_rows = self.matrix.tolist()

    def requested_for(self, asked: list[float]) -> list[float]:
        """The pseudo-inverse's thrusts ``pinv asked`` [N], each a sum over the six axes in order from 0.0.

        Plain floats in a fixed order, not ``pinv @ asked``: BLAS may fuse and reorder the
        products, and the compiled engine (:mod:`acrov_core.closed_loop.compiled_geometry`)
        must give the same floats.
        """
        out = []
        for row in self._pinv_rows:
            r = 0.0
            for j in range(6):
                r += row[j] * asked[j]
            out.append(r)
        return out

    def wrench_of(self, thrust: list[float]) -> list[float]:
        """``B thrust`` [N, N m], each axis a sum over the thrusters in order from 0.0 (as :meth:`requested_for`)."""
        out = []
        for row in self._matrix_rows:
            r = 0.0
            for i in range(self.n):
                r += row[i] * thrust[i]
            out.append(r)
        return out

    def allocate(self, tau: np.ndarray) -> GeometryAllocation:
        """The thrusts for the asked wrench ``tau`` (6,) [N, N m]; non-finite components count as 0."""
        asked = [float(t) if k in self.actuated and math.isfinite(t) else 0.0 for k, t in enumerate(tau.tolist())]
        requested = np.array(self.requested_for(asked))
        over = (requested > self.high * (1 + _TOL)) | (requested < self.low * (1 + _TOL))
        edge = (requested >= self.high * (1 - _TOL)) | (requested <= self.low * (1 - _TOL))
        if not np.any(over):
            thrust = np.clip(requested, self.low, self.high)
            return GeometryAllocation(thrust, requested, edge, np.array(self.wrench_of(thrust.tolist())), np.ones(6))
        if self.clip:
            thrust = np.clip(requested, self.low, self.high)
        else:
            thrust = self.fit_by_priority(np.array(asked), requested)
        applied = np.array(self.wrench_of(thrust.tolist()))
        fraction = np.ones(6)
        for i in self.actuated:
            if abs(asked[i]) > 1e-12:
                fraction[i] = applied[i] / asked[i]
        return GeometryAllocation(thrust, requested, over | edge, applied, fraction)

    def fit_by_priority(self, asked: np.ndarray, requested: np.ndarray) -> np.ndarray:
        """Axis by axis the largest fraction of the asked component, the axes before it kept (module docstring).

        While axis k is maximised, every axis after it is kept between 0 and what it asks (an axis
        that asks nothing at 0): so the thrusts found for k leave each later axis a fraction in
        [0, 1], and no programme down the list is ever infeasible.
        """
        b = self.matrix
        n = self.n
        bounds = [*zip(self.low, self.high), (0.0, 1.0)]
        target = np.zeros(6)
        order = list(self.order)
        for pos, k in enumerate(order):
            fixed, later = order[:pos], order[pos + 1:]
            if abs(asked[k]) <= 1e-12:
                target[k] = 0.0
                continue
            eq_rows = [*fixed, *[j for j in later if abs(asked[j]) <= 1e-12]]
            a_eq = np.zeros((len(eq_rows) + 1, n + 1))
            a_eq[:-1, :n] = b[eq_rows]
            a_eq[-1, :n] = b[k]
            a_eq[-1, n] = -asked[k]
            b_eq = np.array([*target[eq_rows], 0.0])
            free = [j for j in later if abs(asked[j]) > 1e-12]
            a_ub = np.zeros((2 * len(free), n + 1))
            b_ub = np.zeros(2 * len(free))
            for r, j in enumerate(free):
                sign = 1.0 if asked[j] > 0 else -1.0
                a_ub[2 * r, :n], b_ub[2 * r] = sign * b[j], abs(asked[j])
                a_ub[2 * r + 1, :n] = -sign * b[j]
            cost = np.zeros(n + 1)
            cost[-1] = -1.0
            res = linprog(cost, A_ub=a_ub if free else None, b_ub=b_ub if free else None, A_eq=a_eq, b_eq=b_eq,
                          bounds=bounds, method="highs")
            alpha = min(1.0, max(0.0, float(res.x[-1]))) if res.status == 0 else 0.0
            # A hair below the optimum keeps the later programmes feasible despite round-off.
            target[k] = (alpha if alpha >= 1.0 - 1e-12 else max(0.0, alpha - 1e-12)) * asked[k]
        return self._nearest(target, requested)

    def _nearest(self, target: np.ndarray, requested: np.ndarray) -> np.ndarray:
        """The thrusts within limits that give ``target`` on the actuated axes, nearest the pseudo-inverse's.

        Nearest in the sum of absolute differences: a linear programme over (f, s), s >= |f - requested|,
        so the fitted wrench is met to the solver's tolerance (1e-9 relative), not approximately.
        """
        base: np.ndarray = self.pinv @ target
        clipped: np.ndarray = np.clip(base, self.low, self.high)
        if self.null.shape[1] == 0 or np.all((base >= self.low) & (base <= self.high)):
            return clipped
        n, rows = self.n, list(self.actuated)
        eye = np.eye(n)
        a_eq = np.hstack([self.matrix[rows], np.zeros((len(rows), n))])
        a_ub = np.vstack([np.hstack([eye, -eye]), np.hstack([-eye, -eye])])
        b_ub = np.concatenate([requested, -requested])
        cost = np.concatenate([np.zeros(n), np.ones(n)])
        bounds = [*zip(self.low, self.high), *[(0.0, None)] * n]
        res = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=target[rows], bounds=bounds, method="highs")
        if res.status != 0:
            return clipped
        fitted: np.ndarray = np.clip(np.asarray(res.x[:n]), self.low, self.high)
        return fitted
