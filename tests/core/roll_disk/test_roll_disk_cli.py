"""``acrov run roll-disk-N``: its JSON, its figures, its errors; the AC-ROV's lists leave it out."""

import json

import pytest

from acrov_core.cli import main
from acrov_core.errors import UserError
from acrov_core.roll_disk import roll_disk_scenario_names
from acrov_core.experiments.scenarios import load_scenario, scenario_names

SCENARIOS = {"roll-disk-1", "roll-disk-2", "roll-disk-3", "roll-disk-4-small", "roll-disk-4-medium",
             "roll-disk-4-big"}


def test_roll_disk_scenarios_are_listed_apart():
    assert set(roll_disk_scenario_names()) == SCENARIOS
    assert not SCENARIOS & set(scenario_names())
    with pytest.raises(UserError, match="roll-disk.*acrov run roll-disk-2"):
        load_scenario("roll-disk-2")


def test_run_json_schema(tmp_path, capsys):
    assert main(["run", "roll-disk-2", "--json", "--duration", "2", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scenario"] == "roll-disk-2"
    for axis in ("roll", "pitch", "yaw"):
        assert set(out[axis]) == {"min_rad", "max_rad", "peak_to_peak_rad"}
    assert len(out["motors"]) == 4
    assert set(out["motors"][0]) == {"torque_min_nm", "torque_max_nm", "speed_max_radps"}
    assert {"speed_max_radps", "saturation_fraction"} <= set(out["disk"])
    assert (tmp_path / "roll-disk-2" / "attitude.png").stat().st_size > 0
    assert (tmp_path / "roll-disk-2" / "torques.png").exists() and (tmp_path / "roll-disk-2" / "speeds.png").exists()


def test_scenario_4_prints_one_object_per_gyroscopic_setting(tmp_path, capsys):
    assert main(["run", "roll-disk-4-big", "--json", "--duration", "1", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [o["gyroscopic"] for o in out] == [False, True]
    assert (tmp_path / "roll-disk-4-big" / "roll-gyroscopic.png").exists()


@pytest.mark.parametrize(("argv", "pattern"), [
    (["run", "roll-disk-9"], r"unknown scenario 'roll-disk-9'.*roll-disk-1"),
    (["run", "roll-disk-1", "--controller", "pid"], r"--controller: a roll-disk scenario"),
    (["run", "roll-disk-1", "--seed", "3"], r"--seed"),
    (["compare", "--scenarios", "roll-disk-1", "--controllers", "pid", "--no-progress"], r"not the AC-ROV's"),
])
def test_mistakes_are_one_line_and_exit_2(argv, pattern, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path)] if argv[0] == "run" else argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    import re

    assert re.search(pattern, err)


@pytest.mark.parametrize(("body", "pattern"), [
    ('system = "roll-disk"\ndisk = "huge"\n', r"disk: Input should be 'small', 'medium' or 'big'"),
    ('system = "roll-disk"\ngyroscopic = [true, true]\n', r"gyroscopic: .*each gyroscopic setting at most once"),
    ('system = "roll-disk"\n[vehicle]\ngear_ratio = -1\n', r"\[vehicle\]: gear_ratio: Input should be greater"),
    ('system = "roll-disk"\n[controller]\nfeedforwrd = true\n', r"controller.feedforwrd: Extra inputs"),
    ('system = "roll-disk"\nduration_s = = 3\n', r"not valid TOML"),
])
def test_malformed_file_is_one_line_and_exit_2(body, pattern, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(body)
    assert main(["run", str(path), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    import re

    assert re.search(pattern, err), err
