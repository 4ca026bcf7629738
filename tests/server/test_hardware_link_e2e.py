"""End to end on the emulated hardware link: ``acrov emulate`` and ``acrov serve --backend hardware``.

One emulator and one server for the whole module (each start costs seconds here), both at
time scale 5. Every fault is checked through the server's link statistics (counts, states,
ages, never wall-clock rates) and the emulator's truth. The last test kills the server
with SIGKILL: the power stage's watchdog must zero the thrust by itself.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Callable, Iterator

import httpx
import pytest

from acrov_server.testing import (EmulatorProcess, HardwareServer, port_is_free, spawn_emulator,
                                  spawn_hardware_server, udp_port_is_free)

pytestmark = pytest.mark.e2e

TOKEN = "link-test-token-0123456789"
SCALE = 5.0


class Pair:
    def __init__(self, emulator: EmulatorProcess, server: HardwareServer) -> None:
        self.emulator, self.server = emulator, server
        self.api = httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=10.0)
        self.control = httpx.Client(base_url=emulator.control, timeout=10.0)

    def link(self) -> dict[str, Any]:
        link = self.api.get("/api/health").json()["link"]
        assert link is not None
        return link

    def truth(self) -> dict[str, Any]:
        return self.control.get("/truth").json()

    def fault(self, **body: Any) -> dict[str, Any]:
        r = self.control.post("/faults", json=body)
        assert r.status_code == 201, r.text
        return r.json()

    def until(self, what: Callable[[], Any], predicate: Callable[[Any], bool], timeout_s: float = 15.0,
              message: str = "") -> Any:
        deadline = time.monotonic() + timeout_s
        while True:
            value = what()
            if predicate(value):
                return value
            if time.monotonic() > deadline:
                raise AssertionError(f"{message or 'condition'} not met within {timeout_s} s: {value}")
            time.sleep(0.05)

    def link_until(self, predicate: Callable[[dict[str, Any]], bool], **kw: Any) -> dict[str, Any]:
        return self.until(self.link, predicate, **kw)

    def faults_over(self) -> None:
        self.until(lambda: self.control.get("/faults").json(), lambda f: f == [], message="faults expired")


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Pair]:
    folder = tmp_path_factory.mktemp("hardware-link")
    emulator = spawn_emulator(folder, "--time-scale", str(SCALE), "--seed", "3")
    try:
        server = spawn_hardware_server(folder, emulator, "--time-scale", str(SCALE), token=TOKEN)
    except Exception:
        emulator.stop()
        raise
    p = Pair(emulator, server)
    yield p
    p.api.close()
    p.control.close()
    server.stop()
    control_port = int(emulator.control.rsplit(":", 1)[1])
    assert emulator.stop() == 0, emulator.log()  # SIGTERM: a clean exit
    # Everything released: the processes, the power stage's UDP port, the control API's port, the pty.
    assert server.proc.poll() is not None and emulator.proc.poll() is not None
    assert udp_port_is_free(emulator.thrust_udp) and port_is_free(control_port)
    assert not os.path.exists(emulator.serial) or not _pty_in_use(emulator.serial)


def _pty_in_use(path: str) -> bool:
    try:
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError:
        return False
    os.close(fd)
    return True


@pytest.fixture
def link(pair: Pair) -> Iterator[Pair]:
    yield pair
    pair.control.delete("/faults")


# --- start, arming, flying -------------------------------------------------------------------------
def test_starts_disarmed_with_link_statistics_and_no_simulator_features(link: Pair) -> None:
    health = link.api.get("/api/health").json()
    assert health["backend"] == "hardware" and health["armed"] is False
    first = link.link_until(lambda s: s["accepted"] >= 5 and s["serial_open"] and s["status_received"] >= 5)
    assert first["lost"] == 0 and first["crc_errors"] == 0 and first["last_good_age_s"] is not None
    state = link.api.get("/api/state").json()
    assert state["truth"] is None and state["link"]["accepted"] >= 5
    assert link.truth()["power_stage"]["armed"] is False  # the thrust packets say disarmed
    reset = link.api.post("/api/sim/reset", json={})
    impact = link.api.post("/api/sim/events", json={"kind": "impact", "force_n": 1.0})
    assert (reset.status_code, reset.json()["code"]) == (409, "not_supported")
    assert impact.status_code == 409


def test_auto_depth_converges_on_the_emulated_vehicle(link: Pair) -> None:
    assert link.api.post("/api/arm").status_code == 200
    r = link.api.put("/api/setpoint", json={"depth_m": 0.4, "pitch_rad": 0.0})
    assert r.status_code == 200, r.text
    since: list[float] = []

    def settled(t: dict[str, Any]) -> bool:
        if abs(t["depth_m"] - 0.4) > 0.02:
            since.clear()
            return False
        since.append(t["t_s"])
        return since[-1] - since[0] >= 3.0  # vehicle seconds

    truth = link.until(link.truth, settled, timeout_s=30.0, message="depth within 2 cm of 0.4 m for 3 s")
    assert truth["power_stage"]["armed"] and not truth["power_stage"]["watchdog_tripped"]
    assert abs(truth["pitch_rad"]) < 0.05
    frame = link.api.get("/api/state").json()
    assert frame["state"]["depth_m"] == pytest.approx(0.4, abs=0.03)


# --- each fault, seen in the server's statistics ---------------------------------------------------
def test_loss_is_counted(link: Pair) -> None:
    before = link.link()
    link.fault(kind="loss", duration_s=1.0)
    link.faults_over()
    after = link.link_until(lambda s: s["accepted"] > before["accepted"] + 3)
    assert after["lost"] - before["lost"] >= 5


def test_corruption_is_refused_by_the_crc_and_the_stream_resynchronises(link: Pair) -> None:
    before = link.link()
    link.fault(kind="corrupt", duration_s=1.0)
    link.faults_over()
    after = link.link_until(lambda s: s["accepted"] > before["accepted"] + 3)
    assert after["crc_errors"] - before["crc_errors"] >= 5
    assert after["resyncs"] > before["resyncs"]
    assert after["good"] - before["good"] >= 3  # the packets after the fault are used again


def test_duplicates_are_dropped(link: Pair) -> None:
    before = link.link()
    link.fault(kind="duplicate", duration_s=1.0)
    link.faults_over()
    after = link.link_until(lambda s: s["duplicates"] - before["duplicates"] >= 5)
    assert after["lost"] == before["lost"]


def test_reordered_packets_are_dropped_and_not_counted_lost(link: Pair) -> None:
    before = link.link()
    link.fault(kind="reorder", rate=0.5, duration_s=2.0)
    link.faults_over()
    after = link.link_until(lambda s: s["reordered"] - before["reordered"] >= 2)
    assert after["lost"] - before["lost"] <= 1  # a late packet takes its number back from "lost"


def test_a_delay_leaves_periods_without_a_new_sample(link: Pair) -> None:
    before = link.link()
    link.fault(kind="delay", delay_s=0.3, jitter_s=0.1, duration_s=2.0)
    link.faults_over()
    after = link.link_until(lambda s: s["accepted"] > before["accepted"] + 3)
    assert after["stale_periods"] > before["stale_periods"]
    assert after["lost"] == before["lost"] and after["crc_errors"] == before["crc_errors"]


def test_garbage_on_the_line_resynchronises(link: Pair) -> None:
    before = link.link()
    # A short run is a refused frame (COBS, length or CRC); a long one (no zero in it, as random
    # bytes mostly are) swallows the next packet's start and is dropped as too long.
    for length in (10, 200, 10):
        now = link.link()["accepted"]
        link.link_until(lambda s: s["accepted"] > now)  # a packet in between: separate runs of garbage
        assert link.control.post("/serial/garbage", json={"length": length}).status_code == 200
    after = link.link_until(lambda s: s["resyncs"] >= before["resyncs"] + 2 and s["accepted"] > before["accepted"] + 5)
    refused = lambda s: s["crc_errors"] + s["framing_errors"]  # noqa: E731
    assert refused(after) > refused(before) and after["bytes_discarded"] > before["bytes_discarded"]


def test_a_stuck_sensor_is_detected(link: Pair) -> None:
    before = link.link()
    link.fault(kind="sensor_stuck", duration_s=3.0)
    during = link.link_until(lambda s: s["stuck"], message="stuck reported")
    assert during["stuck_s"] >= 2.0
    link.faults_over()
    after = link.link_until(lambda s: not s["stuck"])
    for fault in ("depth_stuck", "imu_stuck"):
        assert after["faults"].get(fault, 0) > before["faults"].get(fault, 0)


@pytest.mark.parametrize("kind, faults", [("sensor_nan", ("depth_nan", "imu_nan")),
                                          ("sensor_range", ("depth_range", "imu_range")),
                                          ("depth_fault", ("depth_flag",))])
def test_unusable_measurements_are_rejected(link: Pair, kind: str, faults: tuple[str, ...]) -> None:
    before = link.link()
    link.fault(kind=kind, duration_s=0.5)
    link.faults_over()
    after = link.link_until(lambda s: s["good"] > before["good"] + 3)
    for fault in faults:
        assert after["faults"].get(fault, 0) - before["faults"].get(fault, 0) >= 3
    # accepted (the link works) but not good (the values are not used)
    assert after["accepted"] - before["accepted"] > after["good"] - before["good"]
    assert link.api.get("/api/state").json()["state"]["depth_m"] < 10  # never the implausible value


def test_the_leak_bit_is_reported(link: Pair) -> None:
    link.fault(kind="leak")
    during = link.link_until(lambda s: s["leak"])
    assert during["faults"]["leak"] >= 1 and during["sensor_flags"] & 4
    link.control.delete("/faults")
    link.link_until(lambda s: not s["leak"])


def test_a_power_stage_freeze_stops_its_status_packets(link: Pair) -> None:
    link.link_until(lambda s: s["status_age_s"] is not None and s["status_age_s"] < 0.2)
    link.fault(kind="power_stage_freeze", duration_s=2.0)  # 0.4 s of wall time
    frozen = link.until(link.truth, lambda t: t["power_stage"]["frozen"])
    during = link.link_until(lambda s: s["status_age_s"] > 0.2, message="status packets stopped")
    assert during["thrust_sent"] > 0 and frozen["power_stage"]["frozen"]
    link.faults_over()
    after = link.link_until(lambda s: s["status_age_s"] < 0.1 and s["status_received"] > during["status_received"])
    assert after["watchdog_tripped"] is False


def test_a_3_s_link_cut_and_its_recovery(link: Pair) -> None:
    before = link.link()
    trips = link.truth()["power_stage"]["watchdog_trips"]
    link.fault(kind="link_cut", duration_s=3.0)  # 0.6 s of wall time
    during = link.link_until(lambda s: s["last_accepted_age_s"] > 0.3, message="no packet for 0.3 s")
    assert during["stale_periods"] > before["stale_periods"]
    cut = link.until(link.truth, lambda t: t["power_stage"]["watchdog_trips"] > trips,
                     message="the power stage's watchdog tripped (no thrust packet got through)")
    assert cut["power_stage"]["output_n"] == [0.0] * 6
    link.faults_over()
    after = link.link_until(lambda s: s["last_accepted_age_s"] < 0.1 and s["accepted"] > during["accepted"] + 3)
    assert after["lost"] - before["lost"] >= 20  # about 30 sensor packets were sent into the cut
    # The sensor-link failsafe disarmed the vehicle during the cut; once the link is back the
    # alert clears and the pilot re-arms (docs/failsafes.md).
    events = [a for a in link.api.get("/api/alerts").json() if a["code"] == "sensor_link_lost"]
    assert events and events[-1]["event"] in ("raised", "cleared"), events
    state = link.until(lambda: link.api.get("/api/state").json(),
                       lambda f: not any(a["code"] == "sensor_link_lost" for a in f["alerts"]))
    assert state["armed"] is False
    link.api.post("/api/manual", json={}).raise_for_status()
    link.api.post("/api/arm").raise_for_status()
    recovered = link.until(link.truth, lambda t: not t["power_stage"]["watchdog_tripped"] and t["power_stage"]["armed"])
    assert recovered["power_stage"]["armed"]


def test_bad_faults_are_422_naming_the_field(link: Pair) -> None:
    cases = {"kind": {"kind": "flood"}, "rate": {"kind": "loss", "rate": 1.5},
             "delay_s": {"kind": "loss", "delay_s": 0.1}, "direction": {"kind": "leak", "direction": "thrust"},
             "duration_s": {"kind": "loss", "duration_s": -1}, "extra": {"kind": "loss", "colour": "red"}}
    for field, body in cases.items():
        r = link.control.post("/faults", json=body)
        assert r.status_code == 422, (field, r.text)
        message = " ".join(d["msg"] for d in r.json()["detail"])
        assert (field if field != "extra" else "colour") in message, (field, message)
    assert link.control.get("/faults").json() == []


# --- last: the server dies, the power stage's watchdog zeroes the thrusters --------------------------
def test_sigkill_of_the_server_trips_the_power_stage_watchdog(link: Pair) -> None:
    link.link_until(lambda s: s["status_received"] > 0)
    # The fault tests above met their failsafes (the leak surfaced, a failed depth handed the heave
    # back): armed, hold 0.4 m again.
    if not link.api.get("/api/mode").json()["armed"]:
        link.api.post("/api/manual", json={}).raise_for_status()
        link.api.post("/api/arm").raise_for_status()
    link.api.put("/api/mode", json={"active": "auto", "auto_depth": True, "auto_pitch": True}).raise_for_status()
    link.api.put("/api/setpoint", json={"depth_m": 0.4}).raise_for_status()
    link.until(link.truth, lambda t: t["power_stage"]["armed"] and any(abs(f) > 0.05
                                                                       for f in t["power_stage"]["output_n"]))
    before = link.truth()
    assert before["power_stage"]["armed"] and not before["power_stage"]["watchdog_tripped"]
    assert any(abs(f) > 0.05 for f in before["power_stage"]["output_n"])  # holding 0.4 m takes thrust
    link.server.kill()
    tripped = link.until(link.truth, lambda t: t["power_stage"]["watchdog_tripped"], timeout_s=5.0)
    assert tripped["power_stage"]["output_n"] == [0.0] * 6
    # the thrusters spin down to zero (their lag) within a vehicle second
    link.until(link.truth, lambda t: all(abs(f) < 1e-3 for f in t["thrust_n"]), timeout_s=5.0)
