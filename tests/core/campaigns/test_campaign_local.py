"""Campaigns on local processes: the rows, their equality with single runs, resuming, bad specs."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from acrov_core.campaigns import apply_values, executor, load_spec, run_campaign
from acrov_core.campaigns.results import columns, format_value, metric_row
from acrov_core.campaigns.sampling import design, unit_design
from acrov_core.campaigns.spec import base_scenario
from acrov_core.cli import main
from acrov_core.experiments.runner import run_scenario

from .conftest import rows_by_run, write_spec


def test_one_row_per_sample_and_controller(small_campaign):
    spec_path, results = small_campaign
    spec = load_spec(spec_path)
    rows = rows_by_run(results)
    assert sorted(rows) == sorted((str(i), c) for i in range(6) for c in ("pid", "l1_ext_sat"))
    header = results.read_text().splitlines()[0].split(",")
    assert header == columns(spec, 4)  # impacts.toml's four pushes (those after 35 s: empty cells)
    assert header[:9] == ["sample_id", "controller", "seed", "vehicle.damping_heave_nspm", "vehicle.floatability_n",
                          "thrusters.forward_gain", "thrusters.dead_zone_n", "impacts.force_scale",
                          "impacts.lever_arm_x_m"]
    assert header[-3:] == ["surfaced", "saturation_fraction_5", "saturation_fraction_6"]
    assert "impact4.recovery_time_s" in header and "impact5.recovery_time_s" not in header
    assert all(r["impact2.recovery_time_s"] == "" for r in rows.values())  # the push at 75 s is after the run
    assert {rows[("0", "pid")]["seed"], rows[("1", "pid")]["seed"]} == {"5", "6"}  # scenario seed 1 + 4 + sample id
    assert rows[("0", "pid")]["seed"] == rows[("0", "l1_ext_sat")]["seed"]  # the controllers share a sample's noise


def test_rows_equal_single_runs_on_the_reference_engine(small_campaign):
    """Each row is what run_scenario gives for its parameters and seed (Python engine: the reference).

    Samples 0-2 (6 of the 12 runs), to keep the test short.
    """
    spec_path, results = small_campaign
    spec = load_spec(spec_path)
    base = base_scenario(spec)
    samples = design(spec.parameters, spec.sampling)
    checked = [(k, row) for k, row in rows_by_run(results).items() if int(k[0]) < 3]
    assert len(checked) == 6
    for (sid, controller), row in checked:
        values = samples[int(sid)]
        assert {k: float(row[k]) for k in values} == values
        scenario = apply_values(base, values)
        assert scenario.thrusters.forward_gain == (values["thrusters.forward_gain"],) * 6
        scale, arm_x = values["impacts.force_scale"], values["impacts.lever_arm_x_m"]
        assert [i.force_n for i in scenario.impacts] == [i.force_n * scale for i in base.impacts]
        assert [i.lever_arm_m for i in scenario.impacts] == [(arm_x, 0.0, 0.0)] * 4
        single = run_scenario(scenario, controller, seed=int(row["seed"]), engine="python")
        expected = {k: format_value(v) for k, v in metric_row(single.metrics, spec.metrics).items()}
        assert {k: row[k] for k in expected} == expected


def test_runs_in_chunks_give_the_same_rows(small_campaign, tmp_path, monkeypatch):
    """Chunks of 5, 5 and 2 runs (the fixture's 12 runs are one a task) write the same rows, the same floats."""
    assert [executor.chunk_size(n, 2) for n in (12, 16, 40, 1002)] == [1, 1, 2, 8]
    assert executor.chunk_size(1002, 1) == executor.MAX_CHUNK == 8
    spec_path, reference = small_campaign
    asked: list[tuple[int, int]] = []

    def five(runs: int, workers: int) -> int:
        asked.append((runs, workers))
        return 5

    monkeypatch.setattr(executor, "chunk_size", five)
    summary = run_campaign(load_spec(spec_path), tmp_path / "out", workers=2, progress=False)
    assert asked == [(12, 2)]  # the coordinator cut the runs in chunks of 5
    assert summary.ran == 12 and rows_by_run(summary.results) == rows_by_run(reference)


def test_designs_are_seeded_stratified_and_inside_their_bounds(tmp_path):
    spec = load_spec(write_spec(tmp_path, samples=50))
    first, again = design(spec.parameters, spec.sampling), design(spec.parameters, spec.sampling)
    assert first == again
    u = unit_design("lhs", 50, 4, seed=4)
    for j in range(4):  # a Latin hypercube: one point in each of the n strata of every dimension
        assert sorted(np.floor(u[:, j] * 50).astype(int)) == list(range(50))
    assert len(unit_design("sobol", 5, 3, seed=1)) == 5
    heave = [s["vehicle.damping_heave_nspm"] for s in first]
    assert 4.0 <= min(heave) and max(heave) <= 20.0
    float_n = [s["vehicle.floatability_n"] for s in first]
    assert -1.6 <= min(float_n) and max(float_n) <= -0.8 and abs(np.mean(float_n) + 1.2) < 0.05
    assert {s["thrusters.dead_zone_n"] for s in first} == {0.0, 0.02, 0.1}
    assert min(s["thrusters.forward_gain"] for s in first) > 0


def _wait_for_rows(path: Path, n: int, proc: subprocess.Popen[bytes], timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s  # a guard against a hung test, not the thing tested
    while time.monotonic() < deadline and proc.poll() is None:
        if path.exists() and path.read_text().count("\n") >= n + 1:
            return
        time.sleep(0.05)
    raise AssertionError(f"{n} rows never appeared (exit {proc.poll()})")


def test_a_killed_campaign_resumes_and_loses_nothing(small_campaign, tmp_path):
    spec_path, reference = small_campaign
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "acrov_core.cli", "campaign", "run", str(spec_path), "--out", str(out),
           "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        _wait_for_rows(out / "results.csv", 2, proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    before = rows_by_run(out / "results.csv")
    assert 2 <= len(before) < 12
    with (out / "results.csv").open("a") as f:
        f.write("5,pid,10,1.5")  # a row cut short by a kill mid-write: dropped and redone
    summary = run_campaign(load_spec(spec_path), out, workers=2, progress=False)
    assert (summary.total, summary.already_done, summary.ran) == (12, len(before), 12 - len(before))
    after = rows_by_run(out / "results.csv")
    assert after == rows_by_run(reference)
    assert {k: after[k] for k in before} == before
    again = run_campaign(load_spec(spec_path), out, workers=2, progress=False)
    assert again.ran == 0 and rows_by_run(out / "results.csv") == after


def test_another_spec_in_the_same_folder_is_refused(small_campaign, tmp_path, capsys):
    spec_path, results = small_campaign
    other = tmp_path / "other.toml"
    other.write_text(spec_path.read_text().replace("seed = 4", "seed = 5"))
    assert main(["campaign", "run", str(other), "--out", str(results.parent), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "holds campaign 'small' with another spec" in err and "\n" not in err


@pytest.mark.parametrize("change,field", [
    (('distribution = "uniform", low = 4.0, high = 20.0', 'distribution = "beta", low = 4.0, high = 20.0'),
     "parameters.vehicle.damping_heave_nspm.distribution"),
    (("low = 4.0, high = 20.0", "low = 4.0"), "needs high"),
    (("low = 4.0, high = 20.0", "low = 20.0, high = 4.0"), "low (20) must be below high (4)"),
    (("vehicle.damping_heave_nspm", "vehicle.damping_heve_nspm"), "no parameter 'damping_heve_nspm' in [vehicle]"),
    (("low = 4.0, high = 20.0", "low = -4.0, high = 20.0"), "parameters.vehicle.damping_heave_nspm = -4"),
    (('"rms_force_n"]', '"rms_force"]'), "metrics: unknown 'rms_force'"),
    (('"l1_ext_sat"]', '"l9"]'), "controllers: unknown controller 'l9'"),
    (("samples = 6", "samples = 0"), "sampling.samples"),
    (('scenario = "impacts"', 'scenario = "nope"'), "scenario: unknown scenario 'nope'"),
    ((', source = "test" }', ' }'), "parameters.vehicle.damping_heave_nspm.source: Field required"),
    (("[sampling]", "[sampling\n"), "not valid TOML"),
])
def test_a_malformed_spec_is_one_line_naming_the_field(tmp_path, capsys, change: tuple[str, str], field):
    path = write_spec(tmp_path)
    path.write_text(path.read_text().replace(*change, 1))
    assert main(["campaign", "run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert field in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_a_spec_flies_the_bluerov2_with_plant(tmp_path, capsys):
    """``--plant bluerov2-heavy``: the spec's parameters checked against its eight thrusters, the rows its runs."""
    shipped = load_spec("bluerov2-uncertainty")
    assert (shipped.plant, base_scenario(shipped).thrusters.count) == ("bluerov2-heavy", 8)
    spec_path = tmp_path / "small.toml"
    spec_path.write_text(write_spec(tmp_path, samples=2).read_text().replace(
        'controllers = ["pid", "l1_ext_sat"]', 'controllers = ["pid"]').replace("duration_s = 35.0", "duration_s = 20.0"))
    out = tmp_path / "out"
    code = main(["campaign", "run", str(spec_path), "--plant", "bluerov2-heavy", "--workers", "1", "--out", str(out),
                 "--no-progress"])
    assert code == 0, capsys.readouterr().err
    spec = load_spec(spec_path, plant="bluerov2-heavy")
    base = base_scenario(spec)
    (sid, controller), row = next(iter(rows_by_run(out / "results.csv").items()))
    values = design(spec.parameters, spec.sampling)[int(sid)]
    scenario = apply_values(base, values)
    assert scenario.thrusters.forward_gain == (values["thrusters.forward_gain"],) * 8
    single = run_scenario(scenario, controller, seed=int(row["seed"]), engine="python")
    expected = {k: format_value(v) for k, v in metric_row(single.metrics, spec.metrics).items()}
    assert {k: row[k] for k in expected} == expected
