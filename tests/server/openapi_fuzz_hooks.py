"""Schemathesis hooks for ``test_openapi_fuzz.py`` (``st run`` loads them from SCHEMATHESIS_HOOKS).

Every case is sent with the pilot token. Around each case the hooks take the **state
snapshot** (the mode and armed state, the held targets, the active controller and every
controller's current gains, the stored plans' ids, who holds the lease, the injected sensor faults), and the custom check
``refusal_changes_nothing`` fails a refused case (4xx) whose snapshot after its answer differs
from the one before it. The vehicle's own time-varying values (depth, ``t``, ``seq``) are not
in it, nor is what moves by design: the targets of a plan in flight (its first point, then its
reference as it runs) and of the surface mode (the surface until it is reached, then none).

Between cases the hooks keep the run meaningful. A case may leave the vehicle e-stopped,
disarmed, surfacing or flying a plan, or a lease held (then every command is 409
``lease_required``) or a sensor fault injected: it stays so for ``RESTORE_AFTER`` cases, so that
refusals in those states are fuzzed too, then the hooks undo it (clear the faults, release the
lease, stop the plan, re-arm with
``PUT /api/mode {"active": "manual"}``, arm), so that most of the run happens armed, not
latched and without a lease, where commands can be accepted. An accepted stick input is
followed at once by a neutral one (in auto the stick moves the held setpoint), and an accepted
sensor fault is cleared at once (scheduled for later, it would change the state by itself).

Environment: ACROV_FUZZ_URL and ACROV_FUZZ_TOKEN (the server), ACROV_FUZZ_LOG (optional): each
case appends ``METHOD PATH STATUS FREE PHASE MODE MS`` to it (FREE: 1 when it was sent armed,
not latched, not flying, not surfacing and with no lease held; MODE: positive or negative; MS:
its wall time with the hooks' reads) and each refusal the check compared ``refusal-checked``;
ACROV_FUZZ_DEBUG=1 adds each case's body.
"""

from __future__ import annotations

import os
import time
from typing import Any

import requests
import schemathesis

#: Cases a state that refuses most commands is kept before the hooks undo it.
RESTORE_AFTER = 3
#: Between reads of the latest frame while waiting for the next one (the fuzzed server's period: 20 ms).
_POLL_S = 0.003
LOG = os.environ.get("ACROV_FUZZ_LOG")
DEBUG = bool(os.environ.get("ACROV_FUZZ_DEBUG"))

_server: dict[str, str] = {}
_http = requests.Session()
_snapshots: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {}  # case id -> (before, after)
_run: dict[str, Any] = {"last": None, "odd_cases": 0, "started": 0.0}


def configure(url: str, token: str) -> None:
    """The server to snapshot, and the headers of every case.

    ``Connection: close``: on a kept-alive connection the server's answers wait ~40 ms for the
    client's delayed ACK (its listening socket gets no TCP_NODELAY); on a new one they do not.
    """
    _server["url"] = url.rstrip("/")
    _server["auth"] = f"Bearer {token}"
    _http.headers.update(headers())


def headers() -> dict[str, str]:
    return {"Authorization": _server["auth"], "Connection": "close"}


def _get(path: str) -> Any:
    r = _http.get(_server["url"] + path, timeout=30)
    r.raise_for_status()
    return r.json()


def _send(method: str, path: str, body: Any = None, lease: str | None = None) -> requests.Response:
    return _http.request(method, _server["url"] + path, json=body, headers={"X-Lease": lease} if lease else None,
                         timeout=30)


def _settled_frame() -> dict[str, Any]:
    """The latest frame once one more period has run.

    A command is applied at the start of a period and published at its end, so by then whatever
    the last answer changed (or the e-stop flag it set) is in what the reads return.
    """
    seq = _get("/api/state")["seq"]
    deadline = time.monotonic() + 10.0
    while True:
        time.sleep(_POLL_S)
        frame = _get("/api/state")
        if frame["seq"] > seq or time.monotonic() > deadline:
            return frame


#: The alerts of the failsafes that change the state by themselves (disarm, hold, surface): a refused case
#: during which one of them was raised did not make the change it sees (the vehicle did).
FAILSAFE_ALERTS = frozenset({"sensor_link_lost", "fs_pilot_input", "heartbeat_lost", "leak", "depth_sensor",
                             "power_stage", "lease_expired", "loop_lockup", "saturation_sustained"})


def snapshot() -> dict[str, Any]:
    """What a refused request must leave as it is."""
    frame = _settled_frame()
    mode = frame["mode"]  # as /api/mode says it (a test checks they agree)
    controllers = _get("/api/controllers")
    trajectories = _get("/api/trajectories")
    ref, progress = frame["reference"], frame["trajectory"]
    targets: Any = [ref["target_depth_m"], ref["target_pitch_rad"]]
    if mode["active"] == "trajectory":  # the plan's
        targets = ["the plan's", None if progress is None else progress["id"]]
    elif mode["active"] == "surface":
        targets = "the surface's"
    return {
        "mode": {k: mode[k] for k in ("active", "auto_depth", "auto_pitch", "armed")},
        "targets": targets,
        "controller": frame["controller"],
        "active_controller": controllers["active"],
        "gains": {c["name"]: c["current"] for c in controllers["controllers"]},
        "trajectories": sorted(t["id"] for t in trajectories),
        "lease": None if frame["lease"] is None else frame["lease"]["client"],
        "sensor_faults": sorted(f["kind"] for f in _get("/api/sim/faults")),
        "failsafes": sorted({a["code"] for a in frame["alerts"]} & FAILSAFE_ALERTS),
    }


#: What a failsafe changes (the mode and armed state, the held targets, an expired lease); a change of
#: anything else (gains, plans, faults...) is the request's even when a failsafe was raised beside it.
_FAILSAFE_MAY_CHANGE = frozenset({"mode", "targets", "lease", "failsafes"})


#: Failsafe alerts that end by the vehicle's own dynamics, never by a request: sustained saturation ends when
#: the thrusters leave their limit (a fuzz run saw one end during a 422). The others may end by a request (a
#: heartbeat, pilot input, faults cleared), so their end during a refusal stays the request's.
_ENDS_BY_ITSELF = frozenset({"saturation_sustained"})


def by_a_failsafe(before: dict[str, Any], after: dict[str, Any]) -> bool:
    """A failsafe was raised (or one of :data:`_ENDS_BY_ITSELF` ended) meanwhile, and only what failsafes change changed."""
    raised = set(after["failsafes"]) - set(before["failsafes"])
    ended = set(before["failsafes"]) - set(after["failsafes"])
    return bool(raised or (ended and ended <= _ENDS_BY_ITSELF)) and set(changes(before, after)) <= _FAILSAFE_MAY_CHANGE


def changes(before: dict[str, Any], after: dict[str, Any]) -> dict[str, tuple[Any, Any]]:
    """What differs between two snapshots."""
    return {k: (before[k], after[k]) for k in before if before[k] != after[k]}


def free(snap: dict[str, Any]) -> bool:
    """Armed, not latched, not flying, not surfacing, no lease held, no sensor fault: where commands can be
    accepted."""
    mode = snap["mode"]
    return mode["armed"] and mode["active"] not in ("estop", "trajectory", "surface") and not snap["lease"] \
        and not snap["sensor_faults"]


def restore(snap: dict[str, Any]) -> None:
    """Back to armed, not latched, not flying, not surfacing and no lease."""
    if snap["lease"]:
        held = _send("POST", "/api/lease", {"client": "fuzz-hooks", "force": True})
        assert held.status_code == 201, held.text
        released = _send("DELETE", "/api/lease", lease=held.json()["lease_id"])
        assert released.status_code == 200, released.text
    if snap["sensor_faults"]:  # a cut link or a failed depth sensor refuses arming and auto depth
        r = _send("DELETE", "/api/sim/faults")
        assert r.status_code == 200, r.text
        _settled_until_link_is_back()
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


def _settled_until_link_is_back() -> None:
    """After the faults end, the failsafes clear at the next good packet (a sensor period, 100 ms)."""
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        codes = {a["code"] for a in _settled_frame()["alerts"]}
        if not codes & {"sensor_link_lost", "depth_sensor"}:
            return
    raise AssertionError("the sensor failsafes did not clear after the faults ended")


def _before() -> dict[str, Any]:
    """The snapshot before the next case: the last one taken, unless the hooks act on the vehicle first."""
    snap = _run["last"] or snapshot()
    acted = False
    if free(snap):
        _run["odd_cases"] = 0
    else:
        _run["odd_cases"] += 1
        if _run["odd_cases"] > RESTORE_AFTER:
            restore(snap)
            _run["odd_cases"] = 0
            acted = True
    return snapshot() if acted else snap


def _log(line: str) -> None:
    if LOG:
        with open(LOG, "a") as fh:
            fh.write(line + "\n")


if os.environ.get("ACROV_FUZZ_URL"):
    configure(os.environ["ACROV_FUZZ_URL"], os.environ["ACROV_FUZZ_TOKEN"])


@schemathesis.hook
def before_call(context: Any, case: schemathesis.Case[Any], kwargs: dict[str, Any]) -> None:
    if case.headers is None:
        case.headers = {}
    case.headers.update(headers())
    _run["started"] = time.perf_counter()
    before = _before()
    _snapshots[case.id] = (before, before)
    _run["last"] = None  # until this case's answer is in


@schemathesis.hook
def after_call(context: Any, case: schemathesis.Case[Any], response: Any) -> None:
    before = _snapshots[case.id][0]
    after = _run["last"] = snapshot()
    _snapshots[case.id] = (before, after)
    if case.operation.path == "/api/manual" and response.status_code == 200:
        _send("POST", "/api/manual", {})  # at once: in auto the stick moves the held setpoint
        _run["last"] = None
    if after["sensor_faults"]:
        # At once too: a fault scheduled for later would change the state by itself (its failsafe)
        # while a later case is checked. Its failsafe is tested in test_failsafes.py.
        _send("DELETE", "/api/sim/faults")
        _settled_until_link_is_back()
        _run["last"] = None
    meta = case.meta
    phase, mode = (meta.phase.name.value, meta.generation.mode.value) if meta is not None else ("-", "-")
    elapsed_ms = (time.perf_counter() - _run["started"]) * 1e3
    _log(f"{case.method.upper()} {case.operation.path} {response.status_code} {int(free(before))} {phase} {mode} "
         f"{elapsed_ms:.0f}")
    if DEBUG:
        _log(f"    {case.path_parameters!r} {case.query!r} {case.body!r}"[:2000] + f" -> {response.text[:300]}")


@schemathesis.check
def refusal_changes_nothing(ctx: Any, response: Any, case: schemathesis.Case[Any]) -> bool | None:
    """A refused request (4xx) leaves the state snapshot as it was."""
    pair = _snapshots.get(case.id)
    if not 400 <= response.status_code < 500 or pair is None:
        return None
    changed = changes(*pair)
    _log("refusal-checked")
    if changed and by_a_failsafe(*pair):
        _log(f"    not the request's doing: failsafes {pair[0]['failsafes']} -> {pair[1]['failsafes']} "
             f"meanwhile; {sorted(changed)} changed")
        return None
    if changed:
        raise AssertionError(f"refused with {response.status_code}, but the state changed: "
                             + "; ".join(f"{k}: {a!r} -> {b!r}" for k, (a, b) in changed.items()))
    return True
