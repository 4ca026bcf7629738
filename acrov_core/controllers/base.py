"""The controller interface shared by PID, NASF, L1 and the extended L1 family.

A controller turns one :class:`~acrov_core.signals.SensorSample` and one
:class:`~acrov_core.signals.Reference` into a :class:`~acrov_core.signals.Wrench`
[tau_z, tau_theta] once per control period. It knows nothing of the thrusters beyond what
:meth:`Controller.feedback` tells it after allocation (the applied wrench and which axis
saturated), which is what anti-windup and the L1 predictor need.

Gains are pydantic models (SI units in the field descriptions). :meth:`Controller.set_gains`
validates a full or partial change first and only then swaps it in, so a rejected edit
leaves the controller exactly as it was.
"""

from __future__ import annotations

import json

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Mapping

from pydantic import BaseModel

from ..signals import Reference, SensorSample, Wrench
from ..thrusters import ThrusterParams
from ..vehicle import VehicleParams

__all__ = ["Controller", "ControllerContext", "finite_or"]


def _json_number(value: Any) -> Any:
    """numpy scalars from Python callers, as the JSON numbers they are."""
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not a JSON value")


def finite_or(value: float, fallback: float) -> float:
    """``value`` if it is finite, else ``fallback`` (NaN guard, as ArduPilot's AC_PID)."""
    return value if math.isfinite(value) else fallback


class ControllerContext(BaseModel):
    """What a controller may know of the vehicle: its nominal model and the control period."""

    model_config = {"frozen": True}

    vehicle: VehicleParams = VehicleParams()
    thrusters: ThrusterParams = ThrusterParams()
    period_s: float = 0.1


class Controller(ABC):
    """Base class of every depth-pitch controller.

    Subclasses set ``name`` and ``Gains`` and implement :meth:`reset`, :meth:`engage`,
    :meth:`step` and :meth:`internal_state`.
    """

    name: ClassVar[str]
    Gains: ClassVar[type[BaseModel]]
    description: ClassVar[str] = ""

    def __init__(self, gains: BaseModel | Mapping[str, Any] | None = None, *,
                 context: ControllerContext | None = None) -> None:
        self.context = context or ControllerContext()
        self._gains = self._validated(gains if gains is not None else {})
        self._applied = Wrench(0.0, 0.0)
        self._saturated = (False, False)
        self.reset()

    # --- gains -----------------------------------------------------------------------
    @property
    def gains(self) -> BaseModel:
        """The active gains (a frozen pydantic model)."""
        return self._gains

    def _validated(self, gains: BaseModel | Mapping[str, Any]) -> BaseModel:
        if isinstance(gains, self.Gains):
            return gains
        if isinstance(gains, BaseModel):
            gains = gains.model_dump()
        return self.Gains.model_validate(dict(gains))

    def proposed_gains(self, changes: Mapping[str, Any]) -> BaseModel:
        """The gains that a partial change would give, validated; raises ``ValidationError``.

        The change is read as strict JSON (what a pilot's edit arrives as): a bool or a
        string is no number, so ``{"depth_kp": "5"}`` or ``{"depth_kp": true}`` is refused.
        """
        merged = {**self._gains.model_dump(mode="json"), **dict(changes)}
        return self.Gains.model_validate_json(json.dumps(merged, default=_json_number), strict=True)

    def set_gains(self, changes: BaseModel | Mapping[str, Any]) -> None:
        """Merge and validate a (partial) change of gains, then apply it atomically.

        Raises ``pydantic.ValidationError`` and changes nothing if the result is invalid.
        """
        new = self._validated(changes) if isinstance(changes, BaseModel) else self.proposed_gains(changes)
        self._on_gains_changed(self._gains, new)
        self._gains = new

    def _on_gains_changed(self, old: BaseModel, new: BaseModel) -> None:
        """Hook for controllers whose state depends on the gains (keep the output continuous)."""

    # --- loop ------------------------------------------------------------------------
    @abstractmethod
    def reset(self) -> None:
        """Forget all internal state (integrators, estimates, filters)."""

    @abstractmethod
    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None:
        """Initialise the internal state so that the next output equals ``current_output``.

        Bumpless switching: a controller taking over at depth must keep the thrust that
        already holds the vehicle there. ``reference`` defaults to holding the sample.
        """

    @abstractmethod
    def step(self, sample: SensorSample, reference: Reference) -> Wrench:
        """One control period: the wrench to apply until the next sample."""

    def feedback(self, applied: Wrench, saturated: tuple[bool, bool]) -> None:
        """What the allocation made of the last output: the applied wrench, per-axis saturation.

        ``saturated`` is (depth, pitch): whether the heave or pitch demand was clipped.
        """
        self._applied = applied
        self._saturated = saturated

    def internal_state(self) -> dict[str, float]:
        """Integrators, estimates and flags for telemetry (flat, float values)."""
        return {}
