"""Where a 180 s nominal run spends its time, per function (docs/simulator.md, "A faster engine").

    .venv/bin/python benchmarks/engine_profile.py [--controller pid] [--plant appendix-e] [--engine auto]

cProfile's deterministic profile of ``Simulation.run`` (after one untimed run, so imports and
the compiled plant's loading are not in it). cProfile's own cost per Python call inflates the
call-heavy parts; the shares in docs/simulator.md are py-spy's sampling profile of the same runs
(``py-spy record -f raw -- python this_file.py``), which does not.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats

from acrov_core.experiments.runner import build_simulation
from acrov_core.experiments.scenarios import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="pid")
    parser.add_argument("--plant", default="appendix-e")
    parser.add_argument("--engine", default="auto", choices=("auto", "compiled", "python"))
    parser.add_argument("--top", type=int, default=20)
    args = parser.parse_args()
    scenario = load_scenario("nominal", plant=args.plant)
    sim, _ = build_simulation(scenario, args.controller, engine=args.engine)
    sim.run(1.0)
    sim, _ = build_simulation(scenario, args.controller, engine=args.engine)
    profile = cProfile.Profile()
    profile.runcall(sim.run, 180.0)
    out = io.StringIO()
    pstats.Stats(profile, stream=out).sort_stats("tottime").print_stats(args.top)
    print(f"{args.controller} on {args.plant}, engine {sim.plant.engine}")
    print(out.getvalue())


if __name__ == "__main__":
    main()
