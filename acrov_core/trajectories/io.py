"""Trajectory files: CSV (``t_s,depth_m,pitch_rad``) and JSON, with errors that name the line."""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import ValidationError

from ..errors import error_message
from .interpolation import Interpolation
from .schema import (CSV_HEADER, MAX_NAME_LENGTH, MAX_POINTS, Trajectory, TrajectoryError, capped, loc_text,
                     relevant_errors)

__all__ = ["load_trajectory", "trajectory_from_csv"]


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
    for err in relevant_errors(exc):
        loc = tuple(err.get("loc", ()))
        msg = error_message(err)
        if len(loc) >= 2 and loc[0] == "points" and isinstance(loc[1], int) and loc[1] < len(lines):
            problems.append(f"line {lines[loc[1]]} ({loc_text(loc)}): {msg}")
        elif loc == ("points",) and msg.startswith("points["):
            index = int(msg[len("points["):msg.index("]")])
            problems.append(f"line {lines[index]}: {msg}" if index < len(lines) else msg)
        else:
            problems.append(f"{loc_text(loc)}: {msg}")
    return capped(problems)


def trajectory_from_csv(text: str, *, name: str, interpolation: Interpolation | str = Interpolation.smoothstep,
                        source: str | None = None) -> Trajectory:
    """Parse CSV with the header exactly ``t_s,depth_m,pitch_rad`` (SI units, one point per line).

    Blank lines are skipped; spaces around values are allowed. Raises
    :class:`TrajectoryError` naming the line and what is wrong.
    """
    rows, lines = _parse_csv(text, source=source)
    data = {"name": name, "interpolation": interpolation,
            "points": [{"t_s": r[0], "depth_m": r[1], "pitch_rad": r[2]} for r in rows]}
    try:
        return Trajectory.model_validate(data)
    except ValidationError as exc:
        raise TrajectoryError(_csv_problems(exc, lines), source=source) from None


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
        return trajectory_from_csv(text, name=path.stem[:MAX_NAME_LENGTH] or "trajectory", source=str(path))
    return Trajectory.from_json(text, source=str(path))
