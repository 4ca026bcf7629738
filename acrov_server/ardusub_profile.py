"""The BlueROV2's thesis profile flown through the ArduSub backend in process, and on the plain simulator.

For the test and the benchmark that compare them (``tests/server/test_ardusub_profile.py``,
``benchmarks/ardusub_profiles.py --in-process``): the emulated ArduSub without a missed sample (in
lock step with the backend's answers, or its physics paced at ``time_scale``; its GCS failsafe fed
at 1 Hz of its time), the backend stepped after each ATTITUDE as the control loop paces it, so
every period answers its own sample; the simulator flies the same plan with the same controller. Both are scored on the depth
the sensor reported, both start at rest at the plan's start (the emulator's reset after the arm),
and both controllers start as made (neither engaged).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from acrov_core.closed_loop.simulation import Frame
from acrov_core.controllers.registry import make_controller
from acrov_core.experiments.metrics import compute_metrics
from acrov_core.experiments.runner import build_simulation
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.plant.thruster_geometry import ThrusterUnit, vertical_groups
from acrov_core.recording.recorded_row import COLUMNS, row_from
from acrov_core.recording.timeseries import TimeSeries
from acrov_core.signals import Wrench

from .backends.ardusub import ArdusubBackend
from .emulator.ardusub_vehicle import ArdusubVehicle

__all__ = ["ArdusubFlight", "ardusub_flight", "fly_through_ardusub", "fly_on_simulator", "depth_metrics", "series_of"]

_ZERO = Wrench(0.0, 0.0)
_GUARD_S = 20.0
#: In lock step: the emulator's pace before the backend answers, and the backend's GCS HEARTBEAT's
#: (1 Hz of this scale: well inside FS_GCS_TIMEOUT however fast the lock step runs).
_LOCKSTEP_SCALE = 20.0


def _until(condition: Callable[[], bool], what: str) -> None:
    """Wait for ``condition`` (a guard against a hung vehicle, not a timing)."""
    deadline = time.monotonic() + _GUARD_S
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError(f"{what}: not within {_GUARD_S:g} s")


def series_of(frames: list[Frame], units: tuple[ThrusterUnit, ...], limit_n: float) -> TimeSeries:
    """The frames as the simulator's recorder makes them (the server's recorded row)."""
    rows = [row_from(f.t_s, truth=f.truth, measured=f.sample, reference=f.reference, commanded=f.wrench)
            for f in frames]
    n = len(units)
    ts = TimeSeries.from_scalars(
        list(np.array(rows, dtype=float).reshape(-1, len(COLUMNS)).T),
        thrust_n=np.array([f.thrust_n for f in frames], dtype=float).reshape(-1, n),
        thrust_cmd_n=np.array([f.allocation.thrust_n for f in frames], dtype=float).reshape(-1, n),
        saturated=np.array([f.allocation.saturated for f in frames], dtype=bool).reshape(-1, n),
        thrust_limit_n=limit_n)
    ts.front_columns, ts.rear_columns = vertical_groups(units)
    return ts


def depth_metrics(ts: TimeSeries) -> dict[str, float | None]:
    """Settling time [s] and steady-state RMSE [m] of the depth the sensor reported (like with like: no truth)."""
    depth = compute_metrics(dataclasses.replace(ts, depth_m=ts.depth_meas_m, pitch_rad=ts.pitch_meas_rad)).depth
    return {"settling_time_s": depth.settling_time_s, "ss_rmse_m": depth.ss_rmse_m}


@dataclasses.dataclass(frozen=True)
class ArdusubFlight:
    """One flight of the plan through the backend (:func:`ardusub_flight`)."""

    #: The frames as a recording (the plan's time from 0 s).
    series: TimeSeries
    #: Settling time [s] and steady-state RMSE [m] of the sensor's depth (:func:`depth_metrics`).
    metrics: dict[str, float | None]
    #: Periods the backend stepped without a new sample.
    stale_periods: int
    #: The emulator's vehicle time from each ATTITUDE to the override that answered it [s].
    answer_delays_s: tuple[float, ...]


def fly_through_ardusub(controller: str, *, seconds: float = 60.0, time_scale: float | None = None
                        ) -> tuple[dict[str, float | None], int]:
    """The scenario's plan flown by ``controller`` through the backend; (its depth metrics, periods without a sample).

    :func:`ardusub_flight`'s figures.
    """
    flight = ardusub_flight(controller, seconds=seconds, time_scale=time_scale)
    return flight.metrics, flight.stale_periods


def ardusub_flight(controller: str, *, seconds: float = 60.0, time_scale: float | None = None) -> ArdusubFlight:
    """The scenario's plan flown by ``controller`` through the backend, with what was measured on the way.

    The emulated BlueROV2 under ArduSub, the backend stepped after each ATTITUDE, both in this
    process; armed, the plant reset to its start, then ``seconds`` of the plan. ``time_scale``
    None: the emulator in lock step with the backend's answers (``ArdusubVehicle(lockstep=True)``:
    as fast as both compute, each answer acting 10 ms after its ATTITUDE); a number: its physics
    paced at that many vehicle seconds per wall second, the answers landing when they do.
    """
    sc = load_scenario("bluerov2-nominal")
    _, trajectory = build_simulation(sc, controller)  # the plan as the simulator flies it
    config = sc.config()
    reference = trajectory.plan_reference().reference
    scale = _LOCKSTEP_SCALE if time_scale is None else time_scale
    vehicle = ArdusubVehicle(config, events=sc.events(), seed=sc.seed, time_scale=scale,
                             lockstep=time_scale is None).start()
    try:
        law = make_controller(controller, sc.gains.get(controller, {}), context=config.controller_context())
        backend = ArdusubBackend.open(config, law, url=vehicle.url, wait_s=10.0, time_scale=scale)
        try:
            def answer(t_s: float | None) -> Frame:
                """One period on the newest sample: ours flying the plan at ``t_s``, or no thrust (None)."""
                backend.set_output(armed=True, estop=False)
                if t_s is None:
                    return backend.step(reference=None, manual=_ZERO, horizontal=(0.0, 0.0, 0.0))
                return backend.step(reference=reference(t_s), manual=None, horizontal=(0.0, 0.0, 0.0))

            def step(t_s: float | None) -> Frame:
                backend.wait_for_sample(0.5)
                return answer(t_s)

            _until(lambda: (step(None), backend.vehicle_armed())[1] is True, "armed")
            resets = vehicle.resets
            vehicle.reset_plant(disarm=False)  # armed, at rest at the start, as the simulator at t = 0

            def fresh_sample() -> bool:
                """The newest ATTITUDE is the reset plant's first sample (else it is answered with no thrust)."""
                backend.wait_for_sample(0.5)
                att = backend.link.latest("ATTITUDE")
                first = vehicle.reset_t_s
                if vehicle.resets > resets and first is not None and att is not None and \
                        att.msg.time_boot_ms >= int(first * 1000) and att.count > backend.seen_attitude:
                    return True
                answer(None)
                return False

            _until(fresh_sample, "the reset plant's first sample")
            # The controller starts as made, as the simulator's does at t = 0: not engaged. Engaging
            # it from no thrust (bumpless) is another initial state: NASF's integrator then cancels
            # its feed-forward of the buoyancy estimate, and it settles 8 s later on the simulator too
            # (benchmarks/ardusub_gap_study.py). The manual periods above neither stepped nor fed it.
            law.reset()
            backend.restart_estimate()  # the simulator's estimate starts at t = 0 too
            # Frame k answers the reset plant's sample k, as the simulator's frame k does.
            frames = [answer(0.0)] + [step(k * config.control_period_s)
                                      for k in range(1, int(round(seconds / config.control_period_s)))]
            stale = backend.stale_periods
            delays = tuple(vehicle.answer_delays_s)[-len(frames):]
        finally:
            backend.close()
    finally:
        vehicle.stop()
    # The frames' time is the backend's own count of periods; the plan's is from its start.
    t0 = frames[0].t_s
    frames = [dataclasses.replace(f, t_s=f.t_s - t0) for f in frames]
    units = config.thrusters.geometry_units
    series = series_of(frames, units, config.thrusters.limit_n)
    return ArdusubFlight(series=series, metrics=depth_metrics(series), stale_periods=stale, answer_delays_s=delays)


def fly_on_simulator(controller: str, *, seconds: float = 60.0) -> dict[str, float | None]:
    """The same plan and controller on the plain simulator (``build_simulation``, as ``acrov run``): its depth metrics."""
    sim, _ = build_simulation("bluerov2-nominal", controller)
    return depth_metrics(sim.run(seconds))


