"""Issue 29: every refusal the API gives reads, in the console, in the pilot's words and units: a sweep of bad
input to every operation of the OpenAPI document, each error body through the console's own sentence code
(frontend/js/sentences.js and api.js's pilotText), none with a raw field path or pydantic's wording."""

from __future__ import annotations

import re
from typing import Any

import pytest

from .conftest import ServerProcess
from .test_console_validity import open_console

pytestmark = pytest.mark.browser

#: Operations a sweep must not send anything to (they stop the server or its recording).
SKIP = re.compile(r"shutdown|restart|/ws/")
RAW = [re.compile(r"\w+\[\d+\]\.\w+"), re.compile(r"\b\w+\.\d+\.\w+\b"),
       re.compile(r"\b[a-z]+(?:_[a-z]+)*_(?:m|rad|mps|radps|nm)\b"),
       re.compile(r"Input should be|Value error|Field required|Extra inputs")]


def bad_bodies(schema: dict[str, Any], spec: dict[str, Any]) -> list[Any]:
    if "$ref" in schema:
        schema = spec["components"]["schemas"][schema["$ref"].split("/")[-1]]
    props = schema.get("properties", {})
    out: list[Any] = [{"not_a_field": 1}, [1, 2], "text"]
    for k in props:
        values: tuple[Any, ...] = ("x", -1e9, 1e9, None, [], {})
        for v in values:
            out.append({k: v})
    if "points" in props:
        out.append({"name": "p", "points": [{"t_s": 0, "depth_m": 0.1, "pitch_rad": 0},
                                            {"t_s": 1, "depth_m": -3, "pitch_rad": 0},
                                            {"t_s": 0.5, "depth_m": 0.2, "pitch_rad": 9}]})
    return out


def test_no_refusal_shows_a_raw_field_path(page, fresh: ServerProcess, openapi: dict[str, Any]) -> None:
    bodies: list[dict[str, Any]] = []
    with fresh.api() as api:
        lease = api.post("/api/lease", json={"client": "sweep", "force": True}).json()["lease_id"]
        for path, ops in openapi["paths"].items():
            if SKIP.search(path):
                continue
            for method, op in ops.items():
                req = op.get("requestBody", {}).get("content", {}).get("application/json")
                url = re.sub(r"\{[^}]+\}", "no-such-id", path)
                tries = bad_bodies(req["schema"], openapi) if req else [None]
                for body in tries:
                    r = api.request(method.upper(), url, json=body, headers={"X-Lease": lease})
                    if 400 <= r.status_code < 500:
                        bodies.append({"where": f"{method.upper()} {path}", "status": r.status_code, "body": r.json()})
        # Without the lease and without the token: the lease and auth refusals too.
        api.post("/api/lease", json={"client": "other", "force": True})
        for where in ("/api/arm", "/api/mode"):
            r = api.request("POST" if where == "/api/arm" else "PUT", where, json={})
            bodies.append({"where": where, "status": r.status_code, "body": r.json()})
    import httpx
    r = httpx.put(f"{fresh.url}/api/mode", json={}, headers={"Authorization": "Bearer wrong-token-0000000"})
    bodies.append({"where": "PUT /api/mode (bad token)", "status": r.status_code, "body": r.json()})
    assert len(bodies) > 100, len(bodies)
    assert any(b["status"] == 422 for b in bodies) and any(b["status"] == 409 for b in bodies)
    open_console(page, fresh)
    said = page.evaluate("""async (bodies) => {
      const s = await import('/js/sentences.js');
      const a = await import('/js/api.js');
      return bodies.map((b) => {
        const text = s.refusalText(b.body, b.status);
        return { where: b.where, text: a.pilotText(b.body.code ?? null, text, {}) ?? text };
      });
    }""", bodies)
    bad = [(s["where"], s["text"]) for s in said if any(p.search(s["text"]) for p in RAW)]
    assert not bad, bad[:15]
    assert all(s["text"].strip() for s in said)


def test_a_plans_warnings_are_in_the_consoles_units(page, fresh: ServerProcess) -> None:
    """The thesis profile's saturation warning gives the reference's state: in cm and cm/s on this console."""
    from .test_console import WAIT_MS, wait_until

    open_console(page, fresh)
    page.get_by_test_id("trajectory-selected").filter(has_text="thesis profile").wait_for(timeout=WAIT_MS)
    wait_until(page, "() => document.querySelector('[data-testid=trajectory-status]').textContent.includes('Warning')")
    status = page.get_by_test_id("trajectory-status").inner_text()
    assert re.search(r"depth \d+(\.\d)? cm, depth rate [+-]?\d+(\.\d)? cm/s, depth acceleration [+-]?\d+(\.\d)? cm/s²",
                     status), status
    assert not re.search(r"\d m\b|m/s", status.replace("cm/s", "")), status
