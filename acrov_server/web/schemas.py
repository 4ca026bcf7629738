"""The API's request and response bodies (pydantic; SI units, the unit in each field name)."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from acrov_core.assistant.retune import RetuneResult
from acrov_core.controllers.registry import CONTROLLERS
from acrov_core.plant.environment import Arm
from acrov_core.experiments.metrics import RunMetrics
from acrov_core.trajectories import DamScanParams, Envelope, Trajectory

from acrov_server.backends.link import LinkStats
from acrov_server.control.refusals import ErrorCode
from acrov_server.control.telemetry_frame import AlertOut, LeaseState, ModeOut, TelemetryFrame

__all__ = [
    "ModeOut", "ModeIn", "SetpointIn", "SetpointOut", "ManualIn", "ManualOut", "ControllerInfo", "ControllersOut",
    "ControllerSwitchIn", "GainsVerdictOut", "GainsOut", "TrajectoryCreated", "TrajectorySummary",
    "TrajectoryDetail", "TrajectoryStarted", "ImpactEvent", "BuoyancyEvent", "SensorFaultEvent", "SimEvent", "SimEventOut", "SimFaultsCleared", "SensorFaultOut", "SimResetIn",
    "SimResetOut", "LeaseIn", "LeaseOut", "HealthOut", "AlertOut", "AlertRecord", "RunSummary", "RunDetail", "RunSeriesOut",
    "ConfigOut", "AdmissionOut", "AdmissionLimitsOut", "Envelope", "HistoryOut", "TelemetryFrame", "Ok", "DamScanParams", "DamScanIn", "Trajectory", "ErrorOut", "LeaseState",
    "Responses", "refusals", "ControllerName", "GainsDict", "gains_schemas", "gains_component",
]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Unit = Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)]
#: A controller's name: the published schema lists them (as the routes' check refuses the others, with
#: a message that names them).
ControllerName = Annotated[str, Field(min_length=1, max_length=64, json_schema_extra={"enum": list(CONTROLLERS)})]


def _partial_gains(name: str) -> dict[str, Any]:
    schema = CONTROLLERS[name].Gains.model_json_schema()
    schema.pop("required", None)
    return {**schema, "title": f"{name} gains"}


#: Gain changes: a dict, validated by the controller's own gains model (then checked for stability).
#: Its published schema is set per app (:func:`gains_schemas`, from the controllers registered then).
GainsDict = dict[str, Any]


def gains_component(name: str) -> str:
    """The component name of controller ``name``'s gain change: ``l1_ext_pid`` -> ``L1ExtPidGainsChange``."""
    return "".join(part[:1].upper() + part[1:] for part in name.split("_")) + "GainsChange"


def gains_schemas(schema: dict[str, Any], *, patch_paths: tuple[str, ...], switch_component: str) -> None:
    """The gain bodies as the server enforces them, one component per controller (each field optional).

    ``PUT /api/controller`` names the controller: its body is a union tagged by ``name`` (that
    controller's gains only). The gain edits (``patch_paths``) change the *active* controller's
    gains: their body is one of the controllers' gain changes, and the active one decides
    (``GET /api/controllers``: ``active``); another controller's gains are 409 ``other_controller``.
    """
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    refs: dict[str, dict[str, str]] = {}
    variants: dict[str, str] = {}
    for name in CONTROLLERS:
        component = gains_component(name)
        about = (CONTROLLERS[name].Gains.__doc__ or "").strip()
        components[component] = {**_partial_gains(name), "title": component,
                                  "description": f"A partial change of {name}'s gains, each field optional (strict "
                                                 f"JSON: a bool or a string is no number). {about}".strip()}
        refs[name] = {"$ref": f"#/components/schemas/{component}"}
        switch = f"ControllerSwitch{component.removesuffix('GainsChange')}In"
        components[switch] = {
            "title": switch, "type": "object", "additionalProperties": False, "required": ["name"],
            "description": f"Switch to {name}, its current gains changed by ``gains`` (null or left out: as they are)",
            "properties": {"name": {"type": "string", "const": name},
                           "gains": {"anyOf": [refs[name], {"type": "null"}]}}}
        variants[name] = f"#/components/schemas/{switch}"
    described = components[switch_component].get("description", "")
    components[switch_component] = {
        "title": switch_component, "description": described,
        "oneOf": [{"$ref": ref} for ref in variants.values()],
        "discriminator": {"propertyName": "name", "mapping": variants}}
    for path in patch_paths:
        for op in schema["paths"][path].values():
            body = op["requestBody"]["content"]["application/json"]
            body["schema"] = {"title": "GainsChange", "anyOf": list(refs.values()),
                              "description": "A partial change of the active controller's gains (GET "
                                             "/api/controllers: active); another controller's gains are refused "
                                             "(409 other_controller, or ok false in a dry run)"}


class _In(BaseModel):
    """A request body: strict JSON (a bool or a string is no number, a number no bool), no unknown field."""

    model_config = ConfigDict(extra="forbid", strict=True)


class ProblemOut(BaseModel):
    """One problem of a 422: where (the field's path), what (the rule, after the field's name) and its kind."""

    loc: list[str | int]
    msg: str
    type: str


class ErrorOut(BaseModel):
    """Every error answer: the message(s) and a stable code (docs/server.md, "Errors")."""

    detail: str | list[ProblemOut]
    code: ErrorCode = Field(description="Stable across releases: what the client acts on (acrov_server/web/errors.py)")
    checks: list[PrearmCheckOut] | None = Field(None, description="prearm_failed: each failed pre-dive check")


class Ok(BaseModel):
    ok: bool = True
    message: str = ""


Responses = dict[int | str, dict[str, Any]]


def refusals(*, token: bool = False, lease: bool = False, body: bool = False, conflict: str | None = None,
             not_found: str | None = None) -> Responses:
    """A route's documented refusals (its ``responses=``), besides the 422 of its validation.

    ``token``: a write (401 without the token); ``lease``: a command (also 409 while another
    client holds the pilot lease); ``body``: a JSON body (400 when it is not text at all, 413 over
    the body limit); ``conflict``: the route's own 409; ``not_found``: its 404.
    """
    out: Responses = {}
    if body:
        out[400] = {"model": ErrorOut, "description": "The body could not be read as JSON text (not UTF-8)"}
    if token or lease:
        out[401] = {"model": ErrorOut, "description": "No Authorization: Bearer <pilot token>, or another token"}
    if not_found:
        out[404] = {"model": ErrorOut, "description": not_found}
    if conflict or lease:
        held = "another client holds the pilot lease"
        text = f"{conflict}; or {held} (the code says which)" if conflict and lease else conflict or held.capitalize()
        out[409] = {"model": ErrorOut, "description": text}
    if body:
        out[413] = {"model": ErrorOut, "description": "Over this endpoint's body limit (x-body-limit-bytes)"}
    return out


# --- mode, setpoint, manual ----------------------------------------------------------------
_ENTERED_BY = {"trajectory": "'trajectory' is entered by POST /api/trajectories/{id}/start",
               "surface": "'surface' is entered by POST /api/surface", "estop": "'estop' is entered by POST /api/estop"}


_AXIS: dict[str, Any] = {"anyOf": [{"type": "boolean"}, {"type": "null"}]}
_NO_AXIS: dict[str, Any] = {"enum": [False, None], "description": "Not true: 'manual' disengages both axes"}


def _mode_variant(title: str, description: str, active: dict[str, Any], depth: dict[str, Any],
                  pitch: dict[str, Any], *, required: bool = True, **extra: Any) -> dict[str, Any]:
    return {"title": title, "description": description, "type": "object", "additionalProperties": False,
            "properties": {"active": active, "auto_depth": depth, "auto_pitch": pitch},
            **({"required": ["active"]} if required else {}), **extra}


def _mode_schema(schema: dict[str, Any]) -> None:
    """ModeIn as published: the union of the combinations that exist, tagged by ``active``.

    The server refuses the others (422, ``invalid_input``) in every state:
    :func:`acrov_server.control.modes.request_contradiction` is the rule, and
    tests/server/control/test_modes.py checks this schema against it, body by body.
    """
    description = schema.get("description", "")
    schema.clear()
    schema.update({"title": "ModeIn", "description": description, "oneOf": [
        _mode_variant("ModeAxesIn", "Without 'active' (or null): engage (true) or disengage (false) each axis "
                      "given, the others as they are", {"type": "null"}, _AXIS, _AXIS, required=False),
        _mode_variant("ModeManualIn", "Manual: both axes disengaged (and the re-arm after an e-stop)",
                      {"type": "string", "const": "manual"}, _NO_AXIS, _NO_AXIS),
        _mode_variant("ModeAutoIn", "Auto: alone, both axes (or the ones held); else at least one axis true",
                      {"type": "string", "const": "auto"}, _AXIS, _AXIS, anyOf=[
                          {"required": ["auto_depth"], "properties": {"auto_depth": {"const": True}}},
                          {"required": ["auto_pitch"], "properties": {"auto_pitch": {"const": True}}},
                          {"properties": {"auto_depth": {"type": "null"}, "auto_pitch": {"type": "null"}}}]),
    ]})


class ModeIn(_In):
    """A mode change; ``{"active": "manual"}`` disengages both axes (and re-arms after an e-stop)."""

    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra=_mode_schema)

    auto_depth: bool | None = None
    auto_pitch: bool | None = None
    active: Literal["manual", "auto"] | None = Field(None, description="The other states have their own endpoint")

    @field_validator("active", mode="before")
    @classmethod
    def _own_endpoint(cls, value: object) -> object:
        if isinstance(value, str) and value in _ENTERED_BY:
            raise ValueError(_ENTERED_BY[value])
        return value


class SetpointIn(_In):
    """Held references, reached at bounded rate; each one given engages its axis (give one or both).

    The bounds in the published schema are this vehicle's (``GET /api/config``).
    """

    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra={"minProperties": 1})

    depth_m: Finite | None = Field(None, description="Depth of the top of the hull [m], positive down")
    pitch_rad: Finite | None = Field(None, description="Pitch [rad], positive nose-up")

    @model_validator(mode="before")
    @classmethod
    def _numbers_given(cls, data: object) -> object:
        if isinstance(data, dict):
            for name in ("depth_m", "pitch_rad"):
                if name in data and data[name] is None:
                    raise ValueError(f"{name}: must be a number (leave it out to keep that axis as it is)")
        return data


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
    applied: bool = Field(description="False when the input has no effect (then it is not kept)")
    ignored_because: Literal["estop_latched", "not_armed", "waiting_for_neutral"] | None = Field(
        None, description="Why it has no effect: the e-stop is latched, the vehicle is disarmed, or the stick must "
                          "return to neutral first after an arm or a re-arm")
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
    """The controller to switch to and, optionally, changes of its gains (published as a union tagged by ``name``)."""

    name: ControllerName
    gains: GainsDict | None = Field(None, description="Partial gains over the controller's current ones "
                                                          "(strict JSON: a bool or a string is no number)")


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
class DamScanIn(DamScanParams):
    """The dam-scan generator's parameters (strict JSON)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class TrajectoryCreated(BaseModel):
    id: str
    warnings: list[str]
    name: str
    duration_s: float
    points: int
    evicted: list[str] = Field([], description="Plans removed to make room (least recently used first)")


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
    direction: list[Finite] = Field([0.0, 0.0, 1.0], min_length=3, max_length=3,
                                    description="Earth frame; down = +z (x, y, z)")
    lever_arm_m: list[Arm] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3,
                                        description="Point of application, body frame from the centre of buoyancy "
                                                    "(x forward, y starboard, z down) [m]: its moment r x F is applied "
                                                    "(a hand pushing the hull's top: about [0.03, 0, -0.076])")
    delay_s: float = Field(0.0, ge=0, le=3600, allow_inf_nan=False, description="From now, vehicle time [s]")


class BuoyancyEvent(_In):
    kind: Literal["buoyancy"]
    delta_n: float = Field(ge=-5, le=5, allow_inf_nan=False, description="Added buoyancy [N] (scenario 2: +0.2)")
    delay_s: float = Field(0.0, ge=0, le=3600, allow_inf_nan=False)


class SensorFaultEvent(_In):
    """A sensor fault, as the vehicle emulator injects them (docs/failsafes.md: which failsafe each meets)."""

    kind: Literal["sensor_stuck", "sensor_nan", "sensor_range", "depth_fault", "leak", "link_cut"]
    duration_s: float | None = Field(None, gt=0, le=3600, allow_inf_nan=False,
                                     description="Vehicle time [s]; null: until DELETE /api/sim/faults or a reset")
    delay_s: float = Field(0.0, ge=0, le=3600, allow_inf_nan=False, description="From now, vehicle time [s]")


SimEvent = Annotated[Union[ImpactEvent, BuoyancyEvent, SensorFaultEvent], Field(discriminator="kind")]


class SensorFaultOut(BaseModel):
    kind: str
    start_t_s: float = Field(description="Vehicle time it starts [s]")
    duration_s: float | None = Field(description="Vehicle time [s]; null: until cleared")


class SimFaultsCleared(BaseModel):
    cleared: int = Field(description="Sensor faults that were scheduled or active")


class SimEventOut(BaseModel):
    kind: str
    t_s: float = Field(description="Vehicle time it takes effect [s]")


class SimResetIn(_In):
    """A fresh simulated vehicle at t = 0; with ``trajectory_id`` it flies that plan from t = 0 (``acrov run``)."""

    seed: int | None = Field(None, ge=0, description="Sensor-noise seed (default: the current one)")
    controller: ControllerName | None = None
    default_gains: bool = Field(False, description="Use the controller's default gains (as acrov run does)")
    trajectory_id: str | None = None

    @field_validator("seed", mode="before")
    @classmethod
    def _integral_number(cls, value: object) -> object:
        # JSON Schema's "integer" admits 1.0 (a number with a zero fraction): take it as the document says;
        # 1.5, "1" and true stay refused by the strict check that follows.
        if isinstance(value, float) and value.is_integer():
            return int(value)
        return value


class SimResetOut(BaseModel):
    run_id: str | None
    seed: int
    controller: str
    mode: ModeOut


# --- lease ------------------------------------------------------------------------------------
class LeaseIn(_In):
    """Take the lease; send ``X-Lease`` with the id you held to resume it (e.g. after a reload)."""

    client: str = Field(min_length=1, max_length=64, pattern=r"^[\w .:@-]+$")
    force: bool = Field(False, description="Take the lease from its holder")


class LeaseOut(BaseModel):
    lease_id: str
    client: str
    expires_s: float = Field(description="Seconds until expiry without a heartbeat")
    heartbeat_s: float = Field(description="Send a heartbeat at least this often [s]")
    resumed: bool = Field(False, description="The lease presented in X-Lease was resumed")


# --- reads ------------------------------------------------------------------------------------
class MavlinkPeerOut(BaseModel):
    name: str = Field(description="The ground station's address")
    signed: bool = Field(description="It has sent a message signed with the pilot token's key")
    lease: bool = Field(description="It holds the pilot lease")
    retried: dict[int, int] = Field(default_factory=dict, description="Commands (MAV_CMD) it re-sent, and how "
                                    "often: it did not get our answer in time")


class MavlinkEndpointOut(BaseModel):
    """One ``--mavlink`` endpoint: where it listens or sends, its ground stations and what it dropped."""

    url: str
    local: str = Field(description="The local address of its socket, host:port")
    peers: list[MavlinkPeerOut]
    bytes_in: int
    bytes_parsed: int
    messages_in: int
    bad_data: int = Field(description="Inputs that did not start with MAVLink (skipped to the next start byte)")
    dropped_over_budget: int = Field(description="Inputs dropped or held back: a peer or the endpoint over its "
                                                 "byte budget")
    dropped_peers: int = Field(description="Peers refused or evicted: not the udpout target, or more than the "
                                           "endpoint admits")
    dropped_out: int = Field(description="Outgoing messages dropped (send buffer full or the send failed)")
    unsigned_writes: int = Field(description="Commands ignored because they were not signed")
    bad_signatures: int = Field(description="Messages whose signature did not verify")
    retried_commands: int = Field(0, description="Commands a ground station re-sent (COMMAND_LONG confirmation > 0)")


class AdmissionLimitsOut(BaseModel):
    """The bounds on connections, sockets and requests in flight (docs/server.md, "Admission")."""

    connections_per_source: int = Field(description="Open connections from one address")
    connections_total: int = Field(description="Open connections from every address")
    header_timeout_s: float = Field(description="A request's headers complete within this long of the connection "
                                                "opening (or its previous answer), else it is closed [s]")
    token_requests_per_source: int = Field(description="Requests with the pilot token in flight from one address "
                                                       "(E-STOP never refused)")
    anon_requests_per_source: int = Field(description="Requests without the token in flight from one address")
    anon_requests_total: int = Field(description="Requests without the token in flight from every address")
    page_requests_per_source: int = Field(description="Reads of the console's files (GET/HEAD outside /api/) in "
                                                      "flight from one address")
    page_requests_total: int = Field(description="Reads of the console's files in flight from every address")
    anon_sockets_per_source: int = Field(description="Telemetry sockets without the token from one address")
    anon_sockets_total: int = Field(description="Telemetry sockets without the token from every address")
    socket_commands_in_flight: int = Field(description="Commands in flight on one WebSocket (E-STOP never counted)")


class AdmissionOut(BaseModel):
    limits: AdmissionLimitsOut
    connections: int = Field(description="Open connections now")
    sources: int = Field(description="Addresses with an open connection now")
    token_requests: int = Field(description="Requests with the token in flight now")
    anon_requests: int = Field(description="Requests without the token in flight now")
    page_requests: int = Field(description="Reads of the console's files in flight now")
    anon_sockets: int = Field(description="Telemetry sockets without the token open now")
    refused: dict[str, int] = Field(description="Connections, requests and sockets refused (or closed: "
                                                "header_timeout) since the start, by the bound")


class HealthOut(BaseModel):
    status: Literal["ok", "stalled"] = Field(description="'stalled': the control loop is not running")
    instance_id: str = Field(description="New at each server start")
    backend: str
    armed: bool
    t_s: float
    steps: int
    overruns: int
    period_s: float
    time_scale: float
    jitter_p50_ms: float | None
    jitter_p99_ms: float | None
    gap_p99_ms: float | None = Field(description="p99 of the time between period starts over the window [ms]")
    gap_max_ms: float | None = Field(description="Longest time between period starts over the window [ms]")
    tick_p99_ms: float | None
    estop_latency_ms: float | None = Field(description="Last E-STOP: request received to the first period with "
                                                       "zero thrust [ms]")
    estops: int
    loop_priority: str | None = Field(description="What the OS granted the loop's thread ('SCHED_RR 10', "
                                                  "'nice -10'), null when it could not be raised")
    clients: int
    commands_waiting: int
    offload_pending: int
    refused: dict[str, int] = Field(description="Requests refused before their body was read, by HTTP status")
    trajectory_bytes: int = Field(description="Memory the stored plans use [bytes]")
    run_id: str | None
    pilot_inputs: int = Field(description="Pilot inputs (POST /api/manual) received since the start, from every "
                                          "client: its change over time is the input rate")
    link: LinkStats | None = Field(None, description="The hardware link's statistics after the last period (null "
                                                     "on the sim backend)")
    link_latency_p50_ms: float | None = Field(None, description="Hardware backend: sensor packet's arrival to the "
                                                                "thrust datagram computed from it, p50 over the window "
                                                                "[ms]")
    link_latency_p99_ms: float | None = Field(None, description="The same, p99 [ms]")
    link_latency_max_ms: float | None = Field(None, description="The same, the longest [ms]")
    mavlink: list[MavlinkEndpointOut] = Field(default_factory=list, description="The MAVLink endpoints "
                                                                                  "(empty without --mavlink)")
    camera: dict[str, Any] | None = Field(None, description="The camera's reader and recorder (null without "
                                                            "--camera-url): state streaming/late/lost/connecting, "
                                                            "frames, last_frame_age_s, latency_p50_ms, ...")
    admission: AdmissionOut | None = Field(None, description="Bounds per source address and pool, and what they "
                                                             "refused")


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
    metrics: RunMetrics | None = Field(None, description="The Table 8.3 metrics (docs/metrics.md)")
    metrics_error: str | None = None


class RunSeriesOut(BaseModel):
    """A recorded run's time series for the console's replay, oldest first, evenly thinned (null: not recorded)."""

    id: str
    rows: int = Field(description="Rows of the run in the window, before thinning")
    t_s: list[float] = Field(description="Vehicle time [s], as recorded")
    depth_m: list[float | None] = Field(description="Depth the controller saw [m]")
    reference_depth_m: list[float | None]
    pitch_rad: list[float | None] = Field(description="Pitch the controller saw [rad]")
    reference_pitch_rad: list[float | None]
    roll_rad: list[float | None] = Field(description="Roll the controller saw [rad] (null in old recordings)")
    yaw_rad: list[float | None] = Field(description="Yaw the controller saw [rad] (null in old recordings)")
    thrust5_n: list[float | None] = Field(description="Commanded force of the front vertical thrusters [N]: thruster 5 "
                                               "on the AC-ROV, the front ones' sum on a vehicle with more")
    thrust6_n: list[float | None] = Field(description="Commanded force of the rear vertical thrusters [N]: thruster 6 on "
                                               "the AC-ROV, the rear ones' sum on a vehicle with more")
    saturated5: list[bool]
    saturated6: list[bool]


class FailsafesOut(BaseModel):
    """The failsafe matrix's settings (docs/failsafes.md); ArduSub's parameter names where it has them."""

    fs_pilot_input: str = Field(description="FS_PILOT_INPUT: disabled, warn, hold or disarm")
    fs_pilot_timeout_s: float = Field(description="FS_PILOT_TIMEOUT [s]")
    fs_gcs_enable: str = Field(description="FS_GCS_ENABLE: disabled, warn, hold, surface or disarm")
    fs_gcs_timeout_s: float = Field(description="FS_GCS_TIMEOUT [s] (the lease heartbeat's timeout)")
    fs_sensor_timeout_s: float = Field(description="No valid sensor packet this long: disarm [s]")
    fs_depth_enable: str = Field(description="warn or manual (auto depth off)")
    fs_depth_stuck_s: float
    fs_leak_enable: str = Field(description="FS_LEAK_ENABLE: disabled, warn or surface")
    fs_lockup_s: float
    fs_saturation_s: float
    fs_power_stage_timeout_s: float = Field(description="The power stage silent this long: alert [s]")


PrearmState = Literal["pass", "warn", "fail", "off"]
PrearmSetting = Literal["on", "warn", "off"]


class PrearmCheckOut(BaseModel):
    """One pre-dive check: its name, its state now and the reason in a pilot's words."""

    name: str = Field(description="sensor_link, depth_zero, attitude, thrusters, leak, gains, plan, disk or clock")
    state: PrearmState = Field(description="pass (green), warn (amber: shown, the arm goes on), fail (red: "
                                           "refuses the arm) or off (not checked)")
    reason: str


class PrearmOut(BaseModel):
    """``GET /api/prearm``: every pre-dive check now, and whether arming would pass them."""

    ok: bool = Field(description="No check fails: POST /api/arm would pass them")
    armed: bool
    checks: list[PrearmCheckOut]
    depth_offset_m: float = Field(description="What the depth zero subtracts from the sensor's depth [m]")
    force_allowed: bool = Field(description="A forced arm (POST /api/arm?force=true) exists: the simulator only")


class PrearmSettingsOut(BaseModel):
    """The pre-dive checks' settings (docs/server.md, "Pre-dive checks")."""

    checks: dict[str, PrearmSetting] = Field(description="Each check's setting by its name (prearm_<name>)")
    link_window_s: float = Field(description="Every sensor packet of this last span valid [s]")
    depth_tolerance_m: float = Field(description="The depth at the surface within this of zero [m]")
    depth_zero_max_m: float = Field(description="Largest offset POST /api/depth/zero takes [m]")
    level_rad: float = Field(description="Roll and pitch within this of level [rad]")
    still_radps: float = Field(description="Body rates within this [rad/s]")


class RetuneJobOut(BaseModel):
    """A run's retune (``POST``/``GET /api/runs/{id}/retune``): running, done with its report, or refused."""

    run_id: str
    controller: str = Field(description="The controller the gains are designed for")
    state: Literal["running", "done", "refused"]
    result: RetuneResult | None = Field(description="The report, once done (nothing applied)")
    problems: list[str] = Field(description="Why it was refused, one line each (a recording with nothing to "
                                            "identify, a design that failed)")


class AdviceSettingsOut(BaseModel):
    """The advisor's thresholds (docs/server.md, "Advice while flying"; the settings ``advice_*``)."""

    payload_g: float = Field(description="A payload or buoyancy change advised from this many grams [g]")
    window_s: float = Field(description="The heave balance's window, vehicle time [s]")
    reserve_fraction: float = Field(description="A vertical thruster's reserve under this fraction of its limit...")
    reserve_s: float = Field(description="...for this long is advised, vehicle time [s]")
    noise_factor: float = Field(description="The depth's noise advised beyond this many times the datasheet's")
    depth_noise_m: float = Field(description="The depth sensor's datasheet noise, standard deviation [m]")
    depth_drift_mps: float = Field(description="The depth sensor's datasheet drift at rest: a faster drift is "
                                               "advised [m/s]")


class AdviceOut(BaseModel):
    """One piece of advice while flying (docs/server.md, "Advice while flying")."""

    code: Literal["payload", "thrust_reserve", "oscillation", "sensor_quality", "depth_drift"]
    message: str = Field(description="What it means and what to do, in a pilot's words")
    t_s: float = Field(description="Vehicle time when it was raised or last changed [s]")
    evidence: dict[str, Any] = Field(description="The numbers and series behind it (SI units in each key)")
    plot: list[list[float]] = Field(description="The evidence's series to plot, [t_s, "
                                    "value] pairs: the payload's W - B windows [N], the oscillating axis' error "
                                    "[m or rad] (empty: nothing to plot)")
    action: dict[str, Any] | None = Field(description="kind gains (changes: a partial gain edit), or kind hint")


class DepthZeroOut(BaseModel):
    depth_offset_m: float = Field(description="The offset now subtracted from the sensor's depth [m]")


class ThrusterOut(BaseModel):
    """One thruster as the plant file names it: the console's bar and its limit marks."""

    name: str = Field(description="The plant file's name of the thruster (its [[thrusters.units]] entry)")
    limit_forward_n: float = Field(description="Largest positive force [N]")
    limit_reverse_n: float = Field(description="Largest negative force [N] (a negative number)")
    group: Literal["front", "rear"] | None = Field(
        description="The vertical group whose sum the history's thrust5_n (front) or thrust6_n (rear) holds; "
                    "null: not a vertical thruster")


class ConfigOut(BaseModel):
    backend: str
    scenario: str
    rate_hz: float
    period_s: float
    time_scale: float
    thruster_limit_n: float = Field(description="The largest thruster limit [N]")
    thrusters: list[ThrusterOut] = Field(description="Each thruster, in the order of the frames' thrust_n")
    l1_m: float
    l2_m: float
    # A list, not a tuple: a tuple's ``prefixItems`` is more than schemathesis 4 and most client generators read.
    hull_m: list[float] = Field(min_length=3, max_length=3, description="Length, width, height [m]")
    pool_depth_m: float
    depth_min_m: float
    depth_max_m: float
    pitch_max_rad: float
    depth_rate_limit_mps: float
    pitch_rate_limit_radps: float
    controllers: list[str]
    controller: str
    viser_url: str | None
    camera_url: str | None = Field(description="The camera's MJPEG stream the console shows under its HUD "
                                               "(null: none configured)")
    telemetry_default_hz: float
    stale_input_s: float
    heartbeat_timeout_s: float
    lease_expiry_s: float
    lease_heartbeat_s: float
    reads_need_token: bool
    armed: bool
    trajectory_budget_bytes: int
    failsafes: FailsafesOut
    prearm: PrearmSettingsOut
    advice: AdviceSettingsOut
    envelope: Envelope = Field(description="What the vertical thrusters allow (steady rates, pitch) and the depth "
                                           "limits: the bounds of the console's forms")
    history_s: float = Field(description="Vehicle time GET /api/history keeps [s]")


class HistoryOut(BaseModel):
    """The recent flight, oldest first, one entry per kept period in each column (a target's null: axis manual;
    a measurement's null: invalid that period, a gap on the charts)."""

    instance_id: str = Field(description="The server instance these samples belong to")
    t_s: list[float] = Field(description="Vehicle time [s]")
    depth_m: list[float | None] = Field(description="Measured depth [m]; null where the measurement was invalid")
    reference_depth_m: list[float]
    target_depth_m: list[float | None]
    pitch_rad: list[float | None] = Field(description="Measured pitch [rad]; null where the attitude was invalid")
    reference_pitch_rad: list[float]
    target_pitch_rad: list[float | None]
    thrust5_n: list[float] = Field(description="Commanded force of the front vertical thrusters [N]: thruster 5 "
                                               "on the AC-ROV, the front ones' sum on a vehicle with more")
    thrust6_n: list[float] = Field(description="Commanded force of the rear vertical thrusters [N]: thruster 6 on "
                                               "the AC-ROV, the rear ones' sum on a vehicle with more")
