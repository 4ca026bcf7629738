"""The vehicle's typed refusals: what the control side raises when a command cannot be done now.

Each refusal carries a stable ``code``. The edges map them: the web side to an HTTP status and an
error body (:mod:`acrov_server.web.errors`), the MAVLink side to a ``MAV_RESULT``
(:mod:`acrov_server.mavlink.commands`); neither edge is imported here.
"""

from __future__ import annotations

from typing import Literal

__all__ = ["ErrorCode", "Refusal", "InputError", "Conflict", "NotFound", "Busy", "GainRefused", "PrearmRefused"]

#: Every ``code`` a refusal or an error body may carry: the one definition of the set. The web's
#: ``ErrorOut.code`` is this type, so /openapi.json lists them as an enum and the console's
#: declarations (frontend/types/api.d.ts, generated) make its pilot sentences a table keyed by them;
#: the web maps each to its HTTP status (:data:`acrov_server.web.errors.CODES`).
ErrorCode = Literal[
    "invalid_input", "gains_refused", "infeasible",
    "unauthorized", "host_not_allowed", "not_found", "method_not_allowed",
    "request_timeout", "body_too_large", "busy",
    "conflict", "estop_latched", "not_armed", "input_not_neutral", "trajectory_running",
    "surfacing", "no_trajectory", "lease_required", "lease_mismatch", "lease_held",
    "no_lease", "gains_changed", "no_good_gains", "other_controller", "not_supported",
    "sensor_link_lost", "depth_sensor_failed", "vehicle_refuses_arming", "prearm_failed",
]


class Refusal(Exception):
    """A command refused with a stable ``code`` (one of :data:`acrov_server.web.errors.CODES`); nothing changed."""

    code: ErrorCode = "conflict"
    #: When it is worth asking again [s] (None: not until something changes).
    retry_after_s: int | None = None

    def __init__(self, message: str, *, code: ErrorCode | None = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code


class Conflict(Refusal):
    """Valid, but not now (HTTP 409)."""


class PrearmRefused(Conflict):
    """Arming refused by named pre-dive checks (HTTP 409 ``prearm_failed``); ``checks``: each failed one."""

    code: ErrorCode = "prearm_failed"

    def __init__(self, checks: list[dict[str, str]]) -> None:
        super().__init__("arming refused by the pre-dive checks: " +
                         "; ".join(f"{c['name']}: {c['reason']}" for c in checks))
        self.checks = checks


class NotFound(Refusal):
    code: ErrorCode = "not_found"


class Busy(Refusal):
    """At its bound for this kind of work: try again after ``retry_after_s`` (HTTP 503, ``Retry-After``)."""

    code: ErrorCode = "busy"

    def __init__(self, message: str, *, retry_after_s: int = 1) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s


class InputError(ValueError):
    """A value refused, about one field (``problems``: one message each, when there are several; HTTP 422)."""

    def __init__(self, loc: tuple[str | int, ...], message: str, *, problems: list[str] | None = None) -> None:
        super().__init__(message)
        self.loc = loc
        self.problems = problems or [message]


class GainRefused(Exception):
    """The gain change is unsafe or out of range; nothing changed (HTTP 422)."""

    def __init__(self, errors: list[str], warnings: list[str]) -> None:
        super().__init__("; ".join(errors))
        self.errors = errors
        self.warnings = warnings
