"""Schemathesis hooks for ``test_openapi_fuzz.py`` (``st run`` loads them from SCHEMATHESIS_HOOKS).

Every case is sent with the pilot token. Around each case the hooks take the **state
snapshot** (the mode and armed state, the held targets, the active controller and every
controller's current gains, the stored plans' ids, who holds the lease), and the custom check
``refusal_changes_nothing`` fails a refused case (4xx) whose snapshot after its answer differs
from the one before it. The vehicle's own time-varying values (depth, ``t``, ``seq``) are not
in it, nor is what moves by design: a plan's reference while it runs, the surface target.

Between cases the hooks keep the run meaningful. A case may leave the vehicle e-stopped,
disarmed, surfacing, flying a plan, or a lease held (then every command is 409
``lease_required``): it stays so for ``RESTORE_AFTER`` cases, so that refusals in those states
are fuzzed too, then the hooks undo it (release the lease, stop the plan, re-arm with
``PUT /api/mode {"active": "manual"}``, arm), so that most of the run happens armed, not
latched and without a lease, where commands can be accepted. An accepted stick input is
followed by a neutral one (in auto the stick moves the held setpoint).

Each case appends ``METHOD PATH STATUS FREE PHASE MODE MS`` to ``ACROV_FUZZ_LOG`` (FREE: 1 when
it was sent armed, not latched, not flying, not surfacing and with no lease held; MODE: positive
or negative; MS: its wall time with the hooks' reads), and each refusal the check compared
appends ``refusal-checked``.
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
#: Cases a state that refuses most commands is kept before the hooks undo it.
RESTORE_AFTER = 3
#: Sent on every case. ``Connection: close``: the server's keep-alive answers wait ~40 ms for the
#: client's delayed ACK (its listening socket has no TCP_NODELAY), a new connection does not.
HEADERS = {"Authorization": f"Bearer {TOKEN}", "Connection": "close"}

_http = requests.Session()
_http.headers.update(HEADERS)
_snapshots: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {}  # case id -> (before, after)
_run: dict[str, Any] = {"last": None, "lease_taken": False, "stick_moved": False, "odd_cases": 0}


def _get(path: str) -> Any:
    r = _http.get(URL + path, timeout=30)
    r.raise_for_status()
    return r.json()


def _send(method: str, path: str, body: Any = None, lease: str | None = None) -> requests.Response:
    return _http.request(method, URL + path, json=body, headers={"X-Lease": lease} if lease else None, timeout=30)


def _settled_frame() -> dict[str, Any]:
    """The latest frame once one more period has run.

    A command is applied at the start of a period and published at its end, so by then whatever
    the last answer changed (or the e-stop flag it set) is in what the reads return.
    """
    seq = _get("/api/state")["seq"]
    deadline = time.monotonic() + 10.0
    while True:
        time.sleep(0.002)
        frame = _get("/api/state")
        if frame["seq"] > seq or time.monotonic() > deadline:
            return frame


def snapshot() -> dict[str, Any]:
    """What a refused request must leave as it is."""
    frame = _settled_frame()
    mode = _get("/api/mode")
    controllers = _get("/api/controllers")
    trajectories = _get("/api/trajectories")
    ref, progress = frame["reference"], frame["trajectory"]
    targets: Any = [ref["target_depth_m"], ref["target_pitch_rad"]]
    if mode["active"] == "trajectory" and progress is not None and progress["phase"] != "transition":
        targets = ["the plan's reference", progress["id"]]  # moves with the plan, by design
    elif mode["active"] == "surface":
        targets = "surfacing"  # the surface until it is reached, then none
    return {
        "mode": {k: mode[k] for k in ("active", "auto_depth", "auto_pitch", "armed")},
        "targets": targets,
        "controller": frame["controller"],
        "active_controller": controllers["active"],
        "gains": {c["name"]: c["current"] for c in controllers["controllers"]},
        "trajectories": sorted(t["id"] for t in trajectories),
        "lease": None if frame["lease"] is None else frame["lease"]["client"],
    }


def _free(snap: dict[str, Any]) -> bool:
    mode = snap["mode"]
    return mode["armed"] and mode["active"] not in ("estop", "trajectory", "surface") and not snap["lease"]


def _restore(snap: dict[str, Any]) -> None:
    """Back to armed, not latched, not flying, not surfacing and no lease."""
    if snap["lease"]:
        held = _send("POST", "/api/lease", {"client": "fuzz-hooks", "force": True})
        assert held.status_code == 201, held.text
        released = _send("DELETE", "/api/lease", lease=held.json()["lease_id"])
        assert released.status_code == 200, released.text
    active = snap["mode"]["active"]
    if active == "trajectory":
        _send("POST", "/api/trajectories/stop")
    if active in ("estop", "surface"):
        r = _send("PUT", "/api/mode", {"active": "manual"})  # also the re-arm after an e-stop
        assert r.status_code == 200, r.text
    if not _get("/api/mode")["armed"]:
        _send("POST", "/api/manual", {})
        r = _send("POST", "/api/arm")
        assert r.status_code == 200, r.text


def _before(case: schemathesis.Case) -> dict[str, Any]:
    """The snapshot before ``case``: the last one taken, unless the hooks act on the vehicle first."""
    snap = _run["last"] or snapshot()
    acted = False
    if _run["stick_moved"] and _free(snap):
        _send("POST", "/api/manual", {})
        acted = True
    _run["stick_moved"] = False
    if _free(snap):
        _run["odd_cases"] = 0
    else:
        _run["odd_cases"] += 1
        if _run["odd_cases"] > RESTORE_AFTER:
            _restore(snap)
            _run["odd_cases"] = 0
            acted = True
    return snapshot() if acted else snap


@schemathesis.hook
def before_call(context: Any, case: schemathesis.Case, kwargs: dict[str, Any]) -> None:
    if case.headers is None:
        case.headers = {}
    case.headers.update(HEADERS)
    _run["started"] = time.perf_counter()
    before = _before(case)
    _snapshots[case.id] = (before, before)
    _run["last"] = None  # until this case's answer is in


@schemathesis.hook
def after_call(context: Any, case: schemathesis.Case, response: Any) -> None:
    before = _snapshots[case.id][0]
    after = _run["last"] = snapshot()
    _snapshots[case.id] = (before, after)
    if case.operation.path == "/api/manual" and response.status_code == 200:
        _run["stick_moved"] = True
    if LOG:
        meta = case.meta
        phase, mode = (meta.phase.name.value, meta.generation.mode.value) if meta is not None else ("-", "-")
        elapsed_ms = (time.perf_counter() - _run["started"]) * 1e3
        with open(LOG, "a") as fh:
            fh.write(f"{case.method.upper()} {case.operation.path} {response.status_code} {int(_free(before))} "
                     f"{phase} {mode} {elapsed_ms:.0f}\n")
            if os.environ.get("ACROV_FUZZ_DEBUG"):
                fh.write(f"    body={case.body!r} query={case.query!r} -> {response.text[:300]}\n")


def changes(before: dict[str, Any], after: dict[str, Any]) -> dict[str, tuple[Any, Any]]:
    """What differs between two snapshots."""
    return {k: (before[k], after[k]) for k in before if before[k] != after[k]}


@schemathesis.check
def refusal_changes_nothing(ctx: Any, response: Any, case: schemathesis.Case) -> bool | None:
    """A refused request (4xx) leaves the state snapshot as it was."""
    pair = _snapshots.get(case.id)
    if not 400 <= response.status_code < 500 or pair is None:
        return None
    changed = changes(*pair)
    if LOG:
        with open(LOG, "a") as fh:
            fh.write("refusal-checked\n")
    if changed:
        raise AssertionError(f"refused with {response.status_code}, but the state changed: "
                             + "; ".join(f"{k}: {a!r} -> {b!r}" for k, (a, b) in changed.items()))
    return True
