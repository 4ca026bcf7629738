"""Issue 29: every frame says per measurement whether it is valid and how old its last valid sample is."""

from __future__ import annotations

from pathlib import Path

from acrov_server.control.supervisor import Supervisor

from .test_failsafes import fault, make
from .test_supervisor import at_depth, fly


def test_a_depth_fault_invalidates_the_depth_in_the_same_frame_and_ages_it(tmp_path: Path) -> None:
    sup: Supervisor = make(tmp_path, record=False)
    at_depth(sup)
    before = fly(sup, 1)[-1].validity
    assert before is not None and before.depth.valid and before.sensor_link and before.depth.age_s == 0.0
    fault(sup, "depth_fault", duration_s=1.0)
    frames = fly(sup, 5)
    v = frames[0].validity
    assert v is not None and not v.depth.valid and v.depth.reason == "depth_fault"
    assert v.attitude.valid and v.sensor_link and v.thrust.valid  # the attitude is still measured
    ages = [f.validity.depth.age_s for f in frames if f.validity is not None]
    assert ages == sorted(ages) and ages[-1] > ages[0] > 0.0  # the last valid depth gets older
    fly(sup, 20)  # the fault is over
    after = fly(sup, 1)[-1].validity
    assert after is not None and after.depth.valid and after.depth.age_s == 0.0


def test_a_cut_link_invalidates_everything_and_says_no_sensor_link(tmp_path: Path) -> None:
    sup = make(tmp_path, record=False)
    at_depth(sup)
    fault(sup, "link_cut", duration_s=3.0)
    first = fly(sup, 1)[-1].validity
    assert first is not None and not first.depth.valid and not first.attitude.valid and first.sensor_link
    assert first.depth.reason == "missing"
    frames = fly(sup, 6)
    last = frames[-1].validity
    assert last is not None and not last.sensor_link and not sup.armed
    assert {last.depth.reason, last.attitude.reason, last.thrust.reason} == {"sensor_link_lost"}
    assert last.depth.age_s >= 0.5
    fly(sup, 40)
    back = fly(sup, 1)[-1].validity
    assert back is not None and back.sensor_link and back.depth.valid and back.attitude.valid


def test_a_leak_while_disarmed_does_not_say_surfacing(tmp_path: Path) -> None:
    sup = make(tmp_path, record=False)
    at_depth(sup)
    sup.disarm()
    fault(sup, "leak")
    fly(sup, 3)
    alert = next(a for a in sup.alerts.active() if a["code"] == "leak")
    assert "surfacing" not in alert["message"] and "disarmed" in alert["message"], alert


def test_a_leak_while_armed_says_surfacing(tmp_path: Path) -> None:
    sup = make(tmp_path, record=False)
    at_depth(sup)
    fault(sup, "leak")
    fly(sup, 3)
    alert = next(a for a in sup.alerts.active() if a["code"] == "leak")
    assert "surfacing" in alert["message"], alert
