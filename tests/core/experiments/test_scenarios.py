"""Scenario files: the shipped ones load, bad ones say which file, field and rule."""

from pathlib import Path

import pytest

from acrov_core.errors import UserError
from acrov_core.experiments.scenarios import load_scenario, scenario_names


def test_shipped_scenarios_load():
    assert {"nominal", "buoyancy", "impacts", "dam-scan"} <= set(scenario_names())
    for name in scenario_names():
        scenario = load_scenario(name)
        assert scenario.build_trajectory().duration_s > 0


def test_buoyancy_and_impacts_are_what_the_thesis_describes():
    assert load_scenario("buoyancy").vehicle.floatability_n == pytest.approx(-1.4)
    impulses = [i.impulse_ns for i in load_scenario("impacts").impacts]
    assert impulses == pytest.approx([0.6, 1.8, 1.2, 2.4])


def test_unknown_scenario_lists_the_known_ones():
    with pytest.raises(UserError, match="unknown scenario 'nope'.*nominal"):
        load_scenario("nope")


@pytest.mark.parametrize(
    ("body", "pattern"),
    [
        ("duration_s = -3\n", r"duration_s: Input should be greater than 0"),
        ("[vehicle]\nfloatability_n = 50\n", r"vehicle.floatability_n: Input should be less than or equal to 10"),
        ("[vehicle]\nmass = 3\n", r"vehicle.mass: Extra inputs are not permitted"),
        ("[[impacts]]\nt_s = 10\nforce_n = nan\n", r"impacts.0.force_n"),
        ("[trajectory]\nkind = 'points'\n", r"kind = 'points' needs the field 'points'"),
        ("[trajectory]\nkind = 'spiral'\n", r"trajectory.kind: Input should be 'thesis', 'points', 'file' or 'dam_scan'"),
        ("duration_s = = 3\n", r"not valid TOML"),
    ],
)
def test_bad_files_name_file_field_and_rule(tmp_path: Path, body: str, pattern: str):
    path = tmp_path / "bad.toml"
    path.write_text(body)
    with pytest.raises(UserError, match=pattern) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_trajectory_file_relative_to_scenario(tmp_path: Path):
    (tmp_path / "plan.csv").write_text("t_s,depth_m,pitch_rad\n0,0,0\n20,0.3,0\n40,0.3,0\n")
    (tmp_path / "s.toml").write_text("[trajectory]\nkind = 'file'\nfile = 'plan.csv'\n")
    trajectory = load_scenario(tmp_path / "s.toml").build_trajectory()
    assert trajectory.duration_s == pytest.approx(40)
