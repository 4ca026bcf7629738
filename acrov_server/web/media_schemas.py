"""The request and answer bodies of the marks and the recorded media (routes/marks.py, routes/media.py)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic.json_schema import SkipJsonSchema

__all__ = ["MarkIn", "MarkPatch", "MarkOut", "VideoInfoOut", "ReportOut"]

MarkSeverity = Literal["info", "minor", "major", "critical"]


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class MarkIn(_In):
    note: str = Field("", max_length=2000, description="What was found (free text)")
    severity: MarkSeverity = Field("info", description="info, minor, major or critical")


class MarkPatch(_In):
    """What to change of a mark: its note, its severity or both (an empty body or a null is refused)."""

    # The schema has no null and needs one of the two: what the validator below enforces.
    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra={"minProperties": 1})

    note: str | SkipJsonSchema[None] = Field(None, max_length=2000, description="The new note (free text)")
    severity: MarkSeverity | SkipJsonSchema[None] = Field(None, description="info, minor, major or critical")

    @model_validator(mode="before")
    @classmethod
    def _one_value_at_least(cls, data: Any) -> Any:
        if isinstance(data, dict):
            if not data:
                raise ValueError("give note or severity (or both) to change")
            nulls = [key for key in ("note", "severity") if key in data and data[key] is None]
            if nulls:
                raise ValueError(f"{nulls[0]} may not be null: leave it out to keep it")
        return data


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
