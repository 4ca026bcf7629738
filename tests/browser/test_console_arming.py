"""The console's armed state, its refusals in the pilot's words, the telemetry socket's auth and the
lease across reloads, in Debian's Chromium against the real server (``acrov serve``, time x5)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from .conftest import ARTIFACTS, TOKEN, ServerProcess, start_server
from .test_console import WAIT_MS, latest_frame, open_console, wait_until

pytestmark = pytest.mark.browser

NEUTRAL_WAIT_ANSWERS = 10  # ignored inputs to see before checking that the hint was given once


def text_of(testid: str) -> str:
    return f"document.querySelector('[data-testid={testid}]').textContent"


def wait_text(page, testid: str, fragment: str, timeout: float = WAIT_MS) -> None:
    wait_until(page, f"(s) => {text_of(testid)}.includes(s)", fragment, timeout)


def server_mode(server: ServerProcess) -> dict[str, Any]:
    with server.api() as api:
        return api.get("/api/mode").json()


def topbar_screenshot(page, name: str) -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.locator("header.topbar").screenshot(path=str(path))
    return path


def wait_armed(page, armed: bool) -> None:
    """The top bar's armed pill reads ARMED (or DISARMED), exactly ("DISARMED" contains "ARMED")."""
    state, text = ("armed", "ARMED") if armed else ("disarmed", "DISARMED")
    wait_until(page, "([state, text]) => { const el = document.querySelector('[data-testid=armed-status]'); "
                     "return el.dataset.state === state && el.textContent === text; }", [state, text])


def wait_connected(page) -> None:
    page.get_by_test_id("connection-status").filter(has_text="connected").wait_for(timeout=15_000)
    wait_until(page, "() => window.acrovConsole.frame !== null")


def test_armed_indicator_follows_disarm_and_arm(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    armed = page.get_by_test_id("armed-status")
    wait_armed(page, True)
    topbar_screenshot(page, "topbar-armed")
    # Disarm from the button: the frame says so, and so does the top bar.
    page.get_by_test_id("disarm").click()
    wait_until(page, "() => window.acrovConsole.frame.armed === false && window.acrovConsole.frame.mode.armed === false")
    wait_armed(page, False)
    assert server_mode(fresh)["armed"] is False
    assert latest_frame(fresh)["armed"] is False
    assert all(f == 0.0 for f in latest_frame(fresh)["thrust_n"])
    assert page.get_by_test_id("arm").is_enabled()  # only a latched E-STOP disables Arm
    topbar_screenshot(page, "topbar-disarmed")
    # Disarmed, a trajectory is refused in the pilot's words (code not_armed), not the API's text.
    wait_text(page, "trajectory-status", "selected")  # the scenario's plan is preselected
    page.get_by_test_id("trajectory-start").click()
    wait_text(page, "trajectory-status", "Arm the vehicle first")
    assert "POST /api" not in page.get_by_test_id("trajectory-status").inner_text()
    assert server_mode(fresh)["active"] == "manual"
    # Arm again.
    page.get_by_test_id("arm").click()
    wait_until(page, "() => window.acrovConsole.frame.armed === true && window.acrovConsole.frame.mode.armed === true")
    wait_armed(page, True)
    assert armed.inner_text() == "ARMED"
    assert server_mode(fresh)["armed"] is True


def test_disarm_ends_a_trajectory_holding(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    wait_text(page, "trajectory-status", "selected")
    page.get_by_test_id("trajectory-start").click()
    wait_until(page, f"() => {text_of('mode')}.startsWith('trajectory')")
    page.get_by_test_id("disarm").click()
    wait_armed(page, False)
    wait_until(page, f"() => {text_of('mode')}.startsWith('auto')")  # holding, thrusters off
    assert server_mode(fresh) == {"active": "auto", "auto_depth": True, "auto_pitch": True, "armed": False}


def test_estop_disarms_and_manual_rearms(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    wait_armed(page, True)
    page.get_by_test_id("estop").click()
    wait_until(page, f"() => {text_of('mode')}.includes('E-STOP')")
    wait_armed(page, False)
    mode = server_mode(fresh)
    assert mode["active"] == "estop" and mode["armed"] is False
    # Arm cannot clear the latch: it is disabled, and its tooltip says what does.
    arm = page.get_by_test_id("arm")
    assert arm.is_disabled()
    assert "Manual" in arm.get_attribute("title")
    assert page.get_by_test_id("disarm").is_enabled()
    topbar_screenshot(page, "topbar-estop")
    page.get_by_test_id("mode-manual").click()
    wait_armed(page, True)
    wait_until(page, f"() => {text_of('mode')}.startsWith('manual')")
    wait_until(page, "() => window.acrovConsole.frame.armed === true")
    assert server_mode(fresh) == {"active": "manual", "auto_depth": False, "auto_pitch": False, "armed": True}
    assert page.get_by_test_id("arm").is_enabled()
    assert "re-armed" in page.get_by_test_id("message").inner_text()


HINT_SPY = """() => {
  const c = window.acrovConsole;
  c.hints = [];
  c.answers = {};
  const hint = c.pilotIgnored.bind(c);
  c.pilotIgnored = (reason) => { c.hints.push(reason); hint(reason); };
  const note = c.pilot.noteAnswer.bind(c.pilot);
  c.pilot.noteAnswer = (res) => {
    const k = res ? String(res.ignored_because ?? "applied") : "none";
    c.answers[k] = (c.answers[k] ?? 0) + 1;
    note(res);
  };
}"""


def test_a_stick_held_over_the_rearm_must_be_centred(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.evaluate(HINT_SPY)
    page.locator("body").click(position={"x": 5, "y": 300})
    page.keyboard.down("KeyF")  # dive, and keep the key down through the E-STOP and the re-arm
    wait_until(page, "() => (window.acrovConsole.answers.applied ?? 0) > 0")
    page.keyboard.press("Escape")
    wait_until(page, f"() => {text_of('mode')}.includes('E-STOP')")
    wait_text(page, "pilot-hint", "E-STOP is latched: press Manual to re-arm")
    page.get_by_test_id("mode-manual").click()
    wait_armed(page, True)
    # Still held: the server ignores it until the stick is centred, and the console says so.
    hint = page.get_by_test_id("pilot-hint")
    wait_text(page, "pilot-hint", "Centre the stick to take control")
    wait_until(page, f"() => (window.acrovConsole.answers.waiting_for_neutral ?? 0) >= {NEUTRAL_WAIT_ANSWERS}")
    hints = page.evaluate("() => window.acrovConsole.hints")
    assert hints.count("waiting_for_neutral") == 1, hints  # once, however many answers said it
    assert hint.is_visible()
    page.locator("#pilot-panel").screenshot(path=str(ARTIFACTS / "pilot-hint.png"))
    frame = latest_frame(fresh)
    assert frame["armed"] is True and frame["mode"]["active"] == "manual"
    assert frame["thrust_n"][4] == 0.0  # the held key does not drive the thrusters
    # Centred: the hint goes; the next press flies.
    page.keyboard.up("KeyF")
    hint.wait_for(state="hidden")
    d0 = latest_frame(fresh)["state"]["depth_m"]
    page.keyboard.down("KeyF")
    wait_until(page, "(d0) => window.acrovConsole.frame.state.depth_m > d0 + 0.03", d0)
    assert latest_frame(fresh)["thrust_n"][4] > 0.1
    page.keyboard.up("KeyF")
    assert page.evaluate("() => window.acrovConsole.hints").count("waiting_for_neutral") == 1


MANUAL_SPY = """() => {
  const c = window.acrovConsole;
  c.manualDone = [];
  const manual = c.api.manual.bind(c.api);
  c.api.manual = async (cmd) => {
    const res = await manual(cmd);
    c.manualDone.push({ ...cmd, ignored: res?.ignored_because ?? null });
    return res;
  };
}"""
LAST_SENT_NEUTRAL = "() => { const d = window.acrovConsole.manualDone; const l = d[d.length - 1]; " \
                    "return l !== undefined && l.heave === 0; }"


def test_a_deflected_stick_does_not_arm(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.get_by_test_id("disarm").click()
    wait_armed(page, False)
    page.evaluate(MANUAL_SPY)
    page.locator("body").click(position={"x": 5, "y": 300})
    page.keyboard.down("KeyF")  # disarmed: the input does nothing, and the console says why
    wait_text(page, "pilot-hint", "Arm the vehicle first")
    wait_until(page, "() => window.acrovConsole.manualDone.some((m) => m.heave > 0 && m.ignored === 'not_armed')")
    page.get_by_test_id("arm").click()
    wait_text(page, "message", "Centre the stick before arming")  # code input_not_neutral, in words
    assert server_mode(fresh)["armed"] is False
    wait_armed(page, False)
    # Centred (the console sends neutral when the key is released): now it arms.
    page.keyboard.up("KeyF")
    wait_until(page, LAST_SENT_NEUTRAL)
    page.get_by_test_id("arm").click()
    wait_armed(page, True)
    assert server_mode(fresh)["armed"] is True
    page.get_by_test_id("pilot-hint").wait_for(state="hidden")  # "arm first" no longer holds


def test_refusals_are_in_the_pilots_words(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    texts = page.evaluate("""async () => {
      const { pilotText } = await import('/js/api.js');
      const codes = ['input_not_neutral', 'estop_latched', 'not_armed', 'lease_required', 'lease_held', 'gains_changed'];
      return Object.fromEntries(codes.map((c) => [c, pilotText(c, "held by 'bob' (for 3 s)", { holder: 'alice' })]));
    }""")
    assert texts["input_not_neutral"] == "Centre the stick before arming"
    assert texts["estop_latched"] == "E-STOP is latched: press Manual to re-arm"
    assert texts["not_armed"] == "Arm the vehicle first"
    assert texts["lease_required"] == texts["lease_held"] == "alice has control"
    assert "check it again" in texts["gains_changed"]
    # Another client holds the lease: our command is refused with its name, not the API's text.
    with fresh.api() as api:
        api.post("/api/lease", json={"client": "deck-laptop", "force": False}).raise_for_status()
    page.get_by_test_id("lease-status").filter(has_text="deck-laptop has control").wait_for(timeout=10_000)
    page.get_by_test_id("disarm").click()
    wait_text(page, "message", "deck-laptop has control")
    assert server_mode(fresh)["armed"] is True


def test_the_telemetry_socket_never_carries_the_token(page, fresh: ServerProcess) -> None:
    sockets: list[tuple[str, list[Any]]] = []

    def opened(ws) -> None:
        sent: list[Any] = []
        ws.on("framesent", lambda payload: sent.append(payload))
        sockets.append((ws.url, sent))

    page.on("websocket", opened)
    open_console(page, fresh)
    # A reconnection (the server or the link dropped it) must not put it in the URL either.
    page.evaluate("() => window.acrovConsole.telemetry.ws.close()")
    wait_until(page, "() => window.acrovConsole.telemetry.ws && window.acrovConsole.telemetry.ws.readyState === 1")
    wait_connected(page)
    for _ in range(100):  # Playwright reports the sent frames asynchronously
        if all(sent for url, sent in sockets if "/ws/telemetry" in url):
            break
        page.wait_for_timeout(50)
    urls = [url for url, _ in sockets if "/ws/telemetry" in url]
    assert len(urls) >= 2, urls
    for url, sent in sockets:
        assert "token=" not in url and TOKEN not in url, url
        if "/ws/telemetry" in url:
            assert sent and json.loads(sent[0]) == {"token": TOKEN}  # the token is the first message
    assert "token=" not in page.url


def test_the_socket_authenticates_by_message_when_reads_need_the_token(browser, tmp_path: Path) -> None:
    """On a network bind reads need the token: the console sends it as the socket's first message."""
    own = start_server(tmp_path, "--host", "0.0.0.0")
    errors: list[str] = []
    contexts = []
    try:
        for _ in range(2):
            contexts.append(browser.new_context(viewport={"width": 1600, "height": 1000}))
        pilot = contexts[0].new_page()
        pilot.on("pageerror", lambda exc: errors.append(str(exc)))
        open_console(pilot, own)  # connected, with numbers on screen
        assert pilot.evaluate("() => window.acrovConsole.telemetry.frames") > 0
        # Without the token the page itself is refused (issue 27: a network bind guards the page like
        # the API's reads), and the answer says what to open instead.
        watcher = contexts[1].new_page()
        watcher.on("pageerror", lambda exc: errors.append(str(exc)))
        answer = watcher.goto(own.url + "/")
        assert answer is not None and answer.status == 401
        assert "token" in watcher.content()
    finally:
        for c in contexts:
            c.close()
        own.stop()
    assert not errors, errors


def test_a_reload_keeps_the_lease_and_another_tab_must_force(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.get_by_test_id("take-control").click()
    lease = page.get_by_test_id("lease-status")
    lease.filter(has_text="YOU HAVE CONTROL").wait_for(timeout=10_000)
    lease_id = page.evaluate("() => window.acrovConsole.api.leaseId")
    client = page.evaluate("() => window.acrovConsole.lease.clientName")
    assert lease_id
    with fresh.api() as api:
        assert api.get("/api/lease").json()["client"] == client
    page.reload()
    wait_connected(page)
    # The reloaded tab knows the lease is its own, and offers to resume it.
    lease.filter(has_text="your lease").wait_for(timeout=10_000)
    assert page.get_by_test_id("take-control").inner_text() == "Resume control"
    assert page.evaluate("() => window.acrovConsole.api.leaseId") is None
    page.get_by_test_id("take-control").click()
    lease.filter(has_text="YOU HAVE CONTROL").wait_for(timeout=10_000)
    assert page.evaluate("() => window.acrovConsole.api.leaseId") == lease_id  # the same lease, resumed
    assert page.evaluate("() => window.acrovConsole.lease.clientName") == client
    with fresh.api() as api:
        assert api.get("/api/lease").json()["client"] == client
    wait_text(page, "message", "resumed")
    page.get_by_test_id("mode-auto-depth").click()  # and it flies with it
    wait_until(page, "() => document.querySelector('[data-testid=mode-auto-depth]').classList.contains('on')")

    # A second tab has no lease of its own: it sees who has control and must force, knowingly.
    second = page.context.new_page()
    errors: list[str] = []
    second.on("pageerror", lambda exc: errors.append(str(exc)))
    dialogs: list[str] = []

    def accept(d) -> None:
        dialogs.append(d.message)
        d.accept()
    second.on("dialog", accept)
    open_console(second, fresh)
    second.get_by_test_id("lease-status").filter(has_text=f"{client} has control").wait_for(timeout=10_000)
    assert second.get_by_test_id("take-control").inner_text() == "Take control"
    second.get_by_test_id("take-control").click()
    second.get_by_test_id("lease-status").filter(has_text="YOU HAVE CONTROL").wait_for(timeout=10_000)
    assert len(dialogs) == 1 and f"{client} has control" in dialogs[0], dialogs
    second_id = second.evaluate("() => window.acrovConsole.api.leaseId")
    assert second_id and second_id != lease_id
    with fresh.api() as api:
        assert api.get("/api/lease").json()["client"] == second.evaluate("() => window.acrovConsole.lease.clientName")
    lease.filter(has_text="LEASE LOST").wait_for(timeout=10_000)
    second.close()
    assert not errors, errors


def test_a_duplicated_tab_does_not_share_the_lease(page, fresh: ServerProcess) -> None:
    """A tab opened from the console inherits its sessionStorage (so its lease id): it must still force."""
    open_console(page, fresh)
    page.get_by_test_id("take-control").click()
    page.get_by_test_id("lease-status").filter(has_text="YOU HAVE CONTROL").wait_for(timeout=10_000)
    lease_id = page.evaluate("() => window.acrovConsole.api.leaseId")
    with page.context.expect_page() as opened:
        page.evaluate("() => window.open(location.href)")
    copy = opened.value
    dialogs: list[str] = []

    def dismiss(d) -> None:
        dialogs.append(d.message)
        d.dismiss()
    copy.on("dialog", dismiss)
    wait_connected(copy)
    assert copy.evaluate("() => sessionStorage.getItem('acrov-token')") == TOKEN  # the copy has it all
    # The original answered that it flies with that lease: the copy forgot it and took a name of its own.
    wait_until(copy, "() => sessionStorage.getItem('acrov-lease') === null")
    assert copy.evaluate("() => window.acrovConsole.lease.clientName") != \
        page.evaluate("() => window.acrovConsole.lease.clientName")
    copy.get_by_test_id("lease-status").filter(has_text="has control").wait_for(timeout=10_000)
    copy.get_by_test_id("take-control").click()
    wait_until(copy, "() => document.querySelector('[data-testid=message]').textContent.startsWith('Take control failed')")
    assert "has control" in copy.get_by_test_id("message").inner_text()
    assert len(dialogs) == 1  # asked to force, and the pilot said no
    assert "YOU HAVE CONTROL" in page.get_by_test_id("lease-status").inner_text()
    assert page.evaluate("() => window.acrovConsole.api.leaseId") == lease_id
    copy.close()


def test_the_pre_dive_checklist_shows_a_leak_red_and_arm_is_refused_naming_it(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    assert not page.get_by_test_id("prearm").is_visible()  # armed: no checklist
    page.get_by_test_id("disarm").click()
    wait_armed(page, False)
    leak = "document.querySelector('[data-testid=prearm-leak]')"
    wait_until(page, f"() => {leak}?.dataset.state === 'pass'")
    # Each check has its line, green while it passes; the depth zero's is amber or green, never red (warn).
    states = page.evaluate("() => [...document.querySelectorAll('#prearm-list li')].map(li => li.dataset.state)")
    assert len(states) == 9 and "fail" not in states
    with fresh.api() as api:
        api.post("/api/sim/events", json={"kind": "leak"}).raise_for_status()
    wait_until(page, f"() => {leak}.dataset.state === 'fail' && {leak}.textContent.includes('wet')")
    ARTIFACTS.mkdir(exist_ok=True)
    page.get_by_test_id("prearm").screenshot(path=str(ARTIFACTS / "prearm-leak.png"))
    page.get_by_test_id("arm").click()
    wait_text(page, "message-text", "Not armed: leak")
    assert server_mode(fresh)["armed"] is False
    with fresh.api() as api:
        api.delete("/api/sim/faults").raise_for_status()
    wait_until(page, f"() => {leak}.dataset.state === 'pass' && "
                     "document.querySelector('[data-testid=prearm-sensor_link]').dataset.state === 'pass'")
    page.get_by_test_id("arm").click()
    wait_armed(page, True)
    wait_until(page, "() => document.querySelector('[data-testid=prearm]').hidden")


def test_a_forced_arm_on_the_simulator_asks_first_names_the_failed_checks_and_is_recorded(
        page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    page.get_by_test_id("disarm").click()
    wait_armed(page, False)
    leak = "document.querySelector('[data-testid=prearm-leak]')"
    wait_until(page, f"() => {leak}?.dataset.state === 'pass'")
    force = page.get_by_test_id("force-arm")
    assert force.is_hidden()  # nothing refuses: nothing to force
    with fresh.api() as api:
        api.post("/api/sim/events", json={"kind": "leak"}).raise_for_status()
    wait_until(page, f"() => {leak}.dataset.state === 'fail' && "
                     "!document.querySelector('[data-testid=force-arm]').hidden")
    asked: list[str] = []

    def answer(accept: bool) -> Any:
        def on_dialog(dialog: Any) -> None:
            asked.append(dialog.message)
            dialog.accept() if accept else dialog.dismiss()
        return on_dialog

    page.once("dialog", answer(False))
    force.click()
    assert len(asked) == 1 and "Leak" in asked[0] and "SIMULATED" in asked[0], asked
    assert server_mode(fresh)["armed"] is False  # declined: nothing sent
    page.once("dialog", answer(True))
    force.click()
    wait_armed(page, True)
    wait_text(page, "message-text", "Forced arm (simulator): Leak overridden")
    assert "prearm_forced" in {a["code"] for a in latest_frame(fresh)["alerts"]}  # recorded as forced
    with fresh.api() as api:
        api.delete("/api/sim/faults").raise_for_status()
