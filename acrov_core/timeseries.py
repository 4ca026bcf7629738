"""The time series of a run: one row per control period, as recorded by the simulation."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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
class TimeSeries:
    """Samples at each control period (the controller's rate).

    ``depth_m`` etc. are the simulator's true values (depth = top of the hull); the
    ``*_meas`` columns are what the controller saw. ``thrust_n`` is the actual force of
    each thruster [N] (vertical ones positive down), ``thrust_cmd_n`` the saturated
    command, ``saturated`` whether each command hit its limit.
    """

    t_s: np.ndarray
    depth_m: np.ndarray
    pitch_rad: np.ndarray
    roll_rad: np.ndarray
    yaw_rad: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    depth_meas_m: np.ndarray
    pitch_meas_rad: np.ndarray
    depth_rate_est_mps: np.ndarray
    ref_depth_m: np.ndarray
    ref_pitch_rad: np.ndarray
    tau_z_n: np.ndarray
    tau_theta_nm: np.ndarray
    thrust_n: np.ndarray
    thrust_cmd_n: np.ndarray
    saturated: np.ndarray
    internals: dict[str, np.ndarray] = field(default_factory=dict)
    impacts: list[ImpactRecord] = field(default_factory=list)
    thrust_limit_n: float = 1.1

    _SCALARS = (
        "t_s", "depth_m", "pitch_rad", "roll_rad", "yaw_rad", "x_m", "y_m", "depth_meas_m",
        "pitch_meas_rad", "depth_rate_est_mps", "ref_depth_m", "ref_pitch_rad", "tau_z_n", "tau_theta_nm",
    )

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def depth_error_m(self) -> np.ndarray:
        """Depth minus reference [m]."""
        return self.depth_m - self.ref_depth_m

    @property
    def pitch_error_rad(self) -> np.ndarray:
        """Pitch minus reference [rad]."""
        return self.pitch_rad - self.ref_pitch_rad

    def columns(self) -> dict[str, np.ndarray]:
        """Every column by its CSV name (units in the names)."""
        cols: dict[str, np.ndarray] = {name: getattr(self, name) for name in self._SCALARS}
        for i in range(6):
            cols[f"thrust{i + 1}_n"] = self.thrust_n[:, i]
        for i in range(6):
            cols[f"thrust{i + 1}_cmd_n"] = self.thrust_cmd_n[:, i]
        for i in range(6):
            cols[f"saturated{i + 1}"] = self.saturated[:, i].astype(int)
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
