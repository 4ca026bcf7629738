"""The vehicle's arming checks as ArduPilot names them: ARMING_CHECK and SYS_STATUS' pre-arm bit.

The supervisor refuses to arm (:meth:`acrov_server.control.supervisor.Supervisor.arm`) while the
e-stop is latched, while no valid sensor packet arrives, and while the pilot's stick is
deflected. None of them can be turned off. A ground station that reads an ARMING_CHECK of 0
says "Arming checks disabled".

The pre-dive checks (:mod:`acrov_server.control.prearm`) add theirs, each standing for
ArduPilot's category of it (:data:`PREARM_BITS`). A bit is a category: it is set while a check of
that category refuses an arm (the supervisor's, or a pre-dive check set ``on``; ``warn`` and ``off``
refuse nothing). ARMING_CHECK is 1 while every category this vehicle has is set, as ArduSub keeps 1
on a vehicle without a compass; else the mask of those set, as ArduPilot reads a mask without bit 0
(a ground station then says "Arming checks disabled", which is true: a category is not checked).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

from acrov_server.control.telemetry_frame import TelemetryFrame
from acrov_server.settings import PREARM_CHECKS, CheckSetting, Settings

__all__ = ["ArmingCheck", "ARMING_CHECKS", "ARMING_ALL", "ARMING_BITS", "PREARM_BITS", "arming_check_value",
           "default_prearm", "prearm_failing"]

#: ArduPilot's ARMING_CHECK bits (AP_Arming::ArmingChecks), the ones the checks below stand for.
ARMING_ALL = 1
ARMING_BITS = {"baro": 1 << 1, "ins": 1 << 4, "parameters": 1 << 5, "rc": 1 << 6, "logging": 1 << 10,
               "system": 1 << 13, "mission": 1 << 14}

#: Each pre-dive check's ARMING_CHECK bits: the ArduPilot category that checks the same thing (the
#: depth sensor is the barometer; the attitude the INS; the gains the parameters; the plan the mission;
#: the recording's space the logging; the thrusters' power stage, the leak and the clock the system).
PREARM_BITS: dict[str, int] = {
    "sensor_link": ARMING_BITS["baro"] | ARMING_BITS["ins"], "depth_zero": ARMING_BITS["baro"],
    "attitude": ARMING_BITS["ins"], "thrusters": ARMING_BITS["system"], "leak": ARMING_BITS["system"],
    "gains": ARMING_BITS["parameters"], "plan": ARMING_BITS["mission"], "disk": ARMING_BITS["logging"],
    "clock": ARMING_BITS["system"]}
assert set(PREARM_BITS) == set(PREARM_CHECKS)  # every pre-dive check has its bits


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


def default_prearm() -> dict[str, CheckSetting]:
    """Each pre-dive check's default setting (``prearm_<name>``'s), by name."""
    return {name: Settings.model_fields[f"prearm_{name}"].default for name in PREARM_CHECKS}


def arming_check_value(checks: tuple[ArmingCheck, ...] = ARMING_CHECKS,
                       prearm: Mapping[str, CheckSetting] | None = None) -> int:
    """ARMING_CHECK: 1 while every category of check refuses an arm, else the bits of those that do (0: none).

    ``checks`` are the supervisor's; ``prearm`` the pre-dive checks' settings by name (None: the
    supervisor's alone). Only a pre-dive check set ``on`` refuses an arm.
    """
    present = set_bits = 0
    for check in checks:
        present |= check.bits
        if check.enabled():
            set_bits |= check.bits
    for name, setting in (prearm or {}).items():
        present |= PREARM_BITS[name]
        if setting == "on":
            set_bits |= PREARM_BITS[name]
    return ARMING_ALL if set_bits and set_bits == present else set_bits


def prearm_failing(frame: TelemetryFrame, checks: tuple[ArmingCheck, ...] = ARMING_CHECKS) -> list[ArmingCheck]:
    """The enabled checks the frame shows failing (an armed vehicle has passed them: none)."""
    if frame.armed:
        return []
    return [c for c in checks if c.enabled() and c.failing is not None and c.failing(frame)]
