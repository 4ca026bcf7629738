"""One router per resource."""

from fastapi import APIRouter

from . import advice, controller, events, health, lease, manual, marks, media, mode, runs, setpoint, telemetry, trajectories

__all__ = ["api_router", "ws_router"]

api_router = APIRouter(prefix="/api")
for module in (health, mode, setpoint, manual, controller, trajectories, events, lease, runs, media, marks, advice):
    api_router.include_router(module.router)
ws_router = telemetry.router
