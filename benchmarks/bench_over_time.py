"""``acrov bench`` again and again: how the host's own speed moves its figures (docs/simulator.md, "Figures").

    .venv/bin/python benchmarks/bench_over_time.py [--samples 12] [--every-s 480] [--tree DIR] [--log FILE]
    .venv/bin/python benchmarks/bench_over_time.py --summarise FILE

Each sample runs ``acrov bench --controller all --plant all --repeats 9 --json`` in a new
process, from ``--tree``'s checkout (this one by default: a frozen ``git worktree`` keeps a
long series on one commit while work goes on here), between two readings of the *host probe*:
a fixed loop of pure-Python float arithmetic that is none of our code (the median of 7 CPU
times). Around the bench it also reads the load average, the three busiest processes (what ran
beside it) and the CPU steal time of ``/proc/stat``. Each sample is appended to ``--log`` as
one JSON line, and printed:

- the probe (before / after) and the steal time over the sample;
- PID's medians and bests (App. E / pool), the slowest other controller's median and best;
- whether issue 18's targets (PID >= 2000x, every controller >= 1000x real time, CPU time)
  hold on the medians and on the bests.

At the end (or with ``--summarise``, for a log already written): how many samples met the
targets each way, and Spearman's rank correlation between the probe and the run times. A
probe that is slow when the bench is slow says the host, not the code, moved.

A benchmark, not a test: it prints its figures and exits 0.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
#: Issue 18's targets, CPU x real time.
PID_TARGET, OTHER_TARGET = 2000.0, 1000.0


def probe_ms(repeats: int = 7) -> float:
    """Median CPU time [ms] of a fixed pure-Python workload (the host's speed, not ours)."""
    times = []
    for _ in range(repeats):
        c0 = time.process_time()
        s = 0.0
        for i in range(200_000):
            s += (i * 0.5) ** 0.5
        times.append(time.process_time() - c0)
    return sorted(times)[repeats // 2] * 1e3


def steal_s() -> float | None:
    """CPU steal time of all cores so far [s] (``/proc/stat``; None where there is none)."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def busiest() -> str:
    """The three busiest processes now (``ps``), as one line."""
    try:
        out = subprocess.run(["ps", "-eo", "pcpu,comm", "--sort=-pcpu"], capture_output=True, text=True,
                             check=False).stdout.splitlines()[1:4]
    except OSError:
        return ""
    return "; ".join(" ".join(line.split()) for line in out)


def sample(tree: Path, repeats: int) -> dict[str, Any]:
    """One bench between two probes, with the machine's state around it."""
    commit = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, check=False).stdout.strip()
    row: dict[str, Any] = {"t_utc": time.strftime("%H:%M:%S", time.gmtime()), "tree": commit,
                           "load_1min": os.getloadavg()[0], "beside": busiest()}
    steal0, before = steal_s(), probe_ms()
    out = subprocess.run([sys.executable, "-m", "acrov_core.cli", "bench", "--controller", "all", "--plant", "all",
                          "--repeats", str(repeats), "--json"], cwd=tree, capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(tree)})
    after, steal1 = probe_ms(), steal_s()
    row["probe_ms"] = [before, after]
    row["steal_s"] = None if steal0 is None or steal1 is None else steal1 - steal0
    row["runs"] = json.loads(out.stdout)["runs"]
    return row


def verdicts(runs: list[dict[str, Any]]) -> tuple[bool, bool]:
    """(medians met, bests met) of issue 18's targets."""
    def met(key: str) -> bool:
        return all(r[key] >= (PID_TARGET if r["controller"] == "pid" else OTHER_TARGET) for r in runs)
    return met("cpu_realtime_factor"), met("cpu_best_realtime_factor")


def line(row: dict[str, Any]) -> str:
    runs = row["runs"]
    pid = {r["plant"]: r for r in runs if r["controller"] == "pid"}
    others = [r for r in runs if r["controller"] != "pid"]
    low = min(others, key=lambda r: r["cpu_realtime_factor"])
    low_best = min(others, key=lambda r: r["cpu_best_realtime_factor"])
    medians, bests = verdicts(runs)
    steal = "?" if row["steal_s"] is None else f"{row['steal_s']:.2f}"
    return (f"{row['t_utc']} {row['tree']} load {row['load_1min']:4.2f} probe "
            f"{row['probe_ms'][0]:4.1f}/{row['probe_ms'][1]:4.1f} ms steal {steal} s | PID median "
            f"{pid['appendix-e']['cpu_realtime_factor']:4.0f}x/{pid['pool']['cpu_realtime_factor']:4.0f}x best "
            f"{pid['appendix-e']['cpu_best_realtime_factor']:4.0f}x/{pid['pool']['cpu_best_realtime_factor']:4.0f}x"
            f" | lowest other median {low['cpu_realtime_factor']:4.0f}x ({low['plant']} {low['controller']}) best "
            f"{low_best['cpu_best_realtime_factor']:4.0f}x | targets: median {'met' if medians else 'MISSED'}, "
            f"best {'met' if bests else 'MISSED'}")


def summarise(rows: list[dict[str, Any]]) -> None:
    from scipy.stats import spearmanr

    n = len(rows)
    medians = sum(verdicts(r["runs"])[0] for r in rows)
    bests = sum(verdicts(r["runs"])[1] for r in rows)
    print(f"{n} samples: the medians met the targets in {medians}, the bests in {bests}")
    if n < 3:
        return
    probe = [sum(r["probe_ms"]) / 2 for r in rows]
    for controller in ("pid", "l1_ext_sat"):
        seconds = [sum(x["cpu_seconds"] for x in r["runs"] if x["controller"] == controller) for r in rows]
        rho, p = spearmanr(probe, seconds)
        print(f"  probe vs {controller}'s median CPU time (both plants): Spearman rho {rho:.2f} (p {p:.3f})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=12)
    ap.add_argument("--every-s", type=float, default=480.0, help="from one sample's start to the next's [s]")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--tree", type=Path, default=ROOT, help="the checkout to bench (default: this one)")
    ap.add_argument("--log", type=Path, help="append each sample here as a JSON line")
    ap.add_argument("--summarise", type=Path, metavar="FILE", help="only summarise a log already written")
    args = ap.parse_args(argv)
    if args.summarise:
        rows = [json.loads(s) for s in args.summarise.read_text().splitlines() if s.strip()]
        for row in rows:
            print(line(row))
        summarise(rows)
        return 0
    rows = []
    for k in range(args.samples):
        start = time.monotonic()
        row = sample(args.tree.resolve(), args.repeats)
        rows.append(row)
        if args.log:
            with args.log.open("a") as f:
                f.write(json.dumps(row) + "\n")
        print(line(row), flush=True)
        if k + 1 < args.samples:
            time.sleep(max(0.0, args.every_s - (time.monotonic() - start)))
    summarise(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
