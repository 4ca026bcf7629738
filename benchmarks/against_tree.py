"""This tree against another revision: same floats, and CPU time before / after (docs/simulator.md).

    .venv/bin/python benchmarks/against_tree.py --before REV [--floats] [--speed] [--rounds 3] [--runs 7]

``git archive REV`` is unpacked into a temporary folder and both trees are run by this venv's
Python (``PYTHONPATH`` puts each tree first), one subprocess at a time:

- ``--floats``: every recorded array (truth, measurements, commands, thrusts, saturation flags,
  every internal estimate) of the six controllers on ``nominal``, ``buoyancy``, ``impacts`` and
  ``light-damping`` on both plants, plus gain variants that reach other code paths (the
  gradient law, its sub-steps, l1_ext_sat without its reserve or feedforward, no depth
  priority, other reserve gains), on the Python reference engine; prints how many arrays
  differ (``np.array_equal``, NaN equal NaN).
- ``--speed``: ``time.process_time()`` of a 180 s nominal run on the compiled plant (as
  ``acrov bench`` flies it), the smallest of ``--runs`` per round, the trees alternating for
  ``--rounds`` rounds; prints the smallest per tree, controller and plant, and after / before.

Both trees run with ``OPENBLAS_NUM_THREADS=1``: process CPU time counts every thread, and
OpenBLAS's idle threads spin for a while after an L1 controller's ``expm`` (docs/simulator.md).
A benchmark, not a test: it prints its figures and exits 0 (1 when arrays differ).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONTROLLERS = ("pid", "nasf", "l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat")
PLANTS = ("appendix-e", "pool")

#: Gains that reach code paths the defaults do not: (scenario, plant, controller, gains).
VARIANTS: list[tuple[str, str, str, dict[str, object]]] = [
    ("nominal", "appendix-e", "l1", {"adaptation": "gradient"}),
    ("impacts", "pool", "l1_ext_pid", {"adaptation": "gradient", "substeps": 5}),
    ("nominal", "appendix-e", "l1_ext_sat", {"pitch_reserve": False}),
    ("nominal", "pool", "l1_ext_sat", {"depth_feedforward": False}),
    ("impacts", "appendix-e", "l1_ext_sat", {"depth_priority": False}),
    ("buoyancy", "pool", "l1_ext_sat", {"pitch_reserve_tolerance_n": 0.2, "pitch_reserve_margin_rad": 0.03}),
]

# Run inside each tree (its acrov_core first on the path): writes every array of every case to an npz.
_RECORD = """
import sys, numpy as np
try:
    from acrov_core.recording.recorded_row import COLUMNS
    from acrov_core.experiments.runner import run_scenario
    from acrov_core.experiments.scenarios import load_scenario
except ImportError:  # a tree from before the layered packages (issue 28)
    from acrov_core.recorded_row import COLUMNS
    from acrov_core.runner import run_scenario
    from acrov_core.scenarios import load_scenario
cases = [(sc, p, c, None) for p in {plants!r} for sc in ("nominal", "buoyancy", "impacts", "light-damping")
         for c in {controllers!r}] + {variants!r}
out = {{}}
for i, (sc, plant, c, gains) in enumerate(cases):
    ts = run_scenario(load_scenario(sc, plant=plant), c, gains=gains).timeseries
    tag = f"{{i}}:{{sc}}:{{plant}}:{{c}}"
    for col in COLUMNS:
        out[f"{{tag}}:{{col}}"] = getattr(ts, col)
    out[f"{{tag}}:thrust_n"], out[f"{{tag}}:thrust_cmd_n"] = ts.thrust_n, ts.thrust_cmd_n
    out[f"{{tag}}:saturated"] = ts.saturated
    for k, v in ts.internals.items():
        out[f"{{tag}}:internal:{{k}}"] = v
np.savez(sys.argv[1], **out)
"""

# Run inside each tree: the smallest CPU time of `runs` 180 s nominal runs per controller, as JSON.
_SPEED = """
import json, sys, time
try:
    from acrov_core.experiments.runner import build_simulation
    from acrov_core.experiments.scenarios import load_scenario
except ImportError:  # a tree from before the layered packages (issue 28)
    from acrov_core.runner import build_simulation
    from acrov_core.scenarios import load_scenario
plant, runs = sys.argv[1], int(sys.argv[2])
scenario = load_scenario("nominal", plant=plant)
best = {{}}
for c in {controllers!r}:
    sim, _ = build_simulation(scenario, c, engine="auto")
    sim.run(1.0)  # warm-up: imports and the compiled plant's loading
    for _ in range(runs):
        sim, _ = build_simulation(scenario, c, engine="auto")
        t0 = time.process_time()
        sim.run(180.0)
        best[c] = min(best.get(c, float("inf")), time.process_time() - t0)
print(json.dumps(best))
"""


def unpack(rev: str, into: Path) -> Path:
    """``git archive rev`` unpacked into ``into``; the tree's root."""
    archive = into / "tree.tar"
    with archive.open("wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=f, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    return into / "tree"


def _python(tree: Path, code: str, *args: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", code, *args], cwd=tree, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"against_tree: {tree}: {done.stderr.strip().splitlines()[-1:]}")
    return done.stdout


def same_floats(before: Path, after: Path, work: Path) -> int:
    import numpy as np

    code = _RECORD.format(plants=PLANTS, controllers=CONTROLLERS, variants=VARIANTS)
    files = []
    for name, tree in (("before", before), ("after", after)):
        path = work / f"{name}.npz"
        _python(tree, code, str(path))
        files.append(np.load(path))
    a, b = files
    only = sorted(set(a.files) ^ set(b.files))
    common = sorted(set(a.files) & set(b.files))
    differ = [k for k in common if not np.array_equal(a[k], b[k], equal_nan=True)]
    runs = len({k.split(":")[0] for k in common})
    print(f"same floats: {runs} runs, {len(common)} arrays compared, {len(differ)} differ, "
          f"{len(only)} in one tree only")
    for k in (differ + only)[:20]:
        print(f"  {k}")
    return len(differ) + len(only)


def speed(before: Path, after: Path, rounds: int, runs: int) -> None:
    code = _SPEED.format(controllers=CONTROLLERS)
    best: dict[tuple[str, str, str], float] = {}
    for _ in range(rounds):
        for plant in PLANTS:
            for name, tree in (("before", before), ("after", after)):
                for c, t in json.loads(_python(tree, code, plant, str(runs))).items():
                    key = (name, plant, c)
                    best[key] = min(best.get(key, float("inf")), t)
    print(f"CPU ms of a 180 s nominal run, smallest of {runs} x {rounds} rounds (load average "
          f"{os.getloadavg()[0]:.1f} at the end)")
    print("| plant | controller | CPU ms before | after | after / before |")
    print("|---|---|---|---|---|")
    for plant in PLANTS:
        for c in CONTROLLERS:
            b, a = best["before", plant, c], best["after", plant, c]
            print(f"| {plant} | {c} | {1e3 * b:.1f} | {1e3 * a:.1f} | {a / b:.2f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--before", required=True, help="the revision to compare with (e.g. HEAD~3, a tag)")
    parser.add_argument("--floats", action="store_true", help="compare every recorded array")
    parser.add_argument("--speed", action="store_true", help="CPU time before / after")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args(argv)
    if not (args.floats or args.speed):
        parser.error("say --floats, --speed or both")
    with tempfile.TemporaryDirectory(prefix="acrov-against-") as tmp:
        work = Path(tmp)
        before = unpack(args.before, work)
        differ = same_floats(before, ROOT, work) if args.floats else 0
        if args.speed:
            speed(before, ROOT, args.rounds, args.runs)
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
