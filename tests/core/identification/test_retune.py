"""``acrov retune`` on a dive flown on the `pool` plant with App. E's gains: the plant recovered, better gains proposed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from acrov_core.assistant.l1_design import equivalent_damping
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


def test_l1_retune_sets_the_design_model_from_the_identified_plant_validates_and_compares(
        dive: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["retune", str(dive), "--json", "--controller", "l1_ext_sat"]) == 0
    result = json.loads(capsys.readouterr().out)
    found = {p["key"]: p["value"] for p in result["parameters"]}
    current, proposed = result["current"], result["proposed"]
    assert result["controller"] == "l1_ext_sat" and current["gains"] == controller_class("l1_ext_sat").Gains().model_dump(mode="json")
    changed = {k: v for k, v in proposed["gains"].items() if current["gains"][k] != v}
    assert set(changed) == {"mz_kg", "dz_nspm", "mtheta_kgm2", "dtheta_nmsprad"}  # k_m, filter, augmentation kept
    pool = load_plant("pool").config().vehicle
    assert changed["mz_kg"] == pytest.approx(pool.mass_kg + found["vehicle.added_mass_heave_kg"])
    # l1_ext_sat's own margin: its depth model assumes a sixth of the damping (its 2 against App. E's 12).
    linear = found["vehicle.damping_heave_nspm"]
    assert linear / 6 < changed["dz_nspm"] < (linear + pool.quadratic_damping_heave_ns2pm2 * 0.1) / 6
    assert proposed["validator_ok"] and "l1_condition" in proposed["margins"]
    assert "depth_fixed_gain_margins" in proposed["margins"]
    for report in (current, proposed):  # both flown on the identified plant, side by side
        assert 0 < report["depth_rmse_m"] < 0.05 and report["rms_force_n"] > 0
    assert any(line.startswith("depth: design model M") for line in result["design"])


def test_equivalent_damping_is_the_least_squares_linear_fit_of_the_quadratic_term() -> None:
    v = np.linspace(-0.2, 0.2, 41)
    d = equivalent_damping(3.0, 10.0, np.append(v, np.nan))
    fit = np.linalg.lstsq(v[:, None], 3.0 * v + 10.0 * v * np.abs(v), rcond=None)[0][0]
    assert d == pytest.approx(fit)
    assert equivalent_damping(3.0, 10.0, np.zeros(5)) == 3.0  # never moved: the linear term alone


def test_retune_refuses_what_it_does_not_design_and_what_is_no_recording(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["retune", str(tmp_path), "--controller", "nasf"]) == 2
    assert "pid, l1, l1_ext_pid, l1_ext_np, l1_ext_sat only" in capsys.readouterr().err
    assert main(["retune", str(tmp_path)]) == 2
    assert "not a recording" in capsys.readouterr().err
