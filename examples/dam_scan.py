"""Fly a dam scan through the operator server with the headless client, and print its metrics.

Against the server of ``make run`` (its token is in the printed console URL):

    ACROV_TOKEN=... .venv/bin/python examples/dam_scan.py

or self-contained, with a server started in-process 20 times faster than real time:

    .venv/bin/python examples/dam_scan.py --spawn --time-scale 20
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Iterator

from acrov_client import AcrovClient, ApiError


def progress(frame: dict[str, Any], width: int = 30) -> str:
    traj = frame["trajectory"] or {}
    duration = traj.get("duration_s") or 1.0
    done = min(1.0, traj.get("elapsed_s", 0.0) / duration)
    bar = "#" * int(done * width) + "-" * (width - int(done * width))
    return (f"\r[{bar}] {100 * done:5.1f} % {traj.get('phase', ''):10s} depth {100 * frame['state']['depth_m']:6.1f} cm"
            f" (ref {100 * frame['reference']['depth_m']:6.1f})")


@contextlib.contextmanager
def server(args: argparse.Namespace) -> Iterator[tuple[str, str]]:
    """(url, token) of the server to use: the given one, or one started here."""
    if not args.spawn:
        token = args.token or os.environ.get("ACROV_TOKEN")
        if not token:
            sys.exit("give the pilot token (--token or ACROV_TOKEN): it is in the URL `acrov serve` printed")
        yield args.url, token
        return
    import logging

    from acrov_server.settings import Settings
    from acrov_server.testing import LiveServer

    logging.getLogger("acrov.server").setLevel(logging.ERROR)

    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(port=0, viser_port=0, time_scale=args.time_scale, runs_dir=Path(tmp), token="example",
                            scenario=args.scenario)
        with LiveServer(settings) as live:
            yield live.url, "example"


def print_metrics(metrics: dict[str, Any] | None, error: str | None) -> None:
    if metrics is None:
        print(f"no metrics: {error}")
        return
    try:
        from acrov_core.metrics import RunMetrics, format_metrics

        print(format_metrics(RunMetrics.model_validate(metrics)))
    except (ImportError, ValueError):
        import json

        print(json.dumps(metrics, indent=2))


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
    p.add_argument("--url", default="http://127.0.0.1:8000")
    p.add_argument("--token", default=None, help="pilot token (default: ACROV_TOKEN)")
    p.add_argument("--spawn", action="store_true", help="start a server in-process instead")
    p.add_argument("--time-scale", type=float, default=20.0, help="with --spawn: vehicle seconds per wall second")
    p.add_argument("--scenario", default="nominal", help="with --spawn: the scenario's physics")
    p.add_argument("--top", type=float, default=0.2, help="first level [m]")
    p.add_argument("--bottom", type=float, default=0.8, help="last level [m]")
    p.add_argument("--step", type=float, default=0.15, help="between levels [m]")
    p.add_argument("--dwell", type=float, default=10.0, help="hold at each level [s]")
    args = p.parse_args(argv)
    try:
        with server(args) as (url, token), AcrovClient(url, token=token) as c:
            return fly(c, args)
    except ApiError as exc:
        print(f"\nserver refused: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"\ncannot reach the server at {args.url}: {exc} (is `make run` running?)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
