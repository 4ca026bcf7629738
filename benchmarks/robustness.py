"""How each controller's tracking holds when the real vehicle differs from the simulated AC-ROV.

Every controller keeps its defaults, tuned on the nominal scenario. The thesis profile
(``scenarios/nominal.toml``) is flown on perturbed plants and the steady-state depth RMSE [cm]
is printed (``*``: never settled within 2 cm of the first level; ``S``: surfaced).

1. Heave damping from App. E's 12 N s/m ("a rough estimate" from the maximal speed) down to
   1 N s/m (Table 8.1 gives 0.2 N s/m "from free diving trials").
2. Other plausible differences, one at a time: added mass (every inertia +50 %, same net
   buoyancy), slower thrusters, older sensor packets, 0.4 N more floatability, and the pool-like
   thruster characteristic of Fig. 7.4 (dead zone and backlash 0.3 N).

    .venv/bin/python benchmarks/robustness.py           # about 20 s on 2 cores
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from typing import Any

from acrov_core.experiments.compare import DEFAULT_CONTROLLERS
from acrov_core.experiments.runner import run_scenario
from acrov_core.experiments.scenarios import load_scenario
from _plants import Plant, on_plant, print_grid

HEAVE_DAMPING_NSPM = (12.0, 6.0, 4.0, 2.0, 1.0)
#: label -> (vehicle, thruster, sensor) overrides
PERTURBATIONS: dict[str, Plant] = {
    "App. E": ({}, {}, {}),
    "inertia +50 %": ({"mass_kg": 4.5}, {}, {}),
    "thruster lag 0.2 s": ({}, {"time_constant_s": 0.2}, {}),
    "latency 0.15 s": ({}, {}, {"latency_s": 0.15}),
    "W-B -1.6 N": ({"floatability_n": -1.6}, {}, {}),
    "dead zone 0.3 N": ({}, {"dead_zone_n": 0.3, "hysteresis_n": 0.3}, {}),
}


def run_case(case: tuple[str, str, Any]) -> tuple[str, str, Any, str]:
    kind, controller, key = case
    plant = ({"damping_heave_nspm": key}, {}, {}) if kind == "damping" else PERTURBATIONS[key]
    metrics = run_scenario(on_plant(load_scenario("nominal"), plant), controller).metrics
    depth = metrics.depth
    cell = "-" if depth.ss_rmse_m is None else f"{100.0 * depth.ss_rmse_m:.2f}"
    cell += ("" if depth.settling_time_s is not None else "*") + ("S" if metrics.surfaced else "")
    return kind, controller, key, cell


def main() -> None:
    cases = [("damping", c, d) for c in DEFAULT_CONTROLLERS for d in HEAVE_DAMPING_NSPM]
    cases += [("other", c, p) for c in DEFAULT_CONTROLLERS for p in PERTURBATIONS]
    with ProcessPoolExecutor(2) as pool:
        results = list(pool.map(run_case, cases))
    damping = {(c, k): cell for kind, c, k, cell in results if kind == "damping"}
    other = {(c, k): cell for kind, c, k, cell in results if kind == "other"}
    print_grid("1. depth ss RMSE [cm], heave damping D33 [N s/m] across", DEFAULT_CONTROLLERS, HEAVE_DAMPING_NSPM,
               lambda c, d: damping[c, d], column_label=lambda d: f"{d:g}")
    print_grid("2. depth ss RMSE [cm], one difference at a time", DEFAULT_CONTROLLERS, list(PERTURBATIONS),
               lambda c, p: other[c, p])
    print("(* never settled within 2 cm of the first level; S surfaced)")


if __name__ == "__main__":
    main()
