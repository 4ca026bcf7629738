"""The reference source's rules, period by period (no loop, no server).

Auto axes hold their setpoint and the stick moves it at its slew rate, inside the envelope;
manual axes follow the measurement; a plan flies a transition to its first point, then its
own references, then holds its last point, and says so at each phase change, once.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.trajectories import Interpolation, PlanReference, envelope
from acrov_core.plant.vehicle import VehicleParams
from acrov_server.control.modes import Active, Mode
from acrov_server.control.pilot_input import PilotCommand
from acrov_server.control.reference_source import PITCH_INPUT_RATE_RADPS, ReferenceSource
from acrov_server.settings import Settings
from acrov_server.control.store import FlyingPlan

PERIOD_S = 0.1
AUTO = Mode(active=Active.auto, auto_depth=True, auto_pitch=True)
DEPTH_ONLY = Mode(active=Active.auto, auto_depth=True, auto_pitch=False)


@pytest.fixture
def events() -> list[tuple[str, dict[str, Any]]]:
    return []


@pytest.fixture
def source(events: list[tuple[str, dict[str, Any]]]) -> ReferenceSource:
    settings = Settings(token="reference-source-test")
    env = envelope(VehicleParams(), ThrusterParams())
    src = ReferenceSource(settings, env, period_s=PERIOD_S, record=lambda kind, **data: events.append((kind, data)))
    src.hold(0.3, 0.0)
    return src


def plan(depth_m: list[float], t_s: list[float]) -> FlyingPlan:
    t, d = np.array(t_s), np.array(depth_m)
    return FlyingPlan("p1", "test plan", float(t[-1]), float(d[0]), 0.0,
                      PlanReference(t, d, np.zeros_like(d), Interpolation.pchip))


def test_a_centred_stick_holds_the_setpoint(source: ReferenceSource) -> None:
    for _ in range(20):
        ref = source.auto(AUTO, PilotCommand(), measured=(0.5, 0.05))
    assert ref.depth_m == pytest.approx(0.3) and ref.pitch_rad == pytest.approx(0.0)
    assert ref.depth_rate_mps == pytest.approx(0.0)


def test_full_stick_moves_the_setpoint_at_the_slew_rate(source: ReferenceSource) -> None:
    source.auto(AUTO, PilotCommand(heave=1.0, pitch=1.0), measured=(0.3, 0.0))
    rate = source.settings.depth_rate_limit_mps
    assert source.depth.target == pytest.approx(0.3 + rate * PERIOD_S)
    assert source.pitch.target == pytest.approx(PITCH_INPUT_RATE_RADPS * PERIOD_S)


def test_the_stick_cannot_push_a_setpoint_out_of_the_envelope(source: ReferenceSource) -> None:
    env = source.envelope
    for _ in range(2000):
        source.auto(AUTO, PilotCommand(heave=1.0, pitch=-1.0), measured=(0.3, 0.0))
    assert source.depth.target == pytest.approx(env.depth_max_m)
    assert source.pitch.target == pytest.approx(-env.max_pitch_rad)
    for _ in range(2000):
        source.auto(AUTO, PilotCommand(heave=-1.0, pitch=1.0), measured=(0.3, 0.0))
    assert source.depth.target == pytest.approx(env.depth_min_m)
    assert source.pitch.target == pytest.approx(env.max_pitch_rad)


def test_the_reference_moves_within_its_rate_bound(source: ReferenceSource) -> None:
    source.set_targets(0.8, None)
    refs = [source.auto(AUTO, PilotCommand(), measured=(0.3, 0.0)) for _ in range(100)]
    steps = np.diff([0.3] + [r.depth_m for r in refs])
    assert np.all(steps <= source.settings.depth_rate_limit_mps * PERIOD_S + 1e-12)
    assert refs[-1].depth_m > 0.3


def test_a_manual_axis_follows_the_measurement(source: ReferenceSource) -> None:
    ref = source.auto(DEPTH_ONLY, PilotCommand(pitch=1.0), measured=(0.3, 0.07))
    assert ref.pitch_rad == 0.07 and ref.pitch_rate_radps == 0.0
    assert source.pitch.target == 0.0  # the stick does not move a manual axis' setpoint


def test_a_plan_flies_transition_running_finished_and_says_each_once(
        source: ReferenceSource, events: list[tuple[str, dict[str, Any]]]) -> None:
    run = source.start(plan([0.5, 0.6], [0.0, 2.0]))
    assert run.phase == "transition" and source.depth.target == 0.5
    t = 0.0
    while run.phase == "transition":
        ref = source.from_plan(t)
        t += PERIOD_S
        assert t < 60.0, "the transition never reached the plan's first point"
    assert run.started_t_s is not None and ref.depth_m == pytest.approx(0.5, abs=0.003)
    while run.phase == "running":
        ref = source.from_plan(t)
        t += PERIOD_S
    assert ref.depth_m == pytest.approx(0.6)
    assert source.from_plan(t + 10.0).depth_m == pytest.approx(0.6)  # holds its last point
    assert [kind for kind, _ in events] == ["trajectory_running", "trajectory_finished"]
    assert all(data == {"id": "p1"} for _, data in events)


def test_targets_are_the_plans_reference_once_it_runs(source: ReferenceSource) -> None:
    run = source.start(plan([0.5, 0.6], [0.0, 2.0]), at_t_s=0.0)
    assert run.phase == "running"
    ref = source.from_plan(1.0)
    assert source.targets(ref, (True, True), surfaced=False) == (ref.depth_m, ref.pitch_rad)
    source.stop()
    assert source.targets(ref, (True, False), surfaced=False) == (0.5, None)
    assert source.targets(ref, (True, True), surfaced=True) == (None, None)
    assert math.isclose(source.depth.target, 0.5)
