"""Retention applied while the server runs: a pass each time a new run folder starts (issue 34).

The pass at start (:class:`~acrov_server.web.runtime.Runtime`) keeps a server that is restarted
every day within its limits; one that runs for weeks and is reset for every dive needs them
applied as it goes, else the disk fills until the free-space guard stops recording. Each pass
deletes folders (``shutil.rmtree``: milliseconds to seconds on an SD card), so it runs in a
thread started from the web's event loop, never on the control loop's thread, and after the
command that started the new run has been answered. Passes run one at a time (two resets in a
row must not delete the same folder twice); the run being recorded is never deleted (its id is
excluded, and :func:`~acrov_server.control.retention.apply_retention` skips any folder a
recorder holds the lock of).
"""

from __future__ import annotations

import asyncio
import logging
import time
from pathlib import Path
from typing import Callable

from acrov_server.control.retention import apply_retention

__all__ = ["RetentionPasses"]

log = logging.getLogger("acrov.server")


class RetentionPasses:
    """Retention passes over ``root``, scheduled from the web side and run in a thread, one at a time.

    Parameters
    ----------
    root : Path
        The recordings folder.
    keep_days, keep_gb : float, optional
        The limits (``retention_days`` [days], ``retention_gb`` [GB, 1e9 bytes]); both None: no pass runs.
    now : callable
        The wall clock [Unix s] (a test gives a fake one).
    """

    def __init__(self, root: Path, *, keep_days: float | None, keep_gb: float | None,
                 now: Callable[[], float] = time.time) -> None:
        self.root = root
        self.keep_days = keep_days
        self.keep_gb = keep_gb
        self._now = now
        self._lock: asyncio.Lock | None = None  # made on the event loop that uses it
        self._tasks: set[asyncio.Task[list[str]]] = set()
        #: Every run id deleted by a pass of this server, in order (the start's pass is not counted here).
        self.deleted: list[str] = []
        #: Passes completed.
        self.passes = 0

    @property
    def enabled(self) -> bool:
        return self.keep_days is not None or self.keep_gb is not None

    def schedule(self, current_run: str | None) -> asyncio.Task[list[str]] | None:
        """Start a pass in the background (on the running event loop) that spares ``current_run``; None if off."""
        if not self.enabled:
            return None
        task = asyncio.get_running_loop().create_task(self.run(current_run), name="acrov-retention")
        self._tasks.add(task)  # a reference, so that the task is not collected before it ends
        task.add_done_callback(self._tasks.discard)
        return task

    async def run(self, current_run: str | None) -> list[str]:
        """One pass, after any pass still running; the run ids it deleted, oldest first."""
        if self._lock is None:
            self._lock = asyncio.Lock()
        async with self._lock:
            exclude = frozenset({current_run}) if current_run else frozenset()
            try:
                deleted = await asyncio.to_thread(apply_retention, self.root, keep_days=self.keep_days,
                                                  keep_gb=self.keep_gb, exclude=exclude, now=self._now)
            except OSError as exc:  # the folder unreadable now: the next pass tries again
                log.warning("retention: cannot apply it to %s (%s)", self.root, exc)
                deleted = []
            self.deleted += deleted
            self.passes += 1
            return deleted

    async def idle(self) -> None:
        """Return once no pass is scheduled or running (the server's stop; tests)."""
        while self._tasks:
            await asyncio.gather(*self._tasks, return_exceptions=True)
