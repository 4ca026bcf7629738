"""The frame: what happened in one control period, the source of telemetry and recordings."""

from __future__ import annotations

from dataclasses import dataclass, field

from acrov_core.plant.thrusters import Allocation
from acrov_core.signals import Reference, SensorSample, Wrench

from .plant_outputs import TrueState

__all__ = ["Frame"]


@dataclass(slots=True)
class Frame:
    """What happened in one control period (the source of telemetry and recordings)."""

    t_s: float
    sample: SensorSample
    truth: TrueState
    reference: Reference
    wrench: Wrench
    applied: Wrench
    allocation: Allocation
    thrust_n: list[float]
    internals: dict[str, float] = field(default_factory=dict)
