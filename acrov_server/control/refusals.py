"""The vehicle's typed refusals: what the control side raises when a command cannot be done now.

Each refusal carries a stable ``code``. The edges map them: the web side to an HTTP status and an
error body (:mod:`acrov_server.web.errors`), the MAVLink side to a ``MAV_RESULT``
(:mod:`acrov_server.mavlink.commands`); neither edge is imported here.
"""

from __future__ import annotations

__all__ = ["Refusal", "InputError", "Conflict", "NotFound", "Busy", "GainRefused"]

class Refusal(Exception):
    """A command refused with a stable ``code`` (one of :data:`acrov_server.web.errors.CODES`); nothing changed."""

    code = "conflict"
    #: When it is worth asking again [s] (None: not until something changes).
    retry_after_s: int | None = None

    def __init__(self, message: str, *, code: str | None = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code


class Conflict(Refusal):
    """Valid, but not now (HTTP 409)."""


class NotFound(Refusal):
    code = "not_found"


class Busy(Refusal):
    """At its bound for this kind of work: try again after ``retry_after_s`` (HTTP 503, ``Retry-After``)."""

    code = "busy"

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
