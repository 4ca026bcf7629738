"""Reads: health, the latest frame, alerts, and what the console needs to draw itself."""

from __future__ import annotations

from typing import Annotated, Literal

import json
import math

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse, Response

from acrov_core.controllers.registry import CONTROLLERS
from acrov_core.jsonable import finite_or_none
from acrov_core.plant.thruster_geometry import vertical_groups
from acrov_core.plant.thrusters import ThrusterParams

from ..access import GuardedRoute
from acrov_server.backends import HardwareBackend
from acrov_server.backends.ardusub import ArdusubBackend
from ..deps import ReaderDep, RuntimeDep, TokenDep
from ..history import COLUMNS, HISTORY_S
from acrov_server.control.loop import percentile
from ..schemas import AdmissionOut, AlertOut, AlertRecord, ConfigOut, ErrorOut, ThrusterOut, FailsafesOut, HealthOut, HistoryOut, MavlinkEndpointOut, Ok, \
    AdviceSettingsOut, PrearmSettingsOut, \
    TelemetryFrame, refusals
from acrov_server.settings import Settings
from acrov_server.control.telemetry_frame import encode_frame

router = APIRouter(tags=["status"], route_class=GuardedRoute)


@router.get("/health", response_model=HealthOut)
async def health(runtime: RuntimeDep, _: ReaderDep,
                 window_s: Annotated[float | None, Query(gt=0, le=1e5, allow_inf_nan=False,
                                                         description="Figures over the last window [s]")] = None
                 ) -> HealthOut:
    """Loop figures: steps, overruns, period jitter and gaps (wall clock), the last E-STOP's latency."""
    loop, snap = runtime.loop, runtime.snapshot
    p50, p99 = loop.stats.jitter_ms(loop.period_wall_s, window_s)
    gaps = loop.stats.gaps_ms(window_s)
    durations = [d * 1e3 for d in list(loop.stats.durations)]
    latency = snap.estop_latency_s
    refused = runtime.access_refused
    backend = runtime.backend
    latencies = backend.latencies_ms(window_s) if isinstance(backend, (HardwareBackend, ArdusubBackend)) else []
    return HealthOut(
        status="ok" if loop.alive else "stalled", instance_id=runtime.instance_id, backend=runtime.backend.name,
        armed=snap.mode.armed, t_s=snap.t_s, steps=loop.stats.steps, overruns=loop.stats.overruns,
        period_s=runtime.backend.period_s, time_scale=runtime.settings.time_scale, jitter_p50_ms=finite_or_none(p50),
        jitter_p99_ms=finite_or_none(p99), gap_p99_ms=finite_or_none(percentile(gaps, 99)),
        gap_max_ms=max(gaps) if gaps else None, tick_p99_ms=finite_or_none(percentile(durations, 99)),
        estop_latency_ms=None if latency is None else latency * 1e3, estops=snap.estops,
        loop_priority=loop.priority, clients=len(runtime.hub.subscribers), commands_waiting=len(runtime.commands),
        offload_pending=runtime.offload.pending, refused={str(k): v for k, v in refused.items()},
        trajectory_bytes=runtime.store.used_bytes, run_id=snap.run_id, pilot_inputs=runtime.pilot_inputs,
        link=snap.link,
        link_latency_p50_ms=finite_or_none(percentile(latencies, 50)),
        link_latency_p99_ms=finite_or_none(percentile(latencies, 99)),
        link_latency_max_ms=max(latencies) if latencies else None,
        mavlink=[MavlinkEndpointOut.model_validate(e) for e in runtime.mavlink.status()] if runtime.mavlink else [],
        camera=None if runtime.camera is None else runtime.camera.status(),
        admission=AdmissionOut.model_validate(runtime.admission.view()))


@router.get("/state", response_model=TelemetryFrame,
            responses={503: {"model": ErrorOut, "description": "No period has run yet"}})
async def state(runtime: RuntimeDep, _: ReaderDep) -> Response:
    """The latest telemetry frame (as on the WebSocket, without ``dropped``)."""
    frame = runtime.latest
    if frame is None:
        return JSONResponse(status_code=503, content={"detail": "the control loop has not run a period yet",
                                                      "code": "busy"}, headers={"Retry-After": "1"})
    return Response(content=encode_frame(frame) + "}", media_type="application/json")


@router.get("/alerts", response_model=list[AlertRecord])
async def alerts(runtime: RuntimeDep, _: ReaderDep) -> list[dict[str, object]]:
    """The alert history (raised, updated, cleared), oldest first."""
    return list(runtime.snapshot.alerts_history)


@router.get("/alerts/active", response_model=list[AlertOut])
async def active_alerts(runtime: RuntimeDep, _: ReaderDep) -> list[dict[str, object]]:
    return list(runtime.snapshot.alerts_active)


def _thrusters(params: ThrusterParams) -> list[ThrusterOut]:
    """The plant's thrusters for the console: name, limits, vertical group (``vertical_groups``)."""
    units = params.geometry_units
    front, rear = vertical_groups(units)
    group: dict[int, Literal["front", "rear"]] = {**{i: "front" for i in front}, **{i: "rear" for i in rear}}
    return [ThrusterOut(name=u.name or f"T{i + 1}", limit_forward_n=u.forward_n, limit_reverse_n=u.reverse_n,
                        group=group.get(i)) for i, u in enumerate(units)]


@router.get("/config", response_model=ConfigOut)
async def config(runtime: RuntimeDep, _: ReaderDep) -> ConfigOut:
    s, cfg, env, snap = runtime.settings, runtime.config, runtime.envelope, runtime.snapshot
    return ConfigOut(
        backend=runtime.backend.name, scenario=runtime.scenario.name, rate_hz=1.0 / cfg.control_period_s,
        period_s=cfg.control_period_s, time_scale=s.time_scale, thruster_limit_n=cfg.thrusters.limit_n,
        thrusters=_thrusters(cfg.thrusters),
        l1_m=cfg.thrusters.l1_m, l2_m=cfg.thrusters.l2_m,
        hull_m=[cfg.vehicle.hull_length_m, cfg.vehicle.hull_width_m, cfg.vehicle.hull_height_m],
        pool_depth_m=cfg.environment.pool_depth_m, depth_min_m=env.depth_min_m, depth_max_m=env.depth_max_m,
        pitch_max_rad=env.max_pitch_rad, depth_rate_limit_mps=s.depth_rate_limit_mps,
        pitch_rate_limit_radps=s.pitch_rate_limit_radps, controllers=list(CONTROLLERS), controller=snap.controller,
        viser_url=runtime.viser_url, camera_url=s.camera_url, telemetry_default_hz=s.telemetry_default_hz, stale_input_s=s.stale_input_s,
        heartbeat_timeout_s=s.heartbeat_timeout_s, lease_expiry_s=s.lease_expiry_s,
        lease_heartbeat_s=s.lease_heartbeat_s, reads_need_token=s.reads_need_token, armed=snap.mode.armed,
        trajectory_budget_bytes=s.trajectory_budget_bytes, failsafes=_failsafes(s), envelope=env, history_s=HISTORY_S,
        prearm=PrearmSettingsOut(checks=s.prearm_settings(), link_window_s=s.prearm_link_window_s,
                                 depth_tolerance_m=s.prearm_depth_tolerance_m, depth_zero_max_m=s.depth_zero_max_m,
                                 level_rad=s.prearm_level_rad, still_radps=s.prearm_still_radps),
        advice=AdviceSettingsOut(payload_g=s.advice_payload_g, window_s=s.advice_window_s,
                                 reserve_fraction=s.advice_reserve_fraction, reserve_s=s.advice_reserve_s,
                                 noise_factor=s.advice_noise_factor, depth_noise_m=cfg.sensors.depth_noise_m,
                                 depth_drift_mps=s.advice_depth_drift_mps))


@router.get("/history", response_model=HistoryOut)
async def history(runtime: RuntimeDep, _: ReaderDep,
                  seconds: Annotated[float, Query(gt=0, le=HISTORY_S, allow_inf_nan=False,
                                                  description="The last this many seconds of vehicle time")] = 60.0
                  ) -> Response:
    """The recent flight for the console's charts (at most 2000 samples, evenly thinned; kept on the web side)."""
    rows = runtime.history.window(seconds)
    # One small json.dumps per column, not one big one: each C call holds the interpreter lock
    # for a fraction of a millisecond, so the control loop's thread is never kept waiting long.
    parts = [f'"instance_id":{json.dumps(runtime.instance_id)}']
    for i, name in enumerate(COLUMNS):
        values = [None if math.isnan(v) else v for v in rows[:, i].tolist()]
        parts.append(f'"{name}":{json.dumps(values)}')
    return Response(content="{" + ",".join(parts) + "}", media_type="application/json")


@router.get("/token", response_model=Ok, responses=refusals(token=True))
async def token(_: TokenDep) -> Ok:
    """Whether the request carries the pilot token (200), or not (401 ``unauthorized``): a console checks it at load."""
    return Ok(message="the pilot token is valid")


def _failsafes(s: Settings) -> FailsafesOut:
    return FailsafesOut(
        fs_pilot_input=s.fs_pilot_input, fs_pilot_timeout_s=s.fs_pilot_timeout_s, fs_gcs_enable=s.fs_gcs_enable,
        fs_gcs_timeout_s=s.heartbeat_timeout_s, fs_sensor_timeout_s=s.fs_sensor_timeout_s,
        fs_depth_enable=s.fs_depth_enable, fs_depth_stuck_s=s.fs_depth_stuck_s, fs_leak_enable=s.fs_leak_enable,
        fs_lockup_s=s.fs_lockup_s, fs_saturation_s=s.fs_saturation_s,
        fs_power_stage_timeout_s=s.fs_power_stage_timeout_s)
