"""How commands cross from the web's event loop to the control loop's thread, and E-STOP's shorter path.

:class:`CommandQueue` is bounded: a command waits at most one period in it, and when it is
full the web side answers 503 at once rather than letting work pile up in front of the loop.
The loop applies the waiting commands at the start of a period, in the order they arrived,
and resolves each one's future on the web's event loop (``call_soon_threadsafe`` never waits)
once the period that followed them is published, so that the answer comes with the state.

:class:`EstopFlag` is not a queue: the web side bumps a counter (one writer, the web's
thread), the loop compares it with the count it has seen at the start of every period and
before every command, so an E-STOP overtakes every command that arrived after it and none
that arrived before. A request also wakes the loop from its wait for the next period
(:meth:`EstopFlag.wait`): the stop is applied and published at once, not at the next
deadline, up to a period later.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Generic, TypeVar

from .refusals import Busy

__all__ = ["CommandQueue", "EstopFlag", "Command"]

T = TypeVar("T")
Target = TypeVar("Target")


@dataclass(slots=True)
class Command(Generic[Target]):
    apply: Callable[[Target], Any]
    future: asyncio.Future[Any]
    web_loop: asyncio.AbstractEventLoop
    submitted: float  # monotonic

    def resolve(self, ok: bool, value: Any) -> None:
        def deliver() -> None:
            if self.future.done():  # the request went away (client disconnected): nobody to tell
                return
            if ok:
                self.future.set_result(value)
            else:
                self.future.set_exception(value)

        self.web_loop.call_soon_threadsafe(deliver)


class EstopFlag:
    """Set by any requester without waiting on the loop; taken by the loop every period.

    Requests come from more than one thread (the web's event loop, the MAVLink endpoint's):
    they serialise on a lock of their own, held for two stores, so no increment is lost. The
    loop never takes that lock: it reads the count, then the time.
    """

    def __init__(self) -> None:
        self._requested = 0
        self._seen = 0
        self._received_at = 0.0
        self._writers = threading.Lock()
        self._wake = threading.Event()

    def request(self, received_at: float) -> int:
        """Ask for an E-STOP; returns its ticket (the loop's :attr:`seen` reaches it once it is applied)."""
        with self._writers:
            self._received_at = received_at
            self._requested += 1  # after the time: the loop reads the count first
            ticket = self._requested
        self._wake.set()
        return ticket

    def wait(self, timeout_s: float) -> bool:
        """Block up to ``timeout_s`` [s] (the interpreter lock released) or until an E-STOP is pending.

        Returns True if one is pending. Cleared before the check, so a request that comes in
        between is not missed: it sets the event again and the wait returns at once.
        """
        self._wake.clear()
        if self.pending:
            return True
        self._wake.wait(timeout_s)
        return self.pending

    @property
    def seen(self) -> int:
        """The tickets up to this one are applied (or being applied in the current period)."""
        return self._seen

    @property
    def pending(self) -> bool:
        """An E-STOP was requested that the loop has not taken yet (reads only: the loop's wait checks it)."""
        return self._requested != self._seen

    def take(self, *, before: float | None = None) -> float | None:
        """The receipt time of an unseen request (made before ``before``, if given), and it is seen."""
        requested = self._requested
        if requested == self._seen:
            return None
        received = self._received_at
        if before is not None and received > before:
            return None
        self._seen = requested
        return received


class CommandQueue(Generic[Target]):
    def __init__(self, maxsize: int, *, clock: Callable[[], float] = time.monotonic) -> None:
        self.maxsize = maxsize
        self._clock = clock
        self._queue: deque[Command[Target]] = deque()
        self._answers: list[tuple[Command[Target], bool, Any]] = []
        self.applied = 0
        self.refused_busy = 0

    def __len__(self) -> int:
        return len(self._queue)

    def submit(self, apply: Callable[[Target], T]) -> asyncio.Future[T]:
        """Queue ``apply(target)`` for the next period (web side); 503 when the queue is full."""
        if len(self._queue) >= self.maxsize:
            self.refused_busy += 1
            raise Busy(f"{self.maxsize} commands are already waiting for the control loop: try again")
        loop = asyncio.get_running_loop()
        future: asyncio.Future[T] = loop.create_future()
        self._queue.append(Command(apply, future, loop, self._clock()))
        return future

    def run_pending(self, target: Target, estop: EstopFlag, on_estop: Callable[[float], None]) -> None:
        """Apply every waiting command (loop side); an e-stop received before a command goes first.

        The answers wait for :meth:`answer`, which the loop calls once the period that followed
        the commands is published: a client that reads the state after its answer then reads
        the state its command made (read your writes).
        """
        for _ in range(len(self._queue)):
            cmd = self._queue.popleft()
            received = estop.take(before=cmd.submitted)
            if received is not None:
                on_estop(received)
            try:
                result = cmd.apply(target)
            except Exception as exc:  # a refusal (422, 409...): the web side turns it into the answer
                self._answers.append((cmd, False, exc))
            else:
                self._answers.append((cmd, True, result))
            self.applied += 1

    def answer(self) -> None:
        """Send the answers of the commands applied since the last call (loop side, never waits)."""
        answers, self._answers = self._answers, []
        for cmd, ok, value in answers:
            cmd.resolve(ok, value)

    def fail_all(self, exc: Exception) -> None:
        """The loop is gone: every waiting command fails with ``exc`` (applied ones get their answers)."""
        self.answer()
        while self._queue:
            self._queue.popleft().resolve(False, exc)
