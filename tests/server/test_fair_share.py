"""Issue 27: the worker slots are shared fairly, the pilot's (token holders') jobs first."""

from __future__ import annotations

import asyncio

import pytest

from acrov_server.control.refusals import Busy
from acrov_server.jobs.fair_share import FairShare, JobOwner

PILOT = JobOwner("127.0.0.1", True)
FLOOD = JobOwner("127.0.0.2", False)
READER = JobOwner("127.0.0.3", False)


def test_a_free_slot_goes_to_the_pilot_first_then_round_robin_between_readers() -> None:
    async def scenario() -> list[str]:
        share = FairShare(slots=1, per_client=4, anon_per_client=3, anon_total=6)
        order: list[str] = []
        await share.acquire(FLOOD)  # one flood job runs

        async def job(name: str, owner: JobOwner) -> None:
            share.admit(owner)
            await share.acquire(owner)
            order.append(name)
            share.release()
            share.leave(owner)

        tasks = [asyncio.create_task(job(n, o)) for n, o in (("flood-1", FLOOD), ("flood-2", FLOOD),
                                                            ("reader-1", READER), ("pilot-1", PILOT),
                                                            ("reader-2", READER), ("pilot-2", PILOT))]
        await asyncio.sleep(0)
        assert share.waiting == 6
        share.release()
        await asyncio.gather(*tasks)
        assert share.running == 0 and not share.admitted
        return order

    assert asyncio.run(scenario()) == ["pilot-1", "pilot-2", "flood-1", "reader-1", "flood-2", "reader-2"]


def test_a_reader_flood_is_refused_past_its_share_and_never_takes_the_pilots() -> None:
    share = FairShare(slots=1, per_client=4, anon_per_client=2, anon_total=3)
    for _ in range(2):
        share.admit(FLOOD)
    with pytest.raises(Busy, match="from this client"):
        share.admit(FLOOD)
    share.admit(READER)
    with pytest.raises(Busy, match="without the pilot token"):
        share.admit(JobOwner("127.0.0.4", False))
    for _ in range(4):  # the pilot's share is its own
        share.admit(PILOT)
    with pytest.raises(Busy):
        share.admit(PILOT)
    assert share.refused == {"anon": 2, "token": 1}


def test_a_waiting_job_that_is_cancelled_leaves_the_queue() -> None:
    async def scenario() -> None:
        share = FairShare(slots=1, per_client=4, anon_per_client=4, anon_total=4)
        await share.acquire(FLOOD)
        waiter = asyncio.create_task(share.acquire(READER))
        await asyncio.sleep(0)
        assert share.waiting == 1
        waiter.cancel()
        with pytest.raises(asyncio.CancelledError):
            await waiter
        assert share.waiting == 0
        share.release()
        assert share.running == 0

    asyncio.run(scenario())
