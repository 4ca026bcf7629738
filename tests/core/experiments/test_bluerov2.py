"""The BlueROV2 Heavy as the second vehicle: its plant's gains, its scenarios, compare's mapping (issue 30)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from acrov_core.analysis.step_test import DEFAULT_STEP, default_step
from acrov_core.cli import main
from acrov_core.experiments.compare import DEFAULT_SCENARIOS, vehicle_scenarios
from acrov_core.controllers.pid import PIDController, PIDGains
from acrov_core.controllers.registry import CONTROLLERS
from acrov_core.experiments.plant_files import load_plant
from acrov_core.experiments.runner import build_simulation, run_scenario
from acrov_core.experiments.scenarios import load_scenario


def test_run_takes_the_vehicles_default_gains_and_the_callers_over_them():
    def pid_gains(*args: str, **kw: Any) -> PIDGains:
        sim, _ = build_simulation(*args, **kw)
        assert isinstance(sim.controller, PIDController)
        return sim.controller.gains

    gains = pid_gains("bluerov2-nominal", "pid")
    assert (gains.depth_kp, gains.pitch_kp) == (125.4, 2.215)
    gains = pid_gains("bluerov2-nominal", "pid", gains={"depth_kp": 100.0})
    assert (gains.depth_kp, gains.depth_ki) == (100.0, 82.71)
    gains = pid_gains("nominal", "pid")  # the AC-ROV keeps the controllers' own defaults
    assert gains.depth_kp == 4.89


@pytest.mark.parametrize(("body", "pattern"), [
    ("[gains.nope]\ndepth_kp = 1\n", r"gains.nope: unknown controller"),
    ("[gains.pid]\ndepth_kpp = 1\n", r"gains.pid.depth_kpp: Extra inputs are not permitted"),
    ("[gains.pid]\ndepth_kp = -1\n", r"gains.pid.depth_kp: Input should be greater than or equal to 0"),
])
def test_a_bad_gains_table_exits_2_naming_the_key(tmp_path: Path, capsys, body, pattern):
    import re

    bad = tmp_path / "bad.toml"
    bad.write_text(body)
    assert main(["run", "nominal", "--plant", str(bad), "--duration", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(pattern, err), err


def test_the_plant_with_its_gains_round_trips_through_toml():
    import tomllib

    from acrov_core.experiments.plant_files import PlantSpec

    spec = load_plant("bluerov2-heavy")
    assert PlantSpec.model_validate(tomllib.loads(spec.to_toml())) == spec


def test_compare_on_the_bluerov2_flies_its_own_scenarios():
    assert vehicle_scenarios(DEFAULT_SCENARIOS, "bluerov2-heavy") == [
        "bluerov2-nominal", "bluerov2-buoyancy", "bluerov2-impacts"]
    assert vehicle_scenarios(DEFAULT_SCENARIOS, "pool") == list(DEFAULT_SCENARIOS)
    assert load_scenario("bluerov2-buoyancy").vehicle.floatability_n == pytest.approx(0.982 - 0.9)
    impacts = load_scenario("bluerov2-impacts").impacts
    assert [i.force_n * i.duration_s for i in impacts] == pytest.approx([2.7, 8.1, 5.4, 10.8])


def test_the_step_test_scales_to_the_vehicle():
    acrov, blue = load_plant("appendix-e").config(), load_plant("bluerov2-heavy").config()
    assert (default_step("depth", acrov), default_step("pitch", acrov)) == (DEFAULT_STEP["depth"], DEFAULT_STEP["pitch"])
    assert default_step("depth", blue) == pytest.approx(0.6 * 13.5 * 9.82 / 30)
    assert default_step("pitch", blue) == pytest.approx(0.05 * 1.3257 / 0.6)


def test_dam_scan_goes_to_ten_metres_in_half_metre_rows():
    traj = load_scenario("bluerov2-dam-scan").build_trajectory()
    depths = np.array([traj.reference(t).depth_m for t in np.arange(0.0, 330.0, 1.0)])
    assert depths.max() == pytest.approx(10.0)
    levels = {round(float(d), 3) for d in depths if abs(d * 2 - round(d * 2)) < 1e-9}
    assert {0.5 * k for k in range(1, 21)} <= levels


@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_every_controller_holds_the_bluerov2_on_the_profile_without_surfacing(controller):
    """40 s of bluerov2-nominal (the first descent and hold): in band at the end, never at the surface."""
    result = run_scenario("bluerov2-nominal", controller, duration_s=40.0)
    ts = result.timeseries
    assert not result.metrics.surfaced
    assert float(np.min(ts.depth_m[ts.t_s > 5.0])) > 0.0
    late = ts.t_s > 30.0
    assert float(np.max(np.abs(ts.depth_m[late] - ts.ref_depth_m[late]))) < 0.1


def test_a_bluerov2_run_records_its_eight_thrusters_and_identify_reads_them(tmp_path: Path, capsys):
    assert main(["run", "bluerov2-nominal", "--controller", "pid", "--duration", "2", "--out", str(tmp_path)]) == 0
    folder = tmp_path / "bluerov2-nominal-pid-seed1"
    header = (folder / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert {"thrust8_n", "thrust8_cmd_n", "saturated8"} <= set(header)
    capsys.readouterr()
    # Eight thrusters are identified through the geometry now (issue 30; the identification itself:
    # tests/core/identification/test_identification.py). Two seconds hold no usable segment: one line.
    assert main(["identify", str(folder), "--plant", "bluerov2-heavy"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no usable segment" in err and "8 thrusters" not in err
