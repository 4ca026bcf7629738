"""Reads: health, the latest frame, alerts, and what the console needs to draw itself."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse, Response

from acrov_core.controllers.registry import CONTROLLERS

from ..deps import ReaderDep, RuntimeDep, VehicleDep
from ..loop import percentile
from ..schemas import AlertOut, AlertRecord, ConfigOut, HealthOut, TelemetryFrame
from ..telemetry import encode_frame

router = APIRouter(tags=["status"])


@router.get("/health", response_model=HealthOut)
async def health(runtime: RuntimeDep, _: ReaderDep,
                 window_s: Annotated[float | None, Query(gt=0, le=1e5, allow_inf_nan=False,
                                                         description="Jitter over the last window [s]")] = None
                 ) -> HealthOut:
    """Loop figures: steps, overruns, period jitter p50/p99 (|actual - nominal period|, wall clock)."""
    loop, vehicle = runtime.loop, runtime.vehicle
    p50, p99 = loop.stats.jitter_ms(loop.period_wall_s, window_s)
    durations = [d * 1e3 for d in loop.stats.durations]

    def finite(x: float) -> float | None:
        return x if x == x else None

    return HealthOut(status="ok", backend=runtime.backend.name, t_s=vehicle.t_s, steps=loop.stats.steps,
                     overruns=loop.stats.overruns, period_s=runtime.backend.period_s,
                     time_scale=runtime.settings.time_scale, jitter_p50_ms=finite(p50), jitter_p99_ms=finite(p99),
                     tick_p99_ms=finite(percentile(durations, 99)), clients=len(runtime.hub.subscribers),
                     run_id=vehicle.recorder.run_id if vehicle.recorder else None)


@router.get("/state", response_model=TelemetryFrame, responses={503: {"description": "No period has run yet"}})
async def state(vehicle: VehicleDep, _: ReaderDep) -> Response:
    """The latest telemetry frame (as on the WebSocket, without ``dropped``)."""
    if vehicle.latest is None:
        return JSONResponse(status_code=503, content={"detail": "the control loop has not run a period yet"})
    # Encoded like the WebSocket's frames (NaN-safe), without the per-client ``dropped``.
    return Response(content=encode_frame(vehicle.latest) + "}", media_type="application/json")


@router.get("/alerts", response_model=list[AlertRecord])
async def alerts(vehicle: VehicleDep, _: ReaderDep) -> list[dict[str, object]]:
    """The alert history (raised, updated, cleared), oldest first."""
    return vehicle.alerts.history()


@router.get("/alerts/active", response_model=list[AlertOut])
async def active_alerts(vehicle: VehicleDep, _: ReaderDep) -> list[dict[str, object]]:
    return vehicle.alerts.active()


@router.get("/config", response_model=ConfigOut)
async def config(runtime: RuntimeDep, _: ReaderDep) -> ConfigOut:
    s, cfg, v = runtime.settings, runtime.config, runtime.vehicle
    return ConfigOut(
        backend=runtime.backend.name, scenario=runtime.scenario.name, rate_hz=1.0 / cfg.control_period_s,
        period_s=cfg.control_period_s, time_scale=s.time_scale, thruster_limit_n=cfg.thrusters.limit_n,
        l1_m=cfg.thrusters.l1_m, l2_m=cfg.thrusters.l2_m,
        hull_m=(cfg.vehicle.hull_length_m, cfg.vehicle.hull_width_m, cfg.vehicle.hull_height_m),
        pool_depth_m=cfg.environment.pool_depth_m, depth_min_m=v.depth_min_m, depth_max_m=v.depth_max_m,
        pitch_max_rad=v.pitch_max_rad, depth_rate_limit_mps=s.depth_rate_limit_mps,
        pitch_rate_limit_radps=s.pitch_rate_limit_radps, controllers=list(CONTROLLERS), controller=v.controller.name,
        viser_url=runtime.viser_url, telemetry_default_hz=s.telemetry_default_hz, stale_input_s=s.stale_input_s,
        heartbeat_timeout_s=s.heartbeat_timeout_s, lease_expiry_s=s.lease_expiry_s,
        lease_heartbeat_s=s.lease_heartbeat_s, reads_need_token=s.reads_need_token)
