"""Registers the adaptive controllers (NASF, L1, extended L1) in :data:`registry.CONTROLLERS`.

Imported by :mod:`acrov_core.controllers.registry` itself, so every lookup by name sees them.
"""

from __future__ import annotations

from .l1 import L1Controller
from .l1_extended import L1ExtNPController, L1ExtPIDController, L1ExtSatController
from .nasf import NASFController
from .registry import CONTROLLERS

__all__ = ["ADAPTIVE_CONTROLLERS"]

#: The adaptive controllers in the order of the thesis' comparison, then ours.
ADAPTIVE_CONTROLLERS = (NASFController, L1Controller, L1ExtPIDController, L1ExtNPController, L1ExtSatController)

for _cls in ADAPTIVE_CONTROLLERS:
    CONTROLLERS.setdefault(_cls.name, _cls)
