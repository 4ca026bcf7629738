"""The core's command-line subcommands: parsing and printing only.

The single ``acrov`` entry point (``acrov_server.cli``) builds this parser and adds
``serve``, so nothing in ``acrov_core`` imports the server.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable, Sequence

from .cli_types import finite_float, seed
from .errors import UserError

__all__ = ["build_parser", "main", "Registrar"]

Registrar = Callable[[argparse._SubParsersAction], None]


class _OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage mistake on one line (exit 2), never a traceback."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _print_json(obj: object) -> None:
    sys.stdout.write(json.dumps(obj, allow_nan=False) + "\n")


def _cmd_run(args: argparse.Namespace) -> int:
    if args.scenario == "book-example":
        from .book_example import run_book_example_cli

        return run_book_example_cli(args.controller, json_out=args.json, out_dir=args.out)
    from .figures import plot_run
    from .metrics import format_metrics
    from .runner import run_scenario

    result = run_scenario(args.scenario, args.controller, seed=args.seed, duration_s=args.duration)
    out = Path(args.out) / f"{result.scenario}-{result.controller}-seed{result.seed}"
    out.mkdir(parents=True, exist_ok=True)
    result.timeseries.to_csv(out / "timeseries.csv")
    (out / "metrics.json").write_text(json.dumps(result.summary(), indent=2, allow_nan=False) + "\n")
    plot_run(result.timeseries, out / "figure.png", title=f"{result.scenario} / {result.controller}")
    if args.json:
        _print_json(result.summary())
    else:
        print(f"scenario {result.scenario}, controller {result.controller}, seed {result.seed}, "
              f"{result.duration_s:g} s")
        print(format_metrics(result.metrics))
        print(f"wrote {out / 'timeseries.csv'}, {out / 'figure.png'}, {out / 'metrics.json'}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .runner import benchmark

    figures = benchmark(repeats=args.repeats)
    if args.json:
        _print_json(figures)
    else:
        print(f"180 s nominal PID run: median {figures['wall_seconds'] * 1000:.0f} ms wall over {args.repeats} runs, "
              f"{figures['realtime_factor']:.0f}x real time")
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from .scenarios import load_scenario, scenario_names

    names = scenario_names()
    width = max((len(n) for n in names), default=0)
    for name in names:
        print(f"{name:{width}s}  {load_scenario(name).description}")
    return 0


def _add_core(sub: argparse._SubParsersAction) -> None:
    from .controllers.registry import controller_names

    run = sub.add_parser("run", help="run a scenario and print its metrics")
    run.add_argument("scenario", help="scenario name (see `acrov scenarios`), a .toml path, or book-example")
    run.add_argument("--controller", default="pid", help=f"one of {', '.join(controller_names())}")
    run.add_argument("--seed", type=seed, default=None, help="sensor-noise seed (default: the scenario's)")
    run.add_argument("--duration", type=finite_float, default=None, help="run length [s] (default: the scenario's)")
    run.add_argument("--out", default="runs", help="folder for the CSV, figure and metrics (default: runs/)")
    run.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    run.set_defaults(func=_cmd_run)

    bench = sub.add_parser("bench", help="time a 180 s nominal PID run")
    bench.add_argument("--repeats", type=int, default=5, choices=range(1, 51), metavar="N")
    bench.add_argument("--json", action="store_true")
    bench.set_defaults(func=_cmd_bench)

    scen = sub.add_parser("scenarios", help="list the shipped scenarios")
    scen.set_defaults(func=_cmd_scenarios)


def _core_registrars() -> list[Registrar]:
    from .analysis.cli import add_subparsers as add_analysis
    from .cli_adaptive import add_subparsers as add_adaptive
    from .tuning_cli import add_subparsers as add_tuning

    return [_add_core, add_analysis, add_adaptive, add_tuning]


def build_parser(extra: Sequence[Registrar] = ()) -> argparse.ArgumentParser:
    """The ``acrov`` parser with the core's subcommands and any ``extra`` ones."""
    parser = _OneLineParser(prog="acrov", description="AC-ROV operator assistant")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    for register in [*_core_registrars(), *extra]:
        register(sub)
    return parser


def main(argv: Sequence[str] | None = None, *, extra: Sequence[Registrar] = ()) -> int:
    """Run the CLI; user mistakes print one line and return 2."""
    parser = build_parser(extra)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        sys.stderr.write(f"acrov: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
