"""Thrusters as data: each thruster's mount, axis, limits and thrust curve (``[[thrusters.units]]``).

A plant file describes any mini ROV's thrusters as a list of units, in the body frame of
the simulator (x forward, y starboard, z down, origin at the centre of buoyancy)::

    [[thrusters.units]]
    name = "front-right vertical"
    position_m = [0.12, 0.218, 0.01]
    axis = [0.0, 0.0, 1.0]          # a positive force pushes the vehicle this way (unit vector)
    limit_forward_n = 30.4          # > 0
    limit_reverse_n = -30.4         # < 0
    curve = { polynomial = [0.0, 8.9, 0.0, 176.0, ...] }   # optional: force [N] of input in [-1, 1]

A unit's column of the geometry matrix ``B`` (``tau = B f``, rows surge, sway, heave, roll,
pitch, yaw: :data:`WRENCH_AXES`) is ``[axis; position x axis]``. The characteristic that is
the same for every unit (dead zone, hysteresis, lag, per-unit gains) stays in
:class:`~acrov_core.plant.thrusters.ThrusterParams`.

The AC-ROV's six thrusters (thesis eq. 7.4) written this way are recognised
(:func:`acrov_layout`): their allocation is separable (the vertical pair apart from the
horizontal four) and keeps its closed form, which is the exact solution of the priority
problem for that geometry (``docs/simulator.md``).
"""

from __future__ import annotations

import functools
import math
from typing import Annotated, Literal, NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["WRENCH_AXES", "WrenchAxis", "ThrustCurve", "ThrusterUnit", "geometry_matrix", "AcrovLayout",
           "acrov_layout", "acrov_units", "EquivalentPair", "equivalent_pair", "axis_reach",
           "vertical_groups"]

#: The rows of the geometry matrix: forces [N] then moments [N m], body frame.
WRENCH_AXES: tuple[str, ...] = ("surge", "sway", "heave", "roll", "pitch", "yaw")
WrenchAxis = Literal["surge", "sway", "heave", "roll", "pitch", "yaw"]

Coordinate = Annotated[float, Field(ge=-5.0, le=5.0, allow_inf_nan=False)]
Component = Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]

#: Inputs at which a polynomial curve is checked for monotonicity and inverted.
_CURVE_SAMPLES = 2001
_C = math.cos(math.pi / 4)
_S = math.sin(math.pi / 4)


class ThrustCurve(BaseModel):
    """Force [N] as a function of the normalised input u in [-1, 1]: a polynomial or a table.

    ``polynomial`` holds the coefficients in ascending powers (``[a0, a1, a2, ...]``: F = a0 +
    a1 u + a2 u^2 + ...); ``input`` and ``force_n`` a table, linearly interpolated. Either way
    the curve must be monotonic non-decreasing on [-1, 1] (a controller inverts it).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    polynomial: tuple[Finite, ...] | None = Field(None, max_length=16,
                                                   description="Coefficients of F(u) [N], ascending powers of u")
    input: tuple[Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)], ...] | None = Field(
        None, max_length=400, description="Table: normalised inputs in [-1, 1], increasing")
    force_n: tuple[Finite, ...] | None = Field(None, max_length=400, description="Table: the force at each input [N]")

    @model_validator(mode="after")
    def _one_monotonic_curve(self) -> "ThrustCurve":
        table = self.input is not None or self.force_n is not None
        if (self.polynomial is None) == (not table):
            raise ValueError("a curve is either 'polynomial' or the table 'input' with 'force_n'")
        if table:
            if self.input is None or self.force_n is None or len(self.input) != len(self.force_n):
                raise ValueError("a table curve needs 'input' and 'force_n' of the same length")
            if len(self.input) < 2 or any(b <= a for a, b in zip(self.input, self.input[1:])):
                raise ValueError("the table's 'input' must increase strictly (at least 2 points)")
            if any(b < a for a, b in zip(self.force_n, self.force_n[1:])):
                raise ValueError("force_n: the curve is not monotonic (the force must not decrease as the input grows)")
        else:
            if not self.polynomial:
                raise ValueError("polynomial: give at least one coefficient")
            f = self._samples()[1]
            if np.any(np.diff(f) < -1e-9 * max(1.0, float(np.max(np.abs(f))))):
                raise ValueError("polynomial: the curve is not monotonic on [-1, 1] (the force must not decrease "
                                 "as the input grows)")
        return self

    def _samples(self) -> tuple[np.ndarray, np.ndarray]:
        if self.polynomial is not None:
            u = np.linspace(-1.0, 1.0, _CURVE_SAMPLES)
            return u, np.polynomial.polynomial.polyval(u, self.polynomial)
        return np.asarray(self.input, dtype=float), np.asarray(self.force_n, dtype=float)

    def force(self, u: float) -> float:
        """F(u) [N] for a normalised input, clipped to [-1, 1]."""
        u = max(-1.0, min(1.0, u))
        if self.polynomial is not None:
            return float(np.polynomial.polynomial.polyval(u, self.polynomial))
        return float(np.interp(u, *self._samples()))

    def input_for(self, force_n: float) -> float:
        """The normalised input that gives ``force_n`` [N] (the curve inverted; saturates at +-1)."""
        u, f = self._samples()
        return float(np.interp(force_n, f, u))

    @property
    def reach_n(self) -> tuple[float, float]:
        """(F(-1), F(1)) [N]: the curve's reverse and forward extremes."""
        return self.force(-1.0), self.force(1.0)


class ThrusterUnit(BaseModel):
    """One thruster: where it is, which way it pushes, its limits and (optionally) its thrust curve."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field("", max_length=64, description="Shown beside its bar in the console")
    position_m: tuple[Coordinate, Coordinate, Coordinate] = Field(
        description="Body-frame position from the centre of buoyancy [m] (x forward, y starboard, z down)")
    axis: tuple[Component, Component, Component] = Field(
        description="Unit vector along which a positive force pushes the vehicle (body frame)")
    limit_forward_n: float | None = Field(None, gt=0, le=1000, allow_inf_nan=False,
                                          description="Largest positive force [N] (> 0; default: the curve's F(1))")
    limit_reverse_n: float | None = Field(None, lt=0, ge=-1000, allow_inf_nan=False,
                                          description="Largest negative force [N] (< 0; default: the curve's F(-1))")
    curve: ThrustCurve | None = Field(None, description="Force of the normalised input, for the link to the ESCs")

    @model_validator(mode="after")
    def _axis_and_limits(self) -> "ThrusterUnit":
        norm = math.sqrt(sum(a * a for a in self.axis))
        if norm < 1e-9:
            raise ValueError("axis: a thruster axis of zero length")
        if abs(norm - 1.0) > 1e-6:
            raise ValueError(f"axis: must be a unit vector, its length is {norm:.6g}")
        if self.curve is None and (self.limit_forward_n is None or self.limit_reverse_n is None):
            raise ValueError("limit_forward_n and limit_reverse_n are needed without a curve")
        if self.curve is not None:
            low, high = self.curve.reach_n
            if not (low < 0.0 < high):
                raise ValueError(f"curve: must give a negative force at -1 and a positive one at +1, "
                                 f"gives {low:.4g} and {high:.4g} N")
            if self.limit_forward_n is not None and self.limit_forward_n > high * (1 + 1e-9):
                raise ValueError(f"limit_forward_n: {self.limit_forward_n:g} N is beyond the curve's {high:.4g} N")
            if self.limit_reverse_n is not None and self.limit_reverse_n < low * (1 + 1e-9):
                raise ValueError(f"limit_reverse_n: {self.limit_reverse_n:g} N is beyond the curve's {low:.4g} N")
        return self

    @property
    def forward_n(self) -> float:
        """The positive limit [N]."""
        if self.limit_forward_n is not None:
            return self.limit_forward_n
        assert self.curve is not None  # the validator asks for one or the other
        return self.curve.reach_n[1]

    @property
    def reverse_n(self) -> float:
        """The negative limit [N] (a negative number)."""
        if self.limit_reverse_n is not None:
            return self.limit_reverse_n
        assert self.curve is not None
        return self.curve.reach_n[0]

    @property
    def moment_arm(self) -> tuple[float, float, float]:
        """position x axis: the moment [N m] of one newton."""
        (x, y, z), (a, b, c) = self.position_m, self.axis
        return (y * c - z * b, z * a - x * c, x * b - y * a)


def geometry_matrix(units: tuple[ThrusterUnit, ...]) -> np.ndarray:
    """The (6, n) matrix B with tau = B f: rows :data:`WRENCH_AXES`, one column per unit."""
    return np.array([[*u.axis, *u.moment_arm] for u in units], dtype=float).T.copy()


class AcrovLayout(NamedTuple):
    """The AC-ROV's six thrusters (eq. 7.4) as the legacy parameters describe them."""

    l1_m: float
    l2_m: float
    horizontal_mount_z_m: float
    vertical_mount_z_m: float
    limit_n: float


def acrov_units(layout: AcrovLayout) -> tuple[ThrusterUnit, ...]:
    """The six units of the AC-ROV's layout (thrusters 1-4 horizontal at 45 deg, 5 front and 6 rear vertical).

    Directions (c, s), (-c, s), (-c, s), (c, s) at the corners (+-L2/2, +-L2/2) reproduce eq.
    7.4's columns; 5 and 6 push down (+z) at x = +-L1.
    """
    h, zh, zv, lim = 0.5 * layout.l2_m, layout.horizontal_mount_z_m, layout.vertical_mount_z_m, layout.limit_n
    rows = [((h, -h, zh), (_C, _S, 0.0), "1 front-port"), ((-h, -h, zh), (-_C, _S, 0.0), "2 rear-port"),
            ((h, h, zh), (-_C, _S, 0.0), "3 front-starboard"), ((-h, h, zh), (_C, _S, 0.0), "4 rear-starboard"),
            ((layout.l1_m, 0.0, zv), (0.0, 0.0, 1.0), "5 front vertical"),
            ((-layout.l1_m, 0.0, zv), (0.0, 0.0, 1.0), "6 rear vertical")]
    return tuple(ThrusterUnit(name=name, position_m=p, axis=a, limit_forward_n=lim, limit_reverse_n=-lim)
                 for p, a, name in rows)


def _close(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all(abs(x - y) <= 1e-12 * max(1.0, abs(y)) for x, y in zip(a, b))


def acrov_layout(units: tuple[ThrusterUnit, ...]) -> AcrovLayout | None:
    """The AC-ROV's legacy parameters if ``units`` are its six thrusters (to 1e-12), else None.

    That geometry is separable: thrusters 5 and 6 alone make heave and pitch, 1-4 alone surge,
    sway and yaw, so its allocation keeps the closed form of eq. 7.4 (bit for bit today's).
    """
    if len(units) != 6 or any(u.curve is not None for u in units):
        return None
    lim = units[0].forward_n
    if any(u.forward_n != lim or u.reverse_n != -lim for u in units):
        return None
    l1, zv = units[4].position_m[0], units[4].position_m[2]
    h, zh = units[0].position_m[0], units[0].position_m[2]
    if l1 <= 0.0 or h <= 0.0:
        return None
    layout = AcrovLayout(l1_m=l1, l2_m=2.0 * h, horizontal_mount_z_m=zh, vertical_mount_z_m=zv, limit_n=lim)
    expected = acrov_units(layout)
    if all(_close(u.position_m, e.position_m) and _close(u.axis, e.axis) for u, e in zip(units, expected)):
        return layout
    return None


class EquivalentPair(NamedTuple):
    """The vertical pair that has the same heave and pitch reach as a geometry (roll and the rest held at 0).

    ``limit_n`` [N] is each of its two thrusters' limit (half the heave reach), ``l1_m`` [m]
    its lever arm (pitch reach over heave reach); ``heave_n`` and ``pitch_nm`` the reaches.
    """

    l1_m: float
    limit_n: float
    heave_n: float
    pitch_nm: float


def axis_reach(units: tuple[ThrusterUnit, ...], axis: int) -> float:
    """The largest |wrench| [N or N m] along one axis (index into :data:`WRENCH_AXES`) in both directions
    (the smaller of the two), the other actuated axes held at 0 (a linear programme)."""
    from scipy.optimize import linprog

    b = geometry_matrix(units)
    rows = [i for i in range(6) if i != axis and np.any(np.abs(b[i]) > 1e-12)]
    bounds = [(u.reverse_n, u.forward_n) for u in units]
    best = []
    for sign in (1.0, -1.0):
        res = linprog(-sign * b[axis], A_eq=b[rows] if rows else None, b_eq=np.zeros(len(rows)) if rows else None,
                      bounds=bounds, method="highs")
        best.append(max(0.0, -float(res.fun)) if res.status == 0 else 0.0)
    return min(best)


@functools.lru_cache(maxsize=64)
def equivalent_pair(units: tuple[ThrusterUnit, ...]) -> EquivalentPair:
    """The :class:`EquivalentPair` of a geometry (what the controllers' authority terms and feasibility use).

    Raises
    ------
    ValueError
        If the geometry cannot produce heave or pitch (with the other axes at 0).
    """
    heave = axis_reach(units, 2)
    pitch = axis_reach(units, 4)
    if heave <= 1e-9:
        raise ValueError("units: the geometry cannot produce heave (no thruster pushes along z without a moment "
                         "the others cannot cancel)")
    if pitch <= 1e-9:
        raise ValueError("units: the geometry cannot produce a pitch moment with no heave force")
    return EquivalentPair(l1_m=pitch / heave, limit_n=0.5 * heave, heave_n=heave, pitch_nm=pitch)


def vertical_groups(units: tuple[ThrusterUnit, ...]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Indices of the front and the rear vertical thrusters (axis mostly along z; x > 0 front, x < 0 rear).

    What the metrics sum into the vertical pair's two forces: thrusters 5 and 6 on the AC-ROV.
    """
    front = tuple(i for i, u in enumerate(units) if abs(u.axis[2]) > 0.7 and u.position_m[0] > 0)
    rear = tuple(i for i, u in enumerate(units) if abs(u.axis[2]) > 0.7 and u.position_m[0] < 0)
    return front, rear
