"""The request and answer bodies of the marks and the recorded media (routes/marks.py, routes/media.py)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["MarkIn", "MarkPatch", "MarkOut", "VideoInfoOut", "ReportOut"]

MarkSeverity = Literal["info", "minor", "major", "critical"]


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class MarkIn(_In):
    note: str = Field("", max_length=2000, description="What was found (free text)")
    severity: MarkSeverity = Field("info", description="info, minor, major or critical")


class MarkPatch(_In):
    """A change of the note, the severity or both: at least one of them given, not null (else 422)."""

    # As the route refuses a change of nothing: the published schema needs one of them, a string.
    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra={"anyOf": [
        {"required": ["note"], "properties": {"note": {"type": "string"}}},
        {"required": ["severity"], "properties": {"severity": {"type": "string"}}}]})

    note: str | None = Field(None, max_length=2000)
    severity: MarkSeverity | None = None


class MarkOut(BaseModel):
    id: str
    t_s: float = Field(description="Vehicle time of the mark (the telemetry's) [s]")
    note: str
    severity: MarkSeverity
    source: str = Field(description="rest, console, gamepad, key or mavlink")
    telemetry: dict[str, Any] = Field(description="The period's measured depth_m, pitch_rad, roll_rad, yaw_rad, "
                                                  "reference, mode, alerts")
    plan: dict[str, Any] | None = Field(description="The plan flying and its row (null: no plan)")
    snapshot: str | None = Field(description="The frame's JPEG in the recording folder (null: no camera frame)")
    frame_t_s: float | None = Field(description="The frame's capture time on the telemetry clock [s]")
    without_camera: str | None = Field(description="Why there is no snapshot (null when there is one)")
    run_id: str | None = Field(None, description="The recording it is stored in (null: not recording)")
    recorded: bool | None = None


class VideoInfoOut(BaseModel):
    frames: int
    t0_s: float | None = Field(description="Vehicle time of the first frame [s]")
    t1_s: float | None = Field(description="Vehicle time of the last frame [s]")
    files: list[str]
    subtitles: bool
    t_s: list[float] = Field(description="Every frame's capture time on the telemetry clock [s] (thinned to at "
                                         "most 20000)")


class ReportOut(BaseModel):
    html: str = Field(description="The report's file, relative to the recording folder")
    pdf: str | None
    images: int
