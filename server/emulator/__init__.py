"""``acrov emulate``: the AC-ROV's vehicle side of the hardware link, with fault injection.

:mod:`.vehicle` runs our physics behind the wire formats of docs/hardware-link.md on a
pseudo-terminal (the sensor board) and a UDP port (the power stage, watchdog included);
:mod:`.faults` is what can go wrong on the tether and the boards; :mod:`.api` the control
API; :mod:`.cli` the command.
"""

from .faults import ActiveFault, FaultBoard, FaultIn, FaultKind
from .vehicle import EmulatedVehicle

__all__ = ["EmulatedVehicle", "FaultIn", "FaultKind", "FaultBoard", "ActiveFault"]
