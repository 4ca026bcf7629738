"""The advisor's advice while flying: what holds now, with its evidence and action; dismissing one."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter

from ..access import GuardedRoute
from ..deps import PilotDep, ReaderDep, RuntimeDep
from ..schemas import AdviceOut, Ok, refusals
from acrov_server.control.refusals import NotFound

router = APIRouter(tags=["advice"], route_class=GuardedRoute)

#: What ``code`` may be (the advisor's :data:`~acrov_server.web.advisor.ADVICE_CODES`; a test keeps them equal):
#: any other is a 422 naming these, one that holds no advice now a 404.
AdviceCode = Literal["payload", "thrust_reserve", "oscillation", "sensor_quality", "depth_drift"]


@router.get("/advice", response_model=list[AdviceOut])
async def advice(runtime: RuntimeDep, _: ReaderDep) -> list[AdviceOut]:
    """The advice that holds now (payload, thrust_reserve, oscillation, sensor_quality, depth_drift), each with its
    evidence (the numbers and series behind it) and its one action (a gain change is applied with the
    ordinary PATCH /api/controller/gains, and reverted by its revert)."""
    return [AdviceOut.model_validate({**a.as_dict(), "plot": a.plot}) for a in runtime.advisor.current.values()
            if a.pending_axis is None]


@router.post("/advice/{code}/dismiss", response_model=Ok, responses=refusals(lease=True, not_found="No such advice now"))
async def dismiss(code: AdviceCode, runtime: RuntimeDep, _: PilotDep) -> Ok:
    """Hide advice ``code`` until its evidence changes materially (its alert clears)."""
    if not await runtime.dismiss_advice(code):
        raise NotFound(f"no advice {code!r} holds now (GET /api/advice lists those that do)")
    return Ok(message=f"advice {code} dismissed")
