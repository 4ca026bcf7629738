"""Uploaded trajectories, validated and checked for feasibility, kept in memory (bounded)."""

from __future__ import annotations

import secrets
import time
from collections import OrderedDict
from dataclasses import dataclass, field

from acrov_core.trajectories import Trajectory

__all__ = ["StoredTrajectory", "TrajectoryStore"]


@dataclass
class StoredTrajectory:
    id: str
    trajectory: Trajectory
    warnings: list[str]
    created: float = field(default_factory=time.time)

    def summary(self) -> dict[str, object]:
        t = self.trajectory
        return {"id": self.id, "name": t.name, "duration_s": t.duration_s, "points": len(t.points),
                "interpolation": t.interpolation.value, "warnings": self.warnings, "created": self.created}


class TrajectoryStore:
    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._items: OrderedDict[str, StoredTrajectory] = OrderedDict()

    def add(self, trajectory: Trajectory, warnings: list[str], *, id: str | None = None,
            keep: frozenset[str] = frozenset()) -> StoredTrajectory:
        item = StoredTrajectory(id or secrets.token_hex(4), trajectory, warnings)
        self._items[item.id] = item
        while len(self._items) > self.capacity:
            oldest = next((k for k in self._items if k not in keep and k != item.id), None)
            if oldest is None:
                break
            del self._items[oldest]
        return item

    def get(self, id: str) -> StoredTrajectory | None:
        return self._items.get(id)

    def all(self) -> list[StoredTrajectory]:
        return list(self._items.values())
