"""``acrov retune`` on a dive flown on the `pool` plant with App. E's gains: the plant recovered, better gains proposed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from acrov_core.cli import main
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


def test_retune_refuses_what_it_does_not_design_and_what_is_no_recording(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["retune", str(tmp_path), "--controller", "l1"]) == 2
    assert "pid only" in capsys.readouterr().err
    assert main(["retune", str(tmp_path)]) == 2
    assert "not a recording" in capsys.readouterr().err
