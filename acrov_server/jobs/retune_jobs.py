"""Retunes as background jobs: ``POST /api/runs/{id}/retune`` starts one, ``GET`` reads it.

A retune (:func:`acrov_server.jobs.work.run_retune`: an identification, a design, two simulated
runs of the scenario) takes tens of seconds on a loaded computer: longer than a client should
hold a request open (a ground station's or a proxy's timeout, a browser tab put to sleep). So the
request starts it and answers at once; the job runs in its own worker (the runtime's
``long_offload``), off the control loop and never ahead of a gain check, and its report is kept
for the client to read. One job per run at a time, at most :data:`RUNNING_MAX` at once (the next
is refused, 409: valid, not now), the last :data:`KEEP` kept.
"""

from __future__ import annotations

import asyncio
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from acrov_server.control.refusals import Busy, Conflict

from .offload import Offload
from .work import Refused, run_retune

__all__ = ["RetuneJob", "RetuneJobs", "RUNNING_MAX", "KEEP"]

log = logging.getLogger("acrov.server")

RUNNING_MAX = 2
KEEP = 8

JobState = Literal["running", "done", "refused"]


@dataclass
class RetuneJob:
    """One retune: its run and controller, its state, and its report (``done``) or why not (``refused``)."""

    run_id: str
    controller: str
    state: JobState = "running"
    result: dict[str, Any] | None = None
    problems: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"run_id": self.run_id, "controller": self.controller, "state": self.state, "result": self.result,
                "problems": list(self.problems)}


class RetuneJobs:
    """The retunes started on this server (:meth:`start`, :meth:`get`), each run in ``offload``'s workers."""

    def __init__(self, offload: Offload) -> None:
        self.offload = offload
        self.jobs: dict[str, RetuneJob] = {}
        self._tasks: set[asyncio.Task[None]] = set()

    def get(self, run_id: str) -> RetuneJob | None:
        """The last retune of ``run_id`` (None: none started since the server started, or forgotten)."""
        return self.jobs.get(run_id)

    def start(self, run_id: str, controller: str, path: Path, max_bytes: int | None) -> RetuneJob:
        """A new retune of the run (the running one, if the run has one: a second click starts nothing).

        Raises
        ------
        Conflict
            :data:`RUNNING_MAX` retunes are running already (nothing started).
        """
        current = self.jobs.get(run_id)
        if current is not None and current.state == "running":
            return current
        if sum(job.state == "running" for job in self.jobs.values()) >= RUNNING_MAX:
            raise Conflict(f"{RUNNING_MAX} retunes are running already: try again when one has finished "
                           "(GET /api/runs/{id}/retune says when)")
        job = RetuneJob(run_id, controller)
        self.jobs.pop(run_id, None)
        self.jobs[run_id] = job
        self._forget_old()
        task = asyncio.create_task(self._run(job, path, max_bytes), name=f"retune-{run_id}")
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        return job

    def _forget_old(self) -> None:
        finished = [run_id for run_id, job in self.jobs.items() if job.state != "running"]
        for run_id in finished[:max(0, len(self.jobs) - KEEP)]:
            del self.jobs[run_id]

    async def _run(self, job: RetuneJob, path: Path, max_bytes: int | None) -> None:
        try:
            result = await self.offload.run(run_retune, path, job.controller, max_bytes)
        except Busy as exc:
            job.state, job.problems = "refused", [str(exc)]
            return
        except Exception as exc:  # noqa: BLE001 - a job's failure is its answer, never the server's
            log.exception("the retune of %s failed", job.run_id)
            job.state, job.problems = "refused", [f"the retune failed in its worker: {exc!r}"]
            return
        if isinstance(result, Refused):
            job.state, job.problems = "refused", list(result.problems)
        else:
            job.state, job.result = "done", result

    async def wait(self) -> None:
        """Until every job running now has finished."""
        await asyncio.gather(*self._tasks, return_exceptions=True)

    def cancel(self) -> None:
        """At shutdown: the running jobs end (their worker pool is stopped by its owner)."""
        for task in list(self._tasks):
            task.cancel()
