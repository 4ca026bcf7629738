"""``acrov retune`` on a dive flown on the `pool` plant with App. E's gains: the plant recovered, better gains proposed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from acrov_core.cli import main
from acrov_core.controllers.registry import controller_class
from acrov_core.controllers.pid import PIDGains
from acrov_core.experiments.plant_files import load_plant


@pytest.fixture(scope="module")
def dive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("pool-dive")
    assert main(["run", "pool-nominal", "--controller", "pid", "--out", str(out)]) == 0  # PID defaults: App. E's
    (folder,) = [p for p in out.iterdir() if p.is_dir()]
    return folder


def test_retune_recovers_the_pool_plant_and_proposes_validated_gains_no_worse_on_nominal(
        dive: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plant_out = tmp_path / "identified.toml"
    assert main(["retune", str(dive), "--json", "--out", str(plant_out)]) == 0
    result = json.loads(capsys.readouterr().out)
    pool = load_plant("pool").file_data()["vehicle"]
    found = {p["key"]: p for p in result["parameters"]}
    for key in ("damping_heave_nspm", "floatability_n"):
        estimate = found[f"vehicle.{key}"]
        assert estimate["identifiable"] and estimate["kept_because"] is None
        assert estimate["value"] == pytest.approx(pool[key], rel=0.15), key
    assert result["scenario"] == "pool-nominal" and result["current"]["gains"] == PIDGains().model_dump(mode="json")
    current, proposed = result["current"], result["proposed"]
    assert proposed["validator_ok"] and proposed["gains"] != current["gains"]
    assert proposed["depth_rmse_m"] <= current["depth_rmse_m"]
    # The identified plant is written, and it is what the comparison flew.
    assert load_plant(str(plant_out)).file_data()["vehicle"]["floatability_n"] == pytest.approx(-1.2, rel=0.15)


def test_l1_retune_designs_by_the_l1_design_rules_on_the_identified_plant_validates_and_compares(
        dive: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["retune", str(dive), "--json", "--controller", "l1_ext_sat"]) == 0
    result = json.loads(capsys.readouterr().out)
    found = {p["key"]: p["value"] for p in result["parameters"]}
    current, proposed = result["current"], result["proposed"]
    assert result["controller"] == "l1_ext_sat"
    assert current["gains"] == controller_class("l1_ext_sat").Gains().model_dump(mode="json")
    changed = {k: v for k, v in proposed["gains"].items() if current["gains"][k] != v}
    pool = load_plant("pool").config().vehicle
    # The design model is the identified vehicle's (mass plus the identified added mass) ...
    assert changed["mz_kg"] == pytest.approx(pool.mass_kg + found["vehicle.added_mass_heave_kg"], rel=1e-3)
    # ... its damping a sixth of the identified heave damping (l1_ext_sat's own margin: 2 against App. E's 12).
    assert changed["dz_nspm"] == pytest.approx(found["vehicle.damping_heave_nspm"] / 6, rel=1e-3)
    assert {"depth_km_p", "depth_km_d", "aug_depth_kp"} <= set(changed)  # stiffness by Mz, the damping ratio kept
    assert proposed["validator_ok"] and "l1_condition" in proposed["margins"]
    assert "depth_fixed_gain_margins" in proposed["margins"]
    for report in (current, proposed):  # both flown on the identified plant, side by side
        assert 0 < report["depth_rmse_m"] < 0.05 and report["rms_force_n"] > 0
    assert result["design"][0].startswith("the L1 design rules on the identified plant")


def test_retune_refuses_what_it_does_not_design_and_what_is_no_recording(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["retune", str(tmp_path), "--controller", "nasf"]) == 2
    assert "pid, l1, l1_ext_pid, l1_ext_np, l1_ext_sat only" in capsys.readouterr().err
    assert main(["retune", str(tmp_path)]) == 2
    assert "not a recording" in capsys.readouterr().err
