"""Trajectories: upload (JSON schema or CSV), dam-scan generator, list, read, delete, start, stop.

Parsing, the feasibility check, saving to the data folder and the encoding of a big plan run in a
worker process (:mod:`acrov_server.jobs.work`, :mod:`acrov_server.jobs.plan_files`): a 100 000-point
upload or read never holds the interpreter lock of the server's process. Plans are stored as
arrays under a memory budget, and each uploaded one as a file in ``DATA_DIR/trajectories/``
(reloaded at the next start); a plan deleted or evicted loses its file too.
"""

from __future__ import annotations

import asyncio
import logging
import time
from typing import Any

from fastapi import APIRouter, Request, status
from fastapi.responses import Response

from ..access import body_limit
from ..access import GuardedRoute
from ..deps import PilotDep, ReaderDep, RuntimeDep
from acrov_server.control.refusals import Conflict, InputError, NotFound, Refusal
from ..runtime import Runtime
from ..schemas import DamScanIn, ErrorOut, ModeOut, Ok, TrajectoryCreated, TrajectoryDetail, TrajectoryStarted, \
    TrajectorySummary, refusals
from acrov_server.control.store import SCENARIO_TRAJECTORY_ID, PlanTooLarge, StoredPlan
from acrov_server.jobs.plan_files import PlanSave, parse_and_save, scan_and_save
from acrov_server.jobs.work import PlanArrays, Refused, encode_plan

log = logging.getLogger("acrov.server")

router = APIRouter(prefix="/trajectories", tags=["trajectories"], route_class=GuardedRoute)

#: An uploaded plan: a body of at most this many bytes (and at most MAX_POINTS points).
UPLOAD_BODY_LIMIT = 16 * 1024 * 1024
_UPLOAD_BODY = {
    "required": True,
    "content": {
        "application/json": {"schema": {"$ref": "#/components/schemas/Trajectory"}},
        "text/csv": {"schema": {"type": "string", "example": "t_s,depth_m,pitch_rad\n0,0,0\n20,0.4,0\n"}},
    },
}
_REFUSED: dict[int | str, dict[str, Any]] = {422: {"model": ErrorOut, "description": "Malformed, infeasible or outside the depth limits"},
            413: {"model": ErrorOut, "description": "Over the body limit, or larger than the store's budget"},
            503: {"model": ErrorOut, "description": "Too many big requests at once: retry after Retry-After"}}


async def _stored(runtime: Runtime, result: PlanArrays | Refused, save: PlanSave) -> TrajectoryCreated:
    """Keep the plan a worker parsed (and saved to ``save``) in the store; the files of plans evicted go."""
    if isinstance(result, Refused):
        raise _refusal(result)
    warnings = list(result.warnings)
    if result.save_error is not None:  # it flies all the same; the pilot is told it will not outlive the server
        log.warning("trajectory %s not saved: %s", save.id, result.save_error)
        warnings.append(f"not saved in the data folder ({result.save_error}): it is lost when the server stops")
    plan = StoredPlan(id=save.id, name=result.name, interpolation=result.interpolation, t_s=result.t_s,
                      depth_m=result.depth_m, pitch_rad=result.pitch_rad, warnings=warnings, created=save.created)
    try:
        evicted = runtime.store.add(plan, keep=runtime.pinned_plans())
    except PlanTooLarge as exc:
        await runtime.forget_plan_files([plan.id])
        raise Refusal(str(exc), code="body_too_large") from None
    if result.save_error is None:  # in the store: its file under its real name (it outlives the server)
        problem = await asyncio.shield(runtime.commit_plan_file(plan.id))  # a client gone: renamed all the same
        if problem is not None:
            log.warning("trajectory %s not saved: %s", save.id, problem)
            plan.warnings.append(f"not saved in the data folder ({problem}): it is lost when the server stops")
    await runtime.forget_plan_files(evicted)
    return TrajectoryCreated(id=plan.id, warnings=plan.warnings, name=plan.name, duration_s=plan.duration_s,
                             points=plan.points, evicted=evicted)


def _new_save(runtime: Runtime) -> PlanSave:
    """A new plan's id, creation time and file (the worker that parses it writes it)."""
    return runtime.plan_save(_new_id(), time.time())


def _refusal(refused: Refused) -> InputError:
    loc = refused.loc[1:] if refused.loc[:1] == ("body",) else refused.loc
    return InputError(loc or ("body",), "; ".join(refused.problems), problems=refused.problems)


def _new_id() -> str:
    import secrets

    return secrets.token_hex(4)


async def _record_upload(runtime: Runtime, created: TrajectoryCreated) -> None:
    await runtime.command(lambda s: s.record("trajectory_upload", id=created.id, name=created.name,
                                             points=created.points, evicted=created.evicted))


@router.post("", status_code=status.HTTP_201_CREATED, response_model=TrajectoryCreated,
             responses={**refusals(lease=True), **_REFUSED},
             openapi_extra={"requestBody": _UPLOAD_BODY, **body_limit(UPLOAD_BODY_LIMIT)})
async def upload(request: Request, runtime: RuntimeDep, _: PilotDep, name: str = "uploaded") -> TrajectoryCreated:
    """Upload a plan as the core's JSON schema, or as CSV ``t_s,depth_m,pitch_rad`` (``?name=`` names it).

    At most 16 MB and 100 000 points. When the store's budget is full,
    the least recently used plans that are not flying are evicted (``evicted`` lists them).
    """
    body = await request.body()
    content_type = request.headers.get("content-type", "application/json")
    save = _new_save(runtime)
    created = await _stored(runtime, await runtime.offload.run(parse_and_save, body, content_type, name,
                                                               runtime.limits, save), save)
    await _record_upload(runtime, created)
    return created


@router.post("/dam-scan", status_code=status.HTTP_201_CREATED, response_model=TrajectoryCreated,
             responses={**refusals(lease=True, body=True), **_REFUSED})
async def create_dam_scan(params: DamScanIn, runtime: RuntimeDep, _: PilotDep) -> TrajectoryCreated:
    """Generate a vertical scan of a dam wall (levels at constant intervals, a dwell at each)."""
    save = _new_save(runtime)
    created = await _stored(runtime, await runtime.offload.run(scan_and_save, params, runtime.limits, save), save)
    await _record_upload(runtime, created)
    return created


@router.get("", response_model=list[TrajectorySummary])
async def list_trajectories(runtime: RuntimeDep, _: ReaderDep) -> list[dict[str, object]]:
    return [item.summary() for item in runtime.store.all()]


@router.get("/{id}", response_model=TrajectoryDetail, responses={404: {"model": ErrorOut}, 503: {"model": ErrorOut}})
async def get_trajectory(id: str, runtime: RuntimeDep, _: ReaderDep) -> Response:
    """The plan in the core's JSON schema (encoded in a worker process: it may be megabytes)."""
    item = runtime.store.get(id)
    if item is None:
        raise NotFound(f"no trajectory {id!r}: GET /api/trajectories lists them")
    body = await runtime.offload.run(encode_plan, item.summary(), item.interpolation.value, item.t_s, item.depth_m,
                                     item.pitch_rad)
    return Response(content=body, media_type="application/json")


@router.delete("/{id}", response_model=Ok,
               responses=refusals(lease=True, not_found="No such plan",
                                  conflict="The scenario's own plan, or the plan flying (trajectory_running)"))
async def delete_trajectory(id: str, runtime: RuntimeDep, _: PilotDep) -> Ok:
    """Delete a stored plan and its file in the data folder (not the scenario's, nor the one flying)."""
    if id == SCENARIO_TRAJECTORY_ID:
        raise Conflict("the scenario's own plan comes with --scenario and cannot be deleted")
    if id == runtime.snapshot.flying_plan:
        raise Conflict(f"trajectory {id!r} is flying: stop it first (POST /api/trajectories/stop)",
                       code="trajectory_running")
    if runtime.store.remove(id) is None:
        raise NotFound(f"no trajectory {id!r}: GET /api/trajectories lists them")
    await runtime.forget_plan_files([id])
    await runtime.command(lambda s: s.record("trajectory_delete", id=id))
    return Ok(message=f"trajectory {id} deleted")


@router.post("/stop", response_model=ModeOut, responses=refusals(lease=True, conflict="None running"))
async def stop(runtime: RuntimeDep, _: PilotDep) -> ModeOut:
    """Stop the plan and hold where the reference is (both axes auto)."""
    return await runtime.command(lambda s: s.stop_trajectory())


@router.post("/{id}/start", response_model=TrajectoryStarted,
             responses=refusals(lease=True, not_found="No such plan", conflict="E-stop latched, not armed"))
async def start(id: str, runtime: RuntimeDep, _: PilotDep) -> TrajectoryStarted:
    """Fly the plan: a bounded-rate transition to its first point, then the plan; at its end, hold its last point."""
    plan = await runtime.prepare(id)
    if plan is None:
        raise NotFound(f"no trajectory {id!r}: GET /api/trajectories lists them")
    mode = await runtime.command(lambda s: s.start_trajectory(plan))
    return TrajectoryStarted(id=plan.id, phase="transition", mode=mode)

