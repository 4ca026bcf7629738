"""Held references (auto depth / pitch)."""

from __future__ import annotations

from fastapi import APIRouter

from ..access import GuardedRoute
from ..deps import PilotDep, RuntimeDep
from ..schemas import SetpointIn, SetpointOut, refusals
from acrov_server.control.supervisor import Supervisor

router = APIRouter(tags=["mode"], route_class=GuardedRoute)


def _apply(s: Supervisor, body: SetpointIn) -> SetpointOut:
    mode = s.set_setpoint(depth_m=body.depth_m, pitch_rad=body.pitch_rad)
    depth, pitch = s.held_targets()
    return SetpointOut(target_depth_m=depth, target_pitch_rad=pitch, mode=mode)


@router.put("/setpoint", response_model=SetpointOut,
            responses=refusals(lease=True, body=True, conflict="Not in this state"))
async def put_setpoint(body: SetpointIn, runtime: RuntimeDep, _: PilotDep) -> SetpointOut:
    """Set the held depth and/or pitch, reached at bounded rate; engages the axes named."""
    return await runtime.command(lambda s: _apply(s, body))
