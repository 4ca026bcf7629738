"""Issue 32 in the console: the Mark button (with the camera's frame), the marks list and its jump into the
replay, the replay's recorded video in step with the slider, and the dive report opening in Chromium with
every image. Its own ``acrov serve`` (time x5) with ``acrov camera-test`` (stamped frames) as its camera."""

from __future__ import annotations

import base64
import csv
import io
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterator

import pytest
from PIL import Image

from acrov_server.media.frame_stamp import Stamp, read_stamp

from .conftest import ServerProcess, start_server
from .test_console import wait_until

pytestmark = pytest.mark.browser
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def media_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ServerProcess, Path]]:
    tmp = tmp_path_factory.mktemp("media-console")
    camera = subprocess.Popen([sys.executable, "-m", "acrov_server.cli", "camera-test", "--port", "0", "--size",
                               "320x240", "--fps", "15", "--seconds", "300"], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert camera.stdout is not None
    url = re.search(r"MJPEG (http://\S+/stream)", camera.stdout.readline())
    assert url, "acrov camera-test did not start"
    server = start_server(tmp, "--camera-url", url.group(1), startup_s=240)
    try:
        yield server, tmp / "runs" / "recordings"
    finally:
        server.stop()
        camera.kill()
        camera.wait()


@pytest.fixture
def media_page(browser: object) -> Iterator[object]:
    """A console page of its own (the shared server's fixtures are not needed here)."""
    context = browser.new_context(viewport={"width": 1600, "height": 1000})  # type: ignore[attr-defined]
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    yield page
    context.close()
    assert not errors, errors


def _png_stamp(data_url: str) -> Stamp | None:
    return read_stamp(Image.open(io.BytesIO(base64.b64decode(data_url.split(",", 1)[1]))))


_PIXELS = """(sel) => { const img = document.querySelector(sel); const c = document.createElement('canvas');
  c.width = img.naturalWidth; c.height = img.naturalHeight; c.getContext('2d').drawImage(img, 0, 0);
  return c.toDataURL('image/png'); }"""


def test_mark_replay_with_video_and_the_report(media_page, media_server: tuple[ServerProcess, Path]) -> None:
    page = media_page
    server, recordings = media_server
    page.goto(server.console_url, timeout=120_000)  # as open_console, with room for a loaded machine (25 s seen at load 30)
    page.get_by_test_id("connection-status").filter(has_text="connected").wait_for(timeout=90_000)
    wait_until(page, "() => document.querySelector('[data-testid=health-camera] .health-value').textContent.startsWith('ok')",
               timeout=30_000)
    # The Mark button: a mark with the camera's frame, listed with its snapshot.
    page.get_by_test_id("mark-note").fill("spalling near the gate")
    page.get_by_test_id("mark-btn").click()
    wait_until(page, "() => { const i = document.querySelector('[data-testid=mark] img'); return i && i.naturalWidth > 0; }")
    with server.api() as api:
        marks = api.get("/api/marks").json()
    assert [(m["source"], m["note"]) for m in marks] == [("console", "spalling near the gate")]
    mark = marks[0]
    snapshot = _png_stamp(page.evaluate(_PIXELS, "[data-testid=mark] img"))
    assert snapshot is not None  # the console shows the frame the server saved (its bar code reads)
    time.sleep(3)  # a few more seconds of video after the mark
    # The mark's jump: the replay of its recording at its time, the recorded frame of that time shown.
    page.get_by_test_id("mark-jump").click()
    wait_until(page, "(t) => Math.abs(Number(document.querySelector('[data-testid=replay-bar]').dataset.t) - t) < 0.11",
               mark["t_s"])
    folder = recordings / mark["run_id"]
    for t in (mark["t_s"], mark["t_s"] + 4.0, mark["t_s"] - 2.0):
        page.evaluate("(t) => window.acrovConsole.replay.seek(t)", t)
        wait_until(page, "(t) => { const i = document.querySelector('[data-testid=replay-video]');"
                         " return !i.hidden && Number(i.dataset.t) === t && i.naturalWidth > 0; }", t)
        shown_t = float(page.get_by_test_id("replay-video").get_attribute("data-frame-t"))
        stamp = _png_stamp(page.evaluate(_PIXELS, "[data-testid=replay-video]"))
        assert stamp is not None
        with (folder / "video_index.csv").open() as fh:
            rows = [r for r in csv.DictReader(fh) if r["t_s"]]
        times = [float(r["t_s"]) for r in rows]
        expected = max((r for r in rows if float(r["t_s"]) <= t), key=lambda r: float(r["t_s"]), default=rows[0])
        # The frame shown is the index's frame for the slider's time: its own drawn number says so.
        assert stamp.frame == int(expected["source_frame"]) and shown_t == pytest.approx(float(expected["t_s"]))
        assert shown_t <= t or t < times[0]
    # Subtitles over the replay.
    page.get_by_test_id("replay-subs").check()
    wait_until(page, "() => /Depth: .* m/.test(document.querySelector('[data-testid=replay-subtitle]').textContent)")
    page.get_by_test_id("replay-exit").click()
    # The report: the button writes it; it opens offline in Chromium with every image loaded.
    page.get_by_test_id("runs-refresh").click()
    run = page.locator(f"[data-testid=run][data-run='{mark['run_id']}']")
    opened: list[Any] = []
    page.context.on("page", opened.append)
    run.get_by_test_id("run-report").click()
    # Written (the tab opens) or refused (the console says why): matplotlib in the worker takes minutes under load.
    selector = f"[data-testid=run][data-run='{mark['run_id']}']"
    wait_until(page, "(s) => document.querySelector(s)?.dataset.report"
                     " || /Report of/.test(document.querySelector('[data-testid=message]')?.textContent ?? '')",
               selector, timeout=300_000, explain=lambda: page.get_by_test_id("message").text_content())
    assert "Report of" not in (page.get_by_test_id("message").text_content() or "")
    for _ in range(100):
        if opened:
            break
        page.wait_for_timeout(100)
    assert opened, "the report was written but no tab opened"
    report_page = opened[0]
    report_page.wait_for_load_state("load")
    images = report_page.evaluate("() => [...document.images].map((i) => [i.complete, i.naturalWidth, i.src.slice(0, 22)])")
    assert len(images) >= 4 and all(ok and w > 0 for ok, w, _ in images), images  # 3 figures and the mark's snapshot
    assert sum(src.startswith("data:image/jpeg") for _, _, src in images) == 1
    assert "spalling near the gate" in report_page.content()
    report_page.close()
    pdf = (folder / "report" / "report.pdf").read_bytes()
    assert len(re.findall(rb"/Subtype\s*/Image", pdf)) >= 1
