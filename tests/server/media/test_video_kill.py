"""A recorder killed outright (SIGKILL) leaves a video that plays up to within 2 s of the kill.

The recorder runs in a child process of its own (the server's camera recorder, fed by a test
camera and a 100 Hz clock as the loop would feed it); the file is read back with PyAV after the
kill, every packet decoded, and the last frame's own capture time (drawn in it) compared with
the moment of the kill.
"""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from PIL import Image

from acrov_server.media.frame_stamp import read_stamp

ROOT = Path(__file__).resolve().parents[3]

CHILD = r"""
import sys, time, threading
from pathlib import Path
from acrov_server.media.camera_recorder import CameraRecorder
from acrov_server.media.test_camera import TestCamera

folder = Path(sys.argv[1])
camera = TestCamera(width=320, height=240, fps=15)
recorder = CameraRecorder(camera.url, time_scale=1.0, period_wall_s=0.01)
start = time.monotonic()

def clock():
    while True:
        now = time.monotonic()
        recorder.note(now - start, now, folder, None)
        time.sleep(0.01)

threading.Thread(target=clock, daemon=True).start()
recorder.start()
while True:
    status = recorder.status()
    print(status["recorded_frames"], flush=True)
    time.sleep(0.2)
"""


@pytest.mark.e2e
def test_a_killed_recorder_leaves_a_video_playable_to_within_2_s_of_the_kill(tmp_path: Path) -> None:
    import av

    child = subprocess.Popen([sys.executable, "-c", CHILD, str(tmp_path)], stdout=subprocess.PIPE, text=True,
                             env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert child.stdout is not None
        deadline = time.monotonic() + 60
        while True:  # 4 s of video (60 frames) recorded
            line = child.stdout.readline()
            assert line and time.monotonic() < deadline, "the recorder never recorded"
            if line.strip().isdigit() and int(line) >= 60:
                break
        killed_at = time.time()
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    decoded = []
    with av.open(str(tmp_path / "video.mkv")) as container:
        try:
            for frame in container.decode(video=0):
                decoded.append(frame.to_image())
        except av.error.FFmpegError:  # the cut tail: what a player stops at
            pass
    assert len(decoded) >= 30
    buf = io.BytesIO()
    decoded[-1].save(buf, format="PNG")
    last = read_stamp(Image.open(buf))
    assert last is not None
    assert killed_at - last.capture_unix_s < 2.0, f"the video stops {killed_at - last.capture_unix_s:.2f} s before the kill"
    # The index has the same frames but for at most its last second (flushed every second of wall clock).
    from acrov_server.media.video_read import read_index

    index = read_index(tmp_path)
    assert len(decoded) - 16 <= len(index) <= len(decoded)
    print(f"killed: {len(decoded)} frames decodable, the last captured {killed_at - last.capture_unix_s:.2f} s "
          f"before the kill; {len(index)} in the index")
