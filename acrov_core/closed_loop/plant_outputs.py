"""What the plant gives back each period: its true state, and what it did with a wrench.

Both engines build these (:mod:`.simulation`'s Python plant and :mod:`.compiled_plant`'s glue), so
they live below both: the compiled engine imports nothing of the simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

from acrov_core.plant.thrusters import Allocation
from acrov_core.signals import Wrench

__all__ = ["TrueState", "Drive"]


@dataclass(frozen=True, slots=True)
class TrueState:
    """The simulator's true state (for telemetry and metrics; a controller never sees it)."""

    t_s: float
    eta: tuple[float, ...]
    nu: tuple[float, ...]
    depth_m: float
    depth_rate_mps: float
    pitch_rate_radps: float

    @property
    def pitch_rad(self) -> float:
        return self.eta[4]

    @property
    def roll_rad(self) -> float:
        return self.eta[3]

    @property
    def yaw_rad(self) -> float:
        return self.eta[5]

    @property
    def x_m(self) -> float:
        """North position [m]."""
        return self.eta[0]

    @property
    def y_m(self) -> float:
        """East position [m]."""
        return self.eta[1]


@dataclass(frozen=True, slots=True)
class Drive:
    """What :meth:`Plant.drive <acrov_core.closed_loop.simulation.Plant.drive>` did with a period's wrench."""

    allocation: Allocation
    applied: Wrench
    saturated: tuple[bool, bool]
    truth: TrueState
