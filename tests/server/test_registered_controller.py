"""A controller registered in code (``registry.register``) is the server's too: listed, flown, and
its gain edits checked in the server's worker processes, which were not told of it at their start."""

from __future__ import annotations

from typing import Iterator

import pytest

from acrov_client import AcrovClient
from acrov_core.controllers.registry import register, unregister
from acrov_core.errors import UserError
from acrov_server.testing import LiveServer
from acrov_server.jobs.work import sendable_controller

from ..core.controllers.test_toy_controller import ToyP
from .conftest import TOKEN, settings_for


@pytest.fixture
def served(tmp_path) -> Iterator[LiveServer]:
    register(ToyP)
    try:
        live = LiveServer(settings_for(tmp_path, record=False)).start()
        yield live
        live.stop()
    finally:
        unregister(ToyP.name)


def test_a_registered_controller_is_listed_flown_and_its_gain_edits_checked(served: LiveServer) -> None:
    with AcrovClient(served.url, token=TOKEN) as rest:
        assert "toy_p" in [c.name for c in rest.controllers().controllers]
        rest.request("PUT", "/api/controller", json={"name": "toy_p"})
        frame = rest.state()
        assert frame["controller"] == "toy_p" and "toy_depth_error_m" in frame["estimates"], frame  # it flies
        ok = rest.request("POST", "/api/controller/gains/validate", json={"depth_kp": 9.0}).json()
        assert ok["ok"] is True and ok["validator"] == "acrov_core.analysis.validation", ok  # its linearisation
        out_of_range = rest.http.post("/api/controller/gains/validate", json={"depth_kp": -1.0})
        assert "depth_kp" in out_of_range.text and out_of_range.status_code in (200, 422), out_of_range.text
        rest.request("PATCH", "/api/controller/gains", json={"depth_kp": 9.0})
        assert next(c for c in rest.controllers().controllers if c.name == "toy_p").current["depth_kp"] == 9.0


def test_a_class_the_workers_could_not_import_is_refused_with_the_reason() -> None:
    class Local(ToyP):  # defined in a function: no module path leads to it
        name = "toy_local"

    register(Local)
    try:
        with pytest.raises(UserError, match="toy_local.*cannot reach the gain-check worker processes"):
            sendable_controller("toy_local")
        assert sendable_controller("pid").__name__ == "PIDController"
    finally:
        unregister("toy_local")
