"""A fair share of a few slots (the worker processes) between clients, the pilot's requests first.

One FIFO queue in front of the workers let one script that floods ``POST
/api/controller/gains/validate`` (open to readers) fill it, and the pilot's own gain edits
were refused with 503 ``busy``. Here each client (its source address, and whether it sent the
pilot token) has a bounded number of jobs admitted (waiting or running), and a free slot goes
to the next waiting job of the token holders first, then of the others, round-robin between
clients within each class. So the pilot's job waits at most for the jobs already running.

Who the client is comes from :data:`JOB_OWNER`, set for each request by the admission
middleware; work started by the server itself (its warm-up, a MAVLink command, which is
signed) has no owner and counts as the pilot's.
"""

from __future__ import annotations

import asyncio
from collections import Counter, OrderedDict, deque
from contextvars import ContextVar
from dataclasses import dataclass

from acrov_server.control.refusals import Busy

__all__ = ["JobOwner", "JOB_OWNER", "FairShare", "LOCAL"]


@dataclass(frozen=True, slots=True)
class JobOwner:
    """A client: ``key`` its source address, ``priority`` whether it sent the pilot token."""

    key: str
    priority: bool


#: The server itself (no request): the pilot's class.
LOCAL = JobOwner("server", True)
#: The owner of the request being handled (set by :class:`acrov_server.admission.AdmissionMiddleware`).
JOB_OWNER: ContextVar[JobOwner | None] = ContextVar("acrov_job_owner", default=None)


class FairShare:
    """``slots`` jobs at once; admitted at most ``per_client`` per token holder, ``anon_per_client`` per other
    client and ``anon_total`` for all the others together.

    Use ``await share.acquire()`` then ``share.release()`` (web event loop only).
    """

    def __init__(self, *, slots: int, per_client: int, anon_per_client: int, anon_total: int) -> None:
        self.slots = slots
        self.per_client = per_client
        self.anon_per_client = anon_per_client
        self.anon_total = anon_total
        self.running = 0
        self.admitted: Counter[JobOwner] = Counter()
        self.refused: Counter[str] = Counter()  # "token" / "anon"
        self._waiting: dict[bool, OrderedDict[str, deque[asyncio.Future[None]]]] = {True: OrderedDict(),
                                                                                     False: OrderedDict()}

    def admit(self, owner: JobOwner) -> None:
        """Count a job in, or :class:`Busy` when its client (or the others together) has its share."""
        anon_admitted = sum(n for o, n in self.admitted.items() if not o.priority)
        mine = self.admitted[owner]
        if mine >= (self.per_client if owner.priority else self.anon_per_client):
            self._refuse(owner, f"{mine} big requests (uploads, validations, big reads) from this client are in "
                                "progress: try again shortly")
        if not owner.priority and anon_admitted >= self.anon_total:
            self._refuse(owner, f"{anon_admitted} big requests from clients without the pilot token are in "
                                "progress: try again shortly (requests with the token have a share of their own)")
        self.admitted[owner] += 1

    def _refuse(self, owner: JobOwner, message: str) -> None:
        self.refused["token" if owner.priority else "anon"] += 1
        raise Busy(message)

    def leave(self, owner: JobOwner) -> None:
        self.admitted[owner] -= 1
        if self.admitted[owner] <= 0:
            del self.admitted[owner]

    async def acquire(self, owner: JobOwner) -> None:
        """Wait for a slot: at once if one is free and nobody waits, else in turn."""
        if self.running < self.slots and not any(self._waiting.values()):
            self.running += 1
            return
        future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._waiting[owner.priority].setdefault(owner.key, deque()).append(future)
        try:
            await future
        except asyncio.CancelledError:
            if future.done() and not future.cancelled():
                self.release()  # granted just as it was cancelled: pass the slot on
            else:
                self._forget(owner, future)
            raise

    def release(self) -> None:
        """A job ended: its slot goes to the next waiting job (token holders first, round-robin)."""
        self.running -= 1
        while self.running < self.slots:
            future = self._next()
            if future is None:
                return
            if not future.done():
                self.running += 1
                future.set_result(None)

    def _next(self) -> asyncio.Future[None] | None:
        for priority in (True, False):
            queues = self._waiting[priority]
            while queues:
                key, queue = next(iter(queues.items()))
                future = queue.popleft()
                del queues[key]
                if queue:
                    queues[key] = queue  # to the back: the next client has its turn first
                return future
        return None

    def _forget(self, owner: JobOwner, future: asyncio.Future[None]) -> None:
        queues = self._waiting[owner.priority]
        queue = queues.get(owner.key)
        if queue is not None and future in queue:
            queue.remove(future)
            if not queue:
                del queues[owner.key]

    @property
    def waiting(self) -> int:
        return sum(len(q) for queues in self._waiting.values() for q in queues.values())
