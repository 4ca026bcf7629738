"""Where a campaign's time goes besides the closed loop, and whether one call over many runs would pay (issue 35, item 3).

Three measurements, each printed with its figures:

1. **Per run, by phase**, on the thesis-uncertainty campaign's own runs (the first ``--runs`` of
   its plan after two untimed warm-up runs, in this process, process CPU time): the task's
   pickling (what the process pool sends), applying the sample's values to the scenario,
   building the simulation (plant, controller design, plan), the loop's periods, the time
   series, the metrics and the row. What is not the loop is what a compiled loop leaves.
2. **The process pool's own cost per run**: ``--tasks`` no-op runs of the campaign's plan
   through two worker processes, one task a run with the scenario in each (as the executor did
   before), one a run without it, and in chunks of 8 with the scenario sent once by the pool's
   initializer (as it does now).
3. **Batches**: the plain compiled reference loop of ``benchmarks/reference_loop.py`` (12
   states, RK4 at 100 Hz, PID at 10 Hz, 180 s), ``--batch`` runs with different floatabilities
   as that many calls, and as one compiled call looping over the samples. This is the best case
   for a batch (no Python between runs at all): if one call does not beat one call a run here,
   batching our loop's runs into one call cannot pay by itself.

Run: ``nice -n 10 .venv/bin/python benchmarks/campaign_overhead.py [--runs 60] [--tasks 1002] [--batch 64]``.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from collections import defaultdict
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from acrov_core.campaigns.executor import RunTask, plan  # noqa: E402
from acrov_core.campaigns.spec import apply_values, base_scenario, load_spec  # noqa: E402
from acrov_core.experiments.scenarios import Scenario  # noqa: E402

SPEC = "thesis-uncertainty"
PHASES = ("pickle", "apply_values", "build_simulation", "loop", "timeseries", "metrics", "row")


def phases(runs: int) -> dict[str, Any]:
    """Process CPU per run of each phase [s], over the campaign's first ``runs`` runs."""
    from acrov_core.campaigns.executor import run_task
    from acrov_core.campaigns.results import metric_row
    from acrov_core.experiments.metrics import compute_metrics
    from acrov_core.experiments.runner import build_simulation

    spec = load_spec(SPEC)
    scenario = base_scenario(spec)
    tasks = plan(spec, scenario)
    kept = tuple(spec.metrics)
    for t in tasks[:2]:  # untimed: numba's import and the kernels' cache, once per worker
        run_task(scenario, t, kept)
    spent: dict[str, float] = defaultdict(float)
    by_controller: dict[str, list[float]] = defaultdict(list)
    clock = time.process_time
    for t in tasks[2:2 + runs]:
        marks = [clock()]
        sc, task, _ = pickle.loads(pickle.dumps((scenario, t, kept)))
        marks.append(clock())
        run = apply_values(sc, task.values)
        marks.append(clock())
        sim, _ = build_simulation(run, task.controller, seed=task.seed, engine="auto")
        marks.append(clock())
        for _ in range(int(round(run.duration_s / sim.period_s))):
            sim.step()
        marks.append(clock())
        ts = sim.timeseries()
        marks.append(clock())
        metrics = compute_metrics(ts)
        marks.append(clock())
        metric_row(metrics, kept)
        marks.append(clock())
        for name, a, b in zip(PHASES, marks, marks[1:]):
            spent[name] += b - a
        by_controller[task.controller].append(marks[-1] - marks[0])
    n = max(1, len(tasks[2:2 + runs]))
    return {"runs": n, "per_run_s": {k: spent[k] / n for k in PHASES},
            "per_controller_run_s": {c: float(np.mean(v)) for c, v in by_controller.items()}}


_SCENARIO: dict[str, Scenario] = {}


def _noop(scenario: Scenario, task: RunTask) -> dict[str, Any]:
    return {"sample_id": task.sample_id, "controller": task.controller, **task.values}


def _noop_bare(task: RunTask) -> dict[str, Any]:
    return {"sample_id": task.sample_id, "controller": task.controller, **task.values}


def _init(scenario: Scenario) -> None:
    _SCENARIO["scenario"] = scenario


def _noop_chunk(tasks: list[RunTask]) -> list[dict[str, Any]]:
    return [_noop(_SCENARIO["scenario"], t) for t in tasks]


def pool_cost(tasks_n: int) -> dict[str, Any]:
    """Wall and coordinator CPU [s] of ``tasks_n`` no-op runs through 2 processes, three ways."""
    spec = load_spec(SPEC)
    scenario = base_scenario(spec)
    tasks = (plan(spec, scenario) * (1 + tasks_n // 1002))[:tasks_n]
    ways: list[tuple[str, Callable[[ProcessPoolExecutor], set[Any]], dict[str, Any]]] = [
        ("one run a task, the scenario in each", lambda p: {p.submit(_noop, scenario, t) for t in tasks}, {}),
        ("one run a task, no scenario", lambda p: {p.submit(_noop_bare, t) for t in tasks}, {}),
        ("chunks of 8, the scenario once (initializer)",
         lambda p: {p.submit(_noop_chunk, tasks[i:i + 8]) for i in range(0, len(tasks), 8)},
         {"initializer": _init, "initargs": (scenario,)}),
    ]
    out = {}
    for label, submit, options in ways:
        with ProcessPoolExecutor(max_workers=2, **options) as pool:
            list(pool.map(abs, [1, 2]))  # the workers started, untimed
            t0, c0 = time.perf_counter(), time.process_time()
            pending = submit(pool)
            while pending:
                _, pending = wait(pending, return_when=FIRST_COMPLETED)
            out[label] = {"wall_s": time.perf_counter() - t0, "coordinator_cpu_s": time.process_time() - c0}
    return {"tasks": len(tasks), "ways": out}


def batches(n: int, repeats: int = 3) -> dict[str, Any]:
    """Best process CPU [s] of ``n`` reference-loop runs as ``n`` calls and as one call over the samples."""
    from numba import njit

    from benchmarks.reference_loop import DURATION_S, _compile, _parameters

    p = _parameters()
    run = _compile()
    floatabilities = np.linspace(-1.5, -0.9, n)
    fixed = (p["plant_dt_s"], p["control_dt_s"], p["mass"], p["damping"], p["quadratic"])
    plan_args = (p["plan_t"], p["plan_z"], p["plan_theta"])

    @njit(cache=False)
    def batch(duration: float, plant_dt: float, control_dt: float, mass: np.ndarray, damping: np.ndarray,
              quadratic: np.ndarray, floatability: np.ndarray, righting: float, lever: float, limit: float,
              plan_t: np.ndarray, plan_z: np.ndarray, plan_theta: np.ndarray) -> np.ndarray:
        out = np.empty(len(floatability))
        for i in range(len(floatability)):
            out[i] = run(duration, plant_dt, control_dt, mass, damping, quadratic, floatability[i], righting, lever,
                         limit, plan_t, plan_z, plan_theta, i)[0]
        return out

    def one_call_a_run() -> np.ndarray:
        return np.array([run(DURATION_S, *fixed, float(f), p["righting_nm"], p["lever_m"], p["limit_n"], *plan_args,
                             i)[0] for i, f in enumerate(floatabilities)])

    def one_call() -> np.ndarray:
        result: np.ndarray = batch(DURATION_S, *fixed, floatabilities, p["righting_nm"], p["lever_m"], p["limit_n"],
                                   *plan_args)
        return result

    first, second = one_call_a_run(), one_call()  # compiles both, untimed
    assert np.array_equal(first, second), "the batch must fly the same runs"
    best = {}
    for label, fn in (("one call a run", one_call_a_run), ("one call over the samples", one_call)):
        cpus = []
        for _ in range(repeats):
            c0 = time.process_time()
            fn()
            cpus.append(time.process_time() - c0)
        best[label] = min(cpus)
    return {"runs": n, "best_cpu_s": best, "per_run_s": {k: v / n for k, v in best.items()}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--runs", type=int, default=60, help="campaign runs timed by phase")
    parser.add_argument("--tasks", type=int, default=1002, help="no-op runs through the pool")
    parser.add_argument("--batch", type=int, default=64, help="reference-loop runs, per call and in one call")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = {"phases": phases(args.runs), "pool": pool_cost(args.tasks), "batches": batches(args.batch)}
    if args.json:
        print(json.dumps(out))
        return 0
    ph = out["phases"]
    total = sum(ph["per_run_s"].values())
    print(f"{SPEC}: process CPU per run by phase, {ph['runs']} runs (after 2 warm-up runs)")
    for name, s in ph["per_run_s"].items():
        print(f"  {name:17s} {s * 1e3:7.2f} ms  {100 * s / total:5.1f} %")
    print(f"  {'total':17s} {total * 1e3:7.2f} ms; outside the loop {(total - ph['per_run_s']['loop']) * 1e3:.2f} ms")
    print("  per controller: " + ", ".join(f"{c} {s * 1e3:.1f} ms" for c, s in ph["per_controller_run_s"].items()))
    pool = out["pool"]
    print(f"process pool, 2 workers, {pool['tasks']} no-op runs:")
    for label, w in pool["ways"].items():
        print(f"  {label:45s} wall {w['wall_s']:6.3f} s  coordinator CPU {w['coordinator_cpu_s']:6.3f} s")
    b = out["batches"]
    print(f"reference loop (one njit function), {b['runs']} runs of 180 s, best of 3 in process CPU:")
    for label, s in b["best_cpu_s"].items():
        print(f"  {label:27s} {s * 1e3:8.1f} ms  ({b['per_run_s'][label] * 1e3:.3f} ms a run)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
