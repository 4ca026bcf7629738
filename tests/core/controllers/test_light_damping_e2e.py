"""End to end: the thesis profile on a hull with a sixth of App. E's heave damping.

Gains stay those tuned on the nominal scenario. l1_ext_pid's depth loop limit-cycles there;
l1_ext_sat's conservative design model is what keeps it tracking.
"""

from __future__ import annotations

import pytest

from acrov_core.experiments.runner import run_scenario


@pytest.fixture(scope="module")
def metrics():
    return {name: run_scenario("light-damping", name).metrics for name in ("l1_ext_pid", "l1_ext_sat")}


def test_l1_ext_sat_keeps_tracking_on_a_lightly_damped_hull(metrics):
    sat = metrics["l1_ext_sat"].depth
    assert sat.settling_time_s is not None
    assert sat.ss_rmse_m < 0.02
    assert not metrics["l1_ext_sat"].surfaced


def test_l1_ext_pid_limit_cycles_there(metrics):
    assert metrics["l1_ext_pid"].depth.settling_time_s is None
    assert metrics["l1_ext_pid"].depth.ss_rmse_m > 3 * metrics["l1_ext_sat"].depth.ss_rmse_m
