"""Simulated backend only: inject impacts and buoyancy changes; reset the vehicle to t = 0."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter

from acrov_core.controllers.registry import CONTROLLERS, make_controller
from acrov_core.plant.environment import BuoyancyChange, Impact
from acrov_core.sensing.sensor_faults import SensorFault, SensorFaultKind

from ..access import GuardedRoute
from ..deps import PilotDep, ReaderDep, RuntimeDep
from acrov_server.control.refusals import InputError, NotFound
from ..schemas import (BuoyancyEvent, ImpactEvent, SensorFaultEvent, SensorFaultOut, SimEvent, SimEventOut,
                       SimFaultsCleared,
                       SimResetIn, SimResetOut, refusals)
from acrov_server.control.supervisor import Supervisor

router = APIRouter(prefix="/sim", tags=["simulation"], route_class=GuardedRoute)
_SIM_ONLY = "Not the simulated backend, or the e-stop is latched"


def _add(s: Supervisor, event: ImpactEvent | BuoyancyEvent | SensorFaultEvent) -> float:
    t_s = s.t_s + event.delay_s
    if isinstance(event, SensorFaultEvent):
        s.add_sensor_fault(SensorFault(SensorFaultKind(event.kind), t_s, event.duration_s))
    elif isinstance(event, ImpactEvent):
        x, y, z = event.direction
        rx, ry, rz = event.lever_arm_m
        s.add_impact(Impact(t_s=t_s, force_n=event.force_n, duration_s=event.duration_s, direction=(x, y, z),
                            lever_arm_m=(rx, ry, rz)))
    else:
        s.add_buoyancy_change(BuoyancyChange(t_s=t_s, delta_n=event.delta_n))
    return t_s


@router.post("/events", response_model=SimEventOut, responses=refusals(lease=True, body=True, conflict=_SIM_ONLY))
async def add_event(event: SimEvent, runtime: RuntimeDep, _: PilotDep) -> SimEventOut:
    """An impact (a force pulse, earth frame), a buoyancy change or a sensor fault, from the next period (or
    after ``delay_s``)."""
    t_s = await runtime.command(lambda s: _add(s, event))
    return SimEventOut(kind=event.kind, t_s=t_s)


@router.get("/faults", response_model=list[SensorFaultOut])
async def list_faults(runtime: RuntimeDep, _: ReaderDep) -> list[SensorFaultOut]:
    """The injected sensor faults, scheduled or active (vehicle times)."""
    return [SensorFaultOut(kind=f.kind.value, start_t_s=f.start_t_s, duration_s=f.duration_s)
            for f in runtime.snapshot.sensor_faults]


@router.delete("/faults", response_model=SimFaultsCleared, responses=refusals(lease=True, conflict=_SIM_ONLY))
async def clear_faults(runtime: RuntimeDep, _: PilotDep) -> SimFaultsCleared:
    """End every injected sensor fault from the next period (the failsafes then clear as their conditions do)."""
    return await runtime.command(lambda s: SimFaultsCleared(cleared=s.clear_sensor_faults()))


@router.post("/reset", response_model=SimResetOut,
             responses=refusals(lease=True, body=True, not_found="No such trajectory_id",
                                conflict=f"{_SIM_ONLY}, or (flying a plan) not armed"))
async def reset(body: SimResetIn, runtime: RuntimeDep, _: PilotDep) -> SimResetOut:
    """A fresh vehicle at t = 0 with the scenario's events and a new recording (refused while e-stopped).

    With ``trajectory_id`` (``"scenario"`` is the scenario's own plan) the plan flies from
    t = 0 with no transition: with ``default_gains`` and the same seed this is exactly the
    run ``acrov run SCENARIO --controller NAME --seed N`` computes.
    """
    snap = runtime.snapshot
    name = body.controller or snap.controller
    if name not in CONTROLLERS:
        raise InputError(("controller",), f"controller: unknown controller {name!r}: choose one of "
                                          f"{', '.join(CONTROLLERS)}")
    plan = None
    if body.trajectory_id is not None:
        plan = await runtime.prepare(body.trajectory_id)
        if plan is None:
            raise NotFound(f"no trajectory {body.trajectory_id!r}: GET /api/trajectories lists them")
    gains = None if body.default_gains else (snap.gains if name == snap.controller else snap.bank_gains.get(name))
    controller = await asyncio.to_thread(make_controller, name, gains, context=runtime.config.controller_context())

    def apply(s: Supervisor) -> SimResetOut:
        s.reset(seed=body.seed, controller=controller, plan=plan, default_gains=body.default_gains,
                recorder_factory=runtime.new_recorder)
        return SimResetOut(run_id=s.run_id, seed=getattr(s.backend, "seed", 0),
                           controller=s.controller.name, mode=s.mode_out())

    answer = await runtime.command(apply)
    runtime.new_run_started(answer.run_id)  # retention, in the background: the answer does not wait for it
    return answer
