"""Recordings read back bit-exact: their metrics are those of the in-memory time series."""

import json

import numpy as np

from acrov_core.metrics import compute_metrics
from acrov_core.runner import build_simulation
from acrov_server.recording import Recorder, load_timeseries, recording_metrics


def _record(tmp_path, seconds=30.0):
    sim, _ = build_simulation("nominal", "pid", seed=2)
    rec = Recorder(tmp_path, {"scenario": "nominal", "thrust_limit_n": 1.1, "impacts": []}, flush_interval_s=1.0)
    for _ in range(int(round(seconds / sim.period_s))):
        rec.row(sim.step(), "trajectory", "pid")
    return sim, rec


def test_round_trip_is_exact(tmp_path):
    sim, rec = _record(tmp_path)
    rec.close()
    expected = sim.timeseries()
    got = load_timeseries(rec.path)
    for name in ("t_s", "depth_m", "pitch_rad", "ref_depth_m", "tau_z_n"):
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name))
    np.testing.assert_array_equal(got.thrust_n, expected.thrust_n)
    np.testing.assert_array_equal(got.saturated, expected.saturated)
    assert set(got.internals) == set(expected.internals)
    assert recording_metrics(rec.path) == compute_metrics(expected).model_dump(mode="json")


def test_flushed_at_least_every_second_and_readable_while_written(tmp_path):
    _, rec = _record(tmp_path, seconds=5.0)
    rec._last_flush -= 1.0  # a second has passed
    rec.maybe_flush()
    assert rec.flushed_bytes > 0
    rows = (rec.path / "telemetry.csv").read_bytes()[: rec.flushed_bytes].decode().splitlines()
    assert len(rows) == 51  # header + 50 periods: nothing lost
    ts = load_timeseries(rec.path, max_bytes=rec.flushed_bytes)
    assert len(ts) == 50
    rec.event("mode", 1.0, active="auto")
    rec.close()
    events = [json.loads(x) for x in (rec.path / "events.jsonl").read_text().splitlines()]
    assert events[0]["kind"] == "mode"
    meta = json.loads((rec.path / "meta.json").read_text())
    assert meta["rows"] == 50 and meta["finished"]


def test_window_is_rebased(tmp_path):
    _, rec = _record(tmp_path, seconds=10.0)
    rec.close()
    ts = load_timeseries(rec.path, since_s=2.0, until_s=5.0)
    assert len(ts) == 30 and ts.t_s[0] == 0.0
