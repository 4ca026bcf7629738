"""Waiting for a condition in a test: the one hang guard the tests share.

What a test asserts is the condition (a count, an order, a state); the guard only ends a test
whose condition never comes (a hung thread, a dead peer) with what it was waiting for, instead
of hanging the suite. It is not a duration being measured: timings are the benchmarks'.
"""

from __future__ import annotations

import time
from typing import Callable

import pytest

__all__ = ["until"]


def until(condition: Callable[[], bool], what: str | Callable[[], str], *, guard_s: float = 20.0,
          pause: Callable[[], None] = lambda: time.sleep(0.01)) -> None:
    """Return once ``condition()`` is true; fail with ``what`` if it is not within ``guard_s`` [s] of wall time.

    ``pause`` runs between tries (a browser test passes ``page.wait_for_timeout`` so that the
    page's requests keep flowing through the test's route handlers).
    """
    give_up = time.monotonic() + guard_s
    while not condition():
        if time.monotonic() > give_up:
            pytest.fail(what() if callable(what) else what, pytrace=False)
        pause()
