"""The server's threads' scheduling priority (the loop's own is :func:`acrov_server.control.loop._raise_priority`'s).

Why it matters: the loop's thread needs the interpreter lock each period, and it can only get
it from a thread that the OS runs (docs/server.md, "The other doors", finding 4).
"""

from __future__ import annotations

import logging
import os
import threading
from typing import Callable, TypeVar

__all__ = ["SERVER_NICE", "raise_server_priority", "at_default_priority"]

log = logging.getLogger("acrov.server")

T = TypeVar("T")

#: Niceness of every thread of ``acrov serve`` but the loop's (:func:`raise_server_priority`).
SERVER_NICE = -10


def raise_server_priority() -> int | None:
    """Run the calling thread, and every thread it starts from now on, at :data:`SERVER_NICE`.

    The loop's thread needs the interpreter lock each period. A thread that holds it at the
    default priority is preempted by any busy process on the machine, and the loop, real-time
    or not, then waits until that thread is scheduled again (measured on 2 cores: one process
    spinning delayed the loop's period by up to 68 ms; with the server's threads at -10, by
    under 8 ms: docs/server.md, "The other doors", finding 4). Linux threads inherit the
    niceness of the thread that starts them, so ``acrov serve`` calls this before it starts any.
    Needs CAP_SYS_NICE; without it the threads keep the default. Returns the niceness set, or None.
    """
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), SERVER_NICE)
    except (OSError, AttributeError):
        log.info("server threads at the default priority (raising it needs CAP_SYS_NICE)")
        return None
    return SERVER_NICE


def at_default_priority(start: Callable[[], T]) -> T:
    """``start()`` on a thread at niceness 0, so that the threads it spawns inherit 0.

    For native libraries that serve on threads of their own which never take the interpreter
    lock (the Foxglove SDK's): a client flood keeps them busy, and at the server's raised
    priority (:func:`raise_server_priority`) they would take the CPU from the threads that
    hold the lock the control loop waits for. Raises what ``start`` raised.
    """
    out: list[T] = []
    failed: list[BaseException] = []

    def run() -> None:
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 0)
        except (OSError, AttributeError):
            pass
        try:
            out.append(start())
        except BaseException as exc:  # noqa: BLE001 - raised again in the caller's thread
            failed.append(exc)

    thread = threading.Thread(target=run, name="acrov-default-priority")
    thread.start()
    thread.join()
    if failed:
        raise failed[0]
    return out[0]
