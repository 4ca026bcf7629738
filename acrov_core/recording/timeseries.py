"""The time series of a run: one row per control period, as recorded by the simulation.

Its scalar columns and their CSV names are :mod:`acrov_core.recording.recorded_row`'s.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .recorded_row import COLUMNS, THRUSTER_COLUMNS, RecordedRow

__all__ = ["TimeSeries", "ImpactRecord"]


@dataclass(frozen=True, slots=True)
class ImpactRecord:
    """An impact applied during the run: a force pulse (earth frame)."""

    t_s: float
    force_n: float
    duration_s: float
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)

    @property
    def impulse_ns(self) -> float:
        return self.force_n * self.duration_s


@dataclass
class TimeSeries(RecordedRow[np.ndarray]):
    """Samples at each control period (the controller's rate).

    The scalar columns (``t_s``, ``depth_m``, ...) are those of :class:`RecordedRow`, one
    array each: ``depth_m`` etc. are the simulator's true values (depth = top of the hull),
    the ``*_meas`` columns what the controller saw. ``thrust_n`` is the actual force of
    each thruster [N] (vertical ones positive down), ``thrust_cmd_n`` the saturated
    command, ``saturated`` whether each command hit its limit.
    """

    thrust_n: np.ndarray
    thrust_cmd_n: np.ndarray
    saturated: np.ndarray
    internals: dict[str, np.ndarray] = field(default_factory=dict)
    impacts: list[ImpactRecord] = field(default_factory=list)
    thrust_limit_n: float = 1.1
    #: Columns of ``thrust_n`` that make the vertical pair's front and rear forces (summed): 5 and 6 on the AC-ROV.
    front_columns: tuple[int, ...] = (4,)
    rear_columns: tuple[int, ...] = (5,)

    @classmethod
    def from_scalars(cls, scalars: Sequence[np.ndarray], *, thrust_n: np.ndarray, thrust_cmd_n: np.ndarray,
                     saturated: np.ndarray, internals: dict[str, np.ndarray] | None = None,
                     impacts: list[ImpactRecord] | None = None, thrust_limit_n: float = 1.1) -> "TimeSeries":
        """A series from its scalar columns in :data:`~acrov_core.recording.recorded_row.COLUMNS` order, then the rest.

        Raises
        ------
        ValueError
            If ``scalars`` does not hold one array per column.
        """
        if len(scalars) != len(COLUMNS):
            raise ValueError(f"{len(scalars)} scalar columns, expected {len(COLUMNS)} ({', '.join(COLUMNS)})")
        # Any: typed as arrays, mypy would hold them against every keyword (impacts, thrust_limit_n, ...).
        named: dict[str, Any] = dict(zip(COLUMNS, scalars))
        return cls(**named, thrust_n=thrust_n, thrust_cmd_n=thrust_cmd_n, saturated=saturated,
                   internals={} if internals is None else internals, impacts=[] if impacts is None else impacts,
                   thrust_limit_n=thrust_limit_n)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def depth_error_m(self) -> np.ndarray:
        """Depth minus reference [m]."""
        result: np.ndarray = self.depth_m - self.ref_depth_m
        return result

    @property
    def pitch_error_rad(self) -> np.ndarray:
        """Pitch minus reference [rad]."""
        result: np.ndarray = self.pitch_rad - self.ref_pitch_rad
        return result

    def columns(self) -> dict[str, np.ndarray]:
        """Every column by its CSV name (units in the names)."""
        cols: dict[str, np.ndarray] = {name: getattr(self, name) for name in COLUMNS}
        for attribute, names in THRUSTER_COLUMNS.items():
            block = getattr(self, attribute)
            # A vehicle with more than six thrusters (plant files' [[thrusters.units]]) gets thrust7_n, ... after
            # the six named ones, so nothing is dropped (the readers still read the first six).
            extra = tuple(names[-1].replace("6", str(i + 1)) for i in range(len(names), block.shape[1]))
            for i, name in enumerate((*names, *extra)):
                cols[name] = block[:, i].astype(int) if attribute == "saturated" else block[:, i]  # 0/1 in CSV
        for key, values in self.internals.items():
            cols[key] = values
        return cols

    def to_csv(self, path: str | Path | None = None) -> str:
        """Write (and return) the series as CSV with a header of column names."""
        cols = self.columns()
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(cols.keys())
        arrays = list(cols.values())
        for row in zip(*arrays):
            writer.writerow(f"{v:.6g}" if isinstance(v, float | np.floating) else v for v in row)
        text = buf.getvalue()
        if path is not None:
            Path(path).write_text(text)
        return text
