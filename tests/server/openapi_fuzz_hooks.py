"""Schemathesis hooks for ``test_openapi_fuzz.py`` (loaded by ``st run`` through SCHEMATHESIS_HOOKS).

Every case is sent with the pilot token. Around each case the hooks take the **state
snapshot** (the mode and armed state, the held targets, the active controller and every
controller's current gains, the stored plans' ids) and the custom check
``refusal_changes_nothing`` fails a refused case (4xx) whose snapshot after differs from
the one before. Between cases they keep the run meaningful:

- a lease taken by a case is released before the next case that is not about the lease
  (else every command would be 409 ``lease_required`` for 30 s);
- an accepted pilot input is followed by a neutral one (in auto the stick moves the held
  setpoint, which would change the snapshot under the next case);
- the vehicle may stay e-stopped, disarmed, surfacing or flying a plan for ``RESTORE_AFTER``
  cases (so that refusals in those states are exercised too), then it is brought back to
  armed, not latched and not flying (``PUT /api/mode {"active": "manual"}`` re-arms after
  an e-stop), so that most of the run happens where commands can be accepted.

Each case's status code is appended to ``ACROV_FUZZ_LOG`` (one ``METHOD PATH STATUS`` line).
"""

from __future__ import annotations

import os
import time
from typing import Any

import requests
import schemathesis

URL = os.environ["ACROV_FUZZ_URL"].rstrip("/")
TOKEN = os.environ["ACROV_FUZZ_TOKEN"]
LOG = os.environ.get("ACROV_FUZZ_LOG")
#: Cases a non-baseline state (latched, disarmed, surfacing, flying) is kept before it is undone.
RESTORE_AFTER = 3
_AUTH = {"Authorization": f"Bearer {TOKEN}"}

_http = requests.Session()
_http.headers.update(_AUTH)
_before: dict[str, dict[str, Any]] = {}   # case id -> snapshot before it was sent
_after: dict[str, dict[str, Any]] = {}    # case id -> snapshot after its answer
_state = {"lease_touched": False, "stick_moved": False, "odd_cases": 0}


def _get(path: str) -> Any:
    r = _http.get(URL + path, timeout=30)
    r.raise_for_status()
    return r.json()


def _send(method: str, path: str, body: Any = None, headers: dict[str, str] | None = None) -> requests.Response:
    return _http.request(method, URL + path, json=body, headers=headers, timeout=30)


def _fresh_period() -> dict[str, Any]:
    """The latest frame once two more periods have run (whatever was applied before is published)."""
    seq = _get("/api/state")["seq"]
    deadline = time.monotonic() + 10.0
    while True:
        frame = _get("/api/state")
        if frame["seq"] >= seq + 2 or time.monotonic() > deadline:
            return frame
        time.sleep(0.002)


def snapshot() -> dict[str, Any]:
    """What a refused request must leave as it is (the vehicle's own time-varying values are not in it)."""
    frame = _fresh_period()
    mode = _get("/api/mode")
    controllers = _get("/api/controllers")
    trajectories = _get("/api/trajectories")
    ref = frame["reference"]
    targets: Any = (ref["target_depth_m"], ref["target_pitch_rad"])
    progress = frame["trajectory"]
    if mode["active"] == "trajectory" and progress is not None and progress["phase"] != "transition":
        targets = ("the plan's reference", progress["id"])  # moves with the plan, by design
    elif mode["active"] == "surface":
        targets = "surfacing"  # the depth target is the surface until it is reached, then none
    return {
        "mode": {k: mode[k] for k in ("active", "auto_depth", "auto_pitch", "armed")},
        "targets": targets,
        "controller": frame["controller"],
        "active_controller": controllers["active"],
        "gains": {c["name"]: c["current"] for c in controllers["controllers"]},
        "trajectories": sorted(t["id"] for t in trajectories),
    }


def _release_lease() -> None:
    if _get("/api/lease") is None:
        return
    held = _send("POST", "/api/lease", {"client": "fuzz-hooks", "force": True})
    assert held.status_code == 201, held.text
    released = _send("DELETE", "/api/lease", headers={"X-Lease": held.json()["lease_id"]})
    assert released.status_code == 200, released.text


def _restore(mode: dict[str, Any]) -> None:
    """Back to armed, not latched, not flying and not surfacing."""
    if mode["active"] == "trajectory":
        _send("POST", "/api/trajectories/stop")
    if mode["active"] in ("estop", "surface"):
        _send("PUT", "/api/mode", {"active": "manual"})  # also the re-arm after an e-stop
    if not _get("/api/mode")["armed"]:
        _send("POST", "/api/manual", {})
        r = _send("POST", "/api/arm")
        assert r.status_code == 200, r.text


def _prepare(case: schemathesis.Case) -> None:
    if _state["lease_touched"] and not case.operation.path.startswith("/api/lease"):
        _release_lease()
        _state["lease_touched"] = False
    if _state["stick_moved"]:
        _send("POST", "/api/manual", {})
        _state["stick_moved"] = False
    mode = _get("/api/mode")
    if mode["active"] in ("estop", "trajectory", "surface") or not mode["armed"]:
        _state["odd_cases"] += 1
        if _state["odd_cases"] > RESTORE_AFTER:
            _restore(mode)
            _state["odd_cases"] = 0
    else:
        _state["odd_cases"] = 0


@schemathesis.hook
def before_call(context: Any, case: schemathesis.Case, kwargs: dict[str, Any]) -> None:
    if case.headers is None:
        case.headers = {}
    case.headers.update(_AUTH)  # every case carries the token
    _prepare(case)
    _before[case.id] = snapshot()


@schemathesis.hook
def after_call(context: Any, case: schemathesis.Case, response: Any) -> None:
    _after[case.id] = snapshot()
    path = case.operation.path
    if path.startswith("/api/lease"):
        _state["lease_touched"] = True
    if path == "/api/manual" and response.status_code == 200:
        _state["stick_moved"] = True
    if LOG:
        with open(LOG, "a") as fh:
            fh.write(f"{case.method.upper()} {path} {response.status_code}\n")


@schemathesis.check
def refusal_changes_nothing(ctx: Any, response: Any, case: schemathesis.Case) -> bool | None:
    """A refused request (4xx) leaves the state snapshot as it was."""
    before, after = _before.get(case.id), _after.get(case.id)
    if not 400 <= response.status_code < 500 or before is None or after is None:
        return None
    changed = {k: (before[k], after[k]) for k in before if before[k] != after[k]}
    if changed:
        raise AssertionError(f"refused with {response.status_code} but the state changed: "
                             + "; ".join(f"{k}: {a!r} -> {b!r}" for k, (a, b) in changed.items()))
    return True
