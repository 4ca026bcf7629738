"""The telemetry frame: one typed model of one control period, built once by the control loop.

The WebSocket, ``GET /api/state``, the 3D scene, the headless client and the console all read
this one model (its JSON Schema is in the OpenAPI document). The loop builds it with
``model_construct`` (no validation: every value comes from the loop itself), so a frame costs
tens of microseconds; it is immutable once published.
"""

from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from acrov_core.jsonable import jsonable
from acrov_core.signals import Reference
from acrov_core.closed_loop.simulation import Frame

from acrov_server.backends.link import LinkStats
from .modes import Active, Mode

__all__ = ["TelemetryFrame", "ModeOut", "ModeChangeOut", "LeaseState", "AlertOut", "MeasurementValidity", "ValidityOut",
           "build_frame", "encode_frame"]


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True)


class ModeOut(_Frozen):
    auto_depth: bool
    auto_pitch: bool
    active: Active
    armed: bool = Field(True, description="False: thrusters zero whatever the mode (POST /api/arm)")
    vehicle_mode: str | None = Field(None, description="In 'vehicle': the vehicle's own mode that flies (alt_hold, "
                                                       "stabilize handed to it, or a mode it took by itself, e.g. "
                                                       "surface: ArduSub's mode names, lower case); null otherwise")


class ModeChangeOut(ModeOut):
    """``PUT /api/mode``'s answer: the mode, and at a re-arm what was changed while the E-STOP was latched."""

    changed_while_latched: list[str] = Field(default_factory=list, description=(
        "At a re-arm (from estop to manual): the edits made while the E-STOP was latched, which fly from now "
        "on (controller switches, gain changes and reverts), oldest first; empty otherwise"))


class LeaseState(_Frozen):
    client: str = Field(description="Who holds the pilot lease")
    since_s: float = Field(description="Held for this long [s]")
    expires_s: float = Field(description="Expires in this long without a heartbeat [s]")


class AlertOut(_Frozen):
    code: str
    severity: Literal["info", "warning", "critical"]
    message: str
    since: float


class _Kinematics(_Frozen):
    depth_m: float
    pitch_rad: float
    roll_rad: float
    yaw_rad: float
    x_m: float
    y_m: float
    depth_rate_mps: float
    pitch_rate_radps: float


class StateOut(_Kinematics):
    """The sensor packet the controller saw this period (recorded whole: ``acrov recording rerun`` replays it)."""

    roll_rate_radps: float = Field(description="Roll's Euler-angle rate [rad/s]")
    yaw_rate_radps: float = Field(description="Yaw's Euler-angle rate [rad/s]")
    valid: bool = Field(description="False: no usable packet this period, the values repeat the last good ones")


class TruthOut(_Kinematics):
    thrust_n: list[float] = Field(description="Actual force of each thruster [N] (lagged)")


class ReferenceOut(_Frozen):
    depth_m: float
    pitch_rad: float
    depth_rate_mps: float
    pitch_rate_radps: float
    depth_acc_mps2: float = Field(description="The reference's depth acceleration (feed-forward) [m/s^2]")
    pitch_acc_radps2: float = Field(description="The reference's pitch acceleration (feed-forward) [rad/s^2]")
    target_depth_m: float | None = Field(description="Where the held depth is heading (null: axis manual)")
    target_pitch_rad: float | None


class WrenchOut(_Frozen):
    tau_z_n: float
    tau_theta_nm: float


class MeasurementValidity(_Frozen):
    """Whether one measurement of this frame is live, and how old its last valid sample is."""

    valid: bool = Field(description="False: the value shown is the last valid one (or zero), not a measurement")
    age_s: float = Field(description="Vehicle time since the last valid sample [s] (0 while valid)")
    reason: str | None = Field(description="Why it is invalid (a sample check's reason: missing, depth_fault, "
                                           "depth_stuck, attitude_out_of_range...; sensor_link_lost, "
                                           "power_stage_silent), null while valid")


class ValidityOut(_Frozen):
    """Per measurement of the frame: valid or not, and since when (the sample check, the link, the failsafes)."""

    sensor_link: bool = Field(description="False: the sensor failsafe's timeout passed without a valid packet "
                                          "(the vehicle was disarmed: NO SENSOR LINK)")
    depth: MeasurementValidity = Field(description="state.depth_m and state.depth_rate_mps")
    attitude: MeasurementValidity = Field(description="state.pitch_rad, roll_rad, yaw_rad")
    rates: MeasurementValidity = Field(description="state.pitch_rate_radps, roll_rate_radps, yaw_rate_radps")
    thrust: MeasurementValidity = Field(description="thrust_n as the vehicle's thrust (invalid: the commands may "
                                                    "not reach the power stage)")


class TrajectoryProgress(_Frozen):
    id: str
    name: str
    phase: Literal["transition", "running", "finished"]
    elapsed_s: float
    duration_s: float
    started_t_s: float | None


class TelemetryFrame(_Frozen):
    """One control period, as sent on /ws/telemetry and by GET /api/state (``dropped`` on the WebSocket only)."""

    t: float = Field(description="Vehicle time [s]")
    wall: float = Field(description="Wall clock when the period ran (Unix seconds)")
    seq: int = Field(description="Period number since the server started (never reset)")
    instance_id: str = Field(description="New at each server start (the run id is renewed by a reset)")
    mode: ModeOut
    armed: bool = Field(description="False: thrusters zero whatever the mode")
    lease: LeaseState | None = Field(description="The pilot lease, or null when nobody holds it")
    controller: str
    state: StateOut = Field(description="What the controller sees (sensor packet)")
    truth: TruthOut | None = Field(description="The simulator's true state (sim backend only)")
    reference: ReferenceOut
    thrust_n: list[float] = Field(description="Commanded force of thrusters 1-6 after saturation [N]; 5, 6 down")
    saturated: list[bool]
    commanded: WrenchOut = Field(description="The controller's (or the stick's) wrench before allocation and "
                                             "saturation")
    applied: WrenchOut
    estimates: dict[str, float | None] = Field(description="The controller's internal state")
    trajectory: TrajectoryProgress | None
    alerts: list[AlertOut] = Field(description="Alerts active now")
    link: LinkStats | None = Field(None, description="The hardware link's statistics (null on the sim backend)")
    validity: ValidityOut | None = Field(None, description="Per measurement: valid or not, and the age of its last "
                                                           "valid sample (null only from a server without it)")
    dropped: int | None = Field(None, description="Frames this WebSocket client skipped (queue full or older "
                                                  "than the age limit)")


def build_frame(f: Frame, *, wall: float, seq: int, instance_id: str, mode: Mode, armed: bool,
                lease: LeaseState | None, controller: str, simulated: bool, targets: tuple[float | None, float | None],
                trajectory: dict[str, Any] | None, alerts: list[dict[str, Any]],
                link: LinkStats | None = None, validity: ValidityOut | None = None) -> TelemetryFrame:
    """The frame of one period from the core's :class:`~acrov_core.closed_loop.simulation.Frame` and the supervisor's state."""
    s, r = f.sample, f.reference
    return TelemetryFrame.model_construct(
        t=f.t_s, wall=wall, seq=seq, instance_id=instance_id,
        mode=ModeOut.model_construct(auto_depth=mode.auto_depth, auto_pitch=mode.auto_pitch, active=mode.active,
                                     armed=armed, vehicle_mode=mode.vehicle_mode),
        armed=armed, lease=lease, controller=controller,
        state=StateOut.model_construct(depth_m=s.depth_m, pitch_rad=s.pitch_rad, roll_rad=s.roll_rad,
                                       yaw_rad=s.yaw_rad, x_m=s.x_m, y_m=s.y_m, depth_rate_mps=s.depth_rate_mps,
                                       pitch_rate_radps=s.pitch_rate_radps, roll_rate_radps=s.roll_rate_radps,
                                       yaw_rate_radps=s.yaw_rate_radps, valid=s.valid),
        truth=_truth(f) if simulated else None,
        reference=_reference(r, targets),
        thrust_n=f.allocation.thrust_n.tolist(), saturated=f.allocation.saturated.tolist(),
        commanded=WrenchOut.model_construct(tau_z_n=f.wrench.tau_z_n, tau_theta_nm=f.wrench.tau_theta_nm),
        applied=WrenchOut.model_construct(tau_z_n=f.applied.tau_z_n, tau_theta_nm=f.applied.tau_theta_nm),
        estimates=dict(f.internals),
        trajectory=None if trajectory is None else TrajectoryProgress.model_construct(**trajectory),
        alerts=[AlertOut.model_construct(**a) for a in alerts], link=link, validity=validity, dropped=None)


def _truth(f: Frame) -> TruthOut:
    tr = f.truth
    return TruthOut.model_construct(depth_m=tr.depth_m, pitch_rad=float(tr.eta[4]), roll_rad=float(tr.eta[3]),
                                    yaw_rad=float(tr.eta[5]), x_m=float(tr.eta[0]), y_m=float(tr.eta[1]),
                                    depth_rate_mps=tr.depth_rate_mps, pitch_rate_radps=tr.pitch_rate_radps,
                                    thrust_n=[float(x) for x in f.thrust_n])


def _reference(r: Reference, targets: tuple[float | None, float | None]) -> ReferenceOut:
    return ReferenceOut.model_construct(depth_m=r.depth_m, pitch_rad=r.pitch_rad, depth_rate_mps=r.depth_rate_mps,
                                        pitch_rate_radps=r.pitch_rate_radps, depth_acc_mps2=r.depth_acc_mps2,
                                        pitch_acc_radps2=r.pitch_acc_radps2, target_depth_m=targets[0],
                                        target_pitch_rad=targets[1])


def encode_frame(frame: TelemetryFrame) -> str:
    """Strict JSON of the frame without ``dropped`` and without the closing brace (each client appends its own).

    NaN and infinities (an estimate not yet initialised) become null.
    """
    data = frame.model_dump(mode="json", exclude={"dropped"})
    try:
        text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    except ValueError:
        text = json.dumps(jsonable(data), allow_nan=False, separators=(",", ":"))
    return text[:-1]
