"""acrov identify: recordings simulated with known parameters and sensor noise, and the parameters recovered.

Each flight is open-loop manual thrust on the ``pool`` plant with chosen true values (its
2 mm depth noise, 1 mm quantum, 30 ms latency, dead zone and backlash). The fit starts from
``pool``'s own values, not the truth, except for what a test says the plant file knows.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from acrov_core.identification import identify as idn
from acrov_core.cli import main
from acrov_core.experiments.plant_files import PlantSpec, load_plant
from acrov_core.recording.recordings import load_timeseries
from acrov_core.signals import Wrench
from acrov_core.closed_loop.simulation import Simulation
from acrov_core.recording.timeseries import TimeSeries

VERTICAL_GAIN = 0.85
#: The plant the test recordings are simulated on (with TRUE's values): the pool's physical
#: estimates (0.2 s thruster lag, 0.2 N dead zone and backlash), not its calibrated values, which
#: the calibration may move (it set the lag and backlash to 0): the tests' truths stay fixed.
BASE_PLANT = "pool-estimates"
TRUE: dict[str, Any] = {"vehicle.damping_heave_nspm": 2.5, "vehicle.quadratic_damping_heave_ns2pm2": 6.0,
        "vehicle.floatability_n": -1.0, "thrusters.time_constant_s": 0.3,
        "thrusters.forward_gain": (1.0, 1.0, 1.0, 1.0, VERTICAL_GAIN, VERTICAL_GAIN),
        "vehicle.damping_pitch_nmsprad": 0.06, "vehicle.righting_moment_nm": 0.4}
#: Per-thruster command that holds W - B = -1 N against the 0.2 N backlash when the command comes from below [N].
HOLD_FROM_BELOW_N = 0.5 / VERTICAL_GAIN + 0.1
#: Dive (both thrusters at their limit), brake (no thrust) and hold: the vehicle comes to rest near 27 cm.
DIVE_AND_HOLD = [(2.5, 2.2, 0.0), (0.8, 0.0, 0.0), (8.0, 2 * HOLD_FROM_BELOW_N, 0.0)]
#: Releases into free decay: from rest (after 1 N of thrust) and from a dive at full thrust.
RELEASES = [(3.2, 2.2, 0.0), (3.0, 1.0, 0.0), (4.5, 0.0, 0.0), (3.2, 2.2, 0.0), (2.5, 0.0, 0.0)] * 4
#: Thrust steps of +-0.6 N about a near-hold, after a dive.
STEPS = [(3.0, 2.2, 0.0), (1.0, 1.2, 0.0)] + [(2.0, 0.6, 0.0), (2.0, 1.8, 0.0)] * 5
#: Pitch-moment steps of +-0.03 N m about the hold.
PITCH_STEPS = DIVE_AND_HOLD[:2] + [(3.0, 2 * HOLD_FROM_BELOW_N, 0.0)] + [
    (3.0, 2 * HOLD_FROM_BELOW_N, m) for m in (0.03, 0.0, -0.03, 0.0)] * 3


def fly(plant: PlantSpec, profile: list[tuple[float, float, float]], seed: int = 1) -> TimeSeries:
    """Manual flight: each (duration [s], tau_z [N], tau_theta [N m]) held in turn."""
    sim = Simulation(plant.config(), seed=seed)
    for duration, tau_z, tau_theta in profile:
        for _ in range(int(round(duration / sim.period_s))):
            sim.step(manual=Wrench(tau_z, tau_theta))
    return sim.timeseries()


@pytest.fixture(scope="module")
def truth() -> PlantSpec:
    return load_plant(BASE_PLANT).with_values(TRUE)


@pytest.fixture(scope="module")
def pool() -> PlantSpec:
    return load_plant(BASE_PLANT)


def _segments(ts: TimeSeries, plant: PlantSpec, kinds: set[str], axes: tuple[idn.Axis, ...] = ("heave",)) -> list[idn.Segment]:
    found = idn.find_segments(ts, idn.Prior.from_plant(plant), axes)
    return [s for s in found if s.kind in kinds]


def test_free_decay_recovers_the_damping_terms(truth: PlantSpec, pool: PlantSpec) -> None:
    # The plant file knows the mass plus added mass (the anchor) and, from an earlier step test, the lag and gain.
    known = pool.with_values({k: TRUE[k] for k in ("thrusters.time_constant_s", "thrusters.forward_gain")})
    ts = fly(truth, RELEASES)
    segments = _segments(ts, known, {"free_decay"})
    assert len(segments) == 8
    result = idn.identify(ts, known, segments, anchor="mass",
                          hold=("thrusters.time_constant_s", "thrusters.forward_gain"))
    for key in ("vehicle.damping_heave_nspm", "vehicle.quadratic_damping_heave_ns2pm2", "vehicle.floatability_n"):
        est = result.params[key]
        assert est.identifiable, key
        assert_allclose(est.value, TRUE[key], rtol=0.10, err_msg=key)
        assert est.ci_low <= est.value <= est.ci_high
    assert result.residual_rms["depth_m"] < 0.0025  # the sensor's 2 mm noise, 1 mm quantum


def test_thrust_steps_recover_the_thruster_gain_and_lag(truth: PlantSpec, pool: PlantSpec) -> None:
    ts = fly(truth, STEPS)
    segments = _segments(ts, pool, {"step"})
    assert len(segments) >= 8
    result = idn.identify(ts, pool, segments, anchor="mass")
    gain, lag = result.params["thrusters.forward_gain"], result.params["thrusters.time_constant_s"]
    assert gain.identifiable and lag.identifiable
    assert_allclose(gain.value, VERTICAL_GAIN, rtol=0.10)
    assert_allclose(lag.value, TRUE["thrusters.time_constant_s"], rtol=0.10)
    assert "thrusters.reverse_gain" in result.fixed  # no negative thrust in the steps: not excited


def test_a_hold_gives_the_floatability(truth: PlantSpec, pool: PlantSpec) -> None:
    known = pool.with_values({"thrusters.forward_gain": TRUE["thrusters.forward_gain"]})  # the anchor
    ts = fly(truth, DIVE_AND_HOLD)
    segments = _segments(ts, known, {"hold"})
    assert [s.kind for s in segments] == ["hold"]
    result = idn.identify(ts, known, segments, anchor="gain")
    est = result.params["vehicle.floatability_n"]
    assert est.identifiable
    assert_allclose(est.value, TRUE["vehicle.floatability_n"], rtol=0.10)
    # A hold does not move: nothing about the damping or the inertia.
    assert not result.params["vehicle.quadratic_damping_heave_ns2pm2"].identifiable
    assert not result.params["vehicle.added_mass_heave_kg"].identifiable


def test_pitch_steps_recover_the_pitch_damping_and_righting_moment(truth: PlantSpec, pool: PlantSpec) -> None:
    known = pool.with_values({"thrusters.forward_gain": TRUE["thrusters.forward_gain"]})
    ts = fly(truth, PITCH_STEPS)
    segments = _segments(ts, known, {"step", "hold", "free_decay"}, axes=("pitch",))
    assert {s.axis for s in segments} == {"pitch"} and any(s.kind == "step" for s in segments)
    result = idn.identify(ts, known, segments, anchor="gain")
    for key in ("vehicle.damping_pitch_nmsprad", "vehicle.righting_moment_nm"):
        assert result.params[key].identifiable, key
        assert_allclose(result.params[key].value, TRUE[key], rtol=0.10, err_msg=key)
    assert not result.params["vehicle.quadratic_damping_pitch_nms2prad2"].identifiable  # too slow to tell


def test_segments_are_found_by_kind_and_fully_submerged(truth: PlantSpec, pool: PlantSpec) -> None:
    ts = fly(truth, DIVE_AND_HOLD + RELEASES[:5])
    segments = idn.find_segments(ts, idn.Prior.from_plant(pool), ("heave",))
    assert {"hold", "step", "free_decay"} <= {s.kind for s in segments}
    for s in segments:
        rows = (ts.t_s >= s.t0_s) & (ts.t_s <= s.t1_s)
        assert np.all(ts.depth_meas_m[rows] > 0.02) and s.t1_s > s.t0_s
    assert all(a.t1_s < b.t0_s for a, b in zip(segments, segments[1:]))  # no row fitted twice


# --- the command line ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An ``acrov run --out``-style folder (timeseries.csv, metrics.json naming a pool scenario)."""
    plant = load_plant(BASE_PLANT).with_values({"vehicle.damping_heave_nspm": 1.0, "vehicle.floatability_n": -1.0,
                                            "vehicle.quadratic_damping_heave_ns2pm2": 10.0})
    out = tmp_path_factory.mktemp("identify") / "pool-nominal-manual-seed1"
    out.mkdir()
    fly(plant, [(2.5, 2.2, 0.0), (0.8, 0.0, 0.0), (6.0, 1.4, 0.0)] + RELEASES[:10]).to_csv(out / "timeseries.csv")
    (out / "metrics.json").write_text(json.dumps({"scenario": "pool-nominal"}))
    return out


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's usage errors
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_json_schema_and_out_plant_file(run_folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_file = tmp_path / "identified.toml"
    # --plant: the recording's scenario flies the calibrated pool, the recording was made on BASE_PLANT.
    code, out, err = _cli(["identify", str(run_folder), "--plant", BASE_PLANT, "--json", "--out", str(out_file)],
                          capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert {"params", "segments", "residual_rms", "fixed", "anchor"} <= set(payload)
    for key, p in payload["params"].items():
        assert set(p) == {"value", "ci_low", "ci_high", "identifiable"}, key
        assert p["ci_low"] <= p["value"] <= p["ci_high"]
    assert "vehicle.added_mass_heave_kg" in payload["params"]  # anchor gain: the inertia is estimated
    for seg in payload["segments"]:
        assert {"t0_s", "t1_s", "kind", "rms_residual"} <= set(seg)
    assert payload["residual_rms"]["depth_m"] > 0
    # The written plant loads, carries the identifiable estimates and keeps pool's ranges.
    written = load_plant(out_file)
    for key, p in payload["params"].items():
        if p["identifiable"] and key.startswith("vehicle."):
            assert_allclose(written.value(key), p["value"], rtol=1e-12)
    assert written.ranges == load_plant(BASE_PLANT).ranges
    assert written.value("vehicle.hull_height_m") == load_plant(BASE_PLANT).value("vehicle.hull_height_m")


def test_cli_report_and_a_server_recording_folder(run_folder: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    # A server recording: telemetry.csv and meta.json naming its plant (a path here).
    rec = tmp_path / "recordings" / "20250101T000000Z-pool"
    rec.mkdir(parents=True)
    rec.joinpath("telemetry.csv").write_text(run_folder.joinpath("timeseries.csv").read_text())
    plant_file = tmp_path / "mine.toml"
    plant_file.write_text(load_plant(BASE_PLANT).to_toml().replace(f'name = "{BASE_PLANT}"', 'name = "mine"'))
    rec.joinpath("meta.json").write_text(json.dumps({"plant": str(plant_file)}))
    assert len(load_timeseries(rec)) == len(load_timeseries(run_folder))
    plots = tmp_path / "plots"
    code, out, err = _cli(["identify", str(rec), "--plots", str(plots)], capsys)
    assert code == 0, err
    assert "plant 'mine'" in out and "95 % CI" in out and "free_decay" in out
    assert sorted(p.suffix for p in plots.iterdir()) == [".png"] * len(list(plots.iterdir())) and any(plots.iterdir())


def test_cli_bad_input_is_one_line_and_exit_2(run_folder: Path, tmp_path: Path, truth: PlantSpec,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    floating = tmp_path / "floating"
    floating.mkdir()
    fly(truth, [(10.0, 0.0, 0.0)]).to_csv(floating / "timeseries.csv")  # never leaves the surface
    cases = [
        ["identify", str(tmp_path / "nope")],
        ["identify", str(floating)],
        ["identify", str(run_folder), "--segment", "5"],
        ["identify", str(run_folder), "--segment", "9:3"],
        ["identify", str(run_folder), "--segment", "0:5"],  # starts at the surface
        ["identify", str(run_folder), "--segment", "100:900"],
    ]
    for args in cases:
        code, out, err = _cli(args, capsys)
        assert code == 2, args
        assert out == "" and len(err.strip().splitlines()) == 1, (args, err)
    assert "no usable segment" in _cli(["identify", str(floating)], capsys)[2]


#: The BlueROV2 Heavy's releases: dives down and up at 40 and 30 N (its four vertical T200s) into free decay.
BLUEROV2_RELEASES = [(4.0, 60.0, 0.0)] + [(3.0, 40.0, 0.0), (4.0, 0.0, 0.0), (3.0, -30.0, 0.0), (4.0, 0.0, 0.0)] * 3


def test_bluerov2_heave_damping_and_floatability_from_its_own_recording(tmp_path: Path,
                                                                        capsys: pytest.CaptureFixture[str]) -> None:
    # The heave force comes from all eight thrusters through the geometry matrix (the four verticals here),
    # read back from the recording's eight thruster columns; the fit starts away from the truth.
    truth = load_plant("bluerov2-heavy")
    folder = tmp_path / "bluerov2-manual"
    folder.mkdir()
    fly(truth, BLUEROV2_RELEASES).to_csv(folder / "timeseries.csv")
    ts = load_timeseries(folder)
    assert ts.thrust_cmd_n.shape[1] == 8 and np.ptp(ts.thrust_cmd_n[:, 6]) > 10.0
    start = truth.with_values({"vehicle.damping_heave_nspm": 20.0, "vehicle.quadratic_damping_heave_ns2pm2": 300.0,
                               "vehicle.floatability_n": 0.5})
    start_file = tmp_path / "bluerov2-start.toml"
    start_file.write_text(start.to_toml().replace('name = "bluerov2-heavy"', 'name = "bluerov2-start"'))
    held = ["thrusters.time_constant_s", "thrusters.forward_gain", "thrusters.reverse_gain"]
    code, out, err = _cli(["identify", str(folder), "--plant", str(start_file), "--anchor", "mass", "--json",
                           *(a for key in held for a in ("--hold", key))], capsys)
    assert code == 0, err
    payload = json.loads(out)
    assert [s["kind"] for s in payload["segments"]].count("free_decay") == 6  # and the dives' steps
    for key in ("vehicle.damping_heave_nspm", "vehicle.quadratic_damping_heave_ns2pm2", "vehicle.floatability_n"):
        assert payload["params"][key]["identifiable"], key
        assert_allclose(payload["params"][key]["value"], truth.value(key), rtol=0.10, err_msg=key)


def test_a_diverging_trial_model_is_a_point_the_fit_rejects_not_a_crash(pool: PlantSpec) -> None:
    """A trial of the optimiser whose pitch model diverges (here a negative pitch damping) used to end in
    math.sin(inf)'s ValueError, a traceback of `acrov identify`; it is now an output of inf."""
    prior = idn.Prior.from_plant(pool)
    steps, k = 200, len(prior.rows.pitch)
    data = idn._SegmentData(
        segment=idn.Segment(0.0, 2.0, "given", "pitch"), rows=np.arange(21), t_out=np.linspace(0.0, 2.0, 21),
        y=np.zeros(21), c=np.zeros((21, k)), periods=np.full(21, 0.1), step_h=np.full(steps, 0.01),
        step_row=np.repeat(np.arange(20), 10), step_offset=np.tile(np.arange(10) * 0.01, 20),
        out_step=np.arange(0, steps + 1, 10))
    p = {**prior.values, "Dq": -1e3, "Dnq": 0.0}  # negative damping: the rate grows without bound
    out = idn._simulate(data, p, 0.1, 0.0, prior)
    assert out.shape == (21,) and np.all(np.isinf(out))
    stable = idn._simulate(data, {**prior.values}, 0.1, 0.0, prior)
    assert np.all(np.isfinite(stable)) and abs(stable[0] - 0.1) < 1e-12
