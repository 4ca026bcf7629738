"""Controllers and live gains: switch bumplessly, validate, apply, revert, save."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any, Callable

from fastapi import APIRouter, Body

from acrov_core.controllers.registry import CONTROLLERS

from ..control import Verdict, schema_of, validate_gain_change
from ..deps import PilotDep, ReaderDep, VehicleDep
from ..schemas import ControllerInfo, ControllersOut, ControllerSwitchIn, GainsOut, GainsVerdictOut

router = APIRouter(tags=["controller"])

GainChanges = Annotated[dict[str, Any], Body(description="A partial change of the active controller's gains",
                                             examples=[{"depth_kp": 5.0}])]
_REFUSED = {422: {"description": "Out of range or unsafe: the reasons, nothing changed"}}


async def _analyse_off_loop(check: Callable[[], object]) -> None:
    """Run a stability analysis in a worker thread first (an L1 design can take 0.25 s).

    The validator caches on the numbers it checks, so the authoritative call that follows on
    the loop's thread is a cache hit and the control loop never waits on the analysis.
    Errors are left to that call, which turns them into the 422 answer.
    """
    try:
        await asyncio.to_thread(check)
    except Exception:  # noqa: BLE001 - reported by the call on the loop thread
        pass


def _verdict(vehicle: Any, v: Verdict) -> GainsVerdictOut:
    return GainsVerdictOut(ok=v.ok, errors=v.errors, warnings=v.warnings, controller=vehicle.controller.name,
                           gains=v.gains, validator=v.validator)


@router.get("/controllers", response_model=ControllersOut)
async def controllers(vehicle: VehicleDep, _: ReaderDep) -> ControllersOut:
    """Each controller with its gains' JSON Schema, defaults, current values and last good values."""
    active = vehicle.controller.name
    infos = []
    for name, cls in CONTROLLERS.items():
        defaults = cls.Gains().model_dump(mode="json")
        current = (vehicle.controller.gains.model_dump(mode="json") if name == active
                   else vehicle.bank.gains.get(name, defaults))
        infos.append(ControllerInfo(name=name, description=cls.description, active=name == active,
                                    gains_schema=schema_of(cls), defaults=defaults, current=current,
                                    last_good=vehicle.bank.last_good(name)))
    return ControllersOut(active=active, controllers=infos)


@router.put("/controller", response_model=GainsVerdictOut, responses=_REFUSED)
async def switch(body: ControllerSwitchIn, vehicle: VehicleDep, _: PilotDep) -> GainsVerdictOut:
    """Switch controllers bumplessly (the new one starts from the thrust applied now)."""
    await _analyse_off_loop(lambda: validate_gain_change(vehicle.bank.make(body.name, body.gains), body.gains or {}))
    return _verdict(vehicle, vehicle.switch_controller(body.name, body.gains))


@router.patch("/controller/gains", response_model=GainsVerdictOut, responses=_REFUSED)
async def patch_gains(changes: GainChanges, vehicle: VehicleDep, _: PilotDep) -> GainsVerdictOut:
    """Validate then apply a partial change atomically; the answer lists the validator's warnings."""
    await _analyse_off_loop(lambda: vehicle.validate_gains(changes))
    return _verdict(vehicle, vehicle.patch_gains(changes))


@router.post("/controller/gains/validate", response_model=GainsVerdictOut)
async def validate(changes: GainChanges, vehicle: VehicleDep, _: ReaderDep) -> GainsVerdictOut:
    """The same check as PATCH, as a dry run (``ok`` False lists the reasons; nothing changes)."""
    await _analyse_off_loop(lambda: vehicle.validate_gains(changes))
    return _verdict(vehicle, vehicle.validate_gains(changes))


@router.post("/controller/gains/revert", response_model=GainsOut, responses={409: {"description": "None held yet"}})
async def revert(vehicle: VehicleDep, _: PilotDep) -> GainsOut:
    """Back to the last gains that held for 10 s (vehicle time) without a flight alert."""
    return GainsOut(controller=vehicle.controller.name, gains=vehicle.revert_gains())


@router.post("/controller/gains/save", response_model=GainsOut)
async def save(vehicle: VehicleDep, _: PilotDep) -> GainsOut:
    """Store the current gains as the vehicle's profile, loaded at the next start."""
    path = vehicle.save_gains()
    return GainsOut(controller=vehicle.controller.name, gains=vehicle.controller.gains.model_dump(mode="json"),
                    path=path)
