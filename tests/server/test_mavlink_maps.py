"""The MAVLink maps without a server: addresses, modes, parameter names and values, PWM, targets, signing."""

from __future__ import annotations

import hashlib
import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import pytest

from acrov_core.controllers.registry import CONTROLLERS
from acrov_server.addresses import parse_endpoint
from acrov_server.mavlink.alert_notices import AlertNotices
from acrov_server.mavlink.arming import ARMING_ALL, ARMING_CHECKS, arming_check_value, default_prearm
from acrov_server.mavlink.commands import (
    ATTITUDE_RULE,
    LOCAL_IGNORE_REQUIRED,
    Refusal,
    depth_from_global,
    depth_from_local,
    pilot_command,
    pitch_from_attitude,
)
from acrov_server.mavlink.ftp import ERR_UNKNOWN_COMMAND, OP_NAK, nak_payload, parse_request
from acrov_server.mavlink.mode_map import SubMode, custom_mode_of, request_for
from acrov_server.mavlink.params import ParamError, failsafe_specs, gain_specs, markdown_table, prearm_specs
from acrov_server.settings import PREARM_CHECKS, CheckSetting
from acrov_server.mavlink.signing import SignedStreams, SigningParser, signing_key
from acrov_server.mavlink.streams import pwm_of, short_name, statustexts
from acrov_server.mavlink.transport import ByteBudget
from acrov_server.control.modes import Active, Mode
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

DOCS = Path(__file__).resolve().parents[2] / "docs" / "mavlink.md"


@pytest.mark.parametrize("url, problem", [("foo", "is not udpout"), ("udp:1.2.3.4:5", "is not udpout"),
                                           ("udpin:127.0.0.1", "give a host and a port"),
                                           ("udpin:127.0.0.1:70000", "[0, 65535]"),
                                           ("udpout:127.0.0.1:0", "needs the ground station's port"),
                                           ("udpout:0.0.0.0:14550", "not a wildcard")])
def test_a_bad_endpoint_url_says_what_is_allowed(url: str, problem: str) -> None:
    with pytest.raises(ValueError, match=problem.replace("[", r"\[").replace("]", r"\]")):
        parse_endpoint(url)


def test_endpoint_urls_parse_with_their_exposure() -> None:
    url = parse_endpoint("udpin:0.0.0.0:14550")
    assert (url.kind, url.host, url.port, url.listening, url.loopback) == ("udpin", "0.0.0.0", 14550, True, False)
    assert parse_endpoint("udpout:127.0.0.1:14550").loopback
    assert str(parse_endpoint("tcpin:[::1]:5760")) == "tcpin:[::1]:5760"


def test_acrov_serve_refuses_a_bad_mavlink_url_on_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from acrov_server.cli import main

    try:
        code = main(["serve", "--mavlink", "udp:x:1"])
    except SystemExit as exc:
        code = int(exc.code or 0)
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip().count("\n") == 0 and "--mavlink" in err and "udpout:HOST:PORT" in err


def test_modes_map_both_ways() -> None:
    assert custom_mode_of(Mode()) is SubMode.MANUAL
    assert custom_mode_of(Mode(Active.auto, False, True)) is SubMode.STABILIZE
    assert custom_mode_of(Mode(Active.auto, True, True)) is SubMode.ALT_HOLD
    assert custom_mode_of(Mode(Active.auto, True, False)) is SubMode.ALT_HOLD
    assert custom_mode_of(Mode(Active.auto, True, True), guided=True) is SubMode.GUIDED
    assert custom_mode_of(Mode(Active.trajectory, True, True)) is SubMode.AUTO
    assert custom_mode_of(Mode(Active.surface, True, True)) is SubMode.SURFACE
    assert custom_mode_of(Mode(Active.estop)) is SubMode.MANUAL
    assert [r.kind for r in map(request_for, (19, 0, 2, 4, 3, 9)) if r is not None] == ["manual", "stabilize", "hold", "hold",
                                                                    "trajectory", "surface"]
    assert request_for(1) is None and request_for(16) is None  # ACRO, POSHOLD


def test_every_gain_of_every_controller_has_a_unique_name_of_at_most_16_characters() -> None:
    every = []
    for name in CONTROLLERS:
        specs = gain_specs(name)
        assert len(specs) == len(CONTROLLERS[name].Gains.model_fields)
        names = [s.name for s in specs]
        assert len(set(names)) == len(names), name
        every += names
    every += [s.name for s in failsafe_specs()]
    assert all(len(n) <= 16 for n in every)
    assert len(set(every)) == len(every)
    assert "PID_DEPTH_KP" in every


def test_docs_list_every_parameter_name_as_the_code_makes_them() -> None:
    assert markdown_table() in DOCS.read_text()


def test_parameter_values_encode_and_decode_by_type() -> None:
    pid = {s.field: s for s in gain_specs("pid")}
    assert pid["depth_kp"].decode(float(_f32(4.89))) == 4.89  # a float32 carries 7 digits
    assert pid["anti_windup"].decode(1.0) is True and pid["anti_windup"].encode(False) == 0.0
    derivative = pid["depth_derivative"]
    assert derivative.encode("difference") == 1.0 and derivative.decode(0.0) == "observer"
    with pytest.raises(ParamError, match="0 observer, 1 difference"):
        derivative.decode(2.0)
    with pytest.raises(ParamError, match="neither 0 nor 1"):
        pid["anti_windup"].decode(2.0)
    with pytest.raises(ParamError, match="not a finite number"):
        pid["depth_kp"].decode(math.nan)
    adapt = {s.field: s for s in gain_specs("nasf")}["adapt"]
    assert adapt.encode((False, False, True, False, False, True)) == 36.0
    assert adapt.decode(36.0) == [False, False, True, False, False, True]
    with pytest.raises(ParamError, match="6-bit mask"):
        adapt.decode(64.0)
    substeps = {s.field: s for s in gain_specs("l1")}["substeps"]
    assert substeps.mav_type == mavlink2.MAV_PARAM_TYPE_INT32 and substeps.decode(20.0) == 20
    with pytest.raises(ParamError, match="not a whole number"):
        substeps.decode(2.5)


def _f32(x: float) -> float:
    import struct

    return struct.unpack("<f", struct.pack("<f", x))[0]


def test_pwm_scale_saturates_at_1100_and_1900() -> None:
    assert pwm_of(0.0, 2.0) == 1500 and pwm_of(2.0, 2.0) == 1900 and pwm_of(-2.0, 2.0) == 1100
    assert pwm_of(1.0, 2.0) == 1700 and pwm_of(9.0, 2.0) == 1900 and pwm_of(math.nan, 2.0) == 1500


def test_estimate_names_fit_named_value_float() -> None:
    # The estimates of l1_ext_sat (the longest list) and of nasf, as their frames carry them.
    keys = ["l1_theta_hat_depth_n", "l1_theta_hat_pitch_nm", "l1_sigma_hat_depth_n", "l1_sigma_hat_pitch_nm",
            "l1_eta_hat_depth_n", "l1_eta_hat_pitch_nm", "l1_u_a_depth_n", "l1_u_a_pitch_nm", "l1_u_m_depth_n",
            "l1_u_m_pitch_nm", "l1_predicted_depth_m", "l1_predicted_pitch_rad", "aug_u_p_depth_n",
            "aug_u_p_pitch_nm", "aug_depth_integral_n", "aug_pitch_integral_nm", "aug_u_p_unclipped_depth_n",
            "aug_u_p_unclipped_pitch_nm", "aug_clipped_depth", "aug_clipped_pitch", "nasf_mz_kg", "nasf_dz_nspm",
            "nasf_wmb_n", "nasf_mtheta_kgm2", "nasf_dtheta_nmsprad", "nasf_zgw_nm", "nasf_depth_integral_m_s",
            "nasf_pitch_integral_rad_s", "nasf_ya_depth_m", "nasf_ya_pitch_rad"]
    names = [short_name(k) for k in keys]
    assert all(0 < len(n) <= 10 for n in names) and len(set(names)) == len(names)
    assert short_name("l1_u_m_depth_n") == "LUMD"  # only the unit suffix goes: "u_m" is a name


def test_a_long_statustext_goes_in_chunks() -> None:
    one = statustexts(4, "short", chunk_id=3)
    assert len(one) == 1 and one[0].id == 0
    chunks = statustexts(4, "x" * 120, chunk_id=3)
    assert [c.chunk_seq for c in chunks] == [0, 1, 2] and {c.id for c in chunks} == {3}
    assert len(statustexts(4, "y" * 1000, chunk_id=3)) == 4


def test_manual_control_axes_as_ardusub() -> None:
    up = pilot_command(SimpleNamespace(x=0, y=0, z=1000, r=0, enabled_extensions=0), stamp=1.0)
    assert up.heave == -1.0  # throttle up: ascend; heave is positive down
    still = pilot_command(SimpleNamespace(x=500, y=-1000, z=500, r=250, enabled_extensions=1, s=-400), stamp=1.0)
    assert (still.heave, still.surge, still.sway, still.yaw, still.pitch) == (0.0, 0.5, -1.0, 0.25, -0.4)
    missing = pilot_command(SimpleNamespace(x=0x7FFF, y=0, z=0x7FFF, r=0, enabled_extensions=0), stamp=1.0)
    assert missing.neutral


def test_type_mask_rules_for_targets() -> None:
    local = SimpleNamespace(coordinate_frame=mavlink2.MAV_FRAME_LOCAL_NED, type_mask=LOCAL_IGNORE_REQUIRED, z=0.7)
    assert depth_from_local(local) == 0.7
    with pytest.raises(Refusal, match="x/lat, y/lon"):
        depth_from_local(SimpleNamespace(coordinate_frame=1, type_mask=LOCAL_IGNORE_REQUIRED & ~3, z=0.7))
    with pytest.raises(Refusal, match="ignores z"):
        depth_from_local(SimpleNamespace(coordinate_frame=1, type_mask=LOCAL_IGNORE_REQUIRED | 4, z=0.7))
    with pytest.raises(Refusal, match="MAV_FRAME_LOCAL_NED"):
        depth_from_local(SimpleNamespace(coordinate_frame=8, type_mask=LOCAL_IGNORE_REQUIRED, z=0.7))
    glob = SimpleNamespace(coordinate_frame=mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                           type_mask=LOCAL_IGNORE_REQUIRED, alt=-0.4)
    assert depth_from_global(glob) == 0.4
    with pytest.raises(Refusal, match="relative to the surface"):
        depth_from_global(SimpleNamespace(coordinate_frame=mavlink2.MAV_FRAME_GLOBAL_INT,
                                          type_mask=LOCAL_IGNORE_REQUIRED, alt=-0.4))
    q = [math.cos(0.05), 0.0, math.sin(0.05), 0.0]
    assert abs(pitch_from_attitude(SimpleNamespace(type_mask=ATTITUDE_RULE, q=q)) - 0.1) < 1e-12
    with pytest.raises(Refusal, match="body rates and the throttle"):
        pitch_from_attitude(SimpleNamespace(type_mask=0, q=q))
    with pytest.raises(Refusal, match="unit quaternion"):
        pitch_from_attitude(SimpleNamespace(type_mask=ATTITUDE_RULE, q=[0, 0, 0, 0]))


def test_the_key_is_mavproxys_passphrase_key_and_a_forged_timestamp_cannot_block_a_stream() -> None:
    from MAVProxy.modules.mavproxy_signing import SigningModule

    token = "test-token-0123456789"
    assert signing_key(token) == hashlib.sha256(token.encode()).digest()
    assert SigningModule.passphrase_to_key(None, token) == signing_key(token)  # MAVProxy's own derivation
    streams = SignedStreams()
    vehicle = SigningParser(key=signing_key(token), streams=streams, system_id=1, component_id=1)
    forger = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    forger.signing.secret_key, forger.signing.sign_outgoing = b"w" * 32, True
    forger.signing.timestamp = 2 ** 47  # far in the future, with the wrong key
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    gcs.signing.secret_key, gcs.signing.sign_outgoing = signing_key(token), True
    gcs.signing.timestamp = vehicle.signing.timestamp
    beat = gcs.heartbeat_encode(6, 8, 0, 0, 0)
    forged = forger.heartbeat_encode(6, 8, 0, 0, 0).pack(forger)
    assert not vehicle.parse_buffer(forged)[0]._signed
    genuine = beat.pack(gcs)
    assert vehicle.parse_buffer(genuine)[0]._signed  # pymavlink's own check would refuse it now
    assert not vehicle.parse_buffer(genuine)[0]._signed  # and a replay is refused


def test_a_byte_budget_refills_at_its_rate() -> None:
    now = [0.0]
    budget = ByteBudget(1000, clock=lambda: now[0])
    assert budget.take(1000) and not budget.take(1)
    now[0] = 0.5
    assert budget.take(500) and not budget.take(1)
    now[0] = 10.0
    assert budget.take(1000) and not budget.take(1)  # at most one second saved


def test_arming_check_is_all_while_every_check_runs_and_the_mask_of_those_that_do_otherwise() -> None:
    checks = ARMING_CHECKS
    assert arming_check_value(checks) == ARMING_ALL == 1  # today: none of them can be turned off
    assert {c.code for c in checks} == {"estop_latched", "sensor_link_lost", "input_not_neutral"}
    # A check that can be switched off (the named pre-arm checks to come) turns "all" into the mask of the others.
    off = (*checks[:2], replace(checks[2], enabled=lambda: False))
    assert arming_check_value(off) == checks[0].bits | checks[1].bits
    assert arming_check_value(tuple(replace(c, enabled=lambda: False) for c in checks)) == 0
    bits = [c.bits for c in checks]
    assert all(b and not b & ARMING_ALL for b in bits) and len({*bits}) == len(bits)


def test_arming_check_adds_the_pre_dive_checks_set_on_as_ardupilots_bits() -> None:
    every_on: dict[str, CheckSetting] = {name: "on" for name in PREARM_CHECKS}
    assert arming_check_value(prearm=every_on) == ARMING_ALL  # every check refuses: "all"
    # The defaults: depth zero, attitude and clock only warn, but their categories (baro, INS, system) are
    # still checked by the sensor link, the thrusters, the leak and the e-stop: every category is set.
    assert arming_check_value(prearm=default_prearm()) == ARMING_ALL
    # A category no check refuses in goes: the mask of the others (baro 2 + INS 16 + parameters 32 + RC 64
    # + logging 1024 + system 8192 + mission 16384 = 25714 in all).
    assert arming_check_value(prearm={**every_on, "plan": "warn"}) == 25714 - 16384  # mission
    assert arming_check_value(prearm={**every_on, "disk": "off", "gains": "warn"}) == 25714 - 1024 - 32
    assert arming_check_value(prearm={**every_on, "leak": "warn", "clock": "off"}) == ARMING_ALL  # system held
    names = [spec.name for spec in prearm_specs()]
    assert names[:len(PREARM_CHECKS)] == [f"PRE_{c.upper()}" for c in PREARM_CHECKS]
    assert all(len(n) <= 16 and spec.read_only for n, spec in zip(names, prearm_specs()))
    leak = next(spec for spec in prearm_specs() if spec.name == "PRE_LEAK")
    assert leak.choices == ("on", "warn", "off") and leak.encode("warn") == 1.0


def test_an_ftp_request_is_answered_by_a_nak_of_its_opcode_and_session() -> None:
    request = bytes([0xFF, 0xFF, 9, 3, 0, 0, 0, 0, 0, 0, 0, 0]) + b"/"
    nak = nak_payload(list(request))
    assert len(nak) == 251
    assert nak[:2] == [0, 0]  # seq + 1 wraps
    assert nak[2:7] == [9, OP_NAK, 1, 3, 0] and nak[12] == ERR_UNKNOWN_COMMAND
    assert parse_request(b"\x05") == (5, 0, 0)  # a short payload reads as zero-padded


def test_alert_texts_go_out_once_raised_and_a_flapping_alert_does_not_flood() -> None:
    notices = AlertNotices(repeat_after_s=60.0, update_every_s=10.0)
    warning, critical = mavlink2.MAV_SEVERITY_WARNING, mavlink2.MAV_SEVERITY_CRITICAL

    def due(text: str, t: float, *, raised: bool = False, cleared: bool = False, code: str = "overrun",
            severity: int = warning) -> bool:
        return notices.due(code, severity, text, t, raised=raised, cleared=cleared)

    assert due("overrun: 3 times", 0.0, raised=True)
    assert not due("overrun: 4 times", 5.0)  # a change waits 10 s after the raising
    assert due("overrun: 5 times", 10.0)
    assert not due("overrun: 3 times", 15.0)  # still within 10 s of the last change
    assert not due("overrun: 5 times", 25.0)  # the text last sent: not again
    assert due("overrun cleared", 30.0, cleared=True)
    # Raised again within a minute of its raising: not shown, nor its changes, nor its clearing.
    assert not due("overrun: 3 times", 40.0, raised=True)
    assert not due("overrun: 9 times", 55.0)
    assert not due("overrun cleared", 58.0, cleared=True)
    assert due("overrun: 3 times", 61.0, raised=True)  # a minute later it is news again
    # A critical alert is shown every time it rises.
    assert due("sensor_link_lost: no packet", 0.0, raised=True, code="sensor_link_lost", severity=critical)
    assert due("sensor_link_lost cleared", 1.0, cleared=True, code="sensor_link_lost")
    assert due("sensor_link_lost: no packet", 2.0, raised=True, code="sensor_link_lost", severity=critical)
