"""Trajectories: upload (JSON schema or CSV), dam-scan generator, list, start, stop.

Parsing and the feasibility check run in a worker thread, so a 100 000-point upload never
delays the control loop.
"""

from __future__ import annotations

import asyncio
import json
from typing import Any

from fastapi import APIRouter, Request, status
from pydantic import ValidationError

from acrov_core.trajectories import MAX_POINTS, DamScanParams, Trajectory, TrajectoryError, check_feasibility, dam_scan

from ..deps import PilotDep, ReaderDep, VehicleDep
from ..errors import InputError, NotFound
from ..schemas import ModeOut, TrajectoryCreated, TrajectoryDetail, TrajectoryStarted, TrajectorySummary
from ..vehicle import Vehicle

router = APIRouter(prefix="/trajectories", tags=["trajectories"])

_MAX_BODY_BYTES = 16 * 1024 * 1024
_UPLOAD_BODY = {
    "required": True,
    "content": {
        "application/json": {"schema": Trajectory.model_json_schema()},
        "text/csv": {"schema": {"type": "string", "example": "t_s,depth_m,pitch_rad\n0,0,0\n20,0.4,0\n"}},
    },
}


def _parse(body: bytes, content_type: str, name: str) -> Trajectory:
    if len(body) > _MAX_BODY_BYTES:
        raise InputError(("body",), f"body: {len(body)} bytes, at most {_MAX_BODY_BYTES} (and {MAX_POINTS} points)")
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(("body",), "body: not UTF-8 text") from None
    if "csv" in content_type or "text/plain" in content_type:
        lines = text.count("\n")
        if lines > MAX_POINTS + 2:
            raise InputError(("body",), f"points: {lines} lines, at most {MAX_POINTS} points")
        return Trajectory.from_csv(text, name=name, source="body")
    try:
        data: Any = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(("body",), f"body: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") \
            from None
    points = data.get("points") if isinstance(data, dict) else None
    if isinstance(points, list) and len(points) > MAX_POINTS:
        raise InputError(("points",), f"points: {len(points)} points, at most {MAX_POINTS}")
    return Trajectory.validated(data)


def _checked(vehicle: Vehicle, trajectory: Trajectory) -> list[str]:
    cfg = vehicle.backend.config
    verdict = check_feasibility(trajectory, vehicle=cfg.vehicle, thrusters=cfg.thrusters,
                                depth_min_m=vehicle.depth_min_m, depth_max_m=vehicle.depth_max_m)
    if not verdict.ok:
        raise TrajectoryError(verdict.errors)
    return verdict.warnings


def _created(vehicle: Vehicle, trajectory: Trajectory, warnings: list[str]) -> TrajectoryCreated:
    keep = frozenset({vehicle.traj.item.id}) if vehicle.traj else frozenset()
    item = vehicle.store.add(trajectory, warnings, keep=keep)
    vehicle.record("trajectory_upload", id=item.id, name=trajectory.name, points=len(trajectory.points))
    return TrajectoryCreated(id=item.id, warnings=warnings, name=trajectory.name, duration_s=trajectory.duration_s,
                             points=len(trajectory.points))


@router.post("", status_code=status.HTTP_201_CREATED, response_model=TrajectoryCreated,
             openapi_extra={"requestBody": _UPLOAD_BODY},
             responses={422: {"description": "Malformed, infeasible or outside the depth limits"}})
async def upload(request: Request, vehicle: VehicleDep, _: PilotDep, name: str = "uploaded") -> TrajectoryCreated:
    """Upload a plan as the core's JSON schema, or as CSV ``t_s,depth_m,pitch_rad`` (``?name=`` names it)."""
    body = await request.body()
    content_type = request.headers.get("content-type", "application/json")

    def work() -> tuple[Trajectory, list[str]]:
        trajectory = _parse(body, content_type, name)
        return trajectory, _checked(vehicle, trajectory)

    trajectory, warnings = await asyncio.to_thread(work)
    return _created(vehicle, trajectory, warnings)


@router.post("/dam-scan", status_code=status.HTTP_201_CREATED, response_model=TrajectoryCreated)
async def create_dam_scan(params: DamScanParams, vehicle: VehicleDep, _: PilotDep) -> TrajectoryCreated:
    """Generate a vertical scan of a dam wall (levels at constant intervals, a dwell at each)."""

    def work() -> tuple[Trajectory, list[str]]:
        try:
            trajectory = dam_scan(params)
        except (ValueError, ValidationError) as exc:
            raise InputError(("body",), f"body: {exc}") from None
        return trajectory, _checked(vehicle, trajectory)

    trajectory, warnings = await asyncio.to_thread(work)
    return _created(vehicle, trajectory, warnings)


@router.get("", response_model=list[TrajectorySummary])
async def list_trajectories(vehicle: VehicleDep, _: ReaderDep) -> list[dict[str, object]]:
    return [item.summary() for item in vehicle.store.all()]


@router.get("/{id}", response_model=TrajectoryDetail, responses={404: {"description": "Unknown id"}})
async def get_trajectory(id: str, vehicle: VehicleDep, _: ReaderDep) -> dict[str, object]:
    item = vehicle.store.get(id)
    if item is None:
        raise NotFound(f"no trajectory {id!r}")
    return {**item.summary(), "trajectory": item.trajectory}


@router.post("/stop", response_model=ModeOut, responses={409: {"description": "No trajectory running"}})
async def stop(vehicle: VehicleDep, _: PilotDep) -> ModeOut:
    """Stop the plan and hold where the reference is (both axes auto)."""
    mode = vehicle.stop_trajectory()
    return ModeOut(auto_depth=mode.auto_depth, auto_pitch=mode.auto_pitch, active=mode.active)


@router.post("/{id}/start", response_model=TrajectoryStarted,
             responses={404: {"description": "Unknown id"}, 409: {"description": "E-stop latched"}})
async def start(id: str, vehicle: VehicleDep, _: PilotDep) -> TrajectoryStarted:
    """Fly the plan: a bounded-rate transition to its first point, then the plan; at its end, hold its last point."""
    run = vehicle.start_trajectory(id)
    mode = vehicle.mode
    return TrajectoryStarted(id=run.item.id, phase=run.phase,
                             mode=ModeOut(auto_depth=mode.auto_depth, auto_pitch=mode.auto_pitch, active=mode.active))
