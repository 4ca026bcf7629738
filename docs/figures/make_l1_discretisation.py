"""Regenerates the numbers and figures of docs/l1-discretisation.md (run from the repo root).

    .venv/bin/python docs/figures/make_l1_discretisation.py
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from acrov_core.controllers.l1 import L1Controller  # noqa: E402
from acrov_core.experiments.runner import build_simulation  # noqa: E402
from acrov_core.experiments.scenarios import load_scenario  # noqa: E402
from acrov_core.experiments.metrics import compute_metrics  # noqa: E402

OUT = Path(__file__).resolve().parent


def run(gains, *, period_s=0.1, euler=False, duration=180.0, scenario="nominal"):
    sc = load_scenario(scenario)
    if period_s != 0.1:
        sc = sc.model_copy(update={"sensors": sc.sensors.model_copy(update={"period_s": period_s})})
    sim, _ = build_simulation(sc, "l1", gains=gains)
    if euler:
        sim.controller.law.predictor.discretise(exact=False)
    t0 = time.perf_counter()
    ts = sim.run(duration)
    wall = time.perf_counter() - t0
    e = ts.depth_m - ts.ref_depth_m
    ok = bool(np.all(np.isfinite(e)) and np.nanmax(np.abs(e[ts.t_s > 20])) < 0.3)
    sig = ts.internals["l1_sigma_hat_depth_n"]
    bound = gains.get("depth_bound_n", 2.0)
    at_bound = float(np.mean(np.abs(sig) >= 0.999 * bound))
    m = compute_metrics(ts)
    return ts, {"ok": ok, "ss_max_cm": None if m.depth.ss_max_error_m is None else 100 * m.depth.ss_max_error_m,
                "rmse_cm": None if m.depth.ss_rmse_m is None else 100 * m.depth.ss_rmse_m,
                "sigma_at_bound": at_bound, "noise_n": m.input_noise_n, "wall_s": wall}


def main() -> None:
    rows = []
    series = {}
    for gamma in (10.0, 100.0, 1e3, 1e4, 1e5):
        for label, kw, g in (
            ("gradient, Euler predictor, 1 step", {"euler": True}, {"substeps": 1}),
            ("gradient, exact predictor, 1 step", {}, {"substeps": 1}),
            ("gradient, exact predictor, 20 sub-steps", {}, {"substeps": 20}),
        ):
            gains = {"adaptation": "gradient", "depth_gamma": gamma, "pitch_gamma": gamma / 10, **g}
            ts, r = run(gains, **kw)
            rows.append({"law": label, "gamma_z": gamma, **r})
            series[(label, gamma)] = ts
            print(rows[-1], flush=True)
    for period in (0.05, 0.1, 0.2):
        ts, r = run({}, period_s=period)
        rows.append({"law": f"piecewise (default), T = {period} s", "gamma_z": None, **r})
        series[("piecewise", period)] = ts
        print(rows[-1], flush=True)
    (OUT / "l1_discretisation.json").write_text(json.dumps(rows, indent=2))

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ref = series[("piecewise", 0.1)]
    axes[0].plot(ref.t_s, 100 * ref.ref_depth_m, "k--", lw=1, label="reference")
    for key, col in ((("piecewise", 0.1), "tab:blue"), (("gradient, exact predictor, 20 sub-steps", 1e3), "tab:green"),
                     (("gradient, exact predictor, 1 step", 1e4), "tab:red")):
        ts = series[key]
        lab = f"{key[0]} ({'T' if key[0] == 'piecewise' else 'Gamma'} = {key[1]:g})"
        d = np.where(np.isfinite(ts.depth_m), ts.depth_m, np.nan)
        axes[0].plot(ts.t_s, 100 * d, color=col, lw=1, label=lab)
        axes[1].plot(ts.t_s, ts.internals["l1_sigma_hat_depth_n"], color=col, lw=0.8)
        axes[2].plot(ts.t_s, ts.thrust_n[:, 4] + ts.thrust_n[:, 5], color=col, lw=0.6)
    axes[0].invert_yaxis()
    axes[0].set_ylabel("depth [cm]")
    axes[0].legend(fontsize=7, loc="lower right")
    axes[1].set_ylabel("sigma_hat z [N]")
    axes[2].set_ylabel("F5 + F6 [N]")
    axes[2].set_xlabel("time [s]")
    axes[0].set_title("L1 at a 100 ms control period: piecewise-constant vs gradient laws (nominal)")
    fig.tight_layout()
    fig.savefig(OUT / "l1-discretisation.png", dpi=100)


if __name__ == "__main__":
    main()
