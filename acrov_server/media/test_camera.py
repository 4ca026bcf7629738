"""A test camera: stamped frames served as MJPEG over HTTP and sent as MPEG-TS over UDP (``acrov camera-test``).

Every frame carries its number and capture time (Unix seconds) in its pixels
(:mod:`.frame_stamp`) and in its metadata: the MJPEG part's ``X-Frame-Number`` and
``X-Capture-Time`` headers; in MPEG-TS, the packet's PTS is the capture time since the camera
started (90 kHz), whose start is the stream's ``comment`` metadata (``start_unix_s=...``). Frames
are made on an absolute schedule (frame n at start + n / fps), so a recording's frame count and
span can be checked against it, and :attr:`TestCamera.paused` stops them (the camera "lost").

The MJPEG stream is ``GET /stream`` (``multipart/x-mixed-replace``, as mjpg-streamer and most IP
cameras send it), the latest frame ``GET /snapshot.jpg``. Loop-back only unless told otherwise.
"""

from __future__ import annotations

import collections
import io
import logging
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from .frame_stamp import Stamp, draw_stamp

__all__ = ["TestCamera", "BOUNDARY"]

log = logging.getLogger("acrov.camera")

#: The multipart boundary of the MJPEG stream.
BOUNDARY = "acrovframe"


class TestCamera:
    """Makes stamped frames at ``fps`` in a thread; serves them as MJPEG and sends them as MPEG-TS.

    Parameters
    ----------
    width, height : int
        Frame size [px].
    fps : float
        Frame rate [1/s] (wall clock).
    http_port : int or None
        MJPEG server port on ``host`` (0: any free one; None: no MJPEG).
    udp_url : str or None
        ``udp://HOST:PORT`` to send MPEG-TS to (None: none).
    quality : int
        JPEG quality (1-95).
    """

    __test__ = False  # not a pytest class

    def __init__(self, *, width: int = 640, height: int = 360, fps: float = 15.0, host: str = "127.0.0.1",
                 http_port: int | None = 0, udp_url: str | None = None, quality: int = 80) -> None:
        from PIL import Image

        if width < 64 or height < 48 or not 0 < fps <= 120:
            raise ValueError(f"test camera: {width}x{height} at {fps:g} fps is out of range "
                             "(at least 64x48, 0 < fps <= 120)")
        self.width, self.height, self.fps, self.quality = width, height, fps, quality
        self.frames = 0
        self.paused = False
        self.start_unix_s = time.time()
        self._background = Image.linear_gradient("L").resize((width, height)).convert("RGB")
        self._latest: tuple[int, float, bytes] | None = None
        # The last frames, so that a slow client still gets every one of them in order.
        self._recent: collections.deque[tuple[int, float, bytes]] = collections.deque(maxlen=64)
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._server: ThreadingHTTPServer | None = None
        self.http_port: int | None = None
        if http_port is not None:
            self._server = _server(host, http_port, self)
            self.http_port = int(self._server.server_address[1])
            threading.Thread(target=self._server.serve_forever, name="acrov-camera-http", daemon=True).start()
        self._ts: _TsSender | None = _TsSender(udp_url, self) if udp_url else None
        self._thread = threading.Thread(target=self._run, name="acrov-camera", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """The MJPEG stream's URL."""
        return f"http://127.0.0.1:{self.http_port}/stream"

    def latest(self) -> tuple[int, float, bytes] | None:
        """(frame number, capture time [Unix s], JPEG) of the last frame made."""
        return self._latest

    def wait_frame(self, after: int, timeout_s: float = 5.0) -> tuple[int, float, bytes] | None:
        """The first frame numbered above ``after`` (None on timeout or when stopped)."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not self._stop.is_set():
                latest = self._latest
                if latest is not None and latest[0] > after:
                    return latest
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(min(left, 0.5))
        return None

    def frames_after(self, after: int, timeout_s: float = 5.0) -> list[tuple[int, float, bytes]]:
        """Every frame still kept that is numbered above ``after``, oldest first (waits for one)."""
        if self.wait_frame(after, timeout_s) is None:
            return []
        with self._cond:
            return [f for f in self._recent if f[0] > after]

    def close(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
        self._thread.join(timeout=5)
        if self._ts is not None:
            self._ts.close()

    def _image(self, stamp: Stamp) -> Any:
        image = self._background.copy()
        draw_stamp(image, stamp)
        return image

    def _run(self) -> None:
        start = time.time()
        self.start_unix_s = start
        n = 0
        while not self._stop.is_set():
            due = start + n / self.fps
            wait = due - time.time()
            if wait > 0:
                self._stop.wait(wait)
                continue
            if self.paused:
                n += 1
                continue
            capture = time.time()
            image = self._image(Stamp(n, capture))
            buf = io.BytesIO()
            image.save(buf, format="JPEG", quality=self.quality)
            with self._cond:
                self._latest = (n, capture, buf.getvalue())
                self._recent.append(self._latest)
                self.frames += 1
                self._cond.notify_all()
            if self._ts is not None:
                self._ts.send(image, capture - start)
            n += 1


def _server(host: str, port: int, camera: TestCamera) -> ThreadingHTTPServer:
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base class's name
            log.debug("camera http: " + format, *args)

        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            if self.path.startswith("/snapshot.jpg"):
                latest = camera.latest()
                if latest is None:
                    self.send_error(503, "no frame yet")
                    return
                self.send_response(200)
                self._frame_headers(latest)
                self.end_headers()
                self.wfile.write(latest[2])
                return
            if not self.path.startswith("/stream"):
                self.send_error(404, "GET /stream (MJPEG) or /snapshot.jpg")
                return
            self.send_response(200)
            self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            last = -1
            try:
                while True:
                    frames = camera.frames_after(last, timeout_s=1.0)
                    if camera._stop.is_set():
                        return
                    if last < 0:
                        frames = frames[-1:]  # a new client starts at the newest frame
                    for latest in frames:
                        last = latest[0]
                        head = (f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(latest[2])}\r\n"
                                f"X-Frame-Number: {latest[0]}\r\nX-Capture-Time: {latest[1]:.6f}\r\n\r\n")
                        self.wfile.write(head.encode() + latest[2] + b"\r\n")
                        self.wfile.flush()
            except (BrokenPipeError, ConnectionResetError):
                return

        def _frame_headers(self, latest: tuple[int, float, bytes]) -> None:
            self.send_header("Content-Type", "image/jpeg")
            self.send_header("Content-Length", str(len(latest[2])))
            self.send_header("X-Frame-Number", str(latest[0]))
            self.send_header("X-Capture-Time", f"{latest[1]:.6f}")

    class Server(ThreadingHTTPServer):
        daemon_threads = True
        allow_reuse_address = True

    return Server((host, port), Handler)


class _TsSender:
    """MPEG-2 video in MPEG-TS over UDP (PyAV), no B-frames, a key frame every second; PTS = capture time."""

    def __init__(self, url: str, camera: TestCamera) -> None:
        import av

        self._av = av
        target = url if "pkt_size" in url else url + ("&" if "?" in url else "?") + "pkt_size=1316"
        self._out = av.open(target, "w", format="mpegts")
        self._out.metadata["comment"] = f"start_unix_s={camera.start_unix_s:.6f}"
        stream = self._out.add_stream("mpeg2video", rate=int(round(camera.fps)))
        stream.width, stream.height, stream.pix_fmt = camera.width, camera.height, "yuv420p"
        stream.bit_rate = 4_000_000
        stream.codec_context.gop_size = max(1, int(round(camera.fps)))
        stream.codec_context.max_b_frames = 0
        stream.codec_context.time_base = _fraction(1, 90000)
        self._stream = stream
        self._lock = threading.Lock()

    def send(self, image: Any, since_start_s: float) -> None:
        frame = self._av.VideoFrame.from_image(image)
        frame.pts = int(round(since_start_s * 90000))
        frame.time_base = _fraction(1, 90000)
        with self._lock:
            try:
                for packet in self._stream.encode(frame):
                    self._out.mux(packet)
            except Exception as exc:  # noqa: BLE001 - a send error (no listener) must not stop the camera
                log.debug("camera ts: %s", exc)

    def close(self) -> None:
        with self._lock:
            try:
                for packet in self._stream.encode(None):
                    self._out.mux(packet)
                self._out.close()
            except Exception as exc:  # noqa: BLE001
                log.debug("camera ts close: %s", exc)


def _fraction(num: int, den: int) -> Any:
    from fractions import Fraction

    return Fraction(num, den)
