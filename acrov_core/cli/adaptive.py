"""The adaptive controllers' subcommands: ``acrov compare`` and ``acrov book-example``.

``acrov run book-example --controller l1|l1_ext_np`` is dispatched by the core's ``run`` to
:func:`acrov_core.experiments.book_example.run_book_example_cli`; ``acrov book-example`` runs both
controllers and draws them together (Fig. 6.3). Parsing and printing only: the work is in
:mod:`acrov_core.experiments.compare` and :mod:`acrov_core.experiments.book_example`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .arg_types import PLANT_HELP, seed, whole_number

__all__ = ["add_subparsers"]


def _names(text: str) -> list[str]:
    return [n for n in (p.strip() for p in text.replace(",", " ").split()) if n]


def _cmd_compare(args: argparse.Namespace) -> int:
    from acrov_core.experiments.compare import (
        format_comparison,
        plot_comparison,
        run_grid,
        summaries,
        vehicle_scenarios,
    )
    from ..jsonable import jsonable

    args.scenarios_default = args.scenarios is None
    if args.scenarios is None:
        from acrov_core.experiments.compare import DEFAULT_SCENARIOS

        args.scenarios = list(DEFAULT_SCENARIOS)
    scenarios = [n for group in args.scenarios for n in _names(group)]
    if args.scenarios_default:  # the vehicle's own versions of the thesis' scenarios, where they ship
        scenarios = vehicle_scenarios(scenarios, args.plant)
    controllers = [n for group in args.controllers for n in _names(group)]
    runs = run_grid(scenarios, controllers, seed=args.seed, workers=args.workers, progress=not args.no_progress,
                    plant=args.plant)
    out = Path(args.out)
    paths = plot_comparison(runs, out)
    objs = jsonable(summaries(runs))
    (out / "comparison.json").write_text(json.dumps(objs, indent=2, allow_nan=False) + "\n")
    if args.json:
        sys.stdout.write(json.dumps(objs, allow_nan=False) + "\n")
        return 0
    print(format_comparison(runs))
    print(f"\nwrote {out / 'comparison.json'} and {len(paths)} figures in {out}/")
    return 0


def _cmd_book_example(args: argparse.Namespace) -> int:
    from acrov_core.experiments.book_example import (
        BOOK_CONTROLLERS,
        book_metrics,
        plot_book_example,
        simulate_book_example,
    )

    runs = [simulate_book_example(c) for c in BOOK_CONTROLLERS]
    metrics = [book_metrics(r) for r in runs]
    out = Path(args.out)
    path = plot_book_example(runs, out / "book-example.png")
    if args.json:
        sys.stdout.write(json.dumps(metrics, allow_nan=False) + "\n")
        return 0
    for m in metrics:
        print(f"{m['controller']:10s} RMSE {m['rmse']:8.3f}  max |e| {m['max_error']:8.3f}  lag {m['lag_s']:5.2f} s")
    print(f"wrote {path}")
    return 0


def add_subparsers(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``compare`` and ``book-example`` on the ``acrov`` parser."""
    from acrov_core.experiments.compare import DEFAULT_CONTROLLERS, DEFAULT_SCENARIOS

    cmp_ = subparsers.add_parser("compare", help="every controller on every scenario, beside the thesis' Table 8.3")
    cmp_.add_argument("--scenarios", nargs="+", default=None, metavar="NAME",
                      help=f"scenarios (default: {' '.join(DEFAULT_SCENARIOS)}, or the --plant's own versions of "
                           "them, e.g. bluerov2-nominal)")
    cmp_.add_argument("--controllers", nargs="+", default=list(DEFAULT_CONTROLLERS), metavar="NAME",
                      help=f"controllers (default: {' '.join(DEFAULT_CONTROLLERS)})")
    cmp_.add_argument("--seed", type=seed, default=None, help="sensor-noise seed (default: each scenario's)")
    cmp_.add_argument("--plant", default=None, metavar="NAME|FILE", help=PLANT_HELP)
    cmp_.add_argument("--workers", type=whole_number(1, what='workers'), default=None, help="processes (default: the cores)")
    cmp_.add_argument("--out", default="runs/compare", help="folder for the figures and comparison.json")
    cmp_.add_argument("--json", action="store_true", help="print one JSON array of per-run objects, nothing else")
    cmp_.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    cmp_.set_defaults(func=_cmd_compare)

    book = subparsers.add_parser("book-example", help="the book example of ch. 6.2-6.3, plain vs extended L1")
    book.add_argument("--out", default="runs", help="folder for book-example.png")
    book.add_argument("--json", action="store_true", help="print one JSON array, nothing else")
    book.set_defaults(func=_cmd_book_example)
