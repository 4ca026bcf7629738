"""End to end: the thesis' qualitative findings on its scenarios (acrov compare's grid)."""

from __future__ import annotations

import pytest

from acrov_core.compare import DEFAULT_CONTROLLERS, DEFAULT_SCENARIOS, run_grid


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


@pytest.mark.xfail(strict=True, reason="the thesis' PID overdamps App. E's heave (zeta >= 1.8 for any hull damping), "
                                       "so no push surfaces it: benchmarks/surfacing_study.py, "
                                       "docs/thesis-comparison.md")
def test_pid_and_l1_ext_pid_surface_under_the_very_large_impact(grid):
    assert grid["impacts", "pid"].surfaced and grid["impacts", "l1_ext_pid"].surfaced
