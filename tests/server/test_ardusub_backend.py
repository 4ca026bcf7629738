"""The ardusub backend against the emulated ArduSub in-process (loopback UDP): mixing, arming, e-stop, refusals.

One emulated vehicle and one backend for the module, at time scale 1 (the backend is stepped
here, each step after the vehicle's next ATTITUDE, as the control loop paces it). The asserts
are on counts, states and vehicle times; the hang guard only ends a wait that never ends.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any, Iterator

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from acrov_core.closed_loop.simulation import Frame
from acrov_core.controllers.registry import make_controller
from acrov_core.errors import UserError
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.plant import ardusub_mixer as mx
from acrov_core.signals import Wrench
from acrov_server.backends.ardusub import ArdusubBackend
from acrov_server.emulator.ardusub_vehicle import ArdusubVehicle
from acrov_server.emulator.faults import FaultIn
from acrov_server.web.runtime import sim_config

from ..waiting import until


class Rig:
    def __init__(self) -> None:
        self.config = sim_config(load_scenario("bluerov2-nominal"), None)
        self.vehicle = ArdusubVehicle(self.config, seed=3, time_scale=1.0).start()
        controller = make_controller("pid", context=self.config.controller_context())
        self.backend = ArdusubBackend.open(self.config, controller, url=self.vehicle.url, wait_s=10.0)

    def step(self, manual: Wrench = Wrench(0.0, 0.0), horizontal: tuple[float, float, float] = (0.0, 0.0, 0.0),
             *, armed: bool = True, estop: bool = False) -> Frame:
        self.backend.wait_for_sample(0.5)
        self.backend.set_output(armed=armed, estop=estop)
        return self.backend.step(reference=None, manual=manual, horizontal=horizontal)

    def close(self) -> None:
        self.backend.close()
        self.vehicle.stop()


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    r = Rig()
    yield r
    r.close()


@pytest.fixture
def fresh(rig: Rig) -> Iterator[Rig]:
    yield rig
    rig.vehicle.faults.clear()
    for _ in range(3):
        rig.step(armed=False)


def test_a_non_ardusub_peer_is_refused_with_one_line() -> None:
    import threading

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.1)
    stop = threading.Event()
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    quad = mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                              0, 0, 3, 3)

    def copter() -> None:  # answers whoever writes with a copter's heartbeat
        while not stop.is_set():
            try:
                _, peer = sock.recvfrom(2048)
            except OSError:
                continue
            sock.sendto(bytes(quad.pack(mav)), peer)

    t = threading.Thread(target=copter, daemon=True)
    t.start()
    try:
        config = sim_config(load_scenario("bluerov2-nominal"), None)
        with pytest.raises(UserError, match="ARDUPILOTMEGA, type 12 SUBMARINE"):
            ArdusubBackend.open(config, make_controller("pid"), url=f"udpout:127.0.0.1:{sock.getsockname()[1]}",
                                wait_s=5.0)
    finally:
        stop.set()
        t.join()
        sock.close()


def test_it_reads_the_vehicle_parameters_and_asks_the_streams(rig: Rig) -> None:
    assert rig.backend.specific_gravity == 1.0 and rig.backend.ground_pa == 101325.0
    assert rig.vehicle.intervals_s[mavlink2.MAVLINK_MSG_ID_ATTITUDE] == pytest.approx(0.1)
    assert rig.vehicle.intervals_s[mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2] == pytest.approx(0.1)
    assert rig.vehicle.intervals_s[mavlink2.MAVLINK_MSG_ID_SYS_STATUS] == pytest.approx(1.0)
    assert rig.vehicle.truth()["autopilot"]["armed"] is False and rig.vehicle.state.mode == 19


@pytest.mark.parametrize("heave, pitch, horizontal", [
    (-4.0, 0.0, (0.0, 0.0, 0.0)), (6.0, 0.5, (0.0, -5.0, 0.4)), (-20.0, 2.0, (3.0, 2.0, -0.2))])
def test_the_vehicle_outputs_the_pwm_of_the_emulated_mixer(fresh: Rig, heave: float, pitch: float,
                                                           horizontal: tuple[float, float, float]) -> None:
    """The PWMs ArduSub reports (SERVO_OUTPUT_RAW) are the mix of the channels sent, within 1 us."""
    b = fresh.backend
    until(lambda: (fresh.step(Wrench(heave, pitch), horizontal), b.vehicle_armed())[1] is True, "armed")
    for _ in range(5):  # the same asked wrench: the override and the outputs settle
        fresh.step(Wrench(heave, pitch), horizontal)
    expected = list(b.expected_pwm_us)
    assert expected == mx.pwm_for_channels(b.channels_us)
    until(lambda: (fresh.step(Wrench(heave, pitch), horizontal), b.servo_pwm_us())[1] == b.expected_pwm_us,
          lambda: f"SERVO_OUTPUT_RAW {b.servo_pwm_us()} vs the mix {b.expected_pwm_us}", guard_s=5.0)
    servo = b.servo_pwm_us()
    assert servo is not None and max(abs(s - e) for s, e in zip(servo, expected)) <= 1
    assert any(p != 1500 for p in servo)
    # The difference in telemetry is the asked thrusts against those of the PWMs the vehicle reports.
    frame = fresh.step(Wrench(heave, pitch), horizontal)
    curves = [u.curve for u in fresh.config.thrusters.geometry_units]
    commanded = [c.force(mx.pwm_to_output(p)) for c, p in zip(curves, b.servo_pwm_us() or []) if c is not None]
    asked = frame.allocation.thrust_n.tolist()
    assert frame.thrust_n == pytest.approx(commanded)
    assert b.thrust_error_n == pytest.approx(max(abs(a - c) for a, c in zip(asked, commanded)))
    if horizontal == (0.0, 0.0, 0.0):  # heave and pitch alone are in the mix's span: only the 1 us quanta differ
        assert b.thrust_error_n is not None and b.thrust_error_n < 0.2


def test_estop_disarms_the_vehicle_within_one_period(fresh: Rig) -> None:
    b, v = fresh.backend, fresh.vehicle
    until(lambda: (fresh.step(Wrench(-3.0, 0.0)), v.state.armed)[1], "armed")
    disarms = len(v.state.disarms)
    fresh.step(estop=True)
    stepped_at = v.plant.t_s
    until(lambda: len(v.state.disarms) > disarms, "the vehicle disarmed", guard_s=5.0)
    t_disarm, why = v.state.disarms[-1]
    assert why == "gcs command" and t_disarm - stepped_at <= fresh.config.control_period_s
    assert b.channels_us == (1500,) * 6
    until(lambda: (fresh.step(estop=True), b.vehicle_armed())[1] is False, "HEARTBEAT armed bit clear")
    assert v.state.channels_us == [1500] * 6  # neutral keeps coming


def test_arming_is_refused_while_a_prearm_check_fails(fresh: Rig) -> None:
    b, v = fresh.backend, fresh.vehicle
    v.faults.add(FaultIn(kind="sensor_nan", rate=0.5))
    until(lambda: (fresh.step(armed=False), b.arm_refusal())[1] is not None, "the refusal")
    refusal = b.arm_refusal()
    assert refusal is not None and "PreArm: AHRS not healthy" in refusal
    arms = v.state.arms
    for _ in range(15):
        fresh.step()  # the supervisor would not arm; the backend does not ask either
    assert v.state.arms == arms and not v.state.armed
    v.faults.clear()
    until(lambda: (fresh.step(armed=False), b.arm_refusal())[1] is None, "the refusal gone")


def test_a_failsafe_of_the_vehicle_refuses_arming_with_its_text(fresh: Rig) -> None:
    b, v = fresh.backend, fresh.vehicle
    v.faults.add(FaultIn(kind="leak"))
    until(lambda: (fresh.step(armed=False), b.arm_refusal())[1] is not None, "the refusal")
    refusal = b.arm_refusal()
    assert refusal is not None and "Leak Detected" in refusal and "failsafe" in refusal
    # ArduSub's leak detector is our sample's leak flag (the server's leak row acts on it).
    until(lambda: fresh.step(armed=False).sample.leak and b.sensor_status.leak, "our leak flag")
    v.faults.clear()
    until(lambda: not fresh.step(armed=False).sample.leak, "the leak flag gone with the vehicle's failsafe")


@pytest.fixture
def short_timeouts(fresh: Rig) -> Iterator[Rig]:
    """FS_PILOT_TIMEOUT of 1 s (3 s by default): the same row, sooner (FS_GCS_TIMEOUT stays 5 s: 1 Hz heartbeats)."""
    p = fresh.vehicle.params
    saved = {k: p[k] for k in ("FS_GCS_TIMEOUT", "FS_PILOT_TIMEOUT", "FS_PILOT_INPUT")}
    p.update(FS_PILOT_TIMEOUT=1.0)
    yield fresh
    p.update(saved)


def test_a_link_cut_makes_every_sample_missing_and_trips_the_vehicles_gcs_failsafe(short_timeouts: Rig) -> None:
    rig = short_timeouts
    b, v = rig.backend, rig.vehicle
    # The GCS row in 2 s (its heartbeats come at 1 Hz); the pilot-input row off, else it acts first (3 s < 5 s).
    v.params.update(FS_PILOT_INPUT=0, FS_GCS_TIMEOUT=2.0)
    until(lambda: (rig.step(Wrench(-3.0, 0.0)), v.state.armed)[1], "armed")
    stale = b.stale_periods
    v.faults.add(FaultIn(kind="link_cut", duration_s=2.5))
    until(lambda: (rig.step(Wrench(-3.0, 0.0)), b.sensor_status.received)[1] is False, "a missing sample")
    until(lambda: (rig.step(Wrench(-3.0, 0.0)), v.state.fs_gcs)[1], "the vehicle's GCS failsafe")
    assert not v.state.armed and v.state.disarms[-1][1] == "gcs failsafe"
    assert any(text == "MYGCS: 255, heartbeat lost" for _, _, text in v.state.texts)
    assert b.stale_periods > stale and b.check.status.reasons == ("missing",)


def test_silence_trips_the_vehicles_pilot_input_failsafe(short_timeouts: Rig) -> None:
    rig = short_timeouts
    v = rig.vehicle
    until(lambda: (rig.step(Wrench(-3.0, 0.0)), v.state.armed)[1], "armed")
    texts = len(v.state.texts)
    # No override for FS_PILOT_TIMEOUT (the heartbeats go on: the GCS row stays quiet).
    until(lambda: v.state.fs_pilot_input, "the pilot-input failsafe", guard_s=10.0)
    assert not v.state.armed and v.state.disarms[-1][1] == "pilot input failsafe"
    assert "Lost manual control" in [text for _, _, text in v.state.texts[texts:]]
    assert v.state.channels_us == [1500] * 6 and not v.state.fs_gcs


def test_through_mavproxy_the_outputs_and_the_estop_are_the_same(tmp_path: Path) -> None:
    """MAVProxy (a real router, as BlueOS' mavlink-router) between the backend and the vehicle changes no result."""
    mavproxy = Path(sys.executable).with_name("mavproxy.py")
    assert mavproxy.exists(), f"{mavproxy} is missing: `make install-test` installs MAVProxy"
    config = sim_config(load_scenario("bluerov2-nominal"), None)
    vehicle = ArdusubVehicle(config, seed=5).start()
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    with (tmp_path / "mavproxy.log").open("w") as log:
        proc = subprocess.Popen([sys.executable, str(mavproxy), f"--master={vehicle.url}",
                                 f"--out=udpin:127.0.0.1:{port}", "--source-system=254", "--no-state",
                                 "--state-basedir", str(tmp_path), "--non-interactive", "--daemon"],
                                stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path,
                                env={**os.environ, "HOME": str(tmp_path)})
    backend: ArdusubBackend | None = None
    try:
        backend = ArdusubBackend.open(config, make_controller("pid", context=config.controller_context()),
                                      url=f"udpout:127.0.0.1:{port}", wait_s=30.0)
        b = backend

        def step(estop: bool = False) -> Frame:
            b.wait_for_sample(0.5)
            b.set_output(armed=True, estop=estop)
            return b.step(reference=None, manual=Wrench(-4.0, 0.5), horizontal=(0.0, 0.0, 0.0))

        until(lambda: (step(), b.vehicle_armed())[1] is True, "armed through the router")
        until(lambda: (step(), b.servo_pwm_us())[1] == b.expected_pwm_us and any(p != 1500 for p in b.expected_pwm_us),
              lambda: f"SERVO_OUTPUT_RAW {b.servo_pwm_us()} vs the mix {b.expected_pwm_us}")
        assert b.expected_pwm_us == mx.pwm_for_channels(b.channels_us)
        step(estop=True)
        until(lambda: not vehicle.state.armed, "disarmed through the router", guard_s=5.0)
        assert vehicle.state.disarms[-1][1] == "gcs command"
    finally:
        if backend is not None:
            backend.close()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        vehicle.stop()


def test_another_system_on_the_link_is_never_taken_for_the_vehicle(rig: Rig) -> None:
    """A second autopilot (or a spoofer) on the network: its HEARTBEAT and ATTITUDE are counted and ignored."""
    link = rig.backend.link
    port = link.conn.port.getsockname()[1]
    mav = mavlink2.MAVLink(None, srcSystem=42, srcComponent=1)
    other = [mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_SUBMARINE, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                mavlink2.MAV_MODE_FLAG_SAFETY_ARMED, 19, 4, 3),
             mavlink2.MAVLink_attitude_message(0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0)]
    foreign = link.foreign
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for msg in other:
            sock.sendto(bytes(msg.pack(mav)), ("127.0.0.1", port))
    until(lambda: link.foreign >= foreign + 2, "the foreign messages counted")
    att, hb = link.latest("ATTITUDE"), link.latest("HEARTBEAT")
    assert att is not None and att.msg.get_srcSystem() == 1 and att.msg.roll != 1.0
    assert hb is not None and hb.msg.get_srcSystem() == 1 and link.vehicle_system == 1


def test_the_vehicle_link_listens_where_the_server_does_unless_told() -> None:
    """--vehicle's default follows --host (loop-back unless told); a network listener is said at start."""
    from acrov_server.backends.ardusub import default_vehicle_url
    from acrov_server.serve_cli import _vehicle_where

    assert default_vehicle_url("127.0.0.1") == "udpin:127.0.0.1:14550"
    assert default_vehicle_url("0.0.0.0") == "udpin:0.0.0.0:14550"
    assert "loop-back only" in _vehicle_where("udpin:127.0.0.1:14550")
    assert "WARNING: listening on 0.0.0.0" in _vehicle_where("udpin:0.0.0.0:14550")
    assert _vehicle_where("udpout:192.168.2.2:14550") == ""  # we send to it: nothing listens


@pytest.mark.parametrize("kwargs, source", [
    ({"bar30": False}, "VFR_HUD"),
    ({"withheld": ("SCALED_PRESSURE2", "VFR_HUD")}, "GLOBAL_POSITION_INT"),
], ids=["no-bar30", "only-global-position"])
def test_without_scaled_pressure2_the_depth_comes_from_the_next_source(kwargs: dict[str, Any], source: str) -> None:
    """No SCALED_PRESSURE2: VFR_HUD's -alt, else GLOBAL_POSITION_INT's -relative_alt, asked at the loop rate."""
    config = sim_config(load_scenario("bluerov2-nominal"), None)
    vehicle = ArdusubVehicle(config, seed=4, time_scale=4.0, **kwargs).start()
    try:
        backend = ArdusubBackend.open(config, make_controller("pid", context=config.controller_context()),
                                      url=vehicle.url, wait_s=10.0, time_scale=4.0)
        try:
            assert backend.depth_source == source
            mid = getattr(mavlink2, f"MAVLINK_MSG_ID_{source}")
            until(lambda: vehicle.intervals_s[mid] == pytest.approx(0.1), f"{source} asked at the loop rate")

            def step() -> Frame:
                backend.wait_for_sample(0.5)
                backend.set_output(armed=False, estop=False)
                return backend.step(reference=None, manual=Wrench(0.0, 0.0), horizontal=(0.0, 0.0, 0.0))

            until(lambda: step().sample.valid and backend.sensor_status.depth_ok, "a valid depth")
            frame = step()
            assert not frame.sample.depth_fault
            assert frame.sample.depth_m == pytest.approx(vehicle.plant.truth().depth_m, abs=0.02)
        finally:
            backend.close()
    finally:
        vehicle.stop()


def test_global_position_int_carries_the_depth_as_ardusub_sends_it() -> None:
    """relative_alt = int32(get_alt_rel() x 1000): mm up from the surface, negative below; 0 without a sensor."""
    config = sim_config(load_scenario("bluerov2-nominal"), None)
    vehicle = ArdusubVehicle(config, seed=4)
    try:
        sample = vehicle._measurements()
        for depth_m, expected in ((0.4567891, -456), (0.0009, 0), (-0.0209, 20)):
            msg = vehicle._global_position_int({**sample, "depth_m": depth_m}, 1234)
            assert (msg.relative_alt, msg.alt, msg.lat, msg.lon) == (expected, expected, 0, 0)
            assert msg.time_boot_ms == 1234 and 0 <= msg.hdg < 36000
        vehicle.bar30 = False  # no depth sensor present: ArduSub reports 0 m
        assert vehicle._global_position_int({**sample, "depth_m": 0.5}, 0).relative_alt == 0
    finally:
        vehicle.stop()


def test_without_any_depth_message_the_backend_refuses_in_one_line() -> None:
    config = sim_config(load_scenario("bluerov2-nominal"), None)
    vehicle = ArdusubVehicle(config, seed=4, time_scale=8.0,
                             withheld=("SCALED_PRESSURE2", "VFR_HUD", "GLOBAL_POSITION_INT")).start()
    try:
        with pytest.raises(UserError, match="no depth arrives: neither SCALED_PRESSURE2, VFR_HUD nor "
                                            "GLOBAL_POSITION_INT"):
            ArdusubBackend.open(config, make_controller("pid", context=config.controller_context()),
                                url=vehicle.url, wait_s=10.0, time_scale=8.0)
    finally:
        vehicle.stop()
