"""The pre-dive checks: arming refused by each failing check in turn, by name, over REST and MAVLink.

Two servers: one flying the nominal vehicle (the sensor faults, a leak, a stale link, the forced
arm, the depth zero), one whose saved profile has gains the validator finds unstable and whose
depth limit puts the scenario's plan beyond the pool (both named at once).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterator

import pytest

from acrov_client import AcrovClient, ApiError
from acrov_core.sensing.sample_check import SensorStatus
from acrov_core.signals import SensorSample
from acrov_server.control.disk_space import DiskReading
from acrov_server.control.prearm import PREARM_CHECKS, LoopInputs, failed, judged, loop_checks
from acrov_server.testing import LiveServer

from ..waiting import until
from .conftest import TOKEN, settings_for, wait_for
from .mavlink_gcs import Gcs, mavlink2

ARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM


# --- the checks themselves ------------------------------------------------------------------------
def _inputs(**change: Any) -> LoopInputs:
    status = SensorStatus(10.0, True, True, True, False, (), 0.0, 0.0)
    sample = SensorSample(10.0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    base: dict[str, Any] = dict(t_s=10.0, status=status, last_bad_t_s=-math.inf, link_lost=False, sample=sample,
                                depth_offset_m=0.0, simulated=False, power_stage_silent=False,
                                disk=DiskReading(int(5e9), "ok"), recording_stopped=False, wall_s=1.8e9)
    base.update(change)
    return LoopInputs(**base)


def _judge(x: LoopInputs, **settings: str) -> dict[str, str]:
    every: dict[str, Any] = {name: "on" for name in PREARM_CHECKS}
    every.update(settings)
    results = loop_checks(x, every, link_window_s=2.0, depth_tolerance_m=0.05, level_rad=0.26, still_radps=0.2)
    return {r.name: r.state for r in results}


def test_each_loop_check_fails_on_its_own_condition_and_only_then() -> None:
    assert set(_judge(_inputs()).values()) == {"pass"}
    cases = {
        "sensor_link": _inputs(last_bad_t_s=9.0),
        "depth_zero": _inputs(sample=SensorSample(10.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
        "attitude": _inputs(sample=SensorSample(10.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)),
        "thrusters": _inputs(power_stage_silent=True),
        "leak": _inputs(status=SensorStatus(10.0, True, True, True, True, (), 0.0, 0.0)),
        "disk": _inputs(disk=DiskReading(1000, "stop")),
        "clock": _inputs(wall_s=86400.0),
    }
    for name, x in cases.items():
        states = _judge(x)
        assert states[name] == "fail" and {s for n, s in states.items() if n != name} == {"pass"}, (name, states)
        assert _judge(x, **{name: "warn"})[name] == "warn" and _judge(x, **{name: "off"})[name] == "off"
    # A period without a fresh packet is no failure (a link's occasional loss); the link lost is.
    missing = SensorStatus(10.0, False, True, True, False, ("missing",), 0.1, 0.1)
    assert _judge(_inputs(status=missing))["sensor_link"] == "pass"
    assert _judge(_inputs(status=missing, link_lost=True))["sensor_link"] == "fail"
    # A disk below the warning level only is amber, whatever the setting.
    assert _judge(_inputs(disk=DiskReading(int(5e8), "low")))["disk"] == "warn"
    assert failed([judged("gains", "on", "unstable", "")])[0].reason == "unstable"


# --- over REST ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    # The gains' check is the second server's: this one never waits for the validator's worker to start.
    live = LiveServer(settings_for(tmp_path_factory.mktemp("prearm"), mavlink=("udpin:127.0.0.1:0",),
                                   prearm_gains="off", advice_depth_drift_mps=5e-4)).start()
    yield live
    live.stop()


@pytest.fixture
def rest(server: LiveServer) -> Iterator[AcrovClient]:
    with AcrovClient(server.url, token=TOKEN) as c:
        c.reset_sim(seed=1)
        c.disarm()
        yield c
        c.clear_sensor_faults()


def _refused(client: AcrovClient, **arm: Any) -> list[dict[str, str]]:
    with pytest.raises(ApiError) as refused:
        client.arm(**arm)
    assert refused.value.status == 409 and refused.value.code == "prearm_failed", refused.value.body
    checks: list[dict[str, str]] = refused.value.body["checks"]
    assert all(c["state"] == "fail" and c["reason"] for c in checks)
    return checks


def _state(client: AcrovClient, name: str) -> str:
    return next(c.state for c in client.prearm().checks if c.name == name)


def _invalid(frame: dict[str, Any]) -> bool:
    v = frame["validity"]
    return not (v["depth"]["valid"] and v["attitude"]["valid"])


def test_arming_is_refused_by_each_sensor_fault_and_the_leak_each_named(rest: AcrovClient) -> None:
    for kind in ("sensor_nan", "sensor_range", "depth_fault", "sensor_stuck", "link_cut"):
        rest.sensor_fault(kind)
        if kind == "link_cut":  # a period without a packet is no failure; the link lost is
            wait_for(rest, lambda f: any(a["code"] == "sensor_link_lost" for a in f["alerts"]))
        else:
            wait_for(rest, _invalid)
        checks = _refused(rest)
        assert [c["name"] for c in checks] == ["sensor_link"], (kind, checks)
        if kind == "link_cut":
            assert "no sensor packet is arriving" in checks[0]["reason"]
        assert not rest.prearm().ok
        rest.clear_sensor_faults()
    until(lambda: _state(rest, "sensor_link") == "pass", "the sensor link never valid again for 2 s")
    rest.sensor_fault("leak")
    wait_for(rest, lambda f: any(a["code"] == "leak" for a in f["alerts"]))
    checks = _refused(rest)
    assert [c["name"] for c in checks] == ["leak"] and "wet" in checks[0]["reason"]
    assert not rest.frame().armed


def test_a_forced_arm_is_recorded_with_the_checks_it_overrode(server: LiveServer, rest: AcrovClient) -> None:
    rest.sensor_fault("leak")
    wait_for(rest, lambda f: any(a["code"] == "leak" for a in f["alerts"]))
    assert rest.arm(force=True).armed
    frame = wait_for(rest, lambda f: any(a["code"] == "prearm_forced" for a in f["alerts"]))
    assert any("leak" in a["message"] for a in frame["alerts"] if a["code"] == "prearm_forced")
    events = server.settings.recordings_path / str(rest.health().run_id) / "events.jsonl"

    def forced() -> list[dict[str, Any]]:
        lines = events.read_text().splitlines() if events.exists() else []
        return [e for e in map(json.loads, lines) if e.get("kind") == "arm" and e.get("reason") == "forced"]

    until(lambda: bool(forced()), "no forced arm in events.jsonl")
    assert [c["name"] for c in forced()[0]["overridden"]] == ["leak"]
    rest.disarm()


def test_the_depth_zero_takes_the_surface_reading_and_refuses_under_water(rest: AcrovClient) -> None:
    offset = rest.zero_depth().depth_offset_m
    assert abs(offset) < 0.05 and rest.prearm().depth_offset_m == offset
    # Frames from the zero on read about zero at the surface (the sensor's noise aside).
    frame = wait_for(rest, lambda f: True)
    later = wait_for(rest, lambda f: f["seq"] > frame["seq"] + 5)
    assert abs(later["state"]["depth_m"]) < 0.02
    rest.arm()
    with pytest.raises(ApiError) as armed:
        rest.zero_depth()
    assert armed.value.status == 409 and "disarm first" in armed.value.messages()


def test_config_shows_each_checks_setting_and_the_advice_thresholds(rest: AcrovClient) -> None:
    config = rest.config()
    prearm = config.prearm
    assert list(prearm.checks) == list(PREARM_CHECKS)
    assert prearm.checks["leak"] == "on" and prearm.checks["depth_zero"] == "warn" and prearm.checks["gains"] == "off"
    assert prearm.link_window_s == 2.0
    advice = config.advice  # the settings as this server was started with them, and the sensor's datasheet
    assert advice.depth_drift_mps == 5e-4 and advice.payload_g == 30.0 and advice.reserve_fraction == 0.1
    assert advice.depth_noise_m == 0.002 and advice.noise_factor == 3.0


def test_mavlink_arming_is_refused_with_a_prearm_statustext_and_force_works_in_the_sim(
        server: LiveServer, rest: AcrovClient) -> None:
    mav = server.runtime.mavlink
    assert mav is not None
    port = next(e.local_address[1] for e in mav.endpoints if e.url.kind == "udpin")
    gcs = Gcs(f"udpout:127.0.0.1:{port}")
    try:
        gcs.heartbeat()
        assert gcs.recv("HEARTBEAT") is not None
        gcs.sign(TOKEN)  # after the first message: pymavlink replaces its parser when it sees MAVLink 2
        gcs.heartbeat()
        # This server's gains check is off: ARMING_CHECK is the mask without ArduPilot's parameters bit (32),
        # and the setting reads as PRE_GAINS = 2 (off).
        for name, expected in ((b"ARMING_CHECK", 25714.0 - 32), (b"PRE_GAINS", 2.0)):
            gcs.mav.param_request_read_send(1, 1, name, -1)
            value = gcs.recv("PARAM_VALUE", lambda m: m.param_id == name.decode())
            assert value is not None and value.param_value == expected, (name, value)
        rest.sensor_fault("leak")
        wait_for(rest, lambda f: any(a["code"] == "leak" for a in f["alerts"]))
        ack = gcs.command(ARM, 1)
        assert ack is not None and ack.result == mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
        text = gcs.text("PreArm: leak")
        assert text is not None and text.severity == mavlink2.MAV_SEVERITY_CRITICAL
        assert not rest.frame().armed
        ack = gcs.command(ARM, 1, 21196)  # ArduPilot's force
        assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
        assert rest.frame().armed or wait_for(rest, lambda f: f["armed"])
        gcs.command(ARM, 0)
    finally:
        gcs.close()
        leases = server.runtime.leases
        lease, _ = leases.acquire("test teardown", force=True)
        leases.release(lease.lease_id)


# --- the web side's checks: the gains and the plan -------------------------------------------------
def test_unstable_gains_and_a_plan_beyond_the_pool_refuse_the_arm_each_named(tmp_path: Path) -> None:
    profiles = tmp_path / "profiles"
    profiles.mkdir()
    (profiles / "sim.json").write_text(json.dumps({"controller": "pid", "gains": {"pid": {"depth_kp": 200.0}}}))
    settings = settings_for(tmp_path, record=False, start_disarmed=True, depth_max_m=0.2)
    live = LiveServer(settings).start()
    try:
        with AcrovClient(live.url, token=TOKEN) as client:
            checks = {c["name"]: c["reason"] for c in _refused(client)}
            assert set(checks) == {"gains", "plan"}, checks
            assert "unstable" in checks["gains"] and "depth" in checks["plan"]
            states = {c.name: c.state for c in client.prearm().checks}
            assert states["gains"] == states["plan"] == "fail" and states["sensor_link"] == "pass"
    finally:
        live.stop()
