"""The console's vehicle-mode buttons on the ardusub backend, flying the emulated ArduSub.

``acrov emulate --protocol ardusub`` and ``acrov serve --backend ardusub`` (subprocesses, the
browser tests' time scale): the pilot presses ALT_HOLD, the vehicle's HEARTBEAT says ALT_HOLD
(through STABILIZE: docs/ardusub.md, the hand-off) and the console shows it, beside the button;
Hold hands it back to our autopilot, bumplessly (the heave the vehicle outputs before the switch
and ours after), and the vehicle's HEARTBEAT says MANUAL again.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

import httpx
import pytest

from acrov_server.testing import ArdusubEmulator, spawn_ardusub_emulator

from ..waiting import until
from .conftest import TIME_SCALE, ServerProcess, start_server
from .test_console import open_console, wait_until

#: The largest step of the vertical thrust at the hand-back [N]: half the hold's W - B (0.98 N); a
#: start from no thrust would be the whole of it, and ArduSub's own hold leaves one within a few tenths.
BUMP_N = 0.5


class Vehicle:
    """The emulator's control API (its truth)."""

    def __init__(self, emulator: ArdusubEmulator) -> None:
        self.emulator = emulator
        self.control = httpx.Client(base_url=emulator.control, timeout=10.0)

    def autopilot(self) -> dict[str, Any]:
        return self.control.get("/truth").json()["autopilot"]


@pytest.fixture(scope="module")
def ardusub(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ServerProcess, Vehicle]]:
    folder = tmp_path_factory.mktemp("acrov-ardusub")
    emulator = spawn_ardusub_emulator(folder, "--time-scale", f"{TIME_SCALE:g}", "--seed", "3")
    try:
        server = start_server(folder, "--backend", "ardusub", "--vehicle", emulator.vehicle, "--plant",
                              "bluerov2-heavy", "--scenario", "bluerov2-nominal")
    except Exception:
        emulator.stop()
        raise
    vehicle = Vehicle(emulator)
    yield server, vehicle
    vehicle.control.close()
    server.stop()
    emulator.stop()


def _heave_n(frame: dict[str, Any]) -> float:
    """The heave [N, down] applied: the vehicle's own outputs' (SERVO_OUTPUT_RAW) while its mode flies, ours after."""
    return float(frame["applied"]["tau_z_n"])


def test_the_vehicle_mode_buttons_hand_the_vehicle_to_alt_hold_and_back(page, ardusub: tuple[ServerProcess, Vehicle]
                                                                      ) -> None:
    server, vehicle = ardusub
    open_console(page, server)
    page.get_by_test_id("vehicle-modes").wait_for(state="visible", timeout=15_000)
    wait_until(page, "() => document.querySelector('[data-testid=vehicle-reported]').textContent === 'MANUAL'")
    with server.api() as api:
        api.post("/api/arm").raise_for_status()  # the ardusub backend starts disarmed
        until(lambda: vehicle.autopilot()["armed"], "the vehicle armed")

        page.get_by_test_id("mode-vehicle-alt_hold").click()
        until(lambda: vehicle.autopilot()["mode"] == 2, "the vehicle in ALT_HOLD")
        # The console shows what the vehicle's HEARTBEAT says, and which button flies.
        wait_until(page, "() => document.querySelector('[data-testid=vehicle-reported]').textContent === 'ALT_HOLD'")
        assert page.get_by_test_id("mode").inner_text() == "vehicle: ALT_HOLD"
        assert page.get_by_test_id("mode-vehicle-alt_hold").get_attribute("aria-pressed") == "true"
        assert page.get_by_test_id("mode-vehicle-stabilize").get_attribute("aria-pressed") == "false"
        assert api.get("/api/health").json()["link"]["vehicle_mode"] == 2

        # ArduSub's hold flies for a while (vehicle time), then Hold takes it back.
        start = api.get("/api/state").json()["t"]
        until(lambda: api.get("/api/state").json()["t"] > start + 3.0, "3 s of ALT_HOLD")
        before = _heave_n(api.get("/api/state").json())
        page.get_by_test_id("mode-hold").click()
        until(lambda: api.get("/api/mode").json()["active"] == "auto", "ours flying")
        after = [_heave_n(api.get("/api/state").json()) for _ in range(10)]
        until(lambda: vehicle.autopilot()["mode"] == 19, "the vehicle back in MANUAL")
        wait_until(page, "() => document.querySelector('[data-testid=vehicle-reported]').textContent === 'MANUAL'")
        wait_until(page, "() => document.querySelector('[data-testid=mode-hold]').classList.contains('on')")
        assert page.get_by_test_id("mode-vehicle-alt_hold").get_attribute("aria-pressed") == "false"
        assert [c["mode"] for c in vehicle.autopilot()["mode_changes"]][-3:] == [0, 2, 19]  # STABILIZE, ALT_HOLD, MANUAL
        assert max(abs(h - before) for h in after) <= BUMP_N, (before, after)

        run = api.get("/api/health").json()["run_id"]
    events = Path(server.log_path.parent, "runs", "recordings", run, "events.jsonl")

    def handoffs() -> list[tuple[str, str]]:
        return [(e["since"], e["to"]) for e in map(json.loads, events.read_text().splitlines())
                if e.get("kind") == "handoff"]

    until(lambda: handoffs()[-2:] == [("ours", "alt_hold"), ("alt_hold", "ours")], "both hand-offs recorded")
