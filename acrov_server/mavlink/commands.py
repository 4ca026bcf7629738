"""What a ground station may command, each through the same supervisor methods as the REST API.

Every write here ends in :meth:`Runtime.command` (the control loop's bounded command queue)
with the very call a REST route makes, so the same checks apply in the same order: the
pilot lease (held by the ground station like any client), the armed state, the e-stop latch,
the envelope, the gain validator (in a worker process, as ``PATCH /api/controller/gains``).
A refusal becomes a MAV_RESULT (:func:`result_of`) and the refusal's own message.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, TypeVar

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from acrov_core.errors import UserError

from acrov_server.control.lease import LeaseConflict
from ..backends import NotSupported
from acrov_server.control.refusals import Busy, GainRefused, InputError, Refusal as VehicleRefusal
from acrov_server.control.modes import Active, ModeConflict, ModeRequestError
from acrov_server.control.pilot_input import Ignored, PilotCommand
from acrov_server.control.supervisor import GainsStamp, Supervisor
from .mode_map import MODE_NAMES, SubMode, request_for
from .params import ParamError, ParamSpec, find_owner, gain_specs
from .transport import Peer

from .vehicle_runtime import SCENARIO_TRAJECTORY_ID, VehicleRuntime

__all__ = ["Refusal", "Unsupported", "result_of", "VehicleCommands", "pilot_command", "depth_from_local",
           "depth_from_global", "pitch_from_attitude", "BUTTONS", "LOCAL_IGNORE_REQUIRED", "ATTITUDE_RULE"]

T = TypeVar("T")


class Unsupported(Exception):
    """What this vehicle does not do (MAV_RESULT_UNSUPPORTED)."""


class Refusal(ValueError):
    """A message whose fields this vehicle cannot act on (MAV_RESULT_DENIED); the message says which."""


def result_of(exc: BaseException) -> int:
    """The MAV_RESULT of a refusal: TEMPORARILY_REJECTED for "not now", DENIED for "never so", UNSUPPORTED."""
    if isinstance(exc, (Unsupported, NotSupported)):
        return int(mavlink2.MAV_RESULT_UNSUPPORTED)
    if isinstance(exc, (LeaseConflict, ModeConflict, Busy)):
        return int(mavlink2.MAV_RESULT_TEMPORARILY_REJECTED)
    if isinstance(exc, VehicleRefusal):  # Conflict: not armed, stick not neutral, sensor failed, gains changed
        return int(mavlink2.MAV_RESULT_TEMPORARILY_REJECTED)
    if isinstance(exc, (InputError, ModeRequestError, GainRefused, UserError, Refusal, ParamError)):
        return int(mavlink2.MAV_RESULT_DENIED)
    return int(mavlink2.MAV_RESULT_FAILED)


# --- MANUAL_CONTROL ------------------------------------------------------------------------------
_INVALID = 0x7FFF  # INT16_MAX: the axis is not given

#: Buttons of MANUAL_CONTROL (bit -> action), acted on when pressed (not while held).
BUTTONS = {0: "manual", 1: "hold", 2: "stabilize", 3: "surface", 4: "disarm", 6: "arm", 7: "estop"}


def _axis(value: int, scale: float, centre: float = 0.0) -> float:
    if value == _INVALID:
        return 0.0
    return max(-1.0, min(1.0, (value - centre) / scale))


def pilot_command(msg: Any, *, stamp: float) -> PilotCommand:
    """MANUAL_CONTROL as the stick's input: x surge, y sway, z 500-centred throttle (up = ascend), r yaw, s pitch.

    Heave is positive down, so heave = (500 - z) / 500; pitch comes from the MAVLink 2
    extension ``s`` when bit 0 of ``enabled_extensions`` says it is there.
    """
    pitch = 0.0
    if getattr(msg, "enabled_extensions", 0) & 1:
        pitch = _axis(getattr(msg, "s", 0), 1000.0)
    z = msg.z if msg.z != _INVALID else 500
    return PilotCommand(heave=max(-1.0, min(1.0, (500.0 - z) / 500.0)), pitch=pitch,
                        surge=_axis(msg.x, 1000.0), sway=_axis(msg.y, 1000.0), yaw=_axis(msg.r, 1000.0), stamp=stamp)


# --- targets -------------------------------------------------------------------------------------
_X, _Y, _Z, _VX, _VY, _VZ, _AX, _AY, _AZ, _YAW, _YAW_RATE = 1, 2, 4, 8, 16, 32, 64, 128, 256, 1024, 2048
#: SET_POSITION_TARGET_*: these bits must all be set (ignored), and Z_IGNORE (4) clear.
LOCAL_IGNORE_REQUIRED = _X | _Y | _VX | _VY | _VZ | _AX | _AY | _AZ | _YAW | _YAW_RATE
_FIELD_BITS = {"x/lat": _X, "y/lon": _Y, "vx": _VX, "vy": _VY, "vz": _VZ, "afx": _AX, "afy": _AY, "afz": _AZ,
               "yaw": _YAW, "yaw_rate": _YAW_RATE}


def _position_mask(type_mask: int, what: str) -> None:
    if type_mask & _Z:
        raise Refusal(f"{what}: type_mask ignores z; this vehicle takes the depth only (z used, everything "
                      f"else ignored: type_mask {LOCAL_IGNORE_REQUIRED})")
    used = [name for name, bit in _FIELD_BITS.items() if not type_mask & bit]
    if used:
        raise Refusal(f"{what}: this vehicle holds depth and pitch only; set the ignore bits of "
                      f"{', '.join(used)} (type_mask {LOCAL_IGNORE_REQUIRED})")


def depth_from_local(msg: Any) -> float:
    """SET_POSITION_TARGET_LOCAL_NED: the depth [m] is z (NED, positive down, 0 at the surface)."""
    if msg.coordinate_frame != mavlink2.MAV_FRAME_LOCAL_NED:
        raise Refusal(f"SET_POSITION_TARGET_LOCAL_NED: coordinate_frame {msg.coordinate_frame} is not "
                      f"MAV_FRAME_LOCAL_NED ({mavlink2.MAV_FRAME_LOCAL_NED})")
    _position_mask(msg.type_mask, "SET_POSITION_TARGET_LOCAL_NED")
    return _finite(msg.z, "SET_POSITION_TARGET_LOCAL_NED z")


_RELATIVE_FRAMES = (mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


def depth_from_global(msg: Any) -> float:
    """SET_POSITION_TARGET_GLOBAL_INT: the depth [m] is minus ``alt`` (relative to the surface)."""
    if msg.coordinate_frame not in _RELATIVE_FRAMES:
        raise Refusal(f"SET_POSITION_TARGET_GLOBAL_INT: coordinate_frame {msg.coordinate_frame} is not "
                      "MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT) (3 or 6): the altitude must be relative to the surface")
    _position_mask(msg.type_mask, "SET_POSITION_TARGET_GLOBAL_INT")
    return -_finite(msg.alt, "SET_POSITION_TARGET_GLOBAL_INT alt")


_ROLL_RATE, _PITCH_RATE, _YAW_RATE_B, _THROTTLE, _ATTITUDE = 1, 2, 4, 64, 128
#: SET_ATTITUDE_TARGET: the attitude used, the three body rates and the throttle ignored.
ATTITUDE_RULE = _ROLL_RATE | _PITCH_RATE | _YAW_RATE_B | _THROTTLE


def pitch_from_attitude(msg: Any) -> float:
    """SET_ATTITUDE_TARGET: the pitch [rad] of the quaternion ``q`` (w, x, y, z); its roll and yaw are not flown."""
    mask = msg.type_mask
    if mask & _ATTITUDE:
        raise Refusal("SET_ATTITUDE_TARGET: type_mask ignores the attitude; this vehicle takes its pitch")
    if mask & ATTITUDE_RULE != ATTITUDE_RULE:
        raise Refusal("SET_ATTITUDE_TARGET: set the ignore bits of the body rates and the throttle "
                      f"(type_mask {ATTITUDE_RULE}): this vehicle holds a pitch angle only")
    w, x, y, z = (float(v) for v in msg.q)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(norm) or abs(norm - 1.0) > 0.1:
        raise Refusal(f"SET_ATTITUDE_TARGET: q is not a unit quaternion (norm {norm:g})")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))


def _finite(value: float, what: str) -> float:
    if not math.isfinite(value):
        raise Refusal(f"{what}: {value} is not a finite number")
    return float(value)


# --- the commands --------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ParamAnswer:
    """What a PARAM_SET leaves: the parameter's value now, and the validator's warnings."""

    value: Any
    warnings: list[str]


class VehicleCommands:
    """The writes of one server, as the REST routes make them (every method may raise a refusal)."""

    def __init__(self, runtime: VehicleRuntime) -> None:
        self.runtime = runtime

    async def _apply(self, apply: Callable[[Supervisor], T]) -> T:
        return await self.runtime.command(apply)

    async def ensure_lease(self, peer: Peer) -> None:
        """``peer`` holds the pilot lease (taken now if nobody does); LeaseConflict if another client does."""
        leases = self.runtime.leases
        held = leases.lease
        if held is not None and peer.lease_id is not None and held.lease_id == peer.lease_id:
            leases.check(peer.lease_id)
            return
        lease, resumed = leases.acquire(peer.name, lease_id=peer.lease_id)
        peer.lease_id = lease.lease_id
        name = peer.name

        def note(s: Supervisor) -> None:
            s.alerts.clear("lease_expired")
            s.record("lease", client=name, force=False, resumed=resumed)

        await self._apply(note)

    def beat(self, peer: Peer) -> None:
        """A signed message from the lease holder counts as its heartbeat (as a REST write does)."""
        if peer.lease_id is None:
            return
        held = self.runtime.leases.lease
        if held is None or held.lease_id != peer.lease_id:
            peer.lease_id = None  # expired or taken over: the next command takes it again, if free
            return
        try:
            self.runtime.leases.check(peer.lease_id)
        except LeaseConflict:
            peer.lease_id = None

    def release(self, peer: Peer) -> None:
        if peer.lease_id is not None:
            try:
                self.runtime.leases.release(peer.lease_id)
            except LeaseConflict:
                pass
            peer.lease_id = None

    def estop(self) -> None:
        """E-STOP: the flag the loop reads every period (needs the key, never the lease)."""
        self.runtime.estop(time.monotonic())

    async def mark(self, peer: Peer) -> None:
        """MAV_CMD_IMAGE_START_CAPTURE: a mark (the camera's frame, the telemetry); moves nothing, needs no lease."""
        await self.runtime.marks.create(note=f"from {peer.name} (MAVLink IMAGE_START_CAPTURE)", severity="info",
                                        source="mavlink")

    async def arm(self, peer: Peer, arm: bool, *, force: bool = False) -> None:
        """Arm after the pre-dive checks (as ``POST /api/arm``; ``force``: the simulator only), or disarm."""
        await self.ensure_lease(peer)
        if arm:
            await self.runtime.arm(force=force)
        else:
            await self._apply(lambda s: s.disarm())

    async def set_mode(self, peer: Peer, custom_mode: int) -> None:
        request = request_for(custom_mode)
        if request is None:
            name = MODE_NAMES.get(int(custom_mode), f"custom mode {int(custom_mode)}")
            raise Unsupported(f"{name} is not flown here (MANUAL, STABILIZE, ALT_HOLD, GUIDED, AUTO, SURFACE are)")
        await self.ensure_lease(peer)
        kind = request.kind
        if kind == "manual":
            await self._apply(lambda s: s.set_mode(active=Active.manual, auto_depth=None, auto_pitch=None))
        elif kind == "stabilize":
            await self._apply(lambda s: s.set_mode(active=Active.auto, auto_depth=False, auto_pitch=True))
        elif kind == "hold":
            await self._apply(_hold)
        elif kind == "surface":
            await self._apply(lambda s: s.surface())
        else:
            await self._start_plan()
        peer.guided = request.mode is SubMode.GUIDED

    async def _start_plan(self) -> None:
        if self.runtime.snapshot.mode.active is Active.trajectory:
            return  # already flying one: AUTO again changes nothing
        plan = await self.runtime.prepare(SCENARIO_TRAJECTORY_ID)
        if plan is None:
            raise Unsupported("AUTO flies the scenario's plan, and this server has none")
        await self._apply(lambda s: s.start_trajectory(plan))

    async def manual(self, peer: Peer, cmd: PilotCommand) -> Ignored | None:
        await self.ensure_lease(peer)
        return await self._apply(lambda s: s.manual(cmd))

    async def setpoint(self, peer: Peer, *, depth_m: float | None = None, pitch_rad: float | None = None) -> None:
        await self.ensure_lease(peer)
        await self._apply(lambda s: s.set_setpoint(depth_m=depth_m, pitch_rad=pitch_rad))

    async def set_param(self, peer: Peer, spec: ParamSpec, value: float) -> ParamAnswer:
        """PARAM_SET of a gain of the active controller: decoded, validated in a worker, applied; or refused."""
        if spec.read_only:
            if spec.why_read_only:
                raise Refusal(f"{spec.name} is read-only: {spec.why_read_only}")
            raise Refusal(f"{spec.name} is read-only here: it is the server's setting {spec.field} "
                          f"(ACROV_{spec.field.upper()} at start)")
        changes = {spec.field: spec.decode(value)}
        await self.ensure_lease(peer)
        runtime = self.runtime
        snap = runtime.snapshot
        checked = GainsStamp(snap.controller, snap.gains)
        from acrov_server.jobs.work import check_gains, sendable_controller

        verdict = await runtime.offload.run(check_gains, sendable_controller(snap.controller), snap.gains, changes,
                                            runtime.config.controller_context())
        if not verdict.ok:
            raise GainRefused(verdict.errors, verdict.warnings)
        await self._apply(lambda s: s.apply_gains(changes, checked=checked, warnings=verdict.warnings))
        return ParamAnswer(verdict.gains.get(spec.field, changes[spec.field]), verdict.warnings)


def _hold(s: Supervisor) -> object:
    """ALT_HOLD / GUIDED: hold both axes; during a plan, its stop (which holds where it is)."""
    if s.mode.active is Active.trajectory:
        return s.stop_trajectory()
    return s.set_mode(active=Active.auto, auto_depth=True, auto_pitch=True)


def unknown_param_text(name: str, active: str) -> str:
    owner = find_owner(name)
    if owner is not None and owner != active:
        return f"{name} is a gain of {owner}; the active controller is {active} (its gains: {gain_specs(active)[0].name}...)"
    return f"no parameter {name!r} (docs/mavlink.md lists them)"
