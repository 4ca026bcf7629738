"""Open-loop step tests on the vehicle, the input of the PID tuning rules (ch. 4.2.2).

The vehicle is held at a depth by a constant thrust, then one input steps: the heave force
for depth (an integrator plus dead time: Fig. 4.2) or the pitch moment for pitch (a
self-regulating, S-shaped response: Fig. 4.3). It runs on the simulated AC-ROV here; the
same sequence of commands (bias, then step, no feedback) is what a hardware backend would
replay.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..signals import Wrench
from ..simulation import SimConfig, Simulation

__all__ = ["StepResponse", "open_loop_step"]


@dataclass(frozen=True)
class StepResponse:
    """Measured output after an input step at t = 0 (samples at the sensor period)."""

    dof: str
    t_s: np.ndarray
    output: np.ndarray
    step_size: float
    bias: float

    @property
    def unit(self) -> str:
        return "m" if self.dof == "depth" else "rad"


def open_loop_step(dof: Literal["depth", "pitch"], *, config: SimConfig | None = None, start_depth_m: float = 0.3,
                   step_size: float | None = None, duration_s: float | None = None, seed: int = 0) -> StepResponse:
    """Hold the vehicle, step one input, record the sensor's answer.

    Parameters
    ----------
    dof : {"depth", "pitch"}
    config : SimConfig, optional
    start_depth_m : float
        Depth where the test starts [m].
    step_size : float, optional
        Heave force step [N] (default 0.3) or pitch moment step [N m] (default 0.03).
    duration_s : float, optional
        Recording length after the step [s] (default 6 s for depth, 8 s for pitch).
    seed : int
        Sensor-noise seed.
    """
    config = config or SimConfig()
    sim = Simulation(config, None, seed=seed, record=False)
    sim.plant.state[2] = start_depth_m + 0.5 * config.vehicle.hull_height_m
    bias = Wrench(-config.vehicle.floatability_n, 0.0)
    for _ in range(20):  # let the thrusters' lag and backlash settle on the bias
        sim.step(manual=bias)
    sim.plant.state[2] = start_depth_m + 0.5 * config.vehicle.hull_height_m
    sim.plant.state[8] = 0.0
    if dof == "depth":
        size = 0.3 if step_size is None else step_size
        command = Wrench(bias.tau_z_n + size, 0.0)
        length = 6.0 if duration_s is None else duration_s
    else:
        size = 0.03 if step_size is None else step_size
        command = Wrench(bias.tau_z_n, size)
        length = 8.0 if duration_s is None else duration_s
    t0 = sim.t_s
    times, values = [], []
    for _ in range(int(round(length / sim.period_s)) + 1):
        frame = sim.step(manual=command)
        times.append(frame.t_s - t0)
        values.append(frame.sample.depth_m if dof == "depth" else frame.sample.pitch_rad)
    out = np.array(values)
    return StepResponse(dof=dof, t_s=np.array(times), output=out - out[0], step_size=size, bias=bias.tau_z_n)
