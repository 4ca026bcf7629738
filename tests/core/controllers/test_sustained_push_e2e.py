"""End to end: a push that holds the vehicle on the pool bottom for 8 s, then lets go.

Not one of the thesis' scenarios: a snagged tether or a diver's hand. It is where an
augmentation's integrator shows whether it winds up: the error is large for seconds and the
thrusters are saturated the whole time.
"""

from __future__ import annotations

import pytest

from acrov_core.controllers.l1 import L1Gains
from acrov_core.controllers.l1_extended import L1ExtSatGains
from acrov_core.plant.environment import Impact
from acrov_core.experiments.runner import run_scenario
from acrov_core.experiments.scenarios import load_scenario

RELEASE_S = 34.0


@pytest.fixture(scope="module")
def runs():
    # The first level (0.4 m) holds from 15 s to 45 s; pitch ramps end at 25 s.
    scenario = load_scenario("nominal").model_copy(update={
        "name": "sustained-push", "duration_s": 45.0,
        "impacts": [Impact(t_s=RELEASE_S - 8.0, force_n=4.0, duration_s=8.0)],
    })
    runs = {name: run_scenario(scenario, name) for name in ("l1", "l1_ext_pid", "l1_ext_sat")}
    # Plain L1 with l1_ext_sat's own L1 design: what l1_ext_sat would do without its augmentation.
    sat_l1 = {k: v for k, v in L1ExtSatGains().model_dump().items() if k in L1Gains.model_fields}
    runs["l1 (l1_ext_sat's design)"] = run_scenario(scenario, "l1", gains=sat_l1)
    return runs


def _rise_above_reference_m(run) -> float:
    ts = run.timeseries
    after = ts.t_s >= RELEASE_S
    return float(max(0.0, -ts.depth_error_m[after].min()))


def test_the_push_reaches_the_bottom(runs):
    ts = runs["l1"].timeseries
    assert ts.depth_m.max() > 0.9


def test_l1_ext_sat_stays_within_the_band_above_the_level(runs):
    assert _rise_above_reference_m(runs["l1_ext_sat"]) < 0.02  # the 2 cm settling band
    # l1_ext_pid's integrator winds up on the bottom and throws the vehicle 10 cm above the level.
    assert _rise_above_reference_m(runs["l1_ext_pid"]) > 0.1


def test_the_augmentation_adds_no_overshoot_to_its_l1_loop(runs):
    assert _rise_above_reference_m(runs["l1_ext_sat"]) <= _rise_above_reference_m(runs["l1 (l1_ext_sat's design)"])


def test_l1_ext_sat_comes_back_to_the_level(runs):
    m = runs["l1_ext_sat"].metrics
    assert m.impacts[0].recovery_time_s is not None
    assert abs(runs["l1_ext_sat"].timeseries.depth_error_m[-1]) < 0.02
