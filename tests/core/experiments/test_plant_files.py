"""Plant files: the shipped plants, their ranges, scenarios on a plant, and bad files (one line, exit 2)."""

import json
import re
import tomllib
from pathlib import Path

import pytest

from acrov_core.cli import main
from acrov_core.errors import UserError
from acrov_core.experiments.plant_files import PlantSpec, load_plant, plant_names
from acrov_core.experiments.runner import run_scenario
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.closed_loop.simulation import SimConfig


def test_appendix_e_is_todays_defaults():
    assert load_plant("appendix-e").config() == SimConfig()
    assert load_scenario("nominal", plant="appendix-e").config() == load_scenario("nominal").config() == SimConfig()


def test_pool_values_are_inside_their_documented_ranges():
    pool = load_plant("pool")
    assert {"appendix-e", "pool"} <= set(plant_names())
    assert len(pool.ranges) >= 20 and all(r.basis for r in pool.ranges.values())
    for key, rng in pool.ranges.items():
        value = pool.value(key)
        assert all(rng.low <= v <= rng.high for v in (value if isinstance(value, tuple) else (value,))), key
    # the estimates the issue names
    v, t = pool.vehicle, pool.thrusters
    assert 0.05 <= v.damping_heave_nspm <= 3.0 and 5.7 <= v.quadratic_damping_heave_ns2pm2 <= 17.2
    assert 1.2 <= v.added_mass_heave_kg <= 3.7 and 0.0 <= t.dead_zone_n <= 0.5 and 0.0 <= t.hysteresis_n <= 0.5


def test_pool_round_trips_through_toml_and_changes_by_name_inside_its_ranges():
    pool = load_plant("pool")
    assert PlantSpec.model_validate(tomllib.loads(pool.to_toml())) == pool
    assert pool.with_values({"vehicle.damping_heave_nspm": 1.0}).vehicle.damping_heave_nspm == 1.0
    with pytest.raises(ValueError, match=r"vehicle.damping_heave_nspm = 5 is outside its range \[0.05, 3\]"):
        pool.with_values({"vehicle.damping_heave_nspm": 5.0})
    with pytest.raises(KeyError, match="did you mean 'damping_heave_nspm'"):
        pool.with_values({"vehicle.damping_heav_nspm": 1.0})
    assert "thrusters.yoerger.shaft_inertia_kgm2" in pool.parameter_names


def test_pool_scenarios_fly_the_thesis_experiments_on_pool():
    pool = load_plant("pool")
    nominal, buoyancy, impacts = (load_scenario(f"pool-{n}") for n in ("nominal", "buoyancy", "impacts"))
    assert nominal.config() == pool.config() and nominal.plant == "pool"
    assert buoyancy.vehicle.floatability_n == pytest.approx(pool.vehicle.floatability_n - 0.2)
    assert buoyancy.vehicle.damping_heave_nspm == pool.vehicle.damping_heave_nspm  # the rest is the pool's
    # impacts.toml's schedule; the pushes sized by `acrov calibrate` (small, large, medium, very large)
    assert [i.t_s for i in impacts.impacts] == [i.t_s for i in load_scenario("impacts").impacts]
    j = [i.impulse_ns for i in impacts.impacts]
    assert j[0] < j[2] < j[1] < j[3]
    assert all(i.has_moment for i in impacts.impacts)


def test_scenario_overrides_apply_over_the_plant_and_a_relative_plant_path(tmp_path: Path):
    (tmp_path / "mine.toml").write_text('[vehicle]\ndamping_heave_nspm = 1.5\n[thrusters.yoerger]\n'
                                        'shaft_inertia_kgm2 = 3e-6\n')
    (tmp_path / "s.toml").write_text('plant = "mine.toml"\n[vehicle]\nfloatability_n = -1.0\n'
                                     '[thrusters.yoerger]\nshaft_damping_nms2prad2 = 1e-7\n')
    s = load_scenario(tmp_path / "s.toml")
    assert (s.vehicle.damping_heave_nspm, s.vehicle.floatability_n) == (1.5, -1.0)
    assert (s.thrusters.yoerger.shaft_inertia_kgm2, s.thrusters.yoerger.shaft_damping_nms2prad2) == (3e-6, 1e-7)
    assert load_scenario(tmp_path / "s.toml", plant="pool").vehicle.damping_heave_nspm == \
        load_plant("pool").vehicle.damping_heave_nspm


@pytest.mark.parametrize(("body", "pattern"), [
    ("[vehicle\nmass_kg = 3\n", r"not valid TOML"),
    ("[vehicle]\ndamping_heav_nspm = 1\n", r"vehicle.damping_heav_nspm: Extra inputs are not permitted "
                                           r"\(did you mean 'damping_heave_nspm'\?\)"),
    ("[thrusters]\nzzz = 1\n", r"thrusters.zzz: Extra inputs are not permitted \(allowed: limit_n, "),
    ("[vehicle]\nmass_kg = -3\n", r"vehicle.mass_kg: Input should be greater than 0"),
    ("[vehicle]\ndamping_heave_nspm = 12\n[ranges]\nvehicle.damping_heave_nspm = [0.05, 3.0]\n",
     r"vehicle.damping_heave_nspm = 12 is outside its range \[0.05, 3\]"),
    ("[ranges]\nvehicle.nope = [0, 1]\n", r"ranges.vehicle.nope: no parameter 'nope' in \[vehicle\]"),
    ("[ranges]\nthrusters.dead_zone_n = [0.5, 0.1]\n", r"ranges.thrusters.dead_zone_n: low 0.5 is above high 0.1"),
])
def test_bad_plant_files_exit_2_with_one_line_naming_file_key_and_rule(tmp_path: Path, capsys, body, pattern):
    bad = tmp_path / "bad.toml"
    bad.write_text(body)
    assert main(["run", "nominal", "--plant", str(bad), "--duration", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err
    assert re.search(pattern, err), err


def test_unknown_plant_name_exits_2_listing_the_plants(tmp_path: Path, capsys):
    for argv in (["run", "nominal", "--plant", "nope", "--out", str(tmp_path)],
                 ["compare", "--plant", "nope", "--scenarios", "nominal", "--controllers", "pid"],
                 ["tune", "pid", "--dof", "depth", "--plant", "nope", "--no-run", "--out", str(tmp_path)],
                 ["analyze", "gains", "--plant", "nope"]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "unknown plant 'nope': choose one of appendix-e, bluerov2-heavy, pool" in err
    scenario = tmp_path / "s.toml"
    scenario.write_text('plant = "nope"\n')
    with pytest.raises(UserError, match="unknown plant 'nope'"):
        load_scenario(scenario)


def test_plant_option_overrides_the_scenarios_plant(tmp_path: Path, capsys):
    assert main(["run", "nominal", "--plant", "pool", "--duration", "3", "--json", "--out", str(tmp_path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    on_pool = run_scenario(load_scenario("pool-nominal"), "pid", duration_s=3.0).summary()
    on_app_e = run_scenario("nominal", "pid", duration_s=3.0).summary()
    same = {k: v for k, v in printed.items() if k != "scenario"}
    assert same == {k: v for k, v in on_pool.items() if k != "scenario"}
    assert same != {k: v for k, v in on_app_e.items() if k != "scenario"}


def test_analyze_gains_checks_on_the_plant(capsys):
    assert main(["analyze", "gains", "--plant", "pool", "--json"]) in (0, 1)
    assert "ok" in json.loads(capsys.readouterr().out)
