"""Depth and pitch trajectories: the one schema, its interpolation and its feasibility.

A :class:`Trajectory` is a name and a list of points ``{t_s, depth_m, pitch_rad}`` with t_s
strictly increasing from 0. The same pydantic schema is used by files (JSON or CSV), the
server and the client. Depth is that of the top of the hull (0 at the surface, positive
down, reference section 5), pitch is positive nose-up.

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

Feasibility
-----------
:func:`check_feasibility` samples the plan and computes the wrench the reduced earth-frame
model (eq. 3.13, roll 0) needs, tau_z = Mz z_dd + Dz z_d - (W - B) and
tau_theta = Iy theta_dd + Dtheta theta_d + W zG sin(theta), then the thrusts
F5 = (tau_z - tau_theta / L1) / 2 and F6 = (tau_z + tau_theta / L1) / 2 (positive down).
"""

from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Annotated, Iterator, Literal, Protocol

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator

from ..errors import UserError
from ..signals import Reference
from ..thrusters import ThrusterParams
from ..vehicle import VehicleParams

__all__ = [
    "MAX_POINTS",
    "MAX_DURATION_S",
    "MAX_NAME_LENGTH",
    "MAX_PROBLEMS",
    "CSV_HEADER",
    "POOL_DEPTH_M",
    "THROUGH_POINT_TOLERANCE",
    "SMOOTHSTEP_PEAK_RATE_FACTOR",
    "MAX_SCAN_LEVELS",
    "Interpolation",
    "TrajectoryPoint",
    "Trajectory",
    "PlanReference",
    "TrajectoryError",
    "ReferenceArrays",
    "describe_validation_error",
    "load_trajectory",
    "thesis_profile",
    "DamScanParams",
    "dam_scan",
    "Envelope",
    "Feasibility",
    "envelope",
    "check_feasibility",
]

#: Most points a trajectory may hold.
MAX_POINTS = 100_000
#: Longest trajectory [s] (a day: longer work is several plans; bounds what a request costs).
MAX_DURATION_S = 86_400.0
#: Longest name [characters].
MAX_NAME_LENGTH = 80
#: The one accepted CSV header.
CSV_HEADER = "t_s,depth_m,pitch_rad"
#: Depth of the thesis' test pool [m] (ch. 8.2).
POOL_DEPTH_M = 1.2
#: A point this close (m or rad) to its axis's straight piece is a through-point (smoothstep).
THROUGH_POINT_TOLERANCE = 1e-4

_HALF_PI = math.pi / 2
_FEASIBILITY_DT_S = 0.05
_MIN_SAMPLES_PER_INTERVAL = 16
_CHUNK = 400_000
#: Peak of s'(u) = 30 u^2 (1-u)^2 of the quintic smoothstep (at u = 1/2): peak rate / mean rate.
SMOOTHSTEP_PEAK_RATE_FACTOR = 15.0 / 8.0


class Interpolation(str, Enum):
    """How the points are joined: ``smoothstep`` (default) or monotone ``pchip``."""

    smoothstep = "smoothstep"
    pchip = "pchip"


class TrajectoryError(UserError, ValueError):
    """A trajectory that cannot be read or is invalid; ``problems`` lists each issue.

    It is both a :class:`~acrov_core.errors.UserError` (the CLI prints it) and a
    ``ValueError`` (the server answers 422 with its message).
    """

    def __init__(self, problems: list[str], *, source: str | None = None) -> None:
        self.problems = list(problems)
        prefix = f"{source}: " if source else ""
        super().__init__(prefix + "; ".join(self.problems))


def _loc_text(loc: tuple[object, ...]) -> str:
    """('points', 3, 't_s') -> 'points[3].t_s'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(root)"


#: Most problems listed in one error message (the rest are counted).
MAX_PROBLEMS = 10


def _capped(problems: list[str]) -> list[str]:
    if len(problems) <= MAX_PROBLEMS:
        return problems
    return problems[:MAX_PROBLEMS] + [f"and {len(problems) - MAX_PROBLEMS} more problems"]


def _relevant(exc: ValidationError) -> list[dict]:
    """The errors without pydantic's echo "at least 1 item after validation, not 0" of failed items."""
    errors = exc.errors()
    item_locs = {tuple(e["loc"][:1]) for e in errors if len(e["loc"]) > 1}
    return [e for e in errors if not (e["type"] == "too_short" and tuple(e["loc"]) in item_locs)]


def describe_validation_error(exc: ValidationError) -> list[str]:
    """One message per problem of a pydantic error, with the field as ``points[3].t_s``.

    At most :data:`MAX_PROBLEMS` are listed, then a count of the others.
    """
    problems = []
    for err in _relevant(exc):
        msg = str(err.get("msg", "invalid"))
        msg = msg.removeprefix("Value error, ")
        loc = tuple(err.get("loc", ()))
        # Our list validators already name the point (points[i].t_s) in the message.
        if loc == ("points",) and msg.startswith("points["):
            problems.append(msg)
        else:
            problems.append(f"{_loc_text(loc)}: {msg}")
    return _capped(problems)


Finite = Annotated[float, Field(allow_inf_nan=False)]


class TrajectoryPoint(BaseModel):
    """One point of a plan: time from the start [s], depth of the top of the hull [m], pitch [rad]."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    t_s: float = Field(ge=0.0, le=MAX_DURATION_S, allow_inf_nan=False, description="Time from the start [s]")
    depth_m: Finite = Field(description="Depth of the top of the hull [m], positive down, 0 at the surface")
    pitch_rad: float = Field(ge=-_HALF_PI, le=_HALF_PI, allow_inf_nan=False,
                             description="Pitch [rad], positive nose-up, within +-pi/2")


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
        self._c = [tuple(float(x) for x in col) for col in spline.c.T]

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

    def sample(self, t_s: np.ndarray | list[float] | float) -> ReferenceArrays:
        """The references at every time of ``t_s`` [s] (vectorised)."""
        x = np.asarray(t_s, dtype=float)
        z, zd, zdd = self.depth.sample(x)
        th, thd, thdd = self.pitch.sample(x)
        return ReferenceArrays(t_s=x, depth_m=z, pitch_rad=th, depth_rate_mps=zd, pitch_rate_radps=thd,
                               depth_acc_mps2=zdd, pitch_acc_radps2=thdd)


# --- the schema -------------------------------------------------------------------------

class Trajectory(BaseModel):
    """A depth-pitch plan: ``{"name", "points": [{"t_s", "depth_m", "pitch_rad"}], "interpolation"}``.

    Rules: 1 to :data:`MAX_POINTS` points; the first at t_s = 0, t_s strictly increasing and
    at most :data:`MAX_DURATION_S`; every value finite; pitch within +-pi/2; a non-empty name
    of at most :data:`MAX_NAME_LENGTH` characters without control characters.
    ``interpolation`` is ``"smoothstep"`` (default) or ``"pchip"`` (module docstring).
    Validation errors name the field (``points[3].t_s``) and the rule.

    Treat instances as immutable: the interpolator is built once, on first use.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, max_length=MAX_NAME_LENGTH, description="Short name of the plan")
    points: tuple[TrajectoryPoint, ...] = Field(min_length=1, max_length=MAX_POINTS,
                                                description="Points, t_s strictly increasing from 0")
    interpolation: Interpolation = Field(Interpolation.smoothstep,
                                         description="'smoothstep' (default) or 'pchip' for dense point sets")

    _plan: PlanReference | None = PrivateAttr(default=None)

    @field_validator("name")
    @classmethod
    def _name_ok(cls, name: str) -> str:
        name = name.strip()
        if not name:
            raise ValueError("must not be blank")
        if any(ord(ch) < 32 or ord(ch) == 127 for ch in name):
            raise ValueError("must not contain control characters (newlines, tabs)")
        return name

    @field_validator("points")
    @classmethod
    def _times_ok(cls, points: tuple[TrajectoryPoint, ...]) -> tuple[TrajectoryPoint, ...]:
        if points[0].t_s != 0.0:
            raise ValueError(f"points[0].t_s must be 0 (a trajectory starts at t = 0 s), got {points[0].t_s:g}")
        for i in range(1, len(points)):
            if not points[i].t_s > points[i - 1].t_s:
                raise ValueError(
                    f"points[{i}].t_s = {points[i].t_s:g} s must be greater than points[{i - 1}].t_s = "
                    f"{points[i - 1].t_s:g} s (t_s strictly increasing)"
                )
        return points

    # --- construction from files ---------------------------------------------------------
    @classmethod
    def validated(cls, data: object, *, source: str | None = None) -> "Trajectory":
        """Validate a mapping, raising :class:`TrajectoryError` with ``points[i].field`` messages."""
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise TrajectoryError(describe_validation_error(exc), source=source) from None

    @classmethod
    def from_json(cls, text: str | bytes, *, source: str | None = None) -> "Trajectory":
        """Parse the JSON schema; raises :class:`TrajectoryError`."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise TrajectoryError([f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"],
                                  source=source) from None
        return cls.validated(data, source=source)

    @classmethod
    def from_csv(cls, text: str, *, name: str, interpolation: Interpolation | str = Interpolation.smoothstep,
                 source: str | None = None) -> "Trajectory":
        """Parse CSV with the header exactly ``t_s,depth_m,pitch_rad`` (SI units, one point per line).

        Blank lines are skipped; spaces around values are allowed. Raises
        :class:`TrajectoryError` naming the line and what is wrong.
        """
        rows, lines = _parse_csv(text, source=source)
        data = {"name": name, "interpolation": interpolation,
                "points": [{"t_s": r[0], "depth_m": r[1], "pitch_rad": r[2]} for r in rows]}
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise TrajectoryError(_csv_problems(exc, lines), source=source) from None

    @classmethod
    def from_file(cls, path: str | Path) -> "Trajectory":
        """Load a ``.csv`` (name = the file's stem) or ``.json`` file; raises :class:`TrajectoryError`."""
        return load_trajectory(path)

    def to_csv(self) -> str:
        """The points as CSV (header ``t_s,depth_m,pitch_rad``; values round-trip exactly)."""
        lines = [CSV_HEADER]
        lines += [f"{p.t_s!r},{p.depth_m!r},{p.pitch_rad!r}" for p in self.points]
        return "\n".join(lines) + "\n"

    def to_json(self) -> str:
        """The schema as JSON text."""
        return self.model_dump_json()

    def save(self, path: str | Path) -> None:
        """Write to ``.csv`` (points only) or ``.json`` (everything) by the file's suffix."""
        path = Path(path)
        path.write_text(self.to_csv() if path.suffix.lower() == ".csv" else self.to_json() + "\n")

    # --- evaluation -----------------------------------------------------------------------
    @property
    def duration_s(self) -> float:
        """Time of the last point [s]."""
        return self.points[-1].t_s

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The points as arrays (t_s [s], depth_m [m], pitch_rad [rad])."""
        a = np.array([(p.t_s, p.depth_m, p.pitch_rad) for p in self.points], dtype=float).reshape(-1, 3)
        return a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy()

    def plan_reference(self) -> PlanReference:
        """The interpolation of the points (built once, on first use)."""
        if self._plan is None:
            self._plan = PlanReference(*self.arrays(), self.interpolation)
        return self._plan

    def breakpoints_s(self, axis: Literal["depth", "pitch"]) -> list[float]:
        """Times [s] the axis passes exactly through a point with zero rate (smoothstep) or all points (pchip)."""
        plan = self.plan_reference()
        return (plan.depth if axis == "depth" else plan.pitch).breakpoints_t()

    def reference(self, t_s: float) -> Reference:
        """The reference at ``t_s`` [s] with rates and accelerations (fast scalar path)."""
        return self.plan_reference().reference(t_s)

    def sample(self, t_s: np.ndarray | list[float] | float) -> ReferenceArrays:
        """The references at every time of ``t_s`` [s] (vectorised)."""
        return self.plan_reference().sample(t_s)


def _parse_csv(text: str, *, source: str | None) -> tuple[list[tuple[float, float, float]], list[int]]:
    """Rows of floats and their 1-based line numbers; raises :class:`TrajectoryError`."""
    text = text.removeprefix("\ufeff")
    rows: list[tuple[float, float, float]] = []
    line_numbers: list[int] = []
    header_seen = False
    names = CSV_HEADER.split(",")
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        cells = [c.strip() for c in line.split(",")]
        if not header_seen:
            if cells != names:
                raise TrajectoryError([f"line {number}: the header must be exactly '{CSV_HEADER}', got '{line[:80]}'"],
                                      source=source)
            header_seen = True
            continue
        if len(cells) != 3:
            raise TrajectoryError([f"line {number}: expected 3 values ({CSV_HEADER}), got {len(cells)}"],
                                  source=source)
        values = []
        for col, cell in zip(names, cells):
            try:
                value = float(cell)
            except ValueError:
                raise TrajectoryError([f"line {number}: {col} '{cell[:40]}' is not a number"], source=source) from None
            if not math.isfinite(value):
                raise TrajectoryError([f"line {number}: {col} must be a finite number, got '{cell}'"], source=source)
            values.append(value)
        rows.append((values[0], values[1], values[2]))
        line_numbers.append(number)
        if len(rows) > MAX_POINTS:
            raise TrajectoryError([f"line {number}: more than {MAX_POINTS} points"], source=source)
    if not header_seen:
        raise TrajectoryError([f"empty file: expected the header '{CSV_HEADER}' and at least one point"], source=source)
    if not rows:
        raise TrajectoryError(["no points after the header: at least one point is needed"], source=source)
    return rows, line_numbers


def _csv_problems(exc: ValidationError, lines: list[int]) -> list[str]:
    """Validation problems with the CSV line of the point they concern."""
    problems = []
    for err in _relevant(exc):
        loc = tuple(err.get("loc", ()))
        msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
        if len(loc) >= 2 and loc[0] == "points" and isinstance(loc[1], int) and loc[1] < len(lines):
            problems.append(f"line {lines[loc[1]]} ({_loc_text(loc)}): {msg}")
        elif loc == ("points",) and msg.startswith("points["):
            index = int(msg[len("points["):msg.index("]")])
            problems.append(f"line {lines[index]}: {msg}" if index < len(lines) else msg)
        else:
            problems.append(f"{_loc_text(loc)}: {msg}")
    return _capped(problems)


def load_trajectory(path: str | Path) -> Trajectory:
    """Read a trajectory file: ``.csv`` (name = the stem) or ``.json``.

    Raises
    ------
    TrajectoryError
        Unreadable, malformed or invalid; the message starts with the path.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise TrajectoryError([f"cannot read the file ({getattr(exc, 'strerror', None) or exc})"],
                              source=str(path)) from None
    if path.suffix.lower() == ".csv":
        return Trajectory.from_csv(text, name=path.stem[:MAX_NAME_LENGTH] or "trajectory", source=str(path))
    return Trajectory.from_json(text, source=str(path))


# --- the thesis profile and the dam scan ------------------------------------------------

def thesis_profile(duration_s: float = 180.0) -> Trajectory:
    """The reference trajectory of the thesis' experiments (ch. 8.2), smoothed (our decision).

    Depth: 0 -> 0.4 m over 0..15 s, 0.4 -> 0.6 m over 45..60 s, 0.6 -> 0.5 m over 100..115 s.
    Pitch: 0 -> 5 deg over 20..25 s, 5 -> 0 deg over 55..60 s, 0 -> -5 deg over 100..115 s.
    Held until ``duration_s`` (default 180 s). The points are the thesis' plain ramps; with
    smoothstep each ramp becomes one smoothed ramp per axis (the 55 s point lies on the depth
    ramp, so depth is not stopped there).
    """
    if not duration_s > 115.0:
        raise ValueError(f"duration_s must be longer than the profile's last change at 115 s, got {duration_s}")
    d5 = math.radians(5.0)
    depth_at_55 = 0.4 + 0.2 * (55.0 - 45.0) / 15.0  # on the straight 45..60 s ramp
    rows = [
        (0.0, 0.0, 0.0), (15.0, 0.4, 0.0), (20.0, 0.4, 0.0), (25.0, 0.4, d5), (45.0, 0.4, d5),
        (55.0, depth_at_55, d5), (60.0, 0.6, 0.0), (100.0, 0.6, 0.0), (115.0, 0.5, -d5), (duration_s, 0.5, -d5),
    ]
    return Trajectory(name="thesis profile (ch. 8.2)",
                      points=tuple(TrajectoryPoint(t_s=t, depth_m=z, pitch_rad=th) for t, z, th in rows))


#: Most depth levels of a dam scan (keeps the point count far below MAX_POINTS).
MAX_SCAN_LEVELS = 10_000


class DamScanParams(BaseModel):
    """A vertical scan of a wall at constant depth steps (ch. 1, Fig. 1.3).

    ``speed_mps`` is the *peak* depth rate of each move (the smoothstep's mean rate is 8/15
    of it): the peak is what the thrusters must deliver, so it is the number the feasibility
    check compares with the envelope.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    top_m: float = Field(0.2, ge=0.0, allow_inf_nan=False, description="First (shallowest) level [m]")
    bottom_m: float = Field(0.8, gt=0.0, allow_inf_nan=False, description="Last (deepest) level [m], reached exactly")
    step_m: float = Field(0.1, gt=0.0, allow_inf_nan=False, description="Depth step between levels [m]")
    speed_mps: float = Field(0.04, gt=0.0, le=10.0, allow_inf_nan=False, description="Peak depth rate of a move [m/s]")
    dwell_s: float = Field(10.0, ge=0.0, allow_inf_nan=False, description="Hold at each level [s]")
    pitch_rad: float = Field(0.0, ge=-_HALF_PI, le=_HALF_PI, allow_inf_nan=False,
                             description="Pitch held during the scan [rad]")
    pitch_rate_radps: float = Field(math.radians(2.0), gt=0.0, le=10.0, allow_inf_nan=False,
                                    description="Peak pitch rate of the moves to and from the scan pitch [rad/s]")
    return_to_surface: bool = Field(True, description="Ascend to depth 0 and pitch 0 after the last dwell")
    name: str = Field("dam scan", min_length=1, max_length=MAX_NAME_LENGTH)

    @model_validator(mode="after")
    def _levels_ok(self) -> "DamScanParams":
        if not self.top_m < self.bottom_m:
            raise ValueError(f"top_m ({self.top_m:g} m) must be shallower than bottom_m ({self.bottom_m:g} m)")
        n = (self.bottom_m - self.top_m) / self.step_m
        if n > MAX_SCAN_LEVELS:
            raise ValueError(f"{n:.0f} levels from top_m to bottom_m with step_m = {self.step_m:g} m: "
                             f"at most {MAX_SCAN_LEVELS}")
        return self

    def levels_m(self) -> list[float]:
        """Depths of the levels [m]: top, top + step, ..., and exactly bottom last."""
        n = math.ceil((self.bottom_m - self.top_m) / self.step_m - 1e-9)
        # Rounded to the nanometre so that 0.2 + 0.1 prints as 0.3.
        levels = [round(self.top_m + k * self.step_m, 9) for k in range(n)]
        levels = [z for z in levels if self.bottom_m - z > 1e-6]
        return levels + [self.bottom_m]


def _move_s(distance: float, peak_rate: float) -> float:
    """Duration of a smoothstep move of ``distance`` with the given peak rate."""
    return SMOOTHSTEP_PEAK_RATE_FACTOR * abs(distance) / peak_rate


def dam_scan(params: DamScanParams | None = None) -> Trajectory:
    """The plan of a dam scan: dive to ``top_m``, dwell, step down to ``bottom_m``, return.

    From the surface (depth 0, level) the vehicle dives to ``top_m`` while pitching to
    ``pitch_rad`` (the move lasts as long as the slower of the two at their peak rates), then
    dwells ``dwell_s``; it then steps down by ``step_m`` at a peak rate of ``speed_mps``,
    dwelling at each level; the last level is exactly ``bottom_m`` (a shorter last step if
    needed). With ``return_to_surface`` it then ascends to depth 0 at the same peak rate
    while pitching back to 0, and the plan ends there; otherwise it ends after the last dwell.
    Raises ``ValueError`` if the plan would be longer than :data:`MAX_DURATION_S`.
    """
    p = params or DamScanParams()
    rows: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)]
    t = 0.0

    def add(duration: float, depth: float, pitch: float) -> None:
        nonlocal t
        if duration > 0.0:
            t += duration
            rows.append((t, depth, pitch))

    levels = p.levels_m()
    add(max(_move_s(levels[0], p.speed_mps), _move_s(p.pitch_rad, p.pitch_rate_radps)), levels[0], p.pitch_rad)
    add(p.dwell_s, levels[0], p.pitch_rad)
    for prev, level in zip(levels, levels[1:]):
        add(_move_s(level - prev, p.speed_mps), level, p.pitch_rad)
        add(p.dwell_s, level, p.pitch_rad)
    if p.return_to_surface:
        add(max(_move_s(levels[-1], p.speed_mps), _move_s(p.pitch_rad, p.pitch_rate_radps)), 0.0, 0.0)
    if t > MAX_DURATION_S:
        raise ValueError(f"the scan lasts {t:.0f} s, more than the {MAX_DURATION_S:.0f} s a plan may last")
    return Trajectory(name=p.name, points=tuple(TrajectoryPoint(t_s=a, depth_m=b, pitch_rad=c) for a, b, c in rows))


# --- feasibility --------------------------------------------------------------------------

class Envelope(BaseModel):
    """What the vertical thrusters allow, from the reduced model (SI units).

    ``max_descent_rate_mps`` = (2 limit + (W - B)) / Dz and ``max_ascent_rate_mps`` =
    (2 limit - (W - B)) / Dz are steady rates at zero pitch; ``max_pitch_rad`` is the largest
    steady pitch with the depth held: asin(L1 (2 limit - |W - B|) / (W zG)).
    """

    limit_n: float
    floatability_n: float
    hold_thrust_n: float = Field(description="Each vertical thruster's share of holding depth, -(W-B)/2 [N]")
    max_descent_rate_mps: float
    max_ascent_rate_mps: float
    max_pitch_rad: float
    depth_min_m: float
    depth_max_m: float


class Feasibility(BaseModel):
    """The verdict of :func:`check_feasibility`: refuse if ``ok`` is False.

    ``peak_thrust_n`` is the largest |F5|, |F6| the plan needs and ``peak_thrust_t_s`` when.
    """

    ok: bool
    errors: list[str]
    warnings: list[str]
    envelope: Envelope
    peak_thrust_n: tuple[float, float]
    peak_thrust_t_s: tuple[float, float]


def envelope(vehicle: VehicleParams, thrusters: ThrusterParams, *, depth_min_m: float = 0.0,
             depth_max_m: float | None = None) -> Envelope:
    """The vehicle's steady envelope (rates, pitch) for the vertical pair; see :class:`Envelope`."""
    limit, fl = thrusters.limit_n, vehicle.floatability_n
    dz = vehicle.damping_heave_nspm
    wzg = vehicle.righting_moment_nm
    descent = (2.0 * limit + fl) / dz if dz > 0 else math.inf
    ascent = (2.0 * limit - fl) / dz if dz > 0 else math.inf
    room = max(0.0, 2.0 * limit - abs(fl))
    ratio = thrusters.l1_m * room / wzg if wzg > 0 else 1.0
    return Envelope(
        limit_n=limit,
        floatability_n=fl,
        hold_thrust_n=-fl / 2.0,
        max_descent_rate_mps=max(0.0, descent),
        max_ascent_rate_mps=max(0.0, ascent),
        max_pitch_rad=math.asin(min(1.0, ratio)),
        depth_min_m=depth_min_m,
        depth_max_m=POOL_DEPTH_M - vehicle.hull_height_m if depth_max_m is None else depth_max_m,
    )


def _sample_times(t: np.ndarray, dt: float) -> Iterator[np.ndarray]:
    """Times covering every interval at ``dt`` (at least 16 per interval), in chunks."""
    if len(t) == 1:
        yield t.copy()
        return
    h = np.diff(t)
    counts = np.maximum(_MIN_SAMPLES_PER_INTERVAL, np.ceil(h / dt)).astype(np.int64)
    start = 0
    while start < len(h):
        stop, total = start, 0
        while stop < len(h) and (total == 0 or total + counts[stop] <= _CHUNK):
            total += counts[stop]
            stop += 1
        c = counts[start:stop]
        idx = np.repeat(np.arange(start, stop), c)
        offsets = np.arange(total) - np.repeat(np.cumsum(c) - c, c)
        chunk = t[idx] + h[idx] * offsets / np.repeat(c, c)
        if stop == len(h):
            chunk = np.append(chunk, t[-1])
        yield chunk
        start = stop


@dataclass
class _Worst:
    """The largest value of one criterion over the samples, when, and when first over a bound."""

    value: float = -math.inf
    t_s: float = 0.0
    first_over_s: float | None = None

    def update(self, t: np.ndarray, x: np.ndarray, bound: float) -> None:
        k = int(np.argmax(x))
        if x[k] > self.value:
            self.value, self.t_s = float(x[k]), float(t[k])
        if self.first_over_s is None:
            over = np.flatnonzero(x > bound)
            if over.size:
                self.first_over_s = float(t[over[0]])


def _signed(x: float, digits: int) -> str:
    """``x`` with a sign and ``digits`` decimals, without "-0.000"."""
    return f"{round(x, digits) + 0.0:+.{digits}f}"


def _state(ref: Reference) -> str:
    """The plan's state at one time, in the units an operator reads."""
    return (f"depth {ref.depth_m:.3f} m, depth rate {_signed(ref.depth_rate_mps, 3)} m/s, depth acceleration "
            f"{_signed(ref.depth_acc_mps2, 4)} m/s^2, pitch {_signed(math.degrees(ref.pitch_rad), 1)} deg, "
            f"pitch rate {_signed(math.degrees(ref.pitch_rate_radps), 2)} deg/s")


def check_feasibility(trajectory: Trajectory, *, vehicle: VehicleParams | None = None,
                      thrusters: ThrusterParams | None = None, depth_min_m: float = 0.0,
                      depth_max_m: float | None = None, warn_fraction: float = 0.85) -> Feasibility:
    """Whether the vertical thrusters can fly a plan, from the reduced model.

    The plan is sampled every 0.05 s (at least 16 samples between consecutive points); at
    each sample the needed tau_z, tau_theta and F5, F6 are computed (module docstring).

    Errors (the plan is refused, ``ok`` False):

    - a point's depth outside [``depth_min_m``, ``depth_max_m``] (default: the surface and
      the pool's 1.2 m minus the hull height); the interpolation never overshoots, so
      bounding the points bounds the whole plan;
    - the heave alone needs more than the pair gives, |tau_z| / 2 > limit (a descent or ascent
      too fast or too abrupt: the depth cannot follow whatever happens to pitch);
    - the pitch alone, with the depth only held, needs more than the thrusters give,
      |W - B| / 2 + |tau_theta| / (2 L1) > limit (e.g. a pitch beyond the steady envelope).

    Warnings (the plan is flown): each axis alone is within the envelope but both together
    need more than the limit on a thruster (transient saturation: depth or pitch lags, as the
    thesis' PID saturated thruster 6 diving nose-up, ch. 8.3), or a thruster needs more than
    ``warn_fraction`` of its limit.

    Parameters
    ----------
    trajectory : Trajectory
    vehicle : VehicleParams, optional
        Defaults to the nominal AC-ROV.
    thrusters : ThrusterParams, optional
        Defaults to the nominal thrusters (1.1 N, L1 = 0.06 m).
    depth_min_m, depth_max_m : float
        Depth bounds of every point [m]; ``depth_max_m`` defaults to 1.2 m minus the hull height.
    warn_fraction : float
        Fraction of the limit above which a thruster's need is warned about, in (0, 1].
    """
    vehicle = vehicle or VehicleParams()
    thrusters = thrusters or ThrusterParams()
    if not 0.0 < warn_fraction <= 1.0:
        raise ValueError(f"warn_fraction must be in (0, 1], got {warn_fraction}")
    env = envelope(vehicle, thrusters, depth_min_m=depth_min_m, depth_max_m=depth_max_m)
    errors: list[str] = []
    warnings: list[str] = []
    errors += _depth_bound_errors(trajectory, env, vehicle)

    limit, fl, l1 = env.limit_n, env.floatability_n, thrusters.l1_m
    if abs(fl) / 2.0 > limit:
        errors.append(f"the vertical thrusters cannot hold any depth: W-B = {fl:.2f} N needs {abs(fl) / 2:.2f} N "
                      f"on each, limit {limit:.2f} N")
    mz, dz = vehicle.mass_kg, vehicle.damping_heave_nspm
    iy, dth, wzg = vehicle.inertia_kgm2[1], vehicle.damping_pitch_nmsprad, vehicle.righting_moment_nm
    heave, pitch_alone = _Worst(), _Worst()
    thrust = (_Worst(), _Worst())
    tol = 1e-9
    t_points = trajectory.arrays()[0]
    for t in _sample_times(t_points, _FEASIBILITY_DT_S):
        r = trajectory.sample(t)
        tau_z = mz * r.depth_acc_mps2 + dz * r.depth_rate_mps - fl
        tau_th = iy * r.pitch_acc_radps2 + dth * r.pitch_rate_radps + wzg * np.sin(r.pitch_rad)
        heave.update(t, np.abs(tau_z) / 2.0, limit + tol)
        pitch_alone.update(t, abs(fl) / 2.0 + np.abs(tau_th) / (2.0 * l1), limit + tol)
        thrust[0].update(t, np.abs(0.5 * (tau_z - tau_th / l1)), limit + tol)
        thrust[1].update(t, np.abs(0.5 * (tau_z + tau_th / l1)), limit + tol)

    if heave.value > limit + tol:
        errors.append(_heave_error(trajectory, heave, env, thrusters, vehicle))
    if pitch_alone.value > limit + tol and abs(fl) / 2.0 <= limit:
        errors.append(_pitch_error(trajectory, pitch_alone, env, thrusters, vehicle))
    for k, worst in enumerate(thrust):
        number = 5 + k
        ref = trajectory.reference(worst.t_s)
        if worst.value > limit + tol:
            if not errors:
                warnings.append(
                    f"at t = {worst.t_s:.1f} s the plan needs {worst.value:.2f} N on thruster {number}, limit "
                    f"{limit:.2f} N (first over it at t = {worst.first_over_s:.1f} s; {_state(ref)}): each axis alone "
                    f"is within the envelope but together they saturate thruster {number}, so depth or pitch will lag"
                )
        elif worst.value > warn_fraction * limit:
            warnings.append(
                f"at t = {worst.t_s:.1f} s the plan needs {worst.value:.2f} N on thruster {number}, "
                f"{100 * worst.value / limit:.0f} % of its {limit:.2f} N limit ({_state(ref)}): little margin "
                f"left for disturbances"
            )
    return Feasibility(ok=not errors, errors=errors, warnings=warnings, envelope=env,
                       peak_thrust_n=(thrust[0].value, thrust[1].value),
                       peak_thrust_t_s=(thrust[0].t_s, thrust[1].t_s))


def _depth_bound_errors(trajectory: Trajectory, env: Envelope, vehicle: VehicleParams) -> list[str]:
    problems = []
    for i, p in enumerate(trajectory.points):
        if p.depth_m < env.depth_min_m:
            problems.append(f"points[{i}].depth_m = {p.depth_m:g} m (t = {p.t_s:g} s) is above the shallowest "
                            f"allowed depth {env.depth_min_m:g} m")
        elif p.depth_m > env.depth_max_m:
            problems.append(f"points[{i}].depth_m = {p.depth_m:g} m (t = {p.t_s:g} s) is below the deepest allowed "
                            f"depth {env.depth_max_m:.3f} m (pool {POOL_DEPTH_M:g} m minus the hull height "
                            f"{vehicle.hull_height_m:g} m unless set)")
    if len(problems) > 5:
        problems = problems[:5] + [f"and {len(problems) - 5} more points outside the depth limits"]
    return problems


def _worst_thruster(ref: Reference, vehicle: VehicleParams, thrusters: ThrusterParams) -> tuple[int, float]:
    """(number, |force| [N]) of the more loaded vertical thruster for one reference."""
    tau_z = (vehicle.mass_kg * ref.depth_acc_mps2 + vehicle.damping_heave_nspm * ref.depth_rate_mps
             - vehicle.floatability_n)
    tau_th = (vehicle.inertia_kgm2[1] * ref.pitch_acc_radps2 + vehicle.damping_pitch_nmsprad * ref.pitch_rate_radps
              + vehicle.righting_moment_nm * math.sin(ref.pitch_rad))
    f5 = abs(0.5 * (tau_z - tau_th / thrusters.l1_m))
    f6 = abs(0.5 * (tau_z + tau_th / thrusters.l1_m))
    return (5, f5) if f5 >= f6 else (6, f6)


def _heave_error(trajectory: Trajectory, worst: _Worst, env: Envelope, thrusters: ThrusterParams,
                 vehicle: VehicleParams) -> str:
    ref = trajectory.reference(worst.t_s)
    number, force = _worst_thruster(ref, vehicle, thrusters)
    rate = ref.depth_rate_mps
    if rate > env.max_descent_rate_mps:
        cause = (f"descent rate {rate:.3f} m/s exceeds the {env.max_descent_rate_mps:.3f} m/s the vertical "
                 f"thrusters allow at W-B = {env.floatability_n:.1f} N")
    elif -rate > env.max_ascent_rate_mps:
        cause = (f"ascent rate {-rate:.3f} m/s exceeds the {env.max_ascent_rate_mps:.3f} m/s the vertical "
                 f"thrusters allow at W-B = {env.floatability_n:.1f} N")
    else:
        cause = (f"depth acceleration {ref.depth_acc_mps2:+.4f} m/s^2 at a depth rate of {rate:+.3f} m/s needs a "
                 f"heave force of {2 * worst.value:.2f} N, the pair gives at most {2 * env.limit_n:.2f} N: "
                 f"make the move longer")
    return (f"at t = {worst.t_s:.1f} s the plan needs {force:.2f} N on thruster {number}, limit {env.limit_n:.2f} N "
            f"(first over it at t = {worst.first_over_s:.1f} s): {cause}")


def _pitch_error(trajectory: Trajectory, worst: _Worst, env: Envelope, thrusters: ThrusterParams,
                 vehicle: VehicleParams) -> str:
    ref = trajectory.reference(worst.t_s)
    number, force = _worst_thruster(ref, vehicle, thrusters)
    pitch = abs(ref.pitch_rad)
    if pitch > env.max_pitch_rad:
        cause = (f"pitch {math.degrees(ref.pitch_rad):+.1f} deg exceeds the {math.degrees(env.max_pitch_rad):.1f} deg "
                 f"the thrusters can hold at depth (L1 = {thrusters.l1_m:g} m, W zG = "
                 f"{vehicle.righting_moment_nm:g} N m, W-B = {env.floatability_n:.1f} N)")
    else:
        cause = (f"pitch rate {math.degrees(ref.pitch_rate_radps):+.2f} deg/s and acceleration "
                 f"{math.degrees(ref.pitch_acc_radps2):+.2f} deg/s^2 at {math.degrees(ref.pitch_rad):+.1f} deg need "
                 f"more pitch moment than the thrusters give with the depth held: make the move longer")
    return (f"at t = {worst.t_s:.1f} s the plan needs {force:.2f} N on thruster {number}, limit {env.limit_n:.2f} N "
            f"(first over it at t = {worst.first_over_s:.1f} s): {cause}")
