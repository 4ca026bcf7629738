"""Annotated dependencies: the running server's parts, the token and the lease."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Header, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from .auth import token_matches
from .runtime import Runtime
from .settings import Settings
from .vehicle import Vehicle

__all__ = ["RuntimeDep", "VehicleDep", "SettingsDep", "TokenDep", "PilotDep", "ReaderDep", "LeaseHeader"]

_bearer = HTTPBearer(auto_error=False, description="The pilot token that `acrov serve` prints (ACROV_TOKEN)")


async def get_runtime(request: Request) -> Runtime:
    return request.app.state.runtime


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]


async def get_vehicle(runtime: RuntimeDep) -> Vehicle:
    return runtime.vehicle


async def get_settings(runtime: RuntimeDep) -> Settings:
    return runtime.settings


VehicleDep = Annotated[Vehicle, Depends(get_vehicle)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
LeaseHeader = Annotated[str | None, Header(alias="X-Lease", description="The pilot lease, while one is held")]


async def require_token(settings: SettingsDep,
                  credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    header = f"Bearer {credentials.credentials}" if credentials is not None else None
    if not token_matches(header, settings.token):
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "this write needs Authorization: Bearer <pilot token>",
                            headers={"WWW-Authenticate": "Bearer"})


TokenDep = Annotated[None, Depends(require_token)]


async def require_pilot(_: TokenDep, vehicle: VehicleDep, x_lease: LeaseHeader = None) -> None:
    """Token, and the lease when one is held (its use counts as a heartbeat)."""
    vehicle.leases.check(x_lease)


PilotDep = Annotated[None, Depends(require_pilot)]


async def require_reader(settings: SettingsDep,
                   credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    if settings.reads_need_token:
        await require_token(settings, credentials)


ReaderDep = Annotated[None, Depends(require_reader)]
