"""The camera recorded into whichever run is being recorded, its health, and the current picture.

The control loop tells the recorder, after each period, the vehicle time, the monotonic clock
and the run's folder and MCAP feed (:meth:`CameraRecorder.note`: one tuple assignment; and a
subtitle line once a vehicle second: one deque append). Everything else happens in the
camera's thread (:class:`~.camera.CameraSource`): each frame's capture time on the telemetry
clock (``t = t_note + (seen - mono_note) * time_scale``, at most one period on; ``seen`` is the
frame's arrival less its camera-to-server latency when the camera stamps its frames, else its
arrival: see :data:`CAPTURE_HEADERS`), the video file of the
run (:class:`~.video_file.VideoRun`, a new one when the run changes), the ``/camera`` topic of
``run.mcap`` (a JPEG every ``camera_topic_period_s`` of vehicle time, 1 s by default), the
latest frame for marks. Nothing here can delay a period: the loop never waits on this thread.

Health: ``streaming``, ``late`` (no frame for ``late_s`` of wall clock), ``lost`` (the source
failed; retried every second), ``connecting``; :meth:`CameraRecorder.poll_alert` (the loop's
thread) turns a change into the ``camera`` alert, raised while the camera is late or lost.
"""

from __future__ import annotations

import collections
import io
import logging
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

from .camera import CameraSource, CapturedFrame, is_mjpeg_url
from .video_file import VideoRun

__all__ = ["CameraRecorder", "ClockNote", "CAPTURE_HEADERS", "MAX_CAPTURE_LATENCY_S", "capture_latency_s"]

log = logging.getLogger("acrov.camera")


#: The MJPEG part headers that carry a frame's capture time (Unix seconds): our test camera's, and
#: mjpg-streamer's (``X-Timestamp``, the time it grabbed the frame).
CAPTURE_HEADERS = ("x-capture-time", "x-timestamp")
#: A capture time more than this before the frame's arrival, or after it, is not believed (wall
#: clock) [s]: the camera's clock is not the server's (no NTP on the vehicle), and the frame is
#: stamped at its arrival instead.
MAX_CAPTURE_LATENCY_S = 1.0
_REORDER_S = 1.0  # vehicle time: a frame stamped less than this before the previous one is put beside it


def capture_latency_s(frame: CapturedFrame) -> float | None:
    """Camera-to-server latency of ``frame`` from its capture-time header [s]; None without a plausible one."""
    for name in CAPTURE_HEADERS:
        value = frame.headers.get(name)
        if value is None:
            continue
        try:
            latency = frame.arrival_wall - float(value)
        except ValueError:
            return None
        return latency if 0.0 <= latency <= MAX_CAPTURE_LATENCY_S else None
    return None


class ClockNote(NamedTuple):
    """What the loop says after a period: vehicle time, monotonic clock, the run's folder and MCAP feed."""

    t_s: float
    mono: float
    run_path: Path | None
    mcap: Any


class CameraRecorder:
    """Reads ``url`` and records it into the run being recorded.

    Parameters
    ----------
    url : str
        The camera (``http(s)://`` MJPEG, or anything FFmpeg opens).
    time_scale : float
        Vehicle seconds per wall second (the server's).
    late_s : float
        Wall time without a frame after which the camera is late [s].
    camera_topic_period_s : float
        Vehicle time between two ``/camera`` messages of ``run.mcap`` [s].
    record : bool
        Write video files (False: health and marks only).
    period_wall_s : float
        The control period in wall time [s].
    """

    def __init__(self, url: str, *, time_scale: float = 1.0, late_s: float = 1.0,
                 camera_topic_period_s: float = 1.0, record: bool = True, period_wall_s: float = 0.1) -> None:
        self.url = url
        self.time_scale = time_scale
        self.late_s = late_s
        self.camera_topic_period_s = camera_topic_period_s
        self.record = record
        #: A frame arriving this long after the loop's last period is not recorded (wall clock) [s]:
        #: the loop has stopped, vehicle time is not moving.
        self.stale_note_s = 1.0
        #: Vehicle time is extrapolated from the last period by at most one period (wall clock) [s]:
        #: a late period (a loaded machine) does not push a frame past the telemetry.
        self.period_wall_s = period_wall_s
        self._note: ClockNote | None = None
        self._subtitles: collections.deque[tuple[float, list[str]]] = collections.deque(maxlen=600)
        self._video: VideoRun | None = None
        self._video_path: Path | None = None
        self._lock = threading.Lock()  # the camera's thread vs a mark's snapshot (web side)
        self._latest: tuple[float, CapturedFrame] | None = None
        self._decoded: Any = None  # the latest decoded picture of a non-MJPEG source
        self._decoder: Any = None
        self._decoder_stream: Any = None
        self._last_topic_t: float | None = None
        self._next_topic_t = 0.0
        self._session: object = object()
        self._connects_seen = 0
        self.frames = 0
        self.unclocked = 0  # frames before the loop's first period (no telemetry clock yet)
        self.capture_stamped = 0  # frames put on the telemetry clock at their capture time (the rest: arrival)
        self._last_t_s: float | None = None
        self._last_run_path: Path | None = None
        self.errors = 0
        self.latencies_ms: collections.deque[float] = collections.deque(maxlen=2000)
        self.last_frame_mono: float | None = None
        self.detail = ""
        self._alerted: str | None = None
        self._thread_cpu_s = 0.0
        self.source: CameraSource | None = None

    def start(self) -> None:
        """Start reading the camera (its own thread)."""
        if self.source is None:
            self.source = CameraSource(self.url, on_frame=self._on_frame, on_state=self._on_state)

    # --- the loop's side: O(1) -------------------------------------------------------------------
    def note(self, t_s: float, mono: float, run_path: Path | None, mcap: Any) -> None:
        self._note = ClockNote(t_s, mono, run_path, mcap)

    def subtitle(self, t_s: float, lines: list[str]) -> None:
        self._subtitles.append((t_s, lines))

    @property
    def state(self) -> str:
        """``streaming``, ``late``, ``lost`` or ``connecting``."""
        if self.source is None:
            return "connecting"
        state = self.source.state
        if state == "streaming" and self.last_frame_mono is not None \
                and time.monotonic() - self.last_frame_mono > self.late_s:
            return "late"
        return state

    def poll_alert(self) -> tuple[str, str] | None:
        """A change of the camera alert since the last call: ("raise", message) or ("clear", ""); else None."""
        state = self.state
        connects = 0 if self.source is None else self.source.connects
        bad = state in ("late", "lost") or (state == "connecting" and connects > 1)
        key = state if bad else None
        if key == self._alerted:
            return None
        self._alerted = key
        if key is None:
            return "clear", ""
        age = None if self.last_frame_mono is None else time.monotonic() - self.last_frame_mono
        since = "" if age is None else f" (no frame for {age:.1f} s)"
        what = "late" if state == "late" else "lost"
        return "raise", f"camera {what}{since}: {self.detail or self.url}; the video resumes when it returns, " \
                        "nothing else stops"

    # --- the camera's thread -----------------------------------------------------------------------
    def _on_state(self, state: str, detail: str) -> None:
        self.detail = detail
        if state == "lost":
            log.warning("camera lost: %s (retrying every second)", detail)
        elif state == "streaming":
            log.info("camera streaming: %s", self.url)

    def _on_frame(self, frame: CapturedFrame) -> None:
        started = time.thread_time()
        try:
            self._take(frame)
        except Exception as exc:  # noqa: BLE001 - a bad frame or disk must not stop the camera
            self.errors += 1
            if self.errors <= 3:
                log.warning("camera frame not recorded (%s: %s)", type(exc).__name__, exc)
        finally:
            self._thread_cpu_s += time.thread_time() - started

    def _take(self, frame: CapturedFrame) -> None:
        self.frames += 1
        self.last_frame_mono = frame.arrival_mono
        latency_s = capture_latency_s(frame)
        if latency_s is not None:
            self.latencies_ms.append(latency_s * 1e3)
        note = self._note
        # No period for a while (before the first, the loop stalled or stopped): vehicle time is not
        # moving, there is no telemetry to put this frame beside.
        if note is None or frame.arrival_mono - note.mono > self.stale_note_s:
            self.unclocked += 1
            return
        t_s = self._vehicle_time(frame, note, latency_s)
        if frame.packet is not None:
            self._decode(frame)
        with self._lock:
            self._latest = (t_s, frame)
        connects = 0 if self.source is None else self.source.connects
        if connects != self._connects_seen:  # a new connection: a new video file
            self._connects_seen = connects
            self._session = object()
        self._record(frame, t_s, note)

    def _vehicle_time(self, frame: CapturedFrame, note: ClockNote, latency_s: float | None) -> float:
        """When ``frame`` was captured, on the telemetry clock [s]; never before the previous frame.

        Without a capture time, its arrival stands for it: late by the camera-to-server hop
        (50-150 ms over MJPEG here), which is then a constant lag of the index behind the video.
        """
        seen_mono = frame.arrival_mono
        if latency_s is not None:
            seen_mono -= latency_s
            self.capture_stamped += 1
        t_s = note.t_s + min(seen_mono - note.mono, self.period_wall_s) * self.time_scale
        last = self._last_t_s if note.run_path == self._last_run_path else None  # a new run: a new clock
        if last is not None and last - _REORDER_S < t_s < last:
            t_s = last  # a latency's jitter may not reorder frames (a larger step back: a new run's clock)
        self._last_t_s, self._last_run_path = t_s, note.run_path
        return t_s

    def _record(self, frame: CapturedFrame, t_s: float, note: ClockNote) -> None:
        if note.run_path != self._video_path:
            self._switch(note.run_path)
        video = self._video
        if video is None:
            return
        video.add(frame, t_s, session=self._session)
        while self._subtitles:
            st, lines = self._subtitles.popleft()
            video.subtitle(st, lines)
        # /camera on a grid of camera_topic_period_s (the first frame at or after each grid time).
        if note.mcap is not None and (self._last_topic_t is None or t_s < self._last_topic_t
                                      or t_s >= self._next_topic_t):
            jpeg = self.jpeg_of(frame)
            if jpeg is not None:
                self._last_topic_t = t_s
                period = self.camera_topic_period_s
                self._next_topic_t = (t_s // period + 1) * period
                note.mcap.image(t_s, jpeg)

    def _switch(self, run_path: Path | None) -> None:
        if self._video is not None:
            self._video.close()
        self._video, self._video_path, self._last_topic_t = None, run_path, None
        if run_path is not None and self.record and run_path.is_dir():
            self._video = VideoRun(run_path)

    def _decode(self, frame: CapturedFrame) -> None:
        import av

        if self._decoder is None or self._decoder_stream is not frame.stream:
            self._decoder = av.CodecContext.create(frame.stream.codec_context.name, "r")
            extradata = frame.stream.codec_context.extradata
            if extradata:
                self._decoder.extradata = extradata
            self._decoder_stream = frame.stream
        for picture in self._decoder.decode(frame.packet):
            self._decoded = picture

    def jpeg_of(self, frame: CapturedFrame) -> bytes | None:
        """The frame as a JPEG: an MJPEG source's own bytes, else the latest decoded picture encoded."""
        if frame.jpeg is not None:
            return frame.jpeg
        picture = self._decoded
        if picture is None:
            return None
        buf = io.BytesIO()
        picture.to_image().save(buf, format="JPEG", quality=85)
        return buf.getvalue()

    # --- the web side --------------------------------------------------------------------------
    def snapshot(self) -> tuple[float, bytes] | None:
        """(vehicle time, JPEG) of the current picture; None without a live camera."""
        if self.state != "streaming":
            return None
        with self._lock:
            latest = self._latest
        if latest is None:
            return None
        jpeg = self.jpeg_of(latest[1])
        return None if jpeg is None else (latest[0], jpeg)

    def status(self) -> dict[str, Any]:
        """The health figures (GET /api/health's ``camera``)."""
        age = None if self.last_frame_mono is None else time.monotonic() - self.last_frame_mono
        lat = sorted(self.latencies_ms)
        video = self._video
        return {"state": self.state, "source": "mjpeg" if is_mjpeg_url(self.url) else "ffmpeg",
                "frames": self.frames, "unclocked": self.unclocked, "capture_stamped": self.capture_stamped,
                "last_frame_age_s": age,
                "connects": 0 if self.source is None else self.source.connects,
                "recorded_frames": None if video is None else video.frames, "errors": self.errors,
                "latency_p50_ms": lat[len(lat) // 2] if lat else None,
                "latency_p99_ms": lat[min(len(lat) - 1, int(len(lat) * 0.99))] if lat else None,
                "thread_cpu_s": self._thread_cpu_s, "reader_cpu_s": self._reader_cpu_s(), "detail": self.detail}

    def _reader_cpu_s(self) -> float | None:
        """CPU time of the camera's thread so far (reading and recording) [s] (Linux: /proc)."""
        tid = None if self.source is None else self.source.native_id
        if tid is None:
            return None
        try:
            fields = Path(f"/proc/self/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
            import os

            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return None

    def close(self) -> None:
        if self.source is not None:
            self.source.close()
        with self._lock:
            if self._video is not None:
                self._video.close()
                self._video = None
