"""The recent flight on the web side: a fixed-size ring of what the console's charts draw.

The web side appends one row per published frame (O(1), no allocation: the arrays are
allocated once), so the control loop does no work for it; ``GET /api/history`` reads a
window of it, decimated to at most :data:`MAX_SAMPLES` rows, so that a console opened (or
reconnected) mid-flight draws the last minutes at once instead of empty charts. A vehicle
time that goes back (a reset) starts the ring afresh.
"""

from __future__ import annotations

import math

import numpy as np

from acrov_server.control.telemetry_frame import TelemetryFrame

__all__ = ["FlightHistory", "COLUMNS", "HISTORY_S", "MAX_SAMPLES"]

#: The columns, in the order they are stored and sent: vehicle time, what the controller saw,
#: the shaped reference it tracked, where a held axis is heading (NaN: axis manual), and the
#: commanded force of the front and the rear vertical thrusters (5 and 6 on the AC-ROV; on a
#: vehicle with more, each group's sum: ``vertical_groups``, the BlueROV2 Heavy's 5+6 and 7+8).
COLUMNS = ("t_s", "depth_m", "reference_depth_m", "target_depth_m", "pitch_rad", "reference_pitch_rad",
           "target_pitch_rad", "thrust5_n", "thrust6_n")
#: Vehicle seconds kept (the console's longest chart window is 10 min).
HISTORY_S = 600.0
#: At most this many rows per answer (a chart is a few hundred pixels wide): bounds the
#: answer's size and the time its encoding holds the interpreter lock.
MAX_SAMPLES = 2000


class FlightHistory:
    """The last :data:`HISTORY_S` of vehicle time at the control period ``period_s`` [s]."""

    def __init__(self, period_s: float, *, keep_s: float = HISTORY_S,
                 groups: tuple[tuple[int, ...], tuple[int, ...]] = ((4,), (5,))) -> None:
        self.capacity = int(math.ceil(keep_s / period_s)) + 1
        self.groups = groups  # the thrusters summed into the front and the rear columns
        self._data = np.full((self.capacity, len(COLUMNS)), np.nan)
        self._next = 0  # the row the next frame goes to
        self._count = 0

    def __len__(self) -> int:
        return self._count

    def clear(self) -> None:
        self._next = self._count = 0

    def append(self, frame: TelemetryFrame) -> None:
        """Store one frame's row (a time that goes back first forgets the old vehicle)."""
        if self._count and frame.t < self._data[(self._next - 1) % self.capacity, 0]:
            self.clear()
        s, r, th = frame.state, frame.reference, frame.thrust_n
        row = self._data[self._next]
        v = frame.validity  # a held (invalid) measurement is a gap, as on the live charts
        depth_ok, pitch_ok = (True, True) if v is None else (v.depth.valid, v.attitude.valid)
        row[0], row[1], row[2] = frame.t, s.depth_m if depth_ok else math.nan, r.depth_m
        row[3] = math.nan if r.target_depth_m is None else r.target_depth_m
        row[4], row[5] = s.pitch_rad if pitch_ok else math.nan, r.pitch_rad
        row[6] = math.nan if r.target_pitch_rad is None else r.target_pitch_rad
        front, rear = self.groups
        if len(front) == 1 and len(rear) == 1:
            row[7], row[8] = th[front[0]], th[rear[0]]
        else:
            row[7], row[8] = sum(th[i] for i in front), sum(th[i] for i in rear)
        self._next = (self._next + 1) % self.capacity
        self._count = min(self._count + 1, self.capacity)

    def window(self, seconds: float, *, max_samples: int = MAX_SAMPLES) -> np.ndarray:
        """The rows of the last ``seconds`` of vehicle time, oldest first, at most ``max_samples`` (evenly thinned,
        the newest kept); a copy, shape ``(n, len(COLUMNS))``."""
        if not self._count:
            return np.empty((0, len(COLUMNS)))
        start = (self._next - self._count) % self.capacity
        rows = np.roll(self._data, -start, axis=0)[: self._count] if start else self._data[: self._count]
        t_end = rows[-1, 0]
        rows = rows[np.searchsorted(rows[:, 0], t_end - seconds, side="left"):]
        stride = max(1, math.ceil(len(rows) / max_samples))
        # Thinned from the newest backwards, so that the last row is the latest frame.
        return rows[::-1][::stride][::-1].copy()
