"""How each controller's depth tracking holds when the hull is less damped than App. E's.

App. E's heave damping (12 N s/m) is "a rough estimate" from the maximal speed; Table 8.1 gives
0.2 N s/m "from free diving trials". This runs the thesis profile (``scenarios/nominal.toml``)
on hulls from 12 down to 1 N s/m with every controller at its nominal-tuned defaults and prints
the steady-state depth RMSE [cm] (``*``: never settled within 2 cm).

    .venv/bin/python benchmarks/damping_robustness.py           # about 15 s on 2 cores
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

from acrov_core.compare import DEFAULT_CONTROLLERS
from acrov_core.runner import run_scenario
from acrov_core.scenarios import load_scenario

HEAVE_DAMPING_NSPM = (12.0, 6.0, 4.0, 2.0, 1.0)


def depth_rmse_cm(case: tuple[str, float]) -> tuple[str, float, float | None, bool]:
    controller, damping = case
    scenario = load_scenario("nominal")
    scenario = scenario.model_copy(update={"vehicle": scenario.vehicle.with_changes(damping_heave_nspm=damping)})
    depth = run_scenario(scenario, controller).metrics.depth
    rmse = None if depth.ss_rmse_m is None else 100.0 * depth.ss_rmse_m
    return controller, damping, rmse, depth.settling_time_s is not None


def main() -> None:
    cases = [(c, d) for c in DEFAULT_CONTROLLERS for d in HEAVE_DAMPING_NSPM]
    with ProcessPoolExecutor(2) as pool:
        results = {(c, d): (rmse, settled) for c, d, rmse, settled in pool.map(depth_rmse_cm, cases)}
    print("depth ss RMSE [cm] on the thesis profile; heave damping D33 [N s/m] across")
    print(f"{'':12s}" + "".join(f"{d:>9g}" for d in HEAVE_DAMPING_NSPM))
    for c in DEFAULT_CONTROLLERS:
        cells = []
        for d in HEAVE_DAMPING_NSPM:
            rmse, settled = results[c, d]
            cells.append(f"{'-' if rmse is None else f'{rmse:.2f}'}{'' if settled else '*':1s}".rjust(9))
        print(f"{c:12s}" + "".join(cells))
    print("(* never settled within 2 cm of the first level)")


if __name__ == "__main__":
    main()
