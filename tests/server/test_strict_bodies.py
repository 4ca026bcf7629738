"""Issue 27: every JSON body is strict: a string or a bool is no number, a number no bool (and nothing changes)."""

from __future__ import annotations

from typing import Any

import httpx
import pytest

from acrov_client import AcrovClient
from acrov_server.testing import LiveServer

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
POINT = {"t_s": 0.0, "depth_m": 0.5, "pitch_rad": 0.0}

CASES = [
    ("PUT", "/api/setpoint", {"depth_m": "0.5"}),
    ("PUT", "/api/setpoint", {"depth_m": True}),
    ("POST", "/api/manual", {"heave": "0.1"}),
    ("PUT", "/api/mode", {"auto_depth": "true"}),
    ("PUT", "/api/mode", {"auto_depth": 1}),
    ("POST", "/api/trajectories", {"name": "s", "points": [{**POINT, "depth_m": "0.5"}]}),
    ("POST", "/api/trajectories", {"name": "s", "points": [{**POINT, "t_s": True}]}),
    ("POST", "/api/trajectories", {"name": 5, "points": [POINT]}),
    ("POST", "/api/trajectories/dam-scan", {"top_m": "0.2"}),
    ("POST", "/api/sim/reset", {"seed": "1"}),
    ("POST", "/api/sim/reset", {"seed": 1.5}),
    ("POST", "/api/sim/reset", {"seed": True}),
    ("POST", "/api/lease", {"client": 5}),
]


@pytest.mark.parametrize(("method", "path", "body"), CASES, ids=[f"{m} {p} {b}" for m, p, b in CASES])
def test_a_loose_type_is_refused_with_422(shared: LiveServer, method: str, path: str, body: dict[str, Any]) -> None:
    base = shared.url
    before = httpx.get(f"{base}/api/trajectories").json()
    answer = httpx.request(method, f"{base}{path}", json=body, headers=AUTH, timeout=60)
    assert answer.status_code == 422, answer.text
    assert answer.json()["code"] == "invalid_input"
    assert httpx.get(f"{base}/api/trajectories").json() == before


@pytest.mark.parametrize("value", ["5", True])
def test_a_loose_gain_is_refused_by_its_check_naming_the_gain(shared: LiveServer, value: object) -> None:
    base = shared.url
    client = AcrovClient(base, token=TOKEN)
    before = client.controllers().model_dump()
    verdict = httpx.post(f"{base}/api/controller/gains/validate", json={"depth_kp": value}).json()
    assert verdict["ok"] is False and any("depth_kp" in e for e in verdict["errors"])
    patched = httpx.patch(f"{base}/api/controller/gains", json={"depth_kp": value}, headers=AUTH)
    assert patched.status_code == 422 and patched.json()["code"] == "gains_refused"
    assert client.controllers().model_dump() == before
