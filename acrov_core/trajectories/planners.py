"""Plans made from a few numbers: the thesis' reference profile and the dam scan (ch. 8.2, ch. 1)."""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .interpolation import SMOOTHSTEP_PEAK_RATE_FACTOR
from .schema import _HALF_PI, MAX_DURATION_S, MAX_NAME_LENGTH, Trajectory, TrajectoryPoint

__all__ = ["MAX_SCAN_LEVELS", "thesis_profile", "DamScanParams", "dam_scan"]


def thesis_profile(duration_s: float = 180.0) -> Trajectory:
    """The reference trajectory of the thesis' experiments (ch. 8.2), smoothed (our decision).

    Depth: 0 -> 0.4 m over 0..15 s, 0.4 -> 0.6 m over 45..60 s, 0.6 -> 0.5 m over 100..115 s.
    Pitch: 0 -> 5 deg over 20..25 s, 5 -> 0 deg over 55..60 s, 0 -> -5 deg over 100..115 s.
    Held until ``duration_s`` (default 180 s). The points are the thesis' plain ramps; with
    smoothstep each ramp becomes one smoothed ramp per axis (the 55 s point lies on the depth
    ramp, so depth is not stopped there).
    """
    if not duration_s > 115.0:
        raise ValueError(f"duration_s must be longer than the profile's last change at 115 s, got {duration_s}")
    d5 = math.radians(5.0)
    depth_at_55 = 0.4 + 0.2 * (55.0 - 45.0) / 15.0  # on the straight 45..60 s ramp
    rows = [
        (0.0, 0.0, 0.0), (15.0, 0.4, 0.0), (20.0, 0.4, 0.0), (25.0, 0.4, d5), (45.0, 0.4, d5),
        (55.0, depth_at_55, d5), (60.0, 0.6, 0.0), (100.0, 0.6, 0.0), (115.0, 0.5, -d5), (duration_s, 0.5, -d5),
    ]
    return Trajectory(name="thesis profile (ch. 8.2)",
                      points=tuple(TrajectoryPoint(t_s=t, depth_m=z, pitch_rad=th) for t, z, th in rows))


#: Most depth levels of a dam scan (keeps the point count far below MAX_POINTS).
MAX_SCAN_LEVELS = 10_000


class DamScanParams(BaseModel):
    """A vertical scan of a wall at constant depth steps (ch. 1, Fig. 1.3).

    ``speed_mps`` is the *peak* depth rate of each move (the smoothstep's mean rate is 8/15
    of it): the peak is what the thrusters must deliver, so it is the number the feasibility
    check compares with the envelope.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    top_m: float = Field(0.2, ge=0.0, allow_inf_nan=False, description="First (shallowest) level [m]")
    bottom_m: float = Field(0.8, gt=0.0, allow_inf_nan=False, description="Last (deepest) level [m], reached exactly")
    step_m: float = Field(0.1, gt=0.0, allow_inf_nan=False, description="Depth step between levels [m]")
    speed_mps: float = Field(0.04, gt=0.0, le=10.0, allow_inf_nan=False, description="Peak depth rate of a move [m/s]")
    dwell_s: float = Field(10.0, ge=0.0, allow_inf_nan=False, description="Hold at each level [s]")
    pitch_rad: float = Field(0.0, ge=-_HALF_PI, le=_HALF_PI, allow_inf_nan=False,
                             description="Pitch held during the scan [rad]")
    pitch_rate_radps: float = Field(math.radians(2.0), gt=0.0, le=10.0, allow_inf_nan=False,
                                    description="Peak pitch rate of the moves to and from the scan pitch [rad/s]")
    return_to_surface: bool = Field(True, description="Ascend to depth 0 and pitch 0 after the last dwell")
    name: str = Field("dam scan", min_length=1, max_length=MAX_NAME_LENGTH)

    @model_validator(mode="after")
    def _levels_ok(self) -> "DamScanParams":
        if not self.top_m < self.bottom_m:
            raise ValueError(f"top_m ({self.top_m:g} m) must be shallower than bottom_m ({self.bottom_m:g} m)")
        n = (self.bottom_m - self.top_m) / self.step_m
        if n > MAX_SCAN_LEVELS:
            raise ValueError(f"{n:.0f} levels from top_m to bottom_m with step_m = {self.step_m:g} m: "
                             f"at most {MAX_SCAN_LEVELS}")
        return self

    def levels_m(self) -> list[float]:
        """Depths of the levels [m]: top, top + step, ..., and exactly bottom last."""
        n = math.ceil((self.bottom_m - self.top_m) / self.step_m - 1e-9)
        # Rounded to the nanometre so that 0.2 + 0.1 prints as 0.3.
        levels = [round(self.top_m + k * self.step_m, 9) for k in range(n)]
        levels = [z for z in levels if self.bottom_m - z > 1e-6]
        return levels + [self.bottom_m]


def _move_s(distance: float, peak_rate: float) -> float:
    """Duration of a smoothstep move of ``distance`` with the given peak rate."""
    return SMOOTHSTEP_PEAK_RATE_FACTOR * abs(distance) / peak_rate


def dam_scan(params: DamScanParams | None = None) -> Trajectory:
    """The plan of a dam scan: dive to ``top_m``, dwell, step down to ``bottom_m``, return.

    From the surface (depth 0, level) the vehicle dives to ``top_m`` while pitching to
    ``pitch_rad`` (the move lasts as long as the slower of the two at their peak rates), then
    dwells ``dwell_s``; it then steps down by ``step_m`` at a peak rate of ``speed_mps``,
    dwelling at each level; the last level is exactly ``bottom_m`` (a shorter last step if
    needed). With ``return_to_surface`` it then ascends to depth 0 at the same peak rate
    while pitching back to 0, and the plan ends there; otherwise it ends after the last dwell.
    Raises ``ValueError`` if the plan would be longer than :data:`MAX_DURATION_S`.
    """
    p = params or DamScanParams()
    rows: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)]
    t = 0.0

    def add(duration: float, depth: float, pitch: float) -> None:
        nonlocal t
        if duration > 0.0:
            t += duration
            rows.append((t, depth, pitch))

    levels = p.levels_m()
    add(max(_move_s(levels[0], p.speed_mps), _move_s(p.pitch_rad, p.pitch_rate_radps)), levels[0], p.pitch_rad)
    add(p.dwell_s, levels[0], p.pitch_rad)
    for prev, level in zip(levels, levels[1:]):
        add(_move_s(level - prev, p.speed_mps), level, p.pitch_rad)
        add(p.dwell_s, level, p.pitch_rad)
    if p.return_to_surface:
        add(max(_move_s(levels[-1], p.speed_mps), _move_s(p.pitch_rad, p.pitch_rate_radps)), 0.0, 0.0)
    if t > MAX_DURATION_S:
        raise ValueError(f"the scan lasts {t:.0f} s, more than the {MAX_DURATION_S:.0f} s a plan may last")
    return Trajectory(name=p.name, points=tuple(TrajectoryPoint(t_s=a, depth_m=b, pitch_rad=c) for a, b, c in rows))
