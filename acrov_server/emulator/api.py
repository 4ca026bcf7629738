"""The emulator's control API (FastAPI on loop-back): faults, the plant's truth, garbage on the line.

It runs in uvicorn's event loop in the main thread; the vehicle runs in threads of its own
(:mod:`.vehicle`), so nothing a client sends can delay the physics or a packet.
"""

from __future__ import annotations

import os
from typing import Any, Literal, Protocol

from fastapi import FastAPI, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from acrov_server.web.errors import install_handlers
from .faults import FaultBoard, FaultIn

__all__ = ["create_control_app", "GarbageIn", "ModeButtonIn", "ControlledVehicle"]


class ControlledVehicle(Protocol):
    """What the control API needs of an emulated vehicle (the AC-ROV's link or ArduSub's)."""

    faults: FaultBoard

    def truth(self) -> dict[str, Any]: ...

    def inject_garbage(self, data: bytes) -> None: ...


class ModeButtonIn(BaseModel):
    """``POST /mode``: a pilot's mode button on the vehicle's side (joystick.cpp's ``k_mode_*`` functions)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    mode: Literal["MANUAL", "STABILIZE", "ALT_HOLD", "SURFACE"] = Field(description="ArduSub's mode, by name")


class GarbageIn(BaseModel):
    """``POST /serial/garbage``: random bytes on the sensor line, between two packets."""

    model_config = ConfigDict(extra="forbid", strict=True)

    length: int = Field(64, ge=1, le=4096, description="How many bytes")
    zeros: bool = Field(False, description="Let the garbage contain zero bytes (delimiters) too")


def create_control_app(vehicle: ControlledVehicle) -> FastAPI:
    """The control API of one emulated vehicle (docs/hardware-link.md, "The emulator")."""
    app = FastAPI(title="AC-ROV vehicle emulator", version="1", description="Faults and truth of `acrov emulate`.")
    install_handlers(app)

    @app.post("/faults", status_code=201)
    def add_fault(fault: FaultIn) -> dict[str, Any]:
        """Start a fault now, for ``duration_s`` of vehicle time (none: until ``DELETE /faults``)."""
        return vehicle.faults.add(fault).as_dict()

    @app.get("/faults")
    def list_faults() -> list[dict[str, Any]]:
        """The faults in force."""
        return [f.as_dict() for f in vehicle.faults.active()]

    @app.delete("/faults")
    def clear_faults() -> dict[str, int]:
        """End every fault."""
        return {"cleared": vehicle.faults.clear()}

    @app.get("/truth")
    def truth() -> dict[str, Any]:
        """The plant's true state, the power stage's outputs and watchdog, the lines' counts."""
        return vehicle.truth()

    reset = getattr(vehicle, "reset_plant", None)
    if callable(reset):
        @app.post("/reset")
        def reset_vehicle() -> dict[str, bool]:
            """The vehicle back to its start (floating, disarmed, MANUAL), its clock running on (ArduSub's only)."""
            reset()
            return {"reset": True}

    button = getattr(vehicle, "mode_button", None)
    if callable(button):
        @app.post("/mode")
        def press_mode_button(body: ModeButtonIn) -> dict[str, Any]:
            """The vehicle changes mode by itself, as a joystick's mode button makes it (ArduSub's only)."""
            result = button(body.mode)
            if result != 0:  # MAV_RESULT_ACCEPTED
                raise HTTPException(409, f"mode {body.mode}: the vehicle refused it (MAV_RESULT {result})")
            return {"mode": body.mode}

    @app.post("/serial/garbage")
    def garbage(body: GarbageIn) -> dict[str, int]:
        """Write random bytes on the sensor line (the receiver must resynchronise at the next delimiter)."""
        data = bytearray(os.urandom(body.length))
        if not body.zeros:
            data = bytearray(b or 0x55 for b in data)
        vehicle.inject_garbage(bytes(data))
        return {"written": len(data)}

    return app
