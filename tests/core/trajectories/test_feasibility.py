"""Feasibility reads the pool's depth from the scenario's environment."""

from __future__ import annotations

import pytest

from acrov_core.plant.environment import EnvironmentParams
from acrov_core.experiments.scenarios import Scenario
from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.trajectories import Trajectory, check_feasibility, envelope
from acrov_core.plant.vehicle import VehicleParams

HULL_M = VehicleParams().hull_height_m


def descent_to(depth_m: float) -> Trajectory:
    """A slow dive (peak 0.031 m/s at 2 m over 120 s) to ``depth_m``, held for 10 s."""
    return Trajectory.model_validate(dict(name="dive", points=[{"t_s": 0, "depth_m": 0, "pitch_rad": 0},
                                           {"t_s": 120, "depth_m": depth_m, "pitch_rad": 0},
                                           {"t_s": 130, "depth_m": depth_m, "pitch_rad": 0}]))


def verdict(plan: Trajectory, scenario: Scenario):
    config = scenario.config()
    return check_feasibility(plan, vehicle=config.vehicle, thrusters=config.thrusters, environment=config.environment)


def test_a_deeper_pool_allows_deeper_plans():
    deep = Scenario(name="deep", environment=EnvironmentParams(pool_depth_m=3.0))
    plan = descent_to(2.0)
    assert not check_feasibility(plan).ok  # the thesis' 1.2 m pool
    f = verdict(plan, deep)
    assert f.ok, f.errors
    assert f.envelope.pool_depth_m == 3.0
    assert f.envelope.depth_max_m == pytest.approx(3.0 - HULL_M)


def test_a_shallower_pool_refuses_what_the_thesis_pool_allows():
    shallow = Scenario(name="shallow", environment=EnvironmentParams(pool_depth_m=0.8))
    plan = descent_to(0.7)
    assert check_feasibility(plan).ok
    f = verdict(plan, shallow)
    assert not f.ok
    assert f"deepest allowed depth {0.8 - HULL_M:.3f} m (pool 0.8 m minus the hull height" in f.errors[0]


def test_an_explicit_limit_overrides_the_pool():
    env = envelope(VehicleParams(), ThrusterParams(), environment=EnvironmentParams(pool_depth_m=3.0),
                   depth_max_m=1.0)
    assert env.depth_max_m == 1.0 and env.pool_depth_m == 3.0
