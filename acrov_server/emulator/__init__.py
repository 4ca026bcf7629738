"""``acrov emulate``: the AC-ROV's vehicle side of the hardware link, with fault injection.

:mod:`.vehicle` runs our physics behind the wire formats of docs/hardware-link.md on a
pseudo-terminal (the sensor board) and a UDP port (the power stage, watchdog included);
:mod:`.faults` is what can go wrong on the tether and the boards; :mod:`.api` the control
API; :mod:`.cli` the command.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .faults import ActiveFault, FaultBoard, FaultIn, FaultKind
    from .vehicle import EmulatedVehicle

__all__ = ["EmulatedVehicle", "FaultIn", "FaultKind", "FaultBoard", "ActiveFault"]

_HOMES = {"EmulatedVehicle": ".vehicle", "FaultIn": ".faults", "FaultKind": ".faults", "FaultBoard": ".faults",
          "ActiveFault": ".faults"}


def __getattr__(name: str) -> Any:
    # Imported on first use: `acrov` builds its parser from .cli, and every command would
    # otherwise load the whole simulator for the emulator's names.
    if name in _HOMES:
        return getattr(import_module(_HOMES[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
