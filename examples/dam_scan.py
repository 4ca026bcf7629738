"""Fly a dam scan through the operator server with the headless client, and print its metrics.

Against the server of ``make run`` (its token is in the printed console URL):

    ACROV_TOKEN=... .venv/bin/python examples/dam_scan.py

or self-contained, with a server started in-process 20 times faster than real time:

    .venv/bin/python examples/dam_scan.py --spawn --time-scale 20
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from _common import add_server_arguments, print_metrics, run  # same folder
from acrov_client import AcrovClient


def progress(frame: dict[str, Any], width: int = 30) -> str:
    traj = frame["trajectory"] or {}
    duration = traj.get("duration_s") or 1.0
    done = min(1.0, traj.get("elapsed_s", 0.0) / duration)
    bar = "#" * int(done * width) + "-" * (width - int(done * width))
    return (f"\r[{bar}] {100 * done:5.1f} % {traj.get('phase', ''):10s} depth {100 * frame['state']['depth_m']:6.1f} cm"
            f" (ref {100 * frame['reference']['depth_m']:6.1f})")


def fly(c: AcrovClient, args: argparse.Namespace) -> int:
    created = c.dam_scan(top_m=args.top, bottom_m=args.bottom, step_m=args.step, dwell_s=args.dwell)
    print(f"dam scan {created.id}: {created.points} points, {created.duration_s:.0f} s")
    for warning in created.warnings:
        print(f"  warning: {warning}")
    c.start_trajectory(created.id)
    started = None
    for frame in c.telemetry(rate=5):
        sys.stdout.write(progress(frame))
        sys.stdout.flush()
        traj = frame["trajectory"]
        if traj is None or traj["id"] != created.id:
            print("\nthe scan was interrupted (stopped, surfaced or e-stopped)")
            return 1
        started = traj["started_t_s"]
        if traj["phase"] == "finished":
            break
    print()
    c.stop_trajectory()  # hold at the scan's last point
    run_id = c.health().run_id
    assert run_id is not None and started is not None
    detail = c.run(run_id, since_s=started, until_s=started + created.duration_s)
    print(f"run {run_id}, scan window {started:.1f} .. {started + created.duration_s:.1f} s of vehicle time:")
    print_metrics(detail.metrics, detail.metrics_error)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_server_arguments(p, scenario_help="with --spawn: the scenario's physics")
    p.add_argument("--top", type=float, default=0.2, help="first level [m]")
    p.add_argument("--bottom", type=float, default=0.8, help="last level [m]")
    p.add_argument("--step", type=float, default=0.15, help="between levels [m]")
    p.add_argument("--dwell", type=float, default=10.0, help="hold at each level [s]")
    return run(p.parse_args(argv), fly)


if __name__ == "__main__":
    raise SystemExit(main())
