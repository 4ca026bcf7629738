"""The camera, read in a thread of its own: an MJPEG stream over HTTP, or anything FFmpeg opens (PyAV).

``http://`` and ``https://`` URLs are read as MJPEG (``multipart/x-mixed-replace``: each part one
JPEG, what mjpg-streamer and most IP cameras send, today's ``--camera-url``); the parts are
parsed here rather than by FFmpeg's ``mpjpeg`` demuxer so that each JPEG comes as the bytes it
was sent (nothing decoded) with its part's headers (a test camera's ``X-Frame-Number`` and
``X-Capture-Time``). Any other URL (``rtsp://``, ``udp://`` MPEG-TS as a BlueROV2's camera
manager sends, ``srt://``, a file) is demuxed with PyAV; its packets are handed on as they are
(the recorder remuxes them), and decoded only when a JPEG of the current picture is asked for.

A source that fails or ends is opened again after ``retry_s`` until :meth:`CameraSource.close`;
each frame is handed to ``on_frame`` in this thread, with its arrival time (monotonic and wall).
"""

from __future__ import annotations

import http.client
import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable
from urllib.parse import urlsplit

__all__ = ["CapturedFrame", "CameraSource", "is_mjpeg_url"]

log = logging.getLogger("acrov.camera")


def is_mjpeg_url(url: str) -> bool:
    """Whether ``url`` is read as an MJPEG stream over HTTP (else: by FFmpeg)."""
    return urlsplit(url).scheme in ("http", "https")


@dataclass(slots=True)
class CapturedFrame:
    """One frame as it arrived.

    ``jpeg`` is set for an MJPEG source; ``packet`` (a PyAV packet) and ``stream`` (its input
    stream) for the others. ``arrival_mono`` / ``arrival_wall`` [s] when it was read; ``headers``
    the MJPEG part's headers (lower-case names).
    """

    arrival_mono: float
    arrival_wall: float
    jpeg: bytes | None = None
    packet: Any = None
    stream: Any = None
    key: bool = True
    headers: dict[str, str] = field(default_factory=dict)

    @property
    def size_bytes(self) -> int:
        return len(self.jpeg) if self.jpeg is not None else int(self.packet.size)


class CameraSource:
    """Reads ``url`` in its own thread; ``on_frame(frame)`` per frame, ``on_state(state, detail)`` on changes.

    States: ``connecting``, ``streaming`` (frames come), ``lost`` (the source failed or ended:
    retried every ``retry_s``), ``closed``.
    """

    def __init__(self, url: str, *, on_frame: Callable[[CapturedFrame], None],
                 on_state: Callable[[str, str], None] | None = None, timeout_s: float = 2.0,
                 retry_s: float = 1.0) -> None:
        self.url = url
        self.on_frame = on_frame
        self.on_state = on_state
        self.timeout_s = timeout_s
        self.retry_s = retry_s
        self.state = "connecting"
        self.frames = 0
        self.connects = 0
        self._stop = threading.Event()
        self._closer: Callable[[], None] | None = None
        self._thread = threading.Thread(target=self._run, name="acrov-camera-read", daemon=True)
        self._thread.start()

    def close(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        closer = self._closer
        if closer is not None:
            try:
                closer()
            except Exception:  # noqa: BLE001 - closing a half-open stream may fail; the thread ends either way
                pass
        self._thread.join(timeout=timeout_s)
        self._set("closed", "")

    def _set(self, state: str, detail: str) -> None:
        if state != self.state:
            self.state = state
            if self.on_state is not None:
                self.on_state(state, detail)

    @property
    def native_id(self) -> int | None:
        """The reading thread's OS id (its CPU time is in /proc/self/task/ID/stat)."""
        return self._thread.native_id

    def _run(self) -> None:
        while not self._stop.is_set():
            self._set("connecting", self.url) if self.state != "lost" else None
            try:
                self.connects += 1
                if is_mjpeg_url(self.url):
                    self._read_mjpeg()
                else:
                    self._read_ffmpeg()
                detail = "the stream ended"
            except Exception as exc:  # noqa: BLE001 - any failure of the source: say so, retry
                detail = f"{type(exc).__name__}: {exc}"
            self._closer = None
            if self._stop.is_set():
                break
            self._set("lost", detail)
            self._stop.wait(self.retry_s)

    def _deliver(self, frame: CapturedFrame) -> None:
        self.frames += 1
        self._set("streaming", "")
        self.on_frame(frame)

    # --- MJPEG over HTTP ----------------------------------------------------------------------
    def _read_mjpeg(self) -> None:
        parts = urlsplit(self.url)
        conn_class = http.client.HTTPSConnection if parts.scheme == "https" else http.client.HTTPConnection
        conn = conn_class(parts.hostname or "", parts.port, timeout=self.timeout_s)
        self._closer = conn.close
        path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
        conn.request("GET", path, headers={"Accept": "multipart/x-mixed-replace, image/jpeg"})
        response = conn.getresponse()
        if response.status != 200:
            raise ConnectionError(f"HTTP {response.status} {response.reason}")
        ctype = response.getheader("Content-Type", "")
        if "multipart" not in ctype:
            raise ConnectionError(f"not an MJPEG stream (Content-Type {ctype!r})")
        boundary = ctype.split("boundary=", 1)[1].strip().strip('"') if "boundary=" in ctype else ""
        marker = b"--" + boundary.removeprefix("--").encode() if boundary else b"--"
        try:
            while not self._stop.is_set():
                headers = _part_headers(response, marker)
                if headers is None:
                    return
                length = headers.get("content-length")
                if length is not None and length.strip().isdigit():
                    data = _read_exactly(response, int(length))
                else:
                    data = _read_until(response, marker)
                if not data.startswith(b"\xff\xd8"):
                    raise ValueError("a part that is not a JPEG")
                self._deliver(CapturedFrame(time.monotonic(), time.time(), jpeg=data, headers=headers))
        finally:
            conn.close()

    # --- anything FFmpeg opens ----------------------------------------------------------------
    def _read_ffmpeg(self) -> None:
        import av

        options = {"fflags": "nobuffer", "analyzeduration": "1000000", "probesize": "500000"}
        if self.url.startswith("rtsp"):
            options["rtsp_transport"] = "tcp"
        container = av.open(self.url, options=options, timeout=(self.timeout_s * 3, self.timeout_s))
        self._closer = container.close
        try:
            stream = container.streams.video[0]
            for packet in container.demux(stream):
                if self._stop.is_set():
                    return
                if packet.size == 0 or packet.pts is None:
                    continue
                self._deliver(CapturedFrame(time.monotonic(), time.time(), packet=packet, stream=stream,
                                            key=bool(packet.is_keyframe)))
        finally:
            container.close()


def _part_headers(response: Any, marker: bytes) -> dict[str, str] | None:
    """Skip to the next boundary and read the part's headers (None: the stream ended)."""
    while True:
        line = response.readline(4096)
        if not line:
            return None
        if line.strip().startswith(marker):
            if line.strip().endswith(b"--") and line.strip() != marker:
                return None
            break
    headers: dict[str, str] = {}
    while True:
        line = response.readline(4096)
        if not line:
            return None
        if line in (b"\r\n", b"\n"):
            return headers
        name, _, value = line.decode("latin-1").partition(":")
        headers[name.strip().lower()] = value.strip()
        if len(headers) > 50:
            raise ValueError("an MJPEG part with more than 50 headers")


def _read_exactly(response: Any, n: int) -> bytes:
    if n > 32 << 20:
        raise ValueError(f"an MJPEG part of {n} bytes (at most 32 MiB)")
    data = response.read(n)
    if len(data) != n:
        raise EOFError("the stream ended inside a frame")
    return bytes(data)


def _read_until(response: Any, marker: bytes) -> bytes:
    """A part without Content-Length: up to the JPEG's end marker (the boundary line is read next)."""
    buf = bytearray()
    while True:
        line = response.readline(1 << 16)
        if not line:
            raise EOFError("the stream ended inside a frame")
        buf += line
        end = buf.rfind(b"\xff\xd9")
        if end >= 0 and buf[end + 2:].strip() == b"":
            return bytes(buf[: end + 2])
        if len(buf) > 32 << 20:
            raise ValueError("an MJPEG part of more than 32 MiB")
