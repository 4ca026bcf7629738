"""The pool plant's calibration: the committed fit's bounds, the optimiser on a cheap cost, the cells, the CLI."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import acrov_core.identification.calibrate as calibration
from acrov_core.identification.calibrate import (
    CALIBRATION_CONTROLLERS,
    FIT_PARAMETERS,
    NEVER_RATIO,
    Cell,
    ParameterMap,
    FIT_SCENARIOS,
    compass_search,
    global_search,
    minimise_in_box,
    population_size,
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


def test_the_global_stage_finds_the_deep_basin_a_local_search_misses():
    """A shallow basin at the start, a narrow deep one across the box at (0.83, 0.77) off the compass' axes."""
    batches: list[int] = []

    def cost(u: np.ndarray) -> float:
        shallow = 0.6 * float(np.sum((u - 0.2) ** 2)) + 0.2
        return min(shallow, -1.0 + 30.0 * float(np.sum((u - np.array([0.83, 0.77])) ** 2)))

    def costs(points: np.ndarray) -> list[float]:
        batches.append(len(points))
        return [cost(u) for u in points]

    x0 = np.array([0.2, 0.2])
    assert compass_search(cost, x0, max_evals=60).cost == pytest.approx(0.2)  # stuck in the shallow basin
    fit = global_search(costs, x0, max_evals=120, seed=5)
    n = population_size(120, 2)
    assert n == 10 and batches[0] == n and set(batches) == {n}  # the population, then whole generations
    assert fit.evaluations == sum(batches) <= 120
    assert np.array_equal(fit.history[0][0], x0)  # the start is the first member
    assert all(((0.0 <= u) & (u <= 1.0)).all() for u, _ in fit.history)
    assert fit.cost < -0.9 and np.allclose(fit.u, [0.83, 0.77], atol=0.06)
    again = global_search(costs, x0, max_evals=120, seed=5)
    assert np.array_equal(again.u, fit.u) and again.cost == fit.cost  # seeded: the same search
    small = global_search(costs, x0, max_evals=3, seed=5)  # no room for a generation: the design alone
    assert small.evaluations == 3 and np.array_equal(small.history[0][0], x0)


def _fake_runs(plant_toml: str, scenario: str, controller: str) -> RunMetrics:
    """Every cell is the thesis' value times 1 + |ln(heave damping / 1 N s/m)| + 2 hysteresis [N]."""
    data = tomllib.loads(plant_toml)
    factor = 1.0 + abs(math.log(data["vehicle"]["damping_heave_nspm"])) + 2.0 * data["thrusters"]["hysteresis_n"]
    e = THESIS_TABLE_8_3[{v: k for k, v in FIT_SCENARIOS.items()}[scenario]][controller]

    def x(v: float | None) -> float:
        return factor * (1.0 if v is None else v)

    return RunMetrics(depth=DepthMetrics(settling_time_s=x(e.depth_settling_time_s), ss_max_error_m=x(e.depth_ss_max_error_m),
                                         ss_rmse_m=x(e.depth_ss_rmse_m), error_at_15s_m=0.0),
                      pitch=PitchMetrics(settling_time_s=x(e.pitch_settling_time_s), ss_max_error_rad=x(e.pitch_ss_max_error_rad),
                                         ss_rmse_rad=x(e.pitch_ss_rmse_rad)),
                      rms_force_n=x(e.rms_force_n), input_noise_n=x(e.input_noise_n), saturation_fraction=(0.0, 0.0),
                      surfaced=False, impacts=[])


def test_calibrate_with_a_global_stage_writes_values_inside_their_ranges_only_with_out(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(calibration, "_run_metrics", _fake_runs)  # a cheap plant: the CLI's plumbing, not the physics
    args = ["calibrate", "--plant", "pool-estimates", "--global-evals", "24", "--max-evals", "12", "--workers", "1",
            "--no-impacts", "--no-progress", "--json"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["global_evaluations"] == 20 and first["evaluations"] == 32  # 5 members x 4 generations, then 12
    assert first["start_within_2x"] == 0 and first["within_2x"] == 60 > first["start_within_2x"]
    assert first["cost"] <= first["global_cost"] < first["start_cost"]
    assert first["most_within_2x"] == 60  # the count seen over every evaluation, beside the cost's best
    assert set(first["most_within_2x_values"]) == set(FIT_PARAMETERS)
    for name, p in first["parameters"].items():
        assert p["low"] <= p["value"] <= p["high"], name
    assert list(tmp_path.iterdir()) == []  # printed only
    out = tmp_path / "fitted.toml"
    out.write_text(plant_path("pool-estimates").read_text())
    assert main([*args, "--out", str(out)]) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["parameters"] == first["parameters"]  # seeded: the same fit
    written = load_plant(out)  # loads: inside its ranges
    assert {n: written.value(n) for n in FIT_PARAMETERS} == {n: p["value"] for n, p in first["parameters"].items()}
    with pytest.raises(SystemExit) as refused:  # argparse's usage error: one line, exit 2, nothing run
        main([*args[:3], "--global-evals", "-1"])
    assert refused.value.code == 2
    assert "expected global evaluations in 0..100000, got -1" in capsys.readouterr().err
