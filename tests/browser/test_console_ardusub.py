"""The console's vehicle-mode buttons on the ardusub backend, flying the emulated ArduSub.

``acrov emulate --protocol ardusub`` and ``acrov serve --backend ardusub`` (subprocesses, the
browser tests' time scale): the pilot presses ALT_HOLD, the vehicle's HEARTBEAT says ALT_HOLD
(through STABILIZE: docs/ardusub.md, the hand-off) and the console shows it, beside the button;
Hold hands it back to our autopilot, and the vehicle's HEARTBEAT says MANUAL again; both switches
bumpless (the vehicle stays within 3 cm of where it was for 3 s, in the recording).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Iterator

import httpx
import pytest

from acrov_core.recording.recordings import load_timeseries
from acrov_server.testing import ArdusubEmulator, spawn_ardusub_emulator

from ..waiting import until
from .conftest import TIME_SCALE, ServerProcess, start_server
from .test_console import open_console, wait_until

#: How far the vehicle may move in the 3 s after a switch [m]. Bumpless it moved 0.4-2.2 cm (served at the
#: browser tests' time scale on a loaded 2-core machine: the holds limit-cycle in the T200s' dead band); our
#: autopilot taking over from no thrust instead of the vehicle's moved it 5.6 cm (the same vehicle in process).
BUMP_M = 0.03


class Vehicle:
    """The emulator's control API (its truth)."""

    def __init__(self, emulator: ArdusubEmulator) -> None:
        self.emulator = emulator
        self.control = httpx.Client(base_url=emulator.control, timeout=10.0)

    def truth(self) -> dict[str, Any]:
        return self.control.get("/truth").json()

    def autopilot(self) -> dict[str, Any]:
        return self.truth()["autopilot"]

    def at_rest(self, depth_m: float, what: str, *, within_m: float = 0.01,
                pause: Callable[[], None] | None = None) -> None:
        """Wait for the vehicle within ``within_m`` of ``depth_m`` and still (under 5 mm/s): a switch then moves it
        only by its own doing (the holds limit-cycle a little in the T200s' dead band)."""
        def still() -> bool:
            t = self.truth()
            return abs(t["depth_m"] - depth_m) < within_m and abs(t["depth_rate_mps"]) < 0.005

        until(still, lambda: f"{what}: {self.truth()['depth_m']:.3f} m, {self.truth()['depth_rate_mps']:.4f} m/s",
              guard_s=60.0, **({} if pause is None else {"pause": pause}))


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


def _depth_excursion_m(folder: Path, t_s: float, seconds: float = 3.0) -> float:
    """The largest |depth - depth at t_s| [m] the sensor recorded in [t_s, t_s + seconds)."""
    def window() -> list[float]:
        try:
            ts = load_timeseries(folder)
        except Exception:  # noqa: BLE001 - not flushed yet
            return []
        keep = (ts.t_s >= t_s - 1e-6) & (ts.t_s < t_s + seconds - 1e-6)
        return [float(x) for x in ts.depth_meas_m[keep]]

    until(lambda: len(window()) >= round(seconds / 0.1), f"the recorded periods from {t_s:.1f} s")
    got = window()
    return max(abs(d - got[0]) for d in got)


def test_the_vehicle_mode_buttons_hand_the_vehicle_to_alt_hold_and_back(page, ardusub: tuple[ServerProcess, Vehicle]
                                                                      ) -> None:
    server, vehicle = ardusub

    def pause() -> None:  # the page's requests pass the test's route handlers only inside Playwright's calls
        page.wait_for_timeout(20)

    open_console(page, server)
    page.get_by_test_id("vehicle-modes").wait_for(state="visible", timeout=15_000)
    wait_until(page, "() => document.querySelector('[data-testid=vehicle-reported]').textContent === 'MANUAL'")
    with server.api() as api:
        # At rest at the surface (it sank while the server started: 0.98 N heavy), armed, ours at 30 cm.
        vehicle.control.post("/reset").raise_for_status()
        until(lambda: vehicle.truth()["depth_m"] < 0.1 and api.get("/api/state").json()["state"]["depth_m"] < 0.15,
              "back at the surface")
        until(lambda: api.post("/api/arm").status_code == 200, "armed (the checks want good samples after the jump)")
        api.put("/api/setpoint", json={"depth_m": 0.3}).raise_for_status()
        until(lambda: abs(vehicle.truth()["depth_m"] - 0.3) < 0.02, "ours at 30 cm", guard_s=60.0)
        vehicle.at_rest(0.3, "ours holding at 30 cm", pause=pause)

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
        vehicle.at_rest(0.3, "ALT_HOLD holding", within_m=0.03, pause=pause)  # its own hold, from where it took over
        page.get_by_test_id("mode-hold").click()
        until(lambda: vehicle.autopilot()["mode"] == 19, "the vehicle back in MANUAL")
        wait_until(page, "() => document.querySelector('[data-testid=vehicle-reported]').textContent === 'MANUAL'")
        wait_until(page, "() => document.querySelector('[data-testid=mode-hold]').classList.contains('on')")
        assert page.get_by_test_id("mode-vehicle-alt_hold").get_attribute("aria-pressed") == "false"
        assert [c["mode"] for c in vehicle.autopilot()["mode_changes"]][-3:] == [0, 2, 19]  # STABILIZE, ALT_HOLD, MANUAL
        run = api.get("/api/health").json()["run_id"]
        until(lambda: api.get("/api/state").json()["t"] > start + 7.0, "3 s of ours")
    folder = server.log_path.parent / "runs" / "recordings" / run
    events = folder / "events.jsonl"

    def handoffs() -> list[dict[str, Any]]:
        return [e for e in map(json.loads, events.read_text().splitlines()) if e.get("kind") == "handoff"]

    until(lambda: [(h["since"], h["to"]) for h in handoffs()[-2:]] == [("ours", "alt_hold"), ("alt_hold", "ours")],
          "both hand-offs recorded")
    # Bumpless both ways: the vehicle stays where it was at each switch, within 3 cm (a start from no
    # thrust moves it 5.6 cm: 0.98 N heavy and the hold's thrust gone). Each period's thrust step is the in-process
    # hand-off test's (tests/server/test_ardusub_handoff.py).
    for h in handoffs()[-2:]:
        moved = _depth_excursion_m(folder, h["t_s"])
        print(f"{h['since']} -> {h['to']} at {h['t_s']:.1f} s (heave {h['applied_tau_z_n']:.2f} N): the depth "
              f"within {moved * 100:.1f} cm for 3 s")
        assert moved <= BUMP_M, h
