"""The API's request and response bodies (pydantic; SI units, the unit in each field name)."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field

from acrov_core.trajectories import DamScanParams, Trajectory

from .modes import Active

__all__ = [
    "ModeOut", "ModeIn", "SetpointIn", "SetpointOut", "ManualIn", "ManualOut", "ControllerInfo", "ControllersOut",
    "ControllerSwitchIn", "GainsVerdictOut", "GainsOut", "TrajectoryCreated", "TrajectorySummary",
    "TrajectoryDetail", "TrajectoryStarted", "ImpactEvent", "BuoyancyEvent", "SimEvent", "SimEventOut", "SimResetIn",
    "SimResetOut", "LeaseIn", "LeaseOut", "HealthOut", "AlertOut", "AlertRecord", "RunSummary", "RunDetail",
    "ConfigOut", "TelemetryFrame", "Ok", "DamScanParams", "Trajectory",
]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Unit = Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)]


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Ok(BaseModel):
    ok: bool = True
    message: str = ""


# --- mode, setpoint, manual ----------------------------------------------------------------
class ModeOut(BaseModel):
    auto_depth: bool
    auto_pitch: bool
    active: Active


class ModeIn(_In):
    """Any subset; ``{"active": "manual"}`` disengages both axes (and re-arms after an e-stop)."""

    auto_depth: bool | None = None
    auto_pitch: bool | None = None
    active: Active | None = Field(None, description="'manual' or 'auto' here; the other states have their endpoint")


class SetpointIn(_In):
    """Held references, reached at bounded rate; each one given engages its axis."""

    depth_m: Finite | None = Field(None, description="Depth of the top of the hull [m], positive down")
    pitch_rad: Finite | None = Field(None, description="Pitch [rad], positive nose-up")


class SetpointOut(BaseModel):
    target_depth_m: float | None
    target_pitch_rad: float | None
    mode: ModeOut


class ManualIn(_In):
    """Pilot input in [-1, 1], omitted = 0. Heave positive dives; pitch positive noses up."""

    heave: Unit = 0.0
    pitch: Unit = 0.0
    surge: Unit = 0.0
    sway: Unit = 0.0
    yaw: Unit = 0.0


class ManualOut(BaseModel):
    applied: bool = Field(description="False when the input has no effect (e-stop latched)")
    stale_after_s: float


# --- controllers -------------------------------------------------------------------------
class ControllerInfo(BaseModel):
    name: str
    description: str
    active: bool
    gains_schema: dict[str, Any]
    defaults: dict[str, Any]
    current: dict[str, Any]
    last_good: dict[str, Any] | None


class ControllersOut(BaseModel):
    active: str
    controllers: list[ControllerInfo]


class ControllerSwitchIn(_In):
    name: str = Field(min_length=1, max_length=64)
    gains: dict[str, Any] | None = Field(None, description="Partial gains over the controller's current ones")


class GainsVerdictOut(BaseModel):
    ok: bool
    errors: list[str]
    warnings: list[str]
    controller: str
    gains: dict[str, Any] = Field(description="The gains this change gives (applied unless a dry run)")
    validator: str


class GainsOut(BaseModel):
    controller: str
    gains: dict[str, Any]
    path: str | None = None


# --- trajectories --------------------------------------------------------------------------
class TrajectoryCreated(BaseModel):
    id: str
    warnings: list[str]
    name: str
    duration_s: float
    points: int


class TrajectorySummary(BaseModel):
    id: str
    name: str
    duration_s: float
    points: int
    interpolation: str
    warnings: list[str]
    created: float = Field(description="Upload time (Unix seconds)")


class TrajectoryDetail(TrajectorySummary):
    trajectory: Trajectory


class TrajectoryStarted(BaseModel):
    id: str
    phase: str
    mode: ModeOut


# --- simulated events and reset --------------------------------------------------------------
class ImpactEvent(_In):
    kind: Literal["impact"]
    force_n: float = Field(gt=0, le=100, allow_inf_nan=False, description="Force [N]")
    duration_s: float = Field(0.3, gt=0, le=10, allow_inf_nan=False, description="Pulse length [s]")
    direction: tuple[Finite, Finite, Finite] = Field((0.0, 0.0, 1.0), description="Earth frame; down = +z")
    delay_s: float = Field(0.0, ge=0, le=3600, allow_inf_nan=False, description="From now, vehicle time [s]")


class BuoyancyEvent(_In):
    kind: Literal["buoyancy"]
    delta_n: float = Field(ge=-5, le=5, allow_inf_nan=False, description="Added buoyancy [N] (scenario 2: +0.2)")
    delay_s: float = Field(0.0, ge=0, le=3600, allow_inf_nan=False)


SimEvent = Annotated[Union[ImpactEvent, BuoyancyEvent], Field(discriminator="kind")]


class SimEventOut(BaseModel):
    kind: str
    t_s: float = Field(description="Vehicle time it takes effect [s]")


class SimResetIn(_In):
    """A fresh simulated vehicle at t = 0; with ``trajectory_id`` it flies that plan from t = 0 (``acrov run``)."""

    seed: int | None = Field(None, ge=0, description="Sensor-noise seed (default: the current one)")
    controller: str | None = Field(None, min_length=1, max_length=64)
    default_gains: bool = Field(False, description="Use the controller's default gains (as acrov run does)")
    trajectory_id: str | None = None


class SimResetOut(BaseModel):
    run_id: str | None
    seed: int
    controller: str
    mode: ModeOut


# --- lease ------------------------------------------------------------------------------------
class LeaseIn(_In):
    client: str = Field(min_length=1, max_length=64, pattern=r"^[\w .:@-]+$")
    force: bool = Field(False, description="Take the lease from its holder")


class LeaseOut(BaseModel):
    lease_id: str
    client: str
    expires_s: float = Field(description="Seconds until expiry without a heartbeat")
    heartbeat_s: float = Field(description="Send a heartbeat at least this often [s]")


# --- reads ------------------------------------------------------------------------------------
class HealthOut(BaseModel):
    status: Literal["ok"]
    backend: str
    t_s: float
    steps: int
    overruns: int
    period_s: float
    time_scale: float
    jitter_p50_ms: float | None
    jitter_p99_ms: float | None
    tick_p99_ms: float | None
    clients: int
    run_id: str | None


class AlertOut(BaseModel):
    code: str
    severity: Literal["info", "warning", "critical"]
    message: str
    since: float


class AlertRecord(AlertOut):
    event: Literal["raised", "updated", "cleared"]
    wall: float
    t_s: float


class RunSummary(BaseModel):
    model_config = ConfigDict(extra="allow")

    id: str
    started: str | None = None
    finished: str | None = None
    rows: int = 0
    scenario: str | None = None
    seed: int | None = None
    controller: str | None = None
    period_s: float | None = None
    active: bool = False


class RunDetail(RunSummary):
    metrics: dict[str, Any] | None = None
    metrics_error: str | None = None


class ConfigOut(BaseModel):
    backend: str
    scenario: str
    rate_hz: float
    period_s: float
    time_scale: float
    thruster_limit_n: float
    l1_m: float
    l2_m: float
    hull_m: tuple[float, float, float] = Field(description="Length, width, height [m]")
    pool_depth_m: float
    depth_min_m: float
    depth_max_m: float
    pitch_max_rad: float
    depth_rate_limit_mps: float
    pitch_rate_limit_radps: float
    controllers: list[str]
    controller: str
    viser_url: str | None
    telemetry_default_hz: float
    stale_input_s: float
    heartbeat_timeout_s: float
    lease_expiry_s: float
    lease_heartbeat_s: float
    reads_need_token: bool


class _State(BaseModel):
    depth_m: float
    pitch_rad: float
    roll_rad: float
    yaw_rad: float
    x_m: float
    y_m: float
    depth_rate_mps: float
    pitch_rate_radps: float


class _Truth(_State):
    thrust_n: list[float] = Field(description="Actual force of each thruster [N] (lagged)")


class _Reference(BaseModel):
    depth_m: float
    pitch_rad: float
    depth_rate_mps: float
    pitch_rate_radps: float
    target_depth_m: float | None = Field(description="Where the held depth is heading (null: axis manual)")
    target_pitch_rad: float | None


class _Applied(BaseModel):
    tau_z_n: float
    tau_theta_nm: float


class _TrajectoryProgress(BaseModel):
    id: str
    name: str
    phase: Literal["transition", "running", "finished"]
    elapsed_s: float
    duration_s: float
    started_t_s: float | None


class TelemetryFrame(BaseModel):
    """One control period, as sent on /ws/telemetry and by GET /api/state (``dropped`` on the WebSocket only)."""

    t: float = Field(description="Vehicle time [s]")
    wall: float = Field(description="Wall clock (Unix seconds)")
    seq: int
    mode: ModeOut
    controller: str
    state: _State = Field(description="What the controller sees (sensor packet)")
    truth: _Truth | None = Field(description="The simulator's true state (sim backend only)")
    reference: _Reference
    thrust_n: list[float] = Field(description="Commanded force of thrusters 1-6 after saturation [N]; 5, 6 down")
    saturated: list[bool]
    applied: _Applied
    estimates: dict[str, float | None] = Field(description="The controller's internal state")
    trajectory: _TrajectoryProgress | None
    alerts: list[AlertOut] = Field(description="Alerts active now")
    dropped: int | None = Field(None, description="Frames this WebSocket client lost (its queue was full)")
