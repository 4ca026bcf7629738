"""The simulation engine: one step-able :class:`Simulation` serves real time and batch runs.

A fixed-step RK4 plant integrator (100 Hz by default: see ``docs/simulator.md`` for the
measured error that chose it) with the controller at its own period (100 ms) and a
zero-order hold on its output. Deterministic for a given seed. The operator server steps
the very same object by one control period at a time; :func:`run_scenario` loops it as
fast as it can.

Data flow of one control period: sensor packet -> controller -> allocation and saturation
-> thrusters (dead zone, hysteresis, lag) -> plant for one period -> next packet.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from acrov_core.plant import hydrostatics
from .frame import Frame
from .plant_outputs import Drive, TrueState
from acrov_core.controllers.base import ControlLaw, ControllerContext
from acrov_core.plant.environment import BuoyancyChange, EnvironmentParams, EventSchedule, Impact
from acrov_core.plant.kinematics import PITCH_GUARD_RAD, euler_rates, guarded_pitch
from acrov_core.recording.recorded_row import COLUMNS, row_from
from acrov_core.sensing.sensors import SensorParams, SensorSuite
from acrov_core.signals import Reference, SensorSample, Wrench
from acrov_core.plant.thruster_geometry import vertical_groups
from acrov_core.plant.thrusters import Allocation, ThrusterBank, ThrusterParams, allocate
from acrov_core.recording.timeseries import ImpactRecord, TimeSeries
from acrov_core.plant.vehicle import DynamicsConstants, PointLoad, VehicleParams, state_derivative
from acrov_core.plant.vertical_pair import VerticalPair

if TYPE_CHECKING:
    from .compiled_plant import CompiledPlant

__all__ = ["SimConfig", "Plant", "Frame", "Simulation", "ControlOutput", "control_period",
           "period_wrench", "allocate_wrench", "report_saturation", "Engine", "ENGINES"]

#: How the plant is integrated: ``"compiled"`` (numba, :mod:`acrov_core.closed_loop.compiled_plant`),
#: ``"python"`` (the reference), or ``"auto"``: compiled where the kernel covers the plant.
#: ``"python"`` is the default: numba is imported (0.5-0.75 s of CPU with a warm cache, far
#: more cold) only by a plant that asks for the compiled engine, which pays only for batches
#: (``acrov compare``, ``acrov bench``, campaigns); the server and one ``acrov run`` do not.
Engine = Literal["auto", "compiled", "python"]
ENGINES: tuple[str, ...] = ("auto", "compiled", "python")

_C45 = math.cos(math.pi / 4)


class SimConfig(BaseModel):
    """Everything physical about a simulated run."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    vehicle: VehicleParams = VehicleParams()
    thrusters: ThrusterParams = ThrusterParams()
    sensors: SensorParams = SensorParams()
    environment: EnvironmentParams = EnvironmentParams()
    plant_dt_s: float = Field(0.01, gt=0, le=0.02, allow_inf_nan=False, description="RK4 plant step [s]")

    @property
    def control_period_s(self) -> float:
        """The controller runs at the sensors' packet period [s]."""
        return self.sensors.period_s

    def controller_context(self) -> ControllerContext:
        return ControllerContext(vehicle=self.vehicle, thrusters=self.thrusters, period_s=self.control_period_s)


def _rk4(state: list[float], tau: list[float], force: tuple[float, float, float], c: DynamicsConstants,
         dt: float, loads: tuple[PointLoad, ...] = ()) -> list[float]:
    k1 = state_derivative(state, tau, force, c, loads)
    s2 = [x + 0.5 * dt * k for x, k in zip(state, k1)]
    k2 = state_derivative(s2, tau, force, c, loads)
    s3 = [x + 0.5 * dt * k for x, k in zip(state, k2)]
    k3 = state_derivative(s3, tau, force, c, loads)
    s4 = [x + dt * k for x, k in zip(state, k3)]
    k4 = state_derivative(s4, tau, force, c, loads)
    h = dt / 6.0
    return [x + h * (a + 2.0 * b + 2.0 * cc + d) for x, a, b, cc, d in zip(state, k1, k2, k3, k4)]


class Plant:
    """The simulated AC-ROV in its pool: dynamics, thrusters, sensors and events.

    Starts floating at rest, level, with the freeboard its buoyancy gives. ``engine`` chooses
    the integration of :meth:`advance` (:data:`Engine`); both give the same floats, the
    pure-Python one is the reference the compiled one is tested against.
    """

    def __init__(self, config: SimConfig, *, seed: int = 0, events: EventSchedule | None = None,
                 initial_depth_m: float | None = None, engine: Engine = "python") -> None:
        self.config = config
        self.events = events or EventSchedule()
        v = config.vehicle
        self.constants = DynamicsConstants.build(
            v,
            pool_depth_m=config.environment.pool_depth_m,
            bottom_stiffness_npm=config.environment.bottom_stiffness_npm,
            bottom_damping_nspm=config.environment.bottom_damping_nspm,
            current_earth_mps=config.environment.current_mps,
        )
        depth0 = hydrostatics.floating_depth(v.weight_n, v.buoyancy_n, v.hull_height_m) \
            if initial_depth_m is None else initial_depth_m
        self.state: list[float] = [0.0] * 12
        self.state[2] = hydrostatics.cb_depth(depth0, v.hull_height_m)
        self.t_s = 0.0
        self._steps = 0
        self.thrusters = ThrusterBank(config.thrusters)
        self.vertical_pair = config.thrusters.vertical_pair()  # built once: read every plant step
        self.sensors = SensorSuite(config.sensors, seed=seed)
        delay = int(round(config.sensors.latency_s / config.plant_dt_s))
        self._history: deque[tuple[float, ...]] = deque(maxlen=delay + 1)
        self._history.append(self._measurable())
        units = config.thrusters.units
        # A general geometry's columns of B (force, then moment about the CB) and mounts; None: the AC-ROV's eq. 7.4.
        self._columns: list[tuple[float, ...]] | None = None if units is None else \
            [(*u.axis, *u.moment_arm) for u in units]
        self._mounts: list[tuple[float, float, float]] | None = None if units is None else \
            [u.position_m for u in units]
        self.thrust_n: list[float] = [0.0] * config.thrusters.count
        self.immersion: list[float] = self._propeller_immersion()
        self.engine: Literal["compiled", "python"] = self._choose_engine(engine)
        self._compiled: CompiledPlant | None = None
        self._steps_in: dict[float, int] = {}

    def _choose_engine(self, engine: Engine) -> Literal["compiled", "python"]:
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
        if engine == "python":
            return "python"
        try:
            from acrov_core.closed_loop import compiled_plant
        except ModuleNotFoundError as exc:  # numba is the optional extra acrov[compiled]
            if exc.name not in ("numba", "llvmlite"):
                raise
            if engine == "compiled":
                raise ValueError("the compiled engine needs numba: pip install 'acrov[compiled]' (or use "
                                 "engine='python')") from None
            return "python"  # "auto" without numba: the reference engine, the same results, slower
        if compiled_plant.supports(self):
            return "compiled"
        if engine == "compiled":
            raise ValueError("the compiled engine does not cover Yoerger's propeller model: use engine='python'")
        return "python"

    # --- state views -----------------------------------------------------------------
    def _measurable(self) -> tuple[float, ...]:
        x, y, z, phi, theta, psi, u, v, w, p, q, r = self.state
        dphi, dtheta, dpsi = euler_rates(phi, theta, p, q, r)
        return (hydrostatics.top_depth(z, self.config.vehicle.hull_height_m), phi, theta, psi, dphi, dtheta, dpsi, x, y)

    def truth(self) -> TrueState:
        """The true state now."""
        s = self.state
        # R's third row and T_Theta's second, as J_entries computes them (the same guard and
        # operations), without its twelve other entries: this runs every control period.
        phi, theta = s[3], s[4]
        if not -PITCH_GUARD_RAD <= theta <= PITCH_GUARD_RAD:
            theta = guarded_pitch(theta)
        cphi, sphi, cth = math.cos(phi), math.sin(phi), math.cos(theta)
        r31, r32, r33, t22, t23 = -math.sin(theta), cth * sphi, cth * cphi, cphi, -sphi
        return TrueState(
            t_s=self.t_s, eta=tuple(s[:6]), nu=tuple(s[6:]),
            depth_m=hydrostatics.top_depth(s[2], self.config.vehicle.hull_height_m),
            depth_rate_mps=r31 * s[6] + r32 * s[7] + r33 * s[8], pitch_rate_radps=t22 * s[10] + t23 * s[11],
        )

    def sample(self) -> SensorSample:
        """The sensor packet delivered now (built from the state ``latency_s`` ago)."""
        d, phi, theta, psi, dphi, dtheta, dpsi, x, y = self._history[0]
        return self.sensors.measure(self.t_s, d, (phi, theta, psi), (dphi, dtheta, dpsi), (x, y))

    # --- events ----------------------------------------------------------------------
    def add_impact(self, impact: Impact) -> None:
        self.events.add_impact(impact)

    def add_buoyancy_change(self, change: BuoyancyChange) -> None:
        self.events.add_buoyancy_change(change)

    # --- integration -----------------------------------------------------------------
    def _propeller_immersion(self) -> list[float]:
        p = self.config.thrusters
        z, phi, theta = self.state[2], self.state[3], self.state[4]
        cth, sth, cphi = math.cos(theta), math.sin(theta), math.cos(phi)
        d = p.propeller_diameter_m
        if self._mounts is not None:  # each mount's depth: z plus the third row of R times its position
            sphi = math.sin(phi)
            return [hydrostatics.immersion_fraction(z - sth * x + cth * sphi * y + cth * cphi * zu, d)
                    for x, y, zu in self._mounts]
        horizontal = hydrostatics.immersion_fraction(z + cth * cphi * p.horizontal_mount_z_m, d)
        front = hydrostatics.immersion_fraction(z - sth * p.l1_m + cth * cphi * p.vertical_mount_z_m, d)
        rear = hydrostatics.immersion_fraction(z + sth * p.l1_m + cth * cphi * p.vertical_mount_z_m, d)
        return [horizontal] * 4 + [front, rear]

    def _body_wrench(self, forces: list[float]) -> list[float]:
        if self._columns is not None:
            tau = [0.0] * 6
            for f, k, col in zip(forces, self.immersion, self._columns):
                fk = f * k
                for j in range(6):
                    tau[j] += fk * col[j]
            return tau
        f1, f2, f3, f4, f5, f6 = (f * k for f, k in zip(forces, self.immersion))
        p = self.config.thrusters
        s = _C45
        tau_z, tau_theta = self.vertical_pair.combine(f5, f6)
        return [s * (f1 - f2 - f3 + f4), s * (f1 + f2 + f3 + f4), tau_z, 0.0,
                tau_theta, p.l2_m * s * (f1 - f2 + f3 - f4)]

    def advance(self, duration_s: float, thrust_command_n: np.ndarray | list[float]) -> None:
        """Integrate for ``duration_s`` with the (saturated) thruster command held."""
        dt = self.config.plant_dt_s
        n = self.plant_steps(duration_s)
        command = (thrust_command_n.tolist() if isinstance(thrust_command_n, np.ndarray)
                   else [float(c) for c in thrust_command_n])
        c = self.constants
        self.thrusters.command(command)
        if self.engine == "compiled":
            self._advance_compiled(n, dt)
            return
        for _ in range(n):
            added = self.events.buoyancy_due(self.t_s)
            if added:
                c.buoyancy += added
            forces = self.thrusters.step(dt)
            self.immersion = self._propeller_immersion()
            tau = self._body_wrench(forces)
            force, loads = self.events.load(self.t_s + 0.5 * dt)
            self.state = _rk4(self.state, tau, force, c, dt, loads)
            self._steps += 1
            self.t_s = self._steps * dt
            self._history.append(self._measurable())
        self.thrust_n = list(self.thrusters.force_n)

    def drive(self, wrench: Wrench, horizontal: tuple[float, float, float], duration_s: float) -> Drive:
        """Allocate ``wrench`` to the thrusters and :meth:`advance` for ``duration_s`` with it.

        Parameters
        ----------
        wrench : Wrench
            Heave force [N] and pitch moment [N m] asked of the vertical pair.
        horizontal : tuple of float
            Surge force [N], sway force [N] and yaw moment [N m].
        duration_s : float
            How long the thrusts are held [s] (a control period).

        Returns
        -------
        Drive
            :func:`allocate_wrench`'s allocation, applied wrench and cut axes, and the
            :meth:`truth` before the period. The compiled engine computes all of it in one
            call (:func:`~acrov_core.closed_loop.compiled_plant.period_kernel`), the same floats.
        """
        if self.engine == "compiled":
            return self._compiled_plant().drive(wrench, horizontal, self.plant_steps(duration_s))
        alloc, applied, saturated = allocate_wrench(wrench, horizontal, thrusters=self.config.thrusters,
                                                    pair=self.vertical_pair)
        truth = self.truth()
        self.advance(duration_s, alloc.thrust_n)
        return Drive(allocation=alloc, applied=applied, saturated=saturated, truth=truth)

    def plant_steps(self, duration_s: float) -> int:
        """RK4 steps of ``plant_dt_s`` in ``duration_s`` [s] (at least one)."""
        steps = self._steps_in.get(duration_s)
        if steps is None:  # one duration, every control period: computed once
            steps = self._steps_in[duration_s] = max(1, int(round(duration_s / self.config.plant_dt_s)))
        return steps

    def _compiled_plant(self) -> CompiledPlant:
        """The compiled engine's glue, made at the first compiled call (numba is imported then)."""
        if self._compiled is None:
            if self.config.thrusters.units is None:
                from .compiled_plant import CompiledPlant

                self._compiled = CompiledPlant(self)
            else:  # a general geometry: the kernels that take it as arrays
                from .compiled_geometry import CompiledGeometryPlant

                self._compiled = CompiledGeometryPlant(self)
        return self._compiled

    def _advance_compiled(self, n: int, dt: float) -> None:
        """:meth:`advance`'s loop in one compiled call (:class:`~acrov_core.closed_loop.compiled_plant.CompiledPlant`)."""
        self._compiled_plant().advance(n, dt)
        self.thrust_n = list(self.thrusters.force_n)

    @property
    def effective_thrust_n(self) -> list[float]:
        """Actual forces scaled by the propellers' immersion [N]."""
        return [f * k for f, k in zip(self.thrust_n, self.immersion)]


class _Recorder:
    """Collects frames into a :class:`TimeSeries` (rows of plain floats, arrays at the end).

    The scalar row is :func:`~acrov_core.recording.recorded_row.row_from`'s, the one the server records too.
    A compiled loop's periods come as whole arrays (:meth:`add_block`), kept in order among the rows.
    """

    def __init__(self) -> None:
        self.rows: list[tuple[float, ...]] = []
        self.thrust: list[list[float]] = []
        self.cmd: list[np.ndarray] = []
        self.sat: list[np.ndarray] = []
        self.internals: dict[str, list[float]] = {}
        self._segments: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self._length = 0  # periods recorded, rows and blocks

    def add(self, f: Frame) -> None:
        self.rows.append(row_from(f.t_s, truth=f.truth, measured=f.sample, reference=f.reference, commanded=f.wrench))
        self.thrust.append(f.thrust_n)
        self.cmd.append(f.allocation.thrust_n)
        self.sat.append(f.allocation.saturated)
        self._length += 1
        internals, columns = f.internals, self.internals
        if internals.keys() == columns.keys():  # the usual period: the same estimates as the last
            for key, value in internals.items():
                columns[key].append(value)
            return
        n = self._length - 1
        for key, value in f.internals.items():
            column = self.internals.setdefault(key, [math.nan] * n)
            column.append(value)
        for column in self.internals.values():
            if len(column) < n + 1:
                column.append(math.nan)

    def add_block(self, scalars: np.ndarray, thrust_n: np.ndarray, thrust_cmd_n: np.ndarray, saturated: np.ndarray,
                  internals: dict[str, np.ndarray]) -> None:
        """Periods recorded as arrays (a compiled loop's): ``scalars`` (periods, len(COLUMNS)), per thruster the rest."""
        self._flush()
        self._segments.append((scalars, thrust_n, thrust_cmd_n, saturated))
        n, m = self._length, len(scalars)
        self._length += m
        for key, values in internals.items():
            self.internals.setdefault(key, [math.nan] * n).extend(values.tolist())
        for column in self.internals.values():
            if len(column) < n + m:
                column.extend([math.nan] * (n + m - len(column)))

    def _flush(self) -> None:
        """The rows so far as a segment of arrays (before a block, and at the end)."""
        if not self.rows:
            return
        rows = len(self.rows)
        self._segments.append((np.array(self.rows, dtype=float).reshape(rows, len(COLUMNS)),
                               np.array(self.thrust, dtype=float).reshape(rows, -1),
                               np.array(self.cmd, dtype=float).reshape(rows, -1),
                               np.array(self.sat, dtype=bool).reshape(rows, -1)))
        self.rows, self.thrust, self.cmd, self.sat = [], [], [], []

    def timeseries(self, impacts: list[ImpactRecord], limit_n: float, *, count: int = 6,
                   groups: tuple[tuple[int, ...], tuple[int, ...]] = ((4,), (5,))) -> TimeSeries:
        self._flush()
        parts = self._segments

        def joined(i: int, width: int, dtype: type) -> np.ndarray:
            if len(parts) == 1:
                return parts[0][i].reshape(-1, width)
            return np.concatenate([p[i].reshape(-1, width) for p in parts]) if parts \
                else np.zeros((0, width), dtype=dtype)

        cols = joined(0, len(COLUMNS), float).T
        ts = TimeSeries.from_scalars(
            list(cols),
            thrust_n=joined(1, count, float),
            thrust_cmd_n=joined(2, count, float),
            saturated=joined(3, count, bool),
            internals={k: np.array(v, dtype=float) for k, v in self.internals.items()},
            impacts=impacts,
            thrust_limit_n=limit_n,
        )
        ts.front_columns, ts.rear_columns = groups
        return ts


ReferenceSource = Callable[[float], Reference]
SensorStage = Callable[[SensorSample, float], SensorSample]


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """What one control period decides, before the thrusters run it."""

    wrench: Wrench
    allocation: Allocation
    applied: Wrench
    internals: dict[str, float]


def control_period(controller: ControlLaw | None, sample: SensorSample, reference: Reference, *,
                   manual: Wrench | None, horizontal: tuple[float, float, float], thrusters: ThrusterParams,
                   pair: VerticalPair) -> ControlOutput:
    """One period's decision: the controller (or ``manual``), allocation and saturation, the controller's feedback.

    The simulator and the hardware backend both call this, so the real vehicle is flown by
    exactly the arithmetic that ``acrov run`` checks.

    Parameters
    ----------
    controller : ControlLaw or None
        The depth-pitch controller; None flies on ``manual`` only.
    sample : SensorSample
        What the sensors delivered for this period.
    reference : Reference
        The period's reference.
    manual : Wrench or None
        Apply this wrench instead of the controller's (manual flight, disarmed = zero).
    horizontal : tuple of float
        Surge force [N], sway force [N] and yaw moment [N m].
    thrusters : ThrusterParams
        Geometry and limits of the allocation.
    pair : VerticalPair
        The vertical thrusters' wrench map (the applied wrench after saturation).

    Returns
    -------
    ControlOutput
    """
    wrench = period_wrench(controller, sample, reference, manual=manual)
    alloc, applied, saturated = allocate_wrench(wrench, horizontal, thrusters=thrusters, pair=pair)
    internals = report_saturation(controller, applied, saturated, manual=manual)
    return ControlOutput(wrench=wrench, allocation=alloc, applied=applied, internals=internals)


def period_wrench(controller: ControlLaw | None, sample: SensorSample, reference: Reference, *,
                  manual: Wrench | None) -> Wrench:
    """:func:`control_period`'s first stage: the controller's wrench, or ``manual`` (zero without either)."""
    if manual is not None or controller is None:
        return manual or Wrench(0.0, 0.0)
    return controller.step(sample, reference)


def allocate_wrench(wrench: Wrench, horizontal: tuple[float, float, float], *, thrusters: ThrusterParams,
                    pair: VerticalPair) -> tuple[Allocation, Wrench, tuple[bool, bool]]:
    """:func:`control_period`'s second stage: the allocation, the wrench it applies, and which axes it cut.

    Returns
    -------
    (Allocation, Wrench, (bool, bool))
        The thrusts (:func:`~acrov_core.plant.thrusters.allocate`), the vertical pair's wrench after
        saturation, and whether heave and pitch were cut (by more than 1e-9).
    """
    alloc = allocate(wrench.tau_z_n, wrench.tau_theta_nm, *horizontal, thrusters, pair=pair)
    if alloc.applied is not None:  # a general geometry: B f's heave and pitch
        applied = Wrench(*alloc.applied)
    else:
        f5, f6 = float(alloc.thrust_n[4]), float(alloc.thrust_n[5])
        applied = Wrench(*pair.combine(f5, f6))
    saturated = (abs(applied.tau_z_n - wrench.tau_z_n) > 1e-9,
                 abs(applied.tau_theta_nm - wrench.tau_theta_nm) > 1e-9)
    return alloc, applied, saturated


def report_saturation(controller: ControlLaw | None, applied: Wrench, saturated: tuple[bool, bool], *,
                      manual: Wrench | None) -> dict[str, float]:
    """:func:`control_period`'s last stage: the controller learns what was applied; its internals.

    A controller that did not fly this period (``manual``) is not told: it did not ask for that wrench.
    """
    if controller is None:
        return {}
    if manual is None:
        controller.feedback(applied, saturated)
    return controller.internal_state()


class Simulation:
    """A vehicle, its controller and a reference source, stepped one control period at a time.

    Parameters
    ----------
    config : SimConfig
        The physics.
    controller : ControlLaw or None
        The depth-pitch controller; None flies on ``manual`` wrenches only.
    reference : callable or None
        ``t_s -> Reference`` (e.g. ``Trajectory.reference``); None holds the start.
    seed : int
        Seeds the sensor noise: the same seed gives the same run.
    events : EventSchedule or None
        Impacts and buoyancy changes.
    record : bool
        Keep every frame for :meth:`timeseries`.
    sensor_stage : callable or None
        ``(packet, t_s) -> packet``: what stands between the sensors and the controller (the
        server's injected faults and packet check); None: the packet as measured.
    engine : {"auto", "compiled", "python"}
        The plant's integration (:class:`Plant`, default ``"python"``, :data:`Engine`): the
        same floats either way.
    """

    def __init__(self, config: SimConfig | None = None, controller: ControlLaw | None = None, *,
                 reference: ReferenceSource | None = None, seed: int = 0, events: EventSchedule | None = None,
                 record: bool = True, sensor_stage: SensorStage | None = None, engine: Engine = "python") -> None:
        self.config = config or SimConfig()
        self.plant = Plant(self.config, seed=seed, events=events, engine=engine)
        self.controller = controller
        self._compile_kernels(controller)
        self.reference_source = reference
        self.seed = seed
        self._recorder = _Recorder() if record else None
        self.sensor_stage = sensor_stage
        self._applied = Wrench(0.0, 0.0)
        self._last_sample: SensorSample | None = None
        self.last_frame: Frame | None = None

    @property
    def t_s(self) -> float:
        return self.plant.t_s

    @property
    def period_s(self) -> float:
        return self.config.control_period_s

    @property
    def applied(self) -> Wrench:
        """The wrench the thrusters were last commanded (after saturation)."""
        return self._applied

    def set_controller(self, controller: ControlLaw | None, *, reference: Reference | None = None) -> None:
        """Switch controllers bumplessly: the new one starts from the thrust now applied."""
        self._compile_kernels(controller)
        if controller is not None and self._last_sample is not None:
            controller.engage(self._last_sample, self._applied, reference)
        self.controller = controller

    def _compile_kernels(self, controller: ControlLaw | None) -> None:
        """A batch's controller runs its kernels compiled too (numba is imported already).

        On the compiled engine only: the reference engine (the server's, one ``acrov run``'s)
        imports no numba, and its controllers run their kernels interpreted (the same floats).
        """
        use = getattr(controller, "use_compiled_kernels", None)
        if use is not None and self.plant.engine == "compiled":
            # The whole-run loop's entry points registered first: compiled (or loaded) with the
            # controllers' in one go, not all loaded a second time at the first run().
            from . import loop_kernels  # noqa: F401

            use(True)

    def _reference(self, t_s: float, sample: SensorSample) -> Reference:
        if self.reference_source is not None:
            return self.reference_source(t_s)
        return Reference.hold(0.0, 0.0) if self.last_frame is None else self.last_frame.reference

    def step(self, *, reference: Reference | None = None, manual: Wrench | None = None,
             horizontal: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Frame:
        """One control period: sample, control (or ``manual``), allocate, advance.

        Parameters
        ----------
        reference : Reference or None
            Overrides the reference source for this period.
        manual : Wrench or None
            Apply this wrench instead of the controller's (manual flight, e-stop = zero).
        horizontal : tuple of float
            Pilot's surge force [N], sway force [N] and yaw moment [N m].
        """
        plant = self.plant
        sample = plant.sample()
        t = plant.t_s
        if self.sensor_stage is not None:
            sample = self.sensor_stage(sample, t)
        self._last_sample = sample
        ref = reference if reference is not None else self._reference(t, sample)
        # control_period's stages, the plant driven between the wrench and the controller's
        # feedback (the feedback only concerns the next period): on the compiled engine the
        # allocation, the truth and the plant steps are one call.
        wrench = period_wrench(self.controller, sample, ref, manual=manual)
        thrust_n = list(plant.thrust_n)
        drive = plant.drive(wrench, horizontal, self.period_s)
        internals = report_saturation(self.controller, drive.applied, drive.saturated, manual=manual)
        self._applied = drive.applied
        frame = Frame(t_s=t, sample=sample, truth=drive.truth, reference=ref, wrench=wrench, applied=drive.applied,
                      allocation=drive.allocation, thrust_n=thrust_n, internals=internals)
        if self._recorder is not None:
            self._recorder.add(frame)
        self.last_frame = frame
        return frame

    def run(self, duration_s: float) -> TimeSeries:
        """Step until ``duration_s`` of vehicle time and return the recorded series.

        On the compiled engine the periods run in one compiled call where
        :func:`~acrov_core.closed_loop.compiled_loop.unsupported` finds nothing against it (the
        same floats, every state left as the steps would leave it); else one :meth:`step` each.
        """
        n = int(round(duration_s / self.period_s))
        if n > 0 and self.plant.engine == "compiled":
            from .compiled_loop import run_periods  # numba is imported already on this engine

            if run_periods(self, n):  # the whole run in compiled calls, the same floats
                return self.timeseries()
        for _ in range(n):
            self.step()
        return self.timeseries()

    def timeseries(self) -> TimeSeries:
        """The frames recorded so far."""
        if self._recorder is None:
            raise RuntimeError("this Simulation was created with record=False")
        impacts = [ImpactRecord(i.t_s, i.force_n, i.duration_s, i.direction) for i in self.plant.events.impacts]
        th = self.config.thrusters
        if th.units is None:
            return self._recorder.timeseries(impacts, th.limit_n)
        return self._recorder.timeseries(impacts, th.limit_n, count=th.count, groups=vertical_groups(th.units))
