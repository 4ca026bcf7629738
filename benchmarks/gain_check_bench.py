"""How long the server's gain-edit check takes: the figures that keep a live edit interactive.

Prints the wall time of ``validate_gain_change`` for edits with new numbers (nothing cached:
PID margins, then an L1 design whose norms are computed at the validation tolerance) and for
a repeated edit (every analysis from the cache). Not a test: the figures depend on the machine.

Run: ``.venv/bin/python benchmarks/gain_check_bench.py``
"""

from __future__ import annotations

import statistics
import time
from typing import Any, Callable

from acrov_core.analysis.validation import validate_gain_change
from acrov_core.controllers.registry import make_controller


def timed(edit: Callable[[int], Any], repeats: int) -> list[float]:
    walls = []
    for k in range(repeats):
        start = time.perf_counter()
        edit(k)
        walls.append(time.perf_counter() - start)
    return walls


def report(label: str, walls: list[float]) -> None:
    ms = [w * 1e3 for w in walls]
    print(f"{label:<44} median {statistics.median(ms):8.2f} ms   min {min(ms):8.2f} ms   max {max(ms):8.2f} ms")


def main() -> None:
    pid, l1 = make_controller("pid"), make_controller("l1_ext_pid")
    validate_gain_change(pid, {})
    validate_gain_change(l1, {})  # the defaults' baselines, computed once per process
    report("pid, new numbers (margins of both axes)",
           timed(lambda k: validate_gain_change(pid, {"depth_kp": 4.0 + 0.1 * k, "pitch_kd": 0.05 + 0.001 * k}), 10))
    report("l1_ext_pid, a new L1 design (norms)",
           timed(lambda k: validate_gain_change(l1, {"depth_k": 2.5 + 0.1 * k, "aug_depth_kp": 12.0}), 5))
    report("l1_ext_pid, the same edit again (cached)",
           timed(lambda k: validate_gain_change(l1, {"depth_k": 2.5, "aug_depth_kp": 12.0}), 20))


if __name__ == "__main__":
    main()
