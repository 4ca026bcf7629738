"""A recording's video read back: its frame index, and the frame at a telemetry time as a JPEG.

The frame shown at vehicle time ``t`` is the last one captured at or before ``t`` (the index's
``t_s``; before the first frame, the first). An MJPEG recording's frame is its packet, sent as
it is; another codec's is decoded from the key frame before it and encoded as JPEG.
"""

from __future__ import annotations

import bisect
import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .video_file import INDEX_NAME

__all__ = ["FrameIndex", "IndexedFrame", "read_index", "frame_jpeg"]


@dataclass(frozen=True, slots=True)
class IndexedFrame:
    frame: int
    t_s: float
    file: str
    pts_ms: int
    source_frame: int | None


@dataclass(frozen=True)
class FrameIndex:
    """The frames of a recording, in time order."""

    frames: tuple[IndexedFrame, ...]
    t_s: tuple[float, ...]

    def __len__(self) -> int:
        return len(self.frames)

    def at(self, t_s: float) -> IndexedFrame | None:
        """The frame shown at vehicle time ``t_s`` (the last captured at or before it)."""
        if not self.frames:
            return None
        i = bisect.bisect_right(self.t_s, t_s) - 1
        return self.frames[max(0, i)]

    @property
    def files(self) -> list[str]:
        return sorted({f.file for f in self.frames}, key=lambda name: (len(name), name))


def read_index(folder: Path) -> FrameIndex:
    """The frame index of a recording folder (whole rows only: a kill may cut the last)."""
    path = folder / INDEX_NAME
    frames: list[IndexedFrame] = []
    if path.is_file():
        with path.open(newline="") as fh:
            text = fh.read()
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
        for row in csv.DictReader(io.StringIO(text)):
            try:
                frames.append(IndexedFrame(int(row["frame"]), float(row["t_s"]), row["file"], int(row["pts_ms"]),
                                           int(row["source_frame"]) if row.get("source_frame") else None))
            except (KeyError, ValueError):
                continue
    return FrameIndex(tuple(frames), tuple(f.t_s for f in frames))


def frame_jpeg(folder: Path, frame: IndexedFrame, *, quality: int = 85) -> bytes | None:
    """The JPEG of one indexed frame (None if its file does not have it: cut by a kill)."""
    import av

    path = folder / frame.file
    if not path.is_file():
        return None
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        mjpeg = stream.codec_context.name == "mjpeg"
        try:
            container.seek(frame.pts_ms, stream=stream, backward=True, any_frame=False)
        except av.error.FFmpegError:  # a file without cues (killed): read from the start
            container.seek(0, stream=stream)
        decoder: Any = None if mjpeg else stream.codec_context
        for packet in container.demux(stream):
            if packet.pts is None:
                if packet.size == 0:
                    break
                continue
            if mjpeg:
                if packet.pts == frame.pts_ms:
                    return bytes(packet)
                if packet.pts > frame.pts_ms:
                    return None
                continue
            for picture in decoder.decode(packet):
                if picture.pts is not None and picture.pts >= frame.pts_ms:
                    buf = io.BytesIO()
                    picture.to_image().save(buf, format="JPEG", quality=quality)
                    return buf.getvalue()
    return None
