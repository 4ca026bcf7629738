"""The vehicle's arming checks as ArduPilot names them: ARMING_CHECK and SYS_STATUS' pre-arm bit.

The supervisor refuses to arm (:meth:`acrov_server.control.supervisor.Supervisor.arm`) while the
e-stop is latched, while no valid sensor packet arrives, and while the pilot's stick is
deflected. None of them can be turned off, so ARMING_CHECK is 1, ArduPilot's "all" (every
check this vehicle has runs; ArduSub also keeps 1 on a vehicle without GPS or compass, whose
checks do not apply). A ground station that reads 0 says "Arming checks disabled".

:data:`ARMING_CHECKS` is the registry: each check has the supervisor's refusal code, the
ARMING_CHECK bit that stands for it (MAVProxy's ``arm check`` names), whether it is enabled
and how the published frame shows it failing (None: the frame does not show it, the check
is made at the moment of arming). Named pre-arm checks that can be switched off add entries
with their own ``enabled``; :func:`arming_check_value` then reports the bit mask of those
enabled instead of 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from acrov_server.control.telemetry_frame import TelemetryFrame

__all__ = ["ArmingCheck", "ARMING_CHECKS", "ARMING_ALL", "ARMING_BITS", "arming_check_value", "prearm_failing"]

#: ArduPilot's ARMING_CHECK bits (AP_Arming::ArmingChecks), the ones the checks below stand for.
ARMING_ALL = 1
ARMING_BITS = {"baro": 1 << 1, "ins": 1 << 4, "rc": 1 << 6, "system": 1 << 13}


@dataclass(frozen=True, slots=True)
class ArmingCheck:
    """One check the supervisor makes before it arms."""

    code: str  # the refusal's code (ApiError.code) when it fails
    bits: int  # the ARMING_CHECK bits that stand for it
    what: str  # what it checks, for the docs and the pre-arm text
    failing: Callable[[TelemetryFrame], bool] | None = None  # None: not visible in the frame
    enabled: Callable[[], bool] = lambda: True  # today's checks cannot be turned off


def _latched(frame: TelemetryFrame) -> bool:
    return frame.mode.active.value == "estop"


def _link_lost(frame: TelemetryFrame) -> bool:
    return any(a.code == "sensor_link_lost" for a in frame.alerts)


#: The supervisor's arming checks, in the order it makes them.
ARMING_CHECKS: tuple[ArmingCheck, ...] = (
    ArmingCheck("estop_latched", ARMING_BITS["system"], "the e-stop is not latched (MANUAL re-arms)", _latched),
    ArmingCheck("sensor_link_lost", ARMING_BITS["baro"] | ARMING_BITS["ins"],
                "valid sensor packets arrive (depth and attitude; FS_SENSOR_TMO)", _link_lost),
    ArmingCheck("input_not_neutral", ARMING_BITS["rc"], "the pilot's stick is neutral (a stale input counts as "
                "neutral)"),
)


def arming_check_value(checks: tuple[ArmingCheck, ...] = ARMING_CHECKS) -> int:
    """ARMING_CHECK: 1 when every check runs, else the bits of those that do (0: none)."""
    enabled = [c for c in checks if c.enabled()]
    if enabled and len(enabled) == len(checks):
        return ARMING_ALL
    mask = 0
    for check in enabled:
        mask |= check.bits
    return mask


def prearm_failing(frame: TelemetryFrame, checks: tuple[ArmingCheck, ...] = ARMING_CHECKS) -> list[ArmingCheck]:
    """The enabled checks the frame shows failing (an armed vehicle has passed them: none)."""
    if frame.armed:
        return []
    return [c for c in checks if c.enabled() and c.failing is not None and c.failing(frame)]
