"""Can the simulated PID and l1_ext_pid surface under an impact, as the thesis' did in the pool?

The thesis (Table 8.3) reports that PID and the extended L1 surfaced under a large impact
applied by hand. This study looks for a push, or a plausible change of the plant, that
makes them surface in our simulator. It prints, per case, the shallowest true depth after
the last push [m] (the reference is 0.5 m; below 0 means the vehicle surfaced).

    .venv/bin/python benchmarks/surfacing_study.py            # about 40 s on 2 cores

Part 1 is the linear argument: the damping ratio of the PID heave loop, m s^2 + (D + Kd) s + Kp,
for the App. E plant and for much less damped ones. Part 2 replaces the 150 s impact of
``scenarios/impacts.toml`` by longer and stronger pushes. Part 3 changes the plant (heave and
pitch damping, the righting moment W zG, thrusters and sensors like the pool's) under the
shipped schedule.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

from acrov_core.controllers.pid import PIDGains
from acrov_core.plant.environment import Impact
from acrov_core.experiments.runner import run_scenario
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.plant.vehicle import VehicleParams
from _plants import Plant, on_plant, print_grid

CONTROLLERS = ("pid", "l1_ext_pid", "l1", "l1_ext_sat")
LAST_PUSH_S = 150.0
PUSHES = ((8.0, 0.3), (20.0, 0.3), (8.0, 3.0), (4.0, 8.0), (3.0, 10.0))  # (force N, duration s)
POOL_THRUSTERS = {"dead_zone_n": 0.3, "hysteresis_n": 0.3, "time_constant_s": 0.3}  # Fig. 7.4-like
PLANTS: dict[str, Plant] = {  # label: (vehicle, thruster and sensor overrides)
    "App. E": ({}, {}, {}),
    "D33 2": ({"damping_heave_nspm": 2.0}, {}, {}),
    "D33 0.5": ({"damping_heave_nspm": 0.5}, {}, {}),  # near Table 8.1's Dz = 0.2 "from free diving trials"
    "D33 0.5, D55 0.03, WzG 0.1": (  # and a pitch as weakly damped and righted as the pool's
        {"damping_heave_nspm": 0.5, "damping_pitch_nmsprad": 0.03, "righting_moment_nm": 0.1}, {}, {}),
    "pool thrusters": ({}, POOL_THRUSTERS, {"latency_s": 0.2}),
    "pool thrusters, D33 2": ({"damping_heave_nspm": 2.0}, POOL_THRUSTERS, {"latency_s": 0.2}),
}


def heave_damping_ratio(mass_kg: float, damping_nspm: float, kp: float, kd: float) -> float:
    """Damping ratio of m s^2 + (D + Kd) s + Kp, the PD part of the PID heave loop."""
    return (damping_nspm + kd) / (2.0 * math.sqrt(kp * mass_kg))


def shallowest_after_last_push(case: tuple) -> tuple:
    kind, knob, controller = case
    scenario = load_scenario("impacts")
    if kind == "push":
        force, duration = knob
        pushes = [i for i in scenario.impacts if i.t_s < LAST_PUSH_S]
        pushes.append(Impact(t_s=LAST_PUSH_S, force_n=force, duration_s=duration))
        scenario = scenario.model_copy(update={"impacts": pushes})
    else:
        scenario = on_plant(scenario, PLANTS[knob])
    ts = run_scenario(scenario, controller).timeseries
    return kind, knob, controller, float(ts.depth_m[ts.t_s >= LAST_PUSH_S].min())


def print_linear_argument() -> None:
    g, v = PIDGains(), VehicleParams()
    print("1. PID heave loop, damping ratio of m s^2 + (D + Kd) s + Kp (Kp 4.89 N/m, Kd 13.92 N s/m, m 3 kg)")
    for d in (v.damping_heave_nspm, 2.0, 0.5, 0.0):
        with_kd = heave_damping_ratio(v.mass_kg, d, g.depth_kp, g.depth_kd)
        without = heave_damping_ratio(v.mass_kg, d, g.depth_kp, 0.0)
        print(f"   D = {d:5.1f} N s/m: zeta = {with_kd:4.2f} (without Kd: {without:4.2f})")
    # At rest on the level the integral term holds the floatability down: I = -(W - B). At the
    # surface the proportional term asks Kp 0.5 m more down, so staying there needs I below
    # -(W - B) - Kp 0.5 m: a fall of Kp 0.5 m, i.e. an error integral of Kp 0.5 m / Ki.
    drop = g.depth_kp * 0.5
    print(f"   to stay at the surface above a 0.5 m level the integral term must fall by Kp x 0.5 m = {drop:.2f} N"
          f" (from {-v.floatability_n:+.2f} N to {-v.floatability_n - drop:+.2f} N),\n"
          f"   an error integral of {drop / g.depth_ki:.1f} m s; a 15 cm push recovered in 5 s gives about 0.15 m x 5 s / 2 = 0.4 m s")


def main() -> None:
    print_linear_argument()
    cases = [("push", p, c) for p in PUSHES for c in CONTROLLERS]
    cases += [("plant", p, c) for p in PLANTS for c in CONTROLLERS]
    with ProcessPoolExecutor(2) as pool:
        results = list(pool.map(shallowest_after_last_push, cases))
    depth = {(k, c): d for _, k, c, d in results}
    push_label = {f"{f:g} N x {d:g} s": (f, d) for f, d in PUSHES}
    print_grid("2. shallowest depth after the 150 s push [m], App. E plant", list(push_label), CONTROLLERS,
               lambda row, c: f"{depth[push_label[row], c]:.2f}")
    print_grid("3. shallowest depth after 150 s [m], the shipped pushes, other plants", list(PLANTS), CONTROLLERS,
               lambda row, c: f"{depth[row, c]:.2f}")
    print("   (D33 heave damping N s/m, D55 pitch damping N m s/rad, WzG righting moment N m; pool thrusters:\n"
          "    dead zone and backlash 0.3 N, lag 0.3 s, sensor latency 0.2 s. Controllers keep their defaults.)")


if __name__ == "__main__":
    main()
