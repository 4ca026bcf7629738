"""Open-loop step tests on the vehicle, the input of the PID tuning rules (ch. 4.2.2).

The vehicle is held at a depth by a constant thrust, then one input steps: the heave force
for depth (an integrator plus dead time: Fig. 4.2) or the pitch moment for pitch (a
self-regulating, S-shaped response: Fig. 4.3). It runs on the simulated AC-ROV here; the
same sequence of commands (bias, then step, no feedback) is what a hardware backend would
replay.

Sequence: ``settle_s`` of bias (the thrusters' lag and backlash settle, the sensors'
latency buffer fills with the held state), ``pre_step_s`` of bias recorded as the baseline
(t < 0), then the step at t = 0, recorded for ``duration_s``. The baseline is needed because
the bias never holds an integrating axis exactly: the thrusters' backlash alone leaves
0.02 N unbalanced (about 1.7 mm/s of drift on the simulated vehicle), and on the real
vehicle the floatability is only known to a few percent. Removing that trend is the
tuning's job (:mod:`acrov_core.analysis.tuning`); this module records what the sensors say.

Default steps: 0.6 N of heave force (the vertical pair then gives 1.8 of its 2.2 N, about
5 cm/s of descent, 0.4 m in 8 s) and 0.05 N m of pitch moment (about 4.8 deg at the
0.6 N m/rad righting stiffness; the vertical pair can give about 0.06 N m around the bias).
Large steps because the depth sensor's 2 mm noise sets the precision of the tangent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..signals import Wrench
from acrov_core.closed_loop.simulation import SimConfig, Simulation

__all__ = ["StepResponse", "open_loop_step", "DEFAULT_STEP", "default_step", "DEFAULT_DURATION_S"]

DEFAULT_STEP = {"depth": 0.6, "pitch": 0.05}
"""Default step sizes: heave force [N], pitch moment [N m]."""
DEFAULT_DURATION_S = {"depth": 8.0, "pitch": 4.0}
"""Default recording length after the step [s]."""


@dataclass(frozen=True)
class StepResponse:
    """Measured output around an input step at t = 0 (samples at the sensor period).

    ``t_s < 0`` is the baseline under the bias alone; ``output`` is the sensor value minus
    the mean of that baseline [m or rad].
    """

    dof: str
    t_s: np.ndarray
    output: np.ndarray
    step_size: float
    bias: float

    @property
    def unit(self) -> str:
        return "m" if self.dof == "depth" else "rad"

    @property
    def baseline(self) -> np.ndarray:
        """Mask of the samples before the step (t < 0)."""
        return self.t_s < 0.0

    @property
    def period_s(self) -> float:
        """Sample period [s]."""
        return float(np.median(np.diff(self.t_s)))


def default_step(dof: Literal["depth", "pitch"], config: SimConfig) -> float:
    """The step of :data:`DEFAULT_STEP` for the AC-ROV; on a general geometry (``thrusters.units``) scaled to the vehicle.

    Depth: the same fraction (2 %) of the weight as 0.6 N of the AC-ROV's 30 N (a step in the
    slow, near-hover regime that depth regulation lives in, not the quadratic drag of a fast
    descent); pitch: the same tilt (about 4.8 deg) as 0.05 N m on the AC-ROV's 0.6 N m/rad
    righting stiffness, i.e. 0.05 N m x W zG / 0.6 N m.
    """
    if config.thrusters.units is None:
        return DEFAULT_STEP[dof]
    if dof == "depth":
        return DEFAULT_STEP["depth"] * config.vehicle.weight_n / 30.0
    return DEFAULT_STEP["pitch"] * config.vehicle.righting_moment_nm / 0.6


def open_loop_step(dof: Literal["depth", "pitch"], *, config: SimConfig | None = None, start_depth_m: float = 0.3,
                   step_size: float | None = None, duration_s: float | None = None, seed: int = 0,
                   pre_step_s: float = 3.0, settle_s: float = 2.0) -> StepResponse:
    """Hold the vehicle, step one input, record the sensor's answer.

    Parameters
    ----------
    dof : {"depth", "pitch"}
    config : SimConfig, optional
    start_depth_m : float
        Depth of the top of the hull where the test starts [m].
    step_size : float, optional
        Heave force step [N] (default 0.6) or pitch moment step [N m] (default 0.05).
    duration_s : float, optional
        Recording length after the step [s] (default 8 s for depth, 4 s for pitch).
    seed : int
        Sensor-noise seed.
    pre_step_s : float
        Baseline recorded under the bias before the step [s] (t < 0 in the result).
    settle_s : float
        Bias held, unrecorded, before the baseline [s].

    Returns
    -------
    StepResponse
    """
    if dof not in ("depth", "pitch"):
        raise ValueError(f"dof must be 'depth' or 'pitch', not {dof!r}")
    if pre_step_s < 0 or settle_s < 0:
        raise ValueError("pre_step_s and settle_s must be non-negative")
    config = config or SimConfig()
    sim = Simulation(config, None, seed=seed, record=False)
    sim.plant.state[2] = start_depth_m + 0.5 * config.vehicle.hull_height_m
    bias = Wrench(-config.vehicle.floatability_n, 0.0)
    size = default_step(dof, config) if step_size is None else step_size
    length = DEFAULT_DURATION_S[dof] if duration_s is None else duration_s
    command = Wrench(bias.tau_z_n + size, 0.0) if dof == "depth" else Wrench(bias.tau_z_n, size)
    period = sim.period_s
    for _ in range(int(round(settle_s / period))):
        sim.step(manual=bias)
    n_pre = int(round(pre_step_s / period))
    t0 = sim.t_s + n_pre * period
    times, values = [], []
    for k in range(n_pre + int(round(length / period)) + 1):
        frame = sim.step(manual=bias if k < n_pre else command)
        times.append(frame.t_s - t0)
        values.append(frame.sample.depth_m if dof == "depth" else frame.sample.pitch_rad)
    t, out = np.round(np.array(times), 9), np.array(values)
    level = out[t < 0].mean() if n_pre else out[0]
    return StepResponse(dof=dof, t_s=t, output=out - level, step_size=size, bias=bias.tau_z_n)
