"""The mode state machine over HTTP; e-stop needs the token but never the lease."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import PilotDep, ReaderDep, TokenDep, VehicleDep
from ..modes import Mode
from ..schemas import ModeIn, ModeOut

router = APIRouter(tags=["mode"])


def _out(mode: Mode) -> ModeOut:
    return ModeOut(auto_depth=mode.auto_depth, auto_pitch=mode.auto_pitch, active=mode.active)


@router.get("/mode", response_model=ModeOut)
async def get_mode(vehicle: VehicleDep, _: ReaderDep) -> ModeOut:
    return _out(vehicle.mode)


@router.put("/mode", response_model=ModeOut, responses={409: {"description": "Not in this state"}})
async def put_mode(body: ModeIn, vehicle: VehicleDep, _: PilotDep) -> ModeOut:
    """Engage or disengage auto depth / pitch, go manual, or re-arm after an e-stop with ``{"active": "manual"}``."""
    return _out(vehicle.set_mode(active=body.active, auto_depth=body.auto_depth, auto_pitch=body.auto_pitch))


@router.post("/estop", response_model=ModeOut)
async def estop(vehicle: VehicleDep, _: TokenDep) -> ModeOut:
    """All thrusters zero from the next period on, latched. Needs the token, never the lease."""
    return _out(vehicle.estop())


@router.post("/surface", response_model=ModeOut, responses={409: {"description": "E-stop latched"}})
async def surface(vehicle: VehicleDep, _: PilotDep) -> ModeOut:
    """Controlled ascent to the surface, then thrusters off."""
    return _out(vehicle.surface())
