"""The optional pilot lease: while held, other clients' writes get 409 (e-stop excepted)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, status

from ..access import GuardedRoute
from ..deps import LeaseHeader, ReaderDep, RuntimeDep, TokenDep
from acrov_server.control.refusals import NotFound
from ..runtime import Runtime
from ..schemas import ErrorOut, LeaseIn, LeaseOut, LeaseState, Ok, refusals
from acrov_server.control.supervisor import Supervisor

router = APIRouter(prefix="/lease", tags=["lease"], route_class=GuardedRoute)
_HELD: dict[int | str, dict[str, Any]] = {409: {"model": ErrorOut, "description": "Held by another client / not the current lease"}}


def _out(runtime: Runtime, *, resumed: bool = False) -> LeaseOut:
    lease = runtime.leases.lease
    if lease is None:
        raise NotFound("no lease is held (it may have just expired)", code="not_found")
    return LeaseOut(lease_id=lease.lease_id, client=lease.client, expires_s=runtime.leases.expires_in_s(),
                    heartbeat_s=runtime.settings.lease_heartbeat_s, resumed=resumed)


@router.get("", response_model=LeaseState | None)
async def who(runtime: RuntimeDep, _: ReaderDep) -> LeaseState | None:
    """Who holds the lease (never its id), or null."""
    view = runtime.leases.view()
    return None if view is None else LeaseState(client=view.client, since_s=view.since_s, expires_s=view.expires_s)


@router.post("", response_model=LeaseOut, status_code=status.HTTP_201_CREATED,
             responses={**refusals(token=True, body=True), **_HELD})
async def acquire(body: LeaseIn, runtime: RuntimeDep, _: TokenDep, x_lease: LeaseHeader = None) -> LeaseOut:
    """Take the pilot lease; heartbeat at least every ``heartbeat_s``, it expires after ``expires_s`` without.

    Presenting the held lease's id in ``X-Lease`` resumes it (e.g. a reloaded console); anyone
    else, the same client name included, needs ``force`` while it is held.
    """
    _lease, resumed = runtime.leases.acquire(body.client, force=body.force, lease_id=x_lease)
    def note(s: Supervisor) -> None:
        s.alerts.clear("lease_expired")
        s.record("lease", client=body.client, force=body.force, resumed=resumed)

    await runtime.command(note)
    return _out(runtime, resumed=resumed)


@router.post("/heartbeat", response_model=LeaseOut,
             responses={**refusals(token=True, not_found="No lease is held (it has just expired)"), **_HELD})
async def heartbeat(runtime: RuntimeDep, _: TokenDep, x_lease: LeaseHeader = None) -> LeaseOut:
    runtime.leases.heartbeat(x_lease)
    return _out(runtime)


@router.delete("", response_model=Ok, responses={**refusals(token=True), **_HELD})
async def release(runtime: RuntimeDep, _: TokenDep, x_lease: LeaseHeader = None) -> Ok:
    runtime.leases.release(x_lease)
    await runtime.command(lambda s: s.record("lease_release"))
    return Ok(message="lease released")
