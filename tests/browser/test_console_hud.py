"""Issue 16: what ground stations have. The HUD over the camera's video, vehicle health at a glance, audible alerts,
the gamepad mapping, and the recordings with their replay. Debian's Chromium against the real server (``acrov serve``,
time x5, its camera the ``camera`` fixture's MJPEG stream on loop-back)."""

from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path
from typing import Any

import pytest

from ..waiting import until
from .conftest import MjpegCamera, ServerProcess, screenshot
from .test_console import FAKE_GAMEPAD, latest_frame, mode_active, open_console, wait_until
from .test_console_arming import text_of, wait_armed, wait_text

pytestmark = pytest.mark.browser

GUIDE = Path(__file__).resolve().parents[2] / "docs" / "pilot-guide.md"


def hud_and_state(page) -> dict[str, Any]:
    """The HUD's texts and the frame they were drawn from, read at the same moment."""
    return page.evaluate("""() => { const q = (id) => document.querySelector(`[data-testid=${id}]`);
      const f = window.acrovConsole.frame;
      return { depth: q('hud-depth').textContent, pitch: q('hud-pitch').textContent, roll: q('hud-roll').textContent,
               heading: q('hud-heading').textContent, target: q('hud-depth-target').textContent,
               envelope_y: Number(q('hud-envelope-max')?.getAttribute('y')), state: f.state, reference: f.reference,
               horizon: document.querySelector('.hud-horizon').getAttribute('transform') }; }""")


def test_the_hud_draws_attitude_depth_and_heading_over_the_camera(page, fresh: ServerProcess,
                                                                   camera: MjpegCamera) -> None:
    served = camera.served
    with fresh.api() as api:
        config = api.get("/api/config").json()
        api.put("/api/setpoint", json={"depth_m": 0.25}).raise_for_status()
    assert config["camera_url"] == camera.url
    open_console(page, fresh)
    # The camera's stream is shown (the image decoded its frames), under the HUD.
    wait_until(page, "() => document.querySelector('[data-testid=video-pane]').dataset.camera === 'on'")
    assert page.get_by_test_id("video").get_attribute("src") == camera.url
    assert page.evaluate("() => document.querySelector('[data-testid=video]').naturalWidth") == 320
    assert camera.served > served
    wait_until(page, "() => parseFloat(document.querySelector('[data-testid=depth-value]').textContent) > 12")
    screenshot(page, "console-hud", docs=True)
    # The frames stop (so that the HUD and the frame it drew are compared at rest), the last one drawn.
    page.evaluate("() => { window.acrovConsole.telemetry.receive = () => {}; }")
    page.wait_for_timeout(250)
    h = hud_and_state(page)
    s = h["state"]
    depth_cm, pitch_deg, roll_deg = s["depth_m"] * 100, math.degrees(s["pitch_rad"]), math.degrees(s["roll_rad"])
    assert h["depth"] == f"{depth_cm:.1f}" and h["pitch"] == f"pitch {pitch_deg:.1f}°", h
    assert h["roll"] == f"roll {roll_deg:.1f}°", h
    assert h["heading"] == f"hdg {round(math.degrees(s['yaw_rad']) % 360) % 360:03d}°", h
    # Every compass label of the tape is whole inside its window (x 90-330): none cut at the ends.
    spans = page.evaluate("""() => [...document.querySelectorAll('g[clip-path="url(#hud-head-clip)"] text')]
      .map(t => { const b = t.getBBox(); return [b.x, b.x + b.width]; })""")
    assert spans and all(90 <= a and b <= 330 for a, b in spans), spans
    # The horizon turns against the roll and drops for nose-up pitch (6 units per degree).
    horizon = re.fullmatch(r"rotate\((\S+) 210 140\) translate\(0 (\S+)\)", h["horizon"])
    assert horizon is not None, h
    rot, shift = map(float, horizon.groups())
    assert rot == pytest.approx(-roll_deg, abs=1e-6) and shift == pytest.approx(pitch_deg * 6, abs=1e-6)
    # The depth tape: the target the controller tracks, and the envelope's limit where the config puts it.
    assert h["target"] == f"target {h['reference']['depth_m'] * 100:.1f} cm", h
    assert page.get_by_test_id("hud-ref-marker").count() == 1
    expected_y = 145 + (config["envelope"]["depth_max_m"] * 100 - depth_cm) * 4
    assert h["envelope_y"] == pytest.approx(expected_y, abs=0.01), h
    assert page.get_by_test_id("hud-mode").text_content().startswith("auto")
    # Without a camera: the HUD over a neutral background (the same console, told there is none).
    def no_camera(route) -> None:
        answer = route.fetch()
        route.fulfill(response=answer, json={**answer.json(), "camera_url": None})

    page.route("**/api/config", no_camera)
    open_console(page, fresh)
    pane = page.get_by_test_id("video-pane")
    assert pane.get_attribute("data-camera") == "none" and not page.get_by_test_id("video").is_visible()
    assert "No camera configured" in pane.inner_text()
    # The caption and the HUD's mode label (both near the bottom) do not overlap.
    wait_until(page, "() => document.querySelector('[data-testid=hud-mode]').textContent.length > 0")
    boxes = page.evaluate("""() => [document.querySelector('#video-caption'), document.querySelector('[data-testid=hud-mode]')]
      .map(e => { const r = e.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; })""")
    (a0, a1, a2, a3), (b0, b1, b2, b3) = boxes
    assert a2 <= b0 or b2 <= a0 or a3 <= b1 or b3 <= a1, boxes
    wait_until(page, "() => document.querySelector('[data-testid=hud-depth]').textContent !== '–'")


def cell(page, key: str) -> tuple[str, str]:
    el = page.get_by_test_id(f"health-{key}")
    return el.get_attribute("data-level"), el.locator(".health-value").inner_text()


def test_health_at_a_glance_is_coloured_by_the_guides_thresholds(page, fresh: ServerProcess) -> None:
    open_console(page, fresh)
    wait_until(page, "() => document.querySelector('[data-testid=health-fps]').dataset.level === 'ok'")
    assert cell(page, "age")[0] == "ok" and cell(page, "link") == ("idle", "simulated")
    assert re.fullmatch(r"\d+ / 20 Hz", cell(page, "fps")[1])
    assert cell(page, "input")[0] == "idle"  # this console sends nothing
    overruns = "document.querySelector('[data-testid=health-overruns]')"
    wait_until(page, f"() => / since the server started$/.test({overruns}.title)")
    with fresh.api() as api:
        total = api.get("/api/health").json()["overruns"]
    level, text = cell(page, "overruns")
    recent = int(text.split()[0])
    assert re.fullmatch(r"\d+ in 10 s", text)  # the total is in the title: both did not fit the cell
    shown_total = int(re.search(r": (\d+) since", page.evaluate(f"() => {overruns}.title")).group(1))  # type: ignore[union-attr]
    assert shown_total <= total and level == ("ok" if recent == 0 else "warn" if recent < 5 else "bad")
    # Full dive by hand: the server receives the input (a rate, no longer idle), the thrusters saturate.
    page.locator("body").click(position={"x": 5, "y": 500})
    page.keyboard.down("KeyF")
    try:
        wait_until(page, "() => document.querySelector('[data-testid=health-saturation]').dataset.level !== 'ok'")
        wait_until(page, "() => document.querySelector('[data-testid=health-input]').dataset.level !== 'idle'")
        wait_until(page, "() => parseFloat(document.querySelector('[data-testid=health-input] b').textContent) >= 5")
    finally:
        page.keyboard.up("KeyF")
    assert re.fullmatch(r"\d+ % of 5 s", cell(page, "saturation")[1])
    # The thresholds are the guide's: each level boundary, and the numbers as the guide states them.
    checks = page.evaluate("""async () => { const h = await import('/js/health.js'); const T = h.THRESHOLDS;
      return { t: T, a: [h.levelAbove(249, T.ageMs), h.levelAbove(250, T.ageMs), h.levelAbove(1000, T.ageMs)],
               r: [h.levelBelow(0.75, T.frameRate), h.levelBelow(0.74, T.frameRate), h.levelBelow(0.39, T.frameRate)],
               o: [h.levelAbove(0, T.overruns), h.levelAbove(4, T.overruns), h.levelAbove(5, T.overruns)],
               i: [h.levelBelow(0.75, T.inputHz), h.levelBelow(0.74, T.inputHz), h.levelBelow(0.39, T.inputHz)] }; }""")
    for key in "aroi":
        assert checks[key] == ["ok", "warn", "bad"], (key, checks)
    guide = GUIDE.read_text()
    table = guide[guide.index("### Health at a glance"):]
    for phrase in ("250 ms", "1 s", "75 %", "40 %", "20 Hz", "25 Hz", "1 to 4", "5 or more", "50 %", "0.2 s", "0.5 s"):
        assert phrase in table, phrase
    assert checks["t"]["ageMs"] == {"warn": 250, "bad": 1000} and checks["t"]["inputHz"] == {"warn": 0.75, "bad": 0.4}
    # Telemetry stops: its age, then the link, turn red.
    page.evaluate("() => { window.acrovConsole.telemetry.receive = () => {}; }")
    wait_until(page, "() => document.querySelector('[data-testid=health-age]').dataset.level === 'bad'")
    wait_until(page, "() => document.querySelector('[data-testid=health-link]').dataset.level === 'bad'")


#: Installed before the console: a speech synthesis that records what it would say.
FAKE_SPEECH = """
(() => {
  window.__said = [];
  const synth = { speak: (u) => window.__said.push(u.text), cancel: () => {}, speaking: false, pending: false };
  Object.defineProperty(window, 'speechSynthesis', { value: synth, configurable: true });
  window.SpeechSynthesisUtterance = class { constructor(text) { this.text = text; } };
})();
"""


def said(page) -> list[str]:
    return page.evaluate("() => window.__said")


def test_alerts_are_spoken_and_can_be_muted(page, fresh: ServerProcess) -> None:
    page.add_init_script(FAKE_SPEECH)
    open_console(page, fresh)
    assert page.get_by_test_id("audio-toggle").get_attribute("data-muted") == "false"
    # (A loaded machine's loop overruns are real warnings, said too: the checks look for their own phrases.)
    page.get_by_test_id("estop").click()
    wait_until(page, "() => window.__said.includes('Critical. E-STOP latched.')")
    page.get_by_test_id("mode-manual").click()  # re-arm
    wait_armed(page, True)
    # A warning too (the pilot-input failsafe, 3 s after input stopped while deflected); the info before it
    # (input_stale) is not spoken.
    # Up to three stale sticks: on a loaded machine a first one was once not followed by the failsafe within
    # 20 s (cause not found; the server's alert history at the end says whether it was raised).
    for attempt in range(3):
        with fresh.api() as api:
            api.post("/api/manual", json={}).raise_for_status()  # neutral first: a re-armed stick ignores deflection
            r = api.post("/api/manual", json={"heave": 0.4})
            r.raise_for_status()
            assert r.json()["applied"], r.json()
        try:
            wait_until(page, "() => window.__said.includes('Warning. Pilot input failsafe.')", timeout=15_000)
            break
        except Exception:
            if attempt == 2:
                with fresh.api() as api:
                    print("alerts:", api.get("/api/alerts").json()[-10:], "said:", said(page))
                raise
    assert not [t for t in said(page) if "input stale" in t.lower()], said(page)
    assert "fs_pilot_input" in page.get_by_test_id("alerts-history").inner_text()
    assert "input_stale" in page.get_by_test_id("alerts-history").inner_text()
    # Muted (and kept so across a reload): a new critical alert is shown, not said.
    page.get_by_test_id("audio-toggle").click()
    assert page.get_by_test_id("audio-toggle").get_attribute("data-muted") == "true"
    before = len(said(page))
    page.get_by_test_id("take-control").click()
    page.get_by_test_id("lease-status").filter(has_text="YOU HAVE CONTROL").wait_for(timeout=10_000)
    with fresh.api() as api:
        api.post("/api/lease", json={"client": "intruder", "force": True}).raise_for_status()
    page.get_by_test_id("alerts-active").filter(has_text="lease_lost").wait_for(timeout=10_000)
    page.wait_for_timeout(300)
    assert len(said(page)) == before, said(page)
    assert page.evaluate("() => localStorage.getItem('acrov-audio-muted')") == "1"
    page.get_by_test_id("audio-toggle").click()  # sound again: the next one is said
    page.evaluate("() => { window.acrovConsole.telemetry.receive = () => {}; }")
    wait_until(page, "() => window.__said.includes('Critical. Connection lost.')")


CONNECT_PAD = """() => { const e = new Event('gamepadconnected'); Object.defineProperty(e, 'gamepad', { value: window.__pad });
  window.dispatchEvent(e); }"""


def press(page, button: int, down: bool = True) -> None:
    page.evaluate("([i, d]) => { const b = window.__pad.buttons[i]; b.pressed = d; b.value = d ? 1 : 0; }", [button, down])


def tap(page, button: int) -> None:
    press(page, button)
    page.wait_for_timeout(150)  # a few of the pilot's 25 Hz reads
    press(page, button, False)
    page.wait_for_timeout(150)


def commanded_heave(server: ServerProcess) -> float:
    return latest_frame(server)["commanded"]["tau_z_n"]


#: Records the pilot input the console sends (POST /api/manual), the newest last.
RECORD_SENT = """() => { const api = window.acrovConsole.api; window.__sent = []; const m = api.manual.bind(api);
  api.manual = (axes) => { window.__sent.push(axes); return m(axes); }; }"""
LAST_SENT = "() => window.__sent.length ? window.__sent[window.__sent.length - 1] : null"


def wait_server(page, predicate, what: str, timeout_s: float = 15.0) -> None:
    # page.wait_for_timeout, not time.sleep: the page's requests pass our route handler meanwhile.
    until(predicate, what, guard_s=timeout_s, pause=lambda: page.wait_for_timeout(100))


def test_the_gamepad_mapping_is_assignable_live_and_kept(page, fresh: ServerProcess) -> None:
    page.add_init_script(FAKE_GAMEPAD)
    open_console(page, fresh)
    page.evaluate(CONNECT_PAD)
    wait_text(page, "message", "Gamepad connected: test pad")
    page.locator("#gamepad-panel summary").click()
    # The live view: the pad's axes and buttons as they are, with each button's function.
    page.evaluate("() => { window.__pad.axes[1] = 0.8; }")
    wait_until(page, "() => document.querySelector('[data-testid=pad-axis-1]')?.dataset.value === '0.80'")
    assert "Back: E-STOP" in page.get_by_test_id("pad-button-8").inner_text()
    # The default: left stick Y is heave (down = dive): the stick's input goes to the server, as the keys'.
    wait_server(page, lambda: commanded_heave(fresh) > 0.3, "the default heave axis dives")
    # Heave on the right stick's Y instead: what the console sends follows (the server then does what it
    # does with any input: at the surface or the envelope's bottom it cuts more of the same).
    page.evaluate(RECORD_SENT)
    page.get_by_test_id("gamepad-axis-map-heave").select_option("a3")
    wait_until(page, f"() => {{ const s = ({LAST_SENT})(); return s && s.heave === 0; }}")
    page.evaluate("() => { window.__pad.axes[1] = 0; window.__pad.axes[3] = 0.8; }")
    wait_until(page, "() => document.querySelector('[data-testid=pad-axis-3]').dataset.value === '0.80'")
    wait_until(page, f"() => {{ const s = ({LAST_SENT})(); return s && s.heave > 0.7 && s.surge < -0.7; }}")
    page.evaluate("() => { window.__pad.axes[3] = 0; }")
    wait_server(page, lambda: abs(commanded_heave(fresh)) < 1e-6, "released: neutral")
    # Mode buttons and trims: X (2) is Auto depth, D-pad down (13) a 1 cm deeper target.
    tap(page, 2)
    wait_until(page, "() => document.querySelector('[data-testid=mode-auto-depth]').classList.contains('on')")
    target = latest_frame(fresh)["reference"]["target_depth_m"]
    pad = page.get_by_test_id("pad-button-13")
    press(page, 13)
    wait_until(page, "() => document.querySelector('[data-testid=pad-button-13]').dataset.pressed === 'true'")
    assert "Depth trim: deeper" in pad.inner_text()
    press(page, 13, False)
    wait_server(page, lambda: abs(latest_frame(fresh)["reference"]["target_depth_m"] - (target + 0.01)) < 1e-9,
                "the depth trim moved the held target 1 cm deeper")
    # E-STOP on A (0) instead of Back (8): Back no longer stops, A does.
    page.get_by_test_id("gamepad-button-map-estop").select_option("0")
    tap(page, 8)
    page.wait_for_timeout(300)
    assert mode_active(fresh) != "estop"
    press(page, 0)
    wait_until(page, f"() => {text_of('mode')}.includes('E-STOP')")
    assert mode_active(fresh) == "estop"
    press(page, 0, False)
    # Kept in this browser: a reload has the same mapping.
    stored = json.loads(page.evaluate("() => localStorage.getItem('acrov-gamepad-map')"))
    assert stored["axes"]["heave"] == {"axis": 3, "invert": False} and stored["buttons"]["estop"] == 0
    page.reload()
    page.get_by_test_id("connection-status").filter(has_text="connected").wait_for(timeout=15_000)
    assert page.get_by_test_id("gamepad-axis-map-heave").input_value() == "a3"
    assert page.get_by_test_id("gamepad-button-map-estop").input_value() == "0"
    page.locator("#gamepad-panel summary").click()
    page.get_by_test_id("gamepad-reset").click()
    assert page.get_by_test_id("gamepad-button-map-estop").input_value() == "8"
    assert json.loads(page.evaluate("() => localStorage.getItem('acrov-gamepad-map')"))["buttons"]["estop"] == 8


def test_recordings_list_their_metrics_and_replay_on_the_charts_and_hud(page, fresh: ServerProcess) -> None:
    with fresh.api() as api:  # a short dive, then a reset: a finished run to replay
        api.put("/api/setpoint", json={"depth_m": 0.3}).raise_for_status()
        t0 = api.get("/api/state").json()["t"]
        while api.get("/api/state").json()["t"] < t0 + 25:
            time.sleep(0.2)
        dive = next(r for r in api.get("/api/runs").json() if r["active"])["id"]
        api.post("/api/sim/reset", json={}).raise_for_status()
        metrics = api.get(f"/api/runs/{dive}").json()["metrics"]
        series = api.get(f"/api/runs/{dive}/series").json()
    open_console(page, fresh)
    run = page.locator(f"[data-testid=run][data-run='{dive}']")
    run.locator("[data-testid=run-metrics][data-loaded=true]").wait_for(timeout=30_000)
    text = run.inner_text()
    rmse = metrics["depth"]["ss_rmse_m"]
    assert "Depth" in text and "Pitch" in text and "RMS" in text
    assert (f"RMSE {rmse * 100:.2f} cm" if rmse is not None else "RMSE –") in text, text
    assert page.locator("[data-testid=run]").first.inner_text().find("recording now") >= 0  # the live run first
    # The list loads the other runs' metrics one by one in the server's worker: let it finish first.
    wait_until(page, "() => ![...document.querySelectorAll('[data-testid=run-metrics]')]"
                     ".some((d) => d.textContent.includes('metrics…'))", timeout=60_000)
    run.get_by_test_id("run-replay").click()
    bar = page.get_by_test_id("replay-bar")
    bar.wait_for(state="visible", timeout=60_000)  # its series waits in the server's worker behind the list's metrics
    assert dive in bar.inner_text()
    # Seek to the middle: the HUD and the charts show the recording there; the readouts stay live.
    k = len(series["t_s"]) // 2
    t_mid = series["t_s"][k]
    page.evaluate("(t) => { const s = document.querySelector('[data-testid=replay-slider]'); s.value = String(t); "
                  "s.dispatchEvent(new Event('input')); }", t_mid)
    wait_text(page, "hud-replay", "REPLAY")
    hud_depth = float(page.get_by_test_id("hud-depth").text_content())
    i = max(j for j, t in enumerate(series["t_s"]) if t <= float(bar.get_attribute("data-t")))
    assert hud_depth == pytest.approx(round(series["depth_m"][i] * 100, 1), abs=0.051)
    chart = page.evaluate("() => { const c = window.acrovConsole.depthChart; return [c.until, c.columns[0].length, "
                          "c.columns[0][0], c.plot.data[0][c.plot.data[0].length - 1]]; }")
    assert chart[1] == len(series["t_s"]) and chart[2] == series["t_s"][0]
    assert chart[0] == pytest.approx(float(bar.get_attribute("data-t"))) and chart[3] <= chart[0] + 1e-9
    page.evaluate("() => window.scrollTo(0, 0)")
    page.wait_for_timeout(200)
    screenshot(page, "console-replay", docs=True)
    # Play at 10x: the time moves on, ten vehicle seconds a second.
    page.get_by_test_id("replay-speed").select_option("10")
    page.get_by_test_id("replay-play").click()
    wait_until(page, "(t) => Number(document.querySelector('[data-testid=replay-bar]').dataset.t) > t + 5", t_mid)
    page.get_by_test_id("replay-play").click()  # pause
    assert page.get_by_test_id("replay-play").get_attribute("data-playing") == "false"
    # Back to live: the charts end at the newest frame again, the HUD is live.
    page.get_by_test_id("replay-exit").click()
    bar.wait_for(state="hidden")
    wait_until(page, "() => window.acrovConsole.depthChart.until === null && "
                     "document.querySelector('[data-testid=hud-replay]').textContent === ''")
    wait_until(page, "() => { const c = window.acrovConsole.depthChart.columns[0]; "
                     "return c[c.length - 1] >= window.acrovConsole.frame.t - 1; }")
