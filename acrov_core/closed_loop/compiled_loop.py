"""A batch run's periods in one compiled call: the glue between a :class:`Simulation` and :mod:`.loop_kernels`.

:meth:`Simulation.run <acrov_core.closed_loop.simulation.Simulation.run>` on the compiled
engine hands its periods to :func:`run_periods`, which packs what the loop reads (the plant's
work vector and parameters, the sensor history, the run's sensor noise drawn from the suite's
own generator in its order, the reference sampled at the periods' times, the controller's
arrays), calls the controller's loop entry point once (twice more around each period whose
allocation needs the geometry's priority solve, done here by the allocator the Python engine
uses), and puts everything back: the plant's, the sensors', the controller's and the
simulation's state as the periods would have left them one by one, and the recorded rows.
The same floats as the per-period path (``tests/core/closed_loop/test_compiled_loop.py``).

:func:`unsupported` says why a run keeps the per-period path: a controller without a loop entry
point (:data:`LAWS`), a sensor stage (the server's injected faults and packet check, Python
callables), packet dropouts (each draws a uniform between the packets' normals), a reference
source other than a plan (it might not be a pure function of time), or a controller told to run
its kernels interpreted.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any, Callable, Protocol

import numpy as np

from acrov_core.controllers.base import Controller
from acrov_core.controllers.kernel import compiled
from acrov_core.controllers.l1.family import L1Controller, L1Family
from acrov_core.controllers.l1_extended import L1ExtNPController, L1ExtPIDController, L1ExtSatController
from acrov_core.controllers.nasf import NASFController
from acrov_core.controllers.pid import PIDController
from acrov_core.plant.thrusters import Allocation
from acrov_core.recording.recorded_row import RecordedRow
from acrov_core.signals import Reference, SensorSample, Wrench
from acrov_core.trajectories.interpolation import PlanReference

from . import compiled_geometry, compiled_plant
from . import loop_kernels as lk
from .compiled_geometry import CompiledGeometryPlant
from .frame import Frame
from .plant_outputs import TrueState

__all__ = ["LAWS", "unsupported", "run_periods"]

#: Controller class -> the name of its loop entry point in :mod:`.loop_kernels`.
LAWS: dict[type[Controller[Any]], str] = {PIDController: "pid_run", NASFController: "nasf_run",
                                          L1Controller: "l1_run", L1ExtPIDController: "l1_run",
                                          L1ExtNPController: "l1_run", L1ExtSatController: "l1_run"}
_NO_STATE = np.zeros(0)
_NO_LAYOUT = np.zeros(0, dtype=np.int64)


class _Recorder(Protocol):
    def add_block(self, scalars: np.ndarray, thrust_n: np.ndarray, thrust_cmd_n: np.ndarray, saturated: np.ndarray,
                  internals: dict[str, np.ndarray]) -> None: ...


class Simulation(Protocol):
    """What the loop reads and writes of a :class:`~acrov_core.closed_loop.simulation.Simulation`.

    A protocol, so that this module imports nothing of the simulation (which imports this one).
    """

    plant: Any
    controller: Any
    reference_source: Callable[[float], Reference] | None
    sensor_stage: Any
    last_frame: Frame | None
    _applied: Wrench
    _last_sample: SensorSample | None

    @property
    def _recorder(self) -> _Recorder | None: ...
    @property
    def config(self) -> Any: ...
    @property
    def period_s(self) -> float: ...


def unsupported(sim: Simulation) -> str | None:
    """Why ``sim``'s periods cannot run in one compiled call, or None when they can."""
    if sim.plant.engine != "compiled":
        return "the plant runs on the Python engine"
    controller = sim.controller
    if controller is None or type(controller) not in LAWS:
        name = "none" if controller is None else getattr(controller, "name", type(controller).__name__)
        return f"the controller ({name}) has no loop kernel yet"
    if not controller.kernels_compiled:
        return "the controller was told to run its kernels interpreted (use_compiled_kernels(False))"
    if sim.sensor_stage is not None:
        return "a sensor stage (injected faults, the packet check) is Python"
    if sim.config.sensors.dropout_probability > 0.0:
        return "packet dropouts draw from the generator between the packets' noise"
    source = sim.reference_source
    if source is not None and not isinstance(getattr(source, "__self__", None), PlanReference):
        return "the reference source is not a plan's (it might not be a function of time alone)"
    return None


def _references(sim: Simulation, times: np.ndarray) -> np.ndarray:
    """(periods, 6): the reference at each time, Reference's fields in order (what step() would use)."""
    source = sim.reference_source
    if source is not None:
        plan: PlanReference = source.__self__  # type: ignore[attr-defined]
        r = plan.references(times)
        return np.column_stack([r.depth_m, r.pitch_rad, r.depth_rate_mps, r.pitch_rate_radps, r.depth_acc_mps2,
                                r.pitch_acc_radps2])
    held = Reference.hold(0.0, 0.0) if sim.last_frame is None else sim.last_frame.reference
    row = [getattr(held, f.name) for f in fields(Reference)]
    return np.tile(np.array(row, dtype=np.float64), (len(times), 1))


def _sense_vector(sim: Simulation) -> np.ndarray:
    p = sim.config.sensors
    est = sim.plant.sensors.estimator
    out = np.zeros(lk.SENSE_SIZE)
    out[lk.S_DEPTH_NOISE], out[lk.S_DEPTH_QUANTUM] = p.depth_noise_m, p.depth_quantum_m
    out[lk.S_ANGLE_NOISE], out[lk.S_ANGLE_QUANTUM] = p.angle_noise_rad, p.angle_quantum_rad
    out[lk.S_RATE_NOISE], out[lk.S_RATE_QUANTUM] = p.rate_noise_radps, p.rate_quantum_radps
    out[lk.S_ALPHA], out[lk.S_BETA], out[lk.S_PERIOD] = est.alpha, est.beta, est.period_s
    if est.depth_m is not None:
        out[lk.S_HAS_DEPTH], out[lk.S_DEPTH] = 1.0, est.depth_m
    out[lk.S_RATE] = est.rate_mps
    return out


def _history(sim: Simulation, periods: int, n: int) -> np.ndarray:
    """The measurable rows: the sensor history padded to ``delay + 1`` rows, then room for the periods'.

    The padding repeats the oldest row: a history not yet full delivers its oldest row, as a
    full one delivers the row ``delay`` steps back.
    """
    held = list(sim.plant._history)
    depth = sim.plant._history.maxlen or len(held)
    out = np.empty((depth + periods * n, 9))
    out[:depth - len(held)] = held[0]
    out[depth - len(held):depth] = held
    return out


def _layout(geometric: bool, count: int) -> np.ndarray:
    if geometric:
        thrust, _, saturated, _ = compiled_geometry.io_layout(count)
        return np.array([compiled_geometry.IO_APPLIED, compiled_geometry.IO_CUT, compiled_geometry.IO_TRUTH, thrust,
                         saturated, compiled_geometry.IO_SOLVE, 1, 12, 12 + 3 * count + 1], dtype=np.int64)
    return np.array([compiled_plant.IO_APPLIED, compiled_plant.IO_CUT, compiled_plant.IO_TRUTH,
                     compiled_plant.IO_THRUST, compiled_plant.IO_SATURATED, -1, 0, compiled_plant.WORK_FORCE,
                     compiled_plant.WORK_APPLIED], dtype=np.int64)


def run_periods(sim: Simulation, periods: int) -> bool:
    """``periods`` control periods of ``sim`` (``Simulation.step()`` each, no inputs) in compiled calls.

    Returns
    -------
    bool
        False, nothing done, if :func:`unsupported` names a reason: the caller steps them itself.
    """
    if periods <= 0 or unsupported(sim) is not None:
        return False
    controller = sim.controller
    assert isinstance(controller, (PIDController, NASFController, L1Family))
    plant = sim.plant
    glue = plant._compiled_plant()
    geometric = isinstance(glue, CompiledGeometryPlant)
    count = glue.count
    n = plant.plant_steps(sim.period_s)
    dt = sim.config.plant_dt_s
    steps0 = plant._steps
    work, pending, buoy, _ = glue._load(n)
    times = (np.arange(periods, dtype=np.int64) * n + steps0) * dt
    times[0] = plant.t_s
    noise = plant.sensors.noise_of(periods)
    assert noise is not None  # unsupported() refused dropouts
    inputs = np.empty((periods, lk.INPUT_SIZE))
    inputs[:, lk.I_NOISE:lk.I_NOISE + 7] = noise
    inputs[:, lk.I_REF:] = _references(sim, times)
    hist = _history(sim, periods, n)
    sense = _sense_vector(sim)
    arrays = controller.kernel_arrays()
    cp, cs = arrays[0], arrays[1]
    cl = arrays[2] if len(arrays) > 2 else _NO_LAYOUT
    kind, ca, params = (controller.loop_augmentation() if isinstance(controller, L1Family)
                        else (0, _NO_STATE, _NO_STATE))
    extra = lk.TERMS_SIZE + ca.shape[0] if isinstance(controller, L1Family) else 0
    cq = np.concatenate([[float(kind)], params])
    geo = glue.geometry if isinstance(glue, CompiledGeometryPlant) else np.zeros((0, compiled_geometry.GEO_SIZE))
    lay = _layout(geometric, count)
    pio = np.zeros(compiled_geometry.io_layout(count)[3] if geometric else compiled_plant.IO_SIZE)
    loop = np.zeros(lk.LOOP_SIZE)
    loop[lk.L_SAT_Z], loop[lk.L_SAT_THETA] = controller._saturated
    loop[lk.L_T] = plant.t_s
    loop[lk.L_USABLE] = -1.0
    if isinstance(controller, L1Family):
        loop[lk.L_SHAPED_Z], loop[lk.L_SHAPED_THETA] = controller._shaped
    packets = np.empty((periods, lk.PACKET_SIZE))
    truth = np.empty((periods, lk.TRUTH_SIZE))
    drive = np.empty((periods, lk.drive_size(count)))
    states = np.empty((periods, cs.shape[0] + extra))
    entry = getattr(compiled(), LAWS[type(controller)])
    while True:
        done = entry(cp, cs, cl, ca, cq, sense, work, glue.params, geo, lay, n, dt, steps0, buoy, glue._packed_impacts(),
                     hist, inputs, pio, loop, packets, truth, drive, states)
        if done == periods:
            break
        # the geometry's priority solve, by the Python engine's allocator, then the period resumed
        assert isinstance(glue, CompiledGeometryPlant)
        thrust, requested, _, _ = compiled_geometry.io_layout(count)
        asked = compiled_geometry.IO_ASKED
        pio[thrust:thrust + count] = glue.allocator.fit_by_priority(pio[asked:asked + 6].copy(),
                                                                    pio[requested:requested + count].copy())
        loop[lk.L_K0], loop[lk.L_RESUME] = done, 1.0
    if isinstance(controller, L1Family):
        last = int(loop[lk.L_USABLE])
        controller.resume_after(cp, Reference(*inputs[last, lk.I_REF:].tolist()) if last >= 0 else None,
                                (loop[lk.L_SHAPED_Z] != 0.0, loop[lk.L_SHAPED_THETA] != 0.0))
    _restore(sim, glue, work, pending, hist, loop, n * periods, sense, pio, lay, packets[-1], truth[-1],
             drive[-1], inputs[-1])
    if sim._recorder is not None:
        sim._recorder.add_block(_scalars(packets, truth, drive, inputs), drive[:, lk.D_THRUST:lk.D_THRUST + count],
                                drive[:, lk.D_THRUST + count:lk.D_THRUST + 2 * count],
                                drive[:, lk.D_THRUST + 2 * count:] != 0.0, controller.internal_columns(states))
    return True


def _restore(sim: Simulation, glue: Any, work: np.ndarray, pending: list[tuple[float, float]], hist: np.ndarray,
             loop: np.ndarray, steps: int, sense: np.ndarray, pio: np.ndarray, lay: np.ndarray, packet: np.ndarray,
             truth: np.ndarray, drive: np.ndarray, inputs: np.ndarray) -> None:
    """Every state as the periods would have left it: plant, sensors, controller, simulation (its last frame)."""
    plant, controller = sim.plant, sim.controller
    assert controller is not None
    work[lay[8]] = loop[lk.L_CONSUMED]  # the changes applied in all the periods, for _store
    glue._store(work, steps, pending, hist[hist.shape[0] - steps:], characteristic=True)
    plant.t_s = float(loop[lk.L_T])
    plant.thrust_n = list(plant.thrusters.force_n)
    p = packet.tolist()
    sample = SensorSample(t_s=p[lk.P_T], depth_m=p[lk.P_DEPTH], roll_rad=p[lk.P_ROLL], pitch_rad=p[lk.P_PITCH],
                          yaw_rad=p[lk.P_YAW], depth_rate_mps=p[lk.P_DEPTH_RATE], roll_rate_radps=p[lk.P_ROLL_RATE],
                          pitch_rate_radps=p[lk.P_PITCH_RATE], yaw_rate_radps=p[lk.P_YAW_RATE], x_m=p[lk.P_X],
                          y_m=p[lk.P_Y], valid=True)
    plant.sensors.resume_after(sample, float(sense[lk.S_DEPTH]) if sense[lk.S_HAS_DEPTH] != 0.0 else None,
                               float(sense[lk.S_RATE]))
    d = drive.tolist()
    applied = Wrench(d[lk.D_APPLIED], d[lk.D_APPLIED + 1])
    cut = (d[lk.D_CUT] != 0.0, d[lk.D_CUT + 1] != 0.0)
    controller.feedback(applied, cut)
    count = glue.count
    kept = pio.copy()
    thrust, saturated = int(lay[3]), int(lay[4])
    requested = thrust + count if lay[6] else compiled_plant.IO_REQUESTED
    alloc = Allocation(thrust_n=kept[thrust:thrust + count], requested_n=kept[requested:requested + count],
                       saturated=kept[saturated:saturated + count].astype(bool),
                       applied=(applied.tau_z_n, applied.tau_theta_nm) if lay[6] else None)
    s = truth.tolist()
    t_true = TrueState(t_s=p[lk.P_T], eta=tuple(s[:6]), nu=tuple(s[6:12]), depth_m=s[12],
                       depth_rate_mps=s[13], pitch_rate_radps=s[14])
    r = inputs[lk.I_REF:].tolist()
    reference = Reference(*r)
    frame = Frame(t_s=p[lk.P_T], sample=sample, truth=t_true, reference=reference,
                         wrench=Wrench(d[lk.D_WRENCH], d[lk.D_WRENCH + 1]), applied=applied, allocation=alloc,
                         thrust_n=d[lk.D_THRUST:lk.D_THRUST + count], internals=controller.internal_state())
    sim._applied = applied
    sim._last_sample = sample
    sim.last_frame = frame


def _scalars(packets: np.ndarray, truth: np.ndarray, drive: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """(periods, len(COLUMNS)): the recorded row of each period, from the loop's arrays, by each column's source."""
    where: dict[tuple[str, str | None], np.ndarray] = {
        ("t_s", None): packets[:, lk.P_T],
        ("truth", "depth_m"): truth[:, 12], ("truth", "x_m"): truth[:, 0], ("truth", "y_m"): truth[:, 1],
        ("truth", "roll_rad"): truth[:, 3], ("truth", "pitch_rad"): truth[:, 4], ("truth", "yaw_rad"): truth[:, 5],
        ("measured", "valid"): np.ones(len(packets)),
        ("commanded", "tau_z_n"): drive[:, lk.D_WRENCH], ("commanded", "tau_theta_nm"): drive[:, lk.D_WRENCH + 1],
    }
    for name, i in (("depth_m", lk.P_DEPTH), ("roll_rad", lk.P_ROLL), ("pitch_rad", lk.P_PITCH),
                    ("yaw_rad", lk.P_YAW), ("depth_rate_mps", lk.P_DEPTH_RATE), ("roll_rate_radps", lk.P_ROLL_RATE),
                    ("pitch_rate_radps", lk.P_PITCH_RATE), ("yaw_rate_radps", lk.P_YAW_RATE)):
        where[("measured", name)] = packets[:, i]
    for j, f in enumerate(fields(Reference)):
        where[("reference", f.name)] = inputs[:, lk.I_REF + j]
    return np.column_stack([where[(f.metadata["source"], f.metadata["attribute"])] for f in fields(RecordedRow)])
