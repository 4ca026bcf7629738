"""Controllers and live gains: switch bumplessly, validate, apply, revert, save.

Every stability analysis runs in a worker process (an L1 design can take 0.25 s); the
control loop only swaps in gains that were checked against the gains it still flies.
"""

from __future__ import annotations

import asyncio
from functools import lru_cache
from typing import Annotated, Any

from fastapi import APIRouter, Body

from acrov_core.controllers.registry import CONTROLLERS, make_controller

from ..access import body_limit
from acrov_server.control.controllers import schema_of
from ..access import GuardedRoute
from ..deps import PilotDep, ReaderDep, RuntimeDep
from acrov_server.control.refusals import Conflict, GainRefused, InputError
from ..runtime import Runtime
from ..schemas import ControllerInfo, ControllersOut, ControllerSwitchIn, ErrorOut, GainsDict, GainsOut, \
    GainsVerdictOut, refusals
from acrov_server.control.supervisor import GainsStamp
from acrov_server.jobs.work import GainCheck, check_gains, sendable_controller

router = APIRouter(tags=["controller"], route_class=GuardedRoute)

#: The routes whose body is a change of the active controller's gains (their published schema: any
#: controller's, the active one decides; see :func:`~acrov_server.web.schemas.gains_schemas`).
GAIN_EDIT_PATHS = ("/api/controller/gains", "/api/controller/gains/validate")
#: Gain edits and their validation: a body of at most this many bytes.
GAINS_BODY_LIMIT = 64 * 1024
GainChanges = Annotated[GainsDict, Body(description="A partial change of the active controller's gains "
                                                         "(strict JSON: a bool or a string is no number)",
                                             examples=[{"depth_kp": 5.0}])]
_REFUSED: dict[int | str, dict[str, Any]] = {422: {"model": ErrorOut, "description": "Out of range or unsafe: the reasons, nothing changed"}}


@lru_cache(maxsize=None)
def _defaults(name: str) -> dict[str, Any]:
    result: dict[str, Any] = CONTROLLERS[name].Gains().model_dump(mode="json")
    return result


@lru_cache(maxsize=None)
def _schema(name: str) -> dict[str, Any]:
    return schema_of(CONTROLLERS[name])


def other_controllers_gains(active: str, changes: dict[str, Any]) -> str | None:
    """Why ``changes`` are another controller's gains, not the active one's (None: they are not).

    They are when some other controller has every field they change and the active one has not:
    then the edit is valid in itself but not while ``active`` flies (409 ``other_controller``).
    Fields no single controller has are no controller's gains (the range check names them: 422).
    """
    own = CONTROLLERS[active].Gains.model_fields
    foreign = [k for k in changes if k not in own]
    owners = [n for n, cls in CONTROLLERS.items() if n != active and set(changes) <= set(cls.Gains.model_fields)]
    if not foreign or not owners:
        return None
    return (f"gains.{foreign[0]}: a gain of {', '.join(owners)}, not of the active controller {active}: switch "
            f"first (PUT /api/controller {{\"name\": \"{owners[0]}\", \"gains\": {{...}}}})")


@lru_cache(maxsize=None)
def _integer_fields(name: str) -> frozenset[str]:
    return frozenset(k for k, p in _schema(name).get("properties", {}).items() if p.get("type") == "integer")


def integral_numbers(name: str, changes: dict[str, Any]) -> dict[str, Any]:
    """``changes`` with a whole float taken as the integer it is, for controller ``name``'s integer gains.

    JSON Schema's ``integer`` admits 426.0 (a number with a zero fraction) and the published gains
    say ``integer``: take it as the document says; 426.5, "426" and true stay refused by the strict check.
    """
    ints = _integer_fields(name)
    return {k: int(v) if k in ints and isinstance(v, float) and v.is_integer() else v for k, v in changes.items()}


def _verdict(controller: str, v: GainCheck) -> GainsVerdictOut:
    return GainsVerdictOut(ok=v.ok, errors=v.errors, warnings=v.warnings, controller=controller, gains=v.gains,
                           validator=v.validator)


async def _check(runtime: Runtime, name: str, base: dict[str, Any], changes: dict[str, Any]) -> GainCheck:
    return await runtime.offload.run(check_gains, sendable_controller(name), base, changes,
                                     runtime.config.controller_context())


@router.get("/controllers", response_model=ControllersOut)
async def controllers(runtime: RuntimeDep, _: ReaderDep) -> ControllersOut:
    """Each controller with its gains' JSON Schema, defaults, current values and last good values."""
    snap = runtime.snapshot
    infos = [ControllerInfo(name=name, description=cls.description, active=name == snap.controller,
                            gains_schema=_schema(name), defaults=_defaults(name),
                            current=snap.gains if name == snap.controller else snap.bank_gains.get(name, _defaults(name)),
                            last_good=snap.last_good.get(name))
             for name, cls in CONTROLLERS.items()]
    return ControllersOut(active=snap.controller, controllers=infos)


@router.put("/controller", response_model=GainsVerdictOut, responses={**refusals(lease=True, body=True), **_REFUSED},
            openapi_extra=body_limit(GAINS_BODY_LIMIT))
async def switch(body: ControllerSwitchIn, runtime: RuntimeDep, _: PilotDep) -> GainsVerdictOut:
    """Switch controllers bumplessly (the new one starts from the thrust applied now)."""
    if body.name not in CONTROLLERS:
        raise InputError(("name",), f"name: unknown controller {body.name!r}: choose one of {', '.join(CONTROLLERS)}")
    base = runtime.snapshot.bank_gains.get(body.name, _defaults(body.name))
    verdict = await _check(runtime, body.name, base, integral_numbers(body.name, body.gains or {}))
    if not verdict.ok:
        raise GainRefused(verdict.errors, verdict.warnings)
    context = runtime.config.controller_context()
    new = await asyncio.to_thread(make_controller, body.name, verdict.gains, context=context)
    await runtime.command(lambda s: s.switch_controller(new))
    return _verdict(body.name, verdict)


@router.patch("/controller/gains", response_model=GainsVerdictOut,
              responses={**refusals(lease=True, body=True, conflict="The gains changed while the edit was being "
                                                                    "checked (gains_changed), or they are another "
                                                                    "controller's (other_controller)"), **_REFUSED},
              openapi_extra=body_limit(GAINS_BODY_LIMIT))
async def patch_gains(changes: GainChanges, runtime: RuntimeDep, _: PilotDep) -> GainsVerdictOut:
    """Validate then apply a partial change atomically; the answer lists the validator's warnings.

    Refused with 409 ``gains_changed`` if the gains changed while the edit was being checked, and
    with 409 ``other_controller`` (nothing checked, nothing changed) if they are another
    controller's gains: switch to it first.
    """
    snap = runtime.snapshot
    other = other_controllers_gains(snap.controller, changes)
    if other is not None:
        raise Conflict(other, code="other_controller")
    changes = integral_numbers(snap.controller, changes)
    checked = GainsStamp(snap.controller, snap.gains)
    verdict = await _check(runtime, snap.controller, snap.gains, changes)
    if not verdict.ok:
        raise GainRefused(verdict.errors, verdict.warnings)
    await runtime.command(lambda s: s.apply_gains(changes, checked=checked, warnings=verdict.warnings))
    return _verdict(snap.controller, verdict)


@router.post("/controller/gains/validate", response_model=GainsVerdictOut, responses=refusals(body=True),
             openapi_extra=body_limit(GAINS_BODY_LIMIT))
async def validate(changes: GainChanges, runtime: RuntimeDep, _: ReaderDep) -> GainsVerdictOut:
    """The same check as PATCH, as a dry run (``ok`` False lists the reasons; nothing changes)."""
    snap = runtime.snapshot
    other = other_controllers_gains(snap.controller, changes)
    if other is not None:
        return GainsVerdictOut(ok=False, errors=[other], warnings=[], controller=snap.controller, gains={},
                               validator="ranges")
    changes = integral_numbers(snap.controller, changes)
    return _verdict(snap.controller, await _check(runtime, snap.controller, snap.gains, changes))


@router.post("/controller/gains/revert", response_model=GainsOut,
             responses=refusals(lease=True, conflict="None held yet"))
async def revert(runtime: RuntimeDep, _: PilotDep) -> GainsOut:
    """Back to the last gains that held for 10 s (vehicle time) without a flight alert."""
    good = await runtime.command(lambda s: s.revert_gains())
    return GainsOut(controller=runtime.snapshot.controller, gains=good)


@router.post("/controller/gains/save", response_model=GainsOut, responses=refusals(lease=True))
async def save(runtime: RuntimeDep, _: PilotDep) -> GainsOut:
    """Store the current gains as the vehicle's profile, loaded at the next start."""
    snap = runtime.snapshot
    gains = {**snap.bank_gains, snap.controller: snap.gains}
    path = await asyncio.to_thread(runtime.bank.save_profile, snap.controller, gains)
    await runtime.command(lambda s: s.record("gains_save", controller=snap.controller, path=str(path)))
    return GainsOut(controller=snap.controller, gains=snap.gains, path=str(path))
