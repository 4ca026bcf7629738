"""Limit-cycle detection on a tracking error: the sign that a controller's gains do not suit the vehicle.

A loop tuned on one hull can oscillate on another (``benchmarks/robustness.py``: the
thesis' extended L1 limit-cycles at +-4 cm when the heave damping is halved). Lag behind a
ramp or one overshoot after an impact keep the error on one side or cross once; a limit cycle
swings it from one side of a band to the other again and again. The detector counts those
swings (with the band as hysteresis, so sensor noise never counts) over a sliding window.
"""

from __future__ import annotations

import math
from collections import deque

__all__ = ["OscillationDetector"]


class OscillationDetector:
    """Counts swings of an error across +-``amplitude`` within ``window_s``.

    Parameters
    ----------
    amplitude : float
        Half-width of the band the error must leave on both sides (m or rad), > 0.
    window_s : float
        Sliding window [s].
    swings : int
        Swings within the window that make an oscillation (one full cycle is two swings).

    Notes
    -----
    A swing is counted when the error, last seen beyond one edge of the band, goes beyond the
    other. The default 6 swings in 20 s is three full cycles of at most about 7 s, at least
    twice the band in peak-to-peak amplitude.
    """

    __slots__ = ("amplitude", "window_s", "swings", "_side", "_times")

    def __init__(self, amplitude: float, *, window_s: float = 20.0, swings: int = 6) -> None:
        if not (amplitude > 0 and window_s > 0 and swings >= 2):
            raise ValueError("amplitude and window_s must be positive and swings at least 2")
        self.amplitude = amplitude
        self.window_s = window_s
        self.swings = swings
        self._side = 0
        self._times: deque[float] = deque()

    def reset(self) -> None:
        """Forget the history (the axis stopped tracking a reference)."""
        self._side = 0
        self._times.clear()

    def update(self, t_s: float, error: float) -> bool:
        """Add one sample; True while the error oscillates. Non-finite errors are skipped."""
        if math.isfinite(error):
            side = 1 if error > self.amplitude else -1 if error < -self.amplitude else 0
            if side and side != self._side:
                if self._side:
                    self._times.append(t_s)
                self._side = side
        while self._times and t_s - self._times[0] > self.window_s:
            self._times.popleft()
        return self.oscillating

    @property
    def oscillating(self) -> bool:
        return len(self._times) >= self.swings
