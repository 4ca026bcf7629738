"""The one reader of a recording's marks (the REST reads of finished runs and the dive report)."""

from __future__ import annotations

import json
from pathlib import Path

from acrov_core.recording.marks_file import MARKS_FILE, read_marks


def _events(folder: Path, *lines: str) -> None:
    (folder / "events.jsonl").write_text("\n".join(lines) + "\n")


def test_the_events_are_folded_in_time_order_with_their_edits(tmp_path: Path) -> None:
    _events(tmp_path,
            json.dumps({"kind": "mark", "id": "m2", "t_s": 9.0, "note": "b", "severity": "info", "wall": 1.0}),
            json.dumps({"kind": "mark", "id": "m1", "t_s": 3.0, "note": "a", "severity": "info"}),
            json.dumps({"kind": "mark_edit", "id": "m1", "note": "crack", "severity": "major"}),
            json.dumps({"kind": "mark_edit", "id": "m9", "note": "no such mark"}),
            '{"kind": "mark", "id": "m3", "t_s"')  # the last line cut by a crash
    marks = read_marks(tmp_path)
    assert [m["id"] for m in marks] == ["m1", "m2"]
    assert (marks[0]["note"], marks[0]["severity"]) == ("crack", "major")
    assert "kind" not in marks[1] and "wall" not in marks[1]


def test_the_saved_file_comes_first_and_a_cut_one_falls_back_to_the_events(tmp_path: Path) -> None:
    _events(tmp_path, json.dumps({"kind": "mark", "id": "m1", "t_s": 1.0, "note": "from events"}))
    (tmp_path / MARKS_FILE).write_text(json.dumps([{"id": "m2", "t_s": 5.0}, {"id": "m1", "t_s": 2.0}, "junk"]))
    assert [m["id"] for m in read_marks(tmp_path)] == ["m1", "m2"]
    (tmp_path / MARKS_FILE).write_text('[{"id": "m2"')
    assert [m["note"] for m in read_marks(tmp_path)] == ["from events"]
    assert read_marks(tmp_path, events=[]) == []  # the caller's events, not the folder's
    assert read_marks(tmp_path / "nothing-here") == []
