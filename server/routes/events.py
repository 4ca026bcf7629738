"""Simulated backend only: inject impacts and buoyancy changes; reset the vehicle to t = 0."""

from __future__ import annotations

from fastapi import APIRouter

from acrov_core.environment import BuoyancyChange, Impact

from ..deps import PilotDep, RuntimeDep, VehicleDep
from ..schemas import ImpactEvent, ModeOut, SimEvent, SimEventOut, SimResetIn, SimResetOut

router = APIRouter(prefix="/sim", tags=["simulation"])
_SIM_ONLY = {409: {"description": "Not the simulated backend"}}


@router.post("/events", response_model=SimEventOut, responses=_SIM_ONLY)
async def add_event(event: SimEvent, vehicle: VehicleDep, _: PilotDep) -> SimEventOut:
    """An impact (a force pulse, earth frame) or a buoyancy change, from the next period (or after ``delay_s``)."""
    t_s = vehicle.t_s + event.delay_s
    if isinstance(event, ImpactEvent):
        vehicle.add_impact(Impact(t_s=t_s, force_n=event.force_n, duration_s=event.duration_s,
                                  direction=event.direction))
    else:
        vehicle.add_buoyancy_change(BuoyancyChange(t_s=t_s, delta_n=event.delta_n))
    return SimEventOut(kind=event.kind, t_s=t_s)


@router.post("/reset", response_model=SimResetOut, responses=_SIM_ONLY)
async def reset(body: SimResetIn, runtime: RuntimeDep, _: PilotDep) -> SimResetOut:
    """A fresh vehicle at t = 0 with the scenario's events and a new recording.

    With ``trajectory_id`` (``"scenario"`` is the scenario's own plan) the plan flies from
    t = 0 with no transition: with ``default_gains`` and the same seed this is exactly the
    run ``acrov run SCENARIO --controller NAME --seed N`` computes.
    """
    vehicle = runtime.vehicle
    vehicle.reset(seed=body.seed, controller=body.controller, default_gains=body.default_gains,
                  trajectory_id=body.trajectory_id, recorder_factory=runtime.new_recorder)
    mode = vehicle.mode
    return SimResetOut(run_id=vehicle.recorder.run_id if vehicle.recorder else None,
                       seed=getattr(runtime.backend, "seed", 0), controller=vehicle.controller.name,
                       mode=ModeOut(auto_depth=mode.auto_depth, auto_pitch=mode.auto_pitch, active=mode.active))
