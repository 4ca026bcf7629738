"""Marks: a finding, saved with the current camera frame, the telemetry of that instant, the plan's row, a note.

A mark is made by ``POST /api/marks``, the console's Mark button and key, a gamepad button and
MAVLink's ``MAV_CMD_IMAGE_START_CAPTURE``; all go through :meth:`MarkBook.create`. It is
stored in the recording being written:

- ``marks/<id>.jpg``: the frame (absent without a camera: the mark says ``snapshot: null`` and
  ``without_camera`` the reason);
- ``events.jsonl`` and ``run.mcap``'s ``/marks``: a ``mark`` event, and a ``mark_edit`` event for
  each later change of its note or severity (``PATCH /api/marks/{id}``);
- ``marks.json``: every mark of the run as it is now (rewritten atomically).

The telemetry is the loop's latest period when the mark is made (vehicle time ``t_s``, the
measured depth, pitch, roll and heading, the reference, the mode, the active alerts); the frame
is the camera's latest (``frame_t_s``, its capture time on the same clock).
"""

from __future__ import annotations

import asyncio
import json
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any, Awaitable, Callable, Literal

from acrov_core.jsonable import jsonable
from acrov_core.recording.marks_file import MARKS_FILE

if TYPE_CHECKING:
    from acrov_server.control.supervisor import Supervisor
    from acrov_server.control.telemetry_frame import TelemetryFrame

    from .camera_recorder import CameraRecorder

__all__ = ["MarkBook", "Severity", "SEVERITIES", "MARKS_DIR", "MarkNotFound"]

Severity = Literal["info", "minor", "major", "critical"]
SEVERITIES: tuple[str, ...] = ("info", "minor", "major", "critical")
MARKS_DIR = "marks"


class MarkNotFound(LookupError):
    """No mark with that id (on this server)."""


def _telemetry(frame: "TelemetryFrame") -> dict[str, Any]:
    s, r = frame.state, frame.reference
    return {"t_s": frame.t, "wall": frame.wall, "depth_m": s.depth_m, "pitch_rad": s.pitch_rad,
            "roll_rad": s.roll_rad, "yaw_rad": s.yaw_rad, "x_m": s.x_m, "y_m": s.y_m,
            "ref_depth_m": r.depth_m, "ref_pitch_rad": r.pitch_rad, "mode": frame.mode.active.value,
            "armed": frame.armed, "controller": frame.controller,
            "alerts": [a.code for a in frame.alerts]}


class MarkBook:
    """Makes, edits and lists the marks of this server's runs.

    Parameters
    ----------
    latest : callable
        The loop's latest telemetry frame (None before the first period).
    command : callable
        Runs a function on the loop's thread at its next period (``Runtime.command``).
    camera : CameraRecorder or None
        The camera (None: marks are telemetry and note only).
    plan_row : callable
        The plan's row of a frame's trajectory progress (id, name, elapsed, the point index), or None.
    """

    def __init__(self, *, latest: Callable[[], "TelemetryFrame | None"],
                 command: Callable[[Callable[["Supervisor"], Any]], Awaitable[Any]],
                 camera: "CameraRecorder | None", camera_configured: bool,
                 plan_row: Callable[[dict[str, Any]], dict[str, Any] | None]) -> None:
        self._latest = latest
        self._command = command
        self.camera = camera
        self.camera_configured = camera_configured
        self._plan_row = plan_row
        self._marks: dict[str, dict[str, Any]] = {}
        self._folders: dict[str, Path | None] = {}
        self._count = 0
        self._lock = threading.Lock()

    def list(self, run_id: str | None = None) -> list[dict[str, Any]]:
        """The marks made on this server (of one run if given), in time order."""
        marks = [m for m in self._marks.values() if run_id is None or m.get("run_id") == run_id]
        return sorted((dict(m) for m in marks), key=lambda m: float(m["t_s"]))

    async def create(self, *, note: str, severity: str, source: str) -> dict[str, Any]:
        """Mark now; the mark as stored (``recorded`` False when no recording is being written)."""
        frame = self._latest()
        if frame is None:
            raise MarkNotFound("the control loop has not run a period yet: nothing to mark")
        snapshot = await asyncio.to_thread(self.camera.snapshot) if self.camera is not None else None
        with self._lock:
            self._count += 1
            mark_id = f"m{self._count:04d}"
        mark: dict[str, Any] = {"id": mark_id, "t_s": frame.t, "note": note, "severity": severity, "source": source,
                                "telemetry": _telemetry(frame),
                                "plan": None if frame.trajectory is None else
                                self._plan_row(frame.trajectory.model_dump(mode="json")),
                                "snapshot": None, "frame_t_s": None, "without_camera": None}
        if snapshot is not None:
            mark["snapshot"] = f"{MARKS_DIR}/{mark_id}.jpg"
            mark["frame_t_s"] = snapshot[0]
        else:
            mark["without_camera"] = ("no camera configured (acrov serve --camera-url URL)"
                                      if not self.camera_configured else
                                      f"the camera is {self.camera.state if self.camera else 'off'}: "
                                      "telemetry and note only")
        record = jsonable(mark)

        def store(s: "Supervisor") -> tuple[str, Path] | None:
            recorder = s.recorder
            if recorder is None or recorder.closed:
                return None
            recorder.event("mark", frame.t, **{k: v for k, v in record.items() if k != "t_s"})
            return recorder.run_id, recorder.path

        where = await self._command(store)
        mark["run_id"], mark["recorded"] = (where[0], True) if where else (None, False)
        folder = where[1] if where else None
        self._marks[mark_id] = mark
        self._folders[mark_id] = folder
        if folder is not None:
            await asyncio.to_thread(self._write, folder, mark_id, None if snapshot is None else snapshot[1])
        return dict(mark)

    async def edit(self, mark_id: str, *, note: str | None, severity: str | None) -> dict[str, Any]:
        """Change a mark's note or severity (recorded as a ``mark_edit`` event)."""
        mark = self._marks.get(mark_id)
        if mark is None:
            raise MarkNotFound(f"no mark {mark_id!r} on this server: GET /api/marks lists them")
        changes = {k: v for k, v in (("note", note), ("severity", severity)) if v is not None}
        mark.update(changes)
        run_id = mark.get("run_id")

        def store(s: "Supervisor") -> None:
            recorder = s.recorder
            if recorder is not None and not recorder.closed and recorder.run_id == run_id:
                recorder.event("mark_edit", s.t_s, id=mark_id, **changes)

        await self._command(store)
        folder = self._folders.get(mark_id)
        if folder is not None:
            await asyncio.to_thread(self._write, folder, None, None)
        return dict(mark)

    def _write(self, folder: Path, mark_id: str | None, jpeg: bytes | None) -> None:
        if jpeg is not None and mark_id is not None:
            (folder / MARKS_DIR).mkdir(exist_ok=True)
            (folder / MARKS_DIR / f"{mark_id}.jpg").write_bytes(jpeg)
        marks = [m for k, m in self._marks.items() if self._folders.get(k) == folder]
        tmp = folder / (MARKS_FILE + ".tmp")
        tmp.write_text(json.dumps(jsonable(sorted(marks, key=lambda m: float(m["t_s"]))), indent=1,
                                  allow_nan=False))
        tmp.replace(folder / MARKS_FILE)
