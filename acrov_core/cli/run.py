"""``acrov run``, ``acrov bench`` and ``acrov scenarios``: one simulated run, its timing, the scenarios.

Parsing and printing only: the work is in :mod:`acrov_core.experiments.runner`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import UserError
from acrov_core.recording.mcap_file import MCAP_NAME
from .arg_types import PLANT_HELP, finite_float, seed

if TYPE_CHECKING:
    from acrov_core.experiments.runner import RunResult
    from acrov_core.experiments.scenarios import Scenario

__all__ = ["add_subparsers"]


def _print_json(obj: object) -> None:
    sys.stdout.write(json.dumps(obj, allow_nan=False) + "\n")


def _cmd_run(args: argparse.Namespace) -> int:
    if args.scenario == "book-example":
        from acrov_core.experiments.book_example import run_book_example_cli

        args.controller = args.controller or "pid"
        if args.plant is not None:
            raise UserError("--plant: the book example is its own first-order plant (ch. 6.2), not the AC-ROV")
        return run_book_example_cli(args.controller, json_out=args.json, out_dir=args.out)
    from ..roll_disk.scenario import is_roll_disk_scenario

    if is_roll_disk_scenario(args.scenario):
        from ..roll_disk.cli import run_roll_disk_cli

        return run_roll_disk_cli(args.scenario, json_out=args.json, out_dir=args.out, duration_s=args.duration,
                                 controller=args.controller, plant=args.plant, seed=args.seed)
    _known_or_path(args.scenario)
    args.controller = args.controller or "pid"
    from acrov_core.experiments.figures import plot_run
    from acrov_core.experiments.runner import run_scenario
    from acrov_core.experiments.scenarios import load_scenario
    from acrov_core.experiments.metrics_table import format_metrics

    scenario = load_scenario(args.scenario, plant=args.plant)
    result = run_scenario(scenario, args.controller, seed=args.seed, duration_s=args.duration)
    out = Path(args.out) / f"{result.scenario}-{result.controller}-seed{result.seed}"
    out.mkdir(parents=True, exist_ok=True)
    result.timeseries.to_csv(out / "timeseries.csv")
    _write_mcap(out / MCAP_NAME, result, scenario)
    (out / "metrics.json").write_text(json.dumps(result.summary(), indent=2, allow_nan=False) + "\n")
    plot_run(result.timeseries, out / "figure.png", title=f"{result.scenario} / {result.controller}")
    if args.json:
        _print_json(result.summary())
    else:
        print(f"scenario {result.scenario}, controller {result.controller}, seed {result.seed}, "
              f"{result.duration_s:g} s")
        print(format_metrics(result.metrics))
        print(f"wrote {out / 'timeseries.csv'}, {out / MCAP_NAME}, {out / 'figure.png'}, {out / 'metrics.json'}")
    return 0


def _write_mcap(path: Path, result: "RunResult", scenario: "Scenario") -> None:
    """The run as MCAP for Foxglove and PlotJuggler (docs/recordings.md)."""
    from acrov_core.recording.mcap_file import write_timeseries
    from acrov_core.recording.topics import SceneGeometry

    config = scenario.config()
    ts = result.timeseries
    meta = {"id": path.parent.name, "scenario": result.scenario, "plant": scenario.plant,
            "controller": result.controller, "seed": result.seed, "duration_s": result.duration_s,
            "period_s": config.control_period_s, "thrust_limit_n": ts.thrust_limit_n,
            "impacts": [{"t_s": i.t_s, "force_n": i.force_n, "duration_s": i.duration_s,
                         "direction": list(i.direction)} for i in ts.impacts],
            "mode": {"active": "trajectory", "auto_depth": True, "auto_pitch": True}, "armed": True}
    write_timeseries(path, ts, meta=meta, geometry=SceneGeometry.of(config.vehicle, config.thrusters))


def _known_or_path(name: str) -> None:
    """An unknown scenario name gets the names of both vehicles' scenarios."""
    from ..roll_disk.scenario import roll_disk_scenario_names
    from acrov_core.experiments.data_folders import scenario_path
    from acrov_core.experiments.scenarios import scenario_names

    if name == "book-example" or name.endswith(".toml") or scenario_path(name).exists():
        return
    raise UserError(f"unknown scenario {name!r}: choose one of {', '.join(scenario_names())}, the roll-disk vehicle's "
                    f"{', '.join(roll_disk_scenario_names())}, book-example, or give a path to a .toml file")


def _cmd_bench(args: argparse.Namespace) -> int:
    from ..controllers.registry import controller_class, controller_names
    from acrov_core.experiments.runner import benchmarks, compile_times

    controllers = controller_names() if args.controller == "all" else [args.controller]
    for name in controllers:
        controller_class(name)  # an unknown name: one line, exit 2
    plants = ["appendix-e", "pool"] if args.plant == "all" else [args.plant]
    rows = benchmarks([(c, p) for p in plants for c in controllers], repeats=args.repeats, engine=args.engine)
    compile = compile_times() if args.compile_time else None
    if args.json:
        _print_json({"runs": rows, "compile": compile} if len(rows) > 1 or compile else rows[0])
        return 0
    print(f"180 s nominal run, median of {args.repeats} (the cases' runs interleaved): wall time (the machine's "
          "load included), process CPU time (this process only), and the fastest run's CPU time (best: the code's "
          "own cost, the figure the speed targets are judged on; docs/simulator.md)")
    for r in rows:
        print(f"  {r['plant']:10s} {r['controller']:11s} {r['engine']:8s} wall {r['wall_seconds'] * 1000:6.1f} ms "
              f"{r['realtime_factor']:6.0f}x   cpu {r['cpu_seconds'] * 1000:6.1f} ms {r['cpu_realtime_factor']:6.0f}x"
              f"   best {r['cpu_best_seconds'] * 1000:6.1f} ms {r['cpu_best_realtime_factor']:6.0f}x")
    if compile:
        print(f"compiled engine (plant and controller kernels) ready in a new process: cold (empty numba cache) "
              f"{compile['cold_seconds']:.2f} s, warm (cached) {compile['warm_seconds']:.2f} s")
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from acrov_core.experiments.scenarios import load_scenario, scenario_names

    from ..roll_disk.scenario import load_roll_disk_scenario, roll_disk_scenario_names

    names, roll_disk = scenario_names(), roll_disk_scenario_names()
    width = max((len(n) for n in [*names, *roll_disk]), default=0)
    for name in names:
        print(f"{name:{width}s}  {load_scenario(name).description}")
    if roll_disk:
        print("\nApp. A's roll-disk vehicle (its own controller: `acrov run NAME`):")
        for name in roll_disk:
            print(f"{name:{width}s}  {load_roll_disk_scenario(name).description}")
    return 0


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``run``, ``bench`` and ``scenarios`` on the ``acrov`` parser."""
    from ..controllers.registry import controller_names

    run = sub.add_parser("run", help="run a scenario and print its metrics")
    run.add_argument("scenario", help="scenario name (see `acrov scenarios`), a .toml path, or book-example")
    run.add_argument("--controller", default=None,
                     help=f"one of {', '.join(controller_names())} (default pid; a roll-disk scenario has its own)")
    run.add_argument("--plant", default=None, metavar="NAME|FILE", help=PLANT_HELP)
    run.add_argument("--seed", type=seed, default=None, help="sensor-noise seed (default: the scenario's)")
    run.add_argument("--duration", type=finite_float, default=None, help="run length [s] (default: the scenario's)")
    run.add_argument("--out", default="runs",
                     help="folder for the CSV, the MCAP, the figure and metrics (default: runs/)")
    run.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    run.set_defaults(func=_cmd_run)

    bench = sub.add_parser("bench", help="time a 180 s nominal run (wall and CPU time)")
    bench.add_argument("--repeats", type=int, default=5, choices=range(1, 51), metavar="N")
    bench.add_argument("--controller", default="pid", help=f"one of {', '.join(controller_names())}, or all")
    bench.add_argument("--plant", default="appendix-e", metavar="NAME|FILE|all",
                       help="plant of the nominal scenario (default: appendix-e; all: appendix-e and pool)")
    bench.add_argument("--engine", default="auto", choices=("auto", "compiled", "python"),
                       help="plant integration (default: auto, compiled where it covers the plant)")
    bench.add_argument("--compile-time", action="store_true",
                       help="also time the compiled engine's start (plant and controller kernels) in new processes, cold "
                            "and warm cache")
    bench.add_argument("--json", action="store_true")
    bench.set_defaults(func=_cmd_bench)

    scen = sub.add_parser("scenarios", help="list the shipped scenarios")
    scen.set_defaults(func=_cmd_scenarios)
