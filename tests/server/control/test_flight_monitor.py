"""The flight monitor's rules one by one, on frames and clocks we control (no server, no wall time).

Saturation clears only after 1 s of vehicle time without it; breaking the surface is an alert
only once submerged under auto depth; the lease's heartbeat and expiry follow the lease
manager's clock. (Overruns and oscillation have files of their own.)
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from acrov_core.closed_loop.simulation import Frame, Simulation
from acrov_core.experiments.plant_files import load_plant
from acrov_core.plant.thrusters import vertical_thrusters
from acrov_server.control.alerts import AlertBoard
from acrov_server.control.lease import LeaseManager
from acrov_server.control.flight_monitor import FlightMonitor
from acrov_server.control.modes import Active, Mode

AUTO_DEPTH = Mode(active=Active.auto, auto_depth=True, auto_pitch=True)
MANUAL = Mode()
SURFACE = Mode(active=Active.surface)


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture(scope="module")
def frame() -> Frame:
    return Simulation().step()


def at(frame: Frame, t_s: float, *, depth_m: float = 0.3, saturated: tuple[int, ...] = ()) -> Frame:
    """``frame`` at time ``t_s``, measured at ``depth_m``, with the listed thrusters (0-based) saturated."""
    sat = np.zeros(6, dtype=bool)
    sat[list(saturated)] = True
    allocation = dataclasses.replace(frame.allocation, saturated=sat)
    sample = dataclasses.replace(frame.sample, t_s=t_s, depth_m=depth_m)
    return dataclasses.replace(frame, t_s=t_s, sample=sample, allocation=allocation)


def monitor(clock: Clock | None = None, *, expiry_s: float = 30.0, heartbeat_s: float = 5.0
            ) -> tuple[FlightMonitor, AlertBoard, LeaseManager]:
    clock = clock or Clock()
    alerts = AlertBoard(clock=clock)
    leases = LeaseManager(expiry_s=expiry_s, heartbeat_timeout_s=heartbeat_s, clock=clock)
    return (FlightMonitor(alerts, leases, thrust_limit_n=1.1, period_wall_s=0.1, lease_expiry_s=expiry_s,
                          heartbeat_timeout_s=heartbeat_s, clock=clock), alerts, leases)


def codes(alerts: AlertBoard) -> set[str]:
    return {a["code"] for a in alerts.active()}


def test_saturation_names_the_thruster_and_clears_after_a_second_without(frame: Frame) -> None:
    mon, alerts, _ = monitor()
    mon.after_step(at(frame, 10.0, saturated=(5,)), AUTO_DEPTH, "pid")
    (alert,) = alerts.active()
    assert alert["code"] == "saturation" and "thruster 6" in alert["message"] and "1.1 N" in alert["message"]
    mon.after_step(at(frame, 10.9), AUTO_DEPTH, "pid")
    assert "saturation" in codes(alerts)  # 0.9 s without: not yet
    mon.after_step(at(frame, 11.1), AUTO_DEPTH, "pid")
    assert "saturation" not in codes(alerts)


def test_both_vertical_thrusters_saturated_are_named_together(frame: Frame) -> None:
    mon, alerts, _ = monitor()
    mon.after_step(at(frame, 1.0, saturated=(4, 5)), AUTO_DEPTH, "pid")
    assert "thruster 5 and 6" in alerts.active()[0]["message"]


def test_the_bluerov2s_four_verticals_are_watched_from_its_geometry(frame: Frame) -> None:
    """Eight thrusters: 5-8 have a heave component (vertical_thrusters), 1-4 (horizontal) are the pilot's."""
    th = load_plant("bluerov2-heavy").thrusters
    assert vertical_thrusters(th) == (4, 5, 6, 7)
    clock = Clock()
    alerts = AlertBoard(clock=clock)
    mon = FlightMonitor(alerts, LeaseManager(expiry_s=30.0, heartbeat_timeout_s=5.0, clock=clock),
                        thrust_limit_n=th.limit_n, period_wall_s=0.1, lease_expiry_s=30.0, heartbeat_timeout_s=5.0,
                        clock=clock, vertical=vertical_thrusters(th),
                        limits_n=tuple((u.reverse_n, u.forward_n) for u in th.geometry_units))
    eight = dataclasses.replace(frame, allocation=dataclasses.replace(frame.allocation, saturated=np.zeros(8, bool)))
    sat = np.zeros(8, dtype=bool)
    sat[0] = True  # a horizontal at its limit: the pilot's surge, not the autopilot's
    mon.after_step(dataclasses.replace(eight, allocation=dataclasses.replace(eight.allocation, saturated=sat.copy())),
                   AUTO_DEPTH, "pid")
    assert alerts.active() == []
    sat[6] = True
    mon.after_step(dataclasses.replace(eight, allocation=dataclasses.replace(eight.allocation, saturated=sat)),
                   AUTO_DEPTH, "pid")
    assert alerts.active()[0]["message"] == "thruster 7 at its +51.485 / -39.913 N limit"


def test_full_manual_input_at_the_limit_is_no_saturation_alert(frame: Frame) -> None:
    """The pilot asked for it (both axes manual); with one axis under a controller it is an alert."""
    mon, alerts, _ = monitor()
    mon.after_step(at(frame, 1.0, saturated=(4, 5)), MANUAL, "pid")
    assert "saturation" not in codes(alerts)
    mon.after_step(at(frame, 1.1, saturated=(4, 5)), Mode(active=Active.auto, auto_pitch=True), "pid")
    assert "saturation" in codes(alerts)


def test_a_horizontal_thruster_at_its_limit_is_no_saturation_alert(frame: Frame) -> None:
    mon, alerts, _ = monitor()
    mon.after_step(at(frame, 1.0, saturated=(0, 1, 2, 3)), AUTO_DEPTH, "pid")
    assert "saturation" not in codes(alerts)


def test_breaking_the_surface_is_an_alert_only_once_submerged_under_auto_depth(frame: Frame) -> None:
    mon, alerts, _ = monitor()
    mon.after_step(at(frame, 1.0, depth_m=-0.01), AUTO_DEPTH, "pid")
    assert "surfaced" not in codes(alerts)  # never went under: starting at the surface is no failure
    mon.after_step(at(frame, 2.0, depth_m=0.2), AUTO_DEPTH, "pid")
    mon.after_step(at(frame, 3.0, depth_m=-0.01), AUTO_DEPTH, "pid")
    assert "surfaced" in codes(alerts)
    mon.after_step(at(frame, 4.0, depth_m=0.2), AUTO_DEPTH, "pid")
    assert "surfaced" not in codes(alerts)  # under again: cleared


@pytest.mark.parametrize("mode", [MANUAL, SURFACE], ids=["manual", "surface mode"])
def test_surfacing_when_the_pilot_or_the_surface_mode_asks_is_no_alert(frame: Frame, mode: Mode) -> None:
    mon, alerts, _ = monitor()
    mon.after_step(at(frame, 1.0, depth_m=0.2), AUTO_DEPTH, "pid")
    mon.after_step(at(frame, 2.0, depth_m=-0.01), mode, "pid")
    assert "surfaced" not in codes(alerts)


def test_reset_forgets_the_last_vehicle(frame: Frame) -> None:
    mon, alerts, _ = monitor()
    mon.after_step(at(frame, 1.0, depth_m=0.2, saturated=(4,)), AUTO_DEPTH, "pid")
    mon.after_step(at(frame, 1.1, depth_m=-0.01, saturated=(4,)), AUTO_DEPTH, "pid")
    assert {"surfaced", "saturation"} <= codes(alerts)
    mon.reset()
    assert not codes(alerts) & {"surfaced", "saturation"}
    mon.after_step(at(frame, 0.0, depth_m=-0.01), AUTO_DEPTH, "pid")
    assert "surfaced" not in codes(alerts)  # the new vehicle has not been under yet


def test_heartbeat_lost_after_its_timeout_and_cleared_by_the_next_beat() -> None:
    clock = Clock()
    mon, alerts, leases = monitor(clock, heartbeat_s=5.0)
    lease, _ = leases.acquire("console")
    clock.now += 4.9
    mon.housekeeping(1.0)
    assert not mon.heartbeat_lost
    clock.now += 0.2
    mon.housekeeping(1.1)
    assert mon.heartbeat_lost and "heartbeat_lost" in codes(alerts)
    leases.heartbeat(lease.lease_id)
    mon.housekeeping(1.2)
    assert not mon.heartbeat_lost and "heartbeat_lost" not in codes(alerts)


def test_no_lease_no_heartbeat_to_lose() -> None:
    clock = Clock()
    mon, alerts, _ = monitor(clock)
    clock.now += 1000.0
    mon.housekeeping(1.0)
    assert not codes(alerts)


def test_an_expired_lease_is_dropped_once_and_says_whose() -> None:
    clock = Clock()
    mon, alerts, leases = monitor(clock, expiry_s=30.0)
    leases.acquire("console")
    clock.now += 30.1
    mon.housekeeping(5.0)
    expired = [a for a in alerts.active() if a["code"] == "lease_expired"]
    assert len(expired) == 1 and "'console'" in expired[0]["message"]
    assert leases.view() is None  # dropped: the vehicle is free for others
    assert not mon.heartbeat_lost  # no lease, no heartbeat to lose
