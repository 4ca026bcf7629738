"""Issue 29: the console never shows a dead number as live. Debian's Chromium against the real server
(``acrov serve``, time x5), at 1024x768 and 1920x1080: sensor faults injected in the simulator
(POST /api/sim/events) turn the readouts, the HUD and the charts invalid within one telemetry frame
and bring a banner with the vehicle's real state."""

from __future__ import annotations

from typing import Any

import pytest

from .conftest import ServerProcess, screenshot
from .test_console import WAIT_MS, wait_until
from .test_console_arming import wait_armed
from ..waiting import until

pytestmark = pytest.mark.browser

VIEWPORTS = [(1024, 768), (1920, 1080)]

#: Installed after the console starts: every render records the frame it drew and what the DOM shows then.
WATCH_RENDERS = """() => {
  const app = window.acrovConsole;
  window.__renders = [];
  const render = app.render.bind(app);
  app.render = () => {
    const f = app.frame;
    const wasDirty = app.dirty;
    render();
    if (!f || !wasDirty) return;
    const q = (s) => document.querySelector(s);
    const depth = app.depthChart.columns[1];
    window.__renders.push({
      seq: f.seq, depthValid: f.validity?.depth?.valid ?? null, linkOk: f.validity?.sensor_link ?? null,
      readout: q('[data-testid=depth-readout]').dataset.valid ?? null,
      badge: q('[data-testid=depth-invalid]').hidden ? '' : q('[data-testid=depth-invalid]').textContent,
      hud: q('[data-testid=hud]').dataset.depthValid ?? null,
      chartLast: depth.length ? depth[depth.length - 1] : 'empty',
    });
  };
}"""


def inject(server: ServerProcess, kind: str, duration_s: float) -> None:
    with server.api() as api:
        api.post("/api/sim/events", json={"kind": kind, "duration_s": duration_s}).raise_for_status()


def open_console(page, server: ServerProcess) -> None:
    """The console, connected and drawing (a loaded machine may take a while: WAIT_MS, not 15 s)."""
    page.goto(server.console_url)
    page.get_by_test_id("connection-status").filter(has_text="connected").wait_for(timeout=WAIT_MS)
    wait_until(page, "() => Number.isFinite(parseFloat(document.querySelector('[data-testid=depth-value]').textContent))")


def clear_faults(server: ServerProcess) -> None:
    with server.api() as api:
        api.delete("/api/sim/faults").raise_for_status()


def sized(page, viewport: tuple[int, int]) -> None:
    page.set_viewport_size({"width": viewport[0], "height": viewport[1]})


def in_first_screen(page, testid: str) -> bool:
    return page.evaluate("(id) => { const r = document.querySelector(`[data-testid=${id}]`).getBoundingClientRect();"
                         " return r.width > 0 && r.top >= 0 && r.bottom <= innerHeight && r.left >= 0 && "
                         "r.right <= innerWidth; }", testid)


def flight_view_stays(page) -> None:
    """The banner is on the first screen, and the readouts and the HUD with it."""
    for testid in ("critical-banner", "depth-value", "pitch-value", "hud", "estop", "mode-manual"):
        assert in_first_screen(page, testid), testid


def first_invalid_render(page) -> dict[str, Any]:
    renders = page.evaluate("() => window.__renders")
    invalid = [r for r in renders if r["depthValid"] is False]
    assert invalid, renders[-5:]
    return invalid[0]


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v[0]}x{v[1]}")
def test_a_depth_fault_turns_depth_invalid_everywhere_within_one_frame(page, fresh: ServerProcess,
                                                                       viewport: tuple[int, int]) -> None:
    sized(page, viewport)
    open_console(page, fresh)
    page.evaluate(WATCH_RENDERS)
    assert page.get_by_test_id("depth-readout").get_attribute("data-valid") == "true"
    inject(fresh, "depth_fault", 600.0)  # until cleared below
    wait_until(page, "() => document.querySelector('[data-testid=depth-readout]').dataset.valid === 'false'")
    # The very first frame with an invalid depth that the console drew shows it invalid everywhere.
    first = first_invalid_render(page)
    assert first["readout"] == "false" and first["hud"] == "false" and first["chartLast"] is None, first
    assert first["badge"].startswith("DEPTH INVALID "), first
    assert page.get_by_test_id("hud-depth-invalid").get_attribute("visibility") == "visible"
    # Not in the live colour: the readout's number is dimmed.
    colour = page.evaluate("() => getComputedStyle(document.querySelector('[data-testid=depth-readout] "
                           ".readout-value')).color")
    assert colour != "rgb(255, 210, 63)", colour
    # The age of the last valid depth grows, frame after frame.
    age = float(page.get_by_test_id("depth-invalid").inner_text().split()[-2])
    wait_until(page, "(a) => parseFloat(document.querySelector('[data-testid=depth-invalid]').textContent"
                     ".split(' ').at(-2)) > a", age)
    assert in_first_screen(page, "depth-invalid")
    # The banner, on the first screen, says what the vehicle does now (armed, manual: the pilot flies).
    banner = page.get_by_test_id("banner-depth_sensor")
    banner.wait_for(timeout=10_000)
    assert banner.inner_text().startswith("DEPTH SENSOR FAILED") and "armed, manual" in banner.inner_text()
    assert "Fly the heave by hand" in banner.inner_text()
    flight_view_stays(page)
    if viewport == (1024, 768):
        screenshot(page, "console-depth-invalid", docs=True)
    clear_faults(fresh)


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v[0]}x{v[1]}")
def test_a_link_cut_says_no_sensor_link_and_its_return_is_a_gap(page, fresh: ServerProcess,
                                                                viewport: tuple[int, int]) -> None:
    sized(page, viewport)
    open_console(page, fresh)
    page.evaluate(WATCH_RENDERS)
    inject(fresh, "link_cut", 600.0)  # until cleared below: the sensor failsafe (0.5 s) disarms
    wait_until(page, "() => document.querySelector('[data-testid=depth-readout]').dataset.valid === 'false'")
    first = first_invalid_render(page)
    assert first["readout"] == "false" and first["hud"] == "false" and first["chartLast"] is None, first
    wait_until(page, "() => document.querySelector('[data-testid=depth-invalid]').textContent"
                     ".startsWith('NO SENSOR LINK')")
    # The link and telemetry cells are red, though the WebSocket is fine.
    wait_until(page, "() => ['link', 'age'].every((c) => document.querySelector(`[data-testid=health-${c}]`)"
                     ".dataset.level === 'bad') && document.querySelector('[data-testid=health-link]')"
                     ".textContent.includes('NO SENSOR LINK')",
               explain=lambda: page.evaluate("() => [...document.querySelectorAll('.health-cell')].map((c) => "
                                             "c.dataset.level + ':' + c.textContent).join(' | ') + ' ' + "
                                             "JSON.stringify(window.acrovConsole.frame.validity) + "
                                             "window.acrovConsole.telemetry.status"))
    wait_armed(page, False)
    banner = page.get_by_test_id("banner-sensor_link_lost")
    banner.wait_for(timeout=10_000)
    assert "disarmed, thrusters off" in banner.inner_text() and "NO SENSOR LINK" in banner.inner_text()
    flight_view_stays(page)
    assert page.get_by_test_id("connection-status").inner_text() == "connected"
    # Back: a gap on the chart (nulls), and the return marked; the readout is live again.
    clear_faults(fresh)
    wait_until(page, "() => document.querySelector('[data-testid=depth-readout]').dataset.valid === 'true'")
    marks = page.evaluate("() => window.acrovConsole.depthMarks.returns.length")
    assert marks >= 1
    renders = page.evaluate("() => window.__renders")
    assert all(r["chartLast"] is None for r in renders if r["depthValid"] is False)
    assert all(r["readout"] == "true" for r in renders if r["depthValid"] is True)


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=lambda v: f"{v[0]}x{v[1]}")
def test_a_leak_while_disarmed_is_a_banner_that_does_not_say_surfacing(page, fresh: ServerProcess,
                                                                       viewport: tuple[int, int]) -> None:
    sized(page, viewport)
    open_console(page, fresh)
    with fresh.api() as api:
        api.post("/api/disarm").raise_for_status()
    wait_armed(page, False)
    inject(fresh, "leak", 60.0)
    banner = page.get_by_test_id("banner-leak")
    banner.wait_for(timeout=15_000)
    text = banner.inner_text()
    assert "disarmed" in text and "surfacing" not in text, text
    assert "Recover the vehicle" in text
    wait_until(page, "() => document.querySelector('[data-testid=alerts-active]').textContent.includes('leak')")
    assert "surfacing" not in page.get_by_test_id("alerts-active").inner_text()
    flight_view_stays(page)
    # E-STOP on top: one more line, with its one action.
    page.get_by_test_id("estop").click()
    estop = page.get_by_test_id("banner-estop")
    estop.wait_for(timeout=15_000)
    assert "Re-arm (Manual)" in estop.inner_text()
    assert page.get_by_test_id("critical-banner").get_attribute("data-count") == "2"
    flight_view_stays(page)
    if viewport == (1024, 768):
        screenshot(page, "console-critical-banner", docs=True)
    clear_faults(fresh)


def history_lines(page, code: str) -> list[str]:
    """The history's lines of ``code``, newest first, without their clock time (a line logged from a frame
    and the same line read from the server's history may fall on either side of a second)."""
    lines = page.get_by_test_id("alerts-history").inner_text().splitlines()
    return [line.split(" ", 1)[1] for line in lines if f" {code}" in line]


def test_an_alert_is_one_history_line_through_its_updates_a_reload_and_a_reconnection(page, fresh: ServerProcess) -> None:
    """The issue's "heartbeat_lost repeated on two lines": an alert active when the console loads was one
    line from the server's history and another from the first frame, every reconnection added the whole
    history again, and each message update ("updated") was a line of its own."""
    open_console(page, fresh)

    def leak_events() -> list[str]:
        with fresh.api() as api:
            return [a["event"] for a in api.get("/api/alerts").json() if a["code"] == "leak"]

    before, earlier = history_lines(page, "leak"), len(leak_events())  # earlier tests' leaks stay in the history
    try:
        inject(fresh, "leak", 60.0)  # armed: raised "still armed", then updated with the failsafe's outcome
        until(lambda: "updated" in leak_events()[earlier:], "the leak alert updated with its outcome", guard_s=30.0,
              pause=lambda: page.wait_for_timeout(200))
        assert leak_events()[earlier:] == ["raised", "updated"]
        outcome = "surfacing under control"
        wait_until(page, "() => document.querySelector('[data-testid=alerts-active]').textContent"
                         f".includes('{outcome}')")
        live = history_lines(page, "leak")
        assert outcome in live[0] and len(live) <= len(before) + 1, (before, live)  # one line (or a fold's count)
        page.reload()
        open_console(page, fresh)
        seen = "() => window.acrovConsole.alerts.seeds >= {} && window.acrovConsole.alerts.seededActive.size === 0"
        wait_until(page, seen.format(1))  # the server's history read, and the alert seen in a frame since
        assert history_lines(page, "leak") == live
        page.evaluate("() => window.acrovConsole.telemetry.ws.close()")  # a lost connection, then the reconnection
        wait_until(page, "() => document.querySelector('[data-testid=alerts-history]').textContent"
                         ".includes('✓ connection_lost')")
        wait_until(page, seen.format(2))  # the reconnection read it again
        assert history_lines(page, "leak") == live
        own = history_lines(page, "connection_lost")
        assert len(own) == 2 and own[0].startswith("✓") and own[1].startswith("▲"), own  # the console's own kept
    finally:
        clear_faults(fresh)
