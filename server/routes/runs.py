"""Recorded runs: metadata, Table 8.3 metrics (optionally over a window) and the telemetry CSV."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import FileResponse

from acrov_core.errors import UserError

from ..deps import ReaderDep, RuntimeDep
from ..errors import NotFound
from ..recording import RUN_ID, list_runs, read_meta, recording_metrics
from ..runtime import Runtime
from ..schemas import RunDetail, RunSummary

router = APIRouter(prefix="/runs", tags=["runs"])
WindowS = Annotated[float | None, Query(ge=0, le=1e7, allow_inf_nan=False,
                                        description="Vehicle time [s]; the window is re-based to start at 0")]


def _active_id(runtime: Runtime) -> str | None:
    rec = runtime.vehicle.recorder
    return rec.run_id if rec is not None and not rec.closed else None


def _run_dir(runtime: Runtime, run_id: str) -> tuple[Path, int | None]:
    """The run's folder and, for the run being recorded, how many CSV bytes are whole rows."""
    path = runtime.settings.recordings_path / run_id
    if not RUN_ID.match(run_id) or not (path / "telemetry.csv").exists():
        raise NotFound(f"no run {run_id!r}: GET /api/runs lists them")
    recorder = runtime.vehicle.recorder
    if recorder is not None and run_id == _active_id(runtime):
        recorder.flush()
        return path, recorder.flushed_bytes
    return path, None


@router.get("", response_model=list[RunSummary])
async def runs(runtime: RuntimeDep, _: ReaderDep) -> list[dict[str, Any]]:
    active = _active_id(runtime)
    return [{**m, "active": m.get("id") == active} for m in list_runs(runtime.settings.recordings_path)]


@router.get("/{run_id}", response_model=RunDetail, responses={404: {"description": "Unknown run"}})
async def run(run_id: str, runtime: RuntimeDep, _: ReaderDep, since_s: WindowS = None,
              until_s: WindowS = None) -> dict[str, Any]:
    """Metadata and the Table 8.3 metrics of a run (so far, if it is the current one)."""
    path, size = _run_dir(runtime, run_id)
    meta: dict[str, Any] = {**read_meta(path), "active": run_id == _active_id(runtime)}
    try:  # in a thread: a long run's metrics must not hold up the control loop
        meta["metrics"] = await asyncio.to_thread(recording_metrics, path, since_s=since_s, until_s=until_s,
                                                  max_bytes=size)
    except (UserError, ValueError) as exc:
        meta["metrics_error"] = str(exc)
    return meta


@router.get("/{run_id}/telemetry.csv", response_class=FileResponse, responses={404: {"description": "Unknown run"}})
async def telemetry_csv(run_id: str, runtime: RuntimeDep, _: ReaderDep) -> FileResponse:
    path, _size = _run_dir(runtime, run_id)
    return FileResponse(path / "telemetry.csv", media_type="text/csv", filename=f"{run_id}.csv")
