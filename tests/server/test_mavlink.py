"""The MAVLink endpoint with pymavlink as the ground station: streams, commands and their ACKs, signing, parameters.

One server for the module (udpin, tcpin and udpout endpoints); each test takes a new ground
station (a new UDP port: a new peer) and resets the vehicle, and its lease is released after.
"""

from __future__ import annotations

import math
import os
import socket
import time
from pathlib import Path
from typing import Any, Iterator

import pytest

from acrov_client import AcrovClient
from acrov_server.mavlink.ftp import ERR_UNKNOWN_COMMAND, OP_NAK
from acrov_server.mavlink.params import gain_specs
from acrov_server.mavlink.streams import HEALTHY_ABSENT, SENSOR_OWNERS, SENSORS_PRESENT, sys_status
from acrov_server.control.telemetry_frame import AlertOut
from acrov_server.mavlink.transport import ENDPOINT_BYTES_PER_S
from acrov_server.testing import LiveServer

from .conftest import TOKEN, settings_for
from .mavlink_gcs import Gcs, mavlink2

#: ARMING_CHECK with the default settings: "all" (the depth zero, attitude and clock only warn, but their
#: categories are checked by the sensor link, the thrusters and the leak).
DEFAULT_MASK = 1.0

pytestmark = pytest.mark.e2e

ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED = (mavlink2.MAV_RESULT_ACCEPTED,
                                                        mavlink2.MAV_RESULT_TEMPORARILY_REJECTED,
                                                        mavlink2.MAV_RESULT_DENIED, mavlink2.MAV_RESULT_UNSUPPORTED)
MANUAL, STABILIZE, ALT_HOLD, AUTO, GUIDED, SURFACE, ACRO = 19, 0, 2, 3, 4, 9, 1


@pytest.fixture(scope="module")
def listener() -> Iterator[Gcs]:
    """A ground station listening (QGroundControl's way) for the server's udpout endpoint."""
    gcs = Gcs("udpin:127.0.0.1:0")
    yield gcs
    gcs.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory, listener: Gcs) -> Iterator[LiveServer]:
    port = listener.conn.port.getsockname()[1]
    settings = settings_for(tmp_path_factory.mktemp("mavlink"), record=False, mavlink=(
        "udpin:127.0.0.1:0", "tcpin:127.0.0.1:0", f"udpout:127.0.0.1:{port}"))
    live = LiveServer(settings).start()
    yield live
    live.stop()
    assert "acrov-mavlink" not in {t.name for t in __import__("threading").enumerate()}


def _port(server: LiveServer, kind: str) -> int:
    mav = server.runtime.mavlink
    assert mav is not None
    return next(e.local_address[1] for e in mav.endpoints if e.url.kind == kind)


@pytest.fixture
def rest(server: LiveServer) -> Iterator[AcrovClient]:
    with AcrovClient(server.url, token=TOKEN) as c:
        _free_lease(server)
        if c.mode().active == "estop":
            c.rearm()
        c.reset_sim(seed=1, default_gains=True)
        yield c
    _free_lease(server)


def _free_lease(server: LiveServer) -> None:
    leases = server.runtime.leases
    lease, _ = leases.acquire("test teardown", force=True)
    leases.release(lease.lease_id)


@pytest.fixture
def gcs(server: LiveServer, rest: AcrovClient) -> Iterator[Gcs]:
    g = Gcs(f"udpout:127.0.0.1:{_port(server, 'udpin')}")
    g.heartbeat()  # the vehicle learns of it
    assert g.recv("HEARTBEAT") is not None
    yield g
    g.close()


@pytest.fixture
def signed(gcs: Gcs) -> Gcs:
    gcs.sign(TOKEN)
    gcs.heartbeat()
    return gcs


def _state(rest: AcrovClient) -> dict[str, Any]:
    return rest.state()


def _mode(rest: AcrovClient) -> dict[str, Any]:
    return dict(_state(rest)["mode"])


def _until(rest: AcrovClient, predicate: Any, timeout_s: float = 5.0) -> dict[str, Any]:
    """The first state satisfying ``predicate`` (the e-stop flag is taken at the next period)."""
    deadline = time.monotonic() + timeout_s
    while True:
        state = _state(rest)
        if predicate(state) or time.monotonic() > deadline:
            return state
        time.sleep(0.01)


def _heartbeat_mode(gcs: Gcs, custom_mode: int) -> Any:
    return gcs.recv("HEARTBEAT", lambda m: m.custom_mode == custom_mode, timeout_s=5.0)


# --- what the vehicle sends -------------------------------------------------------------------------
def test_a_ground_station_sees_an_ardusub_submarine_with_attitude_depth_and_thrusters(gcs: Gcs,
                                                                                      rest: AcrovClient) -> None:
    rest.setpoint(depth_m=0.5)
    deadline = time.monotonic() + 15.0
    while _state(rest)["state"]["depth_m"] < 0.2 and time.monotonic() < deadline:
        time.sleep(0.05)
    gcs.drain()  # held at 0.5 m (depth only: ALT_HOLD)
    first = gcs.recv("HEARTBEAT", lambda m: m.custom_mode == ALT_HOLD)
    assert first.type == mavlink2.MAV_TYPE_SUBMARINE and first.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert first.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert first.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    between = []
    while True:  # everything between two heartbeats: one second of the vehicle's streams
        msg = gcs.recv(["HEARTBEAT", "ATTITUDE", "VFR_HUD", "GLOBAL_POSITION_INT", "SCALED_PRESSURE2",
                        "SERVO_OUTPUT_RAW", "NAMED_VALUE_FLOAT", "SYS_STATUS"])
        assert msg is not None
        if msg.get_type() == "HEARTBEAT":
            break
        between.append(msg)
    kinds = [m.get_type() for m in between]
    assert kinds.count("ATTITUDE") >= 10  # "10 Hz or more"
    for kind in ("VFR_HUD", "GLOBAL_POSITION_INT", "SCALED_PRESSURE2", "SERVO_OUTPUT_RAW", "SYS_STATUS"):
        assert kind in kinds, kind
    hud = next(m for m in reversed(between) if m.get_type() == "VFR_HUD")
    pos = next(m for m in reversed(between) if m.get_type() == "GLOBAL_POSITION_INT")
    pressure = next(m for m in reversed(between) if m.get_type() == "SCALED_PRESSURE2")
    depth = _state(rest)["state"]["depth_m"]
    assert depth > 0.1
    assert hud.alt < 0 and abs(hud.alt + depth) < 0.1  # minus the depth, as ArduSub
    assert abs(pos.relative_alt / 1000 - hud.alt) < 0.1
    assert abs(pressure.press_diff * 100 / (1000 * 9.80665) + hud.alt) < 0.1
    servo = next(m for m in between if m.get_type() == "SERVO_OUTPUT_RAW")
    pwm = [getattr(servo, f"servo{i}_raw") for i in range(1, 7)]
    assert all(1100 <= p <= 1900 for p in pwm)
    names = {m.name for m in between if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert {"TGT_DEPTH", "TGT_PITCH", "REF_DEPTH"} <= names
    assert any(n.startswith("I") or n.startswith("DR") or n.startswith("D") for n in names - {"TGT_DEPTH"})


def test_every_alert_is_a_statustext_with_its_severity(gcs: Gcs, rest: AcrovClient) -> None:
    rest.estop()
    text = gcs.text("estop:")
    assert text is not None and text.severity == mavlink2.MAV_SEVERITY_CRITICAL
    beat = gcs.recv("HEARTBEAT", lambda m: m.system_status == mavlink2.MAV_STATE_EMERGENCY)
    assert beat is not None and not beat.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    rest.set_mode(active="manual")
    assert gcs.text("estop cleared") is not None


def test_udpout_streams_to_a_listening_ground_station_and_tcpin_serves_a_connection(server: LiveServer,
                                                                                    listener: Gcs) -> None:
    assert listener.recv("HEARTBEAT") is not None
    assert listener.recv("ATTITUDE") is not None
    tcp = Gcs(f"tcp:127.0.0.1:{_port(server, 'tcpin')}")
    try:
        assert tcp.recv("HEARTBEAT").type == mavlink2.MAV_TYPE_SUBMARINE
        tcp.sign(TOKEN)
        tcp.heartbeat()
        assert tcp.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    finally:
        tcp.close()
        _free_lease(server)
    mav = server.runtime.mavlink
    assert mav is not None
    endpoint = next(e for e in mav.endpoints if e.url.kind == "tcpin")
    deadline = time.monotonic() + 5.0
    while endpoint.peers and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not endpoint.peers  # the closed connection's peer is gone, with its tasks


def test_a_new_station_is_told_arming_check_before_its_first_heartbeat_once(server: LiveServer) -> None:
    # An armed vehicle's first HEARTBEAT is where a station judges its arming checks (issue 36).
    station = Gcs(f"udpout:127.0.0.1:{_port(server, 'udpin')}")
    try:
        station.heartbeat()
        first = station.recv(["PARAM_VALUE", "HEARTBEAT"], lambda m: m.get_srcSystem() == 1)
        assert first is not None and first.get_type() == "PARAM_VALUE", first
        # unasked; every category of check set on (the defaults)
        assert (first.param_id, first.param_value, first.param_index) == ("ARMING_CHECK", DEFAULT_MASK, 65535)
        assert first.param_count > 1  # the whole list's count: the station loads the list as usual
        later = station.collect(1.5)
        assert any(m.get_type() == "HEARTBEAT" for m in later)
        assert not [m for m in later if m.get_type() == "PARAM_VALUE"]  # once per station
    finally:
        station.close()


# --- signing ------------------------------------------------------------------------------------------
def test_unsigned_commands_are_ignored_with_one_read_only_notice(server: LiveServer, gcs: Gcs,
                                                                 rest: AcrovClient) -> None:
    mav = server.runtime.mavlink
    assert mav is not None
    before = mav.ignored_writes
    gcs.drain()
    for _ in range(5):
        gcs.mav.command_long_send(1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
        gcs.mav.set_mode_send(1, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ALT_HOLD)
    seen = gcs.collect(1.5)
    assert not [m for m in seen if m.get_type() == "COMMAND_ACK"]
    notices = [m for m in seen if m.get_type() == "STATUSTEXT" and "read-only" in m.text]
    assert len(notices) == 1  # rate-limited
    assert mav.ignored_writes - before == 10
    mode = _mode(rest)
    assert mode["armed"] is True and mode["active"] == "manual"  # nothing changed
    assert server.runtime.leases.lease is None  # an unsigned peer never takes the lease


def test_a_wrong_key_is_refused_and_setup_signing_is_refused(server: LiveServer, gcs: Gcs, rest: AcrovClient) -> None:
    gcs.sign("not-the-pilot-token-at-all")
    gcs.drain()
    gcs.mav.command_long_send(1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    assert gcs.text("signature refused") is not None
    gcs.mav.setup_signing_send(1, 1, list(b"k" * 32), 0)
    assert gcs.text("SETUP_SIGNING refused") is not None
    assert _mode(rest)["armed"] is True
    # The key it carried was not taken: a command signed with it is still refused.
    gcs.conn.setup_signing(b"k" * 32, sign_outgoing=True, allow_unsigned_callback=lambda *_: True)
    assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, timeout_s=1.0) is None
    assert _mode(rest)["armed"] is True


# --- commands: accepted ---------------------------------------------------------------------------------
def test_signed_arm_disarm_and_every_mode_are_accepted_and_shown(signed: Gcs, rest: AcrovClient) -> None:
    assert signed.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == ACCEPTED
    assert _mode(rest)["armed"] is False
    assert signed.recv("HEARTBEAT", lambda m: not m.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED) is not None
    assert signed.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED
    assert _mode(rest)["armed"] is True
    assert signed.set_mode(ALT_HOLD).result == ACCEPTED
    assert _mode(rest) == {"active": "auto", "auto_depth": True, "auto_pitch": True, "armed": True}
    assert _heartbeat_mode(signed, ALT_HOLD) is not None
    signed.drain()
    signed.mav.set_mode_send(1, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, STABILIZE)  # the SET_MODE message
    ack = signed.recv("COMMAND_ACK", lambda m: m.command == mavlink2.MAVLINK_MSG_ID_SET_MODE)
    assert ack.result == ACCEPTED
    assert _mode(rest) == {"active": "auto", "auto_depth": False, "auto_pitch": True, "armed": True}
    assert _heartbeat_mode(signed, STABILIZE) is not None
    assert signed.set_mode(GUIDED).result == ACCEPTED
    assert _heartbeat_mode(signed, GUIDED) is not None
    assert signed.set_mode(AUTO).result == ACCEPTED
    assert _mode(rest)["active"] == "trajectory" and _heartbeat_mode(signed, AUTO) is not None
    assert signed.set_mode(ALT_HOLD).result == ACCEPTED  # stops the plan, holding where it is
    assert _mode(rest)["active"] == "auto"
    assert signed.set_mode(SURFACE).result == ACCEPTED
    assert _mode(rest)["active"] == "surface" and _heartbeat_mode(signed, SURFACE) is not None
    assert signed.set_mode(MANUAL).result == ACCEPTED
    assert _mode(rest)["active"] == "manual"
    assert "mavlink" in _state(rest)["lease"]["client"]  # the ground station holds the pilot lease


def test_targets_as_ardusub_takes_them(signed: Gcs, rest: AcrovClient) -> None:
    mask = 3579  # everything ignored but z
    signed.mav.set_position_target_local_ned_send(0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, mask, 0, 0, 0.5, 0, 0, 0,
                                                  0, 0, 0, 0, 0)
    echo = signed.recv("POSITION_TARGET_LOCAL_NED")
    assert echo is not None and abs(echo.z - 0.5) < 1e-6
    reference = _state(rest)["reference"]
    assert abs(reference["target_depth_m"] - 0.5) < 1e-9 and _mode(rest)["auto_depth"] is True
    signed.mav.set_position_target_global_int_send(0, 1, 1, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, 0, 0,
                                                   -0.8, 0, 0, 0, 0, 0, 0, 0, 0)
    assert signed.recv("POSITION_TARGET_GLOBAL_INT") is not None
    assert abs(_state(rest)["reference"]["target_depth_m"] - 0.8) < 1e-6
    pitch = 0.1
    q = [math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]
    signed.mav.set_attitude_target_send(0, 1, 1, 0b01000111, q, 0, 0, 0, 0)
    assert signed.recv("ATTITUDE_TARGET") is not None
    assert abs(_state(rest)["reference"]["target_pitch_rad"] - pitch) < 1e-6
    assert signed.command(mavlink2.MAV_CMD_DO_CHANGE_ALTITUDE, -0.6, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT
                          ).result == ACCEPTED
    assert abs(_state(rest)["reference"]["target_depth_m"] - 0.6) < 1e-6


def test_manual_control_drives_the_heave_goes_neutral_when_stale_and_its_button_estops(signed: Gcs,
                                                                                      rest: AcrovClient) -> None:
    signed.mav.manual_control_send(1, 0, 0, 500, 0, 0)  # neutral first (after an arm the stick must pass it)
    for _ in range(5):  # z 1000: full throttle up, i.e. ascend (heave negative)
        time.sleep(0.05)
        signed.mav.manual_control_send(1, 0, 0, 1000, 0, 0)
    frame = _state(rest)
    assert frame["commanded"]["tau_z_n"] < -1.0
    assert signed.text("input_stale", timeout_s=5.0) is not None  # 0.5 s without input: neutral
    assert abs(_state(rest)["commanded"]["tau_z_n"]) < 1e-9
    signed.mav.manual_control_send(1, 0, 0, 500, 0, 1 << 7)  # the E-STOP button
    assert signed.text("E-STOP") is not None
    assert _until(rest, lambda st: st["mode"]["active"] == "estop")["mode"]["active"] == "estop"


# --- commands: refused ------------------------------------------------------------------------------------
def test_refusals_carry_their_result_and_reason(server: LiveServer, signed: Gcs, rest: AcrovClient) -> None:
    arm = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
    assert signed.set_mode(ACRO).result == UNSUPPORTED
    assert signed.command(mavlink2.MAV_CMD_NAV_TAKEOFF).result == UNSUPPORTED
    assert signed.command(arm, 0.5).result == DENIED
    ack = signed.command(mavlink2.MAV_CMD_DO_CHANGE_ALTITUDE, -100.0, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT)
    assert ack.result == DENIED  # the envelope
    # Not armed: surfacing needs thrust.
    assert signed.command(arm, 0).result == ACCEPTED
    signed.drain()
    assert signed.set_mode(SURFACE).result == TEMPORARILY_REJECTED
    assert signed.command(arm, 1).result == ACCEPTED
    # The e-stop latch: only MANUAL (the re-arm) leaves it.
    assert signed.command(mavlink2.MAV_CMD_DO_FLIGHTTERMINATION, 1).result == ACCEPTED
    assert signed.recv("HEARTBEAT", lambda m: m.system_status == mavlink2.MAV_STATE_EMERGENCY) is not None
    assert signed.set_mode(ALT_HOLD).result == TEMPORARILY_REJECTED
    assert signed.command(arm, 1).result == TEMPORARILY_REJECTED
    assert signed.set_mode(MANUAL).result == ACCEPTED
    assert _mode(rest) == {"active": "manual", "auto_depth": False, "auto_pitch": False, "armed": True}
    # Someone else holds the lease: "not now", with who it is.
    _free_lease(server)
    lease = rest.acquire_lease("console")
    try:
        signed.drain()
        assert signed.set_mode(ALT_HOLD).result == TEMPORARILY_REJECTED
        assert signed.text("console") is not None
        assert _mode(rest)["active"] == "manual"
    finally:
        rest.release_lease()
    _ = lease
    # A target outside the type_mask rules is refused with the rule.
    signed.mav.set_position_target_local_ned_send(0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, 0, 1, 2, 0.5, 0, 0, 0,
                                                  0, 0, 0, 0, 0)
    assert signed.text("POSITION_TARGET_LOCAL_NED refused") is not None
    # A station re-sends what it was refused: the reason is said once per station and command (issue 36).
    seen = []
    for _ in range(3):
        ack = signed.command(_S.MAV_CMD_NAV_TAKEOFF)
        assert ack is not None and ack.result == UNSUPPORTED
        seen += signed.collect(0.2)
    texts = [m.text for m in seen if m.get_type() == "STATUSTEXT" and "NAV_TAKEOFF" in m.text]
    assert len(texts) <= 1  # the first one may have been drained by command()
    assert signed.command(_S.MAV_CMD_NAV_LAND).result == UNSUPPORTED
    assert signed.text("NAV_LAND is not supported") is not None  # another command: its own text
    signed.command(_S.MAV_CMD_NAV_LAND)
    assert signed.text("NAV_LAND is not supported", timeout_s=0.5) is None
    # ARMING_CHECK: every category of check set on with the defaults ("all"), read-only.
    signed.drain()
    signed.mav.param_request_read_send(1, 1, b"ARMING_CHECK", -1)
    value = signed.recv("PARAM_VALUE", lambda m: m.param_id == "ARMING_CHECK")
    assert value is not None and value.param_value == DEFAULT_MASK and value.param_type == _S.MAV_PARAM_TYPE_INT32
    signed.mav.param_set_send(1, 1, b"ARMING_CHECK", 0.0, _S.MAV_PARAM_TYPE_INT32)
    value = signed.recv("PARAM_VALUE", lambda m: m.param_id == "ARMING_CHECK")
    assert value is not None and value.param_value == DEFAULT_MASK  # unchanged
    assert signed.text("ARMING_CHECK refused: ARMING_CHECK is read-only") is not None
    # The pre-dive checks' settings and thresholds, read-only: the leak check on (0), the depth zero's warn (1).
    for name, expected in ((b"PRE_LEAK", 0.0), (b"PRE_DEPTH_ZERO", 1.0), (b"PRE_D_TOL", 0.05)):
        signed.mav.param_request_read_send(1, 1, name, -1)
        value = signed.recv("PARAM_VALUE", lambda m: m.param_id == name.decode())
        assert value is not None and value.param_value == pytest.approx(expected), name


# --- what stations ask for on their own (issue 36) -----------------------------------------------------
_S = mavlink2
FAILED = _S.MAV_RESULT_FAILED


def test_an_unsigned_station_gets_its_requests_answered_as_ardupilot_does_and_never_a_text(
        server: LiveServer, gcs: Gcs) -> None:
    mav = server.runtime.mavlink
    assert mav is not None
    before = mav.ignored_writes
    ack = gcs.command(_S.MAV_CMD_REQUEST_MESSAGE, _S.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack is not None and ack.result == ACCEPTED
    version = gcs.recv("AUTOPILOT_VERSION")
    assert version is not None
    caps = version.capabilities
    for bit in (_S.MAV_PROTOCOL_CAPABILITY_MAVLINK2, _S.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
                _S.MAV_PROTOCOL_CAPABILITY_COMMAND_INT, _S.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION,
                _S.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET):
        assert caps & bit, bit
    for bit in (_S.MAV_PROTOCOL_CAPABILITY_FTP, _S.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                _S.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE, _S.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY,
                _S.MAV_PROTOCOL_CAPABILITY_TERRAIN, _S.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE):
        assert not caps & bit, bit
    assert gcs.command(_S.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1).result == ACCEPTED
    assert gcs.command(_S.MAV_CMD_REQUEST_MESSAGE, _S.MAVLINK_MSG_ID_SYS_STATUS).result == ACCEPTED
    assert gcs.recv("SYS_STATUS") is not None
    # No position, so no home (ArduPilot's answer while its home is not set), however often it is asked.
    gcs.drain()
    for _ in range(5):
        gcs.mav.command_long_send(1, 0, _S.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
    gcs.mav.command_long_send(1, 1, _S.MAV_CMD_REQUEST_MESSAGE, 0, _S.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
    gcs.mav.command_long_send(1, 1, _S.MAV_CMD_REQUEST_MESSAGE, 0, 397, 0, 0, 0, 0, 0, 0)  # COMPONENT_METADATA
    gcs.mav.command_long_send(1, 1, _S.MAV_CMD_SET_MESSAGE_INTERVAL, 0, _S.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1e6,
                              0, 0, 0, 0, 0)
    # MAVLink FTP (MAVProxy's parameter download): a NAK at once, to the station's own component.
    request = bytes([7, 0, 42, 4, 20, 0, 0, 0, 0, 0, 0, 0]) + b"@PARAM/param.pck"
    gcs.mav.file_transfer_protocol_send(0, 1, 1, list(request.ljust(251, b"\0")))
    seen = gcs.collect(1.0)
    acks = [(m.command, m.result) for m in seen if m.get_type() == "COMMAND_ACK"]
    assert acks.count((_S.MAV_CMD_GET_HOME_POSITION, FAILED)) == 5
    assert acks.count((_S.MAV_CMD_REQUEST_MESSAGE, FAILED)) == 2  # HOME_POSITION, COMPONENT_METADATA
    assert (_S.MAV_CMD_SET_MESSAGE_INTERVAL, UNSUPPORTED) in acks  # the stream rates are fixed
    nak = next(m for m in seen if m.get_type() == "FILE_TRANSFER_PROTOCOL")
    assert (nak.target_system, nak.target_component) == (255, 190)
    assert list(nak.payload[:7]) == [8, 0, 42, OP_NAK, 1, 4, 0] and nak.payload[12] == ERR_UNKNOWN_COMMAND
    assert not [m.text for m in seen if m.get_type() == "STATUSTEXT" and
                ("read-only" in m.text or "not supported" in m.text)]
    assert mav.ignored_writes == before  # reads, not writes
    assert not [m for m in seen if m.get_type() == "HOME_POSITION"]


def test_sys_status_has_only_what_the_vehicle_has_each_bit_healthy_unless_its_failsafe_is_up(
        server: LiveServer, gcs: Gcs) -> None:
    status = gcs.recv("SYS_STATUS")
    assert status is not None
    assert status.onboard_control_sensors_present == SENSORS_PRESENT
    assert not status.onboard_control_sensors_present & (_S.MAV_SYS_STATUS_GEOFENCE | _S.MAV_SYS_STATUS_SENSOR_GPS
                                                         | _S.MAV_SYS_STATUS_SENSOR_3D_MAG
                                                         | _S.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
                                                         | _S.MAV_SYS_STATUS_SENSOR_BATTERY)
    assert status.onboard_control_sensors_health & _S.MAV_SYS_STATUS_GEOFENCE  # no fence: not breached
    assert status.onboard_control_sensors_health & _S.MAV_SYS_STATUS_PREARM_CHECK
    frame = server.runtime.latest
    assert frame is not None

    def with_alert(code: str) -> Any:
        alert = AlertOut(code=code, severity="critical", message="test", since=0.0)
        return frame.model_copy(update={"alerts": [alert]})

    for bit, owners in SENSOR_OWNERS.items():
        for code in owners:
            if code == "estop":
                continue
            msg = sys_status(with_alert(code), prearm_ok=True)
            assert not msg.onboard_control_sensors_health & bit, (bit, code)
    link_lost = sys_status(with_alert("sensor_link_lost"), prearm_ok=True)
    assert link_lost.onboard_control_sensors_health & HEALTHY_ABSENT
    assert not sys_status(frame, prearm_ok=False).onboard_control_sensors_health & _S.MAV_SYS_STATUS_PREARM_CHECK
    off = sys_status(frame, prearm_ok=True, prearm_enabled=False)
    assert not off.onboard_control_sensors_present & _S.MAV_SYS_STATUS_PREARM_CHECK
    disarmed = frame.model_copy(update={"armed": False})
    assert not sys_status(disarmed, prearm_ok=True).onboard_control_sensors_enabled & _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS


def test_an_estop_shows_as_motor_outputs_unhealthy_and_prearm_failing(server: LiveServer, gcs: Gcs,
                                                                    rest: AcrovClient) -> None:
    rest.estop()
    status = gcs.recv("SYS_STATUS", lambda m: not m.onboard_control_sensors_health
                      & _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
    assert status is not None
    assert not status.onboard_control_sensors_health & _S.MAV_SYS_STATUS_PREARM_CHECK  # latched: arming refused
    rest.set_mode(active="manual")
    status = gcs.recv("SYS_STATUS", lambda m: m.onboard_control_sensors_health & _S.MAV_SYS_STATUS_PREARM_CHECK)
    assert status is not None and status.onboard_control_sensors_health & _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS


# --- parameters -----------------------------------------------------------------------------------------
def _params(gcs: Gcs) -> dict[str, Any]:
    gcs.drain()
    gcs.mav.param_request_list_send(1, 1)
    first = gcs.recv("PARAM_VALUE")
    out = {first.param_id: first}
    while len(out) < first.param_count:
        msg = gcs.recv("PARAM_VALUE", timeout_s=3.0)
        assert msg is not None, f"{len(out)} of {first.param_count} parameters came"
        out[msg.param_id] = msg
    return out


def test_the_parameter_protocol_reads_sets_and_refuses_an_unstable_gain(signed: Gcs, rest: AcrovClient) -> None:
    params = _params(signed)
    expected = {spec.name for spec in gain_specs("pid")}
    assert expected <= set(params) and "FS_GCS_ENABLE" in params
    assert all(len(name) <= 16 for name in params)
    assert abs(params["PID_DEPTH_KP"].param_value - 4.89) < 1e-5
    signed.mav.param_request_read_send(1, 1, b"PID_DEPTH_KD", -1)
    assert abs(signed.recv("PARAM_VALUE", lambda m: m.param_id == "PID_DEPTH_KD").param_value - 13.92) < 1e-5
    # A stable gain: applied, answered with its new value.
    signed.mav.param_set_send(1, 1, b"PID_DEPTH_KP", 5.5, mavlink2.MAV_PARAM_TYPE_REAL32)
    answer = signed.recv("PARAM_VALUE", lambda m: m.param_id == "PID_DEPTH_KP")
    assert abs(answer.param_value - 5.5) < 1e-6
    assert rest.controllers().controllers[0].current["depth_kp"] == 5.5
    # An unstable one: the unchanged value, and the validator's reason.
    signed.drain()
    signed.mav.param_set_send(1, 1, b"PID_DEPTH_KP", 5000.0, mavlink2.MAV_PARAM_TYPE_REAL32)
    answer = signed.recv("PARAM_VALUE", lambda m: m.param_id == "PID_DEPTH_KP")
    assert abs(answer.param_value - 5.5) < 1e-6
    assert signed.text("PID_DEPTH_KP refused") is not None
    assert rest.controllers().controllers[0].current["depth_kp"] == 5.5
    # A failsafe setting is read-only; another controller's gain is named as such.
    signed.mav.param_set_send(1, 1, b"FS_GCS_ENABLE", 4.0, mavlink2.MAV_PARAM_TYPE_UINT8)
    assert signed.recv("PARAM_VALUE", lambda m: m.param_id == "FS_GCS_ENABLE").param_value == 2.0  # hold
    assert signed.text("read-only") is not None
    signed.mav.param_set_send(1, 1, b"NASF_C0", 0.5, mavlink2.MAV_PARAM_TYPE_REAL32)
    assert signed.text("gain of nasf") is not None



def test_an_unsigned_station_reads_parameters_but_cannot_set_them(gcs: Gcs, rest: AcrovClient) -> None:
    assert "PID_DEPTH_KP" in _params(gcs)  # reads are open on loopback
    gcs.mav.param_set_send(1, 1, b"PID_DEPTH_KP", 6.0, mavlink2.MAV_PARAM_TYPE_REAL32)
    assert gcs.text("read-only") is not None
    assert rest.controllers().controllers[0].current["depth_kp"] == 4.89


# --- the ground-station failsafe ---------------------------------------------------------------------------
def test_a_ground_station_that_goes_silent_for_5_s_triggers_the_gcs_failsafe(signed: Gcs, rest: AcrovClient) -> None:
    silent_since = time.monotonic()  # after this, its last message, the station only listens
    assert signed.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ACCEPTED  # takes the lease
    assert _mode(rest)["active"] == "manual"
    text = signed.text("heartbeat_lost", timeout_s=15.0)
    assert text is not None and "mavlink" in text.text
    assert time.monotonic() - silent_since >= 5.0  # FS_GCS_TIMEOUT: not before 5 s of silence
    assert _heartbeat_mode(signed, ALT_HOLD) is not None  # FS_GCS_ENABLE = hold
    assert _mode(rest) == {"active": "auto", "auto_depth": True, "auto_pitch": True, "armed": True}


# --- hostile input -----------------------------------------------------------------------------------------
def test_garbage_floods_and_unsigned_floods_are_bounded_and_the_link_still_works(server: LiveServer, signed: Gcs,
                                                                                  rest: AcrovClient) -> None:
    mav = server.runtime.mavlink
    assert mav is not None
    endpoint = next(e for e in mav.endpoints if e.url.kind == "udpin")
    port = endpoint.local_address[1]
    before = dict(vars(endpoint.counters))
    seq_before = _state(rest)["seq"]
    started = time.monotonic()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        junk = os.urandom(60_000)
        unsigned = mavlink2.MAVLink(None, srcSystem=42, srcComponent=1).command_long_encode(
            1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0).pack(
            mavlink2.MAVLink(None, srcSystem=42, srcComponent=1))
        for i in range(300):  # ~18 MB of garbage and 30 000 unsigned commands, from one address
            try:
                s.sendto(junk, ("127.0.0.1", port))
                s.sendto(unsigned * 100, ("127.0.0.1", port))
            except OSError:
                pass
    elapsed = time.monotonic() - started
    time.sleep(0.3)
    c = vars(endpoint.counters)
    assert c["dropped_over_budget"] > before["dropped_over_budget"]
    parsed = c["bytes_parsed"] - before["bytes_parsed"]
    assert parsed <= ENDPOINT_BYTES_PER_S * (elapsed + 0.3 + 1.0)  # the budget, with its one second saved
    assert _state(rest)["seq"] > seq_before  # the loop ran on
    assert _mode(rest)["armed"] is True  # none of the unsigned commands acted
    time.sleep(1.0)  # the signed station's own budget was never touched; the endpoint's refills
    assert signed.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == ACCEPTED
    # GET /api/health shows the endpoint: its counters (at least what was seen here) and the signed station.
    shown = next(e for e in rest.health().mavlink if e.local.endswith(f":{port}"))
    assert shown.url == str(endpoint.url)
    assert shown.dropped_over_budget >= c["dropped_over_budget"] and shown.unsigned_writes >= c["unsigned_writes"] > 0
    assert [p.signed for p in shown.peers].count(True) >= 1


def test_a_listening_endpoint_on_the_network_streams_to_signed_peers_only(tmp_path: Path) -> None:
    live = LiveServer(settings_for(tmp_path, record=False, mavlink=("udpin:0.0.0.0:0",))).start()
    try:
        port = _port(live, "udpin")
        reader = Gcs(f"udpout:127.0.0.1:{port}")
        reader.heartbeat()
        assert reader.recv("HEARTBEAT", timeout_s=1.5) is None  # unsigned: nothing
        reader.sign(TOKEN)
        reader.heartbeat()
        assert reader.recv("HEARTBEAT", timeout_s=3.0) is not None
        reader.close()
        mav = live.runtime.mavlink
        assert mav is not None and mav.endpoints[0].reads_need_signing
    finally:
        live.stop()
