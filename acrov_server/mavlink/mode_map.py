"""Our modes as ArduSub's custom modes (HEARTBEAT.custom_mode, SET_MODE, MAV_CMD_DO_SET_MODE), both ways.

=============================== ================= ==========================================
our mode                         ArduSub mode      a ground station asking for it gets
=============================== ================= ==========================================
manual                           MANUAL (19)       PUT /api/mode {"active": "manual"}
                                                   (the re-arm while the e-stop is latched)
auto, pitch only                 STABILIZE (0)     PUT /api/mode {"active": "auto",
                                                   "auto_depth": false, "auto_pitch": true}
auto, depth (with or without     ALT_HOLD (2)      PUT /api/mode {"active": "auto"} (both
pitch); the hold a failsafe                        axes); during a trajectory: its stop
makes
the same, after GUIDED was asked GUIDED (4)        as ALT_HOLD (targets are taken in any mode)
trajectory                       AUTO (3)          the scenario's plan is started
surface                          SURFACE (9)       POST /api/surface
estop                            MANUAL (19),      (none: E-STOP is MAV_CMD_DO_FLIGHTTERMINATION
                                 disarmed,         or the E-STOP button)
                                 MAV_STATE_EMERGENCY
=============================== ================= ==========================================
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from acrov_server.control.modes import Active, Mode

__all__ = ["SubMode", "ModeRequest", "custom_mode_of", "request_for", "MODE_NAMES"]


class SubMode(IntEnum):
    """ArduSub's custom mode numbers (those we answer to; the others are UNSUPPORTED)."""

    STABILIZE = 0
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    SURFACE = 9
    MANUAL = 19


#: Every ArduSub mode by number, ours or not (for the messages that name them).
MODE_NAMES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE", 9: "SURFACE",
              16: "POSHOLD", 19: "MANUAL"}


@dataclass(frozen=True, slots=True)
class ModeRequest:
    """What asking for an ArduSub mode does here (one of the supervisor's own transitions)."""

    kind: str  # "manual", "stabilize", "hold", "trajectory", "surface"
    mode: SubMode


_REQUESTS = {SubMode.MANUAL: "manual", SubMode.STABILIZE: "stabilize", SubMode.ALT_HOLD: "hold",
             SubMode.GUIDED: "hold", SubMode.AUTO: "trajectory", SubMode.SURFACE: "surface"}


def request_for(custom_mode: int) -> ModeRequest | None:
    """The transition an ArduSub custom mode asks for; None for one we do not fly (UNSUPPORTED)."""
    try:
        mode = SubMode(int(custom_mode))
    except ValueError:
        return None
    return ModeRequest(_REQUESTS[mode], mode)


def custom_mode_of(mode: Mode, *, guided: bool = False) -> SubMode:
    """The ArduSub mode a ground station is shown for ``mode`` (``guided``: GUIDED was the last asked)."""
    active = mode.active
    if active is Active.vehicle:  # the vehicle's own mode flies (the ardusub backend)
        # ALT_HOLD or STABILIZE handed to it, or a mode it took by itself (its failsafe's SURFACE);
        # one we have no number for here shows as STABILIZE (the vehicle stabilises in all of them).
        return SubMode.__members__.get((mode.vehicle_mode or "").upper(), SubMode.STABILIZE)
    if active is Active.trajectory:
        return SubMode.AUTO
    if active is Active.surface:
        return SubMode.SURFACE
    if active is Active.auto:
        if mode.auto_depth:
            return SubMode.GUIDED if guided and mode.auto_pitch else SubMode.ALT_HOLD
        return SubMode.STABILIZE
    return SubMode.MANUAL  # manual and estop (which shows as disarmed and in emergency)
