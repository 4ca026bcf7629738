"""The trajectory schema: points, plans and the messages that name what is wrong.

A :class:`Trajectory` is a name and a list of points ``{t_s, depth_m, pitch_rad}`` with t_s
strictly increasing from 0. The same pydantic schema is used by files (JSON or CSV), the
server and the client. Depth is that of the top of the hull (0 at the surface, positive
down, as in docs/metrics.md), pitch is positive nose-up.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator
from pydantic_core import ErrorDetails

from ..errors import UserError, error_location, error_message
from ..signals import Reference
from .interpolation import Interpolation, PlanReference, ReferenceArrays

__all__ = [
    "MAX_POINTS",
    "MAX_DURATION_S",
    "MAX_NAME_LENGTH",
    "MAX_PROBLEMS",
    "CSV_HEADER",
    "TrajectoryPoint",
    "Trajectory",
    "TrajectoryError",
    "describe_validation_error",
]

#: Most points a trajectory may hold.
MAX_POINTS = 100_000
#: Longest trajectory [s] (a day: longer work is several plans; bounds what a request costs).
MAX_DURATION_S = 86_400.0
#: Longest name [characters].
MAX_NAME_LENGTH = 80
#: The one accepted CSV header.
CSV_HEADER = "t_s,depth_m,pitch_rad"

_HALF_PI = math.pi / 2


class TrajectoryError(UserError, ValueError):
    """A trajectory that cannot be read or is invalid; ``problems`` lists each issue.

    It is both a :class:`~acrov_core.errors.UserError` (the CLI prints it) and a
    ``ValueError`` (the server answers 422 with its message).
    """

    def __init__(self, problems: list[str], *, source: str | None = None) -> None:
        self.problems = list(problems)
        prefix = f"{source}: " if source else ""
        super().__init__(prefix + "; ".join(self.problems))


def loc_text(loc: tuple[object, ...]) -> str:
    """('points', 3, 't_s') -> 'points[3].t_s'."""
    return error_location(loc, indexed=True)


#: Most problems listed in one error message (the rest are counted).
MAX_PROBLEMS = 10


def capped(problems: list[str]) -> list[str]:
    if len(problems) <= MAX_PROBLEMS:
        return problems
    return problems[:MAX_PROBLEMS] + [f"and {len(problems) - MAX_PROBLEMS} more problems"]


def relevant_errors(exc: ValidationError) -> list[ErrorDetails]:
    """The errors without pydantic's echo "at least 1 item after validation, not 0" of failed items."""
    errors = exc.errors()
    item_locs = {tuple(e["loc"][:1]) for e in errors if len(e["loc"]) > 1}
    return [e for e in errors if not (e["type"] == "too_short" and tuple(e["loc"]) in item_locs)]


def describe_validation_error(exc: ValidationError) -> list[str]:
    """One message per problem of a pydantic error, with the field as ``points[3].t_s``.

    At most :data:`MAX_PROBLEMS` are listed, then a count of the others.
    """
    problems = []
    for err in relevant_errors(exc):
        msg = error_message(err)
        loc = tuple(err.get("loc", ()))
        # Our list validators already name the point (points[i].t_s) in the message.
        if loc == ("points",) and msg.startswith("points["):
            problems.append(msg)
        else:
            problems.append(f"{loc_text(loc)}: {msg}")
    return capped(problems)


Finite = Annotated[float, Field(allow_inf_nan=False)]


class TrajectoryPoint(BaseModel):
    """One point of a plan: time from the start [s], depth of the top of the hull [m], pitch [rad]."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    t_s: float = Field(ge=0.0, le=MAX_DURATION_S, allow_inf_nan=False, description="Time from the start [s]")
    depth_m: Finite = Field(description="Depth of the top of the hull [m], positive down, 0 at the surface")
    pitch_rad: float = Field(ge=-_HALF_PI, le=_HALF_PI, allow_inf_nan=False,
                             description="Pitch [rad], positive nose-up, within +-pi/2")


class Trajectory(BaseModel):
    """A depth-pitch plan: ``{"name", "points": [{"t_s", "depth_m", "pitch_rad"}], "interpolation"}``.

    Rules: 1 to :data:`MAX_POINTS` points; the first at t_s = 0, t_s strictly increasing and
    at most :data:`MAX_DURATION_S`; every value finite; pitch within +-pi/2; a non-empty name
    of at most :data:`MAX_NAME_LENGTH` characters without control characters.
    ``interpolation`` is ``"smoothstep"`` (default) or ``"pchip"`` (:mod:`acrov_core.trajectories.interpolation`).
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
