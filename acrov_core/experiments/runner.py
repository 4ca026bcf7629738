"""The batch runner: a scenario, a controller and a seed in; time series and metrics out."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

from acrov_core.controllers.base import Controller
from acrov_core.controllers.registry import make_controller
from acrov_core.errors import UserError
from .metrics import RunMetrics, compute_metrics
from .scenarios import Scenario, load_scenario
from acrov_core.closed_loop.simulation import Engine, Simulation
from acrov_core.recording.timeseries import TimeSeries
from acrov_core.trajectories import Trajectory

__all__ = ["RunResult", "run_scenario", "build_simulation", "benchmark", "benchmarks", "compile_times"]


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


def build_simulation(scenario: Scenario | str, controller: str | Controller[Any] = "pid", *, seed: int | None = None,
                     gains: Mapping[str, Any] | None = None, record: bool = True,
                     engine: Engine = "python") -> tuple[Simulation, Trajectory]:
    """The :class:`Simulation` a scenario describes, ready to step (also used by the server)."""
    sc = _scenario(scenario)
    config = sc.config()
    if not isinstance(controller, Controller):  # the vehicle's default gains ([gains.<controller>]), then these
        gains = {**sc.gains.get(controller, {}), **dict(gains or {})}
    ctrl = controller if isinstance(controller, Controller) else make_controller(
        controller, gains, context=config.controller_context())
    trajectory = sc.build_trajectory()
    # The plan's own scalar path: Trajectory.reference looks the plan up in pydantic's private
    # attributes at every call; the values are the same.
    sim = Simulation(config, ctrl, reference=trajectory.plan_reference().reference, seed=sc.seed if seed is None else seed,
                     events=sc.events(), record=record, engine=engine)
    return sim, trajectory


def run_scenario(scenario: Scenario | str, controller: str | Controller[Any] = "pid", *, seed: int | None = None,
                 duration_s: float | None = None, gains: Mapping[str, Any] | None = None,
                 engine: Engine = "python") -> RunResult:
    """Run a scenario as fast as possible and compute its metrics.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario or the name of one in ``scenarios/``.
    controller : str or Controller[Any]
        A registered controller name (see ``controllers.registry``) or an instance.
    seed : int, optional
        Sensor-noise seed; defaults to the scenario's.
    duration_s : float, optional
        Run length [s]; defaults to the scenario's.
    gains : mapping, optional
        Partial gains over the controller's defaults.
    engine : {"auto", "compiled", "python"}
        The plant's integration (the same results; ``"python"``, the default, is the reference
        and imports no numba; batches pass ``"auto"``).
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


def benchmark(*, repeats: int = 5, duration_s: float = 180.0, controller: str = "pid", plant: str = "appendix-e",
              engine: Engine = "auto") -> dict[str, Any]:
    """Median wall and process-CPU time of a nominal run (no metrics, no files).

    The machine may be shared: the wall time then counts the other processes' share of the
    cores, the process CPU time (``time.process_time``) does not, so both are returned. The
    first run (building the controller's matrices, loading the compiled plant) is not timed.

    Parameters
    ----------
    repeats : int
        Timed runs; the medians are returned.
    duration_s : float
        Simulated time of each run [s].
    controller : str
        A registered controller.
    plant : str
        A plant name or file under the nominal scenario.
    engine : {"auto", "compiled", "python"}
        The plant's integration.

    Returns
    -------
    dict
        ``controller``, ``plant``, ``engine`` (the one used), ``sim_seconds``, ``wall_seconds``,
        ``cpu_seconds``, ``realtime_factor`` (wall) and ``cpu_realtime_factor`` (medians), and
        ``cpu_best_seconds`` / ``cpu_best_realtime_factor``: the fastest run's, the run's own
        cost with the least of the host's interference (a virtual machine's CPU time still
        grows when its neighbours load the host: the same run took 70-106 ms a minute apart).
    """
    return benchmarks([(controller, plant)], repeats=repeats, duration_s=duration_s, engine=engine)[0]


def benchmarks(cases: list[tuple[str, str]], *, repeats: int = 5, duration_s: float = 180.0,
               engine: Engine = "auto") -> list[dict[str, Any]]:
    """:func:`benchmark` of several (controller, plant) cases, their runs interleaved.

    Round ``k`` times run ``k`` of every case, so a slow spell of a shared machine (another
    job, the host) lands on one run of each case, not on all the runs of one: the medians stay
    comparable between cases. Each round starts one case further on, so that no case always
    runs first (PID on App. E did, and its median read below PID on pool's in five of seven
    benches; whether for its place is not known). Returns one dict per case, in the order given.
    """
    from .scenarios import load_scenario

    scenarios = [load_scenario("nominal", plant=plant) for _, plant in cases]
    engines: list[str] = []
    for (controller, _), scenario in zip(cases, scenarios):
        sim, _ = build_simulation(scenario, controller, engine=engine)
        sim.run(min(duration_s, 1.0))  # warm-up, untimed
        engines.append(sim.plant.engine)
    walls: list[list[float]] = [[] for _ in cases]
    cpus: list[list[float]] = [[] for _ in cases]
    for k in range(repeats):
        for j in range(len(cases)):
            i = (k + j) % len(cases)
            controller, scenario = cases[i][0], scenarios[i]
            sim, _ = build_simulation(scenario, controller, engine=engine)
            t0, c0 = time.perf_counter(), time.process_time()
            sim.run(duration_s)
            walls[i].append(time.perf_counter() - t0)
            cpus[i].append(time.process_time() - c0)
    out = []
    for (controller, plant), used, w, c in zip(cases, engines, walls, cpus):
        wall, cpu = sorted(w)[len(w) // 2], sorted(c)[len(c) // 2]
        out.append({"controller": controller, "plant": plant, "engine": used, "sim_seconds": duration_s,
                    "wall_seconds": wall, "cpu_seconds": cpu, "realtime_factor": duration_s / wall,
                    "cpu_realtime_factor": duration_s / max(cpu, 1e-9), "cpu_best_seconds": min(c),
                    "cpu_best_realtime_factor": duration_s / max(min(c), 1e-9)})
    return out


def compile_times() -> dict[str, float]:
    """Seconds to make the compiled engine ready in a fresh process: cold (empty cache) and warm.

    Each figure is a new interpreter's import of :mod:`acrov_core.closed_loop.compiled_plant` (numba's
    import included) and the controllers' compiled kernels (:func:`acrov_core.controllers.kernel.compiled`):
    first with an empty numba cache directory (the kernels compile), then with the cache that run
    left (they load).
    """
    import os
    import subprocess
    import sys
    import tempfile

    code = ("import time; t0 = time.perf_counter(); import acrov_core.closed_loop.compiled_plant; "
            "import acrov_core.controllers.registry; from acrov_core.controllers.kernel import compiled; compiled(); "
            "print(time.perf_counter() - t0)")
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="acrov-numba-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold_seconds", "warm_seconds"):
            done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
                                  timeout=600)
            out[label] = float(done.stdout.strip().splitlines()[-1])
    return out
