"""A recording's marks, read back: ``marks.json``, else folded from the ``mark`` and ``mark_edit`` events.

The server writes both (acrov_server.media.marks); the REST reads of a finished run and the dive
report (acrov_core.reporting) read them here, the one reader.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable

__all__ = ["MARKS_FILE", "read_marks", "fold_mark_events"]

#: The marks of a recording folder, as the server last saved them.
MARKS_FILE = "marks.json"


def _by_time(marks: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted(marks, key=lambda m: float(m.get("t_s") or 0))


def fold_mark_events(events: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The marks that ``mark`` events made, with their ``mark_edit`` events applied, in time order."""
    marks: dict[str, dict[str, Any]] = {}
    for event in events:
        kind, key = event.get("kind"), str(event.get("id"))
        if kind == "mark":
            marks[key] = {k: v for k, v in event.items() if k not in ("kind", "wall")}
        elif kind == "mark_edit" and key in marks:
            marks[key].update({k: event[k] for k in ("note", "severity") if k in event})
    return _by_time(marks.values())


def _events(path: Path) -> Iterable[dict[str, Any]]:
    for line in path.read_text(errors="replace").splitlines():
        try:
            event = json.loads(line)
        except ValueError:
            continue  # a line cut by a crash
        if isinstance(event, dict):
            yield event


def read_marks(folder: Path, events: Iterable[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """The marks of a recording ``folder`` in time order: its ``marks.json``, else folded from ``events``
    (default: its ``events.jsonl``; none when it has neither)."""
    path = folder / MARKS_FILE
    if path.is_file():
        try:
            data = json.loads(path.read_text())
            if isinstance(data, list):
                return _by_time(m for m in data if isinstance(m, dict))
        except (OSError, ValueError):
            pass  # a file cut by a crash: the events still hold every mark
    if events is None:
        log = folder / "events.jsonl"
        events = _events(log) if log.is_file() else ()
    return fold_mark_events(events)
