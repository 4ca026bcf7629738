"""End to end from the command line: `acrov run`, `acrov bench` and the PID's bounds."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from acrov_core.cli import main
from acrov_core.experiments.runner import run_scenario


@pytest.fixture(scope="module")
def nominal():
    return run_scenario("nominal", "pid")


def test_nominal_pid_meets_the_core_bounds(nominal):
    m = nominal.metrics
    assert m.depth.settling_time_s is not None and m.depth.settling_time_s <= 45.0
    assert m.depth.ss_rmse_m < 0.05
    assert m.pitch.ss_rmse_rad < math.radians(1.5)
    assert not m.surfaced
    assert 0.9 <= m.rms_force_n <= 2.2
    # The thesis' PID trait: the integral is still catching up with the floatability at 15 s.
    assert m.depth.error_at_15s_m < -0.05


def test_buoyancy_saturates_more_than_nominal(nominal):
    buoyancy = run_scenario("buoyancy", "pid")
    assert sum(buoyancy.metrics.saturation_fraction) > sum(nominal.metrics.saturation_fraction)


def test_same_seed_same_metrics_other_seed_differs(nominal):
    again = run_scenario("nominal", "pid")
    assert again.summary() == nominal.summary()
    other = run_scenario("nominal", "pid", seed=7)
    assert other.metrics.depth.ss_rmse_m != nominal.metrics.depth.ss_rmse_m


def test_timeseries_columns_and_csv(nominal, tmp_path):
    ts = nominal.timeseries
    assert len(ts) == 1800
    assert np.allclose(np.diff(ts.t_s), 0.1)
    assert np.all(np.abs(ts.thrust_cmd_n) <= 1.1 + 1e-12)
    header = ts.to_csv(tmp_path / "ts.csv").splitlines()[0].split(",")
    assert {"t_s", "depth_m", "ref_depth_m", "thrust5_n", "saturated6", "pid_depth_integral_n"} <= set(header)


def test_run_json_prints_one_object_and_writes_files(tmp_path, capsys):
    code = main(["run", "nominal", "--controller", "pid", "--duration", "30", "--out", str(tmp_path), "--json"])
    out = capsys.readouterr().out
    assert code == 0
    obj = json.loads(out)
    assert set(obj) >= {"scenario", "controller", "seed", "duration_s", "depth", "pitch", "rms_force_n",
                        "input_noise_n", "saturation_fraction", "surfaced", "impacts"}
    assert obj["duration_s"] == 30
    run_dir = tmp_path / "nominal-pid-seed1"
    assert (run_dir / "figure.png").stat().st_size > 10_000
    assert (run_dir / "timeseries.csv").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "atlantis"], "unknown scenario 'atlantis'"),
        (["run", "nominal", "--controller", "magic"], "unknown controller 'magic'"),
        (["run", "nominal", "--duration", "nan"], "expected a finite number"),
        (["run", "nominal", "--duration", "-5"], "--duration must be a positive"),
        (["run", "nominal", "--seed", "-1"], "expected a seed >= 0"),
    ],
)
def test_user_mistakes_exit_2_with_one_line(argv, message, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "acrov_server.cli", *argv, "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_bench_json(capsys):
    assert main(["bench", "--repeats", "3", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["sim_seconds"] == 180
    assert figures["realtime_factor"] == pytest.approx(180 / figures["wall_seconds"])
    assert figures["cpu_realtime_factor"] == pytest.approx(180 / figures["cpu_seconds"])
    assert figures["cpu_best_seconds"] <= figures["cpu_seconds"]  # the fastest of the 3, the median beside it
    assert figures["cpu_best_realtime_factor"] == pytest.approx(180 / figures["cpu_best_seconds"])
    assert (figures["controller"], figures["plant"], figures["engine"]) == ("pid", "appendix-e", "compiled")


def test_bench_interleaves_the_cases_and_each_round_starts_one_further(monkeypatch):
    import types

    from acrov_core.experiments import runner

    flown: list[str] = []

    def fake_build(scenario, controller, *, engine):
        sim = types.SimpleNamespace(plant=types.SimpleNamespace(engine="compiled"),
                                    run=lambda duration_s: flown.append(controller))
        return sim, None

    monkeypatch.setattr(runner, "build_simulation", fake_build)
    rows = runner.benchmarks([("pid", "appendix-e"), ("nasf", "appendix-e"), ("l1", "pool")], repeats=3)
    assert flown == ["pid", "nasf", "l1",            # the untimed warm-ups
                     "pid", "nasf", "l1", "nasf", "l1", "pid", "l1", "pid", "nasf"]
    assert [(r["controller"], r["plant"]) for r in rows] == [("pid", "appendix-e"), ("nasf", "appendix-e"), ("l1", "pool")]
