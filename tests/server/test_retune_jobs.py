"""The retune jobs' bookkeeping: one per run at a time, at most RUNNING_MAX at once, a refusal kept as the answer."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any, cast

import pytest

from acrov_server.control.refusals import Conflict
from acrov_server.jobs.offload import Offload
from acrov_server.jobs.retune_jobs import KEEP, RUNNING_MAX, RetuneJobs
from acrov_server.jobs.work import Refused


class HeldOffload:
    """Runs nothing: each job waits until released, then answers what it is given."""

    def __init__(self) -> None:
        self.release = asyncio.Event()
        self.started = 0
        self.answer: Any = {"report": True}

    async def run(self, fn: Any, *args: Any) -> Any:
        self.started += 1
        await self.release.wait()
        return self.answer


def test_one_job_per_run_at_most_running_max_and_the_answers_kept() -> None:
    async def scenario() -> None:
        offload = HeldOffload()
        jobs = RetuneJobs(cast(Offload, offload))
        first = jobs.start("run-a", "pid", Path("a"), None)
        assert jobs.start("run-a", "l1", Path("a"), None) is first  # a second click: the running one
        jobs.start("run-b", "pid", Path("b"), None)
        assert RUNNING_MAX == 2
        with pytest.raises(Conflict):
            jobs.start("run-c", "pid", Path("c"), None)
        offload.release.set()
        await jobs.wait()
        assert offload.started == 2
        assert first.state == "done" and first.result == {"report": True} and first.controller == "pid"
        offload.answer = Refused(["run run-c: no usable segment"])
        refused = jobs.start("run-c", "pid", Path("c"), None)
        await jobs.wait()
        assert refused.state == "refused" and refused.problems == ["run run-c: no usable segment"]
        for i in range(KEEP + 3):
            jobs.start(f"run-{i}", "pid", Path("x"), None)
            await jobs.wait()
        assert len(jobs.jobs) == KEEP and jobs.get("run-a") is None  # the oldest finished ones forgotten

    asyncio.run(scenario())
