"""What a controller period costs with its kernels interpreted and compiled: the server's choice.

The server runs one vehicle at 10 Hz: a controller period costs microseconds of a 100 ms
period either way, so the question is what numba would cost the server besides: its import
and the cached kernels' load at start (measured here in a new process, the cache warm), its
memory, and a first compilation if the cache is cold or stale. This prints, per controller,
the CPU time of one period (``step``, ``feedback`` and ``internal_state``, as the server's loop
calls them, replayed over the packets of a 180 s nominal flight; best of 5), interpreted and
compiled, and the start-up cost.

Run: ``.venv/bin/python benchmarks/controller_kernels.py`` (about a minute here). With
``PYTHONPATH=<another tree>`` it measures that tree (a tree before the kernels: interpreted only).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from typing import Any

from acrov_core.controllers.registry import controller_names, make_controller
from acrov_core.experiments.runner import build_simulation

REPEATS = 5
_START = ("import time; t = time.process_time(); import acrov_core.controllers.registry; "
          "from acrov_core.controllers.kernel import compiled; compiled(); print(time.process_time() - t)")


def frames(name: str) -> tuple[Any, list[Any]]:
    """A 180 s nominal flight's frames under ``name`` (the packets and wrenches to replay)."""
    sim, _ = build_simulation("nominal", name, engine="python")
    out = [sim.step() for _ in range(1800)]
    return sim, out


def period_us(name: str, compiled: bool) -> float:
    """Best CPU time [us] of one controller period, replayed over a nominal flight."""
    sim, recorded = frames(name)
    best = float("inf")
    for _ in range(REPEATS):
        ctrl = make_controller(name, context=sim.config.controller_context())
        if hasattr(ctrl, "use_compiled_kernels"):
            ctrl.use_compiled_kernels(compiled)
        elif compiled:
            return float("nan")  # a tree before the kernels
        t = time.process_time()
        for f in recorded:
            ctrl.step(f.sample, f.reference)
            ctrl.feedback(f.applied, (False, False))
            ctrl.internal_state()
        best = min(best, time.process_time() - t)
    return best / len(recorded) * 1e6


def main() -> None:
    print("one controller period (step + feedback + internal_state), best of 5 over a 180 s nominal flight, CPU")
    for name in controller_names():
        interpreted, compiled = period_us(name, False), period_us(name, True)
        print(f"  {name:11s} interpreted {interpreted:7.1f} us   compiled {compiled:7.1f} us")
    try:
        # Not from this directory: ``-c`` puts the working directory first on the path, before PYTHONPATH.
        done = subprocess.run([sys.executable, "-c", _START], capture_output=True, text=True, check=True,
                              cwd=tempfile.gettempdir())
        print(f"numba's import and the cached kernels' load in a new process: {float(done.stdout):.2f} s CPU")
    except (subprocess.CalledProcessError, ValueError):
        print("numba's import and the kernels' load: not measured (no kernels in this tree)")


if __name__ == "__main__":
    main()
