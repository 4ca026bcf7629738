"""The pilot token and the optional pilot lease (wall-clock timeouts)."""

from __future__ import annotations

import hmac
import secrets
import time
from dataclasses import dataclass
from typing import Callable

__all__ = ["token_matches", "Lease", "LeaseConflict", "LeaseManager"]


def token_matches(authorization: str | None, token: str) -> bool:
    """Whether an ``Authorization`` header carries ``Bearer <token>`` (constant-time compare)."""
    if not authorization:
        return False
    scheme, _, value = authorization.partition(" ")
    return scheme.lower() == "bearer" and hmac.compare_digest(value.strip().encode(), token.encode())


@dataclass(slots=True)
class Lease:
    lease_id: str
    client: str
    last_beat: float  # monotonic wall clock


class LeaseConflict(Exception):
    """HTTP 409: another client holds the lease, or the caller's lease is not the current one."""


class LeaseManager:
    """At most one pilot lease; writes from anyone else get 409 while it is held.

    A lease expires ``expiry_s`` after its last heartbeat; its heartbeat counts as lost after
    ``heartbeat_timeout_s`` (then manual axes go neutral, see the vehicle).
    """

    def __init__(self, *, expiry_s: float, heartbeat_timeout_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.expiry_s = expiry_s
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self._clock = clock
        self.lease: Lease | None = None
        self.expired: Lease | None = None  # the last lease that expired (for the alert)

    def _current(self) -> Lease | None:
        lease = self.lease
        if lease is not None and self._clock() - lease.last_beat > self.expiry_s:
            self.expired, self.lease = lease, None
        return self.lease

    def acquire(self, client: str, *, force: bool = False) -> Lease:
        held = self._current()
        if held is not None and not force and held.client != client:
            raise LeaseConflict(f"the pilot lease is held by {held.client!r}: wait for its release or expiry, "
                                "or take it with {\"force\": true}")
        self.lease = Lease(secrets.token_urlsafe(12), client, self._clock())
        return self.lease

    def check(self, lease_id: str | None) -> None:
        """Allow a write: no lease held, or ``lease_id`` is the held one (which counts as a heartbeat)."""
        held = self._current()
        if held is None:
            return
        if lease_id is None:
            raise LeaseConflict(f"the pilot lease is held by {held.client!r}: send its X-Lease header")
        if not hmac.compare_digest(lease_id.encode(), held.lease_id.encode()):
            raise LeaseConflict(f"X-Lease is not the current lease (held by {held.client!r})")
        held.last_beat = self._clock()

    def heartbeat(self, lease_id: str | None) -> Lease:
        if self._current() is None:
            raise LeaseConflict("no lease is held (it may have expired): POST /api/lease again")
        self.check(lease_id)
        assert self.lease is not None
        return self.lease

    def release(self, lease_id: str | None) -> None:
        if self._current() is None:
            return
        self.check(lease_id)
        self.lease = None

    def heartbeat_lost(self) -> bool:
        held = self._current()
        return held is not None and self._clock() - held.last_beat > self.heartbeat_timeout_s

    def expires_in_s(self) -> float:
        held = self._current()
        return 0.0 if held is None else max(0.0, self.expiry_s - (self._clock() - held.last_beat))

    def pop_expired(self) -> Lease | None:
        """The lease that expired since the last call, if any."""
        self._current()
        lease, self.expired = self.expired, None
        return lease
