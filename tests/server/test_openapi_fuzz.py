"""Schemathesis over the whole OpenAPI document (GET /openapi.json) of a live server on loopback.

``st run`` (schemathesis' CLI, the settings in ``openapi_fuzz.toml``, the hooks and the custom
check in ``openapi_fuzz_hooks.py``) sends seeded, derandomised cases to every operation with
the pilot token and checks: no 5xx, answers that conform to the schema (status code, content
type, body), and that every refused request (4xx) leaves the state snapshot unchanged. Any
schemathesis warning fails it too (``warnings.fail-on``): a schema looser than the validation,
an unresolvable reference, missing test data. The WebSocket is not in the document.
"""

from __future__ import annotations

import collections
import json
import logging
import os
import re
import subprocess
import sys
import urllib.request
from pathlib import Path
from typing import Any, Iterator

import pytest

from acrov_server.testing import LiveServer

from .conftest import TOKEN, settings_for

pytestmark = pytest.mark.e2e

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    logging.getLogger("acrov.server").setLevel(logging.ERROR)
    # Time 5x faster, not the suite's usual 20x: at 20x the server records four times the frames
    # a second, so its recordings (which GET /api/runs/... parse) grow as fast and every case
    # waited on a busier server (919 cases: 99 s at 20x, 74 s at 5x).
    with LiveServer(settings_for(tmp_path_factory.mktemp("fuzz"), time_scale=5.0)) as live:
        yield live


#: Routes that are 404 for every identifier on this server (no camera, no finished run): tests/server/media.
ONLY_AFTER_A_FLIGHT = {"GET /api/runs/{run_id}/video/frame.jpg", "GET /api/runs/{run_id}/video/{name}",
                  "GET /api/runs/{run_id}/marks/{mark_id}.jpg", "GET /api/runs/{run_id}/report/{name}",
                  # Advice holds only while a flight shows its evidence (a payload, an oscillation...): the
                  # fuzzing's vehicle never does, so every valid code is a 404 "no such advice now".
                  "POST /api/advice/{code}/dismiss",
                  # A run's retune is read only after a POST started one (its GET is 404 before).
                  "GET /api/runs/{run_id}/retune"}


def test_openapi_fuzz(server: LiveServer, tmp_path: Path) -> None:
    with urllib.request.urlopen(f"{server.url}/openapi.json") as answer:
        document = json.load(answer)
    operations = {f"{m.upper()} {p}" for p, ops in document["paths"].items() for m in ops}
    assert not any(p.startswith("/ws") for p in document["paths"])  # the WebSocket is not fuzzed

    log = tmp_path / "cases.log"
    env = {**os.environ, "SCHEMATHESIS_HOOKS": str(HERE / "openapi_fuzz_hooks.py"), "ACROV_FUZZ_URL": server.url,
           "ACROV_FUZZ_TOKEN": TOKEN, "ACROV_FUZZ_LOG": str(log), "NO_COLOR": "1"}
    run = subprocess.run(
        [sys.executable, "-m", "schemathesis.cli", "--config-file", str(HERE / "openapi_fuzz.toml"), "run",
         f"{server.url}/openapi.json", "--no-color"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    output = run.stdout + run.stderr
    assert run.returncode == 0, output[-20000:]
    # The one warning that does not fail the run (openapi_fuzz.toml): only the media's routes may have it.
    warned = [w for w in re.findall(r"^\s*⚠️ (.*)$", output, re.M)]
    assert all(w.startswith("Missing test data") for w in warned), output[-20000:]
    missing = set(re.findall(r"^\s+- ((?:GET|POST|PUT|PATCH|DELETE) \S+)$", output, re.M))
    assert missing <= ONLY_AFTER_A_FLIGHT, (missing - ONLY_AFTER_A_FLIGHT, output[-20000:])
    counted = re.search(r"Missing test data: (\d+) operations? repeatedly", output)
    assert len(missing) == (int(counted.group(1)) if counted else 0), output[-20000:]  # every one named was read

    lines = log.read_text().splitlines()
    cases = [line.split()[:4] for line in lines if line[:1] != " " and line != "refusal-checked"]
    statuses = collections.Counter(int(status) for _method, _path, status, _free in cases)
    tested = {f"{method} {path}" for method, path, _status, _free in cases}
    summary = re.findall(r"^ *(\d+ generated.*)$", output, re.M)
    print(f"\n{len(cases)} cases ({', '.join(summary)}): "
          + ", ".join(f"{code}: {n}" for code, n in sorted(statuses.items())))
    assert operations <= tested, operations - tested
    assert not [code for code in statuses if code >= 500]
    accepted = sum(n for code, n in statuses.items() if 200 <= code < 300)
    refused = sum(n for code, n in statuses.items() if 400 <= code < 500)
    assert len(cases) >= 20 * len(operations)
    assert accepted >= 0.25 * len(cases), statuses  # the run is not only refusals
    assert lines.count("refusal-checked") >= refused > 0  # the custom check compared every refusal
    free = sum(int(f) for *_rest, f in cases)
    assert free >= 0.6 * len(cases)  # most cases were sent armed, not latched, with no lease held


def test_the_snapshot_sees_what_commands_change(server: LiveServer) -> None:
    """The custom check is not vacuous: each part of the snapshot changes with the command that changes it,
    and none with a refusal."""
    from . import openapi_fuzz_hooks as hooks

    hooks.configure(server.url, TOKEN)
    hooks.restore(hooks.snapshot())  # whatever the fuzzing left
    # The snapshot takes the mode from the frame: it is the one /api/mode answers.
    assert hooks._get("/api/state")["mode"] == hooks._get("/api/mode")
    reset = hooks._send("POST", "/api/sim/reset", {"controller": "pid", "default_gains": True})
    assert reset.status_code == 200, reset.text
    steps = [("PUT", "/api/setpoint", {"depth_m": 9.0}, 422, set()),
             ("PUT", "/api/setpoint", {"depth_m": 0.3}, 200, {"mode", "targets"}),
             ("PATCH", "/api/controller/gains", {"depth_kp": 5.0}, 200, {"gains"}),
             ("PUT", "/api/controller", {"name": "nasf"}, 200, {"controller", "active_controller"}),
             ("POST", "/api/trajectories/dam-scan", {"top_m": 0.2, "bottom_m": 0.6}, 201, {"trajectories"}),
             ("POST", "/api/sim/events", {"kind": "depth_fault", "delay_s": 600}, 200, {"sensor_faults"}),
             ("DELETE", "/api/sim/faults", None, 200, {"sensor_faults"}),
             ("POST", "/api/lease", {"client": "snapshot-test"}, 201, {"lease"}),
             ("POST", "/api/estop", None, 200, {"mode"})]
    for method, path, body, status, parts in steps:
        before = hooks.snapshot()
        answer = hooks._send(method, path, body)
        assert answer.status_code == status, answer.text
        changed = set(hooks.changes(before, hooks.snapshot()))
        assert parts <= changed and (parts or not changed), (method, path, changed)
    hooks.restore(hooks.snapshot())
    assert hooks.free(hooks.snapshot())


def test_only_the_vehicles_own_failsafes_excuse_a_refusals_change() -> None:
    """A refused case whose snapshots differ is excused only by a failsafe raised meanwhile, or by one that ends
    by the vehicle's dynamics (sustained saturation), and only for what failsafes change."""
    from . import openapi_fuzz_hooks as hooks

    base = {"mode": {"active": "auto", "armed": True}, "targets": [0.3, 0.0], "gains": {"pid": {"depth_kp": 1.0}},
            "lease": None, "failsafes": []}

    def after(**changed: Any) -> dict[str, Any]:
        return {**base, **changed}

    saturated = after(failsafes=["saturation_sustained"])
    assert hooks.by_a_failsafe(base, after(failsafes=["leak"], mode={"active": "surface", "armed": True}))
    assert hooks.by_a_failsafe(saturated, base)  # ended by itself (a fuzz run's 422 during the end of one)
    assert not hooks.by_a_failsafe(after(failsafes=["heartbeat_lost"]), base)  # a heartbeat ends it: a request
    assert not hooks.by_a_failsafe(base, after(failsafes=["leak"], gains={"pid": {"depth_kp": 2.0}}))  # not a failsafe's
    assert not hooks.by_a_failsafe(base, after(targets=[0.5, 0.0]))  # nothing raised: the request's
