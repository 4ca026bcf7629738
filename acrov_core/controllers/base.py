"""The controller interface shared by PID, NASF, L1 and the extended L1 family.

A controller turns one :class:`~acrov_core.signals.SensorSample` and one
:class:`~acrov_core.signals.Reference` into a :class:`~acrov_core.signals.Wrench`
[tau_z, tau_theta] once per control period. It knows nothing of the thrusters beyond what
:meth:`Controller.feedback` tells it after allocation (the applied wrench and which axis
saturated), which is what anti-windup and the L1 predictor need.

Gains are pydantic models (SI units in the field descriptions). :meth:`Controller.set_gains`
validates a full or partial change first and only then swaps it in, so a rejected edit
leaves the controller exactly as it was.

A controller class also describes itself to the tools, on the class, so that adding one is
adding a class to :mod:`~acrov_core.controllers.registry` and nothing else:

``name``, ``description``, ``Gains``
    How the CLI, the server and the console name it, and its gains model.
``colour``, ``estimates``
    Its line colour in ``acrov compare``'s figures and the :class:`Estimate` entries of its
    :meth:`~Controller.internal_state` worth plotting there.
:meth:`~Controller.linearisation`
    What its gains look like to the gain-edit stability check
    (:mod:`acrov_core.analysis.validation` has one check per :class:`Linearisation` kind).
:meth:`~Controller.depth_authority_terms`
    The heave thrust its depth law commands for a sustained depth error, term by term.
"""

from __future__ import annotations

import json
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, Literal, Mapping, NamedTuple, Protocol, TypeVar

from pydantic import BaseModel

from ..signals import Reference, SensorSample, Wrench
from .kernel import Kernels, compiled, interpreted
from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.plant.vehicle import VehicleParams

__all__ = [
    "Axis",
    "AXES",
    "G",
    "Controller",
    "ControlLaw",
    "ControllerContext",
    "Estimate",
    "Linearisation",
    "AuthorityTerm",
    "DepthLaw",
    "finite_or",
]

Axis = Literal["depth", "pitch"]
AXES: tuple[Axis, Axis] = ("depth", "pitch")

G = TypeVar("G", bound=BaseModel)
"""A controller's gains model."""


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


@dataclass(frozen=True, slots=True)
class Estimate:
    """One :meth:`Controller.internal_state` entry worth plotting (``acrov compare``'s estimates figure).

    Parameters
    ----------
    key : str
        The internal-state key.
    label : str
        Short label of the panel, e.g. ``"sigma_hat z"``.
    unit : str
        Unit of the plotted value, e.g. ``"N"``.
    scale : float
        Factor from the internal-state value to the plotted one.
    """

    key: str
    label: str
    unit: str
    scale: float = 1.0


@dataclass(frozen=True)
class Linearisation:
    """Base of what a controller's gains look like to the gain-edit stability check.

    One frozen dataclass per kind of law: :class:`~acrov_core.controllers.pid.PIDLinearisation`
    (discrete PID loops, checked by their margins),
    :class:`~acrov_core.controllers.nasf.NASFLinearisation` (the NASF error dynamics, checked by
    App. B's conditions) and :class:`~acrov_core.controllers.l1.L1Linearisation` (an L1 design and
    its fixed-gain loop). :mod:`acrov_core.analysis.validation` checks each kind; a controller
    whose law reduces to one of them returns it from :meth:`Controller.linearisation`.
    """


class AuthorityTerm(NamedTuple):
    """One part of a depth law's thrust for a sustained depth error."""

    label: str
    """How the message names it, e.g. ``"I over 30 s"``."""
    thrust_n: float
    """Its steady heave thrust [N]."""
    raise_gains: tuple[str, ...]
    """The gain fields that raise it."""


@dataclass(frozen=True)
class DepthLaw:
    """What a depth law commands for a sustained depth error (:meth:`Controller.depth_authority_terms`)."""

    terms: tuple[AuthorityTerm, ...]
    note: str = ""
    """What the figure leaves out, if the pilot should know."""


class ControlLaw(Protocol):
    """What the simulation steps: a :class:`Controller`, or a wrapper of one (the server's axis mixer)."""

    @property
    def name(self) -> str: ...

    def reset(self) -> None: ...

    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None: ...

    def step(self, sample: SensorSample, reference: Reference) -> Wrench: ...

    def feedback(self, applied: Wrench, saturated: tuple[bool, bool]) -> None: ...

    def internal_state(self) -> dict[str, float]: ...


class Controller(ABC, Generic[G]):
    """Base class of every depth-pitch controller, generic in its gains model ``G``.

    Subclasses set ``name``, ``Gains`` and ``description`` (and ``colour``, ``estimates`` if
    they have them), implement :meth:`reset`, :meth:`engage`, :meth:`step` and
    :meth:`internal_state`, and describe their law to the gain check by overriding
    :meth:`linearisation` and :meth:`depth_authority_terms`.
    """

    name: ClassVar[str]
    # The gains model, assigned on the class. Not a ClassVar: mypy allows no type variable
    # there, and this way ``controller.gains`` is typed as the subclass' own model.
    Gains: type[G]
    description: ClassVar[str] = ""
    colour: ClassVar[str | None] = None
    """Line colour in ``acrov compare``'s figures (a matplotlib colour; None: the next default)."""
    estimates: ClassVar[tuple[Estimate, ...]] = ()
    """The internal-state entries ``acrov compare`` plots beside the others' (Fig. 8.25)."""

    def __init__(self, gains: BaseModel | Mapping[str, Any] | None = None, *,
                 context: ControllerContext | None = None) -> None:
        self.context = context or ControllerContext()
        self._k: Kernels = interpreted()
        """The table of this controller's kernels (:mod:`.kernel`): interpreted unless switched."""
        self._gains = self._validated(gains if gains is not None else {})
        self._applied = Wrench(0.0, 0.0)
        self._saturated = (False, False)
        self.reset()

    # --- gains -----------------------------------------------------------------------
    @property
    def gains(self) -> G:
        """The active gains (a frozen pydantic model)."""
        return self._gains

    def _validated(self, gains: BaseModel | Mapping[str, Any]) -> G:
        if isinstance(gains, self.Gains):
            return gains
        if isinstance(gains, BaseModel):
            gains = gains.model_dump()
        return self.Gains.model_validate(dict(gains))

    def proposed_gains(self, changes: Mapping[str, Any]) -> G:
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

    def _on_gains_changed(self, old: G, new: G) -> None:
        """Hook for controllers whose state depends on the gains (keep the output continuous)."""

    # --- what the tools read ------------------------------------------------------------
    @classmethod
    def linearisation(cls, gains: G) -> Linearisation | None:
        """What these gains look like to the gain-edit stability check.

        Parameters
        ----------
        gains : G
            Validated gains of this controller.

        Returns
        -------
        Linearisation or None
            None (the default): no stability check exists for this controller. The gain
            validator then accepts a valid edit with an explicit warning on every edit that
            its gains are not checked against the margins, never silently.
        """
        return None

    @classmethod
    def depth_authority_terms(cls, gains: G, *, error_m: float, horizon_s: float,
                              floats_up: bool) -> DepthLaw | None:
        """The steady heave thrust the depth law commands for a sustained depth error, by term.

        Parameters
        ----------
        gains : G
            Validated gains of this controller.
        error_m : float
            The sustained depth error [m] (positive).
        horizon_s : float
            What integral and adaptive actions may build within [s].
        floats_up : bool
            The vehicle floats up (W - B <= 0): the thrust must push down.

        Returns
        -------
        DepthLaw or None
            None (the default) for a controller without a known depth law: no authority check.
        """
        return None

    # --- kernels -----------------------------------------------------------------------
    def use_compiled_kernels(self, on: bool = True) -> None:
        """Run this controller's kernels compiled by numba (``on``) or interpreted; the same floats.

        Batches switch them on (the simulation does, when its plant runs on the compiled engine);
        the server's 10 Hz loop keeps them interpreted (docs/simulator.md, "Controllers as kernels").
        A controller without kernels ignores it.

        Raises
        ------
        ModuleNotFoundError
            If ``on`` and numba is not installed.
        """
        self._k = compiled() if on else interpreted()

    @property
    def kernels_compiled(self) -> bool:
        """Whether this controller runs its kernels compiled."""
        return bool(self._k.compiled)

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
