"""The pre-dive checks: what arming verifies first, by name, each with the pilot's sentence.

ArduSub refuses to arm while a check of its ARMING_CHECK list fails, and says which
("PreArm: ..."). These are this vehicle's, each a setting ``prearm_<name>`` that is ``on``
(a failure refuses the arm), ``warn`` (a failure is shown amber; the arm goes on) or ``off``
(not made). Most are made on the control loop's thread from what it already holds (the
sensor verdicts, the last sample, the disk guard's last reading): a few comparisons, no I/O.
Two need the web side's work (the stability validator, the plan's feasibility): the web side
computes them and hands them to the arm command (:meth:`.supervisor.Supervisor.arm`), so that
nothing heavy ever runs in a control period.

Every result is a :class:`CheckResult`: its state ``pass``, ``warn``, ``fail`` or ``off``, and
the reason in a pilot's words. :func:`judged` turns what a check saw into that state by its
setting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Literal, Mapping

from acrov_core.sensing.sample_check import SensorStatus
from acrov_core.signals import SensorSample

from acrov_server.settings import PREARM_CHECKS, CheckSetting

from .disk_space import DiskReading

__all__ = ["CheckSetting", "CheckState", "CheckResult", "PREARM_CHECKS", "LOOP_CHECKS", "WEB_CHECKS", "judged",
           "LoopInputs", "loop_checks", "failed", "CLOCK_SANE_AFTER_S"]

CheckState = Literal["pass", "warn", "fail", "off"]

#: The checks made on the loop's thread, in the checklist's order.
LOOP_CHECKS = ("sensor_link", "depth_zero", "attitude", "thrusters", "leak", "disk", "clock")
#: The checks the web side computes (they run the validator and the plan's feasibility).
WEB_CHECKS = ("gains", "plan")

#: A wall clock before 2025-01-01 (Unix seconds) is not set: a Pi without a clock battery boots in 1970.
CLOCK_SANE_AFTER_S = 1_735_689_600.0


@dataclass(frozen=True, slots=True)
class CheckResult:
    """One check's outcome: ``name`` (of :data:`PREARM_CHECKS`), its state and the pilot's sentence."""

    name: str
    state: CheckState
    reason: str

    def as_dict(self) -> dict[str, str]:
        return {"name": self.name, "state": self.state, "reason": self.reason}


def judged(name: str, setting: CheckSetting, problem: str | None, fine: str) -> CheckResult:
    """The result of check ``name`` by its setting: ``problem`` (None: it passed, ``fine`` says how)."""
    if setting == "off":
        return CheckResult(name, "off", f"not checked (prearm_{name} = off)")
    if problem is None:
        return CheckResult(name, "pass", fine)
    return CheckResult(name, "fail" if setting == "on" else "warn", problem)


def failed(results: Iterable[CheckResult]) -> list[CheckResult]:
    """The results that refuse the arm."""
    return [r for r in results if r.state == "fail"]


@dataclass(frozen=True, slots=True)
class LoopInputs:
    """What the loop-side checks read, all of it already held by the supervisor.

    Attributes
    ----------
    t_s : float
        Vehicle time now [s].
    status : SensorStatus
        The sample check's verdict on this period's packet.
    last_bad_t_s : float
        Vehicle time of the last packet received invalid, or of the link lost (-inf: neither) [s].
    link_lost : bool
        The sensor failsafe's row is on.
    sample : SensorSample or None
        The last sample the controllers saw (None: no period yet).
    depth_offset_m : float
        What the depth zero subtracts from the sensor's reading [m].
    simulated : bool
        The simulated vehicle (its thrusters always answer).
    power_stage_silent : bool or None
        The power stage stopped confirming thrust (None: the backend cannot tell).
    disk : DiskReading or None
        The disk guard's last reading (None: not recording, or not read yet).
    recording_stopped : bool
        The recording stopped for lack of space.
    wall_s : float
        The wall clock (Unix seconds).
    """

    t_s: float
    status: SensorStatus
    last_bad_t_s: float
    link_lost: bool
    sample: SensorSample | None
    depth_offset_m: float
    simulated: bool
    power_stage_silent: bool | None
    disk: DiskReading | None
    recording_stopped: bool
    wall_s: float


def loop_checks(x: LoopInputs, settings: Mapping[str, CheckSetting], *, link_window_s: float,
                depth_tolerance_m: float, level_rad: float, still_radps: float) -> list[CheckResult]:
    """The loop-side checks of :data:`LOOP_CHECKS`, judged by ``settings`` (name to its setting).

    Parameters
    ----------
    x : LoopInputs
    settings : mapping
        Each check's setting (``on``, ``warn``, ``off``).
    link_window_s : float
        Every packet of this last span of vehicle time must be valid [s].
    depth_tolerance_m : float
        At the surface the depth reads within this of zero [m].
    level_rad : float
        Roll and pitch within this of level [rad].
    still_radps : float
        Roll, pitch and yaw rates within this [rad/s].
    """
    return [
        judged("sensor_link", settings["sensor_link"], _link_problem(x, link_window_s),
               f"valid depth and attitude packets for the last {link_window_s:g} s"),
        judged("depth_zero", settings["depth_zero"], _depth_problem(x, depth_tolerance_m),
               f"the depth reads {_depth_text(x)} (within {depth_tolerance_m * 100:g} cm of the surface)"),
        judged("attitude", settings["attitude"], _attitude_problem(x, level_rad, still_radps),
               "level and still"),
        judged("thrusters", settings["thrusters"], _thruster_problem(x), _thruster_fine(x)),
        judged("leak", settings["leak"], "the leak sensor is wet: recover the vehicle and dry it before the dive"
               if x.status.leak else None, "the leak sensor is dry"),
        _disk_check(x, settings["disk"]),
        judged("clock", settings["clock"], _clock_problem(x.wall_s), "the clock is set"),
    ]


def _link_problem(x: LoopInputs, window_s: float) -> str | None:
    if x.link_lost:
        return "no sensor packet is arriving: check the tether and the sensor board"
    if x.status.received and not (x.status.depth_ok and x.status.attitude_ok):
        reasons = ", ".join(x.status.reasons) or "invalid"
        return f"the sensor packets are not valid ({reasons}): check the sensor board"
    since = x.t_s - x.last_bad_t_s
    if since < window_s:
        return (f"the sensor packets have been valid for only {since:.1f} s: wait {window_s:g} s of valid "
                "packets")
    return None


def _depth_text(x: LoopInputs) -> str:
    if x.sample is None:
        return "nothing yet"
    offset = f" after a zero of {x.depth_offset_m * 100:+.1f} cm" if x.depth_offset_m else ""
    return f"{x.sample.depth_m * 100:.1f} cm{offset}"


def _depth_problem(x: LoopInputs, tolerance_m: float) -> str | None:
    if x.sample is None or not math.isfinite(x.sample.depth_m):
        return "no depth reading yet"
    if abs(x.sample.depth_m) <= tolerance_m:
        return None
    return (f"the depth reads {x.sample.depth_m * 100:.1f} cm, more than {tolerance_m * 100:g} cm from zero: at the "
            "surface, zero it (POST /api/depth/zero, the console's Zero depth)")


def _attitude_problem(x: LoopInputs, level_rad: float, still_radps: float) -> str | None:
    s = x.sample
    if s is None:
        return "no attitude reading yet"
    tilt = max(abs(s.roll_rad), abs(s.pitch_rad))
    if not math.isfinite(tilt) or tilt > level_rad:
        return (f"the vehicle is tilted {math.degrees(tilt):.0f} deg (more than {math.degrees(level_rad):.0f} deg): "
                "level it, or check its trim")
    rate = max(abs(s.roll_rate_radps), abs(s.pitch_rate_radps), abs(s.yaw_rate_radps))
    if not math.isfinite(rate) or rate > still_radps:
        return (f"the vehicle is turning at {math.degrees(rate):.0f} deg/s (more than "
                f"{math.degrees(still_radps):.0f} deg/s): hold it still")
    return None


def _thruster_problem(x: LoopInputs) -> str | None:
    if x.power_stage_silent:
        return "the power stage is not answering: check its power and the tether"
    return None


def _thruster_fine(x: LoopInputs) -> str:
    if x.simulated:
        return "simulated thrusters"
    if x.power_stage_silent is None:
        return "the power stage sends no status: not known"
    return "the power stage answers"


def _disk_check(x: LoopInputs, setting: CheckSetting) -> CheckResult:
    """Below the stop level (recording would stop) a failure; below the warning level only amber."""
    if x.recording_stopped or (x.disk is not None and x.disk.level == "stop"):
        return judged("disk", setting, "the recording stopped, or would stop, for lack of space: free space on "
                      "the data folder's disk, then restart the session", "")
    result = judged("disk", setting, None, _disk_fine(x))
    if x.disk is not None and x.disk.level == "low" and result.state == "pass":
        return CheckResult("disk", "warn", f"only {x.disk.free_bytes / 1e6:.0f} MB free for the recordings: "
                           "delete old recordings (or set retention_days) before a long dive")
    return result


def _disk_fine(x: LoopInputs) -> str:
    if x.disk is None:
        return "not recording" if not x.recording_stopped else "recording"
    return f"{x.disk.free_bytes / 1e9:.1f} GB free for the recordings"


def _clock_problem(wall_s: float) -> str | None:
    if wall_s >= CLOCK_SANE_AFTER_S:
        return None
    import time

    day = time.strftime("%Y-%m-%d", time.gmtime(max(0.0, wall_s)))
    return f"the clock reads {day}: the recordings' dates will be wrong; set the time (NTP, or by hand)"
