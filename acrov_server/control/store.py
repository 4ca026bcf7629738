"""Uploaded plans, kept as arrays under a memory budget; the least recently used one goes first.

A 100 000-point :class:`~acrov_core.trajectories.Trajectory` is about 60 MB of point
objects; the same plan as three float64 arrays is 2.4 MB. The store keeps only the arrays
(and counts their bytes against ``budget_bytes``); the interpolation is built for the plan
that flies (:meth:`StoredPlan.prepare`, off the control loop) and dropped with it.

The store is used from the web side only (one thread): no lock.
"""

from __future__ import annotations

import secrets
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from acrov_core.trajectories import Interpolation, PlanReference, Trajectory

__all__ = ["StoredPlan", "FlyingPlan", "TrajectoryStore", "PlanTooLarge", "plan_from_trajectory", "SCENARIO_TRAJECTORY_ID"]

#: Id of the scenario's own trajectory in the store (e.g. the thesis profile for ``nominal``).
SCENARIO_TRAJECTORY_ID = "scenario"

_OVERHEAD_BYTES = 1024  # name, warnings and bookkeeping of one plan, counted flat


@dataclass(frozen=True, slots=True)
class FlyingPlan:
    """What the control loop needs of a plan: its id, name, duration and references."""

    id: str
    name: str
    duration_s: float
    first_depth_m: float
    first_pitch_rad: float
    reference: PlanReference


@dataclass
class StoredPlan:
    id: str
    name: str
    interpolation: Interpolation
    t_s: np.ndarray
    depth_m: np.ndarray
    pitch_rad: np.ndarray
    warnings: list[str]
    created: float = field(default_factory=time.time)

    @property
    def points(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def nbytes(self) -> int:
        return int(self.t_s.nbytes + self.depth_m.nbytes + self.pitch_rad.nbytes) + _OVERHEAD_BYTES

    def summary(self) -> dict[str, object]:
        return {"id": self.id, "name": self.name, "duration_s": self.duration_s, "points": self.points,
                "interpolation": self.interpolation.value, "warnings": self.warnings, "created": self.created}

    def prepare(self) -> FlyingPlan:
        """The plan ready to fly (builds its interpolation: O(n), run it off the control loop)."""
        return FlyingPlan(self.id, self.name, self.duration_s, float(self.depth_m[0]), float(self.pitch_rad[0]),
                          PlanReference(self.t_s, self.depth_m, self.pitch_rad, self.interpolation))


def plan_from_trajectory(trajectory: Trajectory, warnings: list[str], *, id: str | None = None) -> StoredPlan:
    t, depth, pitch = trajectory.arrays()
    return StoredPlan(id or secrets.token_hex(4), trajectory.name, trajectory.interpolation, t, depth, pitch,
                      list(warnings))


class PlanTooLarge(ValueError):
    """A plan that alone exceeds the store's budget (HTTP 413)."""


class TrajectoryStore:
    """At most ``capacity`` plans and ``budget_bytes`` of arrays; eviction is least recently used first."""

    def __init__(self, capacity: int, *, budget_bytes: int) -> None:
        self.capacity = capacity
        self.budget_bytes = budget_bytes
        self._items: OrderedDict[str, StoredPlan] = OrderedDict()

    @property
    def used_bytes(self) -> int:
        return sum(item.nbytes for item in self._items.values())

    def add(self, plan: StoredPlan, *, keep: frozenset[str] = frozenset()) -> list[str]:
        """Store ``plan``; returns the ids evicted to make room (never one in ``keep``).

        Raises :class:`PlanTooLarge` when the plan cannot fit even with every evictable plan
        gone; then nothing changes.
        """
        pinned = sum(i.nbytes for k, i in self._items.items() if k in keep and k != plan.id)
        if plan.nbytes + pinned > self.budget_bytes:
            raise PlanTooLarge(f"the plan needs {plan.nbytes / 1e6:.1f} MB; the store's budget is "
                               f"{self.budget_bytes / 1e6:.1f} MB ({pinned / 1e6:.1f} MB held by the plan flying)")
        self._items.pop(plan.id, None)
        evicted: list[str] = []
        while self._items and (len(self._items) >= self.capacity
                               or self.used_bytes + plan.nbytes > self.budget_bytes):
            victim = next((k for k in self._items if k not in keep), None)
            if victim is None:
                break
            del self._items[victim]
            evicted.append(victim)
        self._items[plan.id] = plan
        return evicted

    def get(self, id: str) -> StoredPlan | None:
        """The plan (and it becomes the most recently used)."""
        item = self._items.get(id)
        if item is not None:
            self._items.move_to_end(id)
        return item

    def remove(self, id: str) -> StoredPlan | None:
        """Forget the plan ``id``; the plan, or None when there was none."""
        return self._items.pop(id, None)

    def all(self) -> list[StoredPlan]:
        return list(self._items.values())
