"""Alerts: the ones active now (sent in every telemetry frame) and a bounded history."""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import Any, Callable

__all__ = ["Severity", "Alert", "AlertBoard", "FLIGHT_ALERTS"]


class Severity(str, Enum):
    info = "info"
    warning = "warning"
    critical = "critical"


#: Alerts that say the vehicle flew badly (they disqualify gains from being "good").
FLIGHT_ALERTS = frozenset({"saturation", "surfaced", "estop", "loop_error", "oscillation"})


@dataclass(slots=True)
class Alert:
    code: str
    severity: Severity
    message: str
    since: float  # wall clock, Unix seconds
    t_s: float  # vehicle time when raised

    def as_dict(self) -> dict[str, Any]:
        return {"code": self.code, "severity": self.severity.value, "message": self.message, "since": self.since}


class AlertBoard:
    """Raise and clear alerts by code; ``on_change(kind, alert)`` hears every transition."""

    def __init__(self, *, history: int = 1000, on_change: Callable[[str, Alert], None] | None = None,
                 clock: Callable[[], float] = time.time) -> None:
        self._active: dict[str, Alert] = {}
        self._history: deque[dict[str, Any]] = deque(maxlen=history)
        self._cached: list[dict[str, Any]] = []
        self._history_view: tuple[dict[str, Any], ...] = ()
        self._on_change = on_change
        self._clock = clock

    def raise_(self, code: str, severity: Severity, message: str, *, t_s: float) -> bool:
        """Make ``code`` active (or update its message); True if it was not active."""
        current = self._active.get(code)
        if current is not None and current.severity is severity and current.message == message:
            return False
        alert = Alert(code, severity, message, current.since if current else self._clock(), t_s)
        self._active[code] = alert
        self._changed("raised" if current is None else "updated", alert)
        return current is None

    def clear(self, code: str) -> bool:
        alert = self._active.pop(code, None)
        if alert is None:
            return False
        self._changed("cleared", alert)
        return True

    def is_active(self, code: str) -> bool:
        return code in self._active

    def get(self, code: str) -> Alert | None:
        return self._active.get(code)

    def any_active(self, codes: frozenset[str]) -> bool:
        return any(code in self._active and self._active[code].severity is not Severity.info for code in codes)

    def active(self) -> list[dict[str, Any]]:
        """The active alerts as telemetry dicts (cached: the loop calls this every period)."""
        return self._cached

    def history(self) -> tuple[dict[str, Any], ...]:
        """The history, oldest first (cached: the loop publishes it every period)."""
        return self._history_view

    def _changed(self, kind: str, alert: Alert) -> None:
        self._cached = [a.as_dict() for a in self._active.values()]
        self._history.append({**alert.as_dict(), "event": kind, "wall": self._clock(), "t_s": alert.t_s})
        self._history_view = tuple(self._history)
        if self._on_change is not None:
            self._on_change(kind, alert)
