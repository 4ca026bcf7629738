"""Issue 32's end-to-end check: 60 s of flight recorded with the test camera, marks by REST and MAVLink.

The server runs time 6x faster than the wall clock; the test camera cannot (it makes 15 frames a
wall second), so the video has 15 / 6 = 2.5 frames per vehicle second: one frame period is 0.4 s of
vehicle time, the bound of every check below. Which frame a file, an index row or a snapshot holds
is read from the bar code drawn in its pixels (acrov_server.media.frame_stamp), and its capture time
(the camera's wall clock) is put on the telemetry clock by a fit of the frames' (wall, t) pairs that
this test reads itself from GET /api/state: nothing here trusts the recorder's own stamps.
"""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest
from PIL import Image

from acrov_client import AcrovClient
from acrov_server.media.frame_stamp import read_stamp
from acrov_server.media.video_read import frame_jpeg, read_index
from acrov_server.testing import LiveServer

from ...waiting import until
from ..conftest import TOKEN, settings_for
from ..mavlink_gcs import Gcs, mavlink2

pytestmark = pytest.mark.e2e

SCALE = 6.0
FPS = 15.0
PERIOD_S = SCALE / FPS  # one frame period in vehicle time [s], when the loop keeps up with 6x
FLIGHT_S = 60.0
ROOT = Path(__file__).resolve().parents[3]


def camera_process(*, width: int, height: int, fps: float) -> subprocess.Popen[str]:
    """``acrov camera-test`` in a process of its own, as a real camera is (not sharing this one's interpreter)."""
    return subprocess.Popen([sys.executable, "-m", "acrov_server.cli", "camera-test", "--port", "0",
                             "--size", f"{width}x{height}", "--fps", str(fps), "--seconds", "120"],
                            stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})


def camera_url(process: subprocess.Popen[str]) -> str:
    assert process.stdout is not None
    line = process.stdout.readline()
    match = re.search(r"MJPEG (http://\S+/stream)", line)
    assert match, f"acrov camera-test said {line!r}"
    return match.group(1)


def _stop(server: LiveServer) -> None:
    """Stop the server once its worker processes have started (under a heavy load their start takes longer
    than LiveServer.stop waits, and the stop waits for it)."""
    warm_up = server.runtime._warm_up
    deadline = time.monotonic() + 60
    while warm_up is not None and not warm_up.done() and time.monotonic() < deadline:
        time.sleep(0.1)
    server.stop()


def _stamp(jpeg: bytes) -> Any:
    stamp = read_stamp(Image.open(io.BytesIO(jpeg)))
    assert stamp is not None, "a frame without a readable stamp"
    return stamp


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    root = tmp_path_factory.mktemp("media")
    camera = camera_process(width=320, height=240, fps=FPS)
    server = LiveServer(settings_for(root, camera_url=camera_url(camera), time_scale=SCALE,
                                     mavlink=("udpin:127.0.0.1:0",))).start()
    pairs: list[tuple[float, float]] = []
    marks: dict[str, Any] = {}
    try:
        with AcrovClient(server.url, token=TOKEN) as client:
            until(lambda: (client.health().camera or {}).get("state") == "streaming", "the camera never streamed",
                  pause=lambda: time.sleep(0.1))
            client.reset_sim(seed=1)  # a new recording from t = 0, the camera already streaming
            client.start_trajectory("scenario")
            endpoint = next(e for e in server.runtime.mavlink.endpoints if e.url.kind == "udpin")  # type: ignore[union-attr]
            gcs = Gcs(f"udpout:127.0.0.1:{endpoint.local_address[1]}")
            gcs.heartbeat()
            assert gcs.recv("HEARTBEAT") is not None
            gcs.sign(TOKEN)  # after the vehicle's heartbeat: pymavlink then knows it speaks MAVLink 2
            while True:
                frame = client.state()
                pairs.append((frame["wall"], frame["t"]))
                t = frame["t"]
                if "rest" not in marks and t >= 20:
                    r = client.request("POST", "/api/marks", json={"note": "crack at the joint", "severity": "major"})
                    assert r.status_code == 201, r.text
                    marks["rest"] = r.json()
                if "mavlink" not in marks and t >= 40:
                    gcs.heartbeat()  # still here (the endpoint forgets a silent peer)
                    gcs.mav.command_long_send(1, 1, mavlink2.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 0, 1, 0, 0, 0, 0)
                    ack = gcs.recv("COMMAND_ACK", lambda m: m.command == mavlink2.MAV_CMD_IMAGE_START_CAPTURE)
                    assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
                    marks["mavlink"] = next(m for m in client.request("GET", "/api/marks").json()
                                            if m["source"] == "mavlink")
                if t >= FLIGHT_S:
                    break
                time.sleep(0.05)
            edited = client.request("PATCH", f"/api/marks/{marks['rest']['id']}", json={"note": "crack, 2 cm wide"})
            assert edited.status_code == 200 and edited.json()["note"] == "crack, 2 cm wide"
            missing = client.http.patch("/api/marks/m9999", json={"note": "x"})
            assert missing.status_code == 404 and "m9999" in missing.json()["detail"]
            empty = client.http.patch(f"/api/marks/{marks['rest']['id']}", json={})
            assert empty.status_code == 422 and "note or severity" in empty.text
            null = client.http.patch(f"/api/marks/{marks['rest']['id']}", json={"note": None})
            assert null.status_code == 422 and "note may not be null" in null.text
            health = client.health()
            run_id, camera_status = health.run_id, health.camera or {}
            gcs.close()
    finally:
        _stop(server)
        camera.kill()
        camera.wait()
    # The vehicle clock at a wall time, read off the frames polled every 50 ms (it is not quite
    # linear: the loop runs late now and then at 6x on two shared cores).
    wall, t = np.array(pairs).T
    yield {"folder": root / "recordings" / str(run_id), "marks": marks, "camera": camera_status,
           "clock": lambda w: float(np.interp(w, wall, t)), "t_range": (float(t[0]), float(t[-1]))}


def test_the_video_holds_every_frame_over_the_recordings_span(flight: dict[str, Any]) -> None:
    import av

    folder: Path = flight["folder"]
    index = read_index(folder)
    rows_t = np.loadtxt(folder / "telemetry.csv", delimiter=",", skiprows=1, usecols=0)
    assert rows_t[-1] >= FLIGHT_S
    with av.open(str(folder / "video.mkv")) as container:
        stream = container.streams.video[0]
        packets = [p for p in container.demux(stream) if p.size]
        t0 = float(container.metadata["ACROV_T0_S"])
    assert index.files == ["video.mkv"]
    assert len(packets) == len(index)
    # Every frame the camera made over the span is in it: its own numbers, drawn in the first and last.
    first, last = _stamp(bytes(packets[0])).frame, _stamp(bytes(packets[-1])).frame
    assert abs((last - first + 1) - len(packets)) <= 1
    # The file's own times (T0 + PTS) are the index's, and cover the recording within one frame period.
    assert packets[-1].pts is not None
    assert abs(t0 + packets[-1].pts / 1000 - index.t_s[-1]) < 1e-3
    period_s = max(float(np.median(np.diff(index.t_s))), 0.1)
    # The end within one frame period; the start within two: a frame that arrives while the loop switches
    # to the new run (POST /api/sim/reset) still goes to the old one.
    assert abs(index.t_s[-1] - rows_t[-1]) <= period_s and abs(index.t_s[0] - rows_t[0]) <= 2 * period_s
    assert abs((index.t_s[-1] - index.t_s[0]) - (rows_t[-1] - rows_t[0])) <= 2 * period_s


def test_the_frame_index_maps_telemetry_times_to_the_frame_shown_then(flight: dict[str, Any]) -> None:
    folder: Path = flight["folder"]
    index = read_index(folder)
    clock = flight["clock"]
    errors, stamp_errors = [], []
    lo, hi = flight["t_range"]  # where this test measured the vehicle clock itself
    for t in np.linspace(max(index.t_s[0], lo) + 1, min(index.t_s[-1], hi) - 1, 15):
        frame = index.at(float(t))
        assert frame is not None and frame.t_s <= t
        jpeg = frame_jpeg(folder, frame)
        assert jpeg is not None
        stamp = _stamp(jpeg)
        assert stamp.frame == frame.source_frame  # the index's metadata names the frame the file holds
        errors.append(float(t) - clock(stamp.capture_unix_s))
        stamp_errors.append(frame.t_s - clock(stamp.capture_unix_s))
    # The loop may not keep up with 6x on a loaded machine: the frame period is then what the index says.
    period_s = float(np.median(np.diff(index.t_s)))
    # The test camera stamps its frames (X-Capture-Time): the index puts each at its capture time, so the
    # camera-to-server hop (50-150 ms of wall clock here, 0.3-0.9 s at 6x) is no error of the mapping.
    # (A frame more than 1 s on the way is stamped at its arrival: a few at the connection under a load of 8.)
    clocked = flight["camera"]["frames"] - flight["camera"]["unclocked"]
    assert clocked * 0.9 <= flight["camera"]["capture_stamped"] <= clocked, flight["camera"]
    print(f"index error at 15 times [s of vehicle time]: {np.round(errors, 3).tolist()}; its frames' stamps "
          f"against their capture: {np.round(stamp_errors, 3).tolist()}; frame period {period_s:.3f} s")
    # Every sample: the frame shown at t was captured before t (less a tenth of a period: this test's own clock
    # is interpolated between polls 50 ms apart), and the index stamps it at its capture within one frame
    # period (so the frame shown at t is the one captured last before t, give or take that stamp error).
    assert all(e > -0.1 * period_s for e in errors), errors
    assert all(abs(e) < period_s for e in stamp_errors), stamp_errors


def test_marks_have_the_frame_of_their_instant_in_the_folder_the_mcap_and_the_report(flight: dict[str, Any]) -> None:
    from mcap.reader import make_reader

    from acrov_core.reporting.dive_report import write_report

    folder: Path = flight["folder"]
    clock = flight["clock"]
    marks = flight["marks"]
    for source in ("rest", "mavlink"):
        mark = marks[source]
        assert mark["snapshot"] == f"marks/{mark['id']}.jpg" and mark["without_camera"] is None
        stamp = _stamp((folder / mark["snapshot"]).read_bytes())
        assert -0.5 < mark["t_s"] - clock(stamp.capture_unix_s) < PERIOD_S + 0.5  # a frame of that instant
        assert abs(mark["telemetry"]["t_s"] - mark["t_s"]) < 1e-9 and "depth_m" in mark["telemetry"]
        assert mark["plan"]["id"] == "scenario" and mark["plan"]["row"] >= 0
    with (folder / "run.mcap").open("rb") as fh:
        reader = make_reader(fh)
        got: dict[str, list[Any]] = {"/marks": [], "/camera": []}
        for _, channel, message in reader.iter_messages(topics=list(got)):
            got[channel.topic].append((message.log_time, json.loads(message.data)))
    assert [m["id"] for _, m in got["/marks"] if m["event"] == "mark"] == [marks["rest"]["id"], marks["mavlink"]["id"]]
    assert any(m["event"] == "mark_edit" and m["note"] == "crack, 2 cm wide" for _, m in got["/marks"])
    # /camera at 1 Hz of vehicle time, each a JPEG of the frame of its time.
    import base64

    rows_t = np.loadtxt(folder / "telemetry.csv", delimiter=",", skiprows=1, usecols=0)
    assert abs(len(got["/camera"]) - (rows_t[-1] - rows_t[0])) <= 3
    _, image = got["/camera"][10]
    assert image["format"] == "jpeg" and _stamp(base64.b64decode(image["data"])) is not None

    out = write_report(folder, pdf=True)
    text = (folder / out["html"]).read_text()
    assert out["marks"] == 2 and text.count("data:image/jpeg;base64,") == 2 and "crack, 2 cm wide" in text
    assert out["images"] == 2 + text.count("data:image/png;base64,") and out["pdf_images"] == 2
    pdf = (folder / str(out["pdf"])).read_bytes()
    assert len(re.findall(rb"/Subtype\s*/Image", pdf)) >= 2
    for needle in ("Held segments", "Time per depth band", "Modes", "Alerts, failsafes and e-stops", "pid"):
        assert needle in text


def test_the_subtitles_say_the_telemetry_once_a_second(flight: dict[str, Any]) -> None:
    folder: Path = flight["folder"]
    vtt = (folder / "video.vtt").read_text()
    srt = (folder / "video.srt").read_text()
    assert vtt.startswith("WEBVTT")
    cues = re.findall(r"(\d\d:\d\d:\d\d\.\d{3}) --> (\d\d:\d\d:\d\d\.\d{3})\nDepth: ", vtt)
    rows_t = np.loadtxt(folder / "telemetry.csv", delimiter=",", skiprows=1, usecols=0)
    assert abs(len(cues) - (rows_t[-1] - rows_t[0])) <= 2 and srt.count(" --> ") == len(cues)
    assert "Mode: trajectory" in vtt and "Heading:" in vtt and "Alert:" in vtt
