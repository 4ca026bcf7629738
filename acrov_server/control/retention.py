"""Retention of the recordings: keep N days, or N GB, of finished runs (``retention_days``, ``retention_gb``).

Applied when the server starts, before its first recorder, and again after each new run starts
(:mod:`acrov_server.web.retention_passes`, in a thread of the web side, never the control loop's):
only finished or interrupted runs that no recorder is writing (none holds their ``telemetry.csv``
lock) and that are not excluded (the run being recorded) are deleted, oldest first (by their
folder name, which starts with the UTC start time).
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from pathlib import Path
from typing import Callable

from .recording import being_written

__all__ = ["apply_retention", "folder_bytes"]

log = logging.getLogger("acrov.server")


def folder_bytes(path: Path) -> int:
    """The bytes of the files under ``path`` (what deleting it frees, near enough)."""
    total = 0
    for f in path.rglob("*"):
        try:
            if f.is_file():
                total += f.stat().st_size
        except OSError:
            continue
    return total


def _finished(path: Path) -> bool:
    try:
        meta = json.loads((path / "meta.json").read_text())
    except (OSError, ValueError):
        return False  # unreadable: not ours to judge
    return isinstance(meta, dict) and (meta.get("finished") is not None or bool(meta.get("interrupted")))


def apply_retention(root: Path, *, keep_days: float | None = None, keep_gb: float | None = None,
                    exclude: frozenset[str] = frozenset(), now: Callable[[], float] = time.time) -> list[str]:
    """Delete the finished recordings under ``root`` past the limits; the ids deleted, oldest first.

    Parameters
    ----------
    root : Path
        The recordings folder.
    keep_days : float, optional
        Delete runs whose ``meta.json`` was last written more than this long ago [days].
    keep_gb : float, optional
        Then delete the oldest runs until the rest take at most this much [GB, 1e9 bytes].
    exclude : frozenset of str
        Run ids never deleted (the one being recorded).
    now : callable
        The wall clock [Unix s].
    """
    if not root.is_dir() or (keep_days is None and keep_gb is None):
        return []
    runs = [p for p in sorted(root.iterdir()) if p.is_dir() and (p / "telemetry.csv").is_file()]
    candidates = [p for p in runs if p.name not in exclude and _finished(p) and not being_written(p)]
    doomed: list[Path] = []
    if keep_days is not None:
        limit = now() - keep_days * 86400.0
        doomed += [p for p in candidates if (p / "meta.json").stat().st_mtime < limit]
    if keep_gb is not None:
        sizes = {p: folder_bytes(p) for p in runs}
        total = sum(size for p, size in sizes.items() if p not in doomed)
        for p in candidates:
            if total <= keep_gb * 1e9:
                break
            if p not in doomed:
                doomed.append(p)
                total -= sizes[p]
    deleted = []
    for p in sorted(doomed):
        try:
            shutil.rmtree(p)
        except OSError as exc:
            log.warning("retention: cannot delete recording %s (%s)", p.name, exc)
            continue
        deleted.append(p.name)
    if deleted:
        log.info("retention: deleted %d recordings (%s ... %s)", len(deleted), deleted[0], deleted[-1])
    return deleted
