"""Fly the thesis' nominal profile (ch. 8.2) through the operator server and print its Table 8.3 metrics.

The simulated vehicle is reset to t = 0 and the scenario's own trajectory flown from there,
with the controller's default gains: for the same seed this is exactly ``acrov run nominal``,
which ``--compare`` checks.

    ACROV_TOKEN=... .venv/bin/python examples/nominal.py            # against `make run`
    .venv/bin/python examples/nominal.py --spawn --time-scale 50 --compare
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from _common import add_server_arguments, print_metrics, run  # same folder
from acrov_client import AcrovClient

DURATION_S = 180.0


def bar(frame: dict[str, Any], width: int = 30) -> str:
    done = min(1.0, frame["t"] / DURATION_S)
    return (f"\r[{'#' * int(done * width)}{'-' * (width - int(done * width))}] t {frame['t']:6.1f} s  depth "
            f"{100 * frame['state']['depth_m']:6.1f} cm (ref {100 * frame['reference']['depth_m']:6.1f}), pitch "
            f"{frame['state']['pitch_rad'] * 57.2958:5.1f} deg (ref {frame['reference']['pitch_rad'] * 57.2958:5.1f})")


def fly(c: AcrovClient, args: argparse.Namespace) -> int:
    reset = c.reset_sim(seed=args.seed, controller=args.controller, default_gains=True, trajectory_id="scenario")
    print(f"run {reset.run_id}: scenario plan, controller {reset.controller}, seed {reset.seed}")
    for frame in c.telemetry(rate=5):
        sys.stdout.write(bar(frame))
        sys.stdout.flush()
        if frame["mode"]["active"] != "trajectory":
            print("\nthe run was interrupted")
            return 1
        if frame["t"] >= DURATION_S:
            break
    print()
    detail = c.run(reset.run_id, until_s=DURATION_S)
    print_metrics(detail.metrics, detail.metrics_error)
    if args.compare:
        from acrov_core.experiments.runner import run_scenario

        expected = run_scenario(args.scenario, reset.controller, seed=reset.seed).metrics.model_dump(mode="json")
        same = expected == detail.metrics
        print(f"acrov run {args.scenario} --controller {reset.controller} --seed {reset.seed}: "
              f"{'identical metrics' if same else 'DIFFERENT metrics'}")
        return 0 if same else 1
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_server_arguments(p, scenario_help="the server's scenario (for --spawn and --compare)")
    p.add_argument("--controller", default="pid")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--compare", action="store_true", help="check against acrov run (same scenario and seed)")
    return run(p.parse_args(argv), fly)


if __name__ == "__main__":
    raise SystemExit(main())
