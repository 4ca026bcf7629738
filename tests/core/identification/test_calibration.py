"""The pool plant's calibration: the committed fit's bounds, the optimiser on a cheap cost, the cells, the CLI."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from acrov_core.identification.calibrate import (
    CALIBRATION_CONTROLLERS,
    FIT_PARAMETERS,
    NEVER_RATIO,
    Cell,
    ParameterMap,
    compass_search,
    minimise_in_box,
    soft_l1_cost,
    table_cells,
    update_plant_text,
)
from acrov_core.cli import main
from acrov_core.experiments.metrics import DepthMetrics, PitchMetrics, RunMetrics
from acrov_core.experiments.plant_files import load_plant, plant_path
from acrov_core.experiments.thesis_data import THESIS_TABLE_8_3, thesis_scenario


def test_the_committed_pool_plant_has_every_value_inside_its_range():
    pool = load_plant("pool")
    assert set(FIT_PARAMETERS) <= set(pool.ranges)
    for key, rng in pool.ranges.items():
        value = pool.value(key)
        for v in value if isinstance(value, tuple) else (value,):
            assert rng.low <= v <= rng.high, key
    # the fitted file says so, and is not the pre-calibration one any more
    assert "calibrated" in pool.description.lower()


def test_a_tiny_fit_finds_the_minimum_of_a_cheap_cost_inside_the_box():
    target = np.array([0.8, 0.25])
    calls = []

    def cost(u: np.ndarray) -> float:
        calls.append(u.copy())
        return float(np.sum((u - target) ** 2))

    fit = minimise_in_box(cost, np.array([0.1, 0.9]), max_evals=40, seed=3)
    assert fit.evaluations == len(calls) <= 40
    assert all(((0.0 <= u) & (u <= 1.0)).all() for u in calls)
    assert fit.cost < 1e-3 and fit.cost <= cost(np.array([0.1, 0.9]))
    assert np.allclose(fit.u, target, atol=0.03)
    # the same seed gives the same fit
    assert np.array_equal(minimise_in_box(cost, np.array([0.1, 0.9]), max_evals=40, seed=3).u, fit.u)


def test_a_tiny_compass_fit_walks_to_a_corner_and_to_an_interior_minimum():
    def cost(u: np.ndarray) -> float:  # the first coordinate best on the face, the second at 0.3
        return float(-u[0] + (u[1] - 0.3) ** 2)

    fit = compass_search(cost, np.array([0.5, 0.5]), max_evals=30)
    assert fit.evaluations <= 30
    assert fit.u[0] == 1.0 and abs(fit.u[1] - 0.3) < 0.05
    assert all(((0.0 <= u) & (u <= 1.0)).all() for u, _ in fit.history)


def test_the_parameter_map_spans_each_range_log_or_linear():
    pool = load_plant("pool")
    pm = ParameterMap.from_plant(pool)
    ends = pm.to_values(np.zeros(len(pm.names))), pm.to_values(np.ones(len(pm.names)))
    for name, lo, hi in zip(pm.names, ends[0].values(), ends[1].values()):
        assert (lo, hi) == (pool.ranges[name].low, pool.ranges[name].high)
    assert dict(zip(pm.names, pm.log))["vehicle.damping_heave_nspm"]  # 0.05-3: a factor 60, log
    assert not dict(zip(pm.names, pm.log))["thrusters.dead_zone_n"]  # from 0: linear
    values = {n: float(pool.value(n)) for n in pm.names}
    assert pm.to_values(pm.to_unit(values)) == pytest.approx(values)


def _metrics(settling: float | None, rmse_m: float) -> RunMetrics:
    return RunMetrics(depth=DepthMetrics(settling_time_s=settling, ss_max_error_m=0.04, ss_rmse_m=rmse_m,
                                         error_at_15s_m=0.0),
                      pitch=PitchMetrics(settling_time_s=5.0, ss_max_error_rad=0.05, ss_rmse_rad=0.01),
                      rms_force_n=1.25, input_noise_n=0.1, saturation_fraction=(0.0, 0.0), surfaced=False, impacts=[])


def test_sixty_cells_a_never_counts_as_outside_2x_with_a_finite_residual():
    runs = {(s, c): _metrics(None if c == "pid" else 25.0, 0.011) for s in ("nominal", "buoyancy")
            for c in CALIBRATION_CONTROLLERS}
    cells = table_cells(runs)
    assert len(cells) == 60
    never = [c for c in cells if c.ours is None]
    assert len(never) == 2 and all(not c.within_2x and c.log_ratio == math.log(NEVER_RATIO) for c in never)
    assert math.isfinite(soft_l1_cost([c.log_ratio for c in cells]))
    inside = Cell("nominal", "pid", "x", "s", 1.0, 2.0, 1.0)
    outside = Cell("nominal", "pid", "x", "s", 1.0, 2.1, 1.0)
    assert inside.within_2x and not outside.within_2x
    assert soft_l1_cost([0.0]) == 0.0 and soft_l1_cost([math.log(2)]) == pytest.approx(2 * (math.sqrt(2) - 1))


def test_pool_scenarios_map_to_the_thesis_columns():
    assert [thesis_scenario(s) for s in ("nominal", "pool-nominal", "pool-buoyancy", "pool-impacts", "dam-scan")] == \
        ["nominal", "nominal", "buoyancy", "impacts", None]
    assert set(THESIS_TABLE_8_3) == {"nominal", "buoyancy", "impacts"}


def test_fitted_values_are_written_into_the_plant_file_keeping_its_comments():
    text = plant_path("pool").read_text()
    new = update_plant_text(text, {"vehicle.damping_heave_nspm": 0.75, "thrusters.time_constant_s": 0.125})
    assert "damping_heave_nspm = 0.75" in new and "time_constant_s = 0.125" in new
    assert [ln for ln in text.splitlines() if ln.startswith("#")] == [ln for ln in new.splitlines() if ln.startswith("#")]
    with pytest.raises(KeyError, match="no line for vehicle.mass_kgg"):
        update_plant_text(text, {"vehicle.mass_kgg": 1.0})


def test_calibrate_refuses_bad_input_on_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    assert main(["calibrate", "--plant", "nope"]) == 2
    assert "unknown plant 'nope'" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(plant_path("pool").read_text().replace("dead_zone_n = ", "dead_zone_n = 0.9 #", 1))
    assert main(["calibrate", "--plant", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "thrusters.dead_zone_n = 0.9 is outside its range [0, 0.5]" in err
    no_range = tmp_path / "appe.toml"
    no_range.write_text(plant_path("appendix-e").read_text())
    assert main(["calibrate", "--plant", str(no_range), "--no-impacts"]) == 2
    assert "no [ranges] entry for vehicle.damping_heave_nspm" in capsys.readouterr().err
