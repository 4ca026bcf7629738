"""CPU cost of the two plant engines per 180 s nominal run (why numba is the optional extra acrov[compiled]).

Run it twice, once per engine (each in a fresh process, so that the first figure includes the imports
and, for ``compiled``, numba's compilation when its cache is cold)::

    .venv/bin/python benchmarks/engine_cost.py python
    .venv/bin/python benchmarks/engine_cost.py compiled

Prints the process CPU time (not wall: the machine may be shared) of the import and a warm-up run,
then the mean of three more runs.
"""

from __future__ import annotations

import sys
import time


def main(engine: str) -> None:
    t0 = time.process_time()
    from acrov_core.experiments.runner import run_scenario

    run_scenario("nominal", "pid", engine=engine)  # type: ignore[arg-type]
    t1 = time.process_time()
    for _ in range(3):
        run_scenario("nominal", "pid", engine=engine)  # type: ignore[arg-type]
    t2 = time.process_time()
    print(f"{engine}: import and first run {t1 - t0:.2f} s CPU, then {(t2 - t1) / 3:.3f} s CPU per 180 s run")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "python")
