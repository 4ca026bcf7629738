"""Uploaded trajectories in the data folder (issue 34): one file per plan, written atomically, reloaded at start
(a file that no longer passes is skipped with an alert, never a crash), deleted with the plan, under the budgets."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest

from acrov_client import AcrovClient, ApiError
from acrov_server.control.store import StoredPlan
from acrov_server.jobs.plan_files import (PlanSave, commit_plan_file, load_plan_files, parse_and_save, read_plan_file,
                                          write_plan_file)
from acrov_server.jobs.work import Limits
from acrov_server.testing import LiveServer
from acrov_server.web.runtime import Runtime

from ..waiting import until
from .conftest import TOKEN, settings_for


def _plan(name: str, *, bottom_m: float = 0.4, duration_s: float = 20.0) -> dict[str, Any]:
    return {"name": name, "points": [{"t_s": 0.0, "depth_m": 0.0, "pitch_rad": 0.0},
                                     {"t_s": duration_s, "depth_m": bottom_m, "pitch_rad": 0.0}]}


@pytest.fixture
def limits(tmp_path: Path) -> Limits:
    return Runtime(settings_for(tmp_path / "limits", record=False)).limits


def _saved(folder: Path, plan_id: str, limits: Limits, *, name: str = "dive", created: float = 1.0e9) -> Path:
    result = parse_and_save(json.dumps(_plan(name)).encode(), "application/json", name, limits,
                            PlanSave(folder, plan_id, created))
    assert not hasattr(result, "problems") and getattr(result, "save_error") is None
    assert commit_plan_file(folder, plan_id) is None  # the web side, once the plan is in the store
    return folder / f"{plan_id}.json"


def test_a_saved_plan_is_what_get_answers_and_reads_back_the_same(tmp_path: Path, limits: Limits) -> None:
    folder = tmp_path / "trajectories"
    path = _saved(folder, "a1b2c3d4", limits, created=1.7e9)
    assert sorted(p.name for p in folder.iterdir()) == ["a1b2c3d4.json"]  # no temporary file left
    document = json.loads(path.read_text())
    assert document["id"] == "a1b2c3d4" and document["created"] == 1.7e9 and document["points"] == 2
    assert document["trajectory"]["points"][1] == {"t_s": 20.0, "depth_m": 0.4, "pitch_rad": 0.0}
    plan = read_plan_file(path, limits)
    assert (plan.id, plan.name, plan.created, plan.points) == ("a1b2c3d4", "dive", 1.7e9, 2)
    np.testing.assert_array_equal(plan.depth_m, [0.0, 0.4])


def test_a_write_that_fails_leaves_the_previous_file_and_no_temporary(tmp_path: Path, limits: Limits,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "trajectories"
    path = _saved(folder, "a1b2c3d4", limits, name="first")
    before = path.read_bytes()
    plan = read_plan_file(path, limits)
    changed = StoredPlan(plan.id, "second", plan.interpolation, plan.t_s, plan.depth_m, plan.pitch_rad, [])

    def refuse(src: object, dst: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError):
        write_plan_file(folder, changed)
    assert path.read_bytes() == before and sorted(p.name for p in folder.iterdir()) == ["a1b2c3d4.json"]
    # A worker's save that fails is told, not raised: the plan flies all the same.
    result = parse_and_save(json.dumps(_plan("third")).encode(), "application/json", "third", limits,
                            PlanSave(folder, "0000aaaa", 1.0))
    assert "No space left on device" in str(getattr(result, "save_error"))


def test_loading_skips_what_no_longer_passes_and_keeps_the_rest_oldest_first(tmp_path: Path, limits: Limits) -> None:
    folder = tmp_path / "trajectories"
    _saved(folder, "bbbb0002", limits, name="newer", created=2.0e9)
    _saved(folder, "aaaa0001", limits, name="older", created=1.0e9)
    (folder / "cccc0003.json").write_text("{not json")
    (folder / "dddd0004.json").write_text(json.dumps({"trajectory": _plan("deep", bottom_m=500.0)}))
    (folder / "eeee0005.json").write_text(json.dumps({"id": "other", "trajectory": _plan("x")}))
    (folder / "scenario.json").write_text(json.dumps({"trajectory": _plan("x")}))
    (folder / "ffff0006.json").write_text(json.dumps({"trajectory": {"name": "x", "points": []}}))
    (folder / "by-hand.json").write_text(json.dumps({"trajectory": _plan("mine")}))  # no id, no created: its mtime
    os.utime(folder / "by-hand.json", (1.5e9, 1.5e9))
    (folder / ".gggg0007.json.tmp").write_text("half a plan")  # a write that never finished: not a plan file
    loaded = load_plan_files(folder, limits)
    assert [p.id for p in loaded.plans] == ["aaaa0001", "by-hand", "bbbb0002"]
    assert [p.created for p in loaded.plans] == [1.0e9, 1.5e9, 2.0e9]
    reasons = dict(line.split(": ", 1) for line in loaded.skipped)
    assert sorted(reasons) == ["cccc0003.json", "dddd0004.json", "eeee0005.json", "ffff0006.json", "scenario.json"]
    assert "not valid JSON" in reasons["cccc0003.json"] and "no longer feasible" in reasons["dddd0004.json"]
    assert "not the file's name" in reasons["eeee0005.json"] and "points" in reasons["ffff0006.json"]
    assert load_plan_files(tmp_path / "absent", limits).plans == []


def test_past_the_budget_at_start_the_newest_are_loaded_and_the_files_stay(tmp_path: Path, limits: Limits) -> None:
    folder = tmp_path / "data" / "trajectories"
    for n in range(4):
        _saved(folder, f"0000000{n}", limits, created=1.0e9 + n)
    # Room for the scenario's plan and two more.
    runtime = Runtime(settings_for(tmp_path / "data", record=False, max_trajectories=3))
    assert [p.id for p in runtime.store.all()] == ["scenario", "00000002", "00000003"]
    assert runtime.plan_files_unloaded == ["00000000", "00000001"] and runtime.plan_files_skipped == []
    alert = runtime.supervisor.alerts.get("trajectory_files")
    assert alert is not None and alert.severity.value == "info" and "2 not loaded" in alert.message
    assert len(list(folder.glob("*.json"))) == 4


def test_a_damaged_file_is_skipped_at_start_with_an_alert_not_a_crash(tmp_path: Path, limits: Limits) -> None:
    folder = tmp_path / "data" / "trajectories"
    _saved(folder, "aaaa0001", limits)
    (folder / "bad00001.json").write_bytes(b"\xff\xfe garbage")
    runtime = Runtime(settings_for(tmp_path / "data", record=False))
    assert [p.id for p in runtime.store.all()] == ["scenario", "aaaa0001"]
    assert [line.split(":")[0] for line in runtime.plan_files_skipped] == ["bad00001.json"]
    alert = runtime.supervisor.alerts.get("trajectory_files")
    assert alert is not None and alert.severity.value == "warning"
    assert "1 stored trajectories skipped (bad00001.json" in alert.message and str(folder) in alert.message


def test_an_upload_that_never_reached_the_store_is_no_plan_at_the_next_start(tmp_path: Path, limits: Limits) -> None:
    """The worker saved it, but its client went away (or the store refused it): nobody was told its id."""
    folder = tmp_path / "data" / "trajectories"
    _saved(folder, "aaaa0001", limits)
    result = parse_and_save(json.dumps(_plan("abandoned")).encode(), "application/json", "abandoned", limits,
                            PlanSave(folder, "gone0001", 1.0e9))
    assert getattr(result, "save_error") is None
    assert sorted(p.name for p in folder.iterdir()) == [".gone0001.json.pending", "aaaa0001.json"]
    runtime = Runtime(settings_for(tmp_path / "data", record=False))
    assert [p.id for p in runtime.store.all()] == ["scenario", "aaaa0001"]
    assert sorted(p.name for p in folder.iterdir()) == ["aaaa0001.json"]  # the leftover deleted
    assert runtime.supervisor.alerts.get("trajectory_files") is None


def test_the_files_alert_clears_once_the_pilot_has_deleted_or_fixed_them(
        make_server: Callable[..., LiveServer], tmp_path: Path, limits: Limits,
        monkeypatch: pytest.MonkeyPatch) -> None:
    import acrov_server.web.runtime as runtime_module

    monkeypatch.setattr(runtime_module, "PLAN_FILES_RECHECK_S", 0.2)
    folder = tmp_path / "trajectories"
    folder.mkdir()
    (folder / "bad00001.json").write_bytes(b"\xff\xfe garbage")
    (folder / "bad00002.json").write_text("{}")
    server = make_server(record=False)
    with AcrovClient(server.url, token=TOKEN) as c:
        alert = next(a for a in c.active_alerts() if a.code == "trajectory_files")
        assert "2 stored trajectories skipped" in alert.message
        (folder / "bad00001.json").unlink()  # as the alert says: delete it...
        until(lambda: "1 stored trajectories skipped (bad00002.json" in next(
            a.message for a in c.active_alerts() if a.code == "trajectory_files"), "the alert names the one left", guard_s=30.0)
        _saved(tmp_path / "fixed", "bad00002", limits, name="fixed")  # ...or fix it (here: a good plan in its place)
        os.replace(tmp_path / "fixed" / "bad00002.json", folder / "bad00002.json")
        until(lambda: not any(a.code == "trajectory_files" for a in c.active_alerts()), "the alert cleared", guard_s=30.0)
        assert c.trajectory("bad00002").name == "fixed"  # loaded into the store


def _files(root: Path) -> list[str]:
    folder = root / "trajectories"
    return sorted(p.stem for p in folder.glob("*.json")) if folder.is_dir() else []


def test_uploads_outlive_the_server_and_a_delete_removes_the_file(
        make_server: Callable[..., LiveServer], tmp_path: Path) -> None:
    server = make_server(record=False)
    with AcrovClient(server.url, token=TOKEN) as c:
        up = c.upload_trajectory(_plan("kept"))
        csv = c.upload_trajectory_csv("t_s,depth_m,pitch_rad\n0,0,0\n20,0.3,0\n", name="from-csv")
        scan = c.dam_scan(top_m=0.2, bottom_m=0.6)
        gone = c.upload_trajectory(_plan("deleted"))
        assert _files(tmp_path) == sorted([up.id, csv.id, scan.id, gone.id])
        assert c.delete_trajectory(gone.id).ok
        assert _files(tmp_path) == sorted([up.id, csv.id, scan.id])
        with pytest.raises(ApiError) as missing:
            c.delete_trajectory(gone.id)
        assert missing.value.status == 404
        with pytest.raises(ApiError) as scenario:
            c.delete_trajectory("scenario")
        assert scenario.value.status == 409
        before = {t.id: t for t in c.trajectories()}
    server.stop()
    again = make_server(record=False)
    with AcrovClient(again.url, token=TOKEN) as c:
        after = {t.id: t for t in c.trajectories()}
        assert sorted(after) == sorted(["scenario", up.id, csv.id, scan.id])
        for plan_id in (up.id, csv.id, scan.id):
            assert after[plan_id].model_dump() == before[plan_id].model_dump()  # name, points, created, warnings
        assert c.trajectory(csv.id).trajectory.points[-1].depth_m == 0.3
        assert not any(a.code == "trajectory_files" for a in c.active_alerts())


def test_a_plan_flying_cannot_be_deleted(make_server: Callable[..., LiveServer], tmp_path: Path) -> None:
    server = make_server(record=False)
    with AcrovClient(server.url, token=TOKEN) as c:
        up = c.upload_trajectory(_plan("flying", duration_s=600.0))
        c.reset_sim(seed=1, trajectory_id=up.id)
        with pytest.raises(ApiError) as flying:
            c.delete_trajectory(up.id)
        assert (flying.value.status, flying.value.code) == (409, "trajectory_running")
        assert _files(tmp_path) == [up.id]
        c.stop_trajectory()
        assert c.delete_trajectory(up.id).ok and _files(tmp_path) == []


def test_a_plan_evicted_for_room_loses_its_file(make_server: Callable[..., LiveServer], tmp_path: Path) -> None:
    server = make_server(record=False, max_trajectories=3)  # the scenario's and two
    with AcrovClient(server.url, token=TOKEN) as c:
        first, second = c.upload_trajectory(_plan("1")), c.upload_trajectory(_plan("2"))
        third = c.upload_trajectory(_plan("3"))
        assert third.evicted == [first.id]
        assert _files(tmp_path) == sorted([second.id, third.id])
