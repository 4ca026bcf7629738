"""``acrov calibrate``: fit the pool plant to Table 8.3's nominal and buoyancy cells, size the pushes.

Parsing and printing only: the work is in :mod:`acrov_core.identification.calibrate`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from .arg_types import whole_number

__all__ = ["add_subparsers", "impacts_toml"]


def impacts_toml(sizing: "object", times_s: list[float]) -> str:
    """The ``[[impacts]]`` tables of a sizing (an :class:`~acrov_core.identification.calibrate.ImpactSizing`)."""
    from acrov_core.identification.calibrate import ImpactSizing

    assert isinstance(sizing, ImpactSizing)
    arm = ", ".join(repr(float(a)) for a in sizing.lever_arm_m)
    blocks = [f"[[impacts]]\nt_s = {t!r}\nforce_n = {f!r}\nduration_s = {sizing.duration_s!r}\nlever_arm_m = [{arm}]\n"
              for t, f in zip(times_s, sizing.forces_n)]
    return "\n".join(blocks)


def _write_impacts(path: Path, sizing: "object") -> None:
    """Replace the ``[[impacts]]`` tables of the scenario file at ``path`` (its header is kept)."""
    from acrov_core.experiments.scenarios import load_scenario

    text = path.read_text()
    head = text.split("[[impacts]]", 1)[0].rstrip() + "\n\n"
    times = [i.t_s for i in load_scenario(path).impacts]
    path.write_text(head + impacts_toml(sizing, times))


def _write_plant(out: Path, result: "object") -> None:
    """The fitted values at ``out``: an existing plant file's values patched in place (its name,
    comments and layout kept, e.g. ``acrov_core/data/scenarios/plants/pool.toml``), else the whole fitted plant
    (:meth:`PlantSpec.to_toml`)."""
    from acrov_core.identification.calibrate import CalibrationResult, update_plant_text
    from acrov_core.experiments.plant_files import load_plant

    assert isinstance(result, CalibrationResult)
    if out.exists():
        try:
            text = update_plant_text(out.read_text(), result.values)
        except KeyError:
            text = result.plant.to_toml()
    else:
        text = result.plant.to_toml()
    out.write_text(text)
    load_plant(out)  # what was written loads, inside its ranges (a UserError otherwise)


def _progress(evals: int, cost: float, best: float) -> None:
    sys.stderr.write(f"\revaluation {evals:4d}: cost {cost:8.3f}  best {best:8.3f}")
    sys.stderr.flush()


def _print_result(result: "object") -> None:
    from acrov_core.identification.calibrate import CalibrationResult

    assert isinstance(result, CalibrationResult)
    print(f"plant {result.plant.name}: {result.within_2x}/{len(result.cells)} cells within 2x "
          f"(start {sum(c.within_2x for c in result.start_cells)}), cost {result.cost:.3f} (start {result.start_cost:.3f}), "
          f"{result.evaluations} evaluations, {result.wall_s:.0f} s")
    if result.global_cost is not None:
        print(f"  global stage: {result.global_evaluations} evaluations, best cost {result.global_cost:.3f}")
    if result.most_within_2x is not None:
        print(f"  the most cells within 2x at any point evaluated: {result.most_within_2x} (the fit minimises the cost)")
    for name, value in result.values.items():
        rng = result.plant.ranges[name]
        print(f"  {name:45s} {value:10.4g}   start {result.start_values[name]:8.4g}   range [{rng.low:g}, {rng.high:g}]")
    for c in result.cells:
        ours = "never" if c.ours is None else f"{c.ours * c.scale:.2f}"
        print(f"  {c.scenario:8s} {c.controller:10s} {c.metric:17s} ours {ours:>7s} thesis {c.thesis * c.scale:6.2f} "
              f"{c.unit:3s} ratio {math.exp(c.log_ratio):5.2f} {'' if c.within_2x else 'OUTSIDE 2x'}")
    if result.impacts is not None:
        s = result.impacts
        print(f"impacts: forces {s.forces_n} N x {s.duration_s} s at {s.lever_arm_m} m; PID displacements "
              f"{[round(100 * d, 1) for d in s.displacements_m]} cm (targets "
              f"{[round(100 * d, 1) for d in s.target_displacements_m]}), small push pitch "
              f"{math.degrees(s.pitch_variation_rad):.1f} deg (target {math.degrees(s.target_pitch_variation_rad):.0f})")


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from acrov_core.identification.calibrate import calibrate, size_impacts
    from acrov_core.experiments.plant_files import load_plant

    base = load_plant(args.plant)  # a bad plant: one line, exit 2, before any run
    result = calibrate(base, max_evals=args.max_evals, workers=args.workers, seed=args.seed, method=args.method,
                       global_evals=args.global_evals, progress=None if args.no_progress else _progress)
    if not args.no_progress:
        sys.stderr.write("\n")
    if not args.no_impacts:
        result.impacts = size_impacts(result.plant)
    if args.out:
        _write_plant(Path(args.out), result)
    if args.impacts_out and result.impacts is not None:
        _write_impacts(Path(args.impacts_out), result.impacts)
    if args.json:
        sys.stdout.write(json.dumps(result.as_dict(), allow_nan=False) + "\n")
    else:
        _print_result(result)
        if args.out:
            print(f"wrote {args.out}")
        if args.impacts_out and result.impacts is not None:
            print(f"wrote the pushes into {args.impacts_out}")
    return 0


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``calibrate`` on the ``acrov`` parser."""
    cal = sub.add_parser("calibrate", help="fit the pool plant to Table 8.3's nominal and buoyancy cells")
    cal.add_argument("--plant", default="pool", metavar="NAME|FILE",
                     help="the plant to start from; its [ranges] bound the fit (default: pool)")
    cal.add_argument("--out", default=None, metavar="PLANT.toml",
                     help="write the fitted plant there; an existing plant file (in a checkout "
                          "acrov_core/data/scenarios/plants/pool.toml) gets its values updated in place, comments kept (default: print only)")
    cal.add_argument("--impacts-out", default=None, metavar="SCENARIO.toml",
                     help="rewrite that scenario's [[impacts]] with the sized pushes (e.g. scenarios/pool-impacts.toml)")
    cal.add_argument("--max-evals", type=whole_number(1, 2000, what="evaluations"), default=60,
                     help="cost evaluations, each 8 runs of 180 s (default 60: 10-25 min on 2 shared cores)")
    cal.add_argument("--global-evals", type=whole_number(0, 100000, what="global evaluations"), default=0,
                     help="evaluations of a global stage (differential evolution over the whole ranges, seeded) "
                          "before the local one, which then polishes its best point (default 0: none)")
    cal.add_argument("--workers", type=whole_number(1, 2, what="workers"), default=2,
                     help="processes, 1 or 2 (default 2)")
    cal.add_argument("--method", choices=("compass", "sobol-nm"), default="compass",
                     help="optimiser: compass search from the plant's values (default) or a Sobol design + Nelder-Mead")
    cal.add_argument("--seed", type=whole_number(0, what="a seed"), default=0, help="the exploration design's seed")
    cal.add_argument("--no-impacts", action="store_true", help="do not size the pushes")
    cal.add_argument("--json", action="store_true", help="print one JSON object, nothing else")
    cal.add_argument("--no-progress", action="store_true", help="no progress line on stderr (shown with --json too)")
    cal.set_defaults(func=_cmd_calibrate)
