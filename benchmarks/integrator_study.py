"""Plant integrator error against step size: the evidence behind RK4 at 100 Hz.

Runs the same closed loop (PID, the thesis' first ramp and a pitch step, an impact, sensor
noise off so only the integrator differs) with RK4 at several plant steps and compares the
true depth and pitch at the control instants with a 0.5 ms RK4 reference.

    .venv/bin/python benchmarks/integrator_study.py
"""

from __future__ import annotations

import math
import time

import numpy as np

from acrov_core.controllers.pid import PIDController
from acrov_core.plant.environment import EventSchedule, Impact
from acrov_core.sensing.sensors import SensorParams
from acrov_core.signals import Reference
from acrov_core.closed_loop.simulation import SimConfig, Simulation


def smooth(t: float, t0: float, t1: float, a: float, b: float) -> float:
    s = min(1.0, max(0.0, (t - t0) / (t1 - t0)))
    return a + (b - a) * s * s * s * (10 - 15 * s + 6 * s * s)


def reference(t: float) -> Reference:
    return Reference.hold(smooth(t, 0, 15, 0, 0.4), smooth(t, 20, 25, 0, math.radians(5)))


def run(dt: float, duration_s: float = 40.0) -> tuple[np.ndarray, np.ndarray, float]:
    quiet = SensorParams(depth_noise_m=0, depth_quantum_m=0, angle_noise_rad=0, angle_quantum_rad=0,
                         rate_noise_radps=0, rate_quantum_radps=0, latency_s=0.0)
    config = SimConfig(sensors=quiet, plant_dt_s=dt)
    sim = Simulation(config, PIDController(context=config.controller_context()), reference=reference,
                     events=EventSchedule([Impact(t_s=30.0, force_n=6.0, duration_s=0.3)]))
    t0 = time.perf_counter()
    ts = sim.run(duration_s)
    return ts.depth_m, ts.pitch_rad, time.perf_counter() - t0


def main() -> None:
    ref_depth, ref_pitch, _ = run(0.0005)
    print(f"{'plant step':>10} {'max |depth err|':>16} {'max |pitch err|':>16} {'wall (40 s)':>12}")
    for dt in (0.02, 0.01, 0.005, 0.002):
        depth, pitch, wall = run(dt)
        print(f"{dt * 1000:8.1f} ms {np.max(np.abs(depth - ref_depth)) * 1000:13.4f} mm "
              f"{np.degrees(np.max(np.abs(pitch - ref_pitch))):12.5f} deg {wall * 1000:9.0f} ms")


if __name__ == "__main__":
    main()
