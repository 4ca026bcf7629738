"""End to end on the emulated ArduSub: ``acrov emulate --protocol ardusub`` and ``acrov serve --backend ardusub``.

One emulator and one server for the module, in real time (subprocesses, as the vehicle and
the topside computer are two machines). The thesis' profile scaled to the BlueROV2 against the
simulator is ``tests/server/test_ardusub_profile.py`` (in process, compressed time, no sample
missed) and, served in real time for every controller, ``benchmarks/ardusub_profiles.py``; the
scenario's plan is still flown here once (the recording the rerun reads).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Iterator

import httpx
import pytest

from acrov_server.testing import ArdusubEmulator, HardwareServer, spawn_ardusub_emulator, spawn_server

from ..waiting import until
from .mavlink_gcs import Gcs, mavlink2
from .test_hardware_link_e2e import _alerted, _fly_profile

pytestmark = pytest.mark.e2e

TOKEN = "ardusub-test-token-0123456789"
# Real time: compressed, the served loop's wake-ups and the UDP hops leave periods without a new sample on a
# loaded machine (docs/ardusub.md, "Measured").
SCALE = 1.0
PLAN_S = 8.0


class Pair:
    def __init__(self, emulator: ArdusubEmulator, server: HardwareServer, runs: Path) -> None:
        self.emulator, self.server, self.runs = emulator, server, runs
        self.api = httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=10.0)
        self.control = httpx.Client(base_url=emulator.control, timeout=10.0)

    def truth(self) -> dict[str, Any]:
        return self.control.get("/truth").json()

    def frame(self) -> dict[str, Any]:
        return self.api.get("/api/state").json()

    def link(self) -> dict[str, Any]:
        link = self.api.get("/api/health").json()["link"]
        assert link is not None
        return link

    def arm(self) -> None:
        self.api.post("/api/manual", json={}).raise_for_status()
        self.api.post("/api/arm").raise_for_status()
        until(lambda: self.truth()["autopilot"]["armed"], "the vehicle armed")


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Pair]:
    folder = tmp_path_factory.mktemp("ardusub")
    emulator = spawn_ardusub_emulator(folder, "--time-scale", str(SCALE), "--seed", "3")
    try:
        server = spawn_server(folder, "--backend", "ardusub", "--vehicle", emulator.vehicle, "--plant",
                              "bluerov2-heavy", "--scenario", "bluerov2-nominal", "--time-scale", str(SCALE),
                              "--mavlink", "udpin:127.0.0.1:0", token=TOKEN)
    except Exception:
        emulator.stop()
        raise
    p = Pair(emulator, server, folder / "runs")
    yield p
    p.api.close()
    p.control.close()
    server.stop()
    assert emulator.stop() == 0, emulator.log()


@pytest.fixture
def link(pair: Pair) -> Iterator[Pair]:
    yield pair
    pair.control.delete("/faults")


def test_starts_disarmed_as_the_vehicles_ground_station(link: Pair) -> None:
    health = link.api.get("/api/health").json()
    assert health["backend"] == "ardusub" and health["armed"] is False
    stats = link.link()
    assert stats["vehicle_armed"] is False and stats["vehicle_mode"] == 19 and stats["received"] > 0
    truth = link.truth()
    assert truth["autopilot"]["gcs_last_seen_t_s"] is not None  # our 1 Hz HEARTBEAT
    assert truth["received"]["RC_CHANNELS_OVERRIDE"] > 0  # neutral, every period, even disarmed
    assert link.frame()["truth"] is None


def test_the_pilot_hands_the_vehicle_to_alt_hold_and_takes_it_back(link: Pair) -> None:
    """PUT /api/mode vehicle / auto: ArduSub's ALT_HOLD (through STABILIZE) and back to MANUAL, recorded."""
    if not link.frame()["armed"]:
        link.arm()
    r = link.api.put("/api/mode", json={"active": "vehicle", "vehicle_mode": "alt_hold"})
    assert r.status_code == 200, r.text
    assert r.json()["active"] == "vehicle" and r.json()["vehicle_mode"] == "alt_hold"
    until(lambda: link.truth()["autopilot"]["mode"] == 2, "the vehicle in ALT_HOLD")
    until(lambda: link.link()["vehicle_mode"] == 2, "its HEARTBEAT says so")
    assert link.frame()["mode"]["vehicle_mode"] == "alt_hold" and link.frame()["armed"]
    # The server's own MAVLink endpoint (QGroundControl watching) shows the vehicle's mode.
    local = link.api.get("/api/health").json()["mavlink"][0]["local"]
    gcs = Gcs(f"udpout:{local}")
    try:
        gcs.heartbeat()
        hb = gcs.recv("HEARTBEAT", lambda m: m.type == mavlink2.MAV_TYPE_SUBMARINE and m.custom_mode == 2)
        assert hb is not None, "no HEARTBEAT in ALT_HOLD from the server's --mavlink endpoint"
        assert gcs.recv("ATTITUDE") is not None
    finally:
        gcs.close()
    link.api.put("/api/mode", json={"active": "auto"}).raise_for_status()
    until(lambda: link.truth()["autopilot"]["mode"] == 19, "the vehicle back in MANUAL")
    changes = [c["mode"] for c in link.truth()["autopilot"]["mode_changes"]]
    assert changes[-3:] == [0, 2, 19]  # STABILIZE, ALT_HOLD, MANUAL
    run = link.api.get("/api/health").json()["run_id"]

    def handoffs() -> list[dict[str, Any]]:
        path = link.runs / "recordings" / run / "events.jsonl"
        return [e for e in map(json.loads, path.read_text().splitlines()) if e.get("kind") == "handoff"]

    until(lambda: len(handoffs()) >= 2, "both hand-offs recorded")
    assert [(h["since"], h["to"]) for h in handoffs()[-2:]] == [("ours", "alt_hold"), ("alt_hold", "ours")]


def test_the_server_follows_the_vehicle_into_a_mode_it_enters_by_itself(link: Pair) -> None:
    """A pilot's mode button on the vehicle's side: our autopilot stops commanding; shown, recorded, alerted."""
    if not link.frame()["armed"]:
        link.arm()
    link.api.put("/api/mode", json={"active": "auto"}).raise_for_status()  # ours holds depth
    until(lambda: link.truth()["autopilot"]["channels_us"][2] != 1500, "ours commanding the throttle")
    link.control.post("/mode", json={"mode": "STABILIZE"}).raise_for_status()  # joystick.cpp's k_mode_stabilize
    until(lambda: link.frame()["mode"]["active"] == "vehicle", "the server following the vehicle")
    frame = link.frame()
    assert frame["mode"]["vehicle_mode"] == "stabilize" and frame["armed"], frame["mode"]
    assert _alerted(frame, "vehicle_took_mode"), frame["alerts"]
    # Ours no longer commands: the override is the pilot's sticks (neutral: no pilot input), the mode not fought.
    until(lambda: link.link()["rc_channels_us"] == [1500] * 6, "neutral sticks, nothing of ours")
    truth = link.truth()["autopilot"]
    assert truth["mode"] == 0 and truth["mode_changes"][-1]["why"] == "joystick button", truth["mode_changes"][-2:]
    run = link.api.get("/api/health").json()["run_id"]
    path = link.runs / "recordings" / run / "events.jsonl"

    def events(kind: str) -> list[dict[str, Any]]:
        return [e for e in map(json.loads, path.read_text().splitlines()) if e.get("kind") == kind]

    until(lambda: bool(events("vehicle_mode_taken")), "recorded")
    assert events("vehicle_mode_taken")[-1]["vehicle_mode"] == "stabilize"
    assert (events("handoff")[-1]["since"], events("handoff")[-1]["to"]) == ("ours", "stabilize")
    # The pilot takes it back: MANUAL on the vehicle, ours flying, the alert gone.
    link.api.put("/api/mode", json={"active": "auto"}).raise_for_status()
    until(lambda: link.truth()["autopilot"]["mode"] == 19, "the vehicle back in MANUAL")
    frame = link.frame()
    assert frame["mode"]["active"] == "auto" and not _alerted(frame, "vehicle_took_mode")
    until(lambda: (events("handoff")[-1]["since"], events("handoff")[-1]["to"]) == ("stabilize", "ours"),
          "the hand-back recorded")


def test_estop_disarms_the_vehicle(link: Pair) -> None:
    if not link.frame()["armed"]:
        link.arm()
    link.api.post("/api/estop").raise_for_status()
    until(lambda: not link.truth()["autopilot"]["armed"], "the vehicle disarmed")
    assert link.truth()["autopilot"]["disarms"][-1]["why"] == "gcs command"
    until(lambda: link.link()["vehicle_armed"] is False, "its HEARTBEAT's armed bit clear")
    link.api.put("/api/mode", json={"active": "manual"}).raise_for_status()  # re-arm from the latch
    until(lambda: link.truth()["autopilot"]["armed"], "armed again")


def test_a_link_cut_trips_our_sensor_link_failsafe_and_the_vehicles(link: Pair) -> None:
    if not link.frame()["armed"]:
        link.arm()
    texts = len(link.truth()["autopilot"]["statustext"])
    r = link.control.post("/faults", json={"kind": "link_cut", "duration_s": 5.5})
    assert r.status_code == 201, r.text
    until(lambda: _alerted(link.frame(), "sensor_link_lost"), "our sensor-link failsafe")
    until(lambda: link.frame()["armed"] is False, "our disarm")
    # ArduSub, defaults: no pilot input for 3 s disarms first; then the GCS heartbeat is lost (5 s).
    until(lambda: "MYGCS: 255, heartbeat lost" in [t["text"] for t in link.truth()["autopilot"]["statustext"][texts:]],
          "the vehicle's GCS failsafe", guard_s=30.0)
    truth = link.truth()["autopilot"]
    assert not truth["armed"] and truth["disarms"][-1]["why"] == "pilot input failsafe"
    assert "Lost manual control" in [t["text"] for t in truth["statustext"][texts:]]
    until(lambda: link.control.get("/faults").json() == [], "the cut over")
    until(lambda: not _alerted(link.frame(), "sensor_link_lost"), "the link back")


def test_arming_is_refused_with_the_vehicles_prearm_text(link: Pair) -> None:
    if link.frame()["armed"]:
        link.api.post("/api/disarm").raise_for_status()
    r = link.control.post("/faults", json={"kind": "sensor_nan", "rate": 0.5})
    assert r.status_code == 201, r.text

    arms = link.truth()["autopilot"]["arms"]

    def refused() -> bool:
        got = link.api.post("/api/arm")
        return got.status_code == 409 and got.json()["code"] == "vehicle_refuses_arming" and \
            "PreArm: AHRS not healthy" in got.json()["detail"]

    # Before the vehicle's SYS_STATUS (1 Hz) tells, our arm may go through and the vehicle's refusal
    # of the command disarms the server again (alert vehicle_refused_arming); then ours refuses first.
    until(refused, "arming refused with the text")
    assert link.frame()["armed"] is False and link.truth()["autopilot"]["arms"] == arms


def test_the_recording_reruns_and_identifies(link: Pair) -> None:
    """The module's recording (a hand-off, the faults, 8 s of the plan) through `acrov recording rerun` and identify."""
    from acrov_core.identification.rerun import read_stream, rerun
    from acrov_server.cli import main as cli_main

    link.api.post("/api/manual", json={}).raise_for_status()
    # After the refusals above the pre-dive checks want a stretch of good samples before they pass.
    until(lambda: link.api.post("/api/arm").status_code == 200, "armed again", guard_s=30.0)
    _fly_profile(link.api, PLAN_S)  # the scenario's plan, flown by the PID through ArduSub
    link.api.post("/api/trajectories/stop")
    run = link.api.get("/api/health").json()["run_id"]
    folder = link.runs / "recordings" / run
    link.api.post("/api/disarm")
    until(lambda: (folder / "telemetry.csv").stat().st_size > 0, "flushed")
    result = rerun(read_stream(folder), "pid")
    # The PID's commands, recomputed from the recorded samples where it drove, are the recorded ones.
    print("rerun:", result.depth, result.segments)
    assert result.recorded_controller == "pid" and result.depth.periods > 60
    assert result.depth.max_diff is not None and result.depth.max_diff <= 1e-6, result.depth
    # acrov identify reads the ArduSub recording (its eight thrusters through the geometry) to a fit; this short
    # flight identifies nothing within its ranges (the campaigns of docs/bluerov2.md are what identify).
    assert cli_main(["identify", str(folder), "--model", "heave", "--json"]) == 0
