"""Vehicle backends: the interface and its first implementation, the simulated AC-ROV."""

from .base import Backend, NotSupported
from .sim import SimBackend

__all__ = ["Backend", "NotSupported", "SimBackend"]
