"""End to end: the thesis' qualitative findings on its scenarios (acrov compare's grid)."""

from __future__ import annotations

import pytest

from acrov_core.identification.calibrate import count_within, table_cells
from acrov_core.experiments.compare import DEFAULT_CONTROLLERS, DEFAULT_SCENARIOS, run_grid
from acrov_core.experiments.thesis_data import thesis_scenario

#: Measured on the committed pool plant (docs/pool-plant.md; the issue's target is 48).
POOL_CELLS_WITHIN_2X = 49


@pytest.fixture(scope="module")
def grid():
    runs = run_grid(DEFAULT_SCENARIOS, DEFAULT_CONTROLLERS, workers=2, progress=False)
    return {(r.scenario, r.controller): r.metrics for r in runs}


def test_plain_l1_lags_twice_as_much_as_l1_ext_pid(grid):
    assert grid["nominal", "l1"].depth.ss_max_error_m > 2 * grid["nominal", "l1_ext_pid"].depth.ss_max_error_m


def test_l1_ext_pid_reaches_the_first_level_first(grid):
    t = grid["nominal", "l1_ext_pid"].depth.settling_time_s
    assert t is not None
    assert t <= grid["nominal", "pid"].depth.settling_time_s
    assert t <= grid["nominal", "l1"].depth.settling_time_s


def test_nasf_dives_at_once(grid):
    assert abs(grid["nominal", "nasf"].depth.error_at_15s_m) < abs(grid["nominal", "pid"].depth.error_at_15s_m)


@pytest.mark.parametrize("name", ["l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat"])
def test_l1_family_barely_notices_the_buoyancy_change(grid, name):
    assert grid["buoyancy", name].depth.ss_rmse_m < 1.5 * grid["nominal", name].depth.ss_rmse_m


def test_pid_settles_later_with_more_buoyancy(grid):
    assert grid["buoyancy", "pid"].depth.settling_time_s > grid["nominal", "pid"].depth.settling_time_s


def _mean_recovery(m):
    times = [i.recovery_time_s for i in m.impacts]
    assert times and all(t is not None for t in times)
    return sum(times) / len(times)


def test_l1_recovers_from_impacts_faster_than_pid(grid):
    assert _mean_recovery(grid["impacts", "l1"]) < _mean_recovery(grid["impacts", "pid"])


def test_l1_ext_sat_never_surfaces_and_tracks_like_l1_ext_pid(grid):
    for s in DEFAULT_SCENARIOS:
        assert not grid[s, "l1_ext_sat"].surfaced
    assert grid["nominal", "l1_ext_sat"].depth.ss_rmse_m <= 1.1 * grid["nominal", "l1_ext_pid"].depth.ss_rmse_m


def test_on_appendix_e_nobody_surfaces_under_the_very_large_impact(grid):
    # The measured outcome on App. E's plant (the thesis' PID overdamps its heave, zeta >= 1.8 for any hull
    # damping: benchmarks/surfacing_study.py); the thesis' surfacing is a prediction on `pool` (below).
    assert not grid["impacts", "pid"].surfaced and not grid["impacts", "l1_ext_pid"].surfaced


# The pitch reserve and the model-following feedforward keep the pitch in its band through the pitched dive
# (each is needed: test_l1_extended_reserve; seeds 1-5: benchmarks/pitch_settle_study.py).
def test_l1_ext_sat_pitch_settles_as_fast_as_pid(grid):
    settling = grid["nominal", "l1_ext_sat"].pitch.settling_time_s
    assert settling is not None and settling <= grid["nominal", "pid"].pitch.settling_time_s


# --- the calibrated pool plant (docs/pool-plant.md): Table 8.3's nominal and buoyancy cells were fitted,
# --- the impacts row is the validation set: its findings are predictions.

POOL_SCENARIOS = ("pool-nominal", "pool-buoyancy", "pool-impacts")
POOL_CONTROLLERS = ("pid", "nasf", "l1", "l1_ext_pid", "l1_ext_sat")


@pytest.fixture(scope="module")
def pool():
    runs = run_grid(POOL_SCENARIOS, POOL_CONTROLLERS, workers=2, progress=False)
    return {(thesis_scenario(r.scenario), r.controller): r.metrics for r in runs}


def test_pool_cells_within_2x_of_table_8_3(pool):
    cells = table_cells(pool)
    assert len(cells) == 60
    assert count_within(cells) >= POOL_CELLS_WITHIN_2X


def test_pool_l1_ext_sat_never_surfaces_and_tracks_like_l1_ext_pid(pool):
    for s in ("nominal", "buoyancy", "impacts"):
        assert not pool[s, "l1_ext_sat"].surfaced
    assert pool["nominal", "l1_ext_sat"].depth.ss_rmse_m <= 1.1 * pool["nominal", "l1_ext_pid"].depth.ss_rmse_m


def test_pool_l1_ext_sat_pitch_settles_as_fast_as_pid(pool):
    settling = pool["nominal", "l1_ext_sat"].pitch.settling_time_s
    assert settling is not None and settling <= pool["nominal", "pid"].pitch.settling_time_s


def test_pool_pid_has_the_smallest_steady_state_depth_errors(pool):
    # Table 8.3's ranking (ch. 8.7: "its maximal error and its RMSE are the smallest"); not so on App. E's plant.
    for metric in ("ss_max_error_m", "ss_rmse_m"):
        pid = getattr(pool["nominal", "pid"].depth, metric)
        assert all(pid < getattr(pool["nominal", c].depth, metric) for c in ("nasf", "l1", "l1_ext_pid"))


def test_pool_nasf_dives_at_once_and_pid_settles_later_with_more_buoyancy(pool):
    assert abs(pool["nominal", "nasf"].depth.error_at_15s_m) < abs(pool["nominal", "pid"].depth.error_at_15s_m)
    assert pool["buoyancy", "pid"].depth.settling_time_s > pool["nominal", "pid"].depth.settling_time_s


@pytest.mark.parametrize("name", ["l1", "l1_ext_pid"])
def test_pool_l1_family_barely_notices_the_buoyancy_change(pool, name):
    assert pool["buoyancy", name].depth.ss_rmse_m < 1.5 * pool["nominal", name].depth.ss_rmse_m


# The impacts row, as predictions on the calibrated plant (the pushes sized to 5-15 cm and 6 deg, not fitted).

@pytest.mark.xfail(strict=True, reason="prediction failed, measured: on the calibrated pool plant the 15 cm push "
                                       "overshoots PID by 14.7 cm and l1_ext_pid by 15.2 cm, neither surfaces (the "
                                       "fit makes the heave well damped: 3 N s/m + 10 v|v|, lag and hysteresis 0); "
                                       "a 1 s hand push sized to the same displacements did not surface them either: "
                                       "docs/thesis-comparison.md")
def test_pool_pid_and_l1_ext_pid_surface_under_the_very_large_impact(pool):
    assert pool["impacts", "pid"].surfaced and pool["impacts", "l1_ext_pid"].surfaced


@pytest.mark.xfail(strict=True, reason="prediction failed, measured: on the calibrated pool plant L1's mean depth "
                                       "recovery is 9.1 s against PID's 3.8 s (means over the four pushes): "
                                       "docs/thesis-comparison.md")
def test_pool_l1_recovers_from_impacts_faster_than_pid(pool):
    assert _mean_recovery(pool["impacts", "l1"]) < _mean_recovery(pool["impacts", "pid"])
