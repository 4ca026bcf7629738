"""MAVSDK, a second MAVLink stack we did not write (its C++ core, cmavsdk), against the server's endpoint.

MAVProxy (test_mavproxy.py) is pymavlink underneath, as our endpoint is; MAVSDK parses and
interprets every message with its own C++ code, as the apps built on it would. It has no
MAVLink 2 signing, so it is what an unsigned ground station on the tether's network sees: the
vehicle (a submarine on ArduPilot's dialect), its attitude, depth and parameters, read-only;
its commands are refused and change nothing. What it asks for on its own while it connects
(AUTOPILOT_VERSION, the home position, a stream's rate) is answered at once, as ArduPilot
answers it, to an unsigned station too: it never waits for a timeout to connect (issue 36).
MAVSDK is pinned in the test extras (pyproject.toml).
"""

from __future__ import annotations

import asyncio
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import pytest

from acrov_client import AcrovClient
from acrov_server.mavlink.service import READ_COMMANDS
from acrov_server.testing import LiveServer

from .conftest import TOKEN, settings_for

pytestmark = pytest.mark.e2e


@pytest.fixture
def served(tmp_path: Path) -> Iterator[LiveServer]:
    live = LiveServer(settings_for(tmp_path, record=False, mavlink=("udpin:127.0.0.1:0",))).start()
    yield live
    live.stop()


@dataclass
class Seen:
    """What MAVSDK made of the vehicle."""

    vehicle: str
    autopilot: str
    system_id: int
    armed: bool
    pitch_deg: float
    roll_deg: float
    relative_altitude_m: float
    depth_kp: float
    disarm_refused: str


async def _first(stream: Any, timeout_s: float = 10.0) -> Any:
    """The first value of one of MAVSDK's subscriptions."""
    async def first() -> Any:
        async for value in stream:
            return value
    return await asyncio.wait_for(first(), timeout_s)


async def _look(port: int) -> Seen:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as mavsdk:
        await mavsdk.add_any_connection(f"udpout://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK found no autopilot on the endpoint within 10 s"
        telemetry = TelemetryAsync(system)
        attitude = await _first(telemetry.subscribe_attitude_euler())
        position = await _first(telemetry.subscribe_position())
        try:
            await ActionAsync(system).disarm()
            refused = ""
        except Exception as exc:  # noqa: BLE001 - MAVSDK's ActionError: what it reports is the finding
            refused = f"{type(exc).__name__}: {exc}"
        return Seen(vehicle=(await system.vehicle_type()).name, autopilot=(await system.autopilot_type()).name,
                    system_id=await system.get_system_id(), armed=await _first(telemetry.subscribe_armed()),
                    pitch_deg=attitude.pitch_deg, roll_deg=attitude.roll_deg,
                    relative_altitude_m=position.relative_altitude_m,
                    depth_kp=await ParamAsync(system).get_param_float("PID_DEPTH_KP"), disarm_refused=refused)


def test_mavsdk_sees_the_submarine_its_attitude_depth_and_gains_and_cannot_command_it_unsigned(
        served: LiveServer, monkeypatch: pytest.MonkeyPatch) -> None:
    mav = served.runtime.mavlink
    assert mav is not None
    port = mav.endpoints[0].local_address[1]
    asked: list[tuple[int, int]] = []  # (command, param1) of every command MAVSDK sent
    answered: list[tuple[int, int]] = []  # (command, result) of every COMMAND_ACK it got
    handle, ack = mav._handle, mav._ack

    def recording_handle(peer: Any, msg: Any) -> None:
        if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
            asked.append((int(msg.command), int(msg.param1)))
        handle(peer, msg)

    def recording_ack(peer: Any, command: int, result: int, text: str | None = None) -> None:
        answered.append((command, result))
        ack(peer, command, result, text)

    monkeypatch.setattr(mav, "_handle", recording_handle)
    monkeypatch.setattr(mav, "_ack", recording_ack)
    with AcrovClient(served.url, token=TOKEN) as rest:
        rest.setpoint(depth_m=0.4, pitch_rad=0.08)
        frame = rest.state()
        t0, state = frame["t"], frame["state"]
        while not (abs(state["depth_m"] - 0.4) < 0.02 and abs(state["pitch_rad"] - 0.08) < 0.02):
            # Vehicle time, not the wall clock: the dive takes some 10 s of it (PID settles in 6 s).
            assert frame["t"] < t0 + 60.0, f"60 s of flight and not at 0.4 m / 0.08 rad: {state}"
            time.sleep(0.05)
            frame = rest.state()
            state = frame["state"]
        mode_before = rest.mode()
        seen = asyncio.run(asyncio.wait_for(_look(port), 60.0))
        state = rest.state()["state"]
        mode_after = rest.mode()
        kp = rest.controllers().controllers[0].current["depth_kp"]
    assert (seen.vehicle, seen.autopilot, seen.system_id) == ("SUBMARINE", "ARDUPILOT", 1)
    assert seen.armed is mode_before.armed is True
    # Its units and signs are ours: degrees nose-up, and ArduSub's altitude, minus the depth.
    assert abs(seen.pitch_deg - math.degrees(state["pitch_rad"])) < 1.0, (seen, state)
    assert abs(seen.roll_deg - math.degrees(state["roll_rad"])) < 1.0, (seen, state)
    assert abs(seen.relative_altitude_m + state["depth_m"]) < 0.03, (seen, state)
    assert seen.depth_kp == pytest.approx(kp, rel=1e-6)  # PARAM_VALUE is float32
    # Unsigned, its disarm of a flying vehicle is refused and changes nothing.
    assert seen.disarm_refused, "MAVSDK's unsigned disarm was accepted"
    assert (mode_after.armed, mode_after.active) == (True, mode_before.active)
    # It connected without waiting for a timeout: it asked for AUTOPILOT_VERSION once (MAVSDK re-sends a
    # command whose answer is late, and falls back to REQUEST_AUTOPILOT_CAPABILITIES), and every request
    # it made on its own got its COMMAND_ACK.
    reads = [c for c in asked if c[0] in READ_COMMANDS]
    assert reads, asked
    assert asked.count((_REQUEST_MESSAGE, _AUTOPILOT_VERSION)) == 1, asked
    assert not [c for c in asked if c[0] == _REQUEST_CAPABILITIES], asked
    assert len([a for a in answered if a[0] in READ_COMMANDS]) == len(reads), (asked, answered)
    assert (_REQUEST_MESSAGE, _ACCEPTED) in answered
    # None was re-sent (MAVSDK re-sends after 0.5 s without an answer), but the home position's: MAVSDK's
    # telemetry asks again every few seconds while the vehicle has none (it is FAILED, as ArduPilot without home).
    assert all(asked.count(c) == 1 for c in reads if c != (_REQUEST_MESSAGE, _HOME_POSITION)), asked
    assert (_REQUEST_MESSAGE, _FAILED) in answered


_REQUEST_MESSAGE, _REQUEST_CAPABILITIES, _AUTOPILOT_VERSION, _HOME_POSITION = 512, 520, 148, 242
_ACCEPTED, _FAILED = 0, 4
