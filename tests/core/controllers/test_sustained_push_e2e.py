"""End to end: a push that holds the vehicle on the pool bottom for 8 s, then lets go.

Not one of the thesis' scenarios: a snagged tether or a diver's hand. It is where an
augmentation's integrator shows whether it winds up: the error is large for seconds and the
thrusters are saturated the whole time.
"""

from __future__ import annotations

import pytest

from acrov_core.environment import Impact
from acrov_core.runner import run_scenario
from acrov_core.scenarios import load_scenario

RELEASE_S = 34.0


@pytest.fixture(scope="module")
def runs():
    # The first level (0.4 m) holds from 15 s to 45 s; pitch ramps end at 25 s.
    scenario = load_scenario("nominal").model_copy(update={
        "name": "sustained-push", "duration_s": 45.0,
        "impacts": [Impact(t_s=RELEASE_S - 8.0, force_n=4.0, duration_s=8.0)],
    })
    return {name: run_scenario(scenario, name) for name in ("l1", "l1_ext_pid", "l1_ext_sat")}


def _rise_above_reference_m(run) -> float:
    ts = run.timeseries
    after = ts.t_s >= RELEASE_S
    return float(max(0.0, -ts.depth_error_m[after].min()))


def test_the_push_reaches_the_bottom(runs):
    ts = runs["l1"].timeseries
    assert ts.depth_m.max() > 0.9


def test_l1_ext_sat_does_not_overshoot_more_than_plain_l1(runs):
    assert _rise_above_reference_m(runs["l1_ext_sat"]) <= _rise_above_reference_m(runs["l1"]) + 0.01
    # l1_ext_pid's integrator winds up on the bottom and throws the vehicle 10 cm above the level.
    assert _rise_above_reference_m(runs["l1_ext_pid"]) > 0.1


def test_l1_ext_sat_comes_back_to_the_level(runs):
    m = runs["l1_ext_sat"].metrics
    assert m.impacts[0].recovery_time_s is not None
    assert abs(runs["l1_ext_sat"].timeseries.depth_error_m[-1]) < 0.02
