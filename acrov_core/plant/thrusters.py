"""The AC-ROV's six thrusters: allocation (eq. 7.1-7.4), limits and their characteristic.

Sign convention. ``thrust_n[i]`` is the force of thruster i+1 along its own axis [N], with
the force coefficient K folded in (controllers output forces, the thruster layer maps them).
For the vertical thrusters 5 (front, x = +L1) and 6 (rear, x = -L1) positive means pushing
the vehicle *down*; from eq. 7.4 with the blade pitches Bp = [1, 1, -1, -1, -1, 1] of eq. 7.2,
tau_z = F5 + F6 and tau_theta = L1 (F6 - F5), and the motor commands are u5 = F5 / K and
u6 = -F6 / K; :class:`~acrov_core.plant.vertical_pair.VerticalPair` holds that split and its
saturation. Thrusters 1-4 (horizontal, at 45 deg, distance L2) keep eq. 7.4's columns:

    tau_x = c (F1 - F2 - F3 + F4),  tau_y = s (F1 + F2 + F3 + F4),
    tau_psi = L2 s (F1 - F2 + F3 - F4),  with c = cos(pi/4), s = sin(pi/4).

The real thrusters (Fig. 7.4, ch. 7.3.2) have a dead zone, a strong hysteresis, a response
that differs from motor to motor and a slow response; each effect is modelled and
configurable, and each can be turned off (set it to 0, or the gains to 1). Per thruster, the
command goes through:

1. hysteresis: a backlash (play) of width ``hysteresis_n``, a state: the output depends on
   the direction the command came from;
2. the dead zone (eq. 3.24): ``cut`` (today's: |F| < d gives 0, larger commands pass as
   they are, the offset removed in software as in ch. 7.3.2) or ``shift`` (Bessa's
   continuous dead zone, F - d sign(F) outside the zone);
3. the asymmetry: ``forward_gain[i]`` for a positive output, ``reverse_gain[i]`` for a
   negative one (Fig. 7.4: the non-linear zone differs for each motor);
4. the propeller's response, per thruster (``propeller_model``): ``lag``, a first-order
   lag of ``time_constant_s`` (0: today's static map), or ``yoerger``, the one-state shaft
   model of eq. 3.14 (:mod:`acrov_core.plant.propellers`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from enum import Enum
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ModelWrapValidatorHandler, model_validator

from .allocation import GeometryAllocator
from .propellers import YoergerParams, YoergerPropeller
from .thruster_geometry import AcrovLayout, ThrusterUnit, WrenchAxis, acrov_layout, acrov_units, equivalent_pair
from .vertical_pair import VerticalPair

__all__ = [
    "ThrusterParams",
    "SaturationPriority",
    "DeadZoneMode",
    "PropellerModel",
    "allocation_matrix",
    "allocate",
    "Allocation",
    "ThrusterBank",
    "VERTICAL",
    "ThrusterGeometry",
    "thruster_layout",
    "ARROW_M_PER_N",
    "arrow_m_per_n",
    "vertical_thrusters",
    "DEFAULT_SATURATION_ORDER",
    "allocator_for",
]

#: Indices of the vertical thrusters 5 and 6 in the 6-vectors.
VERTICAL = (4, 5)

NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
#: A thruster's gain on one side of its characteristic (dimensionless).
SideGain = Annotated[float, Field(gt=0, le=5, allow_inf_nan=False)]
#: Per thruster, in the order of ``units`` (six on the AC-ROV).
PerThrusterGain = tuple[SideGain, ...]
#: Depth first: the saturation order ``priority = "depth"`` means on a general geometry.
DEFAULT_SATURATION_ORDER: tuple[WrenchAxis, ...] = ("heave", "pitch", "roll", "yaw", "surge", "sway")
_LEGACY_KEYS = ("l1_m", "l2_m", "horizontal_mount_z_m", "vertical_mount_z_m", "limit_n")


class SaturationPriority(str, Enum):
    """How the vertical pair saturates: clip each thruster (the thesis), or keep depth first."""

    clip = "clip"
    depth = "depth"


class DeadZoneMode(str, Enum):
    """How commands outside the dead zone pass: unchanged (``cut``) or shifted by it (``shift``, eq. 3.24)."""

    cut = "cut"
    shift = "shift"


class PropellerModel(str, Enum):
    """A thruster's response: first-order ``lag`` (static map at 0 s) or Yoerger's one-state model (eq. 3.14)."""

    lag = "lag"
    yoerger = "yoerger"


PerThrusterModel = tuple[PropellerModel, ...]


class ThrusterParams(BaseModel):
    """Thruster geometry, limits and characteristic (ch. 7.3, Fig. 7.4; defaults are ours)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    limit_n: float = Field(1.1, gt=0, le=1000, allow_inf_nan=False,
                           description="Per-thruster force limit [N] (ch. 8.2); with units: the largest of theirs")
    l1_m: float = Field(0.06, gt=0, le=1, allow_inf_nan=False,
                        description="Lever arm L1 of thrusters 5 and 6 [m] (not given: our assumption)")
    l2_m: float = Field(0.06, gt=0, le=1, allow_inf_nan=False,
                        description="Lever arm L2 of thrusters 1-4 [m] (not given: our assumption)")
    dead_zone_n: NonNegative = Field(0.02, description="Commands below this magnitude give no thrust [N]")
    dead_zone_mode: DeadZoneMode = Field(DeadZoneMode.cut,
                                         description="'cut': larger commands pass unchanged; 'shift': reduced by the "
                                                     "dead zone (eq. 3.24)")
    hysteresis_n: NonNegative = Field(0.02, description="Backlash width of the force characteristic [N]")
    forward_gain: PerThrusterGain = Field((1.0,) * 6, min_length=1, max_length=16,
                                          description="Per thruster, gain on positive thrust (Fig. 7.4)")
    reverse_gain: PerThrusterGain = Field((1.0,) * 6, min_length=1, max_length=16,
                                          description="Per thruster, gain on negative thrust (Fig. 7.4)")
    time_constant_s: NonNegative = Field(0.05, description="First-order response time constant [s] (0: instant)")
    propeller_model: PerThrusterModel = Field(
        (PropellerModel.lag,) * 6, min_length=1, max_length=16, description="Per thruster: 'lag' (first order, time_constant_s) or 'yoerger' (eq. 3.14)")
    yoerger: YoergerParams = Field(YoergerParams(), description="Yoerger's model of the thrusters that use it")
    vertical_mount_z_m: float = Field(
        -0.06, ge=-0.5, le=0.5, allow_inf_nan=False,
        description="Body z of the vertical propellers' centre [m] (negative: towards the top of the hull)",
    )
    horizontal_mount_z_m: float = Field(0.0, ge=-0.5, le=0.5, allow_inf_nan=False,
                                        description="Body z of the horizontal propellers' centre [m]")
    propeller_diameter_m: float = Field(0.04, gt=0, le=0.5, allow_inf_nan=False,
                                        description="Propeller diameter [m], for partial immersion")
    priority: SaturationPriority = Field(SaturationPriority.clip,
                                         description="Vertical saturation: 'clip' each thruster or keep 'depth' first")
    units: tuple[ThrusterUnit, ...] | None = Field(
        None, min_length=1, max_length=16,
        description="[[thrusters.units]]: each thruster's mount, axis and limits (acrov_core.plant.thruster_geometry); "
                    "None: the AC-ROV's six of l1_m, l2_m, the mounts and limit_n")
    saturation_order: tuple[WrenchAxis, ...] = Field(
        DEFAULT_SATURATION_ORDER, min_length=1, max_length=6,
        description="With priority 'depth' on a general geometry: the axes kept first when thrusters saturate")

    @model_validator(mode="wrap")
    @classmethod
    def _geometry(cls, data: Any, handler: ModelWrapValidatorHandler["ThrusterParams"]) -> "ThrusterParams":
        """Units that are the AC-ROV's six become its legacy fields; other units set l1_m and limit_n.

        The AC-ROV's layout (:func:`~acrov_core.plant.thruster_geometry.acrov_layout`) is kept as its
        legacy parameters (``units`` None), so its allocation and integration stay today's.
        """
        model = handler(data)
        if not isinstance(data, dict):
            return model
        count = 6 if model.units is None else len(model.units)
        for key in ("forward_gain", "reverse_gain", "propeller_model"):
            if len(getattr(model, key)) != count:
                raise ValueError(f"{key}: one value per thruster, {count} (got {len(getattr(model, key))})")
        if len(set(model.saturation_order)) != len(model.saturation_order):
            raise ValueError("saturation_order: an axis appears twice")
        if model.units is None:
            return model
        layout = acrov_layout(model.units)
        if layout is not None:
            derived = layout._asdict()
            _check_derived(data, derived)
            return handler({**{k: v for k, v in data.items() if k != "units"}, **derived})
        pair = equivalent_pair(model.units)
        derived = {"l1_m": pair.l1_m, "limit_n": max(max(u.forward_n, -u.reverse_n) for u in model.units)}
        _check_derived(data, derived)
        return handler({**data, **derived})

    @property
    def count(self) -> int:
        """How many thrusters."""
        return 6 if self.units is None else len(self.units)

    def vertical_pair(self) -> VerticalPair:
        """The vertical pair of this configuration (its ``l1_m`` and ``limit_n``).

        On a general geometry (``units``), the pair with the same heave and pitch reach
        (:func:`~acrov_core.plant.thruster_geometry.equivalent_pair`): the BlueROV2 Heavy's four
        vertical thrusters act as a front and a rear pair of twice one T200's limit.
        """
        if self.units is not None:
            eq = equivalent_pair(self.units)
            return VerticalPair(l1_m=eq.l1_m, limit_n=eq.limit_n)
        return VerticalPair(l1_m=self.l1_m, limit_n=self.limit_n)

    @property
    def geometry_units(self) -> tuple[ThrusterUnit, ...]:
        """The thrusters as units (the AC-ROV's six from the legacy fields when ``units`` is None)."""
        if self.units is not None:
            return self.units
        return acrov_units(AcrovLayout(l1_m=self.l1_m, l2_m=self.l2_m, horizontal_mount_z_m=self.horizontal_mount_z_m,
                                       vertical_mount_z_m=self.vertical_mount_z_m, limit_n=self.limit_n))


def _check_derived(data: dict[str, Any], derived: dict[str, float]) -> None:
    """A legacy key given beside ``units`` must say what the units say (a scenario may not contradict them)."""
    for key, value in derived.items():
        given = data.get(key)
        if given is not None and isinstance(given, (int, float)) and abs(float(given) - value) > 1e-9 * max(1.0, abs(value)):
            raise ValueError(f"{key}: {given:g} contradicts [[thrusters.units]], which give {value:.6g} "
                             f"(remove the key or change the units)")


_C = math.cos(math.pi / 4)
_S = math.sin(math.pi / 4)

#: Arrow length per newton of thrust when a 3D view draws the AC-ROV's thrusters [m/N]: the
#: 1.1 N limit is about 1.5 hull lengths (the viser scene and the recordings' ``/scene``).
ARROW_M_PER_N = 0.2
#: The force [N] at which an arrow reaches its longest, 0.22 m (the AC-ROV's limit).
_ARROW_FULL_N = 1.1


def arrow_m_per_n(limit_n: float) -> float:
    """Arrow length per newton [m/N] for a vehicle whose largest thruster limit is ``limit_n`` [N].

    :data:`ARROW_M_PER_N` up to the AC-ROV's 1.1 N; a stronger vehicle's arrows scale down so
    that its limit draws the same 0.22 m (the BlueROV2 Heavy's 51.5 N T200: 4.3 mm/N), else
    its arrows would be metres long.
    """
    if not limit_n > _ARROW_FULL_N:
        return ARROW_M_PER_N
    return ARROW_M_PER_N * _ARROW_FULL_N / limit_n


def vertical_thrusters(params: "ThrusterParams") -> tuple[int, ...]:
    """The thrusters with a heave component (a heave entry in :func:`allocation_matrix`): 5 and 6 on the AC-ROV.

    What the server's saturation alerts and failsafes watch: the thrusters that give the
    autopilots' heave force and pitch moment. A thruster with no heave component makes a
    pitch moment only with surge (its axis horizontal, the moment its mount's height times
    its surge force: the BlueROV2's horizontals), which the allocation holds at the pilot's.
    """
    b = allocation_matrix(params)
    return tuple(i for i in range(b.shape[1]) if abs(b[2, i]) > 1e-12)


@dataclass(frozen=True, slots=True)
class ThrusterGeometry:
    """Where thruster i acts in the body frame [m] and which way its positive force pushes (unit vector)."""

    position: tuple[float, float, float]
    direction: tuple[float, float, float]


def thruster_layout(params: ThrusterParams) -> list[ThrusterGeometry]:
    """Body-frame (x forward, y starboard, z down) mounts and force directions of thrusters 1-6.

    Vertical 5 (front, x = +L1) and 6 (rear) push down (+z) for a positive force. The
    horizontal ones reproduce eq. 7.4's columns, tau_x = c (F1 - F2 - F3 + F4),
    tau_y = s (F1 + F2 + F3 + F4), tau_psi = L2 s (F1 - F2 + F3 - F4): directions
    (c, s), (-c, s), (-c, s), (c, s) at the corners (+-L2/2, +-L2/2) (any point on the line
    of action gives the same wrench; the corners are the drawable choice).
    """
    if params.units is not None:
        return [ThrusterGeometry(u.position_m, u.axis) for u in params.units]
    c = s = _C
    h, zh, zv = 0.5 * params.l2_m, params.horizontal_mount_z_m, params.vertical_mount_z_m
    return [
        ThrusterGeometry((h, -h, zh), (c, s, 0.0)),
        ThrusterGeometry((-h, -h, zh), (-c, s, 0.0)),
        ThrusterGeometry((h, h, zh), (-c, s, 0.0)),
        ThrusterGeometry((-h, h, zh), (c, s, 0.0)),
        ThrusterGeometry((params.l1_m, 0.0, zv), (0.0, 0.0, 1.0)),
        ThrusterGeometry((-params.l1_m, 0.0, zv), (0.0, 0.0, 1.0)),
    ]


def allocation_matrix(params: ThrusterParams) -> np.ndarray:
    """The 6xn matrix B with tau = B thrust_n (eq. 7.4 with K folded in, vertical sign flipped).

    On a general geometry, :func:`~acrov_core.plant.thruster_geometry.geometry_matrix` of the units.
    """
    if params.units is not None:
        return allocator_for(params).matrix.copy()
    l1, l2 = params.l1_m, params.l2_m
    return np.array(
        [
            [_C, -_C, -_C, _C, 0.0, 0.0],
            [_S, _S, _S, _S, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 1.0, 1.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, -l1, l1],
            [l2 * _S, -l2 * _S, l2 * _S, -l2 * _S, 0.0, 0.0],
        ]
    )


@dataclass(frozen=True, slots=True)
class Allocation:
    """Result of :func:`allocate`: per-thruster forces after saturation, and what saturated.

    A plain record (not a pydantic model): one is made every control period, and it only
    carries what :func:`allocate` computed.
    """

    thrust_n: np.ndarray
    requested_n: np.ndarray
    saturated: np.ndarray
    #: Heave force [N] and pitch moment [N m] the thrusts give, on a general geometry (None: the
    #: vertical pair's, ``VerticalPair.combine`` of thrusters 5 and 6).
    applied: tuple[float, float] | None = None


@functools.lru_cache(maxsize=32)
def _allocator(units: tuple[ThrusterUnit, ...], order: tuple[str, ...]) -> GeometryAllocator:
    return GeometryAllocator(units, order)


def allocator_for(params: ThrusterParams) -> GeometryAllocator:
    """The :class:`~acrov_core.plant.allocation.GeometryAllocator` of a general geometry (built once per geometry)."""
    order: tuple[str, ...] = () if params.priority is SaturationPriority.clip else tuple(params.saturation_order)
    return _allocator(params.geometry_units, order)


def _allocate_geometry(tau_z: float, tau_theta: float, surge: float, sway: float, yaw: float,
                       params: ThrusterParams) -> Allocation:
    """:func:`allocate` on a general geometry: roll held at 0, the allocator's pseudo-inverse and priorities."""
    out = allocator_for(params).allocate(np.array([surge, sway, tau_z, 0.0, tau_theta, yaw], dtype=float))
    return Allocation(thrust_n=out.thrust_n, requested_n=out.requested_n, saturated=out.saturated,
                      applied=(float(out.applied[2]), float(out.applied[4])))


def allocate(tau_z: float, tau_theta: float, surge: float, sway: float, yaw: float,
             params: ThrusterParams, *, pair: VerticalPair | None = None) -> Allocation:
    """Map the wrench to the six thrusters and saturate them (eq. 7.1-7.4).

    Parameters
    ----------
    tau_z, tau_theta : float
        Heave force [N] (positive down) and pitch moment [N m] (positive nose-up).
    surge, sway, yaw : float
        Surge and sway forces [N] and yaw moment [N m] from the pilot.
    params : ThrusterParams
    pair : VerticalPair, optional
        ``params.vertical_pair()``, if the caller holds it (the simulator does).

    Returns
    -------
    Allocation
        ``requested_n`` before and ``thrust_n`` after saturation; ``saturated`` per thruster.
    """
    if params.units is not None:
        return _allocate_geometry(tau_z, tau_theta, surge, sway, yaw, params)
    limit = params.limit_n
    if pair is None:
        pair = params.vertical_pair()
    depth_first = params.priority is SaturationPriority.depth
    if depth_first:
        fit = pair.fit_depth_first(tau_z, tau_theta)
        f5, f6 = fit.f_front_n, fit.f_rear_n
    else:
        f5, f6 = pair.split(tau_z, tau_theta)
    # Pseudo-inverse of the horizontal 3x4 block of eq. 7.4: rows are orthogonal.
    a = surge / (4 * _C)
    b = sway / (4 * _S)
    c = yaw / (4 * params.l2_m * _S)
    # Six plain floats, not small arrays: this runs every control period, and numpy's per-call
    # cost on six elements is many times the arithmetic (the same operations as np.clip).
    requested = [r if math.isfinite(r) else 0.0 for r in (a + b + c, -a + b - c, -a + b + c, a + b - c, f5, f6)]
    low = -limit
    thrust = [low if r < low else (limit if r > limit else r) for r in requested]
    edge = limit * (1.0 - 1e-9)
    saturated = [abs(r) >= edge for r in requested]
    if depth_first:
        # The fit never exceeds the limit: a thruster counts as saturated if the plain split would.
        v5, v6 = pair.split(tau_z, tau_theta)
        saturated[4] = abs(v5) > limit * (1.0 + 1e-9) or saturated[4]
        saturated[5] = abs(v6) > limit * (1.0 + 1e-9) or saturated[5]
    return Allocation(thrust_n=np.array(thrust), requested_n=np.array(requested),
                      saturated=np.array(saturated, dtype=bool))


class ThrusterBank:
    """The thrusters' characteristic and response (see the module docstring for the chain).

    A handle with state (the backlash position, the actual forces, the Yoerger shaft speeds);
    step it once per plant step with the saturated command.
    """

    def __init__(self, params: ThrusterParams) -> None:
        self.params = params
        self.count = params.count
        self._backlash = [0.0] * self.count
        self._target = [0.0] * self.count
        self.force_n = [0.0] * self.count
        self._shift = params.dead_zone_mode is DeadZoneMode.shift
        self._asymmetric = any(g != 1.0 for g in (*params.forward_gain, *params.reverse_gain))
        # Only the thrusters on Yoerger's model cost anything beyond the lag (App. E: none).
        self.propellers: dict[int, YoergerPropeller] = {
            i: YoergerPropeller(params.yoerger) for i, m in enumerate(params.propeller_model)
            if m is PropellerModel.yoerger
        }

    def reset(self, force_n: list[float] | None = None) -> None:
        """Set the actual forces (and the characteristic's memory) [N]."""
        f = list(force_n) if force_n is not None else [0.0] * self.count
        self.force_n = f
        self._backlash = list(f)
        self._target = list(f)
        for i, prop in self.propellers.items():
            prop.set_thrust(f[i])

    def characteristic(self, command_n: float, i: int) -> float:
        """Hysteresis (backlash), dead zone and side gain of thruster i for one command [N]."""
        p = self.params
        half = 0.5 * p.hysteresis_n
        pos = self._backlash[i]
        if command_n > pos + half:
            pos = command_n - half
        elif command_n < pos - half:
            pos = command_n + half
        self._backlash[i] = pos
        d = p.dead_zone_n
        if abs(pos) < d:
            return 0.0
        out = (pos - d if pos > 0.0 else pos + d) if self._shift else pos
        if self._asymmetric:
            out *= p.forward_gain[i] if out > 0.0 else p.reverse_gain[i]
        return out

    @property
    def target_n(self) -> list[float]:
        """The forces the response is heading for: the last command through the characteristic [N]."""
        return self._target

    @property
    def backlash_n(self) -> list[float]:
        """The characteristic's memory: each thruster's position in its backlash [N]."""
        return self._backlash

    def set_commanded(self, target_n: list[float], backlash_n: list[float]) -> None:
        """What :meth:`command` leaves, computed elsewhere (the compiled plant runs the same characteristic)."""
        self._target = list(target_n)
        self._backlash = list(backlash_n)

    def command(self, command_n: np.ndarray | list[float]) -> None:
        """Take a new (saturated) command through the dead zone and backlash.

        The command is held for a whole control period, so the characteristic runs once per
        period, not once per plant step.
        """
        # characteristic() for every thruster in one loop (the same operations, its
        # attribute reads hoisted: this runs every control period).
        p = self.params
        half, d, shift, asym = 0.5 * p.hysteresis_n, p.dead_zone_n, self._shift, self._asymmetric
        backlash = self._backlash
        target = [0.0] * self.count
        for i in range(self.count):
            c = float(command_n[i])
            pos = backlash[i]
            if c > pos + half:
                pos = c - half
            elif c < pos - half:
                pos = c + half
            backlash[i] = pos
            if abs(pos) < d:
                continue
            out = (pos - d if pos > 0.0 else pos + d) if shift else pos
            if asym:
                out *= p.forward_gain[i] if out > 0.0 else p.reverse_gain[i]
            target[i] = out
        self._target = target

    def step(self, dt_s: float) -> list[float]:
        """Advance the response by ``dt_s`` towards the commanded forces.

        Returns the *mean* force of each thruster over the step [N]: the exact integral of
        the first-order response, so a plant step that holds it gets the right impulse
        (holding the end value instead makes the integrator first-order accurate); on
        Yoerger's model, Simpson's rule on its exact shaft speed.
        """
        tc = self.params.time_constant_s
        decay = 0.0 if tc <= 0.0 else math.exp(-dt_s / tc)
        mean_gain = 0.0 if tc <= 0.0 else tc / dt_s * (1.0 - decay)
        forces = self.force_n
        mean = [0.0] * self.count
        for i, target in enumerate(self._target):
            gap = forces[i] - target
            mean[i] = target + gap * mean_gain
            forces[i] = target + gap * decay
        for i, prop in self.propellers.items():
            mean[i] = prop.advance(prop.torque_for_thrust(self._target[i]), dt_s)
            forces[i] = prop.thrust_n
        return mean
