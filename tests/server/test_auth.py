"""Token check and the pilot lease with a fake clock."""

import pytest

from acrov_server.auth import LeaseConflict, LeaseManager, token_matches


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_token_needs_the_bearer_scheme_and_the_exact_value():
    assert token_matches("Bearer abc", "abc")
    assert token_matches("bearer abc", "abc")
    for header in (None, "", "abc", "Basic abc", "Bearer abd", "Bearer ab", "Bearer "):
        assert not token_matches(header, "abc")


def leases(clock: Clock) -> LeaseManager:
    return LeaseManager(expiry_s=30.0, heartbeat_timeout_s=5.0, clock=clock)


def test_without_a_lease_anyone_with_the_token_may_write():
    m = leases(Clock())
    m.check(None)
    m.check("whatever")


def test_while_held_writes_need_the_holders_lease():
    m = leases(Clock())
    lease = m.acquire("console")
    m.check(lease.lease_id)
    with pytest.raises(LeaseConflict, match="X-Lease"):
        m.check(None)
    with pytest.raises(LeaseConflict, match="not the current lease"):
        m.check("someone-else")


def test_a_second_client_is_refused_unless_it_forces():
    m = leases(Clock())
    first = m.acquire("console")
    with pytest.raises(LeaseConflict, match="held by 'console'"):
        m.acquire("script")
    second = m.acquire("script", force=True)
    assert second.lease_id != first.lease_id
    with pytest.raises(LeaseConflict):
        m.check(first.lease_id)


def test_heartbeat_loss_then_expiry():
    clock = Clock()
    m = leases(clock)
    lease = m.acquire("console")
    clock.t += 4.9
    assert not m.heartbeat_lost()
    m.heartbeat(lease.lease_id)
    clock.t += 5.1
    assert m.heartbeat_lost()
    clock.t += 24.8
    assert m.lease is not None and m.heartbeat_lost()
    clock.t += 0.2
    assert not m.heartbeat_lost()
    expired = m.pop_expired()
    assert expired is not None and expired.client == "console"
    assert m.pop_expired() is None
    m.check(None)  # free again
    with pytest.raises(LeaseConflict, match="no lease"):
        m.heartbeat(lease.lease_id)


def test_a_write_with_the_lease_counts_as_a_heartbeat():
    clock = Clock()
    m = leases(clock)
    lease = m.acquire("console")
    clock.t += 4.0
    m.check(lease.lease_id)
    clock.t += 4.0
    assert not m.heartbeat_lost()


def test_release_needs_the_lease():
    m = leases(Clock())
    lease = m.acquire("console")
    with pytest.raises(LeaseConflict):
        m.release("nope")
    m.release(lease.lease_id)
    assert m.lease is None
