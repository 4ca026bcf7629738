"""Live servers on loopback (free ports) for the end-to-end tests; stopped and checked at the end."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator

import pytest

from acrov_client import AcrovClient
from acrov_server.settings import Settings
from acrov_server.testing import LiveServer

TOKEN = "test-token-0123456789"


def settings_for(root: Path, **overrides: Any) -> Settings:
    base: dict[str, Any] = dict(host="127.0.0.1", port=0, viser_port=0, time_scale=20.0, data_dir=root,
                                token=TOKEN, frontend_dir=root / "no-frontend")
    base.update(overrides)
    return Settings(**base)


@pytest.fixture
def make_server(tmp_path: Path) -> Iterator[Callable[..., LiveServer]]:
    started: list[LiveServer] = []

    def make(**overrides: Any) -> LiveServer:
        server = LiveServer(settings_for(tmp_path, **overrides)).start()
        started.append(server)
        return server

    logging.getLogger("acrov.server").setLevel(logging.ERROR)
    yield make
    for server in started:
        server.stop()
        assert not server.thread.is_alive()


@pytest.fixture(scope="module")
def shared(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """One server for the tests that reset the vehicle first (saves start-ups)."""
    logging.getLogger("acrov.server").setLevel(logging.ERROR)
    server = LiveServer(settings_for(tmp_path_factory.mktemp("shared"))).start()
    yield server
    server.stop()


@pytest.fixture
def client(shared: LiveServer) -> Iterator[AcrovClient]:
    with AcrovClient(shared.url, token=TOKEN) as c:
        c.reset_sim(seed=1)
        yield c


def wait_for(client: AcrovClient, predicate: Callable[[dict[str, Any]], bool], *, timeout_s: float = 20.0,
             rate: float = 50.0) -> dict[str, Any]:
    """The first telemetry frame satisfying ``predicate`` (fails after ``timeout_s`` of wall time)."""
    deadline = time.monotonic() + timeout_s
    for frame in client.telemetry(rate=rate):
        if predicate(frame):
            return frame
        if time.monotonic() > deadline:
            break
    raise AssertionError(f"no frame satisfied the condition within {timeout_s} s")


def live_threads() -> set[str]:
    return {t.name for t in threading.enumerate()}
