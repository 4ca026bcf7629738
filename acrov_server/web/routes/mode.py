"""The mode state machine and the armed state over HTTP; e-stop needs the token but never the lease."""

from __future__ import annotations

import time

from fastapi import APIRouter, Request

from ..access import GuardedRoute
from ..deps import PilotDep, ReaderDep, RuntimeDep, TokenDep, received_at
from acrov_server.control.modes import Active
from ..schemas import ErrorOut, ModeIn, ModeOut, refusals
from acrov_server.control.telemetry_frame import ModeChangeOut

router = APIRouter(tags=["mode"], route_class=GuardedRoute)
_NOT_NOW = "Not in this state"


@router.get("/mode", response_model=ModeOut)
async def get_mode(runtime: RuntimeDep, _: ReaderDep) -> ModeOut:
    return runtime.snapshot.mode


@router.put("/mode", response_model=ModeChangeOut, responses=refusals(lease=True, body=True, conflict=_NOT_NOW))
async def put_mode(body: ModeIn, runtime: RuntimeDep, _: PilotDep) -> ModeChangeOut:
    """Engage or disengage auto depth / pitch, go manual, or re-arm after an e-stop with ``{"active": "manual"}``.

    The re-arm clears the latch and arms in manual, with the stick's input discarded: a stick
    that is not neutral must return to neutral before it acts. Its answer lists the edits made
    while the latch was on (``changed_while_latched``): they are allowed, and fly from the re-arm.
    """
    active = None if body.active is None else Active(body.active)
    return await runtime.command(lambda s: s.set_mode(active=active, auto_depth=body.auto_depth,
                                                      auto_pitch=body.auto_pitch))


@router.post("/estop", response_model=ModeOut, responses={**refusals(token=True), 503: {"model": ErrorOut, "description": "The control loop did not apply it within 5 s (stalled): the flag stays set"}})
async def estop(request: Request, runtime: RuntimeDep, _: TokenDep) -> ModeOut:
    """All thrusters zero from the next period on, latched, disarmed. Needs the token, never the lease.

    It sets a flag that the control loop reads every period (it waits on no queue); the answer
    comes once the period that applied it is published, so that every read after it shows the
    latch (503 ``busy`` if the loop did not apply it within 5 s: the flag stays set).
    """
    await runtime.estop_applied(received_at(request) or time.monotonic())
    return ModeOut(auto_depth=False, auto_pitch=False, active=Active.estop, armed=False)


@router.post("/arm", response_model=ModeOut, responses=refusals(lease=True, conflict=_NOT_NOW))
async def arm(runtime: RuntimeDep, _: PilotDep) -> ModeOut:
    """Let the thrusters run (in the current mode). Refused while the e-stop is latched (re-arm with
    ``PUT /api/mode {"active": "manual"}``) or while the pilot's stick is not neutral."""
    return await runtime.command(lambda s: s.arm())


@router.post("/disarm", response_model=ModeOut, responses=refusals(lease=True))
async def disarm(runtime: RuntimeDep, _: PilotDep) -> ModeOut:
    """Thrusters zero whatever the mode, from the next period on; a plan in flight ends (holding)."""
    return await runtime.command(lambda s: s.disarm())


@router.post("/surface", response_model=ModeOut, responses=refusals(lease=True, conflict=_NOT_NOW))
async def surface(runtime: RuntimeDep, _: PilotDep) -> ModeOut:
    """Controlled ascent to the surface, then thrusters off."""
    return await runtime.command(lambda s: s.surface())
