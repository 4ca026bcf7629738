"""Figures like the thesis' Figs. A.3-A.7 (matplotlib, no display; degrees at the figure only)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure  # noqa: E402
import numpy as np  # noqa: E402

from .runner import RollDiskRun  # noqa: E402

__all__ = ["plot_attitude", "plot_motors", "plot_roll_gyroscopic", "plot_roll_by_disk", "write_run_figures"]

_MOTORS = ("thruster 1", "thruster 2", "thruster 3", "thruster 4", "disk")


def _save(fig: Figure, path: Path, title: str) -> Path:
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_attitude(run: RollDiskRun, path: Path, *, title: str = "") -> Path:
    """Roll, pitch and yaw with the desired pitch and yaw (Fig. A.3)."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    t, att = run.t_s, np.degrees(run.attitude_rad)
    for i, (ax, label) in enumerate(zip(axes, ("roll", "pitch", "yaw"))):
        ax.plot(t, att[:, i], "b", lw=1.1, label=label)
        if i:
            ax.plot(t, np.degrees(run.reference_rad[:, i - 1]), "r:", lw=1.2, label="desired")
        ax.set_ylabel(f"{label} [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path, title)


def plot_motors(run: RollDiskRun, path: Path, *, speeds: bool, title: str = "") -> Path:
    """The five motors' torques (Fig. A.4) or speeds (Fig. A.5)."""
    data, unit = (run.speeds_radps, "speed [rad/s]") if speeds else (run.torques_nm * 1e3, "torque [mN m]")
    fig, axes = plt.subplots(5, 1, figsize=(8, 9), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(run.t_s, data[:, i], "b", lw=1.0)
        ax.set_ylabel(f"{_MOTORS[i]}\n{unit}", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path, title)


def plot_roll_gyroscopic(runs: Sequence[RollDiskRun], path: Path, *, title: str = "") -> Path:
    """Roll without and with the gyroscopic torques (Fig. A.7)."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for run in runs:
        style = "r:" if run.gyroscopic else "b"
        label = "with gyroscopic torques" if run.gyroscopic else "without gyroscopic torques"
        ax.plot(run.t_s, np.degrees(run.attitude_rad[:, 0]), style, lw=1.2, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("roll [deg]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    return _save(fig, path, title)


def plot_roll_by_disk(runs: Sequence[RollDiskRun], path: Path, *, title: str = "") -> Path:
    """Roll for each disk (Fig. A.6)."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for run in runs:
        ax.plot(run.t_s, np.degrees(run.attitude_rad[:, 0]), lw=1.1, label=f"{run.disk} disk")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("roll [deg]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    return _save(fig, path, title)


def write_run_figures(runs: Sequence[RollDiskRun], out_dir: Path) -> list[Path]:
    """Figs. A.3-A.5 of each run (suffixed by its gyroscopic setting when there are two), and A.7 for two."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for run in runs:
        tag = ("-gyro" if run.gyroscopic else "-nogyro") if len(runs) > 1 else ""
        title = f"{run.scenario}{' (gyroscopic torques)' if run.gyroscopic else ''}"
        written.append(plot_attitude(run, out_dir / f"attitude{tag}.png", title=title))
        written.append(plot_motors(run, out_dir / f"torques{tag}.png", speeds=False, title=title))
        written.append(plot_motors(run, out_dir / f"speeds{tag}.png", speeds=True, title=title))
    if len(runs) > 1:
        written.append(plot_roll_gyroscopic(runs, out_dir / "roll-gyroscopic.png", title=runs[0].scenario))
    return written
