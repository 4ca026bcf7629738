"""End to end on the emulated hardware link: ``acrov emulate`` and ``acrov serve --backend hardware``.

One emulator and one server for the whole module (each start costs seconds here), both at
time scale 5. Every fault is checked through the server's link statistics (counts, states,
ages, never wall-clock rates) and the emulator's truth; each failsafe row through its alert
and its action in telemetry and in the recording's events.jsonl. The thesis' profile is
flown here and on the simulator (an in-process sim server) and their metrics compared, from
the recordings. The last test kills the server with SIGKILL: the power stage's watchdog must
zero the thrust by itself.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import signal
import time
from pathlib import Path
from typing import Any, Callable, Iterator

import httpx
import pytest

from acrov_server.control.recording import load_timeseries, recording_metrics
from acrov_server.testing import (
    EmulatorProcess,
    HardwareServer,
    LiveServer,
    port_is_free,
    spawn_emulator,
    spawn_hardware_server,
    udp_port_is_free,
)

pytestmark = pytest.mark.e2e

TOKEN = "link-test-token-0123456789"
SCALE = 5.0
PROFILE_S = 60.0  # vehicle seconds of the thesis' profile flown on both backends
WINDOW_S = 20.0  # vehicle seconds of each window of the loss test
PILOT_TIMEOUT_S = 1.0  # FS_PILOT_TIMEOUT for this server (3 s by default): the same row, sooner


def _alerted(frame: dict[str, Any], code: str) -> bool:
    return any(a["code"] == code for a in frame["alerts"])


def _metrics_when_flushed(folder: Path, since_s: float, until_s: float, period_s: float = 0.1) -> dict[str, Any]:
    """The window's metrics once every row of it is on disk (the recorder flushes every wall second)."""
    rows = int(round((until_s - since_s) / period_s))
    deadline = time.monotonic() + 10.0
    while True:
        try:
            if len(load_timeseries(folder, since_s=since_s, until_s=until_s)) >= rows:
                return recording_metrics(folder, since_s=since_s, until_s=until_s)
        except Exception:  # noqa: BLE001 - not flushed yet
            if time.monotonic() > deadline:
                raise
        if time.monotonic() > deadline:
            raise AssertionError(f"{folder}: the rows of [{since_s}, {until_s}) were not flushed")
        time.sleep(0.2)


def _fly_profile(api: httpx.Client, seconds: float) -> tuple[float, str]:
    """Arm, fly the scenario's plan (transition, then the plan) for ``seconds``; (its start t, the run id)."""
    api.post("/api/manual", json={}).raise_for_status()
    api.post("/api/arm").raise_for_status()
    api.post("/api/trajectories/scenario/start").raise_for_status()
    deadline = time.monotonic() + 3 * seconds
    while time.monotonic() < deadline:
        frame = api.get("/api/state").json()
        run = frame["trajectory"]
        if run is not None and run["started_t_s"] is not None and frame["t"] >= run["started_t_s"] + seconds:
            return float(run["started_t_s"]), api.get("/api/health").json()["run_id"]
        time.sleep(0.1)
    raise AssertionError(f"the plan did not run {seconds} s")


class Pair:
    def __init__(self, emulator: EmulatorProcess, server: HardwareServer, runs: Path) -> None:
        self.emulator, self.server, self.runs = emulator, server, runs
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

    def frame(self) -> dict[str, Any]:
        return self.api.get("/api/state").json()

    def recording(self) -> Path:
        return self.runs / "recordings" / self.api.get("/api/health").json()["run_id"]

    def events(self, since_t_s: float = 0.0, **match: Any) -> list[dict[str, Any]]:
        """The recording's events from ``since_t_s`` on (vehicle time) with these fields."""
        lines = (self.recording() / "events.jsonl").read_text().splitlines()
        out = []
        for line in lines:
            try:
                e = json.loads(line)
            except ValueError:  # a line being written
                continue
            if e["t_s"] >= since_t_s - 1e-9 and all(e.get(k) == v for k, v in match.items()):
                out.append(e)
        return out

    def event(self, since_t_s: float, **match: Any) -> dict[str, Any]:
        """The first such event, once flushed (the recorder flushes every wall second)."""
        return self.until(lambda: self.events(since_t_s, **match), bool, timeout_s=10.0,
                          message=f"event {match} in events.jsonl")[0]

    def hold_depth(self, depth_m: float = 0.4) -> float:
        """Armed, auto depth and pitch at ``depth_m`` (whatever the last test left); the vehicle time now."""
        self.until(self.frame, lambda f: not (_alerted(f, "depth_sensor") or _alerted(f, "sensor_link_lost")),
                   message="depth sensor and link good")
        if not self.frame()["armed"]:
            self.api.post("/api/manual", json={}).raise_for_status()
            self.api.post("/api/arm").raise_for_status()
        self.api.put("/api/mode", json={"active": "auto", "auto_depth": True, "auto_pitch": True}).raise_for_status()
        self.api.put("/api/setpoint", json={"depth_m": depth_m, "pitch_rad": 0.0}).raise_for_status()
        return float(self.frame()["t"])

    def failsafe(self, fault: dict[str, Any], code: str, action: str,
                 seen: Callable[[dict[str, Any]], bool]) -> tuple[dict[str, Any], dict[str, Any], float]:
        """Hold 0.4 m, inject ``fault``: its row's alert and action in telemetry, then in events.jsonl."""
        t0 = self.hold_depth()
        self.fault(**fault)
        frame = self.until(self.frame, lambda f: _alerted(f, code) and seen(f), message=f"{code}: {action} seen")
        return frame, self.event(t0, kind="failsafe", code=code, action=action), t0


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Pair]:
    folder = tmp_path_factory.mktemp("hardware-link")
    emulator = spawn_emulator(folder, "--time-scale", str(SCALE), "--seed", "3")
    try:
        server = spawn_hardware_server(folder, emulator, "--time-scale", str(SCALE), token=TOKEN,
                                       env={"ACROV_FS_PILOT_TIMEOUT_S": str(PILOT_TIMEOUT_S)})
    except Exception:
        emulator.stop()
        raise
    p = Pair(emulator, server, folder / "runs")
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


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc's children lists)."""
    out: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in os.listdir(f"/proc/{p}/task") if os.path.exists(f"/proc/{p}/task") else ():
            try:
                kids = [int(k) for k in open(f"/proc/{p}/task/{task}/children").read().split()]
            except OSError:
                continue
            out.extend(kids)
            todo.extend(kids)
    return out


def _zombie(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return False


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


@pytest.fixture(scope="module")
def simulated_profile(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The thesis' profile on the sim backend, flown as on the link (arm, start the scenario's plan)."""
    from .conftest import TOKEN as SIM_TOKEN, settings_for

    logging.getLogger("acrov.server").setLevel(logging.ERROR)
    folder = tmp_path_factory.mktemp("sim-profile")
    # Time scale 20: the simulator's periods are vehicle time whatever the wall clock does.
    with LiveServer(settings_for(folder, time_scale=20.0)) as server:
        with httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {SIM_TOKEN}"}, timeout=10.0) as api:
            start, run = _fly_profile(api, PROFILE_S)
            return _metrics_when_flushed(folder / "recordings" / run, start, start + PROFILE_S)


def test_the_thesis_profile_flies_on_the_link_as_on_the_simulator(link: Pair,
                                                                  simulated_profile: dict[str, Any]) -> None:
    start, run = _fly_profile(link.api, PROFILE_S)
    got = _metrics_when_flushed(link.runs / "recordings" / run, start, start + PROFILE_S)
    link.api.post("/api/trajectories/stop").raise_for_status()  # hold where the plan is
    hw, sim = got["depth"], simulated_profile["depth"]
    print(f"depth on the link: {hw}\ndepth on the simulator: {sim}")
    # The link's recording has the measured depth (there is no truth), the simulator's the true one: the
    # sensor's 2 mm of noise is a tenth of these errors.
    assert hw["ss_rmse_m"] == pytest.approx(sim["ss_rmse_m"], rel=0.2)
    assert hw["settling_time_s"] == pytest.approx(sim["settling_time_s"], rel=0.2)
    health = link.api.get("/api/health").json()["link"]
    assert health["lost"] == 0 and health["crc_errors"] == 0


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


def test_loss_and_jitter_keep_the_depth_error_at_a_constant_setpoint(link: Pair) -> None:
    link.hold_depth(0.4)
    since: list[float] = []

    def settled(f: dict[str, Any]) -> bool:  # within 1 cm for 5 vehicle seconds
        if abs(f["state"]["depth_m"] - 0.4) > 0.01:
            since.clear()
            return False
        since.append(f["t"])
        return since[-1] - since[0] >= 5.0

    t1 = link.until(link.frame, settled, timeout_s=30.0, message="settled at 0.4 m")["t"]
    link.until(link.frame, lambda f: f["t"] >= t1 + WINDOW_S, timeout_s=3 * WINDOW_S / SCALE)
    t2 = link.frame()["t"]
    lost_before = link.link()["lost"]
    link.fault(kind="loss", rate=0.1)
    link.fault(kind="delay", delay_s=0.0, jitter_s=0.05)
    link.until(link.frame, lambda f: f["t"] >= t2 + WINDOW_S, timeout_s=3 * WINDOW_S / SCALE)
    t3 = link.frame()["t"]
    link.control.delete("/faults")
    folder = link.recording()
    clean = _metrics_when_flushed(folder, t1, t1 + WINDOW_S)["depth"]
    faulty = _metrics_when_flushed(folder, t2, t2 + WINDOW_S)["depth"]
    print(f"depth at 0.4 m, fault-free: {clean}\nwith 10 % loss and 50 ms jitter: {faulty}")
    assert not link.events(t1, kind="failsafe"), "a failsafe acted during the windows"
    assert faulty["ss_rmse_m"] <= 1.5 * clean["ss_rmse_m"]
    assert link.link()["lost"] - lost_before >= 0.05 * WINDOW_S / 0.1  # about 10 % of the packets
    # Nothing lost in the recording: the periods without a packet are marked, each gap is an event.
    with (folder / "telemetry.csv").open() as fh:
        rows = [r for r in csv.DictReader(fh) if t2 <= float(r["t_s"]) < t3]
    stale = [r for r in rows if r["packet_fresh"] == "0"]
    assert stale and all(r["valid_meas"] == "0.0" for r in stale)
    assert all(r["packet_seq"] != "" and r["link_lost"] != "" for r in rows)
    gaps = [e for e in link.events(t2, kind="gap") if e["start_t_s"] >= t2 and e["end_t_s"] <= t3]
    covered = sum(1 for r in stale if any(g["start_t_s"] <= float(r["t_s"]) < g["end_t_s"] for g in gaps))
    assert gaps and covered == sum(g["periods"] for g in gaps)
    assert sum(g["lost"] for g in gaps) >= 1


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


# --- each failsafe row, triggered over the link: its alert, its action, its record ----------------------
def test_failsafe_depth_sensor_fault_flag_hands_the_heave_back(link: Pair) -> None:
    frame, _, t0 = link.failsafe({"kind": "depth_fault", "duration_s": 1.0}, "depth_sensor", "manual_depth",
                                 lambda f: not f["mode"]["auto_depth"] and f["mode"]["auto_pitch"])
    assert frame["mode"]["active"] == "auto" and frame["armed"]
    link.faults_over()
    link.event(t0, kind="failsafe_clear", code="depth_sensor")


def test_failsafe_a_stuck_sensor_counts_as_a_failed_depth(link: Pair) -> None:
    frame, _, _ = link.failsafe({"kind": "sensor_stuck", "duration_s": 3.0}, "depth_sensor", "manual_depth",
                                lambda f: not f["mode"]["auto_depth"])
    message = next(a["message"] for a in frame["alerts"] if a["code"] == "depth_sensor")
    assert "depth_stuck" in message and link.link()["faults"]["depth_stuck"] > 0


def test_failsafe_a_leak_surfaces(link: Pair) -> None:
    frame, _, _ = link.failsafe({"kind": "leak"}, "leak", "surface", lambda f: f["mode"]["active"] == "surface")
    assert frame["armed"]
    link.until(link.frame, lambda f: _alerted(f, "surfaced") or (f["reference"]["target_depth_m"] is not None
                                                                  and f["reference"]["target_depth_m"] < 0.05),
               message="heading for the surface")
    link.control.delete("/faults")
    link.until(link.frame, lambda f: not _alerted(f, "leak"), message="leak alert cleared")


def test_failsafe_pilot_input_over_the_link_holds(link: Pair) -> None:
    t0 = link.hold_depth()
    link.api.put("/api/mode", json={"active": "manual"}).raise_for_status()
    link.api.post("/api/manual", json={}).raise_for_status()  # neutral first: arming wants it before it acts
    applied = link.api.post("/api/manual", json={"heave": 0.2})  # a deflected stick, then silence
    assert applied.json()["applied"], applied.text
    frame = link.until(link.frame, lambda f: _alerted(f, "fs_pilot_input"), timeout_s=3 * PILOT_TIMEOUT_S + 5)
    assert frame["mode"] == {"auto_depth": True, "auto_pitch": True, "active": "auto", "armed": True,
                             "vehicle_mode": None}
    link.event(t0, kind="failsafe", code="fs_pilot_input", action="hold")


def test_a_power_stage_freeze_stops_its_status_packets(link: Pair) -> None:
    link.link_until(lambda s: s["status_age_s"] is not None and s["status_age_s"] < 0.2)
    t0 = link.frame()["t"]
    link.fault(kind="power_stage_freeze", duration_s=5.0)  # 1 s of wall time: past fs_power_stage_timeout_s
    frozen = link.until(link.truth, lambda t: t["power_stage"]["frozen"])
    during = link.link_until(lambda s: s["status_age_s"] > 0.2, message="status packets stopped")
    assert during["thrust_sent"] > 0 and frozen["power_stage"]["frozen"]
    # Its failsafe row: an alert (nothing the server sends reaches a hung power stage), recorded.
    link.until(link.frame, lambda f: _alerted(f, "power_stage"), message="power_stage alert")
    link.event(t0, kind="failsafe", code="power_stage", action="warn")
    link.faults_over()
    after = link.link_until(lambda s: s["status_age_s"] < 0.1 and s["status_received"] > during["status_received"])
    assert after["watchdog_tripped"] is False
    link.until(link.frame, lambda f: not _alerted(f, "power_stage"), message="power_stage alert cleared")
    link.event(t0, kind="failsafe_clear", code="power_stage")


def test_a_3_s_link_cut_and_its_recovery(link: Pair) -> None:
    before = link.link()
    t0 = link.hold_depth()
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
    # The pre-dive check wants the link valid for 2 s first (docs/server.md, "Pre-dive checks").
    link.until(lambda: link.api.get("/api/prearm").json()["checks"],
               lambda checks: next(c for c in checks if c["name"] == "sensor_link")["state"] == "pass")
    link.api.post("/api/manual", json={}).raise_for_status()
    link.api.post("/api/arm").raise_for_status()
    recovered = link.until(link.truth, lambda t: not t["power_stage"]["watchdog_tripped"] and t["power_stage"]["armed"])
    assert recovered["power_stage"]["armed"]
    # The recording: the failsafe and its end, and the cut as one gap with the packets lost in it.
    link.event(t0, kind="failsafe", code="sensor_link_lost", action="disarm")
    link.event(t0, kind="failsafe_clear", code="sensor_link_lost")
    gap = max(link.events(t0, kind="gap"), key=lambda g: g["periods"])
    assert gap["end_t_s"] - gap["start_t_s"] >= 1.5 and gap["lost"] >= 20, gap


def test_a_stalled_loop_is_cut_off_by_the_ttl_and_raises_loop_lockup_on_recovery(link: Pair) -> None:
    """The loop-lockup row: the server stopped (SIGSTOP) for 2.5 s of wall time, past fs_lockup_s = 2 s."""
    t0 = link.hold_depth()
    trips = link.truth()["power_stage"]["watchdog_trips"]
    link.server.proc.send_signal(signal.SIGSTOP)
    try:
        cut = link.until(link.truth, lambda t: t["power_stage"]["watchdog_trips"] > trips, timeout_s=2.0,
                         message="the power stage's TTL zeroed the thrust of a stalled server")
        assert cut["power_stage"]["output_n"] == [0.0] * 6
        time.sleep(max(0.0, 2.5 - 0.1))
    finally:
        link.server.proc.send_signal(signal.SIGCONT)
    frame = link.until(link.frame, lambda f: _alerted(f, "loop_lockup"), message="loop_lockup after the stall")
    assert next(a for a in frame["alerts"] if a["code"] == "loop_lockup")["severity"] == "critical"
    link.event(t0, kind="failsafe", code="loop_lockup", action="warn")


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
        # The pre-dive checks first: the link valid again for 2 s after the faults (docs/server.md).
        link.until(lambda: link.api.get("/api/prearm").json(), lambda p: p["ok"], message="the pre-dive checks")
        link.api.post("/api/manual", json={}).raise_for_status()
        link.api.post("/api/arm").raise_for_status()
    link.api.put("/api/mode", json={"active": "auto", "auto_depth": True, "auto_pitch": True}).raise_for_status()
    link.api.put("/api/setpoint", json={"depth_m": 0.4}).raise_for_status()
    link.until(link.truth, lambda t: t["power_stage"]["armed"] and any(abs(f) > 0.05
                                                                       for f in t["power_stage"]["output_n"]))
    before = link.truth()
    assert before["power_stage"]["armed"] and not before["power_stage"]["watchdog_tripped"]
    assert any(abs(f) > 0.05 for f in before["power_stage"]["output_n"])  # holding 0.4 m takes thrust
    children = _descendants(link.server.proc.pid)
    assert children  # its worker processes (and their fork server)
    link.server.kill()
    tripped = link.until(link.truth, lambda t: t["power_stage"]["watchdog_tripped"], timeout_s=5.0)
    assert tripped["power_stage"]["output_n"] == [0.0] * 6
    # the thrusters spin down to zero (their lag) within a vehicle second
    link.until(link.truth, lambda t: all(abs(f) < 1e-3 for f in t["thrust_n"]), timeout_s=5.0)
    # Nothing of the killed server lingers: its workers see it gone and exit, and so does their fork server.
    link.until(lambda: [p for p in children if os.path.exists(f"/proc/{p}") and not _zombie(p)], lambda left: not left,
               timeout_s=10.0, message="the killed server's worker processes exited")
