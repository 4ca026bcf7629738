"""The failsafe matrix, row by row, period by period (no threads, no wall clock): each trigger's
alert, its action as the next periods show it, its record, and the way back."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from acrov_server.control.refusals import Conflict, PrearmRefused
from acrov_server.control.modes import Active
from acrov_server.web.runtime import Runtime
from acrov_server.control.supervisor import Supervisor

from acrov_core.sensing.sensor_faults import SensorFault, SensorFaultKind

from ..conftest import settings_for
from .test_supervisor import Clock, at_depth, fly, stick, vertical


def make(tmp_path: Path, **settings: Any) -> Supervisor:
    s = Runtime(settings_for(tmp_path, **settings)).supervisor
    s.clock = Clock()
    s.leases._clock = s.clock  # the lease's heartbeat ages on the same test clock
    return s


@pytest.fixture
def sup(tmp_path: Path) -> Supervisor:
    return make(tmp_path, record=False)


def fault(s: Supervisor, kind: str, duration_s: float | None = None) -> None:
    s.add_sensor_fault(SensorFault(SensorFaultKind(kind), s.t_s, duration_s))


def codes(s: Supervisor) -> set[str]:
    return {a["code"] for a in s.alerts.active()}


def test_a_cut_sensor_link_disarms_after_the_timeout_and_rearms_once_back(sup: Supervisor) -> None:
    at_depth(sup)
    fault(sup, "link_cut", duration_s=3.0)
    fly(sup, 4)  # 0.4 s without a packet: not yet
    assert sup.armed and "sensor_link_lost" not in codes(sup)
    frames = fly(sup, 3)
    assert not sup.armed and "sensor_link_lost" in codes(sup)
    assert all(f == 0.0 for f in vertical(frames[-1]))
    alert = next(a for a in sup.alerts.active() if a["code"] == "sensor_link_lost")
    assert alert["severity"] == "critical" and "re-arm once the link is back" in alert["message"]
    with pytest.raises(PrearmRefused) as refused:
        sup.arm()
    assert refused.value.code == "prearm_failed" and [c["name"] for c in refused.value.checks] == ["sensor_link"]
    fly(sup, 30)  # the cut is over
    assert "sensor_link_lost" not in codes(sup)
    sup.manual(PilotNeutral(sup))
    with pytest.raises(PrearmRefused) as young:  # valid again, but not yet for prearm_link_window_s
        sup.arm()
    assert "valid for only" in young.value.checks[0]["reason"]
    fly(sup, 20)
    assert sup.arm().armed


def PilotNeutral(s: Supervisor):  # noqa: N802 - reads as a value
    from acrov_server.control.pilot_input import PilotCommand
    return PilotCommand(stamp=s.clock())


def test_a_failed_depth_sensor_hands_the_heave_back_and_keeps_auto_pitch(sup: Supervisor) -> None:
    sup.set_mode(active=Active.auto, auto_depth=True, auto_pitch=True)
    at_depth(sup)
    fault(sup, "depth_fault")
    frames = fly(sup, 3)
    assert sup.mode.active is Active.auto and not sup.mode.auto_depth and sup.mode.auto_pitch
    assert all(math.isfinite(f.state.depth_m) and f.state.depth_m < 1.0 for f in frames)
    alert = next(a for a in sup.alerts.active() if a["code"] == "depth_sensor")
    assert "depth_fault" in alert["message"] and alert["severity"] == "critical"
    for refused in (lambda: sup.set_setpoint(depth_m=0.4, pitch_rad=None),
                    lambda: sup.set_mode(active=None, auto_depth=True, auto_pitch=None),
                    lambda: sup.surface()):
        with pytest.raises(Conflict) as err:
            refused()
        assert err.value.code == "depth_sensor_failed"
    assert sup.mode.active is Active.auto and not sup.mode.auto_depth  # the refusals changed nothing
    sup.set_mode(active=Active.auto, auto_depth=None, auto_pitch=None)  # engages no depth: accepted
    assert sup.mode.auto_pitch and not sup.mode.auto_depth
    fly(sup, 20)
    assert sup.armed and "sensor_link_lost" not in codes(sup)  # the attitude still comes: flyable by hand
    sup.clear_sensor_faults()
    fly(sup, 2)
    assert "depth_sensor" not in codes(sup)
    sup.set_setpoint(depth_m=0.4, pitch_rad=None)  # auto depth may engage again
    assert sup.mode.auto_depth


@pytest.mark.parametrize(("kind", "reason"), [("sensor_nan", "depth_nonfinite"),
                                              ("sensor_range", "depth_out_of_range")])
def test_a_board_that_sends_nonsense_fails_the_depth_at_once_then_the_link(sup: Supervisor, kind: str,
                                                                          reason: str) -> None:
    """As over the link (the emulator's faults): NaN or impossible values on every channel."""
    at_depth(sup)
    fault(sup, kind)
    frames = fly(sup, 2)
    assert not sup.mode.auto_depth and "depth_sensor" in codes(sup)
    assert reason in next(a for a in sup.alerts.active() if a["code"] == "depth_sensor")["message"]
    assert all(math.isfinite(f.state.depth_m) and abs(f.state.pitch_rad) < 1.0 for f in frames)  # held, not sent on
    fly(sup, 5)
    assert not sup.armed and "sensor_link_lost" in codes(sup)  # no usable attitude for 0.5 s either


def test_a_stuck_depth_disengages_after_two_seconds(sup: Supervisor) -> None:
    at_depth(sup)
    fault(sup, "sensor_stuck")
    fly(sup, 18)
    assert sup.mode.auto_depth and "depth_sensor" not in codes(sup)
    fly(sup, 4)
    assert not sup.mode.auto_depth and "depth_sensor" in codes(sup)
    assert "depth_stuck" in next(a for a in sup.alerts.active() if a["code"] == "depth_sensor")["message"]


def test_a_leak_surfaces_by_default(sup: Supervisor) -> None:
    at_depth(sup)
    fault(sup, "leak")
    fly(sup, 2)
    assert sup.mode.active is Active.surface and "leak" in codes(sup)
    depth = fly(sup, 150)[-1].state.depth_m
    assert depth < 0.1  # on its way up


def test_a_leak_only_warns_when_set_to(tmp_path: Path) -> None:
    s = make(tmp_path, record=False, fs_leak_enable="warn")
    at_depth(s)
    fault(s, "leak")
    fly(s, 2)
    assert s.mode.active is Active.auto and "leak" in codes(s)


def test_a_deflected_stick_that_goes_silent_is_neutral_then_holds(sup: Supervisor) -> None:
    stick(sup, heave=1.0)
    fly(sup, 6)  # 0.6 s: stale, so neutral
    assert any(a["code"] == "input_stale" for a in sup.alerts.active())
    assert sup.mode.active is Active.manual
    fly(sup, 20)  # 2.6 s since the input
    assert sup.mode.active is Active.manual and "fs_pilot_input" not in codes(sup)
    fly(sup, 6)  # past FS_PILOT_TIMEOUT = 3 s
    assert sup.mode.active is Active.auto and sup.mode.auto_depth and sup.mode.auto_pitch  # type: ignore[comparison-overlap]  # mypy keeps the narrowing to manual across fly(), which changes the mode
    assert "fs_pilot_input" in codes(sup) and sup.armed
    stick(sup)  # the pilot is back: the alert clears
    fly(sup, 1)
    assert "fs_pilot_input" not in codes(sup)


def test_a_stick_released_to_neutral_is_no_failsafe(sup: Supervisor) -> None:
    stick(sup, heave=1.0)
    fly(sup, 2)
    stick(sup)
    fly(sup, 60)
    assert sup.mode.active is Active.manual and "fs_pilot_input" not in codes(sup)


def test_the_pilot_input_failsafe_may_disarm(tmp_path: Path) -> None:
    s = make(tmp_path, record=False, fs_pilot_input="disarm")
    stick(s, pitch=0.5)
    fly(s, 32)
    assert not s.armed and "fs_pilot_input" in codes(s)


@pytest.mark.parametrize(("setting", "active", "armed"), [("hold", Active.auto, True),
                                                          ("surface", Active.surface, True),
                                                          ("disarm", Active.manual, False),
                                                          ("warn", Active.manual, True)])
def test_a_lost_ground_station_heartbeat_does_what_fs_gcs_enable_says(tmp_path: Path, setting: str,
                                                                        active: Active, armed: bool) -> None:
    s = make(tmp_path, record=False, fs_gcs_enable=setting)
    s.leases.acquire("pilot-console")
    fly(s, 49)
    assert s.mode.active is Active.manual and s.armed
    fly(s, 3)  # past the 5 s heartbeat timeout
    assert "heartbeat_lost" in codes(s)
    assert s.mode.active is active and s.armed is armed


def test_full_manual_input_at_the_limit_is_what_the_pilot_asked_for(sup: Supervisor) -> None:
    for _ in range(60):
        stick(sup, heave=1.0)
        fly(sup, 1)
    assert "saturation" not in codes(sup) and "saturation_sustained" not in codes(sup)


def test_a_thruster_at_its_limit_for_five_seconds_says_what_to_do(sup: Supervisor) -> None:
    sup.set_mode(active=None, auto_depth=None, auto_pitch=True)  # a controller drives the pitch
    for _ in range(45):
        stick(sup, heave=1.0)
        fly(sup, 1)
    assert "saturation" in codes(sup) and "saturation_sustained" not in codes(sup)
    for _ in range(10):
        stick(sup, heave=1.0)
        fly(sup, 1)
    alert = next(a for a in sup.alerts.active() if a["code"] == "saturation_sustained")
    assert "shallower target" in alert["message"]
    stick(sup)
    fly(sup, 3)
    assert "saturation_sustained" not in codes(sup)


def test_a_loop_stall_raises_loop_lockup_on_recovery(sup: Supervisor) -> None:
    sup.note_overrun(1.5)
    assert "loop_lockup" not in codes(sup)
    sup.note_overrun(2.4)
    alert = next(a for a in sup.alerts.active() if a["code"] == "loop_lockup")
    assert alert["severity"] == "critical" and "2.4 s" in alert["message"]


def test_every_trigger_is_recorded_with_its_action(tmp_path: Path) -> None:
    s = make(tmp_path)
    s.recorder = Runtime(settings_for(tmp_path / "r")).new_recorder(s)
    assert s.recorder is not None
    at_depth(s)
    fault(s, "link_cut", duration_s=1.0)
    fly(s, 30)
    s.recorder.close()
    events = [json.loads(line) for line in (s.recorder.path / "events.jsonl").read_text().splitlines()]
    kinds = [(e["kind"], e.get("code"), e.get("action")) for e in events]
    assert ("sensor_fault", None, None) in kinds
    assert kinds.index(("failsafe", "sensor_link_lost", "disarm")) < kinds.index(
        ("failsafe_clear", "sensor_link_lost", None))
    assert ("alert", "sensor_link_lost", None) in kinds


def test_a_latch_reports_each_edge_once() -> None:
    from acrov_server.control.failsafes import Latch

    latch = Latch()
    assert [latch.update(x) for x in (False, True, True, False, False, True)] == \
        [None, "raised", None, "cleared", None, "raised"]
    latch.reset()
    assert latch.update(True) == "raised"
