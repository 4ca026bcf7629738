"""Recordings read back bit-exact: their metrics are those of the in-memory time series.

meta.json follows the run (rows, last t) and a run that never closed is marked interrupted.
Time here is a fake wall clock: the tests count rows, they never wait.
"""

import csv
import errno
import json
import logging

import numpy as np
import pytest

from acrov_core.experiments.metrics import compute_metrics
from acrov_core.recording.recorded_row import COLUMNS
from acrov_core.experiments.runner import build_simulation
from acrov_server.control import recording
from acrov_server.control.modes import Active, Mode
from acrov_server.control.telemetry_frame import build_frame
from acrov_server.control.recording import (
    Recorder,
    list_runs,
    load_timeseries,
    mark_unfinished,
    read_meta,
    recording_metrics,
)


class FakeClock:
    """A wall clock the test moves: ``t0 + ticks / 10`` (exact at whole seconds)."""

    def __init__(self) -> None:
        self.ticks = 0

    def __call__(self) -> float:
        return 1000.0 + self.ticks / 10

    def advance(self, seconds: float) -> None:
        self.ticks += round(10 * seconds)


def _record(tmp_path, seconds=30.0, **kwargs):
    sim, _ = build_simulation("nominal", "pid", seed=2)
    rec = Recorder(tmp_path, {"scenario": "nominal", "thrust_limit_n": 1.1, "impacts": []}, flush_interval_s=1.0,
                   **kwargs)
    _rows(sim, rec, seconds)
    return sim, rec


def telemetry(frame, seq=0):
    """The server's telemetry frame of one of the core's periods (what the recorder writes from)."""
    return build_frame(frame, wall=0.0, seq=seq, instance_id="test", mode=Mode(Active.trajectory, True, True),
                       armed=True, lease=None, controller="pid", simulated=True, targets=(None, None),
                       trajectory=None, alerts=[])


def _rows(sim, rec, seconds):
    for _ in range(int(round(seconds / sim.period_s))):
        rec.row(telemetry(sim.step()))


def _meta(rec):
    return json.loads((rec.path / "meta.json").read_text())


def _csv_rows(rec):
    """Whole data rows in telemetry.csv (header left out)."""
    return (rec.path / "telemetry.csv").read_bytes().count(b"\n") - 1


def _kill(rec):
    """What a killed server leaves: the OS closes its files (releasing the writer lock), close() never runs."""
    rec._csv_file.close()
    rec._events.close()


def test_round_trip_is_exact(tmp_path):
    sim, rec = _record(tmp_path)
    rec.close()
    expected = sim.timeseries()
    got = load_timeseries(rec.path)
    for name in COLUMNS:  # every scalar column of the core's schema, as the server wrote it
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), err_msg=name)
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


# --------------------------------------------------------------------------------------
# meta.json while running
# --------------------------------------------------------------------------------------
def test_meta_counts_the_rows_in_the_csv_after_each_update(tmp_path):
    clock = FakeClock()
    sim, rec = _record(tmp_path, seconds=5.0, clock=clock)  # 50 rows
    assert _meta(rec)["rows"] == 0 and _meta(rec)["last_t_s"] is None
    clock.advance(9.9)
    rec.maybe_flush()  # the CSV is flushed (1 s), meta.json not yet (10 s)
    assert rec.flushed_bytes > 0 and _meta(rec)["rows"] == 0
    clock.advance(0.1)
    rec.maybe_flush()
    meta = _meta(rec)
    assert meta["rows"] == 50 == _csv_rows(rec)
    assert meta["last_t_s"] == sim.timeseries().t_s[-1] == load_timeseries(rec.path).t_s[-1]
    assert meta["finished"] is None and "interrupted" not in meta
    rec.close()
    assert _meta(rec)["rows"] == 50 and _meta(rec)["finished"]


def test_meta_is_never_staler_than_the_interval_in_the_loop(tmp_path):
    clock = FakeClock()
    sim, rec = _record(tmp_path, seconds=0.0, clock=clock)
    seen = []
    for k in range(1, 251):  # 25 s of a 10 Hz loop: row, then maybe_flush with the loop's clock
        rec.row(telemetry(sim.step()))
        clock.advance(0.1)
        rec.maybe_flush(clock())
        meta = _meta(rec)
        assert k - meta["rows"] < 100  # a count: at most the 10 s interval's 100 rows behind (fake clock)
        seen.append(meta["rows"])
    assert sorted(set(seen)) == [0, 100, 200]  # an update every 10 s, each counting every row so far
    assert _meta(rec)["last_t_s"] == sim.timeseries().t_s[199]
    rec.close()


def test_meta_interval_is_a_setting(tmp_path):
    clock = FakeClock()
    _, rec = _record(tmp_path, seconds=3.0, clock=clock, meta_interval_s=2.0)
    clock.advance(2.0)
    rec.maybe_flush()
    assert _meta(rec)["rows"] == 30
    rec.close()


def test_a_failing_meta_write_is_logged_once_and_recording_goes_on(tmp_path, monkeypatch, caplog):
    clock = FakeClock()
    sim, rec = _record(tmp_path, seconds=1.0, clock=clock)
    real = recording._write_json_atomically

    def full_disk(path, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(recording, "_write_json_atomically", full_disk)
    with caplog.at_level(logging.WARNING, logger="acrov.server"):
        for _ in range(3):
            _rows(sim, rec, 10.0)
            clock.advance(10.0)
            rec.maybe_flush()  # never raises into the loop
    assert rec.write_errors == 3
    assert [r.getMessage() for r in caplog.records].count(
        f"recording {rec.run_id}: cannot write meta.json ([Errno 28] No space left on device); "
        "recording goes on (logged once)") == 1
    assert _meta(rec)["rows"] == 0 and _csv_rows(rec) == 310  # the rows kept coming
    monkeypatch.setattr(recording, "_write_json_atomically", real)
    clock.advance(10.0)
    rec.maybe_flush()
    assert _meta(rec)["rows"] == 310
    rec.close()
    assert _meta(rec)["finished"]


# --------------------------------------------------------------------------------------
# Runs that never finished
# --------------------------------------------------------------------------------------
def test_a_killed_run_is_marked_interrupted_with_its_whole_rows(tmp_path):
    clock = FakeClock()
    sim, rec = _record(tmp_path, seconds=5.0, clock=clock)
    clock.advance(10.0)
    rec.maybe_flush()  # meta.json: 50 rows
    _rows(sim, rec, 3.0)  # 30 more, never counted in meta.json
    _kill(rec)
    with (rec.path / "telemetry.csv").open("a") as fh:
        fh.write("8.1,0.4012,0.0")  # a row cut by the kill
    assert _meta(rec)["rows"] == 50 and _meta(rec)["finished"] is None

    assert mark_unfinished(tmp_path) == [rec.run_id]
    meta = _meta(rec)
    assert meta["interrupted"] is True and meta["finished"] is None
    assert meta["rows"] == 80 and meta["last_t_s"] == sim.timeseries().t_s[79]
    assert meta["scenario"] == "nominal" and meta["id"] == rec.run_id  # the rest is kept
    assert len(load_timeseries(rec.path)) == 80  # the cut row is left out there too
    [listed] = list_runs(tmp_path)
    assert listed["interrupted"] is True and listed["rows"] == 80 and listed["id"] == rec.run_id
    assert mark_unfinished(tmp_path) == []  # marked once


def test_runs_being_written_finished_or_excluded_are_left_alone(tmp_path):
    clock = FakeClock()
    _, live = _record(tmp_path / "a", seconds=2.0, clock=clock)
    _, done = _record(tmp_path / "a", seconds=2.0, clock=clock)
    done.close()
    _, dead = _record(tmp_path / "a", seconds=2.0, clock=clock)
    _kill(dead)
    before = {r.run_id: _meta(r) for r in (live, done, dead)}
    assert mark_unfinished(tmp_path / "a", exclude=[dead.run_id]) == []
    assert {r.run_id: _meta(r) for r in (live, done, dead)} == before
    assert mark_unfinished(tmp_path / "a") == [dead.run_id]
    assert _meta(live) == before[live.run_id]  # this process is writing it: its lock says so
    live.close()
    assert mark_unfinished(tmp_path / "missing") == []


def test_list_runs_and_mark_unfinished_survive_odd_folders(tmp_path):
    header = ",".join(recording.COLUMNS) + "\n"
    no_meta = tmp_path / "20240101T000000Z-no-meta"
    no_meta.mkdir()
    (no_meta / "telemetry.csv").write_text(header + "0.1," + "0," * 10 + "\n" + "0.2,0")
    for name, text in (("20240102T000000Z-corrupt", '{"rows": 3, "finis'), ("20240103T000000Z-list", "[1, 2]")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "telemetry.csv").write_text(header)
        (tmp_path / name / "meta.json").write_text(text)
    (tmp_path / "meta.json.tmp").write_text("{}")  # stray files and folders without telemetry are not runs
    (tmp_path / "empty").mkdir()

    assert mark_unfinished(tmp_path) == [no_meta.name]
    assert read_meta(no_meta) == {"id": no_meta.name, "finished": None, "interrupted": True, "rows": 1,
                                  "last_t_s": 0.1}
    assert (tmp_path / "20240102T000000Z-corrupt" / "meta.json").read_text() == '{"rows": 3, "finis'  # untouched
    assert [m["id"] for m in list_runs(tmp_path)] == ["20240103T000000Z-list", "20240102T000000Z-corrupt",
                                                     no_meta.name]
    assert read_meta(tmp_path / "20240103T000000Z-list") == {"id": "20240103T000000Z-list"}


@pytest.mark.parametrize("tail", ["", "0.3,0.1"])
def test_mark_unfinished_counts_an_empty_run(tmp_path, tail):
    run = tmp_path / "run"
    run.mkdir()
    (run / "telemetry.csv").write_text(",".join(recording.COLUMNS) + "\n" + tail)
    (run / "meta.json").write_text(json.dumps({"id": "run", "finished": None, "rows": 7}))
    assert mark_unfinished(tmp_path) == ["run"]
    assert read_meta(run)["rows"] == 0 and read_meta(run)["last_t_s"] is None


# --------------------------------------------------------------------------------------
# nothing lost across faults: the whole packet, the driven axes, the packet's freshness, gaps
# --------------------------------------------------------------------------------------
def _events(rec, kind):
    return [e for e in map(json.loads, (rec.path / "events.jsonl").read_text().splitlines()) if e["kind"] == kind]


def test_the_whole_packet_and_the_feed_forward_are_recorded(tmp_path):
    sim, _ = build_simulation("nominal", "pid", seed=2)
    rec = Recorder(tmp_path, {"scenario": "nominal", "thrust_limit_n": 1.1, "impacts": []})
    for _ in range(300):  # 30 s: the plan's ramps (reference rates and accelerations) have begun
        rec.row(telemetry(sim.step(horizontal=(0.3, 0.2, 0.02))))
    rec.close()
    got, expected = load_timeseries(rec.path), sim.timeseries()
    for name in ("roll_meas_rad", "yaw_meas_rad", "roll_rate_meas_radps", "pitch_rate_meas_radps",
                 "yaw_rate_meas_radps", "valid_meas", "ref_depth_rate_mps", "ref_depth_acc_mps2"):
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), err_msg=name)
        assert np.any(getattr(got, name) != 0), name
    with (rec.path / "telemetry.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["driven_depth"] + r["driven_pitch"] + r["packet_fresh"] for r in rows} == {"111"}
    # the simulator has no link: no packet stamp, no link counts
    assert all(r[c] == "" for r in rows for c in ("packet_seq", "packet_time_s", *recording.LINK_COLUMNS))


def test_periods_without_a_packet_are_marked_and_each_gap_is_an_event(tmp_path):
    sim, _ = build_simulation("nominal", "pid", seed=2)
    rec = Recorder(tmp_path, {"scenario": "nominal", "thrust_limit_n": 1.1, "impacts": []})
    fresh = [True] * 5 + [False] * 3 + [True] * 4 + [False] * 2  # a gap, then one still open at the end
    frames = [telemetry(sim.step()) for _ in fresh]
    for frame, ok in zip(frames, fresh):
        rec.row(frame, fresh=ok, driven=(True, False))
    rec.close()
    gaps = _events(rec, "gap")
    assert [(g["start_t_s"], g["end_t_s"], g["periods"], g["lost"]) for g in gaps] == [
        (frames[5].t, frames[8].t, 3, None), (frames[12].t, None, 2, None)]
    with (rec.path / "telemetry.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["packet_fresh"] for r in rows] == [str(int(x)) for x in fresh]
    assert {(r["driven_depth"], r["driven_pitch"]) for r in rows} == {("1", "0")}


def test_a_recording_made_before_the_newer_columns_still_loads(tmp_path, capsys):
    from acrov_core.recording.recorded_row import ADDED_COLUMNS
    from acrov_server.cli import main as cli_main

    _, rec = _record(tmp_path, seconds=20.0)
    rec.close()
    new = set(ADDED_COLUMNS) | set(recording.SERVER_COLUMNS) - {"mode", "controller", "internals"}
    with (rec.path / "telemetry.csv").open() as fh:
        table = list(csv.reader(fh))
    keep = [i for i, name in enumerate(table[0]) if name not in new]
    old = tmp_path / "old"
    old.mkdir()
    (old / "meta.json").write_text((rec.path / "meta.json").read_text())
    with (old / "telemetry.csv").open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows([[row[i] for i in keep] for row in table])
    ts = load_timeseries(old)
    assert len(ts) == 200 and all(np.isnan(getattr(ts, name)).all() for name in ADDED_COLUMNS)
    assert recording_metrics(old) == recording_metrics(rec.path)
    assert cli_main(["recording", "metrics", str(old), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == recording_metrics(rec.path)
