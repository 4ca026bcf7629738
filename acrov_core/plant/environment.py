"""The pool and what happens in it: bottom, current, buoyancy changes and impacts (ch. 8.7).

An impact is a force pulse in the earth frame (default downward, as the thesis' impacts
applied by hand) of a given duration, applied at a point of the hull: its lever arm r from
the centre of buoyancy, in the body frame, adds the moment r x R^T F (a push on the bow
pitches the nose down). The default arm 0 is a push at the centre of buoyancy, with no
moment. A buoyancy change adds to B at a given time (scenario 2: +0.2 N).
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, field_validator

from .vehicle import PointLoad

__all__ = ["EnvironmentParams", "Impact", "BuoyancyChange", "EventSchedule", "Arm"]

Finite = Annotated[float, Field(allow_inf_nan=False)]
#: A lever-arm component [m]: within the hull's reach (the AC-ROV is about 0.2 m long).
#: A lever arm's component: a point on (or near) the hull from its centre of buoyancy [m].
Arm = Annotated[float, Field(ge=-1.0, le=1.0, allow_inf_nan=False)]


class EnvironmentParams(BaseModel):
    """The test pool (ch. 2: 4 m hexagon, 1.2 m deep) and an optional constant current."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    pool_depth_m: float = Field(1.2, gt=0.2, le=1000, allow_inf_nan=False, description="Depth of the pool bottom [m]")
    bottom_stiffness_npm: float = Field(3000.0, gt=0, allow_inf_nan=False, description="Bottom contact stiffness [N/m]")
    bottom_damping_nspm: float = Field(30.0, ge=0, allow_inf_nan=False, description="Bottom contact damping [N s/m]")
    current_mps: tuple[Finite, Finite, Finite] = Field(
        (0.0, 0.0, 0.0), description="Constant water current in the earth frame (north, east, down) [m/s]"
    )


class Impact(BaseModel):
    """A force pulse: ``force_n`` for ``duration_s`` from ``t_s``, along ``direction`` (earth frame),
    applied at ``lever_arm_m`` (body frame, from the centre of buoyancy)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    t_s: float = Field(ge=0, allow_inf_nan=False, description="Start [s]")
    force_n: float = Field(gt=0, le=100, allow_inf_nan=False, description="Force magnitude [N]")
    duration_s: float = Field(0.3, gt=0, le=10, allow_inf_nan=False, description="Pulse length [s]")
    direction: tuple[Finite, Finite, Finite] = Field((0.0, 0.0, 1.0), description="Earth-frame direction (down = +z)")
    lever_arm_m: tuple[Arm, Arm, Arm] = Field(
        (0.0, 0.0, 0.0), description="Point of application in the body frame from the centre of buoyancy [m] "
                                     "(x forward, y starboard, z down); its moment r x F is applied")

    @field_validator("direction")
    @classmethod
    def _unit(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        n = math.sqrt(sum(c * c for c in v))
        if n < 1e-9:
            raise ValueError("direction must be a non-zero vector")
        return (v[0] / n, v[1] / n, v[2] / n)

    @property
    def impulse_ns(self) -> float:
        return self.force_n * self.duration_s

    @property
    def has_moment(self) -> bool:
        """Whether the point of application is off the centre of buoyancy."""
        return any(c != 0.0 for c in self.lever_arm_m)


class BuoyancyChange(BaseModel):
    """From ``t_s`` on, the buoyancy B grows by ``delta_n`` (W - B falls by it)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    t_s: float = Field(ge=0, allow_inf_nan=False, description="When [s]")
    delta_n: float = Field(ge=-5, le=5, allow_inf_nan=False, description="Added buoyancy [N] (+0.2 N in scenario 2)")


class EventSchedule:
    """Impacts and buoyancy changes, queried by the plant once per plant step."""

    def __init__(self, impacts: list[Impact] | None = None, buoyancy: list[BuoyancyChange] | None = None) -> None:
        self.impacts: list[Impact] = sorted(impacts or [], key=lambda e: e.t_s)
        self._buoyancy: list[BuoyancyChange] = sorted(buoyancy or [], key=lambda e: e.t_s)
        self._next_buoyancy = 0

    def add_impact(self, impact: Impact) -> None:
        self.impacts.append(impact)
        self.impacts.sort(key=lambda e: e.t_s)

    def add_buoyancy_change(self, change: BuoyancyChange) -> None:
        pending = self._buoyancy[self._next_buoyancy:] + [change]
        self._buoyancy = self._buoyancy[: self._next_buoyancy] + sorted(pending, key=lambda e: e.t_s)

    def force(self, t_s: float) -> tuple[float, float, float]:
        """Sum of the impact forces active at ``t_s`` (earth frame) [N]."""
        return self.load(t_s)[0]

    def load(self, t_s: float) -> tuple[tuple[float, float, float], tuple[PointLoad, ...]]:
        """The impacts active at ``t_s``: their summed earth-frame force [N], and the point loads
        (force [N], body lever arm [m]) of those off the centre of buoyancy, whose moments the
        plant adds (:func:`~acrov_core.plant.vehicle.state_derivative`)."""
        fx = fy = fz = 0.0
        loads: tuple[PointLoad, ...] = ()
        for imp in self.impacts:
            if imp.t_s > t_s:
                break
            if t_s < imp.t_s + imp.duration_s:
                dx, dy, dz = imp.direction
                f = imp.force_n
                fx += f * dx
                fy += f * dy
                fz += f * dz
                if imp.has_moment:
                    loads += (((f * dx, f * dy, f * dz), imp.lever_arm_m),)
        return (fx, fy, fz), loads

    def pending_buoyancy(self) -> list[tuple[float, float]]:
        """The buoyancy changes not yet due, in order: (t_s [s], delta_n [N]) each."""
        return [(c.t_s, c.delta_n) for c in self._buoyancy[self._next_buoyancy:]]

    def consume_buoyancy(self, count: int) -> None:
        """Mark the next ``count`` pending changes as applied (the compiled plant applied them)."""
        self._next_buoyancy = min(len(self._buoyancy), self._next_buoyancy + count)

    def buoyancy_due(self, t_s: float) -> float:
        """Buoyancy added by the changes that became due at or before ``t_s`` since the last call [N]."""
        total = 0.0
        while self._next_buoyancy < len(self._buoyancy) and self._buoyancy[self._next_buoyancy].t_s <= t_s:
            total += self._buoyancy[self._next_buoyancy].delta_n
            self._next_buoyancy += 1
        return total
