"""The data folder (issue 34): the free-space guard (an alert, then recording stops, never the loop), retention,
the user's own plants and scenarios in it, and numba as an optional extra."""

from __future__ import annotations

import asyncio
import json
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

import pytest

from acrov_client import AcrovClient
from acrov_server.control.disk_space import DiskGuard
from acrov_server.control.retention import apply_retention
from acrov_server.testing import LiveServer
from acrov_server.web.retention_passes import RetentionPasses

from .conftest import TOKEN


def _frames_until(server: LiveServer, predicate: Callable[[dict[str, Any]], bool], *, timeout_s: float = 30.0,
                  ) -> dict[str, Any]:
    with AcrovClient(server.url, token=TOKEN) as client:
        for frame in client.telemetry(rate=20, timeout_s=timeout_s):
            if predicate(frame):
                return frame
    raise AssertionError("no such frame")  # pragma: no cover


def _alert(frame: dict[str, Any], code: str) -> dict[str, Any] | None:
    return next((a for a in frame["alerts"] if a["code"] == code), None)


def test_below_the_stop_level_recording_stops_cleanly_and_the_loop_goes_on(
        make_server: Callable[..., LiveServer], tmp_path: Path) -> None:
    # The real disk, with levels above what any disk has free.
    server = make_server(disk_warn_free_mb=1e15, disk_stop_free_mb=1e15)
    frame = _frames_until(server, lambda f: _alert(f, "disk_low") is not None)
    alert = _alert(frame, "disk_low")
    assert alert is not None and alert["severity"] == "critical" and "recording stopped" in alert["message"]
    recorder = server.runtime.supervisor.recorder
    assert recorder is not None and recorder.closed
    t_stop = frame["t"]
    later = _frames_until(server, lambda f: f["t"] > t_stop + 2.0)  # the loop goes on
    assert later["seq"] > frame["seq"]
    folder = tmp_path / "recordings" / recorder.run_id
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["finished"] is not None and meta["stopped"] == "disk_low"
    events = [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]
    assert events[-1]["kind"] == "recording_stopped" and events[-1]["free_bytes"] > 0
    rows = len((folder / "telemetry.csv").read_text().splitlines())
    _frames_until(server, lambda f: f["t"] > later["t"] + 1.0)
    assert len((folder / "telemetry.csv").read_text().splitlines()) == rows  # nothing written after the stop


def test_below_the_warning_level_an_alert_and_recording_goes_on(make_server: Callable[..., LiveServer]) -> None:
    server = make_server(disk_warn_free_mb=1e15, disk_stop_free_mb=0)
    frame = _frames_until(server, lambda f: _alert(f, "disk_low") is not None)
    alert = _alert(frame, "disk_low")
    assert alert is not None and alert["severity"] == "warning" and "retention_days" in alert["message"]
    recorder = server.runtime.supervisor.recorder
    assert recorder is not None and not recorder.closed


def test_the_guard_reads_the_disk_at_most_every_interval() -> None:
    free = [10_000]
    reads: list[Path] = []

    def fake(path: Path) -> int:
        reads.append(path)
        return free[0]

    clock = [0.0]
    guard = DiskGuard(Path("/x"), warn_free_bytes=5_000, stop_free_bytes=1_000, check_interval_s=5.0,
                      clock=lambda: clock[0], free=fake)
    first = guard.check()
    assert first is not None and first.level == "ok"
    clock[0] = 4.9
    assert guard.check() is None and len(reads) == 1
    free[0] = 4_000
    clock[0] = 5.0
    reading = guard.check()
    assert reading is not None and reading.level == "low"
    free[0] = 999
    clock[0] = 10.0
    reading = guard.check()
    assert reading is not None and (reading.level, reading.free_bytes) == ("stop", 999)


def _recording(root: Path, name: str, *, size: int, age_days: float, finished: bool = True) -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "telemetry.csv").write_bytes(b"x" * size)
    meta = folder / "meta.json"
    meta.write_text(json.dumps({"id": name, "finished": "2026-01-01T00:00:00+00:00" if finished else None}))
    stamp = time.time() - age_days * 86400
    os.utime(meta, (stamp, stamp))
    return folder


def test_retention_keeps_n_days_or_n_gb_of_finished_runs(tmp_path: Path) -> None:
    root = tmp_path / "recordings"
    _recording(root, "20260101T000000Z-a", size=1000, age_days=40)
    _recording(root, "20260102T000000Z-b", size=1000, age_days=20)
    _recording(root, "20260103T000000Z-c", size=1000, age_days=40, finished=False)  # unfinished: kept
    _recording(root, "20260104T000000Z-d", size=1000, age_days=1)
    assert apply_retention(root) == []
    assert apply_retention(root, keep_days=30) == ["20260101T000000Z-a"]
    # 3 left, 3000 bytes and a bit of meta; keep 2500 bytes: the oldest finished goes (the unfinished stays)
    assert apply_retention(root, keep_gb=2500e-9) == ["20260102T000000Z-b"]
    assert sorted(p.name for p in root.iterdir()) == ["20260103T000000Z-c", "20260104T000000Z-d"]
    assert apply_retention(root, keep_gb=1e-9, exclude=frozenset({"20260104T000000Z-d"})) == []


def test_a_plant_and_a_scenario_of_the_data_folder_are_found_by_name(tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    from acrov_core.experiments.data_folders import SHIPPED_SCENARIOS
    from acrov_core.experiments.plant_files import load_plant, plant_names
    from acrov_core.experiments.scenarios import load_scenario, scenario_names

    monkeypatch.setenv("ACROV_DATA_DIR", str(tmp_path))
    (tmp_path / "plants").mkdir()
    (tmp_path / "plants" / "my-rov.toml").write_text((SHIPPED_SCENARIOS / "plants" / "pool.toml").read_text())
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "my-dive.toml").write_text('description = "mine"\nplant = "my-rov"\nduration_s = 5\n')
    assert "my-rov" in plant_names() and "my-dive" in scenario_names() and "nominal" in scenario_names()
    load_plant("my-rov")
    scenario = load_scenario("my-dive")
    assert scenario.description == "mine" and scenario.plant == "my-rov"


def test_without_numba_auto_runs_the_python_engine_and_compiled_says_what_to_install(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import acrov_core.closed_loop
    from acrov_core.closed_loop.simulation import Plant, SimConfig

    # Forgotten both as a module and as its package's attribute (where an earlier import bound it).
    monkeypatch.delitem(sys.modules, "acrov_core.closed_loop.compiled_plant", raising=False)
    monkeypatch.delattr(acrov_core.closed_loop, "compiled_plant", raising=False)
    monkeypatch.setitem(sys.modules, "numba", None)  # as if acrov[compiled] were not installed
    assert Plant(SimConfig(), engine="auto").engine == "python"
    with pytest.raises(ValueError, match=r"pip install 'acrov\[compiled\]'"):
        Plant(SimConfig(), engine="compiled")


def test_retention_passes_run_one_at_a_time_and_spare_the_run_being_recorded(tmp_path: Path) -> None:
    root = tmp_path / "recordings"
    _recording(root, "20260101T000000Z-a", size=1000, age_days=40)
    _recording(root, "20260102T000000Z-b", size=1000, age_days=40)  # finished and old, but the one recording
    _recording(root, "20260103T000000Z-c", size=1000, age_days=1)
    clock = [time.time()]
    passes = RetentionPasses(root, keep_days=30, keep_gb=None, now=lambda: clock[0])

    async def two_resets() -> tuple[list[str], list[str]]:
        first, second = passes.schedule("20260102T000000Z-b"), passes.schedule("20260102T000000Z-b")
        assert first is not None and second is not None
        await passes.idle()
        return first.result(), second.result()

    assert asyncio.run(two_resets()) == (["20260101T000000Z-a"], [])  # the second found nothing left to delete
    assert passes.passes == 2 and passes.deleted == ["20260101T000000Z-a"]
    clock[0] += 60 * 86400  # two months on: c is old now too; b is still the run being recorded
    assert asyncio.run(passes.run("20260102T000000Z-b")) == ["20260103T000000Z-c"]
    assert sorted(p.name for p in root.iterdir()) == ["20260102T000000Z-b"]
    assert RetentionPasses(root, keep_days=None, keep_gb=None).schedule("x") is None  # no limits: no pass


def test_retention_applies_at_each_reset_not_only_at_start(make_server: Callable[..., LiveServer],
                                                           tmp_path: Path) -> None:
    server = make_server(retention_days=30)
    runtime = server.runtime
    recorder = runtime.supervisor.recorder  # made before the server started: read, not raced
    assert recorder is not None
    first_run = recorder.run_id
    root = tmp_path / "recordings"
    # Runs that grew old while this server ran (their mtimes set 40 days back).
    _recording(root, "20250101T000000Z-old", size=1000, age_days=40)
    _recording(root, "20250102T000000Z-old", size=1000, age_days=40)
    _recording(root, "20250103T000000Z-open", size=1000, age_days=40, finished=False)  # unfinished: kept
    with AcrovClient(server.url, token=TOKEN) as c:
        second_run = c.reset_sim(seed=1).run_id
    assert second_run is not None and second_run != first_run
    loop = runtime._web_loop
    assert loop is not None
    asyncio.run_coroutine_threadsafe(runtime.retention.idle(), loop).result(timeout=30)
    assert runtime.retention.passes == 1
    assert runtime.retention.deleted == ["20250101T000000Z-old", "20250102T000000Z-old"]
    assert sorted(p.name for p in root.iterdir() if p.is_dir()) == sorted(
        ["20250103T000000Z-open", first_run, second_run])


def test_acrov_report_finds_a_run_id_in_the_data_folder_and_writes_into_its_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import acrov_core.reporting.dive_report as dive_report
    from acrov_server.cli import main

    run = _recording(tmp_path / "data" / "recordings", "20260101T000000Z-abcd", size=10, age_days=0)
    monkeypatch.setenv("ACROV_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.chdir(tmp_path)  # a working folder without that run: the data folder's is found
    asked: list[tuple[Path, Path | None]] = []

    def fake(folder: Path, out: Path | None = None, *, pdf: bool = True) -> dict[str, Any]:
        asked.append((folder, out))
        return {"html": "report/report.html", "pdf": None, "images": 0, "marks": 0}

    monkeypatch.setattr(dive_report, "write_report", fake)
    assert main(["report", "20260101T000000Z-abcd"]) == 0
    assert asked == [(run, None)]  # None: write_report's default, RECORDING/report/
    assert str(run / "report" / "report.html") in capsys.readouterr().out
    assert main(["report", "20260101T000000Z-abcd", "--out", str(tmp_path / "elsewhere")]) == 0
    assert asked[-1] == (run, tmp_path / "elsewhere")
    (tmp_path / "local").mkdir()
    assert main(["report", "local"]) == 0 and asked[-1][0] == Path("local")  # a folder here is taken as given
