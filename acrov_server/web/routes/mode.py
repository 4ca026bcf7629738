"""The mode state machine and the armed state over HTTP; e-stop needs the token but never the lease."""

from __future__ import annotations

import time
from typing import Annotated

from fastapi import APIRouter, Query, Request

from ..access import GuardedRoute
from ..deps import PilotDep, ReaderDep, RuntimeDep, TokenDep, received_at
from acrov_server.control.modes import Active
from ..schemas import DepthZeroOut, ErrorOut, ModeIn, ModeOut, PrearmCheckOut, PrearmOut, refusals
from acrov_server.control.telemetry_frame import ModeChangeOut

router = APIRouter(tags=["mode"], route_class=GuardedRoute)
_NOT_NOW = "Not in this state"


@router.get("/mode", response_model=ModeOut)
async def get_mode(runtime: RuntimeDep, _: ReaderDep) -> ModeOut:
    return runtime.snapshot.mode


@router.put("/mode", response_model=ModeChangeOut, responses=refusals(lease=True, body=True, conflict=_NOT_NOW))
async def put_mode(body: ModeIn, runtime: RuntimeDep, _: PilotDep) -> ModeChangeOut:
    """Engage or disengage auto depth / pitch, go manual, or re-arm after an e-stop with ``{"active": "manual"}``.

    ``{"active": "vehicle", "vehicle_mode": "alt_hold"}`` hands the vehicle to its own mode (the
    ardusub backend: ArduSub's ALT_HOLD or STABILIZE, the sticks passed to it; 409 ``not_supported``
    on a backend without); any other mode takes it back, bumplessly.

    The re-arm clears the latch and arms in manual, with the stick's input discarded: a stick
    that is not neutral must return to neutral before it acts. Its answer lists the edits made
    while the latch was on (``changed_while_latched``): they are allowed, and fly from the re-arm.
    """
    active = None if body.active is None else Active(body.active)
    return await runtime.command(lambda s: s.set_mode(active=active, auto_depth=body.auto_depth,
                                                      auto_pitch=body.auto_pitch, vehicle_mode=body.vehicle_mode))


@router.post("/estop", response_model=ModeOut, responses={**refusals(token=True), 503: {"model": ErrorOut, "description": "The control loop did not apply it within 5 s (stalled): the flag stays set"}})
async def estop(request: Request, runtime: RuntimeDep, _: TokenDep) -> ModeOut:
    """All thrusters zero from the next period on, latched, disarmed. Needs the token, never the lease.

    It sets a flag that the control loop reads every period (it waits on no queue); the answer
    comes once the period that applied it is published, so that every read after it shows the
    latch (503 ``busy`` if the loop did not apply it within 5 s: the flag stays set).
    """
    await runtime.estop_applied(received_at(request) or time.monotonic())
    return ModeOut(auto_depth=False, auto_pitch=False, active=Active.estop, armed=False)


@router.post("/arm", response_model=ModeOut,
             responses=refusals(lease=True, conflict="Not in this state: the e-stop latched (estop_latched), a "
                                                     "pre-dive check failed (prearm_failed, with checks), the "
                                                     "stick not neutral (input_not_neutral), a forced arm off the "
                                                     "simulator (not_supported)"))
async def arm(runtime: RuntimeDep, _: PilotDep,
              force: Annotated[bool, Query(description="Arm past failed pre-dive checks: the simulator only, "
                                                       "recorded with the checks overridden")] = False) -> ModeOut:
    """Let the thrusters run (in the current mode) once the pre-dive checks pass (GET /api/prearm).

    Refused with 409 ``prearm_failed`` and ``checks`` (each failed check by name, with the pilot's
    sentence), while the e-stop is latched (re-arm with ``PUT /api/mode {"active": "manual"}``) or
    while the pilot's stick is not neutral.
    """
    return await runtime.arm(force=force)


@router.get("/prearm", response_model=PrearmOut)
async def prearm(runtime: RuntimeDep, _: ReaderDep) -> PrearmOut:
    """Every pre-dive check now (while armed, the loop's are not made: only the web side's show)."""
    checks = await runtime.prearm()
    snap = runtime.snapshot
    return PrearmOut(ok=not any(c.state == "fail" for c in checks), armed=snap.mode.armed,
                     checks=[PrearmCheckOut(name=c.name, state=c.state, reason=c.reason) for c in checks], depth_offset_m=snap.depth_offset_m,
                     force_allowed=runtime.backend.simulated)


@router.post("/depth/zero", response_model=DepthZeroOut, responses=refusals(lease=True, conflict=_NOT_NOW))
async def zero_depth(runtime: RuntimeDep, _: PilotDep) -> DepthZeroOut:
    """At the surface, disarmed: take the depth read now as zero (the sensor's offset of the day).

    Refused while armed, without a valid depth, or when the offset would exceed ``depth_zero_max_m``
    (the vehicle is under water); recorded (``depth_zero`` in events.jsonl).
    """
    return DepthZeroOut(depth_offset_m=await runtime.command(lambda s: s.zero_depth()))


@router.post("/disarm", response_model=ModeOut, responses=refusals(lease=True))
async def disarm(runtime: RuntimeDep, _: PilotDep) -> ModeOut:
    """Thrusters zero whatever the mode, from the next period on; a plan in flight ends (holding)."""
    return await runtime.command(lambda s: s.disarm())


@router.post("/surface", response_model=ModeOut, responses=refusals(lease=True, conflict=_NOT_NOW))
async def surface(runtime: RuntimeDep, _: PilotDep) -> ModeOut:
    """Controlled ascent to the surface, then thrusters off."""
    return await runtime.command(lambda s: s.surface())
