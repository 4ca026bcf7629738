"""Big work off the server's process: a small pool of worker processes with bounded admission.

Why processes, not threads: a thread that parses 16 MB of JSON holds the interpreter lock
for the whole C call (about 255 ms here), and the control loop's thread cannot run a period
meanwhile. A worker process has an interpreter lock of its own.

Admission is bounded and fair (:class:`acrov_server.fair_share.FairShare`): at most
``max_pending`` jobs per client with the pilot token, half that per client without it and
``max_pending`` for those together, queued or running; the next one is refused at once with
503 and ``Retry-After`` rather than queued without bound. A free worker takes the token
holders' next job first, round-robin between clients, so a flood of validations from a reader
neither locks the pilot out nor delays the pilot's edit by more than the job running. Workers come
from a fork server that has the numerical stack imported already (a new worker costs a fork,
not an import), and each one is replaced after ``tasks_per_worker`` jobs, so that the memory
a big parse leaves behind is given back.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, TypeVar

from acrov_server.control.refusals import Busy
from .fair_share import JOB_OWNER, LOCAL, FairShare

__all__ = ["Offload"]

log = logging.getLogger("acrov.server")

T = TypeVar("T")
_PRELOAD = ["acrov_server.jobs.work", "acrov_server.jobs.plan_files", "acrov_core.analysis.validation"]


def _context() -> multiprocessing.context.BaseContext:
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(_PRELOAD)
    return ctx


class Offload:
    """``await offload.run(fn, *args)`` runs ``fn`` in a worker process (``fn`` from :mod:`acrov_server.jobs.work`)."""

    def __init__(self, *, workers: int, max_pending: int, tasks_per_worker: int = 16) -> None:
        self.workers = workers
        self.max_pending = max_pending
        self.tasks_per_worker = tasks_per_worker
        self.pending = 0
        self.done = 0
        self.share = FairShare(slots=workers, per_client=max_pending, anon_per_client=max(1, max_pending // 2),
                               anon_total=max_pending)
        self._pool: ProcessPoolExecutor | None = None

    @property
    def refused(self) -> int:
        return sum(self.share.refused.values())

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=_context(),
                                             max_tasks_per_child=self.tasks_per_worker, initializer=_background,
                                             initargs=(os.getpid(),))
        return self._pool

    async def start(self) -> None:
        """Start the workers now (a request should not pay their start)."""
        await self.run(_warm_up)

    async def run(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` in a worker, in the turn of the request's client (:data:`JOB_OWNER`)."""
        owner = JOB_OWNER.get() or LOCAL
        self.share.admit(owner)  # Busy when this client (or the readers together) has its share
        self.pending += 1
        try:
            await self.share.acquire(owner)
            try:
                # submit() may start a worker, which waits for the fork server's imports (a second or
                # two at start-up): never on the web's event loop.
                future = await asyncio.to_thread(self._executor().submit, fn, *args)
                return await asyncio.wrap_future(future)
            finally:
                self.share.release()
        except BrokenProcessPool:  # a worker died (e.g. out of memory): start afresh, refuse this one
            log.warning("a worker process died; restarting the pool")
            self._discard_pool()
            raise Busy("the worker process handling this request died: try again") from None
        finally:
            self.share.leave(owner)
            self.pending -= 1
            self.done += 1

    def _discard_pool(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)

    def stop(self, *, wait: bool = True) -> None:
        """Stop the workers: after their running jobs (``wait``), or now, ending them (jobs of tens of seconds
        must not hold a server's stop)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # The processes, read before shutdown() forgets them (the executor has no public list before 3.14).
        processes = list((getattr(pool, "_processes", None) or {}).values()) if not wait else []
        pool.shutdown(wait=wait, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()


#: Workers run at this niceness: big parsing is background work, the server's threads come first.
WORKER_NICE = 10


#: How often a worker looks whether the server that started it is still alive [s].
_ORPHAN_CHECK_S = 1.0


def _background(server_pid: int) -> None:
    try:
        # Absolute, not an increment: the server's own threads may run at a negative niceness.
        os.setpriority(os.PRIO_PROCESS, 0, WORKER_NICE)
    except OSError:
        pass
    threading.Thread(target=_exit_when_orphaned, args=(server_pid,), name="acrov-orphan-watch", daemon=True).start()


def _exit_when_orphaned(server_pid: int) -> None:
    """A server killed outright (SIGKILL, a crash) leaves its workers waiting forever on a queue whose
    pipe they hold both ends of, and with them the forkserver (they hold its liveness pipe): exit then."""
    while True:
        time.sleep(_ORPHAN_CHECK_S)
        try:
            os.kill(server_pid, 0)
        except ProcessLookupError:
            os._exit(0)
        except PermissionError:  # alive, someone else's (cannot be ours, but never kill ourselves for it)
            pass


def _warm_up() -> bool:
    from .work import warm_up

    return warm_up()
