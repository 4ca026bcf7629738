"""The batch runner: a scenario, a controller and a seed in; time series and metrics out."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

from .controllers.base import Controller
from .controllers.registry import make_controller
from .errors import UserError
from .metrics import RunMetrics, compute_metrics
from .scenarios import Scenario, load_scenario
from .simulation import Engine, Simulation
from .timeseries import TimeSeries
from .trajectories import Trajectory

__all__ = ["RunResult", "run_scenario", "build_simulation", "benchmark"]


@dataclass
class RunResult:
    """A finished run: its identity, time series and Table 8.3 metrics."""

    scenario: str
    controller: str
    seed: int
    duration_s: float
    timeseries: TimeSeries
    metrics: RunMetrics
    trajectory: Trajectory

    def summary(self) -> dict[str, Any]:
        """The object ``acrov run --json`` prints."""
        return {"scenario": self.scenario, "controller": self.controller, "seed": self.seed,
                "duration_s": self.duration_s, **self.metrics.model_dump(mode="json")}


def _scenario(scenario: Scenario | str) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def build_simulation(scenario: Scenario | str, controller: str | Controller = "pid", *, seed: int | None = None,
                     gains: Mapping[str, Any] | None = None, record: bool = True,
                     engine: Engine = "auto") -> tuple[Simulation, Trajectory]:
    """The :class:`Simulation` a scenario describes, ready to step (also used by the server)."""
    sc = _scenario(scenario)
    config = sc.config()
    ctrl = controller if isinstance(controller, Controller) else make_controller(
        controller, gains, context=config.controller_context())
    trajectory = sc.build_trajectory()
    sim = Simulation(config, ctrl, reference=trajectory.reference, seed=sc.seed if seed is None else seed,
                     events=sc.events(), record=record, engine=engine)
    return sim, trajectory


def run_scenario(scenario: Scenario | str, controller: str | Controller = "pid", *, seed: int | None = None,
                 duration_s: float | None = None, gains: Mapping[str, Any] | None = None,
                 engine: Engine = "auto") -> RunResult:
    """Run a scenario as fast as possible and compute its metrics.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario or the name of one in ``scenarios/``.
    controller : str or Controller
        A registered controller name (see ``controllers.registry``) or an instance.
    seed : int, optional
        Sensor-noise seed; defaults to the scenario's.
    duration_s : float, optional
        Run length [s]; defaults to the scenario's.
    gains : mapping, optional
        Partial gains over the controller's defaults.
    engine : {"auto", "compiled", "python"}
        The plant's integration (the same results; ``"python"`` is the reference).
    """
    sc = _scenario(scenario)
    duration = sc.duration_s if duration_s is None else duration_s
    if not duration > 0:
        raise UserError(f"--duration must be a positive number of seconds, got {duration}")
    sim, trajectory = build_simulation(sc, controller, seed=seed, gains=gains, engine=engine)
    ts = sim.run(duration)
    name = controller if isinstance(controller, str) else controller.name
    return RunResult(scenario=sc.name, controller=name, seed=sim.seed, duration_s=duration, timeseries=ts,
                     metrics=compute_metrics(ts), trajectory=trajectory)


def benchmark(*, repeats: int = 5, duration_s: float = 180.0) -> dict[str, float]:
    """Median wall time of a nominal PID run (no metrics, no files)."""
    walls = []
    for _ in range(repeats):
        sim, _ = build_simulation("nominal", "pid")
        t0 = time.perf_counter()
        sim.run(duration_s)
        walls.append(time.perf_counter() - t0)
    walls.sort()
    wall = walls[len(walls) // 2]
    return {"sim_seconds": duration_s, "wall_seconds": wall, "realtime_factor": duration_s / wall}
