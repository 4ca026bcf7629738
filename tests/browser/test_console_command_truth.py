"""Issue 29: what is flown is what is shown, and who commands is visible before the click. Debian's Chromium
against the real server (``acrov serve``, time x5), at 1024x768 and 1920x1080."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from .conftest import ServerProcess
from .test_console import WAIT_MS, wait_until
from .test_console_validity import VIEWPORTS, open_console, sized

pytestmark = pytest.mark.browser

REF_SHOWN = "(id) => { const el = document.querySelector(`[data-testid=${id}]`); " \
            "return el.dataset.flown === 'true' && Number.isFinite(parseFloat(el.textContent)); }"
REF_HIDDEN = "(id) => { const el = document.querySelector(`[data-testid=${id}]`); " \
             "return el.dataset.flown === 'false' && el.textContent === '–'; }"


def hud_ref_markers(page) -> int:
    return page.locator("[data-testid=hud-ref-marker]").count()


def chart_target_last(page) -> object:
    return page.evaluate("() => { const c = window.acrovConsole.depthChart.columns[2]; return c[c.length - 1]; }")


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v[0]}x{v[1]}")
def test_targets_disappear_on_estop_and_return_only_when_a_controller_flies_them(page, fresh: ServerProcess,
                                                                                viewport: tuple[int, int]) -> None:
    sized(page, viewport)
    open_console(page, fresh)
    wait_until(page, REF_HIDDEN, "depth-ref")  # manual: no target
    with fresh.api() as api:
        api.put("/api/setpoint", json={"depth_m": 0.3, "pitch_rad": 0.05}).raise_for_status()
    wait_until(page, REF_SHOWN, "depth-ref")
    wait_until(page, REF_SHOWN, "pitch-ref")
    assert hud_ref_markers(page) == 1 and chart_target_last(page) is not None
    page.keyboard.press("Escape")  # E-STOP
    wait_until(page, REF_HIDDEN, "depth-ref")
    wait_until(page, REF_HIDDEN, "pitch-ref")
    assert hud_ref_markers(page) == 0 and chart_target_last(page) is None
    assert "target" not in page.get_by_test_id("hud-depth-target").text_content()
    with fresh.api() as api:
        api.put("/api/mode", json={"active": "manual"}).raise_for_status()  # re-armed, but nobody flies a target
    wait_until(page, "() => window.acrovConsole.frame.armed && window.acrovConsole.frame.mode.active === 'manual'")
    # Rendered (the pills and the readouts are drawn together): not `dirty === false`, which a 20 Hz feed
    # against a 10 Hz redraw leaves true at almost every poll on a loaded machine.
    wait_until(page, "() => document.querySelector('[data-testid=mode]').textContent === 'manual' && "
                     "document.querySelector('[data-testid=armed-status]').textContent === 'ARMED'")
    assert page.get_by_test_id("depth-ref").inner_text() == "–" and hud_ref_markers(page) == 0
    with fresh.api() as api:
        api.put("/api/mode", json={"auto_depth": True}).raise_for_status()
    wait_until(page, REF_SHOWN, "depth-ref")
    assert page.get_by_test_id("pitch-ref").inner_text() == "–"  # pitch still manual
    assert hud_ref_markers(page) == 1
    # One mode button lit: Hold (auto depth and pitch) lights Hold alone.
    with fresh.api() as api:
        api.put("/api/mode", json={"auto_depth": True, "auto_pitch": True}).raise_for_status()
    wait_until(page, "() => document.querySelector('[data-testid=mode-hold]').classList.contains('on')")
    assert page.locator(".mode-grid .btn.on").count() == 1


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v[0]}x{v[1]}")
def test_replay_shows_one_vehicle_and_the_live_one_apart(page, fresh: ServerProcess, viewport: tuple[int, int]) -> None:
    sized(page, viewport)
    open_console(page, fresh)
    n = 50
    series = {"t_s": [i * 0.1 for i in range(n)], "depth_m": [0.42] * n, "reference_depth_m": [0.45] * n,
              "pitch_rad": [0.035] * n, "reference_pitch_rad": [0.0] * n, "roll_rad": [0.0] * n, "yaw_rad": [0.0] * n,
              "thrust5_n": [0.1] * n, "thrust6_n": [0.1] * n}
    page.evaluate("(s) => window.acrovConsole.startReplay(s, {id: 'synthetic'})", series)
    wait_until(page, "() => document.querySelector('[data-testid=depth-value]').textContent === '42.0'")
    assert page.get_by_test_id("hud-depth").text_content() == "42.0"  # the HUD and the readouts: one vehicle
    assert page.get_by_test_id("pitch-value").inner_text() == "2.0"
    live = page.get_by_test_id("live-strip")
    assert live.is_visible() and "LIVE" in live.inner_text() and "42.0" not in live.inner_text()
    page.get_by_test_id("replay-exit").click()
    wait_until(page, "() => document.querySelector('[data-testid=live-strip]').hidden && "
                     "document.querySelector('[data-testid=depth-value]').textContent !== '42.0'")


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v[0]}x{v[1]}")
def test_without_the_lease_the_commands_say_who_has_control(page, fresh: ServerProcess,
                                                           viewport: tuple[int, int]) -> None:
    sized(page, viewport)
    open_console(page, fresh)
    own = page.evaluate("() => window.acrovConsole.lease.clientName")
    assert own in page.get_by_test_id("console-name").inner_text()  # the console shows its own name
    assert page.get_by_test_id("no-control").is_hidden()
    with fresh.api() as api:
        api.post("/api/lease", json={"client": "dock-laptop", "force": True}).raise_for_status()
    page.get_by_test_id("no-control").filter(has_text="dock-laptop has control:").wait_for(timeout=WAIT_MS)
    assert page.evaluate("() => document.body.classList.contains('not-in-control')")
    opacity = page.evaluate("() => Number(getComputedStyle(document.querySelector('[data-testid=arm]')).opacity)")
    assert opacity < 0.6
    assert page.evaluate("() => Number(getComputedStyle(document.querySelector('[data-testid=estop]')).opacity)") == 1
    assert page.get_by_test_id("no-control-take").is_visible()


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v[0]}x{v[1]}")
def test_a_refused_upload_keeps_the_plan(page, fresh: ServerProcess, viewport: tuple[int, int], tmp_path: Path) -> None:
    sized(page, viewport)
    open_console(page, fresh)
    page.get_by_test_id("trajectory-selected").filter(has_text="thesis profile").wait_for(timeout=WAIT_MS)
    before = page.get_by_test_id("trajectory-selected").inner_text()
    assert page.get_by_test_id("trajectory-start").is_enabled()
    bad = tmp_path / "too-deep.json"
    bad.write_text(json.dumps({"name": "too deep", "points": [{"t_s": 0, "depth_m": 0.1, "pitch_rad": 0},
                                                              {"t_s": 10, "depth_m": 9.0, "pitch_rad": 0}]}))
    page.get_by_test_id("trajectory-upload").set_input_files(str(bad))
    wait_until(page, "() => document.querySelector('[data-testid=trajectory-status]').textContent.includes('refused')")
    assert page.get_by_test_id("trajectory-selected").inner_text() == before
    assert page.get_by_test_id("trajectory-start").is_enabled()
    assert f'still "{before}"' in page.get_by_test_id("trajectory-status").inner_text()


def test_the_lease_pill_while_disconnected_says_unknown(page, fresh: ServerProcess) -> None:
    """The server down, as this browser sees it: every request and every telemetry socket refused (the test's
    routes), the one already open closed. Not a killed server of its own: starting one took longer than the rest
    of the test, and the console cannot tell the two apart."""
    sized(page, (1024, 768))
    open_console(page, fresh)
    page.get_by_test_id("take-control").click()
    page.get_by_test_id("lease-status").filter(has_text="YOU HAVE CONTROL").wait_for(timeout=WAIT_MS)
    page.route("**/api/**", lambda route: route.abort("connectionrefused"))
    page.route_web_socket("**/ws/**", lambda ws: ws.close())
    page.evaluate("() => window.acrovConsole.telemetry.ws.close()")
    page.get_by_test_id("lease-status").filter(has_text="unknown").wait_for(timeout=WAIT_MS)
    pill = page.get_by_test_id("lease-status")
    assert pill.get_attribute("data-state") == "unknown" and "LEASE LOST" not in pill.inner_text()
    assert page.get_by_test_id("banner-no_telemetry").is_visible()


def test_a_stored_plan_is_deleted_from_the_console_in_two_clicks(page, fresh: ServerProcess, tmp_path: Path) -> None:
    """The first click asks (naming the plan), the second deletes it and its file; the scenario's cannot be."""
    sized(page, (1024, 768))
    open_console(page, fresh)
    page.get_by_test_id("trajectory-selected").filter(has_text="thesis profile").wait_for(timeout=WAIT_MS)
    delete = page.get_by_test_id("trajectory-delete")
    assert delete.is_disabled()  # the scenario's own plan is selected
    plan = tmp_path / "scratch.json"
    plan.write_text(json.dumps({"name": "scratch", "points": [{"t_s": 0, "depth_m": 0.0, "pitch_rad": 0},
                                                              {"t_s": 20, "depth_m": 0.3, "pitch_rad": 0}]}))
    page.get_by_test_id("trajectory-upload").set_input_files(str(plan))
    page.get_by_test_id("trajectory-selected").filter(has_text="scratch").wait_for(timeout=WAIT_MS)
    delete.click()
    assert 'Delete "scratch"?' in delete.inner_text()
    names = "() => [...document.querySelectorAll('[data-testid=trajectory-list] option')].map(o => o.textContent)"
    assert any("scratch" in n for n in page.evaluate(names))  # asked, not deleted
    delete.click()
    wait_until(page, "() => document.querySelector('[data-testid=trajectory-status]').textContent.includes('Deleted')")
    assert not any("scratch" in n for n in page.evaluate(names))
    page.get_by_test_id("trajectory-selected").filter(has_text="thesis profile").wait_for(timeout=WAIT_MS)
    assert delete.inner_text() == "Delete" and delete.is_disabled()


def test_the_top_bar_does_not_reflow_when_the_mode_changes(page, fresh: ServerProcess) -> None:
    """At 1024 px the strip's pills keep their places whatever the mode's text (manual, auto, trajectory, E-STOP)."""
    sized(page, (1024, 768))
    open_console(page, fresh)
    places = """() => [...document.querySelectorAll('.status-strip > *')].map(e => {
        const r = e.getBoundingClientRect(); return [e.id, Math.round(r.left), Math.round(r.top)]; })"""
    mode = "() => document.querySelector('[data-testid=mode]').textContent"
    wait_until(page, f"() => ({mode})().startsWith('manual')")
    seen = {"manual": page.evaluate(places)}
    with fresh.api() as api:
        api.put("/api/setpoint", json={"depth_m": 0.3}).raise_for_status()
        wait_until(page, f"() => ({mode})().startsWith('auto')")
        seen["auto"] = page.evaluate(places)
        api.post("/api/trajectories/scenario/start", json={}).raise_for_status()
        wait_until(page, f"() => ({mode})() === 'trajectory'")
        seen["trajectory"] = page.evaluate(places)
        api.post("/api/estop", json={}).raise_for_status()
        wait_until(page, f"() => ({mode})() === 'E-STOP LATCHED'")
        seen["estop"] = page.evaluate(places)
    moved = {m: [(a, b) for a, b in zip(seen["manual"], v) if a != b] for m, v in seen.items()}
    assert not any(moved.values()), moved
