"""POST /api/runs/{id}/retune's refusals: the token, an unknown run, a controller it does not design, and a
recording with nothing to identify (the retune itself, on a pool dive, is the browser test's)."""

from __future__ import annotations

import httpx
import pytest

from acrov_server.testing import LiveServer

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
        # Two seconds of a held vehicle: no free decay, step or hold to identify from, said in one line.
        short = http.post(url, headers=auth)
        assert short.status_code == 422 and short.json()["code"] == "invalid_input", short.text
        (problem,) = short.json()["detail"]
        assert problem["msg"].startswith(f"run {run['id']}: no usable segment (free decay, thrust step or hold")
        assert str(shared.runtime.settings.recordings_path) not in short.text
        assert http.get("/api/controllers").json() == gains  # nothing applied, whatever the answer
