"""Held references (auto depth / pitch)."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import PilotDep, VehicleDep
from ..schemas import ModeOut, SetpointIn, SetpointOut

router = APIRouter(tags=["mode"])


@router.put("/setpoint", response_model=SetpointOut, responses={409: {"description": "Not in this state"}})
async def put_setpoint(body: SetpointIn, vehicle: VehicleDep, _: PilotDep) -> SetpointOut:
    """Set the held depth and/or pitch, reached at bounded rate; engages the axes named."""
    mode = vehicle.set_setpoint(depth_m=body.depth_m, pitch_rad=body.pitch_rad)
    return SetpointOut(target_depth_m=vehicle.depth.target if mode.auto_depth else None,
                       target_pitch_rad=vehicle.pitch.target if mode.auto_pitch else None,
                       mode=ModeOut(auto_depth=mode.auto_depth, auto_pitch=mode.auto_pitch, active=mode.active))
