"""The pilot's stick: the latest input, stale input going neutral, and the neutral latch.

After an arm or a re-arm the stick must pass through neutral before it acts: an input held
over the e-stop (or sent while disarmed) must never drive the thrusters the moment the
vehicle is armed again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

__all__ = ["PilotCommand", "NEUTRAL", "PilotInput", "Ignored"]


@dataclass(frozen=True, slots=True)
class PilotCommand:
    """Pilot input in [-1, 1] per axis: heave positive down (dive), pitch positive nose-up."""

    heave: float = 0.0
    pitch: float = 0.0
    surge: float = 0.0
    sway: float = 0.0
    yaw: float = 0.0
    stamp: float = 0.0  # monotonic wall clock when received

    @property
    def neutral(self) -> bool:
        return not (self.heave or self.pitch or self.surge or self.sway or self.yaw)


NEUTRAL = PilotCommand()


class Ignored(str, Enum):
    """Why an input does not act (``applied: false`` in the answer)."""

    estop_latched = "estop_latched"
    not_armed = "not_armed"
    waiting_for_neutral = "waiting_for_neutral"


class PilotInput:
    """The input the next period uses; ``stale_s`` of wall clock without a new one is neutral."""

    def __init__(self, *, stale_s: float) -> None:
        self.stale_s = stale_s
        self.latest = NEUTRAL
        self.needs_neutral = False
        self.last_stamp = -math.inf  # the last input received, neutral or not (wall clock)

    def accept(self, cmd: PilotCommand) -> Ignored | None:
        """Store ``cmd``; the reason it does not act, if it does not."""
        self.last_stamp = max(self.last_stamp, cmd.stamp)
        if self.needs_neutral:
            if not cmd.neutral:
                return Ignored.waiting_for_neutral
            self.needs_neutral = False
        self.latest = cmd
        return None

    def discard(self) -> None:
        """Forget the input and make the stick return to neutral before it acts again."""
        self.latest = NEUTRAL
        self.needs_neutral = True

    def is_neutral(self, now: float) -> bool:
        """The stick is neutral now (a stale input counts as neutral)."""
        cmd = self.latest
        return cmd.neutral or now - cmd.stamp > self.stale_s

    def now(self, now: float) -> tuple[PilotCommand, bool]:
        """The input to use now and whether it has just gone stale (it is then forgotten)."""
        cmd = self.latest
        if cmd.neutral:
            return NEUTRAL, False
        if now - cmd.stamp > self.stale_s:
            self.latest = NEUTRAL
            return NEUTRAL, True
        return cmd, False
