"""The optional pilot lease: while held, other clients' writes get 409 (e-stop excepted)."""

from __future__ import annotations

from fastapi import APIRouter, status

from ..deps import LeaseHeader, SettingsDep, TokenDep, VehicleDep
from ..schemas import LeaseIn, LeaseOut, Ok

router = APIRouter(prefix="/lease", tags=["lease"])
_HELD = {409: {"description": "Held by another client / not the current lease"}}


def _out(vehicle: VehicleDep, settings: SettingsDep) -> LeaseOut:
    lease = vehicle.leases.lease
    assert lease is not None
    return LeaseOut(lease_id=lease.lease_id, client=lease.client, expires_s=vehicle.leases.expires_in_s(),
                    heartbeat_s=settings.lease_heartbeat_s)


@router.post("", response_model=LeaseOut, status_code=status.HTTP_201_CREATED, responses=_HELD)
async def acquire(body: LeaseIn, vehicle: VehicleDep, settings: SettingsDep, _: TokenDep) -> LeaseOut:
    """Take the pilot lease; heartbeat at least every ``heartbeat_s``, it expires after ``expires_s`` without."""
    vehicle.leases.acquire(body.client, force=body.force)
    vehicle.lease_acquired()
    vehicle.record("lease", client=body.client, force=body.force)
    return _out(vehicle, settings)


@router.post("/heartbeat", response_model=LeaseOut, responses=_HELD)
async def heartbeat(vehicle: VehicleDep, settings: SettingsDep, _: TokenDep, x_lease: LeaseHeader = None) -> LeaseOut:
    vehicle.leases.heartbeat(x_lease)
    return _out(vehicle, settings)


@router.delete("", response_model=Ok, responses=_HELD)
async def release(vehicle: VehicleDep, _: TokenDep, x_lease: LeaseHeader = None) -> Ok:
    vehicle.leases.release(x_lease)
    vehicle.record("lease_release")
    return Ok(message="lease released")
