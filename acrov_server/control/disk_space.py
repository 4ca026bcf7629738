"""The free-space guard of the data folder's disk: an alert, then recording stops (never the loop).

:class:`DiskGuard` reads the free space (one ``statvfs``) at most every ``check_interval_s`` of
wall clock, from the control loop right after the recorder's flush, and says which level it is at:
``ok``, ``low`` (below ``warn_free_bytes``: the ``disk_low`` warning) or ``stop`` (below
``stop_free_bytes``: the supervisor closes the recording, cleanly, and says so in a critical alert).
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Literal

__all__ = ["DiskLevel", "DiskReading", "DiskGuard", "free_bytes"]

DiskLevel = Literal["ok", "low", "stop"]


def free_bytes(path: Path) -> int:
    """Bytes free to an unprivileged writer on the disk of ``path`` (its nearest existing parent)."""
    probe = path
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    return shutil.disk_usage(probe).free


@dataclass(frozen=True, slots=True)
class DiskReading:
    free_bytes: int
    level: DiskLevel


class DiskGuard:
    """Reads the free space of ``path``'s disk now and then and classifies it.

    Parameters
    ----------
    path : Path
        A folder on the disk watched (the recordings folder).
    warn_free_bytes, stop_free_bytes : int
        The levels: below the first ``low``, below the second ``stop`` [bytes].
    check_interval_s : float
        Shortest wall-clock time between two readings [s].
    clock : callable
        Monotonic wall clock [s].
    free : callable
        The free bytes of a path (:func:`free_bytes`; a test gives a fake disk).
    """

    def __init__(self, path: Path, *, warn_free_bytes: int, stop_free_bytes: int, check_interval_s: float = 5.0,
                 clock: Callable[[], float] = time.monotonic, free: Callable[[Path], int] = free_bytes) -> None:
        self.path = path
        self.warn_free_bytes = warn_free_bytes
        self.stop_free_bytes = stop_free_bytes
        self.check_interval_s = check_interval_s
        self._clock = clock
        self._free = free
        self._last: float | None = None
        self.last: DiskReading | None = None
        self.read_errors = 0

    def check(self, now: float | None = None) -> DiskReading | None:
        """A new reading if ``check_interval_s`` has passed since the last one, else None."""
        now = self._clock() if now is None else now
        if self._last is not None and 0 <= now - self._last < self.check_interval_s:
            return None
        self._last = now
        try:
            free = self._free(self.path)
        except OSError:
            self.read_errors += 1
            return None
        level: DiskLevel = "stop" if free < self.stop_free_bytes else "low" if free < self.warn_free_bytes else "ok"
        self.last = DiskReading(free, level)
        return self.last
