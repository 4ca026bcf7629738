"""The pilot console in Debian's Chromium against the real server (``acrov serve``, time x5)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

from acrov_core.errors import UserError
from acrov_core.recording.recordings import load_timeseries
from ..waiting import until

from .conftest import ServerProcess, screenshot, start_server, updating_doc_images

pytestmark = pytest.mark.browser

WAIT_MS = 60_000


def value(page, testid: str) -> float:
    return float(page.get_by_test_id(testid).inner_text())


def wait_until(page, js: str, arg: object = None, timeout: float = WAIT_MS, *,
               explain: Callable[[], object] | None = None) -> None:
    """Wait for ``js`` to be true; on a timeout, ``explain()`` (what the page or server shows) joins the error."""
    try:
        page.wait_for_function(js, arg=arg, timeout=timeout)
    except PlaywrightTimeoutError as exc:
        if explain is None:
            raise
        raise AssertionError(f"{js} not true within {timeout / 1e3:g} s; {explain()}") from exc


def open_console(page, server: ServerProcess, *, token: bool = True) -> None:
    page.goto(server.console_url if token else server.url + "/")
    page.get_by_test_id("connection-status").filter(has_text="connected").wait_for(timeout=15_000)
    wait_until(page, "() => Number.isFinite(parseFloat(document.querySelector('[data-testid=depth-value]').textContent))")


def mode_active(server: ServerProcess) -> str:
    with server.api() as api:
        return api.get("/api/mode").json()["active"]


def active_gains(server: ServerProcess) -> dict[str, Any]:
    with server.api() as api:
        return next(c for c in api.get("/api/controllers").json()["controllers"] if c["active"])["current"]


def fresh_health(server: ServerProcess) -> dict[str, Any]:
    with server.api() as api:
        return api.get("/api/health").json()


def latest_frame(server: ServerProcess) -> dict[str, Any]:
    with server.api() as api:
        return api.get("/api/state").json()


def test_readonly_without_token(page, fresh: ServerProcess) -> None:
    open_console(page, fresh, token=False)
    assert page.get_by_test_id("readonly-banner").is_visible()
    assert page.get_by_test_id("take-control").is_disabled()
    assert page.get_by_test_id("mode-auto-depth").is_disabled()
    assert page.get_by_test_id("arm").is_disabled() and page.get_by_test_id("disarm").is_disabled()
    assert page.get_by_test_id("armed-status").inner_text() == "ARMED"  # a watcher sees the armed state too
    page.get_by_test_id("estop").click()
    message = page.get_by_test_id("message")
    message.wait_for(state="visible")
    assert "token" in message.inner_text()
    assert mode_active(fresh) == "manual"  # a read-only console sends nothing
    screenshot(page, "console-readonly")


def test_token_is_taken_out_of_the_address_bar(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    assert "token=" not in page.url
    assert not page.get_by_test_id("readonly-banner").is_visible()


def test_auto_depth_converges_to_setpoint(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.get_by_test_id("mode-auto-depth").click()
    wait_until(page, "() => document.querySelector('[data-testid=mode-auto-depth]').classList.contains('on')")
    page.get_by_test_id("setpoint-depth").fill("30")
    page.get_by_test_id("setpoint-apply").click()
    # The target (reference) reaches 30 cm at a bounded rate, and the depth follows it.
    wait_until(page, "() => Math.abs(parseFloat(document.querySelector('[data-testid=depth-ref]').textContent) - 30) < 0.5")
    wait_until(page, "() => Math.abs(parseFloat(document.querySelector('[data-testid=depth-value]').textContent) - 30) < 2")
    assert abs(latest_frame(fresh)["state"]["depth_m"] - 0.30) < 0.03
    # The chart holds both: the last samples of actual and target are near 30 cm.
    last = page.evaluate("() => { const c = window.acrovConsole.depthChart; return [c.latest(0), c.latest(1), c.columns[0].length]; }")
    assert abs(last[0] - 30) < 3 and abs(last[1] - 30) < 0.5 and last[2] > 50
    screenshot(page, "console-auto-depth")
    # The pilot's time window: 30 s of vehicle time across the chart.
    page.get_by_test_id("time-window").select_option("30")
    wait_until(page, "() => { const x = window.acrovConsole.depthChart.plot.scales.x; return Math.abs(x.max - x.min - 30) < 0.5; }")


def test_gain_edit_validate_apply_revert(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    panel = page.get_by_test_id("gain-panel")
    kp = panel.get_by_test_id("gain-depth_kp")
    kp.wait_for()
    assert float(kp.input_value()) == pytest.approx(4.89)
    # An unsafe value: the validator refuses it and Apply stays disabled.
    kp.fill("-1")
    verdict = panel.get_by_test_id("gain-verdict")
    wait_until(page, "() => document.querySelector('[data-testid=gain-verdict]').dataset.kind === 'error'")
    assert "depth_kp" in verdict.inner_text()
    assert panel.get_by_test_id("gains-apply").is_disabled()
    # A safe value: the verdict is shown first, then Apply is allowed.
    kp.fill("6")
    wait_until(page, "() => ['ok', 'warning'].includes(document.querySelector('[data-testid=gain-verdict]').dataset.kind)",
               explain=lambda: f"verdict {verdict.get_attribute('data-kind')!r}: {verdict.inner_text()!r}; "
                               f"offload pending {fresh_health(fresh).get('offload_pending')}")
    panel.get_by_test_id("gains-apply").click()
    wait_until(page, "() => document.querySelector('[data-testid=gain-verdict]').textContent.includes('Applied')")
    current = active_gains(fresh)
    assert current["depth_kp"] == pytest.approx(6.0)
    assert float(panel.get_by_test_id("gain-depth_kp").input_value()) == pytest.approx(6.0)
    screenshot(page, "console-gains")
    panel.get_by_test_id("gains-revert").click()
    wait_until(page, "() => document.querySelector('[data-testid=gain-verdict]').textContent.includes('Reverted')")
    current = active_gains(fresh)
    assert current["depth_kp"] == pytest.approx(4.89)
    assert float(panel.get_by_test_id("gain-depth_kp").input_value()) == pytest.approx(4.89)


def test_trajectory_upload_start_and_scene(page, fresh: ServerProcess, browser, tmp_path: Path) -> None:
    plan = tmp_path / "dive-30cm.csv"
    plan.write_text("t_s,depth_m,pitch_rad\n0,0,0\n20,0.3,0\n40,0.3,0.05\n90,0.5,0.05\n130,0.5,0\n160,0.3,0\n")
    open_console(page, fresh)
    page.get_by_test_id("trajectory-upload").set_input_files(str(plan))
    status = page.get_by_test_id("trajectory-status")
    wait_until(page, "() => document.querySelector('[data-testid=trajectory-status]').textContent.includes('Uploaded')")
    assert "6 points" in status.inner_text()
    assert page.get_by_test_id("trajectory-preview").locator("canvas").count() >= 1
    page.get_by_test_id("trajectory-start").click()
    wait_until(page, "() => document.querySelector('[data-testid=mode]').textContent.startsWith('trajectory')")
    assert mode_active(fresh) == "trajectory"
    wait_until(page, "() => parseFloat(document.querySelector('[data-testid=depth-value]').textContent) > 20")
    page.evaluate("() => window.scrollTo(0, 0)")
    time.sleep(0.5)  # one more chart redraw
    screenshot(page, "console", docs=True, full_page=True)
    scene_screenshot(browser, fresh)
    # The dam-scan planner: the server generates the plan, the console previews it before any start.
    page.locator("#damscan summary").click()
    page.get_by_test_id("damscan-preview").click()
    wait_until(page, "() => document.querySelector('[data-testid=trajectory-status]').textContent.includes('Dam scan planned')")
    assert mode_active(fresh) == "trajectory"  # planning did not start anything
    assert "dam scan" in page.get_by_test_id("trajectory-list").inner_text()
    # A level scan's pitch axis spans a few degrees around 0, not uPlot's default 0-100 deg for a constant.
    lo, hi = page.evaluate("() => { const s = window.acrovConsole.trajectories.chart.scales.deg; return [s.min, s.max]; }")
    assert -10 <= lo <= -5 and 5 <= hi <= 10, (lo, hi)


def scene_screenshot(browser, server: ServerProcess) -> None:
    """The viser scene opens while the vehicle flies; its picture is taken for the README only.

    WebGL renders in software here: a picture needs seconds of drawing and about 15 s in all,
    for nothing a test asserts (tests/browser/test_scene.py checks what the scene is sent).
    """
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    try:
        pg = context.new_page()
        pg.goto(server.scene_url)
        pg.wait_for_selector("canvas", timeout=30_000)
        if not updating_doc_images():
            return
        # Headless Chromium renders WebGL in software and viser says so in a toast: hide it.
        pg.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
        time.sleep(6)
        screenshot(pg, "scene", docs=True)
    finally:
        context.close()


def test_estop_latches_and_rearms(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.get_by_test_id("mode-auto-depth").click()
    page.get_by_test_id("setpoint-depth").fill("25")
    page.get_by_test_id("setpoint-apply").click()
    wait_until(page, "() => parseFloat(document.querySelector('[data-testid=depth-value]').textContent) > 5")
    page.get_by_test_id("estop").click()
    wait_until(page, "() => document.querySelector('[data-testid=mode]').textContent.includes('E-STOP')")
    assert mode_active(fresh) == "estop"
    assert all(f == 0.0 for f in latest_frame(fresh)["thrust_n"])
    assert page.get_by_test_id("armed-status").inner_text() == "DISARMED"
    screenshot(page, "console-estop")
    page.get_by_test_id("mode-manual").click()
    wait_until(page, "() => document.querySelector('[data-testid=mode]').textContent.startsWith('manual')")
    assert mode_active(fresh) == "manual"
    wait_until(page, "() => document.querySelector('[data-testid=armed-status]').textContent === 'ARMED'")


def test_escape_is_estop_even_while_typing(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.get_by_test_id("mode-auto-depth").click()
    wait_until(page, "() => document.querySelector('[data-testid=mode]').textContent.includes('auto')")
    field = page.get_by_test_id("setpoint-depth")
    field.click()
    field.fill("3")
    page.keyboard.press("Escape")
    wait_until(page, "() => document.querySelector('[data-testid=mode]').textContent.includes('E-STOP')")
    assert mode_active(fresh) == "estop"


def test_keyboard_piloting_with_deadman(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    start = value(page, "depth-value")
    page.locator("body").click(position={"x": 5, "y": 300})
    page.keyboard.down("KeyF")  # dive, full deflection: both vertical thrusters at their limit
    wait_until(page, "(d0) => parseFloat(document.querySelector('[data-testid=depth-value]').textContent) > d0 + 5", start)
    assert latest_frame(fresh)["thrust_n"][4] > 0.1  # the vertical thrusters push down
    # At the limit: the bars turn red (no alert: the pilot asked for it, see test_console_truth.py).
    wait_until(page, "() => document.querySelector('[data-testid=thrust-5]').classList.contains('saturated')")
    # Deadman on focus loss: the key is still down, yet the console sends neutral.
    page.evaluate("() => window.dispatchEvent(new Event('blur'))")
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and abs(latest_frame(fresh)["thrust_n"][4]) > 1e-6:
        page.wait_for_timeout(100)
    assert abs(latest_frame(fresh)["thrust_n"][4]) < 1e-6
    page.keyboard.up("KeyF")


FAKE_GAMEPAD = """
(() => {
  const buttons = Array.from({ length: 17 }, () => ({ pressed: false, touched: false, value: 0 }));
  window.__pad = { id: "test pad (STANDARD GAMEPAD)", index: 0, connected: true, mapping: "standard",
                   axes: [0, 0, 0, 0], buttons, timestamp: 0 };
  navigator.getGamepads = () => [window.__pad, null, null, null];
})();
"""


@pytest.fixture
def pad_page(browser, fresh: ServerProcess):
    """A console page with a stand-in gamepad (headless Chromium has none), installed before load."""
    context = browser.new_context(viewport={"width": 1600, "height": 1000})
    try:
        pg = context.new_page()
        pg.add_init_script(FAKE_GAMEPAD)
        open_console(pg, fresh)
        pg.locator("#gamepad-status").filter(has_text="test pad").wait_for(timeout=5000)
        yield pg
    finally:
        context.close()


def test_gamepad_piloting(pad_page, fresh: ServerProcess) -> None:
    start = value(pad_page, "depth-value")
    pad_page.evaluate("() => { window.__pad.axes[1] = 1.0; }")  # left stick down: dive
    wait_until(pad_page, "(d0) => parseFloat(document.querySelector('[data-testid=depth-value]').textContent) > d0 + 5",
               start)
    pad_page.evaluate("() => { window.__pad.axes[1] = 0.05; }")  # back inside the dead zone: neutral
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and abs(latest_frame(fresh)["thrust_n"][4]) > 1e-6:
        time.sleep(0.1)
    assert abs(latest_frame(fresh)["thrust_n"][4]) < 1e-6


def test_gamepad_back_button_is_estop(pad_page, fresh: ServerProcess) -> None:
    pad_page.evaluate("() => { window.__pad.buttons[8].pressed = true; window.__pad.buttons[8].value = 1; }")
    wait_until(pad_page, "() => document.querySelector('[data-testid=mode]').textContent.includes('E-STOP')")
    assert mode_active(fresh) == "estop"


def test_scene_link_and_embed(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    assert page.get_by_test_id("scene-link").get_attribute("href").rstrip("/") == fresh.scene_url
    page.locator("#scene-toggle").click()
    assert page.locator("#scene-frame-wrap iframe").get_attribute("src").rstrip("/") == fresh.scene_url


def test_take_control_keeps_the_lease_and_alerts_when_lost(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.get_by_test_id("take-control").click()
    lease = page.get_by_test_id("lease-status")
    lease.filter(has_text="YOU HAVE CONTROL").wait_for(timeout=10_000)
    with fresh.api() as api:
        assert api.put("/api/mode", json={"auto_depth": True}).status_code == 409  # others are locked out
    losses_before = fresh.log().count("alert raised heartbeat_lost")
    # Longer than the 5 s heartbeat timeout: the heartbeat keeps the lease. Not time.sleep: every
    # request of the page passes this test's route handler, which runs only inside Playwright calls.
    page.wait_for_timeout(6500)
    assert "YOU HAVE CONTROL" in lease.inner_text()
    assert not [a for a in latest_frame(fresh)["alerts"] if "heartbeat" in a["code"] or "lease" in a["code"]]
    assert fresh.log().count("alert raised heartbeat_lost") == losses_before  # not even for a moment
    page.get_by_test_id("mode-auto-depth").click()  # our writes carry X-Lease
    wait_until(page, "() => document.querySelector('[data-testid=mode-auto-depth]').classList.contains('on')")
    with fresh.api() as api:  # another client takes the lease over
        api.post("/api/lease", json={"client": "intruder", "force": True}).raise_for_status()
    lease.filter(has_text="LEASE LOST").wait_for(timeout=10_000)
    assert "lease_lost" in page.get_by_test_id("alerts").inner_text()
    lease.filter(has_text="intruder has control").wait_for(timeout=10_000)  # and who took it
    # Our commands are now refused, in the pilot's words (code lease_required), not the API's.
    page.get_by_test_id("mode-hold").click()
    wait_until(page, "() => document.querySelector('[data-testid=message]').textContent.includes('intruder has control')")
    assert "LEASE LOST" in lease.inner_text()  # the loss stays on screen until the pilot acts


def test_the_bluerov2s_eight_thrusters_have_their_bars(page, tmp_path: Path) -> None:
    """A plant with eight thrusters: eight bars named by its file, the four verticals pushing on a dive."""
    server = start_server(tmp_path, "--scenario", "bluerov2-nominal")
    try:
        with server.api() as api:
            thrusters = api.get("/api/config").json()["thrusters"]
        assert [t["group"] for t in thrusters] == [None] * 4 + ["front"] * 2 + ["rear"] * 2
        open_console(page, server)
        wait_until(page, "() => document.querySelectorAll('.thrust-row').length === 8")
        names = page.locator(".thrust-name").all_inner_texts()
        assert names == [t["name"] for t in thrusters] and names[6] == "M7 rear-right vertical"
        page.locator("body").click(position={"x": 5, "y": 300})
        page.keyboard.down("KeyF")  # dive: the four verticals push down, the horizontals stay at zero
        wait_until(page, "() => [5, 6, 7, 8].every((i) => parseFloat(document.querySelector("
                         "`[data-testid=thrust-${i}] .thrust-value`).textContent) > 1)")
        assert page.locator("[data-testid=thrust-1] .thrust-value").inner_text() == "+0.00"
        page.keyboard.up("KeyF")
        # The recording keeps all eight (thrust7_n, ... after the server's columns) and reads back whole.
        (folder,) = (tmp_path / "runs" / "recordings").iterdir()

        def dived() -> bool:
            try:
                ts = load_timeseries(folder)
            except UserError:  # no row flushed yet
                return False
            return ts.thrust_cmd_n.shape[1] == 8 and float(np.max(ts.thrust_cmd_n[:, 6])) > 1.0

        until(dived, "the recording's thrust7_cmd_n never showed the dive", pause=lambda: page.wait_for_timeout(200))
        ts = load_timeseries(folder)
        assert (ts.front_columns, ts.rear_columns) == ((4, 5), (6, 7)) and np.max(abs(ts.thrust_cmd_n[:, :4])) < 1e-9
    finally:
        server.stop()
