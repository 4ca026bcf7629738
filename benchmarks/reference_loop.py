"""The gap to the limit (issue 35, item 4): our closed loop beside a plain compiled reference loop, in one run.

The reference is what a hand-written compiled simulator of the same vehicle costs: the 12-state
Fossen model of the nominal scenario's AC-ROV (App. E's rigid-body mass and inertia, linear and
quadratic damping, restoring force and moment, full Euler kinematics), RK4 at the plant's step
(100 Hz), a depth and pitch PID at the control rate (10 Hz) on noisy measurements, the two vertical
thrusters' allocation with saturation, the nominal scenario's plan interpolated linearly, 180 s.
One ``numba.njit`` function, no Python in the loop. It is not our simulator (no thruster dynamics,
no dead zone, no free surface, no sensor model beyond white noise, no recording): it is the floor
the issue's 10 000x target is measured against.

Our loop is ``acrov_core.experiments.runner.benchmarks`` (what ``acrov bench`` prints), PID and
L1 on App. E. Both are timed in process CPU time, best of N (a shared machine's other jobs do not
count), after an untimed warm-up (compilation).

Run: ``.venv/bin/python benchmarks/reference_loop.py [--repeats 9] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

DURATION_S = 180.0


def _parameters() -> dict[str, Any]:
    """The nominal scenario's vehicle, thrusters, rates and plan, as plain arrays."""
    from acrov_core.experiments.scenarios import load_scenario

    scenario = load_scenario("nominal")
    config = scenario.config()
    v = config.vehicle
    plan = scenario.build_trajectory()
    vertical = [u for u in config.thrusters.geometry_units if abs(u.axis[2]) > 0.5]  # the front and rear pair
    lever_m = float(np.mean([abs(u.position_m[0]) for u in vertical]))
    limit_n = min(float(u.limit_forward_n) for u in vertical if u.limit_forward_n is not None)
    return {
        "mass": np.asarray(v.total_mass_diag, dtype=float),
        "damping": np.asarray(v.damping_diag, dtype=float),
        "quadratic": np.asarray(v.quadratic_damping_diag, dtype=float),
        "floatability_n": float(v.floatability_n), "righting_nm": float(v.righting_moment_nm),
        "lever_m": lever_m, "limit_n": limit_n,
        "plant_dt_s": float(config.plant_dt_s), "control_dt_s": float(config.control_period_s),
        "plan_t": np.array([p.t_s for p in plan.points]), "plan_z": np.array([p.depth_m for p in plan.points]),
        "plan_theta": np.array([p.pitch_rad for p in plan.points]),
    }


def _compile() -> Any:
    from numba import njit

    @njit(cache=False, fastmath=False)
    def derivative(x: np.ndarray, tau: np.ndarray, mass: np.ndarray, damping: np.ndarray, quadratic: np.ndarray,
                   floatability: float, righting: float, out: np.ndarray) -> None:
        phi, theta, psi = x[3], x[4], x[5]
        nu = x[6:]
        cphi, sphi, cth, sth, cpsi, spsi = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                            math.cos(psi), math.sin(psi))
        u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
        # eta_dot = J(eta) nu (Fossen 2011, eq. 2.40)
        out[0] = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * v + (spsi * sphi + cpsi * cphi * sth) * w
        out[1] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * v + (-cpsi * sphi + sth * spsi * cphi) * w
        out[2] = -sth * u + cth * sphi * v + cth * cphi * w
        out[3] = p + sphi * sth / cth * q + cphi * sth / cth * r
        out[4] = cphi * q - sphi * r
        out[5] = sphi / cth * q + cphi / cth * r
        # M nu_dot = tau - C(nu) nu - D(nu) nu - g(eta); diagonal M, its rigid-body Coriolis
        m1, m2, m3, m4, m5, m6 = mass[0], mass[1], mass[2], mass[3], mass[4], mass[5]
        cor = (m3 * w * q - m2 * v * r, -m3 * w * p + m1 * u * r, m2 * v * p - m1 * u * q,
               (m6 - m5) * q * r + (m3 - m2) * v * w, (m4 - m6) * p * r + (m1 - m3) * u * w,
               (m5 - m4) * p * q + (m2 - m1) * u * v)
        # W - B and the righting moment along the body axes (eq. 4.6)
        restoring = (floatability * sth, -floatability * cth * sphi, -floatability * cth * cphi,
                     righting * cth * sphi, righting * sth, 0.0)
        for i in range(6):
            drag = damping[i] * nu[i] + quadratic[i] * abs(nu[i]) * nu[i]
            out[6 + i] = (tau[i] - cor[i] - drag - restoring[i]) / mass[i]

    @njit(cache=False)
    def run(duration: float, plant_dt: float, control_dt: float, mass: np.ndarray, damping: np.ndarray,
            quadratic: np.ndarray, floatability: float, righting: float, lever: float, limit: float,
            plan_t: np.ndarray, plan_z: np.ndarray, plan_theta: np.ndarray, seed: int) -> tuple[float, float]:
        np.random.seed(seed)
        x = np.zeros(12)
        tau = np.zeros(6)
        k1, k2, k3, k4, tmp = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12)
        kp_z, ki_z, kd_z, kp_th, ki_th, kd_th = 4.9, 0.46, 13.9, 0.1, 0.3, 0.05
        int_z = int_th = 0.0
        prev_z = prev_th = 0.0
        substeps = int(round(control_dt / plant_dt))
        periods = int(round(duration / control_dt))
        squared = 0.0
        for k in range(periods):
            t = k * control_dt
            z_ref = np.interp(t, plan_t, plan_z)
            th_ref = np.interp(t, plan_t, plan_theta)
            z_meas = x[2] + 0.002 * np.random.randn()
            th_meas = x[4] + 0.002 * np.random.randn()
            e_z, e_th = z_ref - z_meas, th_ref - th_meas
            int_z += e_z * control_dt
            int_th += e_th * control_dt
            heave = kp_z * e_z + ki_z * int_z - kd_z * (z_meas - prev_z) / control_dt - floatability
            pitch = kp_th * e_th + ki_th * int_th - kd_th * (th_meas - prev_th) / control_dt + righting * math.sin(th_meas)
            prev_z, prev_th = z_meas, th_meas
            front = min(max(0.5 * heave - 0.5 * pitch / lever, -limit), limit)  # eq. 7.4's vertical pair
            rear = min(max(0.5 * heave + 0.5 * pitch / lever, -limit), limit)
            tau[2] = front + rear
            tau[4] = lever * (rear - front)
            for _ in range(substeps):  # RK4 without allocating: the arrays are reused every step
                derivative(x, tau, mass, damping, quadratic, floatability, righting, k1)
                for i in range(12):
                    tmp[i] = x[i] + 0.5 * plant_dt * k1[i]
                derivative(tmp, tau, mass, damping, quadratic, floatability, righting, k2)
                for i in range(12):
                    tmp[i] = x[i] + 0.5 * plant_dt * k2[i]
                derivative(tmp, tau, mass, damping, quadratic, floatability, righting, k3)
                for i in range(12):
                    tmp[i] = x[i] + plant_dt * k3[i]
                derivative(tmp, tau, mass, damping, quadratic, floatability, righting, k4)
                for i in range(12):
                    x[i] += plant_dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            squared += (z_ref - x[2]) ** 2
        return math.sqrt(squared / periods), x[2]

    return run


def reference(repeats: int) -> dict[str, Any]:
    """The reference loop's best CPU time of ``repeats`` 180 s runs, and what it flew (depth RMSE)."""
    p = _parameters()
    run = _compile()
    args = (DURATION_S, p["plant_dt_s"], p["control_dt_s"], p["mass"], p["damping"], p["quadratic"],
            p["floatability_n"], p["righting_nm"], p["lever_m"], p["limit_n"], p["plan_t"], p["plan_z"],
            p["plan_theta"])
    run(1.0, *args[1:], 1)  # compile, untimed
    cpus = []
    rmse = final = math.nan
    for k in range(repeats):
        c0 = time.process_time()
        rmse, final = run(*args, k)
        cpus.append(time.process_time() - c0)
    best = min(cpus)
    return {"cpu_best_seconds": best, "cpu_best_realtime_factor": DURATION_S / best, "depth_rmse_m": rmse,
            "final_depth_m": final, "plant_dt_s": p["plant_dt_s"], "control_dt_s": p["control_dt_s"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="timed runs of each loop (best is reported)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    from acrov_core.experiments.runner import benchmarks

    ref = reference(args.repeats)
    ours = benchmarks([("pid", "appendix-e"), ("l1", "appendix-e")], repeats=args.repeats, engine="auto")
    out = {"reference": ref, "ours": ours,
           "gap": {o["controller"]: o["cpu_best_seconds"] / ref["cpu_best_seconds"] for o in ours}}
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"180 s closed loop, App. E's AC-ROV, best of {args.repeats} in process CPU time:")
    print(f"  reference (one njit function: 12 states, RK4 at {1 / ref['plant_dt_s']:.0f} Hz, PID at "
          f"{1 / ref['control_dt_s']:.0f} Hz): {ref['cpu_best_seconds'] * 1e3:.2f} ms = "
          f"{ref['cpu_best_realtime_factor']:,.0f}x real time (depth RMSE {ref['depth_rmse_m'] * 100:.2f} cm)")
    for o in ours:
        print(f"  ours, {o['controller']:<3} ({o['engine']} plant): {o['cpu_best_seconds'] * 1e3:.1f} ms = "
              f"{o['cpu_best_realtime_factor']:,.0f}x real time: {out['gap'][o['controller']]:.1f}x the reference")
    print("  issue 35's targets: PID >= 10 000x, every controller >= 5 000x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
