"""The server's depth limits come from the scenario's pool, as the simulated bottom does."""

from __future__ import annotations

from pathlib import Path

import pytest

from acrov_server.web.runtime import Runtime
from acrov_server.jobs.work import PlanArrays, Refused, parse_plan

from .conftest import settings_for

DIVE = b'{"name": "dive", "points": [{"t_s": 0, "depth_m": 0, "pitch_rad": 0}, ' \
       b'{"t_s": 120, "depth_m": 2.0, "pitch_rad": 0}]}'


def runtime_in_pool(tmp_path: Path, pool_depth_m: float) -> Runtime:
    scenario = tmp_path / "pool.toml"
    scenario.write_text(f'[trajectory]\nkind = "thesis"\n\n[environment]\npool_depth_m = {pool_depth_m}\n')
    return Runtime(settings_for(tmp_path, record=False, scenario=str(scenario)))


def test_a_deeper_pool_moves_the_servers_depth_limit(tmp_path: Path):
    runtime = runtime_in_pool(tmp_path, 3.0)
    hull = runtime.config.vehicle.hull_height_m
    assert runtime.config.environment.pool_depth_m == 3.0
    assert runtime.envelope.depth_max_m == pytest.approx(3.0 - hull)
    assert runtime.supervisor.depth_max_m == pytest.approx(3.0 - hull)
    assert runtime.limits.depth_max_m == pytest.approx(3.0 - hull)
    assert isinstance(parse_plan(DIVE, "application/json", "dive", runtime.limits), PlanArrays)


def test_the_thesis_pool_refuses_the_same_dive(tmp_path: Path):
    runtime = runtime_in_pool(tmp_path, 1.2)
    refused = parse_plan(DIVE, "application/json", "dive", runtime.limits)
    assert isinstance(refused, Refused) and "pool 1.2 m minus the hull height" in refused.problems[0]
