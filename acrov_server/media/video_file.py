"""One run's video in its recording folder: Matroska without re-encoding, the frame index, the subtitles.

Files (beside ``telemetry.csv`` and ``run.mcap``):

- ``video.mkv`` (then ``video-2.mkv``, ... when the camera comes back with a new connection):
  the frames as they came, remuxed (an MJPEG camera's JPEGs, an RTSP or MPEG-TS camera's
  H.264 or MPEG-2 packets), one stream, time base 1 ms. A frame's PTS is its capture time on
  the telemetry clock minus ``ACROV_T0_S`` (a tag of the file: the vehicle time of the run's
  first frame), so ``t_s = ACROV_T0_S + pts / 1000`` is in the file itself. The muxer ends a
  cluster at least every ``cluster_ms`` of video and writes each packet through
  (``flush_packets``): a server killed outright leaves a file that plays up to its last
  cluster (FFmpeg, VLC, mpv and PyAV read it without its cues).
- ``video_index.csv``: one row per frame, flushed with each cluster: ``frame`` (0, 1, ... in the
  run), ``t_s`` (the telemetry clock), ``file``, ``pts_ms``, ``arrival_unix_s``, ``bytes``, ``key``
  and, from a test camera's MJPEG headers, ``source_frame`` and ``source_capture_unix_s``.
  A telemetry row at ``t`` maps to the last frame with ``t_s <= t``; a frame to the row at its ``t_s``.
- ``video.vtt`` and ``video.srt``: one cue a second of depth, pitch, heading, mode and the
  active alert, timed on the video's own clock (the PTS), as QGroundControl writes its telemetry
  subtitles, so any player shows them over ``video.mkv``.
"""

from __future__ import annotations

import csv
import io
import logging
import time
from fractions import Fraction
from pathlib import Path
from typing import Any, TextIO

from .camera import CapturedFrame

__all__ = ["VideoRun", "INDEX_NAME", "INDEX_COLUMNS", "VTT_NAME", "SRT_NAME", "T0_TAG", "segment_name"]

log = logging.getLogger("acrov.camera")

INDEX_NAME = "video_index.csv"
INDEX_COLUMNS = ("frame", "t_s", "file", "pts_ms", "arrival_unix_s", "bytes", "key", "source_frame",
                 "source_capture_unix_s")
VTT_NAME = "video.vtt"
SRT_NAME = "video.srt"
#: The file tag holding the vehicle time of PTS 0 [s].
T0_TAG = "ACROV_T0_S"
_MS = Fraction(1, 1000)


def segment_name(n: int) -> str:
    """The video file of the n-th connection of a run (1: ``video.mkv``)."""
    return "video.mkv" if n == 1 else f"video-{n}.mkv"


def _clock(seconds: float, sep: str) -> str:
    ms = max(0, int(round(seconds * 1000)))
    h, rest = divmod(ms, 3_600_000)
    m, rest = divmod(rest, 60_000)
    s, ms = divmod(rest, 1000)
    return f"{h:02d}:{m:02d}:{s:02d}{sep}{ms:03d}"


class VideoRun:
    """The video of one recording folder; :meth:`add` per frame (the camera's thread), :meth:`close`.

    Parameters
    ----------
    folder : Path
        The recording folder.
    cluster_ms : int
        Longest cluster [ms of video]: what a kill may lose at most, beside the muxer's buffer.
    """

    def __init__(self, folder: Path, *, cluster_ms: int = 1000) -> None:
        self.folder = folder
        self.cluster_ms = cluster_ms
        self.t0_s: float | None = None
        self.frames = 0
        self.segments = 0
        self.codec: str | None = None
        self.size: tuple[int, int] | None = None
        self._out: Any = None
        self._stream: Any = None
        self._file = ""
        self._last_pts = -1
        self._session: object = None
        self._index: TextIO = (folder / INDEX_NAME).open("w", newline="")
        self._index_writer = csv.writer(self._index, lineterminator="\n")
        self._index_writer.writerow(INDEX_COLUMNS)
        self._vtt: TextIO = (folder / VTT_NAME).open("w")
        self._vtt.write("WEBVTT\n\n")
        self._srt: TextIO = (folder / SRT_NAME).open("w")
        self._cues = 0
        self._last_flush = time.monotonic()
        self.closed = False

    # --- frames -------------------------------------------------------------------------------
    def add(self, frame: CapturedFrame, t_s: float, *, session: object) -> None:
        """Write one frame captured at vehicle time ``t_s``; a new ``session`` (a new connection) starts a new file."""
        if self.closed:
            return
        if self.t0_s is None:
            self.t0_s = t_s
        if self._out is None or session is not self._session:
            self._open(frame, session)
        import av

        pts = max(int(round((t_s - self.t0_s) * 1000)), self._last_pts + 1)
        self._last_pts = pts
        if frame.jpeg is not None:
            packet = av.Packet(frame.jpeg)
            packet.is_keyframe = True
        else:
            packet = frame.packet
            # The source's PTS - DTS (B-frames), in ms, kept; the DTS is the arrival's.
            shift = 0
            if packet.dts is not None and packet.pts is not None and packet.time_base is not None:
                shift = max(0, int(round(float((packet.pts - packet.dts) * packet.time_base) * 1000)))
            packet.pts = pts + shift
            packet.dts = pts
        if frame.jpeg is not None:
            packet.pts = packet.dts = pts
        packet.time_base = _MS
        packet.stream = self._stream
        self._out.mux(packet)
        headers = frame.headers
        self._index_writer.writerow((self.frames, repr(t_s), self._file, pts, f"{frame.arrival_wall:.6f}",
                                     frame.size_bytes, int(frame.key), headers.get("x-frame-number", ""),
                                     headers.get("x-capture-time", "")))
        self.frames += 1
        now = time.monotonic()
        if now - self._last_flush >= 1.0:
            self.flush(now)

    def _open(self, frame: CapturedFrame, session: object) -> None:
        import av

        self._close_segment()
        self.segments += 1
        self._session = session
        self._file = segment_name(self.segments)
        options = {"cluster_time_limit": str(self.cluster_ms), "flush_packets": "1"}
        out = av.open(str(self.folder / self._file), "w", format="matroska", options=options)
        out.metadata[T0_TAG] = repr(self.t0_s)
        out.metadata["title"] = f"AC-ROV {self.folder.name}"
        if frame.jpeg is not None:
            from PIL import Image

            width, height = Image.open(io.BytesIO(frame.jpeg)).size  # the header only: nothing is decoded
            stream = out.add_stream("mjpeg", rate=15)
            stream.width, stream.height, stream.pix_fmt = width, height, "yuvj420p"
            self.codec = "mjpeg"
        else:
            stream = out.add_stream_from_template(frame.stream)
            width, height = frame.stream.codec_context.width, frame.stream.codec_context.height
            self.codec = frame.stream.codec_context.name
        stream.time_base = _MS
        self.size = (int(width), int(height))
        self._out, self._stream = out, stream

    # --- subtitles ----------------------------------------------------------------------------
    def subtitle(self, t_s: float, lines: list[str]) -> None:
        """A one-second cue from vehicle time ``t_s`` (left out before the first frame: no video clock yet)."""
        if self.closed or self.t0_s is None or t_s < self.t0_s:
            return
        start = t_s - self.t0_s
        text = "\n".join(lines)
        self._cues += 1
        self._vtt.write(f"{_clock(start, '.')} --> {_clock(start + 1.0, '.')}\n{text}\n\n")
        self._srt.write(f"{self._cues}\n{_clock(start, ',')} --> {_clock(start + 1.0, ',')}\n{text}\n\n")

    # --- flushing, closing ----------------------------------------------------------------------
    def flush(self, now: float | None = None) -> None:
        self._last_flush = time.monotonic() if now is None else now
        for fh in (self._index, self._vtt, self._srt):
            try:
                fh.flush()
            except OSError as exc:
                log.warning("video %s: cannot flush %s (%s)", self.folder.name, fh.name, exc)

    def _close_segment(self) -> None:
        if self._out is None:
            return
        try:
            self._out.close()  # writes the cues and the duration
        except Exception as exc:  # noqa: BLE001 - a closed camera must not stop the recording
            log.warning("video %s: closing %s failed (%s)", self.folder.name, self._file, exc)
        self._out = self._stream = None

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._close_segment()
        self.flush()
        for fh in (self._index, self._vtt, self._srt):
            try:
                fh.close()
            except OSError:
                pass
