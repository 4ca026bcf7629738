"""The compiled plant against the pure-Python reference: the same floats, run for run.

The reference is ``engine="python"`` (:meth:`Plant.advance` in Python, ``vehicle.state_derivative``);
the compiled engine must reproduce it exactly, not within a tolerance: every metric that
``acrov compare --json`` prints is compared as the JSON values themselves.
"""

import json
import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from acrov_core.cli import main
from acrov_core.controllers.registry import controller_names
from acrov_core.plant.environment import BuoyancyChange, EnvironmentParams, EventSchedule, Impact
from acrov_core.jsonable import jsonable
from acrov_core.plant.propellers import YoergerParams
from acrov_core.experiments.runner import run_scenario
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.signals import Wrench
from acrov_core.closed_loop.simulation import Engine, Plant, SimConfig, Simulation
from acrov_core.plant.thrusters import DeadZoneMode, PropellerModel, ThrusterParams
from acrov_core.plant.vehicle import VehicleParams

#: One scenario per plant, with both kinds of event: impacts on App. E's, a buoyancy change on the pool's; the
#: BlueROV2 Heavy's impacts on its eight thrusters (the general geometry's kernels, compiled_geometry.py).
CASES = [("impacts", None), ("buoyancy", "pool"), ("bluerov2-impacts", None)]


@pytest.mark.parametrize("controller", controller_names())
@pytest.mark.parametrize("scenario,plant", CASES)
def test_compare_json_metrics_equal_between_engines(scenario, plant, controller):
    sc = load_scenario(scenario, plant=plant)
    reference = run_scenario(sc, controller, engine="python")
    compiled = run_scenario(sc, controller, engine="compiled")
    # What `acrov compare --json` prints for the run, value for value.
    assert json.dumps(jsonable(compiled.summary())) == json.dumps(jsonable(reference.summary()))
    for name in ("depth_m", "pitch_rad", "thrust_n", "thrust_cmd_n"):
        assert np.array_equal(getattr(compiled.timeseries, name), getattr(reference.timeseries, name))


def _rich_config() -> SimConfig:
    """A plant that uses every term of the derivative the shipped scenarios leave at zero."""
    vehicle = VehicleParams(coriolis=True, added_mass_heave_kg=2.0, added_inertia_pitch_kgm2=0.01,
                            quadratic_damping_heave_ns2pm2=8.0, quadratic_damping_pitch_nms2prad2=0.004,
                            floatability_n=0.8)
    thrusters = ThrusterParams(forward_gain=(1.0, 1.1, 0.9, 1.0, 1.2, 0.8), reverse_gain=(0.7,) * 6,
                               dead_zone_mode=DeadZoneMode.shift, hysteresis_n=0.05, time_constant_s=0.12)
    environment = EnvironmentParams(pool_depth_m=0.6, current_mps=(0.05, -0.02, 0.01))
    return SimConfig(vehicle=vehicle, thrusters=thrusters, environment=environment)


def _rich_bluerov2() -> SimConfig:
    """The BlueROV2 Heavy's eight thrusters (a general geometry) with every characteristic term on, near a bottom."""
    config = load_scenario("bluerov2-nominal").config()
    thrusters = config.thrusters.model_copy(update={
        "forward_gain": (1.0, 1.1, 0.9, 1.0, 1.2, 0.8, 1.0, 0.95), "reverse_gain": (0.7,) * 8,
        "dead_zone_mode": DeadZoneMode.shift, "hysteresis_n": 0.5, "time_constant_s": 0.12})
    environment = config.environment.model_copy(update={"pool_depth_m": 0.6, "current_mps": (0.05, -0.02, 0.01)})
    return config.model_copy(update={"thrusters": thrusters, "environment": environment})


#: The two plants whose every term the engines must agree on: the AC-ROV's six and a general geometry's eight.
RICH = {"acrov": _rich_config, "bluerov2": _rich_bluerov2}


def _events() -> EventSchedule:
    return EventSchedule([Impact(t_s=1.0, force_n=3.0, duration_s=0.4, lever_arm_m=(0.07, 0.01, -0.05)),
                          Impact(t_s=1.2, force_n=1.5, direction=(1.0, 0.5, -0.2)),
                          Impact(t_s=6.0, force_n=4.0, duration_s=1.0, lever_arm_m=(-0.06, 0.0, 0.0))],
                         [BuoyancyChange(t_s=3.0, delta_n=0.3), BuoyancyChange(t_s=3.0, delta_n=-0.1)])


def _fly(engine: Engine, vehicle: str = "acrov") -> list[tuple[list[float], list[float], float]]:
    """12 s of open-loop commands: diving onto the bottom, pitching, surging, with every event."""
    config = RICH[vehicle]()
    plant = Plant(config, seed=3, events=_events(), engine=engine)
    scale = config.thrusters.limit_n / 1.1  # the commands are the AC-ROV's, scaled to the vehicle's thrusters
    out = []
    for k in range(120):
        t = 0.1 * k
        cmd = [0.3 * math.sin(t), -0.2, 0.1 * math.cos(2 * t), 0.05, 1.0 + 0.1 * math.sin(3 * t), 0.9 - 0.2 * (k % 7)]
        cmd = [scale * c for c in (cmd + [0.4 * math.cos(t), -0.6 + 0.1 * (k % 3)])[:config.thrusters.count]]
        if k == 80:
            plant.add_impact(Impact(t_s=plant.t_s + 0.05, force_n=2.0, lever_arm_m=(0.0, 0.05, 0.0)))
            plant.add_buoyancy_change(BuoyancyChange(t_s=plant.t_s + 0.02, delta_n=-0.5))
        plant.advance(0.1, cmd)
        out.append((list(plant.state), list(plant.thrust_n), plant.sample().depth_m))
    assert plant.engine == engine
    return out


@pytest.mark.parametrize("vehicle", RICH)
def test_every_term_of_the_plant_bit_for_bit(vehicle):
    assert _fly("compiled", vehicle) == _fly("python", vehicle)


def _drive(engine: Engine, priority: str, vehicle: str = "acrov") -> list[tuple[Any, ...]]:
    """12 s of wrenches through Plant.drive: inside reach, saturating, NaN, with horizontal inputs and events."""
    config = RICH[vehicle]()
    config = config.model_copy(update={"thrusters": config.thrusters.model_copy(update={"priority": priority})})
    plant = Plant(config, seed=3, events=_events(), engine=engine)
    # The AC-ROV's wrenches, scaled to the vehicle: 3 N of heave is 1.4 times the AC-ROV's reach, 100 times its
    # 1.1 N thrusters the BlueROV2's (1.6 to 2 times its reach of -160 / +206 N), pitch and yaw by the lever arms.
    force, moment = (1.0, 1.0) if vehicle == "acrov" else (100.0, 100.0 * 0.2)
    out: list[tuple[Any, ...]] = []
    for k in range(120):
        t = 0.1 * k
        wrench = Wrench(math.nan if k == 50 else force * 3.0 * math.sin(0.7 * t),
                        moment * (0.4 * math.cos(1.3 * t) - 0.1 * (k % 5)))
        horizontal = ((force * 0.5 * math.sin(t), -force * 0.3, moment * 0.02 * (k % 3)) if k % 4
                      else (0.0, 0.0, 0.0))
        d = plant.drive(wrench, horizontal, 0.1)
        alloc = d.allocation
        out.append((alloc.thrust_n.tolist(), alloc.requested_n.tolist(), alloc.saturated.tolist(), d.applied,
                    d.saturated, d.truth, list(plant.state), list(plant.thrust_n), list(plant.thrusters.target_n),
                    list(plant.thrusters.backlash_n), plant.sample()))
    assert plant.engine == engine
    return out


@pytest.mark.parametrize("vehicle", RICH)
@pytest.mark.parametrize("priority", ["clip", "depth"])
def test_drive_allocates_and_advances_bit_for_bit(priority, vehicle):
    """Plant.drive: on the compiled engine one call (allocation, truth, characteristic, plant steps); on a
    general geometry with priorities, two where the thrusts leave a limit (the priority solve in between)."""
    compiled, reference = _drive("compiled", priority, vehicle), _drive("python", priority, vehicle)
    assert repr(compiled) == repr(reference)  # repr: NaN equals NaN, -0.0 differs from 0.0
    assert any(any(step[2]) for step in reference)  # some thrusters saturated
    assert any(step[4][0] for step in reference) and any(step[4][1] for step in reference)  # both axes cut


def test_a_state_set_from_outside_is_the_one_integrated():
    """The step test sets the depth on the state list: the compiled engine reads it too."""
    plants = [Plant(SimConfig(), engine=e) for e in ("python", "compiled")]
    for p in plants:
        p.state[2] = 0.5
        p.advance(0.5, [0.0] * 6)
    assert plants[0].state == plants[1].state and plants[0].truth() == plants[1].truth()


@pytest.mark.parametrize("vehicle", RICH)
def test_what_is_set_between_periods_is_the_one_integrated(vehicle):
    """The compiled glue reuses its work vector between periods: every write from outside is seen."""
    config = RICH[vehicle]()
    n, scale = config.thrusters.count, config.thrusters.limit_n / 1.1
    half = 0.5 * config.thrusters.hysteresis_n
    writes = [
        lambda p: p.state.__setitem__(8, 0.2),                   # in place: a heave velocity
        lambda p: setattr(p, "state", [*p.state[:4], 0.05, *p.state[5:]]),  # a new list: a pitch
        lambda p: setattr(p.thrusters, "force_n", [0.3 * scale] * n),  # the thrusters' actual forces
        # the characteristic's memory, moved to inside its band around the command: it holds there
        lambda p: p.thrusters.set_commanded(list(p.thrusters.target_n), [b - 0.8 * half for b in p.thrusters.backlash_n]),
        lambda p: setattr(p.constants, "buoyancy", p.constants.buoyancy + 0.3 * scale),
        lambda p: p.advance(0.1, [0.5 * scale] * n),             # the thrusters' targets set in Python
        lambda p: p.immersion.__setitem__(4, 0.5),               # derived each step: no effect on either
    ]
    runs = []
    for engine in ("python", "compiled"):
        plant = Plant(config, engine=engine)  # its hysteresis makes the backlash count
        out = []
        for write in [None, *writes]:
            if write is not None:
                write(plant)
            for _ in range(2):
                d = plant.drive(Wrench(-1.0 * scale, 0.05 * scale), (0.1 * scale, 0.0, 0.0), 0.1)
                out.append((d.truth, list(plant.state), list(plant.thrust_n), plant.sample()))
        runs.append(repr(out))
    assert runs[0] == runs[1]


def test_the_work_vector_is_reused_until_something_is_written():
    plant = Plant(SimConfig(), engine="compiled")
    glue = plant._compiled_plant()
    plant.drive(Wrench(-1.0, 0.0), (0.0, 0.0, 0.0), 0.1)
    work = glue._work
    plant.drive(Wrench(-1.0, 0.0), (0.0, 0.0, 0.0), 0.1)
    assert glue._work is work  # nothing written: the same vector
    plant.state[8] = 0.1
    plant.drive(Wrench(-1.0, 0.0), (0.0, 0.0, 0.0), 0.1)
    assert glue._work is not work


def test_yoerger_propellers_stay_on_the_reference_path():
    thrusters = ThrusterParams(propeller_model=(PropellerModel.yoerger,) * 6, yoerger=YoergerParams())
    config = SimConfig(thrusters=thrusters)
    assert Plant(config, engine="auto").engine == "python"
    assert Plant(SimConfig(), engine="auto").engine == "compiled"
    assert Plant(SimConfig()).engine == "python"  # the default: no numba for one run or the server
    with pytest.raises(ValueError, match="Yoerger"):
        Plant(config, engine="compiled")
    with pytest.raises(ValueError, match="engine must be one of"):
        Simulation(SimConfig(), engine="fast")  # type: ignore[arg-type]


def test_the_server_and_one_run_never_import_numba():
    """numba's import (about 1 s of CPU warm) is paid only where the compiled engine is asked for."""
    code = ("import sys, acrov_server.web.app; from acrov_core.experiments.runner import run_scenario; "
            "r = run_scenario('nominal', duration_s=1.0); "
            "before = 'numba' in sys.modules; "
            "from acrov_core.experiments.compare import _run_one; _run_one('nominal', 'pid', None); "
            "print(before, 'numba' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert done.stdout.split() == ["False", "True"]


def test_bench_reports_wall_and_cpu_time_per_controller_and_plant(capsys):
    assert main(["bench", "--repeats", "1", "--controller", "all", "--plant", "all", "--json"]) == 0
    runs = json.loads(capsys.readouterr().out)["runs"]
    assert [(r["plant"], r["controller"]) for r in runs] == [
        (p, c) for p in ("appendix-e", "pool") for c in controller_names()]
    for r in runs:
        assert r["engine"] == "compiled" and r["sim_seconds"] == 180
        assert r["cpu_realtime_factor"] == pytest.approx(180 / r["cpu_seconds"])


def test_bench_unknown_controller_is_one_line(capsys):
    assert main(["bench", "--controller", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown controller 'nope'" in err and len(err.strip().splitlines()) == 1
