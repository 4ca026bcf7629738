"""Bounded-rate references: a setpoint is reached with a trapezoidal rate profile.

The controllers get the reference's rate and acceleration as feed-forward (the adaptive
laws need them), so the shaper bounds both instead of stepping the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Shaper"]


@dataclass(slots=True)
class Shaper:
    """One axis: position ``pos`` chases ``target`` at |rate| <= vmax, |acc| <= amax."""

    vmax: float
    amax: float
    snap: float  # within this of the target at low speed, stop on it (no limit cycle)
    pos: float = 0.0
    vel: float = 0.0
    acc: float = 0.0
    target: float = 0.0

    def reset(self, pos: float, vel: float = 0.0) -> None:
        self.pos, self.vel, self.acc, self.target = pos, vel, 0.0, pos

    @property
    def settled(self) -> bool:
        return self.pos == self.target and self.vel == 0.0

    def step(self, dt: float, *, vmax: float | None = None) -> tuple[float, float, float]:
        """Advance by ``dt`` [s]; returns (position, rate, acceleration)."""
        vlim = self.vmax if vmax is None else vmax
        error = self.target - self.pos
        if abs(error) <= self.snap and abs(self.vel) <= self.amax * dt * 2.0:
            self.pos, self.vel, self.acc = self.target, 0.0, 0.0
            return self.pos, 0.0, 0.0
        # The fastest rate that can still stop at the target with the acceleration bound.
        stop_rate = math.copysign(math.sqrt(2.0 * self.amax * abs(error)), error)
        wanted = max(-vlim, min(vlim, stop_rate))
        dv = max(-self.amax * dt, min(self.amax * dt, wanted - self.vel))
        self.vel += dv
        self.acc = dv / dt
        self.pos += self.vel * dt
        if (self.target - self.pos) * error < 0.0:  # passed it (discrete-time overshoot): land on it
            self.pos, self.vel = self.target, 0.0
        return self.pos, self.vel, self.acc
