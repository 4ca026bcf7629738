"""Annotated dependencies: the running server and each route's access level.

A route declares its level with one of ``ReaderDep``, ``TokenDep``, ``PilotDep``. The level
is *enforced* by :class:`acrov_server.web.access.AccessMiddleware` from the headers, before the
body is read (FastAPI reads a body before it solves a route's dependencies, so a dependency
would check the token only after a 50 MB body had been read and parsed). The dependencies
here carry the declaration and the OpenAPI security scheme; they check nothing twice.
"""

from __future__ import annotations

from typing import Annotated, Any, Callable, Literal

from fastapi import Depends, Header, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from .runtime import Runtime

__all__ = ["Level", "RuntimeDep", "TokenDep", "PilotDep", "ReaderDep", "LeaseHeader", "ACCESS_MARKERS", "received_at"]

#: A route's access level, from none to the pilot's (enforced by the access middleware, in this order).
Level = Literal["open", "reader", "token", "pilot"]

_bearer = HTTPBearer(auto_error=False, description="The pilot token that `acrov serve` prints (ACROV_TOKEN)")
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
LeaseHeader = Annotated[str | None, Header(alias="X-Lease", description="The pilot lease, while one is held")]


async def get_runtime(request: Request) -> Runtime:
    runtime: Runtime = request.app.state.runtime
    return runtime


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]


async def reader_access(_: Credentials) -> None:
    """A read: open on loop-back; the token on a network bind (unless --public-reads)."""


async def token_access(_: Credentials) -> None:
    """A write that needs the token but never the lease (E-STOP, the lease itself)."""


async def pilot_access(_: Credentials, x_lease: LeaseHeader = None) -> None:
    """A command: the token, and the lease while one is held (its use counts as a heartbeat)."""


ReaderDep = Annotated[None, Depends(reader_access)]
TokenDep = Annotated[None, Depends(token_access)]
PilotDep = Annotated[None, Depends(pilot_access)]

#: The level each marker declares (read by the access middleware).
ACCESS_MARKERS: dict[Callable[..., Any], Level] = {reader_access: "reader", token_access: "token",
                                                     pilot_access: "pilot"}


def received_at(request: Request) -> float | None:
    """When the request's headers arrived (monotonic), as the access middleware noted it."""
    value = request.scope.get("state", {}).get("received_at")
    return float(value) if value is not None else None
