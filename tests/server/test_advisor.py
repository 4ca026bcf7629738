"""Advice while flying: a payload picked up mid-dive, an over-gained PID's oscillation damped by the advice.

The advisor is fed the supervisor's frames period by period (no threads, no wall clock), as the
web side feeds it the published ones; one end-to-end test follows an advice through the server.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

import pytest

from acrov_client import AcrovClient
from acrov_core.analysis.damping_advice import damping_suggestion
from acrov_core.plant.environment import BuoyancyChange
from acrov_server.control.supervisor import GainsStamp, Supervisor
from acrov_server.jobs.work import check_gains, sendable_controller
from acrov_server.testing import LiveServer
from acrov_server.web.advisor import Advice, Advisor
from acrov_server.web.runtime import Runtime

from ..waiting import until
from .conftest import TOKEN, settings_for, wait_for
from .mavlink_gcs import Gcs, mavlink2

PAYLOAD_KG = 0.1


def _fly(s: Supervisor, advisor: Advisor, seconds: float) -> list[tuple[float, str, Advice | None]]:
    out = []
    end = s.t_s + seconds
    while s.t_s < end:
        frame = s.tick()
        out += [(frame.t, code, advice) for code, advice in advisor.observe(frame)]
    return out


@pytest.mark.parametrize("controller", ["pid", "l1"])
def test_a_100_g_payload_mid_dive_is_advised_within_20_s_within_25_percent(tmp_path: Path, controller: str) -> None:
    runtime = Runtime(settings_for(tmp_path, record=False, controller=controller))
    s, advisor = runtime.supervisor, Advisor(runtime.settings, runtime.config)
    s.set_setpoint(depth_m=0.4, pitch_rad=None)
    assert _fly(s, advisor, 40.0) == []  # holding, as trimmed: nothing to say
    picked_up = s.t_s
    s.add_buoyancy_change(BuoyancyChange(t_s=picked_up, delta_n=-PAYLOAD_KG * runtime.config.vehicle.gravity_mps2))
    raised = [(t, a) for t, code, a in _fly(s, advisor, 20.0) if code == "payload" and a is not None]
    assert raised, "no payload advice within 20 s"
    t, advice = raised[0]
    grams = advice.evidence["estimate_g"]
    assert abs(grams - PAYLOAD_KG * 1e3) <= 0.25 * PAYLOAD_KG * 1e3, (grams, advice.message)
    assert "heavier" in advice.message and f"{abs(grams):.0f} g" in advice.message
    assert advice.evidence["controller_estimates"]  # the controller's own estimate is part of the evidence


def test_an_over_gained_pids_oscillation_gets_gains_that_stop_it_in_the_same_run(tmp_path: Path) -> None:
    runtime = Runtime(settings_for(tmp_path, record=False, scenario="light-damping"))
    s, advisor = runtime.supervisor, Advisor(runtime.settings, runtime.config)
    # Gains loaded as a profile loads them (ranges only): 0.3 deg of phase margin on this plant.
    s.controller.set_gains({"depth_kp": 8.0, "depth_ki": 2.0, "depth_kd": 0.0})
    s.bank.gains_changed(s.controller, s.t_s)
    s.set_setpoint(depth_m=0.4, pitch_rad=None)
    changes = [a for _, code, a in _fly(s, advisor, 60.0) if code == "oscillation" and a is not None]
    assert changes and changes[0].pending_axis == "depth" and changes[0].evidence["frequency_hz"] > 0
    advice = advisor.complete(changes[0], damping_suggestion(s.controller, "depth"))
    assert advice.action is not None and advice.action["kind"] == "gains"
    before, after = advice.evidence["margins_before"], advice.evidence["margins_after"]
    assert after["phase_margin_deg"] >= 30.0 > before["phase_margin_deg"]
    # Applied as PATCH /api/controller/gains applies it: checked against the gains flown, then swapped in.
    gains: dict[str, Any] = advice.action["changes"]
    verdict = check_gains(sendable_controller("pid"), s.controller.gains.model_dump(mode="json"), gains,
                          runtime.config.controller_context())
    assert verdict.ok
    s.apply_gains(gains, checked=GainsStamp(s.controller.name, s.controller.gains.model_dump(mode="json")),
                  warnings=verdict.warnings)
    settled = _fly(s, advisor, 15.0)
    assert ("oscillation", None) in [(code, a) for _, code, a in settled]  # the advice ends with the swing
    _fly_and_watch = []
    end = s.t_s + 40.0
    while s.t_s < end:
        s.tick()
        _fly_and_watch.append(s.alerts.is_active("oscillation"))
    assert not any(_fly_and_watch)


# --- through the server ---------------------------------------------------------------------------
@pytest.fixture
def server(tmp_path: Path) -> Iterator[LiveServer]:
    live = LiveServer(settings_for(tmp_path, mavlink=("udpin:127.0.0.1:0",))).start()
    yield live
    live.stop()


def test_the_payload_advice_reaches_the_alerts_the_advice_list_the_recording_and_mavlink(server: LiveServer) -> None:
    mav = server.runtime.mavlink
    assert mav is not None
    gcs = Gcs(f"udpout:127.0.0.1:{next(e.local_address[1] for e in mav.endpoints)}")
    gcs.heartbeat()
    assert gcs.recv("HEARTBEAT") is not None
    with AcrovClient(server.url, token=TOKEN) as client:
        client.setpoint(depth_m=0.4)
        wait_for(client, lambda f: f["t"] > 40.0)
        client.buoyancy_change(-PAYLOAD_KG * server.runtime.config.vehicle.gravity_mps2)
        frame = wait_for(client, lambda f: any(a["code"] == "advice_payload" for a in f["alerts"]))
        alert = next(a for a in frame["alerts"] if a["code"] == "advice_payload")
        assert alert["severity"] == "info" and "heavier" in alert["message"]
        listed = client.request("GET", "/api/advice").json()
        assert [a["code"] for a in listed] == ["payload"] and listed[0]["evidence"]["windows"]
        events = server.settings.recordings_path / str(client.health().run_id) / "events.jsonl"

        def advised() -> bool:
            lines = events.read_text().splitlines() if events.exists() else []
            return any(json.loads(line).get("kind") == "advice" for line in lines)

        until(advised, "no advice event in events.jsonl")
        text = gcs.text("advice_payload")
        assert text is not None and text.severity == mavlink2.MAV_SEVERITY_INFO
        gcs.close()
        assert client.request("POST", "/api/advice/payload/dismiss").json()["ok"]
        wait_for(client, lambda f: not any(a["code"] == "advice_payload" for a in f["alerts"]))
        assert client.request("GET", "/api/advice").json() == []


def test_a_thruster_held_near_its_limit_is_advised_with_which_and_what_to_do(tmp_path: Path) -> None:
    runtime = Runtime(settings_for(tmp_path, record=False))
    s, advisor = runtime.supervisor, Advisor(runtime.settings, runtime.config)
    s.set_setpoint(depth_m=0.4, pitch_rad=None)
    _fly(s, advisor, 30.0)
    # 0.9 N more buoyancy: holding the depth takes 2.1 N down of the pair's 2.2 N.
    s.add_buoyancy_change(BuoyancyChange(t_s=s.t_s, delta_n=0.9))
    raised = [a for _, code, a in _fly(s, advisor, 30.0) if code == "thrust_reserve" and a is not None]
    assert raised and raised[0].evidence["thruster"] in (5, 6) and raised[0].evidence["reserve_fraction"] < 0.1
    assert "slow the plan" in raised[0].message


def test_the_dismiss_route_takes_exactly_the_advisors_codes() -> None:
    from typing import get_args

    from acrov_server.web.advisor import ADVICE_CODES
    from acrov_server.web.routes.advice import AdviceCode

    assert get_args(AdviceCode) == ADVICE_CODES


def _rest(s: Supervisor, advisor: Advisor, seconds: float, drift_mps: float = 0.0,
          offset_m: float = 0.0) -> tuple[list[tuple[str, Advice | None]], float]:
    """Periods of the disarmed vehicle, its depth reading off by ``offset_m`` and drifting by ``drift_mps``
    (a sensor's drift); the changes of advice, and the reading's offset at the end [m]."""
    out = []
    t0, end = s.t_s, s.t_s + seconds
    while s.t_s < end:
        frame = s.tick()
        offset = offset_m + drift_mps * (frame.t - t0)
        state = frame.state.model_copy(update={"depth_m": frame.state.depth_m + offset})
        out += advisor.observe(frame.model_copy(update={"state": state}))
    return out, offset_m + drift_mps * (s.t_s - t0)


def test_a_depth_reading_drifting_at_rest_is_advised_and_a_sensor_within_its_datasheet_is_not(tmp_path: Path) -> None:
    runtime = Runtime(settings_for(tmp_path, record=False))
    s, advisor = runtime.supervisor, Advisor(runtime.settings, runtime.config)
    s.disarm()
    assert _rest(s, advisor, 90.0)[0] == []  # floating at rest: its noise alone (2 mm) and no drift: nothing
    # 6 cm/min, five times the datasheet's 1.2 cm/min: advised after two 30 s windows running.
    changes, offset = _rest(s, advisor, 70.0, drift_mps=1e-3)
    raised = [a for code, a in changes if code == "depth_drift"]
    assert raised and raised[0] is not None, "no drift advice"
    advice = raised[0]
    assert advice.evidence["drift_mps"] == pytest.approx(1e-3, rel=0.2)
    assert "+6.0 cm/min" in advice.message and "1.2 cm/min in its datasheet" in advice.message
    ended = [a for code, a in _rest(s, advisor, 65.0, offset_m=offset)[0] if code == "depth_drift"]
    # A window at rest without the drift (the offset stays): the advice no longer holds (the window that held
    # the drift's end may update it first).
    assert ended and ended[-1] is None and all(a is not None for a in ended[:-1])
