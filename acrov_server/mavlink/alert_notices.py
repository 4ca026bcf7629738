"""Which of the alerts' STATUSTEXTs go out: every one raised, changed or cleared, but no flood.

The texts themselves come from :func:`.streams.alert_texts`; this decides, per alert code,
whether each goes out now. A ground station keeps a short list of messages: an alert that
rises and clears again and again, or whose count changes every period (the overrun alert),
would push the others out of it.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

__all__ = ["AlertNotices", "REPEAT_AFTER_S", "UPDATE_EVERY_S"]

#: A raising of an alert that is not critical is not shown again within this time [s].
REPEAT_AFTER_S = 60.0
#: A change of an alert's message is shown at most this often [s].
UPDATE_EVERY_S = 10.0


class AlertNotices:
    """Per alert code: when it was last raised and updated, what was last sent, and whether it is muted."""

    def __init__(self, *, repeat_after_s: float = REPEAT_AFTER_S, update_every_s: float = UPDATE_EVERY_S) -> None:
        self.repeat_after_s = repeat_after_s
        self.update_every_s = update_every_s
        self._raised_at: dict[str, float] = {}
        self._updated_at: dict[str, float] = {}
        self._last_text: dict[str, str] = {}
        self._muted: set[str] = set()  # raised again too soon: not shown, nor its changes and clearing

    def due(self, code: str, severity: int, text: str, now: float, *, raised: bool, cleared: bool) -> bool:
        """Whether this raising, change or clearing of alert ``code`` goes out now (``now`` monotonic [s]).

        A raising that is not critical goes out at most once per :attr:`repeat_after_s`; one held
        back mutes the alert's changes and its clearing. A change goes out at most every
        :attr:`update_every_s` after the raising or the last change, and not when its text is the
        one last sent (a message that came back). Critical raisings always go out.
        """
        if raised:
            last = self._raised_at.get(code)
            if severity > mavlink2.MAV_SEVERITY_CRITICAL and last is not None and now - last < self.repeat_after_s:
                self._muted.add(code)
                return False
            self._raised_at[code] = self._updated_at[code] = now
            self._muted.discard(code)
            self._last_text[code] = text
            return True
        if code in self._muted:
            if cleared:
                self._muted.discard(code)
            return False
        if cleared:
            self._last_text.pop(code, None)
            return True
        last_update = self._updated_at.get(code)
        if self._last_text.get(code) == text or (last_update is not None and now - last_update < self.update_every_s):
            return False
        self._updated_at[code] = now
        self._last_text[code] = text
        return True
