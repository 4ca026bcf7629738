"""Whether the previous server on these runs stopped cleanly: a marker per running server, removed at a clean stop.

A server killed outright (``kill -9``, a crash, a power cut) forgets everything it held in
memory, the E-STOP latch included: the simulated vehicle came back armed. So each server
writes ``<runs>/.running/<pid>.json`` when it starts and removes it when it stops cleanly; a
marker whose process is gone is an unclean stop, and the next server starts disarmed (on every
backend) and says why in an alert. Markers of servers still running (tests, two consoles on one
folder) are left alone.
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["RunMarker", "UncleanStop"]

log = logging.getLogger("acrov.server")


@dataclass(frozen=True, slots=True)
class UncleanStop:
    """A previous server that did not stop cleanly."""

    pid: int
    instance_id: str
    started_unix: float

    def message(self) -> str:
        when = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(self.started_unix))
        return (f"the previous server (pid {self.pid}, started {when}) did not stop cleanly (killed or crashed): "
                "its state, an E-STOP latch included, is lost, so this one starts disarmed; check the vehicle, "
                "then arm")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class RunMarker:
    """This server's marker in ``folder`` (``<runs>/.running``)."""

    def __init__(self, folder: Path, *, pid: int | None = None) -> None:
        self.folder = folder
        self.pid = os.getpid() if pid is None else pid
        self.path = folder / f"{self.pid}.json"

    def unclean_stops(self) -> list[UncleanStop]:
        """Markers left by servers that are gone (removed: they are reported once)."""
        found: list[UncleanStop] = []
        if not self.folder.is_dir():
            return found
        for path in sorted(self.folder.glob("*.json")):
            try:
                pid = int(path.stem)
            except ValueError:
                continue
            if pid == self.pid or _alive(pid):
                continue
            try:
                data: Any = json.loads(path.read_text())
                found.append(UncleanStop(pid, str(data.get("instance_id", "?")), float(data.get("started_unix", 0.0))))
            except (OSError, ValueError, AttributeError):
                found.append(UncleanStop(pid, "?", 0.0))
            path.unlink(missing_ok=True)
        return found

    def write(self, instance_id: str) -> None:
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            self.path.write_text(json.dumps({"pid": self.pid, "instance_id": instance_id,
                                             "started_unix": time.time()}))
        except OSError as exc:  # a read-only runs folder: the server still runs, without the guard
            log.warning("cannot write %s (%s): an unclean stop of this server will not be noticed", self.path, exc)

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)
