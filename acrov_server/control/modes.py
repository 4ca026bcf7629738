"""The vehicle's modes as one state machine (the table below), free of I/O so it is unit-tested alone.

=========== ===================================== ============================ ==========================
state       what drives depth / pitch             entered by                   left by
=========== ===================================== ============================ ==========================
manual      pilot heave and pitch                 start, PUT /api/mode         any engage
auto        auto_depth / auto_pitch per axis      PUT /api/mode, setpoint      disengage, trajectory,
                                                                               surface, e-stop
trajectory  the uploaded plan (both axes)         POST .../start               stop, surface, e-stop
surface     controlled ascent, then thrust off    POST /api/surface            PUT /api/mode
vehicle     the vehicle's own mode (ArduSub's     PUT /api/mode; the vehicle   any other state
            ALT_HOLD, STABILIZE, or one it took   changing mode by itself
            by itself), the sticks passed to it   (followed, not fought)
estop       all thrusters zero, latched           POST /api/estop (any state)  PUT {"active": "manual"}
=========== ===================================== ============================ ==========================

``vehicle`` exists on a backend whose vehicle has modes of its own (:data:`VEHICLE_MODES`, the
ardusub backend); the controller drives no axis there, and the axes it drives next start from the
vehicle's state and thrust at the switch (bumpless, as every engage).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

__all__ = ["Active", "Mode", "ModeConflict", "ModeRequestError", "ModeMachine", "VEHICLE_MODES", "axes_driven",
           "latched", "request_contradiction"]

#: The vehicle's own modes a pilot may hand the vehicle to (ArduSub's, by our name).
VEHICLE_MODES = ("alt_hold", "stabilize")


class Active(str, Enum):
    manual = "manual"
    auto = "auto"
    trajectory = "trajectory"
    surface = "surface"
    vehicle = "vehicle"
    estop = "estop"


@dataclass(frozen=True, slots=True)
class Mode:
    active: Active = Active.manual
    auto_depth: bool = False
    auto_pitch: bool = False
    #: In ``vehicle``: which of :data:`VEHICLE_MODES` flies, or the mode the vehicle took by itself
    #: (:meth:`ModeMachine.follow_vehicle`); None in every other state.
    vehicle_mode: str | None = None

    def as_dict(self) -> dict[str, object]:
        return {"auto_depth": self.auto_depth, "auto_pitch": self.auto_pitch, "active": self.active.value,
                "vehicle_mode": self.vehicle_mode}


MANUAL = Mode()
ESTOP = Mode(Active.estop)
BOTH = (True, True)


class ModeConflict(Exception):
    """The request is valid but not in this state (HTTP 409); the message says the way out, ``code`` why."""

    def __init__(self, message: str, code: str = "conflict") -> None:
        super().__init__(message)
        self.code = code


def request_contradiction(active: Active | None, auto_depth: bool | None, auto_pitch: bool | None,
                          vehicle_mode: str | None = None) -> str | None:
    """Why a PUT /api/mode request contradicts itself in every state (None: it does not).

    The combinations that exist (what the published ``ModeIn`` schema admits, a test checks
    they agree): without ``active``, any subset of the axes; ``"manual"`` with no axis true;
    ``"auto"`` alone (both axes, or those held) or with at least one axis true. ``"auto"`` with
    an axis false and the other not given would depend on what is held: send the axis alone
    (``{"auto_depth": false}`` disengages depth and keeps pitch as it is).
    """
    if active is Active.vehicle and vehicle_mode is None:
        return f"'vehicle' needs vehicle_mode, one of {', '.join(VEHICLE_MODES)}"
    if vehicle_mode is not None and active is not Active.vehicle:
        return "vehicle_mode goes with {\"active\": \"vehicle\"}"
    if active is Active.vehicle and (auto_depth or auto_pitch):
        return "'vehicle' hands both axes to the vehicle: do not also set auto_depth/auto_pitch true"
    if vehicle_mode is not None and vehicle_mode not in VEHICLE_MODES:
        return f"vehicle_mode: '{vehicle_mode}' is not one of {', '.join(VEHICLE_MODES)}"
    if active is Active.manual and (auto_depth or auto_pitch):
        return "'manual' disengages both axes: do not also set auto_depth/auto_pitch true"
    if active is Active.auto and not (auto_depth or auto_pitch) and (auto_depth is not None or auto_pitch is not None):
        return ("'auto' needs at least one of auto_depth, auto_pitch true (or neither given: both axes); to "
                "disengage one axis, send it alone without 'active', e.g. {\"auto_depth\": false}")
    return None


class ModeRequestError(ValueError):
    """The request contradicts itself (HTTP 422)."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


_LATCHED = 'e-stop is latched: re-arm first with PUT /api/mode {"active": "manual"}'
_RUNNING = "a trajectory is running: POST /api/trajectories/stop first (or POST /api/surface, POST /api/estop)"
_SURFACING = "surfacing: leave the surface mode first with PUT /api/mode"


def latched() -> ModeConflict:
    return ModeConflict(_LATCHED, "estop_latched")
_ENTERED_BY = {
    Active.trajectory: "'trajectory' is entered by POST /api/trajectories/{id}/start",
    Active.surface: "'surface' is entered by POST /api/surface",
    Active.estop: "'estop' is entered by POST /api/estop",
}


class ModeMachine:
    """Holds the mode; each method is one transition and returns the new mode or raises."""

    def __init__(self) -> None:
        self.mode: Mode = MANUAL

    def put(self, *, active: Active | None = None, auto_depth: bool | None = None,
            auto_pitch: bool | None = None, vehicle_mode: str | None = None) -> Mode:
        """PUT /api/mode with any subset of the fields."""
        cur = self.mode
        if active in _ENTERED_BY:
            raise ModeRequestError("active", _ENTERED_BY[active])
        if active is None and auto_depth is None and auto_pitch is None and vehicle_mode is None:
            return cur
        contradiction = request_contradiction(active, auto_depth, auto_pitch, vehicle_mode)
        if contradiction is not None:
            raise ModeRequestError("vehicle_mode" if "vehicle_mode" in contradiction else "active", contradiction)
        if cur.active is Active.estop:
            if active is not Active.manual:
                raise latched()
            return self._set(MANUAL)
        if cur.active is Active.trajectory:
            raise ModeConflict(_RUNNING, "trajectory_running")
        if active is Active.manual:
            return self._set(MANUAL)
        if active is Active.vehicle:
            return self._set(Mode(Active.vehicle, vehicle_mode=vehicle_mode))
        held = cur.active is Active.auto
        depth = cur.auto_depth if held else False
        pitch = cur.auto_pitch if held else False
        depth = depth if auto_depth is None else auto_depth
        pitch = pitch if auto_pitch is None else auto_pitch
        if active is Active.auto and auto_depth is None and auto_pitch is None and not (depth or pitch):
            depth = pitch = True  # "auto" alone engages both axes
        return self._set(Mode(Active.auto, depth, pitch) if depth or pitch else MANUAL)

    def setpoint(self, *, depth: bool, pitch: bool) -> Mode:
        """PUT /api/setpoint engages the axes it names (and keeps the others as they are)."""
        cur = self.mode
        self._refuse_in(cur, surface=True)
        held = cur.active is Active.auto
        return self._set(Mode(Active.auto, depth or (held and cur.auto_depth), pitch or (held and cur.auto_pitch)))

    def start_trajectory(self) -> Mode:
        if self.mode.active is Active.estop:
            raise latched()
        return self._set(Mode(Active.trajectory, *BOTH))

    def stop_trajectory(self) -> Mode:
        """Stop the plan and hold where it is (both axes auto)."""
        if self.mode.active is not Active.trajectory:
            raise ModeConflict(f"no trajectory is running (mode is '{self.mode.active.value}')", "no_trajectory")
        return self._set(Mode(Active.auto, *BOTH))

    def surface(self) -> Mode:
        if self.mode.active is Active.estop:
            raise latched()
        return self._set(Mode(Active.surface, *BOTH))

    def estop(self) -> Mode:
        return self._set(ESTOP)

    def follow_vehicle(self, vehicle_mode: str) -> Mode:
        """The vehicle entered ``vehicle_mode`` by itself (its failsafe, a button on its side): it flies.

        From any state but e-stop (which stays: the vehicle is disarmed there); ``vehicle_mode`` may
        be one a pilot cannot ask for (ArduSub's SURFACE), as the vehicle chose it.
        """
        if self.mode.active is Active.estop:
            return self.mode
        return self._set(Mode(Active.vehicle, vehicle_mode=vehicle_mode))

    def failsafe(self, *, depth: bool, pitch: bool) -> Mode:
        """A failsafe's forced change (from any state but e-stop): these axes auto, the others manual."""
        if self.mode.active is Active.estop:
            return self.mode
        return self._set(Mode(Active.auto, depth, pitch) if depth or pitch else MANUAL)

    def _refuse_in(self, cur: Mode, *, surface: bool) -> None:
        if cur.active is Active.estop:
            raise latched()
        if cur.active is Active.trajectory:
            raise ModeConflict(_RUNNING, "trajectory_running")
        if surface and cur.active is Active.surface:
            raise ModeConflict(_SURFACING, "surfacing")

    def _set(self, mode: Mode) -> Mode:
        self.mode = mode
        return mode


def axes_driven(mode: Mode) -> tuple[bool, bool]:
    """Which axes (depth, pitch) the controller drives in ``mode``."""
    if mode.active in (Active.trajectory, Active.surface):
        return BOTH
    if mode.active is Active.auto:
        return mode.auto_depth, mode.auto_pitch
    return False, False
