"""A recording's video for the replay (frames by telemetry time, the file with range requests, subtitles),
its marks' snapshots and its dive report."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import FileResponse, Response

from acrov_server.control.recording import RUN_ID
from acrov_server.media.video_file import SRT_NAME, VTT_NAME
from acrov_server.media.video_read import frame_jpeg, read_index

from ..access import GuardedRoute
from ..deps import ReaderDep, RuntimeDep, TokenDep
from acrov_server.control.refusals import InputError, NotFound
from ..media_schemas import ReportOut, VideoInfoOut
from ..runtime import Runtime
from ..schemas import ErrorOut, refusals

router = APIRouter(prefix="/runs", tags=["runs"], route_class=GuardedRoute)
_NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": ErrorOut, "description": "Unknown run, or no video"}}
_JPEG: dict[int | str, dict[str, Any]] = {200: {"content": {"image/jpeg": {"schema": {"type": "string",
                                                                                    "format": "binary"}}}}}
_THIN = 20_000


def _folder(runtime: Runtime, run_id: str) -> Path:
    path = runtime.settings.recordings_path / run_id
    if not RUN_ID.match(run_id) or not (path / "telemetry.csv").exists():
        raise NotFound(f"no run {run_id!r}: GET /api/runs lists them")
    return path


@router.get("/{run_id}/video", response_model=VideoInfoOut, responses=_NOT_FOUND)
async def video(run_id: str, runtime: RuntimeDep, _: ReaderDep) -> dict[str, Any]:
    """The run's video: its frames' times on the telemetry clock, its files, whether it has subtitles."""
    folder = _folder(runtime, run_id)
    index = await asyncio.to_thread(read_index, folder)
    ts = list(index.t_s)
    step = max(1, len(ts) // _THIN + (1 if len(ts) % _THIN else 0)) if len(ts) > _THIN else 1
    return {"frames": len(index), "t0_s": ts[0] if ts else None, "t1_s": ts[-1] if ts else None,
            "files": index.files, "subtitles": (folder / VTT_NAME).is_file(), "t_s": ts[::step]}


@router.get("/{run_id}/video/frame.jpg", response_class=Response, responses={**_JPEG, **_NOT_FOUND})
async def video_frame(run_id: str, runtime: RuntimeDep, _: ReaderDep,
                      t_s: Annotated[float, Query(ge=-1e7, le=1e7, allow_inf_nan=False,
                                                  description="Vehicle time [s]: the frame shown then")]
                      ) -> Response:
    """The frame shown at vehicle time ``t_s`` (the last captured at or before it), as JPEG.

    Headers: ``X-Frame`` (its number in the run), ``X-Frame-T-S`` (its capture time on the telemetry
    clock), ``X-Source-Frame`` (the camera's own number, a test camera's).
    """
    folder = _folder(runtime, run_id)
    index = await asyncio.to_thread(read_index, folder)
    frame = index.at(t_s)
    if frame is None:
        raise NotFound(f"run {run_id!r} has no video (recorded without --camera-url, or the camera never came)")
    jpeg = await asyncio.to_thread(frame_jpeg, folder, frame)
    if jpeg is None:
        raise NotFound(f"frame {frame.frame} of run {run_id!r} is not in {frame.file} (cut by a kill?)")
    headers = {"X-Frame": str(frame.frame), "X-Frame-T-S": repr(frame.t_s), "Cache-Control": "max-age=3600",
               "Access-Control-Expose-Headers": "X-Frame, X-Frame-T-S, X-Source-Frame"}
    if frame.source_frame is not None:
        headers["X-Source-Frame"] = str(frame.source_frame)
    return Response(jpeg, media_type="image/jpeg", headers=headers)


@router.get("/{run_id}/video/{name}", response_class=FileResponse, responses=_NOT_FOUND)
async def video_file(run_id: str, name: str, runtime: RuntimeDep, _: ReaderDep) -> FileResponse:
    """A video file of the run (``video.mkv``, ``video-2.mkv``, ...) or its subtitles (``video.vtt``,
    ``video.srt``); range requests are answered (206)."""
    folder = _folder(runtime, run_id)
    allowed = {VTT_NAME: "text/vtt", SRT_NAME: "application/x-subrip"}
    is_video = name.startswith("video") and name.endswith(".mkv") and RUN_ID.match(name) is not None
    if not (is_video or name in allowed) or not (folder / name).is_file():
        raise NotFound(f"run {run_id!r} has no {name!r} (GET /api/runs/{run_id}/video lists its files)")
    return FileResponse(folder / name, media_type="video/x-matroska" if is_video else allowed[name])


@router.get("/{run_id}/marks/{mark_id}.jpg", response_class=FileResponse, responses={**_JPEG, **_NOT_FOUND})
async def mark_snapshot(run_id: str, mark_id: str, runtime: RuntimeDep, _: ReaderDep) -> FileResponse:
    """A mark's snapshot."""
    folder = _folder(runtime, run_id)
    path = folder / "marks" / f"{mark_id}.jpg"
    if not RUN_ID.match(mark_id) or not path.is_file():
        raise NotFound(f"run {run_id!r} has no snapshot of mark {mark_id!r} (a mark without camera has none)")
    return FileResponse(path, media_type="image/jpeg")


@router.post("/{run_id}/report", response_model=ReportOut, responses={**refusals(token=True), **_NOT_FOUND})
async def report(run_id: str, runtime: RuntimeDep, _: TokenDep,
                 pdf: Annotated[bool, Query(description="Also the PDF")] = True) -> dict[str, Any]:
    """Write the dive report (``report/report.html``, ``report/report.pdf``) into the recording folder.

    Built in a worker process (matplotlib, seconds), off the control loop's interpreter.
    """
    from acrov_core.reporting.dive_report import report_job

    folder = _folder(runtime, run_id)
    result = await runtime.offload.run(report_job, folder, folder / "report", pdf)
    if "error" in result:
        raise InputError(("path", "run_id"), str(result["error"]))
    return result


@router.get("/{run_id}/report/{name}", response_class=FileResponse, responses=_NOT_FOUND)
async def report_file(run_id: str, name: str, runtime: RuntimeDep, _: ReaderDep) -> FileResponse:
    """The report written by POST .../report (``report.html``, ``report.pdf``)."""
    folder = _folder(runtime, run_id)
    types = {"report.html": "text/html", "report.pdf": "application/pdf"}
    if name not in types or not (folder / "report" / name).is_file():
        raise NotFound(f"run {run_id!r} has no {name!r}: POST /api/runs/{run_id}/report writes it")
    return FileResponse(folder / "report" / name, media_type=types[name])
