"""Advice in the console's alerts panel (issue 33), in Debian's Chromium against the real server: an
over-gained PID's oscillation is advised with its evidence plotted and a gain change whose Apply goes
through the validator and stops the swing; a payload's advice is hidden by Dismiss."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

import pytest

from acrov_core.controllers.pid import PIDGains

from .conftest import ARTIFACTS, ServerProcess, start_server
from .test_console import active_gains, open_console, wait_until

pytestmark = pytest.mark.browser

ADVICE_WAIT_MS = 120_000  # a minute of vehicle time at x5, and the suggestion's worker, on shared CPUs


@pytest.fixture
def over_gained(tmp_path: Path) -> Iterator[ServerProcess]:
    """A server on the light-damping plant whose saved profile holds a PID with 0.3 deg of depth phase margin
    (a profile loads by the ranges only, as one saved before the plant changed would)."""
    profile = tmp_path / "runs" / "profiles" / "sim.json"  # acrov serve --runs DATA_DIR: DATA_DIR/profiles
    profile.parent.mkdir(parents=True)
    gains = {**PIDGains().model_dump(mode="json"), "depth_kp": 8.0, "depth_ki": 2.0, "depth_kd": 0.0}
    profile.write_text(json.dumps({"controller": "pid", "gains": {"pid": gains}}))
    server = start_server(tmp_path, "--scenario", "light-damping")
    yield server
    server.stop()


def _advice(server: ServerProcess) -> dict[str, dict[str, Any]]:
    with server.api() as api:
        return {a["code"]: a for a in api.get("/api/advice").json()}


def test_advice_shows_its_evidence_apply_goes_through_the_validator_and_dismiss_hides_it(
        page, over_gained: ServerProcess) -> None:
    server = over_gained
    assert active_gains(server)["depth_kp"] == 8.0  # the profile's
    open_console(page, server)
    with server.api() as api:
        if not api.get("/api/mode").json()["armed"]:
            api.post("/api/arm").raise_for_status()
        api.put("/api/setpoint", json={"depth_m": 0.4}).raise_for_status()
    line = "document.querySelector('#alerts-panel li[data-code=advice_oscillation]')"
    wait_until(page, "() => document.querySelector('[data-testid=advice-apply-oscillation]')", timeout=ADVICE_WAIT_MS)
    # The evidence plotted (the depth error's swing) beside the sentence with the margins before and after.
    assert page.evaluate(f"() => {line}.querySelectorAll('svg.advice-plot polyline').length") == 1
    text = page.evaluate(f"() => {line}.textContent")
    assert "depth oscillates at" in text and "phase margin" in text and "the validator accepts it" in text
    ARTIFACTS.mkdir(exist_ok=True)
    page.locator("#alerts-panel li[data-code=advice_oscillation]").screenshot(path=str(ARTIFACTS / "advice.png"))
    changes = _advice(server)["oscillation"]["action"]["changes"]
    page.get_by_test_id("advice-apply-oscillation").click()
    wait_until(page, "() => document.querySelector('[data-testid=message-text]').textContent"
                     ".includes('Applied the advised gains')")
    gains = active_gains(server)
    assert {k: gains[k] for k in changes} == changes  # the ordinary gain edit: validated, applied
    # The swing stops with them: the oscillation's advice ends by itself.
    wait_until(page, f"() => !{line}", timeout=ADVICE_WAIT_MS)
    # 100 g heavier: the payload's advice, its windows plotted; Dismiss hides it while the payload stays.
    with server.api() as api:
        api.post("/api/sim/events", json={"kind": "buoyancy", "delta_n": -1.0}).raise_for_status()
    payload = "document.querySelector('#alerts-panel li[data-code=advice_payload]')"
    wait_until(page, f"() => {payload}?.querySelector('svg.advice-plot')", timeout=ADVICE_WAIT_MS)
    assert "heavier than at the dive's start" in page.evaluate(f"() => {payload}.textContent")
    page.get_by_test_id("advice-dismiss-payload").click()
    wait_until(page, f"() => !{payload}")
    assert "payload" not in _advice(server)
