"""The thesis' controller comparison (ch. 8.7, Table 8.3, Figs. 8.23-8.25), reproduced in simulation.

Every controller runs on every scenario, in parallel over the cores; the results print beside
Table 8.3 and draw figures like Figs. 8.23 (positions), 8.24 (thruster forces) and 8.25 (the
adaptive estimates). By default every registered controller runs, in registry order; each
one's colour and plotted estimates are what its class declares (``colour``, ``estimates``).
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence, TextIO, overload

import numpy as np

from acrov_core.controllers.base import Estimate
from acrov_core.controllers.registry import controller_class, controller_names
from acrov_core.experiments.metrics_table import format_metrics
from acrov_core.errors import UserError
from acrov_core.jsonable import jsonable
from .metrics import RunMetrics
from .thesis_data import THESIS_TABLE_8_3, thesis_scenario
from acrov_core.recording.timeseries import TimeSeries

__all__ = ["vehicle_scenarios", 
    "DEFAULT_SCENARIOS",
    "DEFAULT_CONTROLLERS",
    "GridRun",
    "validate_grid",
    "run_grid",
    "format_comparison",
    "plot_comparison",
    "estimate_panels",
    "ProgressBar",
    "summaries",
]

DEFAULT_SCENARIOS = ("nominal", "buoyancy", "impacts")


class _RegisteredControllers(Sequence[str]):
    """The registered controllers' names in registry order, read at each use.

    A sequence rather than a tuple taken at import, so that a controller registered after
    this module was imported is among the defaults too.
    """

    @overload
    def __getitem__(self, index: int) -> str: ...

    @overload
    def __getitem__(self, index: slice) -> Sequence[str]: ...

    def __getitem__(self, index: int | slice) -> str | Sequence[str]:
        return tuple(controller_names())[index]

    def __len__(self) -> int:
        return len(controller_names())

    def __repr__(self) -> str:
        return repr(tuple(controller_names()))


#: Every registered controller, in registry order (the comparison's default).
DEFAULT_CONTROLLERS: Sequence[str] = _RegisteredControllers()


@dataclass
class GridRun:
    """One finished run of the grid: what ``acrov run --json`` prints, and its time series."""

    scenario: str
    controller: str
    summary: dict[str, Any]
    metrics: RunMetrics
    timeseries: TimeSeries
    wall_s: float


def validate_grid(scenarios: Sequence[str], controllers: Sequence[str], *, plant: str | None = None) -> None:
    """Raise UserError for an unknown scenario, controller or plant (before any process starts)."""
    from .scenarios import load_scenario

    if not scenarios:
        raise UserError("--scenarios needs at least one scenario")
    if not controllers:
        raise UserError("--controllers needs at least one controller")
    for c in controllers:
        controller_class(c)
    for s in scenarios:
        load_scenario(s, plant=plant)


def _run_one(scenario: str, controller: str, seed: int | None, plant: str | None = None) -> GridRun:
    """Worker: one scenario x controller (top level, so it pickles), on ``plant`` if given."""
    from .runner import run_scenario
    from .scenarios import load_scenario

    t0 = time.perf_counter()
    # A batch: the compiled plant's import pays for itself over a worker's runs.
    result = run_scenario(load_scenario(scenario, plant=plant), controller, seed=seed, engine="auto")
    return GridRun(scenario=result.scenario, controller=controller, summary=result.summary(),
                   metrics=result.metrics, timeseries=result.timeseries, wall_s=time.perf_counter() - t0)


def _clock(seconds: float) -> str:
    """``m:ss`` (or ``h:mm:ss``) of a duration [s]."""
    m, sec = divmod(int(round(seconds)), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class ProgressBar:
    """A one-line text progress bar on a stream (stderr), redrawn in place: done, rate, time left."""

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 30, enabled: bool = True) -> None:
        self.total, self.done, self.width = total, 0, width
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.t0 = time.perf_counter()

    def advance(self, label: str = "") -> None:
        self.done += 1
        if not self.enabled:
            return
        filled = int(round(self.width * self.done / max(1, self.total)))
        bar = "#" * filled + "-" * (self.width - filled)
        elapsed = time.perf_counter() - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else 0.0
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} {elapsed:5.1f} s, {rate:5.2f}/s, "
                          f"{_clock(left)} left {label:28s}")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def run_grid(scenarios: Sequence[str] = DEFAULT_SCENARIOS, controllers: Sequence[str] = DEFAULT_CONTROLLERS, *,
             seed: int | None = None, workers: int | None = None, progress: bool = True,
             stream: TextIO | None = None, plant: str | None = None) -> list[GridRun]:
    """Run every controller on every scenario over ``workers`` processes (default: the cores).

    ``plant`` (a plant name or file) replaces every scenario's plant (``--plant``).
    Returns the runs in grid order (scenario-major, controllers in the given order).
    """
    controllers = tuple(controllers)  # the registry as it is now, if the default
    validate_grid(scenarios, controllers, plant=plant)
    jobs = [(s, c) for s in scenarios for c in controllers]
    n = workers or os.cpu_count() or 1
    n = max(1, min(n, len(jobs)))
    bar = ProgressBar(len(jobs), stream=stream, enabled=progress)
    done: dict[tuple[str, str], GridRun] = {}
    if n == 1:
        for s, c in jobs:
            done[(s, c)] = _run_one(s, c, seed, plant)
            bar.advance(f"{s}/{c}")
    else:
        with ProcessPoolExecutor(max_workers=n) as pool:
            futures = {pool.submit(_run_one, s, c, seed, plant): (s, c) for s, c in jobs}
            for fut in as_completed(futures):
                s, c = futures[fut]
                done[(s, c)] = fut.result()
                bar.advance(f"{s}/{c}")
    return [done[j] for j in jobs]


def vehicle_scenarios(scenarios: Sequence[str], plant: str | None) -> list[str]:
    """Each scenario's own version for ``plant`` where one ships, else the scenario itself.

    ``acrov compare --plant bluerov2-heavy`` flies ``bluerov2-nominal``, ``bluerov2-buoyancy`` and
    ``bluerov2-impacts`` (the thesis' scenarios scaled to that vehicle: its payload, its impacts)
    rather than the AC-ROV's files with the plant swapped: a shipped scenario ``<anything>-S``
    whose ``plant`` is ``plant`` stands for ``S``. Only for another vehicle (a plant with
    ``[[thrusters.units]]`` that are not the AC-ROV's): the AC-ROV's plants keep the thesis' files.
    """
    if plant is None:
        return list(scenarios)
    import tomllib

    from .plant_files import load_plant
    from .data_folders import scenario_dirs

    if load_plant(plant).thrusters.units is None:
        return list(scenarios)

    own: dict[str, str] = {}
    for path in sorted({p.name: p for d in reversed(scenario_dirs()) for p in d.glob("*.toml")}.values()):
        try:
            declared = tomllib.loads(path.read_text()).get("plant")
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            continue
        if declared == plant and "-" in path.stem:
            own.setdefault(path.stem.split("-", 1)[1], path.stem)
    return [own.get(s, s) for s in scenarios]


def format_comparison(runs: Sequence[GridRun]) -> str:
    """Our table beside Table 8.3, one block per scenario (thesis columns where it has them)."""
    blocks = []
    for scenario in dict.fromkeys(r.scenario for r in runs):
        mine = {r.controller: r.metrics for r in runs if r.scenario == scenario}
        key = thesis_scenario(scenario)
        thesis_all = THESIS_TABLE_8_3[key] if key is not None else {}
        thesis = {f"thesis {c}": e for c, e in thesis_all.items() if c in mine}
        table = format_metrics(mine, thesis=thesis or None)
        blocks.append(f"== {scenario} ==\n{table}")
    return "\n\n".join(blocks)


def _figure(rows: int, height: float = 2.4) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, 1, figsize=(10, height * rows), sharex=True, squeeze=False)
    return fig, axes[:, 0]


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _plot_positions(runs: Sequence[GridRun], scenario: str, path: Path) -> Path:
    fig, (ax_z, ax_t) = _figure(2, 3.2)
    ref = runs[0].timeseries
    ax_z.plot(ref.t_s, 100 * ref.ref_depth_m, "k--", lw=1, label="reference")
    ax_t.plot(ref.t_s, np.degrees(ref.ref_pitch_rad), "k--", lw=1, label="reference")
    for r in runs:
        ts = r.timeseries
        col = controller_class(r.controller).colour
        ax_z.plot(ts.t_s, 100 * ts.depth_m, color=col, lw=1, label=r.controller)
        ax_t.plot(ts.t_s, np.degrees(ts.pitch_rad), color=col, lw=1, label=r.controller)
    for imp in ref.impacts:
        for ax in (ax_z, ax_t):
            ax.axvline(imp.t_s, color="gray", ls=":", lw=0.8)
    ax_z.invert_yaxis()
    ax_z.set_ylabel("depth [cm]")
    ax_t.set_ylabel("pitch [deg]")
    ax_t.set_xlabel("time [s]")
    ax_z.legend(loc="lower right", ncol=4, fontsize=8)
    ax_z.set_title(f"{scenario}: positions (cf. thesis Fig. 8.23)")
    return _save(fig, path)


def _plot_thrusters(runs: Sequence[GridRun], scenario: str, path: Path) -> Path:
    fig, axes = _figure(len(runs), 1.6)
    for ax, r in zip(axes, runs):
        ts = r.timeseries
        ax.plot(ts.t_s, ts.thrust_n[:, 4], "r", lw=0.8, label="F5 (front)")
        ax.plot(ts.t_s, ts.thrust_n[:, 5], "m", lw=0.8, label="F6 (rear)")
        for lim in (ts.thrust_limit_n, -ts.thrust_limit_n):
            ax.axhline(lim, color="gray", ls=":", lw=0.8)
        ax.set_ylabel(f"{r.controller}\n[N]", fontsize=8)
    axes[0].legend(loc="upper right", ncol=2, fontsize=8)
    axes[0].set_title(f"{scenario}: vertical thruster forces (cf. thesis Fig. 8.24)")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def estimate_panels(runs: Sequence[GridRun]) -> list[tuple[GridRun, Estimate]]:
    """The estimates figure's panels: each run's declared estimates that its time series recorded."""
    return [(r, e) for r in runs for e in controller_class(r.controller).estimates if e.key in r.timeseries.internals]


def _plot_estimates(runs: Sequence[GridRun], scenario: str, path: Path) -> Path | None:
    panels = estimate_panels(runs)
    if not panels:
        return None
    fig, axes = _figure(len(panels), 1.5)
    for ax, (r, e) in zip(axes, panels):
        ts = r.timeseries
        ax.plot(ts.t_s, e.scale * ts.internals[e.key], color=controller_class(r.controller).colour, lw=0.8)
        ax.set_ylabel(f"{r.controller}\n{e.label} [{e.unit}]", fontsize=7)
    axes[0].set_title(f"{scenario}: adaptive estimates and augmentation (cf. thesis Fig. 8.25)")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def plot_comparison(runs: Sequence[GridRun], out_dir: str | Path) -> list[Path]:
    """Write ``<scenario>-positions.png``, ``-thrusters.png`` and ``-estimates.png`` per scenario."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for scenario in dict.fromkeys(r.scenario for r in runs):
        sub = [r for r in runs if r.scenario == scenario]
        paths.append(_plot_positions(sub, scenario, out / f"{scenario}-positions.png"))
        paths.append(_plot_thrusters(sub, scenario, out / f"{scenario}-thrusters.png"))
        est = _plot_estimates(sub, scenario, out / f"{scenario}-estimates.png")
        if est is not None:
            paths.append(est)
    return paths


def summaries(runs: Sequence[GridRun]) -> list[dict[str, Any]]:
    """The per-run objects of ``acrov run --json``, in grid order."""
    return [r.summary for r in runs]
