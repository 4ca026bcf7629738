"""POST /api/runs/{id}/retune starts a retune job, GET reads it: the token, an unknown run, a controller it does
not design, and a recording with nothing to identify (the retune itself, on a pool dive, is the browser test's)."""

from __future__ import annotations

import time
from typing import Any

import httpx
import pytest

from acrov_server.testing import LiveServer

from ..waiting import until
from .conftest import TOKEN, wait_for
from acrov_client import AcrovClient


@pytest.mark.e2e
def test_retune_refuses_clearly_and_changes_nothing(shared: LiveServer) -> None:
    with AcrovClient(shared.url, token=TOKEN) as client:
        client.reset_sim(seed=1)
        wait_for(client, lambda f: f["t"] > 2.0)
    auth = {"Authorization": f"Bearer {TOKEN}"}
    with httpx.Client(base_url=shared.url, timeout=60.0) as http:
        run = next(r for r in http.get("/api/runs").json() if r["active"])
        gains = http.get("/api/controllers").json()
        url = f"/api/runs/{run['id']}/retune"
        assert http.post(url).status_code == 401  # seconds of worker time: the pilot's
        missing = http.post("/api/runs/no-such-run/retune", headers=auth)
        assert missing.status_code == 404 and "GET /api/runs lists them" in missing.text
        nasf = http.post(url, params={"controller": "nasf"}, headers=auth)
        assert nasf.status_code == 422 and "l1_ext_sat" in nasf.text, nasf.text
        assert http.get(url).status_code == 404  # none started yet: the GET says how to start one
        # Two seconds of a held vehicle: no free decay, step or hold to identify from, said in one line.
        started = http.post(url, headers=auth)
        assert started.status_code == 202 and started.json()["state"] == "running", started.text
        assert started.json()["controller"] == "pid"  # the one the run flew
        job: dict[str, Any] = {}

        def finished() -> bool:
            job.update(http.get(url).json())
            return job["state"] != "running"

        until(finished, "the retune job to finish", guard_s=120.0, pause=lambda: time.sleep(0.2))
        assert job["state"] == "refused" and job["result"] is None, job
        (problem,) = job["problems"]
        assert problem.startswith(f"run {run['id']}: no usable segment (free decay, thrust step or hold")
        assert str(shared.runtime.settings.recordings_path) not in str(job)
        assert http.get("/api/controllers").json() == gains  # nothing applied, whatever the answer
