"""acrov recording rerun's logic: a recorded sensor stream through a controller offline."""

import json
from pathlib import Path

import numpy as np
import pytest

from acrov_core.errors import UserError
from acrov_core.identification.rerun import RecordedStream, parse_gains, read_stream, rerun
from acrov_core.experiments.runner import build_simulation, run_scenario


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """An ``acrov run --out`` folder of 20 s of the nominal scenario with PID."""
    result = run_scenario("nominal", "pid", seed=3, duration_s=20.0)
    folder = tmp_path_factory.mktemp("run") / "nominal-pid-seed3"
    folder.mkdir()
    result.timeseries.to_csv(folder / "timeseries.csv")
    (folder / "metrics.json").write_text(json.dumps(result.summary()))
    return folder


def test_an_exact_stream_reproduces_the_commands_exactly():
    sim, _ = build_simulation("nominal", "pid", seed=5)
    frames = [sim.step() for _ in range(250)]
    stream = RecordedStream(
        path=Path("in-memory"), t_s=np.array([f.t_s for f in frames]), samples=[f.sample for f in frames],
        references=[f.reference for f in frames],
        commanded_n=np.array([(f.wrench.tau_z_n, f.wrench.tau_theta_nm) for f in frames]),
        vertical_cmd_n=np.array([f.allocation.thrust_n[4:6] for f in frames]),
        driven=np.ones((250, 2), bool), controller="pid", gains=None)
    result = rerun(stream, "pid")
    assert result.depth.max_diff == 0.0 and result.pitch.max_diff == 0.0
    assert result.depth.periods == result.pitch.periods == 250 and result.segments == [(0.0, frames[-1].t_s, 250)]


def test_an_acrov_run_csv_matches_to_its_six_digits_and_another_controller_differs(run_folder):
    stream = read_stream(run_folder)
    assert stream.controller == "pid" and stream.scenario == "nominal" and stream.period_s == pytest.approx(0.1)
    same = rerun(stream, "pid")
    assert same.depth.max_diff is not None and same.pitch.max_diff is not None
    assert same.depth.max_diff < 1e-4 and same.pitch.max_diff < 1e-5  # the CSV's rounding, nothing else
    other = rerun(stream, "nasf")
    assert other.depth.rms_diff is not None
    assert other.depth.rms_diff > 0.05 and other.depth.periods == len(stream)
    assert other.summary()["depth"]["rms_diff_n"] == other.depth.rms_diff
    softer = rerun(stream, "pid", gains={"depth_kp": 2.0})  # over the recorded gains
    assert softer.depth.rms_diff is not None
    assert softer.gains["depth_kp"] == 2.0 and softer.depth.rms_diff > 1e-3


def test_bad_input_is_one_user_error(run_folder, tmp_path):
    with pytest.raises(UserError, match="no such recording"):
        read_stream(tmp_path / "nothing")
    with pytest.raises(UserError, match="unknown controller 'bang'"):
        rerun(read_stream(run_folder), "bang")
    with pytest.raises(UserError, match="--gains: depth_kp"):
        rerun(read_stream(run_folder), "pid", gains={"depth_kp": -1})
    with pytest.raises(UserError, match="--gains: not JSON"):
        parse_gains("{depth")
    with pytest.raises(UserError, match="expected a JSON object"):
        parse_gains("[1]")
    lines = (run_folder / "timeseries.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name != "roll_rate_meas_radps"]
    (tmp_path / "old.csv").write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in lines) + "\n")
    with pytest.raises(UserError, match="missing columns roll_rate_meas_radps"):
        read_stream(tmp_path / "old.csv")
