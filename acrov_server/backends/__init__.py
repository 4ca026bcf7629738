"""Vehicle backends: the interface, the simulated AC-ROV and the real one on the hardware link."""

from .base import Backend, NotSupported
from .hardware import HardwareBackend
from .link import Fault, LinkLimits, LinkStats, Reject, SensorPacketResult
from .sim import SimBackend

__all__ = ["Backend", "NotSupported", "SimBackend", "HardwareBackend", "LinkStats", "LinkLimits", "Reject", "Fault",
           "SensorPacketResult"]
