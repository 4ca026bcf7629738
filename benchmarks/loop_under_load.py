"""How late does the control loop run while one thing loads the machine? (docs/server.md, "The other doors", finding 4)

    .venv/bin/python benchmarks/loop_under_load.py [--seconds 12] [--load none spin junk mavlink]

Starts ``acrov serve --rate 10 --foxglove-port 0 --mavlink udpin:127.0.0.1:0`` (as
``python -m benchmarks.hostile_load --doors all`` does), then for each load in turn runs it alone in
its own process for ``--seconds`` and reads the loop's own figures from
``GET /api/health?window_s=``: the longest gap between period starts and its p99, and the
overruns. The loads:

- ``none``: nothing (the baseline);
- ``spin``: one process spinning on a core, no network at all (CPU load alone);
- ``junk``: hostile_load's Foxglove junk flood (1-byte text frames that are not JSON);
- ``mavlink``: benchmarks/mavlink_flood.py's attacker on the MAVLink port.

A benchmark, not a test: it prints its figures and exits 0 (2 when the server does not start).
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hostile_load as hl  # noqa: E402 - the benchmark next to this one

LOADS = ("none", "spin", "junk", "mavlink")


class _NeverStopped:
    def is_set(self) -> bool:
        return False


def _load(which: str, foxglove_port: int, mavlink_port: int, seconds: float) -> None:
    """One load, in its own process at the default priority, for ``seconds``."""
    os.setpriority(os.PRIO_PROCESS, 0, 0)
    budget = hl.Budget(time.monotonic() + seconds, _NeverStopped(), os.getppid())
    if which == "spin":
        while budget.running():
            pass
    elif which == "junk":
        asyncio.run(hl.attack_foxglove_junk_flood(foxglove_port, budget))
    elif which == "mavlink":
        hl.mavlink_flood(mavlink_port, budget)
    else:
        time.sleep(seconds)


def _health(client: httpx.Client, window_s: float | None = None) -> dict[str, Any]:
    params = {} if window_s is None else {"window_s": window_s}
    return dict(client.get("/api/health", params=params).json())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seconds", type=float, default=12.0)
    parser.add_argument("--load", nargs="+", choices=LOADS, default=list(LOADS))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="acrov-load-") as tmp:
        try:
            server = hl.start_server(10.0, Path(tmp), doors=True)
        except hl.SetupError as exc:
            print(f"loop_under_load: {exc}", file=sys.stderr)
            return 2
        try:
            with httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {hl.TOKEN}"},
                              timeout=10.0) as client:
                time.sleep(3.0)  # the loop's first periods and the workers' start
                print(f"acrov serve --rate 10 with its doors; loop priority {_health(client)['loop_priority']}; "
                      f"{os.cpu_count()} CPUs; each load alone for {args.seconds:g} s")
                ctx = mp.get_context("spawn")
                for which in args.load:
                    before = _health(client)
                    proc = ctx.Process(target=_load, args=(which, server.foxglove_port, server.mavlink_port,
                                                           args.seconds))
                    proc.start()
                    time.sleep(args.seconds)
                    h = _health(client, args.seconds - 1.0)
                    proc.join(30)
                    period_ms = 1e3 * h["period_s"]
                    print(f"  {which:8s} gap beyond the period: p99 {h['gap_p99_ms'] - period_ms:6.1f} ms, "
                          f"max {h['gap_max_ms'] - period_ms:6.1f} ms; overruns {h['overruns'] - before['overruns']}; "
                          f"load average {os.getloadavg()[0]:.2f}")
        finally:
            hl.stop_server(server.proc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
