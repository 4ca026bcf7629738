"""Token check and the pilot lease with a fake clock."""

import pytest

from acrov_server.control.lease import LeaseConflict, LeaseManager
from acrov_server.web.auth import token_matches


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
    lease, _ = m.acquire("console")
    m.check(lease.lease_id)
    with pytest.raises(LeaseConflict, match="has control") as refused:
        m.check(None)
    assert refused.value.code == "lease_required"
    with pytest.raises(LeaseConflict, match="no longer the current one") as stale:
        m.check("someone-else")
    assert stale.value.code == "lease_mismatch"


def test_a_second_client_is_refused_unless_it_forces():
    m = leases(Clock())
    first, _ = m.acquire("console")
    with pytest.raises(LeaseConflict, match="held by 'console'") as held:
        m.acquire("script")
    assert held.value.code == "lease_held"
    second, resumed = m.acquire("script", force=True)
    assert second.lease_id != first.lease_id and not resumed
    with pytest.raises(LeaseConflict):
        m.check(first.lease_id)


def test_the_same_client_name_without_its_lease_id_needs_force():
    m = leases(Clock())
    m.acquire("console")
    with pytest.raises(LeaseConflict) as held:
        m.acquire("console")
    assert held.value.code == "lease_held"


def test_presenting_the_lease_id_resumes_the_lease():
    clock = Clock()
    m = leases(clock)
    first, _ = m.acquire("console")
    clock.t += 20.0
    again, resumed = m.acquire("console (reloaded)", lease_id=first.lease_id)
    assert resumed and again.lease_id == first.lease_id and again.client == "console (reloaded)"
    clock.t += 20.0  # 40 s after the first take, 20 s after the resume: not expired
    assert m.lease is not None
    view = m.view()
    assert view is not None and view.since_s == pytest.approx(40.0) and view.expires_s == pytest.approx(10.0)


def test_heartbeat_loss_then_expiry():
    clock = Clock()
    m = leases(clock)
    lease, _ = m.acquire("console")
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
    lease, _ = m.acquire("console")
    clock.t += 4.0
    m.check(lease.lease_id)
    clock.t += 4.0
    assert not m.heartbeat_lost()


def test_release_needs_the_lease():
    m = leases(Clock())
    lease, _ = m.acquire("console")
    with pytest.raises(LeaseConflict):
        m.release("nope")
    m.release(lease.lease_id)
    assert m.lease is None
