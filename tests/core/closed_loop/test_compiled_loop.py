"""The whole compiled loop (compiled_loop, loop_kernels) against the Python engine: the same floats, bit for bit.

``Simulation.run`` on the compiled engine runs a supported run's periods in one compiled call;
the reference is the same run on ``engine="python"`` (every stage interpreted, one period at a
time). Every recorded array is compared byte for byte (so -0.0 against 0.0 fails too), and the
state a run leaves (plant, sensors, controller, last frame) must carry on identically.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from acrov_core.closed_loop import compiled_loop
from acrov_core.closed_loop.simulation import Engine, Simulation
from acrov_core.controllers.registry import make_controller
from acrov_core.experiments.runner import build_simulation
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.plant.allocation import GeometryAllocator
from acrov_core.recording.timeseries import TimeSeries
from acrov_core.signals import Reference
from acrov_core.trajectories.interpolation import Interpolation, PlanReference

#: The controllers with a loop kernel, and the three plants of ``acrov bench --plant all``, each
#: under a scenario with events: App. E's impacts, the pool's buoyancy change, the BlueROV2 Heavy's impacts.
LAWS = [cls.name for cls in compiled_loop.LAWS]
PLANTS = [("impacts", None), ("pool-buoyancy", None), ("bluerov2-impacts", None)]


def _bytes_equal(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and \
        np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


def assert_same_series(a: TimeSeries, b: TimeSeries) -> None:
    """Every column, per-thruster array and internal estimate of ``a`` and ``b``, byte for byte."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert _bytes_equal(x, y), f.name
        elif f.name == "internals":
            assert x.keys() == y.keys()
            for key in x:
                assert _bytes_equal(x[key], y[key]), key
        else:
            assert x == y, f.name


def _sim(scenario: str, controller: str, engine: Engine, **kwargs: Any) -> Simulation:
    sim, _ = build_simulation(load_scenario(scenario), controller, engine=engine, **kwargs)
    return sim


def _state(sim: Simulation) -> tuple[Any, ...]:
    """What a later period reads: plant, thrusters, history, sensors, controller, the last frame."""
    p = sim.plant
    est = p.sensors.estimator
    c: Any = sim.controller
    noise = p.sensors.noise_of(300)  # the generator where the next packets draw
    assert noise is not None
    return (p.state, p.t_s, p._steps, p.thrust_n, p.immersion, p.thrusters.force_n, p.thrusters.target_n,
            p.thrusters.backlash_n, p.constants.buoyancy, list(p._history), p.events.pending_buoyancy(),
            est.depth_m, est.rate_mps, noise.tobytes(), sim.applied,
            None if c is None else (c.internal_state(), c._saturated, c._applied),
            sim.last_frame.sample if sim.last_frame else None, sim.last_frame.reference if sim.last_frame else None)


@pytest.mark.parametrize("controller", LAWS)
@pytest.mark.parametrize("scenario,plant", PLANTS)
def test_whole_loop_is_the_python_engine_bit_for_bit(scenario, plant, controller):
    fast = _sim(scenario, controller, "compiled")
    assert compiled_loop.unsupported(fast) is None
    reference = _sim(scenario, controller, "python")
    assert_same_series(fast.run(60.0), reference.run(60.0))
    assert _state(fast) == _state(reference)


@pytest.mark.parametrize("scenario,plant", PLANTS)
def test_l1_ext_sat_takes_its_room_reserve_and_feedforward_in_the_whole_loop(scenario, plant):
    """The comparison above is not vacuous for l1_ext_sat: in 60 s each plant's run feeds forward and keeps a
    pitch reserve, and on the vertical pair the room clips u_p (the BlueROV2 Heavy's polygon: the pitched plan below)."""
    internals = _sim(scenario, "l1_ext_sat", "compiled").run(60.0).internals
    clipped = () if scenario.startswith("bluerov2") else ("aug_clipped_depth", "aug_clipped_pitch")
    for name in ("aug_feedforward_depth_n", "aug_pitch_reserve_nm", *clipped):
        assert np.any(internals[name] != 0.0), name


#: l1_ext_sat's other branches: heave room from the whole moment (no depth priority), no reserve, no feedforward.
SAT_VARIANTS = [{"depth_priority": False, "pitch_reserve": False}, {"depth_priority": False},
                {"depth_feedforward": False}]


@pytest.mark.parametrize("gains", SAT_VARIANTS, ids=lambda g: "-".join(g))
@pytest.mark.parametrize("scenario", ["impacts", "bluerov2-impacts"])
def test_l1_ext_sat_branches_are_the_python_engine_bit_for_bit(scenario, gains):
    """The vertical pair's room and a general geometry's polygon, each through l1_ext_sat's other branches."""
    fast = _sim(scenario, "l1_ext_sat", "compiled", gains=gains)
    assert compiled_loop.unsupported(fast) is None
    reference = _sim(scenario, "l1_ext_sat", "python", gains=gains)
    assert_same_series(fast.run(40.0), reference.run(40.0))
    assert _state(fast) == _state(reference)


def test_l1_ext_sat_on_a_pitched_plan_of_a_general_geometry_is_the_python_engine_bit_for_bit():
    """The BlueROV2 Heavy's polygon caps the reserve, and u_p clips, through fast dives pitched to +-0.6 rad.

    (Its thrust is far beyond l1_ext_sat's command: the clips are the authority's, the polygon's room does not
    bind; ``tests/core/controllers/test_l1_extended.py`` checks that room against the polygon's ranges.)"""
    plan = PlanReference(np.array([0.0, 2.0, 4.0, 8.0, 12.0, 20.0]), np.array([0.2, 2.5, 0.3, 3.0, 3.0, 0.5]),
                         np.array([0.0, 0.6, -0.6, 0.0, 0.4, 0.4]), Interpolation.smoothstep)
    runs = []
    for engine in ("compiled", "python"):
        sim = _sim("bluerov2-nominal", "l1_ext_sat", engine)
        sim.reference_source = plan.reference
        runs.append((sim.run(30.0), sim))
    (fast, fast_sim), (slow, slow_sim) = runs
    assert compiled_loop.unsupported(fast_sim) is None
    for name in ("aug_clipped_depth", "aug_clipped_pitch", "aug_pitch_reserve_nm"):
        assert np.any(fast.internals[name] != 0.0), name
    assert_same_series(fast, slow)
    assert _state(fast_sim) == _state(slow_sim)


@pytest.mark.parametrize("controller", ["pid", "l1_ext_sat"])
def test_a_run_continues_where_steps_left_it_and_steps_continue_a_run(controller):
    """Steps, a compiled run, steps, a run: the recorder and every state join up as all steps would."""
    fast, slow = _sim("bluerov2-impacts", controller, "compiled"), _sim("bluerov2-impacts", controller, "python")
    for sim in (fast, slow):
        for _ in range(7):
            sim.step()
        sim.run(20.0)
        for _ in range(5):
            sim.step()
        sim.run(3.0)
    assert_same_series(fast.timeseries(), slow.timeseries())
    assert _state(fast) == _state(slow)


def test_l1_ext_sat_taken_over_from_pid_and_edited_between_runs_is_the_python_engine_bit_for_bit():
    """PID, then l1_ext_sat engaged bumplessly (its feedforward in the first output), a gain edit (re-engaged on
    new parameters) between compiled runs: every state the class keeps in its arrays carries over."""
    runs = []
    for engine in ("compiled", "python"):
        sim = _sim("impacts", "pid", engine)
        sim.run(15.0)
        ctrl = make_controller("l1_ext_sat", context=sim.config.controller_context())
        sim.set_controller(ctrl)
        sim.run(20.0)
        ctrl.set_gains({"aug_depth_kp": 8.0, "depth_authority_n": 0.5})
        sim.run(25.0)
        runs.append(sim)
    fast, slow = runs
    assert compiled_loop.unsupported(fast) is None
    assert_same_series(fast.timeseries(), slow.timeseries())
    assert _state(fast) == _state(slow)


def test_the_priority_solve_is_done_between_compiled_calls(monkeypatch):
    """A BlueROV2 Heavy (priority = "depth") told to dive and pitch past its thrust: the geometry's solve resumes."""
    calls = []
    solve = GeometryAllocator.fit_by_priority

    def counted(self: GeometryAllocator, *args: Any) -> Any:
        calls.append(1)
        return solve(self, *args)

    monkeypatch.setattr(GeometryAllocator, "fit_by_priority", counted)
    plan = PlanReference(np.array([0.0, 2.0, 4.0, 8.0]), np.array([0.2, 2.5, 0.3, 3.0]),
                         np.array([0.0, 0.6, -0.6, 0.0]), Interpolation.smoothstep)
    runs = []
    for engine in ("compiled", "python"):
        sim = _sim("bluerov2-nominal", "pid", engine, gains={"depth_kp": 400.0, "pitch_kp": 300.0})
        sim.reference_source = plan.reference
        calls.clear()
        runs.append((sim.run(10.0), len(calls)))
    (fast, solved), (slow, _) = runs
    assert solved > 0
    assert_same_series(fast, slow)


def _faulty(sample: Any, t_s: float) -> Any:
    return sample


@pytest.mark.parametrize("change,reason", [
    ({"sensor_stage": _faulty}, "sensor stage"),
    ({"reference_source": lambda t: Reference.hold(0.5, 0.0)}, "not a plan"),
])
def test_what_the_loop_does_not_cover_runs_period_by_period(change, reason):
    sim = _sim("nominal", "pid", "compiled")
    for key, value in change.items():
        setattr(sim, key, value)
    assert reason in (compiled_loop.unsupported(sim) or "")
    assert not compiled_loop.run_periods(sim, 3)
    assert len(sim.run(1.0)) == 10  # the per-period path


def test_dropouts_and_controllers_without_a_kernel_say_why():
    sim = _sim("nominal", "pid", "compiled")
    sim.config = sim.config.model_copy(update={"sensors": sim.config.sensors.model_copy(
        update={"dropout_probability": 0.1})})
    assert "dropouts" in (compiled_loop.unsupported(sim) or "")
    assert "Python engine" in (compiled_loop.unsupported(_sim("nominal", "pid", "python")) or "")
    sim = _sim("nominal", "pid", "compiled")
    sim.controller = None
    assert "no loop kernel" in (compiled_loop.unsupported(sim) or "")
    sim = _sim("nominal", "nasf", "compiled")
    assert sim.controller is not None
    sim.controller.use_compiled_kernels(False)  # type: ignore[attr-defined]
    assert "interpreted" in (compiled_loop.unsupported(sim) or "")


def test_the_plan_sampled_up_front_is_its_scalar_path():
    """PlanReference.references: the floats of reference(t) at each t, ends, holds and breakpoints included."""
    rng = np.random.default_rng(7)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 4.0, 30))])
    values = rng.uniform(0.0, 2.0, 31)
    values[5:9] = values[5]  # a hold: a flat segment
    for interpolation in Interpolation:
        plan = PlanReference(t, values, -0.1 * values, interpolation)
        times = np.concatenate([t, rng.uniform(-1.0, t[-1] + 1.0, 2000), [math.inf, -math.inf]])
        arrays = plan.references(times)
        for k, x in enumerate(times):
            ref = plan.reference(float(x))
            for f in dataclasses.fields(Reference):
                assert np.float64(getattr(ref, f.name)).tobytes() == getattr(arrays, f.name)[k].tobytes()
