"""Report figures (matplotlib, no display needed): a run like the thesis' Fig. 8.2, an identified segment."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from acrov_core.recording.timeseries import TimeSeries  # noqa: E402

__all__ = ["plot_run", "plot_segment_fit"]


def plot_run(ts: TimeSeries, path: str | Path, *, title: str = "") -> Path:
    """Depth and pitch against their references, thrusters 5 and 6 with their limits (Fig. 8.2).

    Depth in cm and pitch in degrees: this is a figure for people.
    """
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    t = ts.t_s
    ax = axes[0]
    ax.plot(t, 100 * ts.ref_depth_m, "k--", lw=1, label="reference")
    ax.plot(t, 100 * ts.depth_m, "b", lw=1.2, label="depth")
    ax.invert_yaxis()
    ax.set_ylabel("depth [cm]")
    ax.legend(loc="lower right")
    ax = axes[1]
    ax.plot(t, np.degrees(ts.ref_pitch_rad), "k--", lw=1, label="reference")
    ax.plot(t, np.degrees(ts.pitch_rad), "g", lw=1.2, label="pitch")
    ax.set_ylabel("pitch [deg]")
    ax.legend(loc="lower right")
    ax = axes[2]
    ax.plot(t, ts.thrust_n[:, 4], "r", lw=1, label="thruster 5 (front)")
    ax.plot(t, ts.thrust_n[:, 5], "m", lw=1, label="thruster 6 (rear)")
    for lim in (ts.thrust_limit_n, -ts.thrust_limit_n):
        ax.axhline(lim, color="gray", ls=":", lw=1)
    ax.set_ylabel("thrust [N]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="lower right")
    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_segment_fit(t_s: np.ndarray, measured: np.ndarray, model: np.ndarray, path: str | Path, *,
                     axis: str, title: str = "") -> Path:
    """A fitted segment of ``acrov identify``: measured and model output above, the residual below.

    Depth in cm and pitch in degrees (``axis`` "heave" or "pitch"); the inputs in m or rad.
    """
    scale, unit, name = (100.0, "cm", "depth") if axis == "heave" else (float(np.degrees(1.0)), "deg", "pitch")
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    ax = axes[0]
    ax.plot(t_s, scale * measured, "k.", ms=3, label=f"measured {name}")
    ax.plot(t_s, scale * model, "b", lw=1.2, label="model")
    if axis == "heave":
        ax.invert_yaxis()
    ax.set_ylabel(f"{name} [{unit}]")
    ax.legend(loc="best")
    ax = axes[1]
    ax.plot(t_s, scale * (measured - model), "r.", ms=3)
    ax.axhline(0.0, color="gray", lw=1)
    ax.set_ylabel(f"residual [{unit}]")
    ax.set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
