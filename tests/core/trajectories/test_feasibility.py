"""Feasibility reads the pool's depth from the scenario's environment."""

from __future__ import annotations

import numpy as np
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


def _bluerov2_move(rate_mps: float, down: bool) -> Trajectory:
    d0, d1 = (1.0, 25.0) if down else (25.0, 1.0)
    t1 = 5.0 + 24.0 / rate_mps
    return Trajectory.model_validate(dict(name="move", points=[
        {"t_s": 0, "depth_m": d0, "pitch_rad": 0}, {"t_s": 5, "depth_m": d0, "pitch_rad": 0},
        {"t_s": t1, "depth_m": d1, "pitch_rad": 0}, {"t_s": t1 + 5, "depth_m": d1, "pitch_rad": 0}]))


def test_the_bluerov2_is_judged_on_its_geometrys_reach_both_ways():
    """Its T200s push 206 N down but 160 N up (the heave-pitch polygon): a move whose peak needs 205 N is flown
    down and refused up, where the equivalent pair's 160 N both ways refused both."""
    config = Scenario(name="b", plant="bluerov2-heavy").config()
    down, up = (check_feasibility(_bluerov2_move(3.0, d), vehicle=config.vehicle, thrusters=config.thrusters,
                                  environment=config.environment) for d in (True, False))
    assert down.ok and "of the vertical thrusters' reach" in down.warnings[0], down.errors
    assert down.peak_thrust_n[0] == pytest.approx(51.25, abs=0.05)  # each front vertical, a quarter of the heave
    assert not up.ok and "ascent rate" in up.errors[0] and "-159.65 to +205.94 N" in up.errors[0], up.errors
    env = down.envelope
    # The steady rates are held by the linear and the quadratic damping (33 w + 190 w^2 = F): about 1 m/s, not the
    # 6.3 m/s of the linear term alone.
    def steady(force_n: float) -> float:
        return max(np.roots([190.0, 33.0, -force_n]).real)
    assert env.max_descent_rate_mps == pytest.approx(steady(4 * 51.485 + 0.982), rel=1e-12)
    assert env.max_ascent_rate_mps == pytest.approx(steady(4 * 39.913 - 0.982), rel=1e-12)
    assert 0.9 < env.max_descent_rate_mps < 1.0 and 0.8 < env.max_ascent_rate_mps < 0.9
