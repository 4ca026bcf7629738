"""The running server's parts, built from the settings: scenario, backend, vehicle, loop, telemetry, scene."""

from __future__ import annotations

import asyncio
import gc
import importlib.util
import logging
import time
from typing import Any

from acrov_core.controllers.registry import CONTROLLERS
from acrov_core.errors import UserError
from acrov_core.scenarios import Scenario, load_scenario
from acrov_core.simulation import SimConfig

from .backends import SimBackend
from .control import ControllerBank
from .loop import ControlLoop
from .recording import Recorder
from .settings import Settings
from .store import TrajectoryStore
from .telemetry import TelemetryHub
from .vehicle import Vehicle

__all__ = ["Runtime", "sim_config"]

log = logging.getLogger("acrov.server")

#: Id of the scenario's own trajectory in the store (e.g. the thesis profile for ``nominal``).
SCENARIO_TRAJECTORY_ID = "scenario"


def sim_config(scenario: Scenario, rate_hz: float | None) -> SimConfig:
    """The scenario's physics with the control/sensor period 1/rate (unchanged when rate is None)."""
    from pydantic import ValidationError

    from acrov_core.sensors import SensorParams

    config = scenario.config()
    if rate_hz is None:
        return config
    period = 1.0 / rate_hz
    steps = period / config.plant_dt_s
    if abs(steps - round(steps)) > 1e-6:
        raise UserError(f"--rate {rate_hz:g}: the period 1/rate must be a whole number of plant steps of "
                        f"{config.plant_dt_s:g} s (e.g. 1, 2, 5, 10, 20, 25, 50, 100 Hz)")
    try:
        sensors = SensorParams.model_validate({**config.sensors.model_dump(), "period_s": period})
    except ValidationError as exc:
        raise UserError(f"--rate {rate_hz:g}: {exc.errors()[0]['msg']}") from None
    return config.model_copy(update={"sensors": sensors})


class Runtime:
    """Owns the vehicle and everything around it; ``start``/``stop`` run inside the app's lifespan."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.scenario = load_scenario(settings.scenario)
        self.config = sim_config(self.scenario, settings.rate_hz)
        seed = self.scenario.seed if settings.seed is None else settings.seed
        self.bank = ControllerBank(self.config.controller_context(), hold_s=settings.gain_hold_s,
                                   profile_path=settings.profiles_path / f"{settings.backend}.json")
        name = self.bank.profile_controller or settings.controller
        if name not in CONTROLLERS:
            raise UserError(f"unknown controller {name!r}: choose one of {', '.join(CONTROLLERS)}")
        controller = self.bank.make(name)
        self.backend = SimBackend(self.scenario, self.config, controller, seed=seed)
        self.store = TrajectoryStore(settings.max_trajectories)
        self.vehicle = Vehicle(settings, self.backend, self.bank, controller, scenario=self.scenario.name,
                               store=self.store)
        self._add_scenario_trajectory()
        self.hub = TelemetryHub(queue_len=settings.telemetry_queue)
        self.vehicle.sinks.append(self.hub.publish)
        self.loop = ControlLoop(self.vehicle, time_scale=settings.time_scale)
        self.stopping = asyncio.Event()
        self.scene: Any = None
        self.viser_url: str | None = None
        self.vehicle.on_trajectory = self._show_trajectory
        if settings.record:
            self.vehicle.recorder = self.new_recorder(self.vehicle)
            self.vehicle._note_impacts()

    def _add_scenario_trajectory(self) -> None:
        from acrov_core.trajectories import check_feasibility

        trajectory = self.scenario.build_trajectory()
        verdict = check_feasibility(trajectory, vehicle=self.config.vehicle, thrusters=self.config.thrusters,
                                    depth_min_m=self.vehicle.depth_min_m, depth_max_m=self.vehicle.depth_max_m)
        self.store.add(trajectory, [*verdict.errors, *verdict.warnings], id=SCENARIO_TRAJECTORY_ID)

    def new_recorder(self, vehicle: Vehicle) -> Recorder | None:
        if not self.settings.record:
            return None
        meta = {"scenario": self.scenario.name, "seed": getattr(self.backend, "seed", None),
                "controller": vehicle.controller.name, "gains": vehicle.controller.gains.model_dump(mode="json"),
                "backend": self.backend.name, "period_s": self.backend.period_s,
                "time_scale": self.settings.time_scale, "thrust_limit_n": self.config.thrusters.limit_n,
                "impacts": []}
        return Recorder(self.settings.recordings_path, meta, flush_interval_s=self.settings.flush_interval_s)

    # --- scene ------------------------------------------------------------------------
    def _start_scene(self) -> None:
        port = self.settings.viser_port
        if not port:
            return
        if importlib.util.find_spec("acrov_server.scene") is None:
            log.warning("no 3D scene: acrov_server.scene is not installed")
            return
        try:
            from .scene import start_scene

            self.scene = start_scene(host=self.settings.host, port=port, config=self.config)
        except Exception as exc:  # the console works without the scene: say so and go on
            log.warning("no 3D scene: could not start viser on port %d (%s)", port, exc)
            return
        self.viser_url = getattr(self.scene, "url", f"http://{self.settings.host}:{port}")
        min_interval = 1.0 / self.settings.scene_hz
        last = [0.0]

        def feed(frame: dict[str, Any]) -> None:
            now = time.monotonic()
            if now - last[0] >= min_interval:  # <= scene_hz; update() only stores the frame
                last[0] = now
                self.scene.update(frame)

        self.vehicle.sinks.append(feed)
        if self.vehicle.traj is not None:
            self._show_trajectory(self.vehicle.traj.trajectory)

    def _show_trajectory(self, trajectory: Any) -> None:
        if self.scene is None:
            return
        points = None if trajectory is None else [p.model_dump() for p in trajectory.points]
        try:
            self.scene.set_trajectory(points)
        except Exception:
            log.exception("3D scene: set_trajectory failed")

    # --- lifecycle ----------------------------------------------------------------------
    async def start(self) -> None:
        self._start_scene()
        # Everything built so far lives as long as the server: keep it out of the collector's
        # scans, so that a full collection (a pause of milliseconds) does not hit the loop.
        gc.collect()
        gc.freeze()
        self.loop.start()

    async def stop(self) -> None:
        self.stopping.set()
        for sub in list(self.hub.subscribers):
            sub.event.set()
        await self.loop.stop()
        if self.vehicle.recorder is not None:
            self.vehicle.recorder.close()
        if self.scene is not None:
            try:
                self.scene.stop()
            except Exception:
                log.exception("3D scene: stop failed")
