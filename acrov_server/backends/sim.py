"""The simulated AC-ROV: the very :class:`~acrov_core.closed_loop.simulation.Simulation` that ``acrov run`` steps."""

from __future__ import annotations

from dataclasses import replace

from acrov_core.controllers.base import ControlLaw
from acrov_core.plant.environment import BuoyancyChange, Impact
from acrov_core.sensing.sample_check import SampleCheck, SensorStatus
from acrov_core.experiments.scenarios import Scenario
from acrov_core.sensing.sensor_faults import SensorFault, SensorFaults
from acrov_core.signals import Reference, SensorSample, Wrench
from acrov_core.closed_loop.simulation import Frame, SimConfig, Simulation

from .base import Backend

__all__ = ["SimBackend"]


class SimBackend(Backend):
    """A scenario's physics and events; the server supplies references and manual wrenches per period."""

    name = "sim"
    simulated = True

    def __init__(self, scenario: Scenario, config: SimConfig, controller: ControlLaw, *, seed: int,
                 stuck_s: float = 2.0) -> None:
        self.scenario = scenario
        self._config = config
        self.seed = seed
        # A noise-free sensor repeats its depth whenever the vehicle rests: no frozen-sensor check then.
        self._stuck_s = stuck_s if config.sensors.depth_noise_m > 0 else None
        self.sim = self._build(controller, seed)

    def _build(self, controller: ControlLaw, seed: int) -> Simulation:
        self.faults = SensorFaults()
        self.check = SampleCheck(depth_limits_m=(-0.5, self._config.environment.pool_depth_m + 0.5),
                                 stuck_s=self._stuck_s)
        # record=False: the server records to disk itself, so a long session does not grow memory.
        return Simulation(self._config, controller, reference=None, seed=seed, events=self.scenario.events(),
                          record=False, sensor_stage=self._sense)

    def _sense(self, sample: SensorSample, t_s: float) -> SensorSample:
        if self.depth_offset_m:
            sample = replace(sample, depth_m=sample.depth_m - self.depth_offset_m)
        return self.check.admit(self.faults.apply(sample), t_s)

    @property
    def sensor_status(self) -> SensorStatus:
        return self.check.status

    @property
    def sensor_faults(self) -> tuple[SensorFault, ...]:
        return self.faults.faults

    def add_sensor_fault(self, fault: SensorFault) -> None:
        self.faults.add(fault)

    def clear_sensor_faults(self) -> None:
        self.faults.clear()

    @property
    def config(self) -> SimConfig:
        return self._config

    @property
    def t_s(self) -> float:
        return self.sim.t_s

    @property
    def applied(self) -> Wrench:
        return self.sim.applied

    @property
    def last_frame(self) -> Frame | None:
        return self.sim.last_frame

    @property
    def impacts(self) -> list[Impact]:
        return list(self.sim.plant.events.impacts)

    def step(self, *, reference: Reference | None, manual: Wrench | None,
             horizontal: tuple[float, float, float]) -> Frame:
        return self.sim.step(reference=reference, manual=manual, horizontal=horizontal)

    def set_controller(self, controller: ControlLaw, *, reference: Reference | None) -> None:
        self.sim.set_controller(controller, reference=reference)

    def add_impact(self, impact: Impact) -> None:
        self.sim.plant.add_impact(impact)

    def add_buoyancy_change(self, change: BuoyancyChange) -> None:
        self.sim.plant.add_buoyancy_change(change)

    def zero_depth(self, offset_m: float) -> None:
        self.check.shift_depth(offset_m - self.depth_offset_m)
        self.depth_offset_m = offset_m

    def reset(self, *, seed: int, controller: ControlLaw) -> None:
        """A fresh vehicle at t = 0, floating, with the scenario's events: as ``acrov run`` starts."""
        self.seed = seed
        self.sim = self._build(controller, seed)
