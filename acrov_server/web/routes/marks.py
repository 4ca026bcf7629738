"""Marks: a finding with the current frame, the telemetry and a note (acrov_server.media.marks)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query

from acrov_server.control.recording import RUN_ID
from acrov_core.recording.marks_file import read_marks
from acrov_server.media.marks import MarkNotFound

from ..access import GuardedRoute
from ..deps import ReaderDep, RuntimeDep, TokenDep
from acrov_server.control.refusals import Busy, NotFound
from ..media_schemas import MarkIn, MarkOut, MarkPatch
from ..schemas import ErrorOut, refusals

router = APIRouter(prefix="/marks", tags=["marks"], route_class=GuardedRoute)


@router.post("", response_model=MarkOut, status_code=201, responses=refusals(token=True, body=True))
async def create_mark(body: MarkIn, runtime: RuntimeDep, _: TokenDep,
                      source: Annotated[str, Query(pattern="^(rest|console|key|gamepad)$",
                                                   description="Who marked: rest, console, key, gamepad")] = "rest"
                      ) -> dict[str, Any]:
    """Mark now: the camera's current frame (JPEG), the telemetry of this period, the plan's row and the note.

    Needs the token, not the lease: a mark moves nothing. Without a camera (or with it lost) the
    mark is telemetry and note only, and its ``without_camera`` says why.
    """
    try:
        return await runtime.marks.create(note=body.note, severity=body.severity, source=source)
    except MarkNotFound as exc:
        raise Busy(str(exc)) from None


@router.patch("/{mark_id}", response_model=MarkOut, responses={**refusals(token=True, body=True),
                                                               404: {"model": ErrorOut, "description": "No such mark"}})
async def edit_mark(mark_id: str, body: MarkPatch, runtime: RuntimeDep, _: TokenDep) -> dict[str, Any]:
    """Change a mark's note or severity (recorded as a ``mark_edit`` event)."""
    try:
        return await runtime.marks.edit(mark_id, note=body.note, severity=body.severity)
    except MarkNotFound as exc:
        raise NotFound(str(exc)) from None


@router.get("", response_model=list[MarkOut], responses={404: {"model": ErrorOut, "description": "Unknown run"}})
async def marks(runtime: RuntimeDep, _: ReaderDep,
                run_id: Annotated[str | None, Query(max_length=100, description="A recording's marks (default: "
                                                                                "the run being recorded)")] = None
                ) -> list[dict[str, Any]]:
    """The marks of a run, in time order."""
    snap = runtime.snapshot
    wanted = run_id or snap.run_id
    if wanted is None:
        return runtime.marks.list(None)
    live = runtime.marks.list(wanted)
    if live or run_id is None:
        return live
    path = runtime.settings.recordings_path / wanted
    if not RUN_ID.match(wanted) or not (path / "telemetry.csv").exists():
        raise NotFound(f"no run {wanted!r}: GET /api/runs lists them")
    return read_marks(path)
