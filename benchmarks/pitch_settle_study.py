"""l1_ext_sat's pitch promise (issue 12, point 5): which gains settle the pitch as fast as PID's?

Prints one row per candidate: its nominal pitch settling on App. E's plant and on ``pool``
(the worst over the noise seeds, PID's worst in brackets), the nominal depth ss RMSE over
l1_ext_pid's (worst seed; PID and l1_ext_pid run on the same seed), how many seeds settle as
fast as PID, the rise above the level after an 8 s push to the bottom (worst seed; the run of
``tests/core/controllers/test_sustained_push_e2e.py``, which asks < 2 cm), App. E's buoyancy depth
RMSE over its nominal one (worst seed; ``test_comparison_e2e`` asks < 1.5: "the L1 family barely
notices the buoyancy change"), and whether it surfaced in a shipped thesis scenario (nominal,
buoyancy, impacts, light-damping, dam-scan, pool-nominal, pool-buoyancy, pool-impacts; the impacts
on every seed). A benchmark, not a test: docs/thesis-comparison.md quotes its table.

Run: ``.venv/bin/python benchmarks/pitch_settle_study.py [--seeds 1 2 3 4 5] [--only NAME ...]``
(about 50 s per candidate with five seeds here, 5 minutes for the six).
"""

from __future__ import annotations

import argparse
import functools
import math
from collections.abc import Mapping
from typing import Any

from acrov_core.plant.environment import Impact
from acrov_core.experiments.runner import run_scenario
from acrov_core.experiments.scenarios import Scenario, load_scenario

#: name -> partial l1_ext_sat gains over its defaults (``{}``: the defaults). The mechanisms:
#: the pitch reserve (``pitch_reserve``, l1_extended.scheduled_reserve) and the model-following
#: feedforward (``depth_feedforward``, controllers/feedforward.py); "quiet design" is the L1
#: design of the former preset PITCH_FIRST_DIVES (k_z 2, km_d 2, KP 10, KD 1.5).
QUIET = {"depth_k": 2.0, "depth_km_d": 2.0, "aug_depth_kp": 10.0, "aug_depth_kd": 1.5}
OFF = {"pitch_reserve": False, "depth_feedforward": False}
CANDIDATES: dict[str, dict[str, Any]] = {
    "neither (the defaults before)": OFF,
    "feedforward only": {"pitch_reserve": False},
    "reserve only": {"depth_feedforward": False},
    "reserve, quiet design": {"depth_feedforward": False, **QUIET},
    "reserve + feedforward (the defaults)": {},
    "reserve + feedforward, Dz 4 km_d 2": {"dz_nspm": 4.0, "depth_km_d": 2.0},
}

PLANTS = {"App. E": "nominal", "pool": "pool-nominal"}
SURFACING = ("nominal", "buoyancy", "impacts", "light-damping", "dam-scan", "pool-nominal", "pool-buoyancy",
             "pool-impacts")
RELEASE_S = 34.0


def sustained_push() -> Scenario:
    """The 8 s push to the bottom of test_sustained_push_e2e (released at 34 s, level 0.4 m)."""
    return load_scenario("nominal").model_copy(update={
        "name": "sustained-push", "duration_s": 45.0,
        "impacts": [Impact(t_s=RELEASE_S - 8.0, force_n=4.0, duration_s=8.0)]})


@functools.cache
def reference(scenario: str, controller: str, seed: int) -> Any:
    """A reference controller's metrics with its default gains."""
    return run_scenario(scenario, controller, seed=seed).metrics


def rise_above_level_m(gains: Mapping[str, Any], *, seed: int) -> float:
    """How far l1_ext_sat rises above its level after the push is released [m]."""
    ts = run_scenario(sustained_push(), "l1_ext_sat", gains=gains, seed=seed).timeseries
    after = ts.t_s >= RELEASE_S
    return float(max(0.0, -ts.depth_error_m[after].min()))


def _or_inf(value: float | None) -> float:
    """A metric, ``inf`` for never (a settling that did not happen, an RMSE never defined)."""
    return math.inf if value is None else value


def evaluate(gains: Mapping[str, Any], seeds: tuple[int, ...]) -> dict[str, Any]:
    """The candidate's figures (worst over ``seeds``)."""
    row: dict[str, Any] = {}
    nominal_rmse: dict[int, float] = {}
    for plant, scenario in PLANTS.items():
        settle, pid_settle, ratio = [], [], []
        for s in seeds:
            m = run_scenario(scenario, "l1_ext_sat", seed=s, gains=gains).metrics
            if scenario == "nominal":
                nominal_rmse[s] = _or_inf(m.depth.ss_rmse_m)
            settle.append(_or_inf(m.pitch.settling_time_s))
            pid_settle.append(_or_inf(reference(scenario, "pid", s).pitch.settling_time_s))
            ratio.append(_or_inf(m.depth.ss_rmse_m) / _or_inf(reference(scenario, "l1_ext_pid", s).depth.ss_rmse_m))
        row[plant] = (max(settle), max(pid_settle), max(ratio), sum(a <= b for a, b in zip(settle, pid_settle)))
    row["buoyancy_ratio"] = max(
        _or_inf(run_scenario("buoyancy", "l1_ext_sat", seed=s, gains=gains).metrics.depth.ss_rmse_m) / nominal_rmse[s]
        for s in seeds)
    row["rise_cm"] = 100 * max(rise_above_level_m(gains, seed=s) for s in seeds)
    row["surfaced"] = sorted({sc for sc in SURFACING for s in (seeds if "impacts" in sc else seeds[:1])
                              if run_scenario(sc, "l1_ext_sat", seed=s, gains=gains).metrics.surfaced})
    return row


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--only", nargs="+", default=None, help="candidates to run (default: all)")
    args = parser.parse_args(argv)
    seeds = tuple(args.seeds)
    names = args.only or list(CANDIDATES)
    print(f"seeds {seeds}; settling = worst seed [s] (PID's worst), RMSE ratio = worst seed vs l1_ext_pid")
    print("| candidate | App. E pitch settle [s] | pool pitch settle [s] | RMSE ratio App. E | RMSE ratio pool "
          "| seeds settled <= PID (E, pool) | push rise [cm] | App. E buoyancy / nominal RMSE | surfaced |", flush=True)
    print("|---|---|---|---|---|---|---|---|---|")
    for name in names:
        r = evaluate(CANDIDATES[name], seeds)
        e, p = r["App. E"], r["pool"]
        print(f"| {name} | {e[0]:.1f} ({e[1]:.1f}) | {p[0]:.1f} ({p[1]:.1f}) | {e[2]:.2f} | {p[2]:.2f} "
              f"| {e[3]}/{len(seeds)}, {p[3]}/{len(seeds)} | {r['rise_cm']:.1f} | {r['buoyancy_ratio']:.2f} | {', '.join(r['surfaced']) or 'no'} |",
              flush=True)


if __name__ == "__main__":
    main()
