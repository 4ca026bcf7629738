"""Pilot input (the console sends it at 25 Hz; older than 0.5 s counts as neutral)."""

from __future__ import annotations

import time

from fastapi import APIRouter

from ..access import GuardedRoute
from ..deps import PilotDep, RuntimeDep
from acrov_server.control.pilot_input import PilotCommand
from ..schemas import ManualIn, ManualOut, refusals

router = APIRouter(tags=["manual"], route_class=GuardedRoute)


@router.post("/manual", response_model=ManualOut, responses=refusals(lease=True, body=True))
async def manual(body: ManualIn, runtime: RuntimeDep, _: PilotDep) -> ManualOut:
    """Heave, pitch (manual axes; in auto, heave/pitch move the held setpoint) and surge, sway, yaw, in [-1, 1].

    Ignored (``applied`` false, and not kept) while the e-stop is latched or the vehicle is
    disarmed, and after an arm or re-arm until the stick has been neutral once.
    """
    runtime.pilot_inputs += 1  # counted on the web side: the loop does no work for it
    cmd = PilotCommand(body.heave, body.pitch, body.surge, body.sway, body.yaw, stamp=time.monotonic())
    ignored = await runtime.command(lambda s: s.manual(cmd))
    return ManualOut(applied=ignored is None, ignored_because=None if ignored is None else ignored.value,
                     stale_after_s=runtime.settings.stale_input_s)
