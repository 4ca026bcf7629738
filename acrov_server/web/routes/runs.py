"""Recorded runs: metadata, Table 8.3 metrics (optionally over a window), the replay series, the telemetry CSV
and the retune of a run (identify, design, validate, compare: a report, nothing applied)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, AsyncIterator, Literal, get_args

import anyio
from fastapi import APIRouter, Query
from fastapi.responses import FileResponse, Response, StreamingResponse

from ..access import GuardedRoute
from ..deps import ReaderDep, RuntimeDep, TokenDep
from acrov_server.control.refusals import InputError, NotFound
from acrov_server.control.recording import RUN_ID, list_runs, read_meta
from ..runtime import Runtime
from ..schemas import ErrorOut, RetuneJobOut, RunDetail, RunSeriesOut, RunSummary, refusals
from acrov_core.assistant.retune import RETUNED_CONTROLLERS
from acrov_server.control.supervisor import Supervisor
from acrov_server.jobs.work import SERIES_MAX_SAMPLES, Refused, run_metrics, run_series

router = APIRouter(prefix="/runs", tags=["runs"], route_class=GuardedRoute)
WindowS = Annotated[float | None, Query(ge=0, le=1e7, allow_inf_nan=False,
                                        description="Vehicle time [s]; the window is re-based to start at 0")]


def _active_id(runtime: Runtime) -> str | None:
    snap = runtime.snapshot
    return snap.run_id if snap.recording else None


def _flushed(s: Supervisor, run_id: str) -> int | None:
    """On the loop's thread (the recorder is the loop's): flush, and how many CSV bytes are whole rows."""
    recorder = s.recorder
    if recorder is None or recorder.closed or recorder.run_id != run_id:
        return None
    recorder.flush()
    return recorder.flushed_bytes


async def _run_dir(runtime: Runtime, run_id: str) -> tuple[Path, int | None]:
    """The run's folder and, for the run being recorded, how many CSV bytes are whole rows."""
    path = runtime.settings.recordings_path / run_id
    if not RUN_ID.match(run_id) or not (path / "telemetry.csv").exists():
        raise NotFound(f"no run {run_id!r}: GET /api/runs lists them")
    if run_id != _active_id(runtime):
        return path, None
    return path, await runtime.command(lambda s: _flushed(s, run_id))


@router.get("", response_model=list[RunSummary])
async def runs(runtime: RuntimeDep, _: ReaderDep) -> list[dict[str, Any]]:
    active = _active_id(runtime)
    return [{**m, "active": m.get("id") == active} for m in list_runs(runtime.settings.recordings_path)]


@router.get("/{run_id}", response_model=RunDetail, responses={404: {"model": ErrorOut, "description": "Unknown run"}})
async def run(run_id: str, runtime: RuntimeDep, _: ReaderDep, since_s: WindowS = None,
              until_s: WindowS = None) -> dict[str, Any]:
    """Metadata and the Table 8.3 metrics of a run (so far, if it is the current one)."""
    path, size = await _run_dir(runtime, run_id)
    meta: dict[str, Any] = {**read_meta(path), "active": run_id == _active_id(runtime)}
    # In a worker process: parsing a long run's CSV must not hold the loop's interpreter lock.
    result = await runtime.offload.run(run_metrics, path, since_s, until_s, size)
    if isinstance(result, Refused):
        meta["metrics_error"] = "; ".join(result.problems)
    else:
        meta["metrics"] = result
    return meta


@router.get("/{run_id}/series", response_model=RunSeriesOut,
            responses={404: {"model": ErrorOut, "description": "Unknown run"},
                       422: {"model": ErrorOut, "description": "No rows in the window"}})
async def series(run_id: str, runtime: RuntimeDep, _: ReaderDep, since_s: WindowS = None, until_s: WindowS = None,
                 max_samples: Annotated[int, Query(ge=10, le=SERIES_MAX_SAMPLES,
                                                   description="At most this many rows (evenly thinned)")] = 6000
                 ) -> dict[str, Any]:
    """A run's recorded depth, pitch, roll, yaw, references and vertical thrust, for the console's replay.

    Times are the recording's own (not re-based); read in a worker process, off the control loop.
    """
    if since_s is not None and until_s is not None and until_s <= since_s:
        raise InputError(("query", "until_s"), f"until_s: {until_s:g} s must be after since_s ({since_s:g} s)")
    path, size = await _run_dir(runtime, run_id)
    result = await runtime.offload.run(run_series, path, since_s, until_s, max_samples, size)
    if isinstance(result, Refused):
        raise InputError(("query",), "; ".join(result.problems), problems=result.problems)
    return result


async def _whole_rows(path: Path, size: int) -> AsyncIterator[bytes]:
    """The first ``size`` bytes of a CSV that is still being written (its whole rows so far)."""
    async with await anyio.open_file(path, "rb") as fh:
        left = size
        while left > 0:
            chunk = await fh.read(min(64 * 1024, left))
            if not chunk:
                return
            left -= len(chunk)
            yield chunk


@router.get("/{run_id}/telemetry.csv", response_class=FileResponse,
            responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}},
                             "description": "The run's rows (of the run being recorded: its whole rows so far)"},
                       404: {"model": ErrorOut, "description": "Unknown run"}})
async def telemetry_csv(run_id: str, runtime: RuntimeDep, _: ReaderDep) -> Response:
    path, size = await _run_dir(runtime, run_id)
    if size is None:  # a finished run: the file no longer changes
        return FileResponse(path / "telemetry.csv", media_type="text/csv", filename=f"{run_id}.csv")
    # The run being recorded grows while it is sent: a FileResponse would announce the size it had
    # when it started and then read on into the rows written since, which breaks the answer.
    return StreamingResponse(_whole_rows(path / "telemetry.csv", size), media_type="text/csv",
                             headers={"Content-Length": str(size),
                                      "Content-Disposition": f'attachment; filename="{run_id}.csv"'})


RetunedController = Literal["pid", "l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat"]
assert set(get_args(RetunedController)) == set(RETUNED_CONTROLLERS)  # one list: the core's


def _retuned_controller(path: Path, asked: str | None) -> str:
    """The controller asked for, else the one the recording flew (refused, with the choices, if not designed)."""
    if asked is not None:
        return asked
    flown = read_meta(path).get("controller")
    if flown in RETUNED_CONTROLLERS:
        return str(flown)
    raise InputError(("query", "controller"),
                     f"controller: the run flew {flown!r}, which retune does not design; give ?controller= one of "
                     f"{', '.join(RETUNED_CONTROLLERS)}")


@router.post("/{run_id}/retune", response_model=RetuneJobOut, status_code=202,
             responses={**refusals(token=True, conflict="Two retunes are running already"),
                        404: {"model": ErrorOut, "description": "Unknown run"}})
async def retune(run_id: str, runtime: RuntimeDep, _: TokenDep,
                 controller: Annotated[RetunedController | None, Query(
                     description="The controller to design gains for (default: the one the run flew)")] = None
                 ) -> dict[str, Any]:
    """Start the retune of the run (``acrov retune``): identify the plant from it, design gains for the
    controller on it, validate them and compare them with the run's gains on a simulated replay of its scenario.

    Answers at once (202, ``state`` running); ``GET`` on the same path reads the report when it is done (tens of
    seconds, in a worker process of its own: never on the control loop, never ahead of a gain check). A run that
    has a retune running gets that one. Nothing is applied: the proposed gains are for
    ``PATCH /api/controller/gains`` (the validator on the server's plant, Revert).
    """
    path, size = await _run_dir(runtime, run_id)
    name = _retuned_controller(path, controller)
    return runtime.retunes.start(run_id, name, path, size).as_dict()


@router.get("/{run_id}/retune", response_model=RetuneJobOut,
            responses={404: {"model": ErrorOut, "description": "Unknown run, or no retune of it started"}})
async def retune_report(run_id: str, runtime: RuntimeDep, _: ReaderDep) -> dict[str, Any]:
    """The run's last retune: running, done (``result``: the report) or refused (``problems``: why, one line each)."""
    await _run_dir(runtime, run_id)
    job = runtime.retunes.get(run_id)
    if job is None:
        raise NotFound(f"no retune of run {run_id!r} since the server started: POST /api/runs/{run_id}/retune "
                       "starts one")
    return job.as_dict()
