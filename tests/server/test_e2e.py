"""End to end: uvicorn on loopback (free port), the headless client, vehicle time at 20x."""

from __future__ import annotations

import base64
import io
import json
import os
import struct
import math
import socket
import threading
import time
from contextlib import redirect_stdout
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.sync.client import connect

from acrov_client import AcrovClient, ApiError
from acrov_core.controllers.registry import CONTROLLERS
from acrov_core.experiments.runner import run_scenario
from acrov_server.cli import main as cli_main
from acrov_server.web.protocol import WS_BUFFER_BYTES
from acrov_server.testing import port_is_free

from .conftest import TOKEN, wait_for

pytestmark = pytest.mark.e2e


def hold_at(c: AcrovClient, depth_m: float = 0.4) -> dict[str, Any]:
    """Auto depth and pitch at ``depth_m``, settled (within 1.5 cm for 3 s of vehicle time)."""
    c.set_mode(active="auto")
    c.setpoint(depth_m=depth_m, pitch_rad=0.0)
    since: list[float] = []

    def settled(f: dict[str, Any]) -> bool:
        if abs(f["state"]["depth_m"] - depth_m) > 0.015 or f["reference"]["depth_m"] != depth_m:
            since.clear()
            return False
        since.append(f["t"])
        return since[-1] - since[0] >= 3.0

    return wait_for(c, settled, timeout_s=30)


# --- auto depth, trajectories -------------------------------------------------------------
def test_auto_depth_holds_a_setpoint(client: AcrovClient) -> None:
    out = client.setpoint(depth_m=0.3)
    assert out.mode.auto_depth and not out.mode.auto_pitch and out.target_depth_m == 0.3
    frame = hold_at(client, 0.3)
    assert frame["mode"] == {"auto_depth": True, "auto_pitch": True, "active": "auto", "armed": True,
                             "vehicle_mode": None}
    assert frame["truth"]["depth_m"] == pytest.approx(0.3, abs=0.02)
    # the reference moved at bounded rate: it never jumped
    assert frame["reference"]["target_depth_m"] == 0.3


def test_setpoint_reference_is_rate_limited(client: AcrovClient) -> None:
    client.setpoint(depth_m=0.6)
    frames = []
    for f in client.telemetry(rate=1000):
        frames.append(f)
        if len(frames) > 30:
            break
    steps = [abs(b["reference"]["depth_m"] - a["reference"]["depth_m"]) for a, b in zip(frames, frames[1:])
             if b["seq"] == a["seq"] + 1]
    assert steps and max(steps) <= 0.1 * 0.1 + 1e-9  # 0.1 m/s at 10 Hz


def test_upload_start_follow_and_stop_a_trajectory(client: AcrovClient) -> None:
    csv = "t_s,depth_m,pitch_rad\n0,0.2,0\n10,0.3,0\n40,0.3,0\n"
    created = client.upload_trajectory_csv(csv, name="short")
    assert created.points == 3 and created.duration_s == 40
    assert any(t.id == created.id for t in client.trajectories())
    assert client.trajectory(created.id).trajectory.points[1].depth_m == 0.3
    started = client.start_trajectory(created.id)
    assert started.phase == "transition" and started.mode.active == "trajectory"
    running = wait_for(client, lambda f: (f["trajectory"] or {}).get("phase") == "running")
    assert running["reference"]["depth_m"] == pytest.approx(0.2, abs=1e-3)
    mid = wait_for(client, lambda f: f["trajectory"]["elapsed_s"] >= 20.0)
    assert mid["reference"]["depth_m"] == pytest.approx(0.3, abs=1e-9)
    assert mid["state"]["depth_m"] == pytest.approx(0.3, abs=0.05)
    mode = client.stop_trajectory()
    assert mode.active == "auto" and mode.auto_depth and mode.auto_pitch
    held = wait_for(client, lambda f: f["trajectory"] is None)
    assert held["reference"]["depth_m"] == pytest.approx(mid["reference"]["depth_m"], abs=1e-6)
    with pytest.raises(ApiError) as err:
        client.stop_trajectory()
    assert err.value.status == 409


def test_a_trajectory_ends_holding_its_last_point(client: AcrovClient) -> None:
    created = client.upload_trajectory({"name": "tiny", "points": [{"t_s": 0, "depth_m": 0.1, "pitch_rad": 0},
                                                                   {"t_s": 5, "depth_m": 0.15, "pitch_rad": 0}]})
    client.start_trajectory(created.id)
    done = wait_for(client, lambda f: (f["trajectory"] or {}).get("phase") == "finished")
    assert done["mode"]["active"] == "trajectory"
    assert done["reference"]["depth_m"] == pytest.approx(0.15)
    assert done["trajectory"]["elapsed_s"] == pytest.approx(5.0)


def test_dam_scan_is_generated_with_warnings_listed(client: AcrovClient) -> None:
    created = client.dam_scan(top_m=0.2, bottom_m=0.5, step_m=0.15, dwell_s=2.0)
    assert created.duration_s > 0 and isinstance(created.warnings, list)
    assert client.trajectory(created.id).name == "dam scan"


# --- gains and controllers ------------------------------------------------------------------
def test_edit_validate_revert_and_save_gains(client: AcrovClient, shared) -> None:
    hold_at(client, 0.3)
    before = client.controllers()
    pid = next(c for c in before.controllers if c.name == "pid")
    assert pid.gains_schema["properties"]["depth_kp"]["type"] == "number" and pid.defaults["depth_kp"] == 4.89
    verdict = client.validate_gains({"depth_kp": 6.0})
    assert verdict.ok and verdict.gains["depth_kp"] == 6.0
    assert client.controllers().controllers[0].current["depth_kp"] == pid.current["depth_kp"]  # dry run
    refused = client.validate_gains({"depth_kp": -1.0})
    assert not refused.ok and any("depth_kp" in e for e in refused.errors)
    applied = client.patch_gains({"depth_kp": 6.0})
    assert applied.ok and isinstance(applied.warnings, list)
    assert client.controllers().controllers[0].current["depth_kp"] == 6.0
    reverted = client.revert_gains()
    assert reverted.gains["depth_kp"] == pid.current["depth_kp"]
    client.patch_gains({"depth_ki": 0.5})
    saved = client.save_gains()
    assert saved.path is not None
    profile = json.loads(Path(saved.path).read_text())
    assert profile["controller"] == "pid" and profile["gains"]["pid"]["depth_ki"] == 0.5
    client.patch_gains({"depth_ki": pid.defaults["depth_ki"]})
    Path(saved.path).unlink()  # the shared server's other tests start from the defaults


def test_saved_profile_is_loaded_at_the_next_start(make_server) -> None:
    first = make_server()
    with AcrovClient(first.url, token=TOKEN) as c:
        c.patch_gains({"depth_kd": 12.5})
        c.save_gains()
    second = make_server()
    with AcrovClient(second.url, token=TOKEN) as c:
        assert c.controllers().controllers[0].current["depth_kd"] == 12.5


def test_gains_that_held_become_the_revert_point(client: AcrovClient) -> None:
    client.patch_gains({"pitch_kp": 0.12})
    t0 = client.state()["t"]
    wait_for(client, lambda f: f["t"] > t0 + 12.0 and not any(a["code"] == "saturation" for a in f["alerts"]))
    wait_for(client, lambda f: f["t"] > t0 + 25.0)
    client.patch_gains({"pitch_kp": 0.2})
    assert client.revert_gains().gains["pitch_kp"] == pytest.approx(0.12)
    client.patch_gains({"pitch_kp": 0.1})


def test_switch_controllers_at_depth_without_a_jump(client: AcrovClient) -> None:
    client.switch_controller("pid")  # the shared server keeps what earlier tests flew
    hold_at(client, 0.4)
    other = next((n for n in CONTROLLERS if n != "pid"), "pid")
    # A reader thread drains the stream while the switch happens, so it holds the last period
    # under the old controller and the first under the new one, whatever the wall-clock timing.
    frames: list[dict[str, Any]] = []
    done = threading.Event()

    def read() -> None:
        for f in client.telemetry(rate=1000):
            frames.append(f)
            if sum(x["controller"] == other for x in frames) >= 5 or done.is_set():
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    deadline = time.monotonic() + 10
    while not frames and time.monotonic() < deadline:
        time.sleep(0.01)
    client.switch_controller(other)
    reader.join(timeout=20)
    done.set()
    i = next(k for k, f in enumerate(frames) if f["controller"] == other)
    assert i >= 1
    last_old, first_new = frames[i - 1], frames[i]
    assert last_old["controller"] == "pid" and first_new["seq"] == last_old["seq"] + 1
    assert abs(first_new["applied"]["tau_z_n"] - last_old["applied"]["tau_z_n"]) < 0.15
    assert abs(first_new["applied"]["tau_theta_nm"] - last_old["applied"]["tau_theta_nm"]) < 0.02
    assert all(abs(f["state"]["depth_m"] - 0.4) < 0.03 for f in frames[i:])
    client.switch_controller("pid")


# --- events, e-stop, surface, manual --------------------------------------------------------
def test_inject_an_impact(client: AcrovClient, shared) -> None:
    hold_at(client, 0.4)
    depth0 = client.state()["truth"]["depth_m"]
    event = client.impact(6.0, duration_s=0.3)
    peak = 0.0
    for f in client.telemetry(rate=1000):
        peak = max(peak, f["truth"]["depth_m"] - depth0)
        if f["t"] > event.t_s + 3.0:
            break
    assert peak > 0.04  # a 1.8 N s kick moves it about 15 cm open loop
    meta = json.loads((shared.runtime.supervisor.recorder.path / "meta.json").read_text())
    assert meta["impacts"] and meta["impacts"][-1]["force_n"] == 6.0
    client.buoyancy_change(0.2)


def test_an_impact_off_centre_pitches_the_vehicle(client: AcrovClient, shared) -> None:
    """A push on the top of the hull ahead of its centre (a hand, ch. 8.2) gives a moment as well."""
    client.switch_controller("pid")  # the shared server keeps what earlier tests flew
    hold_at(client, 0.4)
    pitch0 = client.state()["truth"]["pitch_rad"]
    # The stream is open before the push, so that no period of the swing is missed however slowly it connects.
    frames = client.telemetry(rate=1000)
    next(frames)
    event = client.impact(6.0, duration_s=0.3, lever_arm_m=(0.03, 0.0, -0.076))
    swing = 0.0
    for f in frames:
        if f["t"] >= event.t_s:
            swing = max(swing, abs(f["truth"]["pitch_rad"] - pitch0))
        if f["t"] > event.t_s + 3.0:
            break
    frames.close()
    assert swing > 0.02  # more than a degree
    meta = json.loads((shared.runtime.supervisor.recorder.path / "meta.json").read_text())
    assert meta["impacts"][-1]["lever_arm_m"] == [0.03, 0.0, -0.076]


def test_estop_zeroes_all_thrusters_at_once_and_needs_a_rearm(client: AcrovClient) -> None:
    hold_at(client, 0.3)
    client.manual(surge=0.5)
    mode = client.estop()
    assert mode.active == "estop"
    frame = wait_for(client, lambda f: f["mode"]["active"] == "estop")
    assert frame["thrust_n"] == [0.0] * 6
    assert any(a["code"] == "estop" and a["severity"] == "critical" for a in frame["alerts"])
    for call in (lambda: client.set_mode(auto_depth=True), lambda: client.setpoint(depth_m=0.2),
                 lambda: client.surface()):
        with pytest.raises(ApiError) as err:
            call()
        assert err.value.status == 409 and "re-arm" in err.value.messages()
    assert client.rearm().active == "manual"
    frame = wait_for(client, lambda f: f["mode"]["active"] == "manual")
    assert not any(a["code"] == "estop" for a in frame["alerts"])


def test_surface_ascends_then_turns_the_thrusters_off(client: AcrovClient) -> None:
    hold_at(client, 0.25)
    assert client.surface().active == "surface"
    frame = wait_for(client, lambda f: any(a["code"] == "surfaced" for a in f["alerts"]), timeout_s=30)
    # Raised at a measured 2 cm; this reader may see a later period, a few mm of sensor noise away.
    assert frame["state"]["depth_m"] <= 0.03
    later = wait_for(client, lambda f: f["seq"] > frame["seq"] + 2)
    assert later["thrust_n"][4:] == [0.0, 0.0]
    assert client.set_mode(active="manual").active == "manual"


def test_manual_input_maps_to_thrust_and_goes_neutral_when_stale(client: AcrovClient) -> None:
    client.manual()  # neutral first: after an arm or a re-arm the stick must pass through neutral
    assert client.manual(heave=0.5, surge=0.4).applied
    frame = wait_for(client, lambda f: f["thrust_n"][4] > 0)
    assert frame["thrust_n"][4] == pytest.approx(0.55) and frame["thrust_n"][5] == pytest.approx(0.55)
    assert frame["thrust_n"][0] > 0
    time.sleep(0.6)  # wall clock: older than 0.5 s
    frame = wait_for(client, lambda f: f["thrust_n"] == [0.0] * 6)
    assert any(a["code"] == "input_stale" for a in frame["alerts"])


def test_heave_input_moves_the_held_depth(client: AcrovClient) -> None:
    client.setpoint(depth_m=0.3)
    target0 = client.state()["reference"]["target_depth_m"]
    t0 = client.state()["t"]
    client.manual()  # neutral first (the stick's rule after a re-arm)
    for _ in range(5):
        client.manual(heave=1.0)
        time.sleep(0.05)
    frame = client.state()
    client.manual()  # the stick back to neutral: a deflected one left stale would hold the shared vehicle in 3 s
    moved = frame["reference"]["target_depth_m"] - target0
    assert 0 < moved <= 0.1 * (frame["t"] - t0) + 1e-6


# --- security ---------------------------------------------------------------------------------
WRITES = [("PUT", "/api/mode", {"auto_depth": True}), ("PUT", "/api/setpoint", {"depth_m": 0.2}),
          ("POST", "/api/manual", {}), ("POST", "/api/estop", None), ("POST", "/api/surface", None),
          ("PUT", "/api/controller", {"name": "pid"}), ("PATCH", "/api/controller/gains", {"depth_kp": 5}),
          ("POST", "/api/controller/gains/revert", None), ("POST", "/api/controller/gains/save", None),
          ("POST", "/api/trajectories", {"name": "x", "points": [{"t_s": 0, "depth_m": 0.1, "pitch_rad": 0}]}),
          ("POST", "/api/trajectories/dam-scan", {}), ("POST", "/api/trajectories/scenario/start", None),
          ("POST", "/api/trajectories/stop", None), ("DELETE", "/api/trajectories/scenario", None),
          ("POST", "/api/sim/events", {"kind": "impact", "force_n": 1}),
          ("POST", "/api/sim/reset", {}), ("POST", "/api/lease", {"client": "x"}),
          ("POST", "/api/lease/heartbeat", None), ("DELETE", "/api/lease", None)]


def test_writes_need_the_token_reads_do_not(shared) -> None:
    with AcrovClient(shared.url, token=TOKEN) as pilot:  # a fresh vehicle: no failsafe timer left by earlier tests
        pilot.reset_sim()
    mode_before = httpx.get(f"{shared.url}/api/mode").json()
    with httpx.Client(base_url=shared.url) as http:
        for method, path, body in WRITES:
            for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": TOKEN}):
                r = http.request(method, path, json=body, headers=headers)
                assert r.status_code == 401, (method, path, headers, r.text)
        for path in ("/api/health", "/api/state", "/api/alerts", "/api/mode", "/api/controllers",
                     "/api/trajectories", "/api/runs", "/api/config", "/openapi.json", "/docs"):
            assert http.get(path).status_code == 200, path
    assert httpx.get(f"{shared.url}/api/mode").json() == mode_before


def test_lease_and_heartbeat_rules(make_server) -> None:
    server = make_server(heartbeat_timeout_s=0.6, lease_expiry_s=2.0)
    with AcrovClient(server.url, token=TOKEN) as pilot, AcrovClient(server.url, token=TOKEN) as other:
        lease = pilot.acquire_lease("console")
        assert lease.expires_s == pytest.approx(2.0, abs=0.1) and lease.heartbeat_s == 10.0
        with pytest.raises(ApiError) as err:
            other.setpoint(depth_m=0.2)
        assert err.value.status == 409 and "console" in err.value.messages()
        with pytest.raises(ApiError) as err:
            other.acquire_lease("script")
        assert err.value.status == 409
        pilot.setpoint(depth_m=0.2)
        # heartbeat lost: manual axes neutral, auto axes keep holding, alert
        pilot.set_mode(auto_depth=False, auto_pitch=True)
        pilot.manual(heave=1.0)
        wait_for(pilot, lambda f: f["thrust_n"][4] > 0.3)
        with pilot.keep_lease(0.2):  # input kept fresh, heartbeat alive
            for _ in range(8):
                pilot.manual(heave=1.0)
                time.sleep(0.1)
        frame = wait_for(pilot, lambda f: any(a["code"] == "heartbeat_lost" for a in f["alerts"]), timeout_s=5)
        # Not before the 0.6 s timeout: the server's own age of the last heartbeat says so
        # (the lease expires 2 s after it, and the frame says how long is left).
        assert frame["lease"] is not None and 2.0 - frame["lease"]["expires_s"] >= 0.6
        assert frame["mode"]["auto_pitch"] and frame["reference"]["target_pitch_rad"] is not None
        # e-stop never needs the lease
        assert other.estop().active == "estop"
        # expiry frees the vehicle for others
        wait_for(other, lambda f: any(a["code"] == "lease_expired" for a in f["alerts"]), timeout_s=5)
        assert other.rearm().active == "manual"
        taken = other.acquire_lease("script")
        with pytest.raises(ApiError):
            pilot.heartbeat()
        pilot.lease_id = None
        forced = pilot.acquire_lease("console", force=True)
        assert forced.lease_id != taken.lease_id
        pilot.release_lease()
        other.lease_id = None
        other.setpoint(depth_m=0.2)


# --- bad input -------------------------------------------------------------------------------
def raw(c: AcrovClient, method: str, path: str, text: str, content_type: str = "application/json") -> httpx.Response:
    return c.http.request(method, path, content=text.encode(), headers={"Content-Type": content_type})


BAD = [
    ("PUT", "/api/setpoint", '{"depth_m": NaN}', "depth_m"),
    ("PUT", "/api/setpoint", '{"pitch_rad": Infinity}', "pitch_rad"),
    ("PUT", "/api/setpoint", '{"depth_m": 5.0}', "depth limits"),
    ("PUT", "/api/setpoint", '{"depth_m": -0.1}', "depth limits"),
    ("PUT", "/api/setpoint", '{"pitch_rad": 0.5}', "envelope"),
    ("PUT", "/api/setpoint", '{}', "depth_m"),
    ("PUT", "/api/setpoint", '{"depth": 0.2}', "depth"),
    ("PUT", "/api/setpoint", "not json", "JSON"),
    ("PUT", "/api/mode", '{"active": "flying"}', "active"),
    ("PUT", "/api/mode", '{"active": "estop"}', "POST /api/estop"),
    ("PUT", "/api/mode", '{"active": "vehicle"}', "vehicle_mode"),
    ("PUT", "/api/mode", '{"active": "vehicle", "vehicle_mode": "cruise"}', "vehicle_mode"),
    ("PUT", "/api/mode", '{"active": "manual", "vehicle_mode": "alt_hold"}', "vehicle_mode"),
    ("POST", "/api/manual", '{"heave": 1.5}', "heave"),
    ("POST", "/api/manual", '{"yaw": NaN}', "yaw"),
    ("PATCH", "/api/controller/gains", '{"depth_kp": -1}', "depth_kp"),
    ("PATCH", "/api/controller/gains", '{"depth_kp": NaN}', "depth_kp"),
    ("PATCH", "/api/controller/gains", '{"depth_kp": 1e9}', "depth_kp"),
    ("PATCH", "/api/controller/gains", '{"no_such_gain": 1}', "no_such_gain"),
    ("PATCH", "/api/controller/gains", '[1, 2]', "body"),
    ("PUT", "/api/controller", '{"name": "nope"}', "unknown controller"),
    ("PUT", "/api/controller", '{"name": "pid", "gains": {"pitch_kd": -3}}', "pitch_kd"),
    ("POST", "/api/trajectories",
     '{"name": "x", "points": [{"t_s": 0, "depth_m": 0.1, "pitch_rad": 0}, {"t_s": 0, "depth_m": 0.2, "pitch_rad": 0}]}',
     "strictly increasing"),
    ("POST", "/api/trajectories", '{"name": "x", "points": [{"t_s": 0, "depth_m": NaN, "pitch_rad": 0}]}', "depth_m"),
    ("POST", "/api/trajectories", '{"name": "x", "points": [{"t_s": 0, "depth_m": 2.0, "pitch_rad": 0}]}', "depth"),
    ("POST", "/api/trajectories",
     '{"name": "x", "points": [{"t_s": 0, "depth_m": 0.3, "pitch_rad": 0}, {"t_s": 30, "depth_m": 0.3, "pitch_rad": 0.5}]}',
     "pitch"),
    ("POST", "/api/trajectories",
     '{"name": "x", "points": [{"t_s": 0, "depth_m": 0.0, "pitch_rad": 0}, {"t_s": 1, "depth_m": 0.9, "pitch_rad": 0}]}',
     "thruster"),
    ("POST", "/api/trajectories", "{", "JSON"),
    ("POST", "/api/sim/events", '{"kind": "impact", "force_n": NaN}', "force_n"),
    ("POST", "/api/sim/events", '{"kind": "meteor"}', "kind"),
    ("POST", "/api/sim/reset", '{"controller": "nope"}', "unknown controller"),
    ("POST", "/api/trajectories/dam-scan", '{"top_m": 0.8, "bottom_m": 0.2}', "bottom"),
    ("POST", "/api/lease", '{"client": ""}', "client"),
]


def test_a_vehicle_mode_on_the_simulator_is_409_and_changes_nothing(client: AcrovClient) -> None:
    before = client.mode()
    r = raw(client, "PUT", "/api/mode", '{"active": "vehicle", "vehicle_mode": "alt_hold"}')
    assert r.status_code == 409 and r.json()["code"] == "not_supported", r.text
    assert "has no modes of its own" in r.json()["detail"]
    assert client.mode() == before


def test_bad_input_is_422_naming_the_field_and_changes_nothing(client: AcrovClient) -> None:
    client.setpoint(depth_m=0.2)
    before = (client.mode(), client.controllers().controllers[0].current, len(client.trajectories()),
              client.state()["reference"]["target_depth_m"])
    for method, path, body, expected in BAD:
        r = raw(client, method, path, body)
        assert r.status_code == 422, (path, body, r.status_code, r.text)
        detail = r.json()["detail"]
        text = json.dumps(detail)
        assert expected.lower() in text.lower(), (path, body, text)
    csv_cases = [("t_s,depth_m\n0,0\n", "header"), ("t_s,depth_m,pitch_rad\n0,0.1,zero\n", "line"),
                 ("t_s,depth_m,pitch_rad\n0,0.1,0\n5,0.2,0\n3,0.2,0\n", "increasing")]
    for text, expected in csv_cases:
        r = raw(client, "POST", "/api/trajectories?name=x", text, "text/csv")
        assert r.status_code == 422 and expected in r.text.lower(), r.text
    many = "t_s,depth_m,pitch_rad\n" + "".join(f"{i},0.1,0\n" for i in range(100_001))
    r = raw(client, "POST", "/api/trajectories?name=x", many, "text/csv")
    assert r.status_code == 422 and "100000" in r.text
    points = json.dumps({"name": "x", "points": [{"t_s": i, "depth_m": 0.1, "pitch_rad": 0} for i in range(100_001)]})
    r = raw(client, "POST", "/api/trajectories", points)
    assert r.status_code == 422 and "100000" in r.text
    assert client.http.get("/api/trajectories/nope").status_code == 404
    assert client.http.get("/api/runs/..%2Fetc").status_code == 404
    after = (client.mode(), client.controllers().controllers[0].current, len(client.trajectories()),
             client.state()["reference"]["target_depth_m"])
    assert after == before


def test_bad_telemetry_rate_is_refused(shared) -> None:
    url = shared.url.replace("http", "ws") + "/ws/telemetry?rate=0"
    with connect(url) as ws:
        with pytest.raises(Exception):
            ws.recv(timeout=2)
    assert ws.close_code == 1008


# --- telemetry ------------------------------------------------------------------------------
def test_frames_carry_every_field(client: AcrovClient) -> None:
    from acrov_server.web.schemas import TelemetryFrame

    frames = [f for f, _ in zip(client.telemetry(rate=1000), range(10))]
    for f in frames:
        TelemetryFrame.model_validate(f)
    seqs = [f["seq"] for f in frames]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert set(frames[0]["state"]) == {"depth_m", "pitch_rad", "roll_rad", "yaw_rad", "x_m", "y_m", "depth_rate_mps",
                                       "pitch_rate_radps", "roll_rate_radps", "yaw_rate_radps", "valid"}
    assert len(frames[0]["thrust_n"]) == 6 and len(frames[0]["saturated"]) == 6 and frames[0]["dropped"] == 0


def test_telemetry_rate_is_in_wall_clock(client: AcrovClient) -> None:
    """?rate=10 is per wall second, judged by the frames themselves (their seq and the server's wall stamps).

    The loop runs 200 periods per wall second here (10 Hz at 20x): a rate in vehicle time would send
    every period. Subscriber.due sends a frame at most a quarter interval early and never runs ahead,
    so n frames span at least n - 2.25 intervals of the server's clock.
    """
    frames = [f for f, _ in zip(client.telemetry(rate=10), range(8))]
    seqs, walls = [f["seq"] for f in frames], [f["wall"] for f in frames]
    assert all(b > a for a, b in zip(seqs, seqs[1:])) and all(b > a for a, b in zip(walls, walls[1:]))
    assert all(f["dropped"] == 0 for f in frames)  # the periods between are decimated, not dropped
    assert walls[-1] - walls[0] >= (len(frames) - 2.25) * 0.1 - 0.02  # (the stamp is the period's, not the send's)
    # Many periods per frame sent: about 20 at 200 periods per wall second; 2 leaves room for a loop
    # that a loaded machine slows tenfold.
    assert seqs[-1] - seqs[0] >= 2 * (len(frames) - 1)


class RawWebSocket:
    """A WebSocket client that reads only when told (the websockets client reads ahead in a thread)."""

    def __init__(self, port: int, path: str) -> None:
        self.sock = socket.socket()
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        self.sock.connect(("127.0.0.1", port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n")
                          .encode())
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            self.buf += self.sock.recv(4096)
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        assert head.startswith(b"HTTP/1.1 101"), head

    def _need(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(1 << 16)
            if not chunk:
                raise ConnectionError("closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def recv(self) -> dict[str, Any]:
        b0, b1 = self._need(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack("!H", self._need(2))[0]
        elif n == 127:
            n = struct.unpack("!Q", self._need(8))[0]
        payload = self._need(n)
        assert b0 & 0x0F == 1, "text frame"
        return json.loads(payload)

    def close(self) -> None:
        self.sock.close()


def test_a_stalled_client_skips_frames_never_gets_stale_ones_and_slows_nobody(make_server) -> None:
    server = make_server(telemetry_queue=4, time_scale=20.0)
    slow = RawWebSocket(server.port, "/ws/telemetry?rate=1000")
    try:
        with AcrovClient(server.url, token=TOKEN) as c:
            fast = []
            t0 = time.monotonic()
            # 3 s during which the slow client reads nothing. At 20 frames/s the 4-frame queue gives the
            # reader 200 ms of slack, so its own scheduling on a loaded machine does not count as loss.
            for f in c.telemetry(rate=20):
                fast.append(f)
                if time.monotonic() - t0 > 3.0:
                    break
            assert fast[-1]["dropped"] == 0  # the reader lost nothing to the stalled one
            seqs = [f["seq"] for f in fast]
            assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        # Now read. First what the kernel's buffers held (at most a few dozen frames), then only
        # frames younger than the age limit, the skipped ones counted.
        slow.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        received: list[tuple[float, dict[str, Any]]] = []
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and len(received) < 400:
            frame = slow.recv()
            received.append((time.time(), frame))
        # The frames sent after the stall carry the count of the ~600 periods it skipped.
        skipped = [i for i, (_, f) in enumerate(received) if f["dropped"] > 100]
        assert skipped
        buffered = skipped[0]
        # What sat in the shallow send buffers when it stalled: ours (transport, kernel doubled) and its own.
        # Counted with the smallest of those frames (their size varies: alerts come and go).
        frame_bytes = min(len(json.dumps(f, separators=(",", ":"))) for _, f in received[:buffered + 1])
        assert buffered <= (3 * WS_BUFFER_BYTES + 2 * 4096) / frame_bytes + 2
        ages = [now - f["wall"] for now, f in received[buffered:]]
        assert max(ages) < 1.0 + 0.5  # the age limit, and this test's own reading
        seqs = [f["seq"] for _, f in received]
        assert seqs == sorted(seqs)
    finally:
        slow.close()


# --- recording, reproduction, lifecycle ------------------------------------------------------
def test_the_recording_after_a_run(client: AcrovClient, shared) -> None:
    run_id = client.reset_sim(seed=4).run_id
    assert run_id is not None
    client.setpoint(depth_m=0.3)
    client.impact(2.0)
    wait_for(client, lambda f: f["t"] >= 20.0)
    runs = client.runs()
    current = next(r for r in runs if r.id == run_id)
    assert current.active and current.scenario == "nominal" and current.seed == 4
    detail = client.run(run_id)
    assert detail.metrics is not None and detail.metrics.rms_force_n is not None and detail.metrics.rms_force_n > 0
    assert detail.metrics_error is None
    csv_text = client.run_csv(run_id)
    assert csv_text.startswith("t_s,depth_m,pitch_rad") and csv_text.count("\n") >= 200
    path = shared.runtime.settings.recordings_path / run_id
    events = [json.loads(x)["kind"] for x in (path / "events.jsonl").read_text().splitlines()]
    assert {"reset", "setpoint", "mode", "impact"} <= set(events)
    out = io.StringIO()
    with redirect_stdout(out):
        assert cli_main(["recording", "metrics", str(path), "--json", "--until", "20"]) == 0
    assert json.loads(out.getvalue())["rms_force_n"] > 0


def test_a_seeded_nominal_run_through_the_server_gives_acrov_runs_metrics(make_server) -> None:
    server = make_server(time_scale=200.0)
    expected = run_scenario("nominal", "pid", seed=7).summary()
    with AcrovClient(server.url, token=TOKEN) as c:
        reset = c.reset_sim(seed=7, controller="pid", default_gains=True, trajectory_id="scenario")
        assert reset.mode.active == "trajectory" and reset.run_id is not None
        wait_for(c, lambda f: f["t"] >= 180.0, timeout_s=60, rate=5)
        got = c.run(reset.run_id, until_s=180.0).metrics
    assert got is not None
    assert got.model_dump(mode="json") == {k: v for k, v in expected.items() if k not in ("scenario", "controller", "seed", "duration_s")}


def test_ports_and_threads_are_released(make_server, tmp_path) -> None:
    from acrov_server.testing import LiveServer

    from .conftest import settings_for

    before = threading.active_count()
    server = LiveServer(settings_for(tmp_path)).start()
    port = server.port
    assert not port_is_free(port)
    server.stop()
    assert not server.thread.is_alive() and port_is_free(port)
    deadline = time.monotonic() + 5
    while threading.active_count() > before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert threading.active_count() <= before
    assert math.isfinite(port)


# --- sensor faults and their failsafes, through the API -------------------------------------
def test_a_cut_link_disarms_and_the_vehicle_rearms_once_it_is_back(client: AcrovClient) -> None:
    hold_at(client, 0.3)
    # Until cleared: the arm's pre-arm checks may wait for the validator's worker (seconds at its first run).
    event = client.sensor_fault("link_cut")
    assert [f.kind for f in client.sensor_faults()] == ["link_cut"]
    lost = wait_for(client, lambda f: not f["armed"] and any(a["code"] == "sensor_link_lost" for a in f["alerts"]))
    assert lost["t"] > event.t_s and all(t == 0.0 for t in lost["thrust_n"])
    with pytest.raises(ApiError) as refused:
        client.arm()
    assert refused.value.status == 409 and refused.value.code == "prearm_failed"
    assert [c["name"] for c in refused.value.body["checks"]] == ["sensor_link"]
    assert client.clear_sensor_faults() == 1
    back = client.frame().t
    # Back, and valid for the pre-arm window (2 s of vehicle time).
    wait_for(client, lambda f: f["t"] > back + 2.2 and not any(a["code"] == "sensor_link_lost" for a in f["alerts"]))
    assert client.sensor_faults() == []
    client.manual()
    assert client.arm().armed


def test_a_bad_sensor_fault_is_422_naming_the_field_and_nothing_is_injected(client: AcrovClient) -> None:
    for body, field in (({"kind": "sensor_nan", "duration_s": -1}, "duration_s"),
                        ({"kind": "sensor_melted"}, "kind")):
        with pytest.raises(ApiError) as refused:
            client.request("POST", "/api/sim/events", json=body)
        assert refused.value.status == 422 and field in str(refused.value), refused.value
    assert client.sensor_faults() == []
    client.sensor_fault("depth_fault", delay_s=600)
    assert client.clear_sensor_faults() == 1 and client.sensor_faults() == []


def test_an_answer_comes_with_the_state_its_command_made(client: AcrovClient) -> None:
    """Through the API: the state read right after an accepted command's answer is the one it made."""
    for i in range(20):
        depth = 0.2 + 0.01 * i
        client.setpoint(depth_m=depth)
        state = client.state()
        assert state["mode"]["auto_depth"] and state["reference"]["target_depth_m"] == pytest.approx(depth)
        client.set_mode(active="manual")
        assert client.mode().active == "manual" and client.state()["mode"]["active"] == "manual"
    client.sensor_fault("depth_fault", delay_s=600)
    assert [f.kind for f in client.sensor_faults()] == ["depth_fault"]
    assert client.clear_sensor_faults() == 1 and client.sensor_faults() == []
