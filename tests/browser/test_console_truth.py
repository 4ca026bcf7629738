"""Issue 15: the console tells the truth (token, lease holder, restarts, stale telemetry), fits a tablet, speaks
to pilots, bounds its forms by the server's limits and reads only what the API documents. Debian's Chromium
against the real server (``acrov serve``, time x5)."""

from __future__ import annotations

import re
import time
import uuid
from pathlib import Path
from typing import Any

import pytest

from .conftest import TOKEN, ServerProcess, contract_violations, screenshot, start_server
from .test_console import WAIT_MS, latest_frame, open_console, wait_until
from .test_console_arming import server_mode, text_of, wait_armed, wait_connected, wait_text

pytestmark = pytest.mark.browser

VIEWPORTS = [(1024, 768), (1280, 720), (1600, 1000)]
#: What the pilot flies with: in the first viewport, without scrolling.
FIRST_VIEWPORT = ["depth-value", "pitch-value", "mode-manual", "mode-auto-depth", "mode-auto-pitch", "mode-trajectory",
                  "mode-hold", "mode-surface", "arm", "disarm", "armed-status", "estop", "alert-indicator",
                  "trajectory-start", "trajectory-stop", "lease-status"]


def test_a_wrong_token_gives_a_read_only_console_that_says_why(page, fresh: ServerProcess) -> None:
    page.goto(f"{fresh.url}/?token=not-the-pilot-token-0000")
    wait_connected(page)
    banner = page.get_by_test_id("readonly-banner")
    assert banner.is_visible() and banner.get_attribute("data-reason") == "rejected"
    assert "rejected" in banner.inner_text()
    assert page.get_by_test_id("take-control").is_disabled() and page.get_by_test_id("arm").is_disabled()
    assert "read-only" in page.get_by_test_id("lease-status").inner_text()
    page.get_by_test_id("estop").click()  # says it cannot, instead of sending a refused command
    wait_text(page, "message", "needs the pilot token")
    assert server_mode(fresh)["active"] == "manual"
    assert page.evaluate("() => sessionStorage.getItem('acrov-token')") is None  # not kept for the next reload


def test_every_console_shows_who_holds_the_lease(page, fresh: ServerProcess, browser) -> None:
    open_console(page, fresh)
    other_context = browser.new_context(viewport={"width": 1600, "height": 1000})
    try:
        b = other_context.new_page()
        b.on("dialog", lambda d: d.accept())
        open_console(b, fresh)
        a_name = page.evaluate("() => window.acrovConsole.lease.clientName")
        b_name = b.evaluate("() => window.acrovConsole.lease.clientName")
        assert "nobody has control" in b.get_by_test_id("lease-status").inner_text()
        page.get_by_test_id("take-control").click()
        page.get_by_test_id("lease-status").filter(has_text="YOU HAVE CONTROL").wait_for(timeout=10_000)
        # B sees A, live from the frames (not only once a command is refused), and for how long.
        wait_until(b, "(n) => { const el = document.querySelector('[data-testid=lease-status]'); "
                      "return el.dataset.holder === n && /has control · \\d+ s/.test(el.textContent); }", a_name)
        assert b.get_by_test_id("lease-status").get_attribute("data-mine") == "false"
        # B takes over, then releases: A sees each change, and ends with nobody in control.
        b.get_by_test_id("take-control").click()
        b.get_by_test_id("lease-status").filter(has_text="YOU HAVE CONTROL").wait_for(timeout=10_000)
        page.get_by_test_id("lease-status").filter(has_text=f"LEASE LOST · {b_name} has control").wait_for(timeout=10_000)
        b.get_by_test_id("take-control").click()  # Release control
        page.get_by_test_id("lease-status").filter(has_text="nobody has control").wait_for(timeout=10_000)
        b.get_by_test_id("lease-status").filter(has_text="no lease: nobody has control").wait_for(timeout=10_000)
        assert "another client" not in page.get_by_test_id("lease-status").inner_text()
    finally:
        other_context.close()


def test_a_server_restart_is_a_notice_of_what_changed(page, tmp_path: Path) -> None:
    own = start_server(tmp_path)  # its own server: this test kills it, and starts another
    try:
        open_console(page, own)
        with own.api() as api:
            api.put("/api/setpoint", json={"depth_m": 0.3}).raise_for_status()  # auto depth, heading for 30 cm
        wait_until(page, f"() => {text_of('mode')}.startsWith('auto')")
        own.kill()  # a crash (and quicker than a shutdown)
        page.get_by_test_id("connection-status").filter(has_text="CONNECTION LOST").wait_for(timeout=15_000)
        assert "connection_lost" in page.get_by_test_id("alerts").inner_text()
        assert "connection_lost" in page.get_by_test_id("alerts-history").inner_text()
        screenshot(page, "console-connection-lost")
        # Tried again at least every 1.5 s however long the server is away (a 5 s cap showed a restart 8.6 s late).
        retries = page.evaluate("() => window.acrovConsole.telemetry.retries")
        wait_until(page, "(n) => window.acrovConsole.telemetry.retries >= n + 4", retries)
        assert page.evaluate("() => window.acrovConsole.telemetry.retryMs") <= 1500
        own = start_server(tmp_path, port=own.port, viser_port=own.viser_port)  # the same address, a new server
        notice = page.get_by_test_id("restart-notice")
        notice.wait_for(state="visible", timeout=30_000)
        changes = page.get_by_test_id("restart-changes").inner_text()
        assert "mode: auto depth → manual" in changes, changes
        assert "target depth: 30.0 cm → none (manual)" in changes, changes
        assert "controller: pid (unchanged)" in changes and "vehicle time" in changes, changes
        screenshot(page, "console-restart-notice")
        # A reset renews the run, not the instance: no notice.
        page.get_by_test_id("restart-dismiss").click()
        with own.api() as api:
            api.post("/api/sim/reset", json={}).raise_for_status()
        t0 = latest_frame(own)["t"]
        wait_until(page, "(t0) => window.acrovConsole.frame.t > t0 + 2", t0)
        assert not notice.is_visible()
    finally:
        own.kill()


def test_old_telemetry_dims_the_readouts_and_says_how_old(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    age = page.get_by_test_id("telemetry-age")
    assert not age.is_visible()
    page.evaluate("() => { window.acrovConsole.telemetry.receive = () => {}; }")  # the frames stop arriving
    age.wait_for(state="visible", timeout=10_000)
    assert "OLD" in age.inner_text()
    assert page.evaluate("() => document.body.classList.contains('no-telemetry')")


#: The health cells' labels that do not fit their cell (cut with an ellipsis).
TRUNCATED_HEALTH_LABELS = """() => [...document.querySelectorAll('.health-cell span')]
  .filter((s) => s.scrollWidth > s.clientWidth).map((s) => s.textContent)"""


def test_the_pilots_controls_fit_the_first_viewport(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    wait_text(page, "trajectory-status", "selected: ")  # the thesis profile, ready to Start
    for width, height in VIEWPORTS:
        page.set_viewport_size({"width": width, "height": height})
        page.evaluate("() => window.scrollTo(0, 0)")
        page.wait_for_timeout(200)  # layout and a redraw
        for testid in FIRST_VIEWPORT:
            box = page.get_by_test_id(testid).bounding_box()
            assert box is not None, (width, height, testid)
            assert box["y"] >= 0 and box["y"] + box["height"] <= height, (width, height, testid, box)
            assert box["x"] >= 0 and box["x"] + box["width"] <= width, (width, height, testid, box)
        assert page.evaluate(TRUNCATED_HEALTH_LABELS) == [], (width, height)
        if width == 1024:
            screenshot(page, "console-tablet", docs=True)
    page.set_viewport_size({"width": 1600, "height": 1000})


def test_refusals_speak_to_pilots_with_the_action_as_a_button(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.get_by_test_id("estop").click()
    wait_until(page, f"() => {text_of('mode')}.includes('E-STOP')")
    message = page.get_by_test_id("message")
    assert message.get_attribute("data-kind") == "critical"  # red, not a green "done"
    wait_text(page, "trajectory-status", "selected: ")
    page.get_by_test_id("trajectory-start").click()
    wait_text(page, "trajectory-status", "Start refused: E-STOP is latched: press Manual to re-arm")
    action = page.get_by_test_id("message-action")
    assert action.is_visible() and action.get_attribute("data-action") == "rearm"
    body = page.locator("body").inner_text()
    assert "PUT /api" not in body and "X-Lease" not in body and '"force"' not in body
    action.click()  # Re-arm
    wait_armed(page, True)
    assert server_mode(fresh)["active"] == "manual"
    # Surface mode: a setpoint is refused, and the button leaves the surface mode.
    page.get_by_test_id("mode-surface").click()
    wait_until(page, f"() => {text_of('mode')}.startsWith('SURFACE')")
    page.get_by_test_id("setpoint-depth").fill("20")
    page.get_by_test_id("setpoint-apply").click()
    wait_text(page, "message", "Surfacing: leave the surface mode first")
    assert action.get_attribute("data-action") == "leave-surface"
    action.click()
    wait_until(page, f"() => {text_of('mode')}.startsWith('manual')")
    # The server's metres, in the form's units; its own text stays in the API.
    text = page.evaluate("() => window.acrovConsole.api.setSetpoint({ depth_m: 1.5 }).catch((e) => [e.message, e.raw])")
    assert text[0] == "The depth: 150 cm is outside the depth limits [0, 104.8] cm", text  # no raw field path
    assert "1.5 m" in text[1]
    scan = page.evaluate("""async () => (await import('/js/api.js')).pilotText('invalid_input',
      'descent rate 0.163 m/s exceeds the 0.083 m/s the vertical thrusters allow')""")
    assert scan == "descent rate 16.3 cm/s exceeds the 8.3 cm/s the vertical thrusters allow"


def test_an_empty_gain_is_an_error_not_a_zero(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.evaluate("""() => { const api = window.acrovConsole.api; window.sent = [];
      const v = api.validateGains.bind(api); api.validateGains = (g) => { window.sent.push(g); return v(g); }; }""")
    kp = page.get_by_test_id("gain-depth_kp")
    kp.wait_for()
    kp.fill("")
    wait_text(page, "gain-verdict", "depth_kp: a number is needed")
    page.wait_for_timeout(600)  # longer than the validator's debounce: nothing may go out
    assert page.evaluate("() => window.sent") == []
    assert page.get_by_test_id("gains-apply").is_disabled()
    assert "unstable" not in page.get_by_test_id("gain-verdict").inner_text().lower()
    kp.fill("5")  # a number again: checked by the server
    wait_until(page, "() => window.sent.length === 1 && window.sent[0].depth_kp === 5")


def test_the_status_follows_the_vehicle(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    wait_text(page, "trajectory-status", "selected: ")
    page.get_by_test_id("trajectory-start").click()
    wait_until(page, f"() => {text_of('mode')}.startsWith('trajectory')")
    page.locator("#trajectory-progress").wait_for(state="visible")
    page.get_by_test_id("mode-hold").click()  # Hold during the plan: stopped, and said so
    wait_text(page, "trajectory-status", "stopped: holding the plan's depth and pitch")
    page.locator("#trajectory-progress").wait_for(state="hidden")
    # E-STOP: a red banner that stays as long as the latch (not a green one gone after 4 s).
    page.keyboard.press("Escape")
    wait_until(page, f"() => {text_of('mode')}.includes('E-STOP')")
    page.get_by_test_id("trajectory-start").click()
    wait_text(page, "trajectory-status", "Start refused")
    page.wait_for_timeout(4500)
    assert page.get_by_test_id("message").is_visible()
    assert page.get_by_test_id("message").get_attribute("data-kind") in ("critical", "error")
    page.get_by_test_id("mode-manual").click()  # re-armed: the refusal no longer holds, and goes
    wait_armed(page, True)
    wait_until(page, f"() => !{text_of('trajectory-status')}.includes('refused')")
    wait_until(page, "() => document.querySelector('[data-testid=message]').dataset.kind !== 'critical'")
    # Surface at the surface: the ascent ends at once, the thrusters are off, and the pill says so.
    page.get_by_test_id("mode-surface").click()
    wait_text(page, "mode", "SURFACED: thrusters off")
    assert "auto" not in page.get_by_test_id("mode").inner_text()


def test_forms_are_bounded_by_the_servers_limits(page, fresh: ServerProcess, tmp_path: Path) -> None:
    open_console(page, fresh)
    # The preselected thesis profile shows its saturation warning (thruster 6 at 1.19 N against 1.10 N).
    wait_text(page, "trajectory-status", "1.19 N on thruster 6, limit 1.10 N")
    with fresh.api() as api:
        env = api.get("/api/config").json()["envelope"]
    depth_max_cm = round(env["depth_max_m"] * 100, 1)
    page.get_by_test_id("setpoint-depth").fill("150")
    wait_text(page, "setpoint-error", f"above the limit {depth_max_cm} cm")
    assert page.get_by_test_id("setpoint-apply").is_disabled()
    page.get_by_test_id("setpoint-depth").fill("30")
    page.get_by_test_id("setpoint-error").wait_for(state="hidden")
    assert page.get_by_test_id("setpoint-apply").is_enabled()
    page.locator("#damscan summary").click()
    page.get_by_test_id("damscan-bottom").fill("120")
    wait_text(page, "damscan-error", f"Bottom: 120 cm is above the limit {depth_max_cm} cm")
    page.get_by_test_id("damscan-bottom").fill("80")
    page.get_by_test_id("damscan-speed").fill("20")
    speed_max = round(min(env["max_descent_rate_mps"], env["max_ascent_rate_mps"]) * 100, 1)
    wait_text(page, "damscan-error", f"Speed: 20 cm/s is above the limit {speed_max} cm/s")
    page.get_by_test_id("damscan-speed").fill("")
    wait_text(page, "damscan-error", "Speed: a number is needed")
    assert page.get_by_test_id("damscan-preview").is_disabled()
    page.get_by_test_id("damscan-speed").fill("4")
    page.get_by_test_id("damscan-error").wait_for(state="hidden")
    # A one-point plan is refused before upload; a second plan of the same name gets a suffix, said so.
    one = tmp_path / "one.csv"
    one.write_text("t_s,depth_m,pitch_rad\n0,0.2,0\n")
    page.get_by_test_id("trajectory-upload").set_input_files(str(one))
    wait_text(page, "trajectory-status", "a plan needs at least 2 points (this one has 1)")
    name = f"dive-{uuid.uuid4().hex[:6]}"  # the shared server keeps the plans earlier tests stored
    dive = tmp_path / f"{name}.csv"
    dive.write_text("t_s,depth_m,pitch_rad\n0,0,0\n30,0.2,0\n")
    page.get_by_test_id("trajectory-upload").set_input_files(str(dive))
    wait_text(page, "trajectory-status", f'Uploaded "{name}"')
    page.get_by_test_id("trajectory-upload").set_input_files([])
    page.get_by_test_id("trajectory-upload").set_input_files(str(dive))
    wait_text(page, "trajectory-status", f'A plan named "{name}" is already stored: this one is stored as "{name} (2)"')
    with fresh.api() as api:
        names = [t["name"] for t in api.get("/api/trajectories").json()]
    assert names.count(name) == 1 and f"{name} (2)" in names


def test_the_charts_start_with_the_recent_flight(page, fresh: ServerProcess) -> None:
    with fresh.api() as api:  # some flight before the console opens
        t0 = api.get("/api/state").json()["t"]
        while api.get("/api/state").json()["t"] < t0 + 15:
            time.sleep(0.2)
    open_console(page, fresh)
    first = page.evaluate("() => { const c = window.acrovConsole.depthChart.columns[0]; return [c[0], c.length]; }")
    assert first[0] <= t0 + 1 and first[1] > 100, first  # drawn from GET /api/history, not from the frames since


def test_full_manual_input_is_no_saturation_alert(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    # The history the console shows is the server's, earlier tests' alerts included: count this test's own.
    saturation_lines = "() => [...document.querySelectorAll('[data-testid=alerts-history] li')]" \
                       ".filter((li) => li.textContent.includes(' saturation')).length"
    before = page.evaluate(saturation_lines)
    with fresh.api() as api:
        earlier = api.get("/api/alerts").json()  # the server's records so far: this test's are the others
    page.locator("body").click(position={"x": 5, "y": 300})
    page.keyboard.down("KeyF")  # full dive: the vertical thrusters at their limit, as the pilot asked
    wait_until(page, "() => document.querySelector('[data-testid=thrust-5]').classList.contains('saturated')")
    t0 = latest_frame(fresh)["t"]
    # Longer than the 5 s of the sustained-saturation failsafe: neither alert for the pilot's own stick.
    wait_until(page, "(t0) => window.acrovConsole.frame.t > t0 + 6", t0)
    page.keyboard.up("KeyF")
    assert not [a["code"] for a in latest_frame(fresh)["alerts"] if "saturation" in a["code"]]
    with fresh.api() as api:
        assert not [a for a in api.get("/api/alerts").json() if "saturation" in a["code"] and a not in earlier]
    assert "saturation" not in page.get_by_test_id("alerts-active").inner_text()
    assert page.evaluate(saturation_lines) == before  # nor a line of the history


PLAN_ID = re.compile(r"/api/trajectories/(?!dam-scan|stop)[^/:]+(/|:)")
CONTRACT_READS = ["GET /api/config: envelope.max_descent_rate_mps", "GET /api/controllers: controllers[].gains_schema",
                  "ws /ws/telemetry: lease", "ws /ws/telemetry: instance_id", "GET /api/history: t_s",
                  "GET /api/trajectories/{id}: trajectory.points", "error POST /api/trajectories/{id}/start: code"]


def test_the_console_reads_only_documented_fields(page, fresh: ServerProcess, openapi: dict[str, Any]) -> None:
    """Every field the console reads is recorded (the page fixture checks them all against /openapi.json)."""
    open_console(page, fresh)
    page.get_by_test_id("disarm").click()
    wait_armed(page, False)
    page.get_by_test_id("trajectory-start").click()  # refused: an error body is read too
    wait_text(page, "trajectory-status", "Arm the vehicle first")
    page.get_by_test_id("take-control").click()
    page.get_by_test_id("lease-status").filter(has_text="YOU HAVE CONTROL").wait_for(timeout=10_000)
    def normalised_reads() -> tuple[list[str], set[str]]:
        # The preselected plan is the scenario's or one an earlier test stored on the shared server.
        reads = page.evaluate("() => [...window.__acrovReads]")
        return reads, {PLAN_ID.sub(r"/api/trajectories/{id}\1", r) for r in reads}

    # Some reads come from fetches the page makes on its own (the plan's preview): wait for them,
    # with a deadline only as a guard against a hung page.
    deadline = time.monotonic() + 20.0
    reads, normalised = normalised_reads()
    while not set(CONTRACT_READS) <= normalised and time.monotonic() < deadline:
        page.wait_for_timeout(200)
        reads, normalised = normalised_reads()
    for read in CONTRACT_READS:
        assert read in normalised, (read, sorted(normalised))
    assert len(reads) > 60
    # The check fails on what the API does not have: the old fallback guesses, a renamed field.
    guesses = ["GET /api/controllers: items", "GET /api/controllers: controllers[].json_schema",
               "GET /api/config: scene_url", "ws /ws/telemetry: lease.holder", "GET /api/history: depth_cm"]
    assert contract_violations(guesses, openapi) == guesses
    assert contract_violations(["GET /api/controllers: controllers[].current.depth_kp"], openapi) == []
    # And the guesses are gone from the source.
    js = Path(__file__).parents[2] / "acrov_server" / "frontend" / "js"
    source = "\n".join(p.read_text() for p in js.glob("*.js"))
    for guess in ("?? body?.items", "c.json_schema", "c.scene_url", "scene?.url", "c.default_gains", "body?.reasons"):
        assert guess not in source, guess
    assert TOKEN  # (the page was opened with the pilot token)
