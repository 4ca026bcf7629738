"""The telemetry subtitle of one second: depth, pitch, heading, mode and the active alert.

One cue a second, "Name: value" facts on two lines, the layout QGroundControl's video
recording writes beside its video (its ``.ass`` telemetry track), here as WebVTT (the browser's
``<track>``) and SRT (any player). Degrees and metres: a subtitle is the UI.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from acrov_server.control.telemetry_frame import TelemetryFrame

__all__ = ["cue_lines"]

_RANK = {"critical": 0, "warning": 1, "info": 2}


def cue_lines(frame: "TelemetryFrame") -> list[str]:
    """The two lines of the cue at this period (measured values: what the pilot saw)."""
    s = frame.state
    heading = round(math.degrees(s.yaw_rad)) % 360  # 0-359: -0.4 deg is 000, not 360
    alerts = sorted(frame.alerts, key=lambda a: _RANK.get(a.severity, 3))
    alert = f"{alerts[0].code} ({alerts[0].severity})" if alerts else "none"
    mode = frame.mode.active.value + ("" if frame.armed else ", disarmed")
    return [f"Depth: {s.depth_m:.2f} m   Pitch: {math.degrees(s.pitch_rad):+.1f}°   Heading: {heading:03.0f}°",
            f"Mode: {mode}   Alert: {alert}   t: {frame.t:.1f} s"]
