"""MAVProxy, a ground station we did not write, scripted headless against the server's MAVLink endpoint.

It connects with its default modules (as a pilot starts it), is given the signing key (the pilot
token), switches to ALT_HOLD, reads and sets gains, disarms and arms again; its own output shows
the mode, the depth held and the validator's verdict, and neither its console nor its telemetry
log carries a false alarm ("fence breach", "Arming checks disabled"), an FTP timeout or a
repeated STATUSTEXT (issue 36). MAVProxy is pinned in the test extras (pyproject.toml): this
test never skips.
"""

from __future__ import annotations

import os
import queue
import re
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import Iterator

import pytest
from pymavlink import mavutil

from acrov_client import AcrovClient
from acrov_server.testing import LiveServer

from .conftest import TOKEN, settings_for

pytestmark = pytest.mark.e2e

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


class MavProxy:
    """``mavproxy.py`` in a subprocess: commands on its standard input, its console read line by line."""

    def __init__(self, master: str, folder: Path, *, tlog: Path | None = None) -> None:
        """MAVProxy with its default modules (fence, ftp, wp... as a pilot runs it); ``tlog``: its telemetry log."""
        assert MAVPROXY.exists(), f"{MAVPROXY} is missing: `make install-test` installs MAVProxy (the Makefile, without its GUI dependencies)"
        state = ["--no-state"] if tlog is None else [f"--logfile={tlog}"]
        self.proc = subprocess.Popen(
            [sys.executable, str(MAVPROXY), f"--master={master}", "--source-system=254", *state,
             "--state-basedir", str(folder)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=folder,
            env={**os.environ, "HOME": str(folder)})
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 15.0) -> re.Match[str]:
        """The first console line (from now) matching ``pattern``; fails with the console after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            self.seen.append(line)
            match = re.search(pattern, line)
            if match:
                return match
        raise AssertionError(f"MAVProxy never printed {pattern!r}; its console:\n" + "\n".join(self.seen[-40:]))

    def console(self) -> list[str]:
        """Every console line so far (those not yet read by :meth:`expect` included)."""
        while True:
            try:
                self.seen.append(self.lines.get_nowait())
            except queue.Empty:
                return list(self.seen)

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.close()  # EOF: MAVProxy's input loop ends it
                self.proc.wait(timeout=10)
            except (subprocess.TimeoutExpired, BrokenPipeError):
                self.proc.kill()
                self.proc.wait(timeout=5)
        self._reader.join(timeout=5)


@pytest.fixture
def served(tmp_path: Path) -> Iterator[LiveServer]:
    live = LiveServer(settings_for(tmp_path, record=False, mavlink=("udpin:127.0.0.1:0",))).start()
    yield live
    live.stop()


def test_mavproxy_signs_switches_to_alt_hold_holds_the_depth_and_gets_the_validators_verdict(
        served: LiveServer, tmp_path: Path) -> None:
    mav = served.runtime.mavlink
    assert mav is not None
    port = mav.endpoints[0].local_address[1]
    with AcrovClient(served.url, token=TOKEN) as rest:
        rest.setpoint(depth_m=0.5)  # dive first (no lease yet: the REST client may)
        deadline = time.monotonic() + 20.0
        while rest.state()["state"]["depth_m"] < 0.45 and time.monotonic() < deadline:
            time.sleep(0.05)
        # The gain validator runs in a worker process that a loaded machine may take tens of seconds to start:
        # wait for it here (a validation over REST, the current value again), not inside MAVProxy's retries.
        with AcrovClient(served.url, token=TOKEN, timeout_s=120.0) as patient:
            kp = patient.controllers().controllers[0].current["depth_kp"]
            patient.patch_gains({"depth_kp": kp})
        tlog = tmp_path / "mav.tlog"
        proxy = MavProxy(f"udpout:127.0.0.1:{port}", tmp_path, tlog=tlog)
        try:
            proxy.expect(r"Detected vehicle 1:1")
            proxy.expect(r"Received \d+ parameters")  # by the parameter protocol, the FTP NAKed at once
            proxy.send(f"signing key {TOKEN}")
            proxy.expect(r"Setup signing key")
            # From the depth hold REST engaged (MANUAL first would let it float up: at time scale 20 a
            # second of the wall is 20 s of the vehicle's).
            proxy.send("mode ALT_HOLD")
            proxy.expect(r"DO_SET_MODE: ACCEPTED")
            time.sleep(1.1)  # a heartbeat later
            proxy.send("status HEARTBEAT")
            assert int(proxy.expect(r"HEARTBEAT \{.*custom_mode : (\d+)").group(1)) == 2  # ALT_HOLD
            mode = rest.mode()
            assert (mode.active, mode.auto_depth, mode.auto_pitch) == ("auto", True, True)
            target = rest.state()["reference"]["target_depth_m"]
            assert target > 0.3  # held where it was
            time.sleep(1.0)
            proxy.send("status VFR_HUD")
            alt = float(proxy.expect(r"VFR_HUD \{.*alt : (-?[\d.]+)").group(1))
            assert abs(alt + target) < 0.05  # MAVProxy sees the depth held (alt = minus the depth)
            proxy.send("param set PID_DEPTH_KP 5.5")
            deadline = time.monotonic() + 30.0  # the validator runs in a worker process first (slow to start on a busy machine)
            while rest.controllers().controllers[0].current["depth_kp"] != 5.5 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert rest.controllers().controllers[0].current["depth_kp"] == 5.5
            time.sleep(0.2)  # the PARAM_VALUE that answered it reaches MAVProxy
            proxy.send("param show PID_DEPTH_KP")
            assert abs(float(proxy.expect(r"PID_DEPTH_KP\s+([\d.]+)").group(1)) - 5.5) < 1e-6
            proxy.send("param set PID_DEPTH_KP 5000")
            proxy.expect(r"PID_DEPTH_KP refused: depth loop is unstable")
            proxy.expect(r"Failed to set PID_DEPTH_KP to 5000")  # MAVProxy's own verdict: the unchanged 5.5 came back
            assert rest.controllers().controllers[0].current["depth_kp"] == 5.5
            assert "mavlink" in rest.state()["lease"]["client"]
            proxy.send("param show ARMING_CHECK")
            # Every category of check set on with the defaults: "all" (test_mavlink_maps: the mask otherwise).
            assert float(proxy.expect(r"ARMING_CHECK\s+(\S+)").group(1)) == 1
            proxy.send("disarm")
            proxy.expect(r"DISARMED")
            proxy.send("arm throttle")  # MAVProxy judges the arming checks when it sees the vehicle armed
            proxy.expect(r"COMPONENT_ARM_DISARM: ACCEPTED")
            proxy.expect(r"^ARMED|\bARMED$")
            proxy.send("disarm")
            proxy.expect(r"DISARMED")
            proxy.send("status SYS_STATUS")
            proxy.expect(r"SYS_STATUS \{")
        finally:
            proxy.stop()
    assert proxy.proc.returncode is not None
    console = proxy.console()
    assert not [line for line in console if "fence breach" in line], console
    assert not [line for line in console if "FTP: request timed out" in line], console
    # The vehicle starts armed: MAVProxy judges the arming checks at its first HEARTBEAT, before it has read
    # the parameters; the vehicle has told it ARMING_CHECK just before (else it reads a missing one as off).
    assert any(re.search(r"Received \d+ parameters", line) for line in console), console
    assert not [line for line in console if "Arming checks disabled" in line], console
    texts = _statustexts(tlog)
    assert texts, "MAVProxy's log holds no STATUSTEXT at all: the log is not what this test reads"
    for text, stamps in texts.items():
        repeats = [b - a for a, b in zip(stamps, stamps[1:]) if b - a < 60.0]
        assert not repeats, f"{text!r} came {len(stamps)} times, again after {repeats} s"
    answers = _answers(tlog)
    assert answers[mavutil.mavlink.MAV_CMD_GET_HOME_POSITION] == {mavutil.mavlink.MAV_RESULT_FAILED}  # ArduPilot's, no home
    assert answers["FTP"] == {129}  # NAK


def _statustexts(tlog: Path) -> dict[str, list[float]]:
    """Each STATUSTEXT of the vehicle in MAVProxy's telemetry log (chunks joined) and when it came [s]."""
    log = mavutil.mavlink_connection(str(tlog))
    texts: dict[str, list[float]] = defaultdict(list)
    chunks: dict[int, list[str]] = {}
    while (msg := log.recv_match(type="STATUSTEXT")) is not None:
        if msg.get_srcSystem() != 1:
            continue
        if not msg.id:
            texts[msg.text].append(msg._timestamp)
            continue
        parts = chunks.setdefault(msg.id, [])
        parts.append(msg.text)
        if len(msg.text) < 50:  # the last chunk
            texts["".join(chunks.pop(msg.id))].append(msg._timestamp)
    return texts


def _answers(tlog: Path) -> dict[object, set[int]]:
    """The vehicle's COMMAND_ACK results per command, and its FTP opcodes (key "FTP"), in the log."""
    log = mavutil.mavlink_connection(str(tlog))
    out: dict[object, set[int]] = defaultdict(set)
    while (msg := log.recv_match(type=["COMMAND_ACK", "FILE_TRANSFER_PROTOCOL"])) is not None:
        if msg.get_srcSystem() != 1:
            continue
        if msg.get_type() == "COMMAND_ACK":
            out[msg.command].add(msg.result)
        else:
            out["FTP"].add(msg.payload[3])
    return out
