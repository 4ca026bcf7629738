"""The pilot token and the optional pilot lease (wall-clock timeouts).

The lease is read by the web side (before a request's body is read) and by the control loop
(heartbeat loss, expiry), so :class:`LeaseManager` guards its state with a lock held only for
a few attribute reads and writes.
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time
from dataclasses import dataclass
from typing import Callable

__all__ = ["token_matches", "bearer_token", "Lease", "LeaseConflict", "LeaseManager", "LeaseView"]


def bearer_token(authorization: str | None) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header, exactly as sent (nothing stripped), or None."""
    if not authorization:
        return None
    scheme, _, value = authorization.partition(" ")
    return value if scheme.lower() == "bearer" else None


def token_matches(authorization: str | None, token: str) -> bool:
    """Whether an ``Authorization`` header carries ``Bearer <token>``, byte for byte (constant-time compare).

    Header values arrive decoded as latin-1 (ASGI), so encoding them back gives the bytes sent.
    """
    value = bearer_token(authorization)
    if value is None:
        return False
    try:
        presented = value.encode("latin-1")
    except UnicodeEncodeError:  # not from a header: a WebSocket message's token; compare its UTF-8
        presented = value.encode()
    return hmac.compare_digest(presented, token.encode())


@dataclass(slots=True)
class Lease:
    lease_id: str
    client: str
    last_beat: float  # monotonic wall clock
    since: float  # monotonic wall clock when it was taken


@dataclass(frozen=True, slots=True)
class LeaseView:
    """What every client may know of the lease (never its id): telemetry and /api/lease readers."""

    client: str
    since_s: float  # held for this long [s]
    expires_s: float  # expires in this long without a heartbeat [s]


class LeaseConflict(Exception):
    """HTTP 409: another client holds the lease, or the caller's lease is not the current one."""

    def __init__(self, message: str, code: str) -> None:
        super().__init__(message)
        self.code = code


class LeaseManager:
    """At most one pilot lease; writes from anyone else get 409 while it is held.

    A lease expires ``expiry_s`` after its last heartbeat; its heartbeat counts as lost after
    ``heartbeat_timeout_s`` (then manual axes go neutral, see the supervisor). A client that
    presents the held lease's id resumes it (a reloaded console); anybody else, the same
    client name included, needs ``force``.
    """

    def __init__(self, *, expiry_s: float, heartbeat_timeout_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.expiry_s = expiry_s
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self._clock = clock
        self._lock = threading.Lock()
        self._lease: Lease | None = None
        self._expired: Lease | None = None  # the last lease that expired (for the alert)

    @property
    def lease(self) -> Lease | None:
        with self._lock:
            return self._current()

    def _current(self) -> Lease | None:
        lease = self._lease
        if lease is not None and self._clock() - lease.last_beat > self.expiry_s:
            self._expired, self._lease = lease, None
        return self._lease

    def _is_held_id(self, held: Lease, lease_id: str | None) -> bool:
        return lease_id is not None and hmac.compare_digest(lease_id.encode(), held.lease_id.encode())

    def acquire(self, client: str, *, force: bool = False, lease_id: str | None = None) -> tuple[Lease, bool]:
        """Take the lease, or resume it with its id; returns (lease, resumed)."""
        with self._lock:
            held = self._current()
            now = self._clock()
            if held is not None and self._is_held_id(held, lease_id):
                held.last_beat, held.client = now, client
                return held, True
            if held is not None and not force:
                raise LeaseConflict(f"the pilot lease is held by {held.client!r} (for {now - held.since:.0f} s): "
                                    "wait for its release or expiry, or take it over with force", "lease_held")
            self._lease = Lease(secrets.token_urlsafe(12), client, now, now)
            return self._lease, False

    def check(self, lease_id: str | None) -> None:
        """Allow a write: no lease held, or ``lease_id`` is the held one (which counts as a heartbeat)."""
        with self._lock:
            held = self._current()
            if held is None:
                return
            if lease_id is None:
                raise LeaseConflict(f"{held.client!r} has control (the pilot lease): only its holder may "
                                    "command the vehicle; E-STOP always works", "lease_required")
            if not self._is_held_id(held, lease_id):
                raise LeaseConflict(f"this client's lease is no longer the current one ({held.client!r} has "
                                    "control)", "lease_mismatch")
            held.last_beat = self._clock()

    def heartbeat(self, lease_id: str | None) -> Lease:
        with self._lock:
            if self._current() is None:
                raise LeaseConflict("no lease is held (it may have expired): take it again", "no_lease")
        self.check(lease_id)
        lease = self.lease
        if lease is None:
            raise LeaseConflict("no lease is held (it may have expired): take it again", "no_lease")
        return lease

    def release(self, lease_id: str | None) -> None:
        with self._lock:
            if self._current() is None:
                return
        self.check(lease_id)
        with self._lock:
            self._lease = None

    def heartbeat_lost(self) -> bool:
        with self._lock:
            held = self._current()
            return held is not None and self._clock() - held.last_beat > self.heartbeat_timeout_s

    def expires_in_s(self) -> float:
        with self._lock:
            held = self._current()
            return 0.0 if held is None else max(0.0, self.expiry_s - (self._clock() - held.last_beat))

    def view(self) -> LeaseView | None:
        with self._lock:
            held = self._current()
            if held is None:
                return None
            now = self._clock()
            return LeaseView(held.client, now - held.since, max(0.0, self.expiry_s - (now - held.last_beat)))

    def pop_expired(self) -> Lease | None:
        """The lease that expired since the last call, if any."""
        with self._lock:
            self._current()
            lease, self._expired = self._expired, None
            return lease
