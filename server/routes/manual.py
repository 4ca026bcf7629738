"""Pilot input (the console sends it at 25 Hz; older than 0.5 s counts as neutral)."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import PilotDep, SettingsDep, VehicleDep
from ..schemas import ManualIn, ManualOut
from ..vehicle import PilotCommand

router = APIRouter(tags=["manual"])


@router.post("/manual", response_model=ManualOut)
async def manual(body: ManualIn, vehicle: VehicleDep, settings: SettingsDep, _: PilotDep) -> ManualOut:
    """Heave, pitch (manual axes; in auto, heave/pitch move the held setpoint) and surge, sway, yaw, in [-1, 1]."""
    applied = vehicle.manual(PilotCommand(body.heave, body.pitch, body.surge, body.sway, body.yaw))
    return ManualOut(applied=applied, stale_after_s=settings.stale_input_s)
