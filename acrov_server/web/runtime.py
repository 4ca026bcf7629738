"""The running server's parts, built from the settings, and the bridge between the web and the loop.

Two sides (docs/server.md, "Threads and processes"):

- the **control loop** (:mod:`.loop`), its own thread and event loop, owns the
  :class:`~.supervisor.Supervisor` (modes, arming, controllers, the vehicle backend, the
  recorder) and touches nothing else;
- the **web side** (uvicorn's event loop) owns the routes, the telemetry fan-out, the
  trajectory store, the worker processes (:mod:`.offload`) and the 3D scene. It reads only
  what the loop publishes after each period (an immutable frame and state snapshot) and
  changes the vehicle only through :meth:`Runtime.command` (and :meth:`Runtime.estop`).
"""

from __future__ import annotations

import asyncio
import gc
import importlib.util
import logging
import secrets
import sys
import time
from typing import TYPE_CHECKING, Any, Callable, TypeVar

from acrov_core.controllers.base import Controller
from acrov_core.controllers.registry import CONTROLLERS
from acrov_core.errors import UserError, error_message
from acrov_core.experiments.scenarios import Scenario, load_scenario
from acrov_core.closed_loop.simulation import SimConfig
from acrov_core.plant.thruster_geometry import vertical_groups
from acrov_core.recording.topics import SceneGeometry
from acrov_core.trajectories import check_feasibility

from .admission import Admission, AdmissionLimits
from .prearm_checks import WebPrearm
from .advisor import Advice, Advisor
from acrov_core.analysis.damping_advice import DampingSuggestion
from acrov_server.control.prearm import CheckResult
from acrov_server.control.lease import LeaseManager
from acrov_server.backends import Backend, HardwareBackend, LinkLimits, SimBackend
from acrov_server.control.controllers import ControllerBank
from acrov_server.control.refusals import Busy
from acrov_server.control.handoff import CommandQueue, EstopFlag
from .history import FlightHistory
from .retention_passes import RetentionPasses
from acrov_server.control.loop import ControlLoop
from acrov_server.jobs.offload import Offload
from acrov_server.jobs.retune_jobs import RetuneJobs
from acrov_server.control.disk_space import DiskGuard
from acrov_server.control.recording import Recorder, mark_unfinished
from acrov_server.control.retention import apply_retention
from acrov_server.settings import Settings
from acrov_server.control.store import SCENARIO_TRAJECTORY_ID, FlyingPlan, TrajectoryStore, plan_from_trajectory
from acrov_server.control.supervisor import StateSnapshot, Supervisor
from .telemetry import TelemetryHub
from acrov_server.control.telemetry_frame import ModeOut, TelemetryFrame
from acrov_server.control.unclean_stop import RunMarker
from acrov_server.jobs.plan_files import (PlanSave, commit_plan_file, load_plan_files, recheck_plan_files,
                                          remove_plan_files)
from acrov_server.jobs.work import Limits

from acrov_server.media.camera_recorder import CameraRecorder
from acrov_server.media.marks import MarkBook
from acrov_server.media.subtitles import cue_lines

if TYPE_CHECKING:
    from acrov_server.mavlink import MavlinkService

__all__ = ["Runtime", "sim_config", "SWITCH_INTERVAL_S"]

log = logging.getLogger("acrov.server")

T = TypeVar("T")

#: The interpreter's thread switch interval while the server runs (Python's default is 5 ms): a
#: thread that wants the interpreter lock gets it within about this long, so the loop's thread
#: waits at most ~1 ms behind pure-Python work of the web's (C calls that hold the lock longer,
#: such as big JSON parses, run in worker processes).
SWITCH_INTERVAL_S = 0.001
#: How long a command may wait for the loop before the answer is 503 (a stalled loop) [s].
_COMMAND_TIMEOUT_S = 5.0
#: How long an E-STOP's answer waits for the period that applies it (a stalled loop) [s]; the
#: flag stays set: the loop takes it at its next period whatever the answer said.
ESTOP_ANSWER_TIMEOUT_S = _COMMAND_TIMEOUT_S  # as any command: a loop that stalls this long is not running
#: How often the stored trajectories the start skipped are looked at again while any are left [s].
PLAN_FILES_RECHECK_S = 5.0


def sim_config(scenario: Scenario, rate_hz: float | None) -> SimConfig:
    """The scenario's physics with the control/sensor period 1/rate (unchanged when rate is None)."""
    from pydantic import ValidationError

    from acrov_core.sensing.sensors import SensorParams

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
        raise UserError(f"--rate {rate_hz:g}: {error_message(exc.errors()[0])}") from None
    return config.model_copy(update={"sensors": sensors})


class Runtime:
    """Owns the vehicle and everything around it; ``start``/``stop`` run inside the app's lifespan."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.instance_id = secrets.token_hex(8)
        self.scenario = load_scenario(settings.scenario, plant=settings.plant)
        self.config = sim_config(self.scenario, settings.rate_hz)
        seed = self.scenario.seed if settings.seed is None else settings.seed
        self.leases = LeaseManager(expiry_s=settings.lease_expiry_s, heartbeat_timeout_s=settings.heartbeat_timeout_s)
        self.bank = ControllerBank(self.config.controller_context(), hold_s=settings.gain_hold_s,
                                   profile_path=settings.profiles_path / f"{settings.backend}.json",
                                   vehicle_gains=self.scenario.gains)
        name = self.bank.profile_controller or settings.controller
        if name not in CONTROLLERS:
            raise UserError(f"unknown controller {name!r}: choose one of {', '.join(CONTROLLERS)}")
        controller = self.bank.make(name)
        self.backend = self._backend(controller, seed)
        self.supervisor = Supervisor(settings, self.backend, self.bank, controller, scenario=self.scenario.name,
                                     leases=self.leases, instance_id=self.instance_id,
                                     period_wall_s=self.backend.period_s / settings.time_scale)
        sup = self.supervisor
        self.envelope = sup.envelope  # immutable: the web side may read it
        self.limits = Limits(self.config.vehicle, self.config.thrusters, sup.depth_min_m, sup.depth_max_m,
                             self.config.environment)
        self.store = TrajectoryStore(settings.max_trajectories, budget_bytes=settings.trajectory_budget_bytes)
        self._add_scenario_trajectory()
        self.plan_files_skipped: list[str] = []  # "NAME.json: why", from the start's load
        self.plan_files_unloaded: list[str] = []  # valid, but past the store's budget at start
        self._load_plan_files()
        self.hub = TelemetryHub(queue_len=settings.telemetry_queue, max_age_s=settings.max_frame_age_s)
        self.history = FlightHistory(self.backend.period_s,  # web side only: filled in _fan_out
                                     groups=vertical_groups(self.config.thrusters.geometry_units))
        self.advisor = Advisor(settings, self.config)  # web side only: fed in _fan_out
        self._advice: asyncio.Queue[tuple[str, Advice | None]] | None = None
        self._advice_task: asyncio.Task[None] | None = None
        self.commands: CommandQueue[Supervisor] = CommandQueue(settings.command_queue)
        self.estop_flag = EstopFlag()
        self.loop = ControlLoop(sup, time_scale=settings.time_scale, commands=self.commands, estop=self.estop_flag,
                                publish=self._publish, estop_published=self._estop_published)
        self._estop_waiters: list[tuple[int, asyncio.Future[None]]] = []  # web side only
        self.offload = Offload(workers=settings.offload_workers, max_pending=settings.offload_queue)
        # Jobs of tens of seconds (a retune: an identification and two simulated runs) have a worker of their
        # own: in the pool above they would hold the gain validator, hence a gain edit and the arm's gains check.
        self.long_offload = Offload(workers=1, max_pending=2)
        self.retunes = RetuneJobs(self.long_offload)
        self.latest: TelemetryFrame | None = None
        self.snapshot: StateSnapshot = sup.snapshot()
        self.stopping = asyncio.Event()
        self.scene: Any = None
        self.viser_url: str | None = None
        self.interrupted_runs: list[str] = []
        self.geometry = SceneGeometry.of(self.config.vehicle, self.config.thrusters)
        self.foxglove_url: str | None = None
        self.admission = Admission(AdmissionLimits(
            connections_per_source=settings.connections_per_source, header_timeout_s=settings.header_timeout_s,
            anon_requests_per_source=settings.anon_requests_per_source,
            anon_sockets_per_source=settings.anon_sockets_per_source))  # web side only
        self.access_refused: dict[int, int] = {}  # requests refused from their headers, by status
        self.pilot_inputs = 0  # POST /api/manual received (web side): GET /api/health's input rate
        self._web_loop: asyncio.AbstractEventLoop | None = None
        self._scene_last = 0.0
        self._warm_up: asyncio.Task[None] | None = None
        self._plan_files_watch: asyncio.Task[None] | None = None
        sup.on_plan = self._show_plan
        self.marker = RunMarker(settings.data_dir / ".running")
        unclean = self.marker.unclean_stops()
        if unclean:
            from acrov_server.control.alerts import Severity

            sup.armed = False  # before the loop's first period: every backend starts disarmed then
            sup.alerts.raise_("unclean_stop", Severity.warning, unclean[-1].message(), t_s=0.0)
            log.warning("%s", unclean[-1].message())
        self.mavlink: MavlinkService | None = None  # with --mavlink (docs/mavlink.md)
        if settings.mavlink:
            from acrov_server.mavlink import MavlinkService

            self.mavlink = MavlinkService(self, settings.mavlink, system_id=settings.mavlink_system_id,
                                          component_id=settings.mavlink_component_id,
                                          public_reads=settings.public_reads)
        self.retention_deleted: list[str] = []  # by the pass at start
        #: Retention again at each new run (web side, in a thread): a server up for weeks stays within it.
        self.retention = RetentionPasses(settings.recordings_path, keep_days=settings.retention_days,
                                         keep_gb=settings.retention_gb)
        #: The camera recorded with every run (``--camera-url``), started with the loop.
        self.camera: CameraRecorder | None = None
        if settings.camera_url:
            self.camera = CameraRecorder(settings.camera_url, time_scale=settings.time_scale,
                                         late_s=settings.camera_late_s, record=settings.record,
                                         period_wall_s=self.backend.period_s / settings.time_scale)
        self._cue_s: int | None = None
        self.marks = MarkBook(latest=lambda: self.latest, command=self.command, camera=self.camera,
                              camera_configured=bool(settings.camera_url), plan_row=self._plan_row)
        if settings.record:
            self.interrupted_runs = mark_unfinished(settings.recordings_path)
            self.retention_deleted = apply_retention(settings.recordings_path, keep_days=settings.retention_days,
                                                     keep_gb=settings.retention_gb)
            sup.disk_guard = DiskGuard(settings.recordings_path, warn_free_bytes=int(settings.disk_warn_free_mb * 1e6),
                                       stop_free_bytes=int(settings.disk_stop_free_mb * 1e6))
            sup.recorder = self.new_recorder(sup)
            sup.note_impacts()

    def _backend(self, controller: Controller[Any], seed: int) -> Backend:
        s = self.settings
        if s.backend == "ardusub":
            from acrov_server.backends.ardusub import DEFAULT_VEHICLE_URL, ArdusubBackend

            return ArdusubBackend.open(self.config, controller, url=s.vehicle_url or DEFAULT_VEHICLE_URL,
                                       stuck_s=s.link_stuck_s)
        if s.backend != "hardware":
            return SimBackend(self.scenario, self.config, controller, seed=seed)
        if not s.serial_device or not s.thrusters_url:
            raise UserError("the hardware backend needs a serial device and udp://HOST:PORT for the thrusters")
        limits = LinkLimits(stuck_s=s.link_stuck_s, depth_max_m=max(100.0, 2.0 * self.config.environment.pool_depth_m))
        return HardwareBackend.open(self.config, controller, serial_device=s.serial_device, baud=s.serial_baud,
                                    thrusters_url=s.thrusters_url, ttl_s=s.thrust_ttl_s, limits=limits)

    def _add_scenario_trajectory(self) -> None:
        trajectory = self.scenario.build_trajectory()
        sup = self.supervisor
        verdict = check_feasibility(trajectory, vehicle=self.config.vehicle, thrusters=self.config.thrusters,
                                    environment=self.config.environment, depth_min_m=sup.depth_min_m,
                                    depth_max_m=sup.depth_max_m)
        self.store.add(plan_from_trajectory(trajectory, [*verdict.errors, *verdict.warnings],
                                            id=SCENARIO_TRAJECTORY_ID))
        self.web_prearm = WebPrearm(list(verdict.errors), trajectory.name)  # web side only

    def _load_plan_files(self) -> None:
        """The plans saved in the data folder, back in the store (before the loop runs: nothing to hold up).

        Oldest first, so that past the budget the newest stay; a file that no longer passes
        the upload's checks is skipped, and the ``trajectory_files`` alert says which and why
        (:meth:`watch_plan_files` clears it once the pilot has fixed or deleted them).
        """
        from acrov_server.control.store import PlanTooLarge

        folder = self.settings.trajectories_path
        loaded = load_plan_files(folder, self.limits)
        for name in loaded.discarded:
            log.info("deleted %s in %s: an upload that never reached the store", name, folder)
        skipped = loaded.skipped
        for plan in loaded.plans:
            try:
                self.plan_files_unloaded += self.store.add(plan, keep=frozenset({SCENARIO_TRAJECTORY_ID}))
            except PlanTooLarge as exc:
                skipped.append(f"{plan.id}.json: {exc}")
        self.plan_files_skipped = skipped
        for line in skipped:
            log.warning("stored trajectory skipped: %s", line)
        self._plan_files_alert(self.supervisor)

    def _plan_files_alert(self, sup: Supervisor) -> None:
        """Raise, update or clear the ``trajectory_files`` alert from what is skipped and unloaded now."""
        from acrov_server.control.alerts import Severity

        skipped, unloaded = self.plan_files_skipped, self.plan_files_unloaded
        if not skipped and not unloaded:
            sup.alerts.clear("trajectory_files")
            return
        folder = self.settings.trajectories_path
        parts = [f"{len(skipped)} stored trajectories skipped ({'; '.join(skipped[:3])}"
                 f"{'; ...' if len(skipped) > 3 else ''}): fix or delete them in {folder}"] if skipped else []
        if unloaded:
            parts.append(f"{len(unloaded)} not loaded, past max_trajectories or "
                         f"trajectory_budget_bytes (their files stay)")
        sup.alerts.raise_("trajectory_files", Severity.warning if skipped else Severity.info,
                          "; ".join(parts), t_s=sup.t_s)

    async def recheck_plan_files(self) -> None:
        """Look again at the files the start skipped or left unloaded (in a thread); the alert follows.

        A file fixed by hand is loaded into the store (as an upload is, on the web side); one
        deleted is forgotten; the alert clears when nothing is left.
        """
        from acrov_server.control.store import PlanTooLarge

        if not self.plan_files_skipped and not self.plan_files_unloaded:
            return
        found = await asyncio.to_thread(recheck_plan_files, self.settings.trajectories_path, self.limits,
                                        skipped=self.plan_files_skipped, unloaded=self.plan_files_unloaded)
        for plan in found.loadable:
            try:
                evicted = self.store.add(plan, keep=self.pinned_plans())
            except PlanTooLarge as exc:
                found.skipped.append(f"{plan.id}.json: {exc}")
                continue
            log.info("stored trajectory %s loaded: its file passes now", plan.id)
            await self.forget_plan_files(evicted)
        if (found.skipped, found.unloaded) == (self.plan_files_skipped, self.plan_files_unloaded):
            return
        self.plan_files_skipped, self.plan_files_unloaded = found.skipped, found.unloaded
        await self.command(self._plan_files_alert)  # the alerts belong to the loop's thread

    async def watch_plan_files(self) -> None:
        """:meth:`recheck_plan_files` every :data:`PLAN_FILES_RECHECK_S` while there is anything to look at."""
        while self.plan_files_skipped or self.plan_files_unloaded:
            await asyncio.sleep(PLAN_FILES_RECHECK_S)
            try:
                await self.recheck_plan_files()
            except Busy:
                continue  # the loop is stopping or stalled: the next pass tries again
            except Exception:
                log.exception("re-checking the stored trajectories failed")
                return

    async def commit_plan_file(self, plan_id: str) -> str | None:
        """A stored upload's file under its real name (a rename, in a thread); the problem, or None."""
        return await asyncio.to_thread(commit_plan_file, self.settings.trajectories_path, plan_id)

    def plan_save(self, plan_id: str, created: float) -> PlanSave:
        """Where a worker saves a new plan (``DATA_DIR/trajectories``)."""
        return PlanSave(self.settings.trajectories_path, plan_id, created)

    async def forget_plan_files(self, plan_ids: list[str]) -> None:
        """Delete the files of plans gone from the store (deleted, evicted), in a thread."""
        if not plan_ids:
            return
        problems = await asyncio.to_thread(remove_plan_files, self.settings.trajectories_path, plan_ids)
        for line in problems:
            log.warning("stored trajectory not deleted: %s", line)

    def new_run_started(self, run_id: str | None) -> None:
        """A new run folder was opened (a reset): apply retention again, in the background, sparing it."""
        if self.settings.record:  # as at start: without recording, the folder is not this server's to trim
            self.retention.schedule(run_id)

    def new_recorder(self, sup: Supervisor) -> Recorder | None:
        if not self.settings.record:
            return None
        meta: dict[str, Any] = {"scenario": self.scenario.name, "plant": self.scenario.plant,
                "seed": getattr(self.backend, "seed", None),
                "controller": sup.controller.name, "gains": sup.controller.gains.model_dump(mode="json"),
                "backend": self.backend.name, "period_s": self.backend.period_s,
                "time_scale": self.settings.time_scale, "thrust_limit_n": self.config.thrusters.limit_n,
                "vertical_groups": [list(g) for g in self.history.groups],
                "instance_id": self.instance_id, "impacts": [],
                "mode": sup.mode.as_dict(), "armed": sup.armed}
        return Recorder(self.settings.recordings_path, meta, flush_interval_s=self.settings.flush_interval_s,
                        geometry=self.geometry)

    def _plan_row(self, progress: dict[str, Any]) -> dict[str, Any] | None:
        """The plan's row at a trajectory progress: the last point at or before its elapsed time."""
        item = self.store.get(str(progress.get("id")))
        if item is None:
            return None
        import numpy as np

        row = max(0, int(np.searchsorted(item.t_s, float(progress.get("elapsed_s") or 0.0), side="right")) - 1)
        return {**progress, "row": row, "row_t_s": float(item.t_s[row]), "row_depth_m": float(item.depth_m[row]),
                "row_pitch_rad": float(item.pitch_rad[row])}

    def _camera_tick(self, frame: TelemetryFrame, camera: CameraRecorder) -> None:
        """On the loop's thread after each period: the camera's clock, its subtitles, its alert (all O(1))."""
        recorder = self.supervisor.recorder
        live = recorder is not None and not recorder.closed
        camera.note(frame.t, time.monotonic(), recorder.path if live and recorder else None,
                    recorder.mcap if live and recorder else None)
        second = int(frame.t)
        if second != self._cue_s:
            self._cue_s = second
            camera.subtitle(frame.t, cue_lines(frame))
        change = camera.poll_alert()
        if change is not None:
            from acrov_server.control.alerts import Severity

            if change[0] == "raise":
                self.supervisor.alerts.raise_("camera", Severity.warning, change[1], t_s=frame.t)
            else:
                self.supervisor.alerts.clear("camera")

    def pinned_plans(self) -> frozenset[str]:
        """Plans the store may not evict: the scenario's and the one flying."""
        flying = self.snapshot.flying_plan
        return frozenset({SCENARIO_TRAJECTORY_ID, *([flying] if flying else [])})

    # --- the bridge ---------------------------------------------------------------------
    async def command(self, apply: Callable[[Supervisor], T]) -> T:
        """Run ``apply(supervisor)`` at the start of the next period; its result, or its exception."""
        if not self.loop.alive:
            raise Busy("the control loop is not running")
        future = self.commands.submit(apply)
        try:
            return await asyncio.wait_for(future, timeout=_COMMAND_TIMEOUT_S)
        except asyncio.TimeoutError:
            raise Busy("the control loop did not take the command in time") from None

    async def prearm(self) -> tuple[CheckResult, ...]:
        """Every pre-dive check now: the loop's (from the last period's snapshot) and the web side's."""
        return (*self.snapshot.prearm, *await self._web_prearm())

    async def arm(self, *, force: bool = False) -> ModeOut:
        """Arm after the pre-dive checks (the web side's computed here, the loop's in the period that arms)."""
        web = await self._web_prearm()
        return await self.command(lambda s: s.arm(web, force=force))

    async def _web_prearm(self) -> tuple[CheckResult, ...]:
        return await self.web_prearm.results(self.settings, self.snapshot, self.offload,
                                             self.config.controller_context())

    def estop(self, received_at: float) -> int:
        """E-STOP from the next period on: sets a flag, waits on nothing; returns its ticket."""
        return self.estop_flag.request(received_at)

    async def estop_applied(self, received_at: float) -> None:
        """E-STOP, and return once the period that applied it is published (read your writes).

        The flag is set first, whatever happens next: the answer waits, the stop does not.
        Raises :class:`Busy` when the loop did not publish that period within
        :data:`ESTOP_ANSWER_TIMEOUT_S` (a stalled or dead loop).
        """
        ticket = self.estop(received_at)
        # Registered before this coroutine yields: the loop's notice (call_soon_threadsafe) comes after.
        future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._estop_waiters.append((ticket, future))
        try:
            await asyncio.wait_for(asyncio.shield(future), timeout=ESTOP_ANSWER_TIMEOUT_S)
        except asyncio.TimeoutError:
            raise Busy(f"the E-STOP is set but the control loop did not apply it within "
                       f"{ESTOP_ANSWER_TIMEOUT_S:g} s (it is stalled or stopped): it takes effect at its next "
                       "period; check the vehicle") from None
        finally:
            self._estop_waiters = [(t, f) for t, f in self._estop_waiters if f is not future]

    def _estop_published(self, seen: int) -> None:
        """The loop's thread: the tickets up to ``seen`` are in the snapshot just published."""
        web = self._web_loop
        if web is not None and not web.is_closed():
            web.call_soon_threadsafe(self._answer_estops, seen)

    def _answer_estops(self, seen: int) -> None:
        for ticket, future in self._estop_waiters:
            if ticket <= seen and not future.done():
                future.set_result(None)

    async def prepare(self, plan_id: str) -> FlyingPlan | None:
        """A stored plan ready to fly (its interpolation is built in a thread, off the loop)."""
        item = self.store.get(plan_id)
        if item is None:
            return None
        return await asyncio.to_thread(item.prepare)

    def _publish(self, frame: TelemetryFrame, snapshot: StateSnapshot) -> None:
        """Called by the loop's thread after every period: store, and hand the frame to the web side."""
        self.latest = frame
        self.snapshot = snapshot
        if self.camera is not None:
            self._camera_tick(frame, self.camera)
        web = self._web_loop
        if web is not None and not web.is_closed():
            web.call_soon_threadsafe(self._fan_out, frame)

    def _fan_out(self, frame: TelemetryFrame) -> None:
        self.hub.publish(frame)
        self.history.append(frame)
        queue = self._advice
        if queue is not None:
            for change in self.advisor.observe(frame):
                queue.put_nowait(change)
        if self.scene is not None:
            now = time.monotonic()
            if now - self._scene_last >= 1.0 / self.settings.scene_hz:  # update() only stores the frame
                self._scene_last = now
                self.scene.update(frame.model_dump(mode="json"))

    # --- scene ------------------------------------------------------------------------
    def _start_scene(self) -> None:
        port = self.settings.viser_port
        if not port:
            return
        if importlib.util.find_spec("acrov_server.scene") is None:
            log.warning("no 3D scene: acrov_server.scene is not installed")
            return
        host = self.settings.scene_host
        try:
            from acrov_server.scene import start_scene

            self.scene = start_scene(host=host, port=port, config=self.config)
        except Exception as exc:  # the console works without the scene: say so and go on
            log.warning("no 3D scene: could not start viser on port %d (%s)", port, exc)
            return
        self.viser_url = getattr(self.scene, "url", f"http://{host}:{port}")
        flying = self.snapshot.flying_plan
        if flying is not None:
            self._show_stored(flying)

    def _show_plan(self, plan: FlyingPlan | None) -> None:
        """The loop started or ended a plan: draw it (on the web side: the scene is not the loop's)."""
        web = self._web_loop
        if web is not None and not web.is_closed():
            web.call_soon_threadsafe(self._show_stored, None if plan is None else plan.id)

    def _show_stored(self, plan_id: str | None) -> None:
        if self.scene is None:
            return
        item = None if plan_id is None else self.store.get(plan_id)
        points = None if item is None else [{"t_s": t, "depth_m": d} for t, d in
                                            zip(item.t_s.tolist(), item.depth_m.tolist())]
        try:
            self.scene.set_trajectory(points)
        except Exception:
            log.exception("3D scene: set_trajectory failed")

    # --- lifecycle ----------------------------------------------------------------------
    def _start_foxglove(self) -> None:
        port = self.settings.foxglove_port
        if port is None:
            return
        from acrov_server.control.topic_feed import start_foxglove

        sup = self.supervisor
        try:
            feed = start_foxglove(host=self.settings.host, port=port, geometry=self.geometry,
                                  mode={**sup.mode.as_dict(), "armed": sup.armed})
        except Exception as exc:  # the console works without it: say so and go on (as the 3D scene)
            log.warning("no Foxglove server: could not listen on %s:%d (%s)", self.settings.host, port, exc)
            return
        self.foxglove_url = feed.url
        sup.live = feed  # before the loop starts: from then on only the loop touches it

    async def _publish_advice(self) -> None:
        """The advisor's changes, in order: an oscillation's gain change computed in a worker, then each to the loop."""
        assert self._advice is not None
        while True:
            code, advice = await self._advice.get()
            try:
                if advice is not None and advice.pending_axis is not None:
                    advice = self.advisor.complete(advice, await self._damping(advice.pending_axis))
                    if self.advisor.current.get(code) is not advice:
                        continue  # ended, or dismissed, while it was computed
                body = None if advice is None else advice.as_dict()
                await self.command(lambda s: s.advise(code, body))
            except Exception as exc:  # advice is never worth a stopped advisor
                log.warning("advice %s not published: %s", code, exc)

    async def _damping(self, axis: str) -> DampingSuggestion | None:
        from acrov_server.jobs.work import sendable_controller, suggest_damping

        snap = self.snapshot
        try:
            return await self.offload.run(suggest_damping, sendable_controller(snap.controller), dict(snap.gains),
                                          self.config.controller_context(), axis)
        except Exception as exc:
            log.warning("no gain change computed for the %s oscillation: %s", axis, exc)
            return None

    async def dismiss_advice(self, code: str) -> bool:
        """The pilot dismissed advice ``code``: its alert goes; False if there was none."""
        if not self.advisor.dismiss(code):
            return False
        await self.command(lambda s: s.advise(code, None))
        return True

    async def start(self) -> None:
        self._web_loop = asyncio.get_running_loop()
        self._advice = asyncio.Queue()
        self._advice_task = asyncio.create_task(self._publish_advice())
        self._start_scene()
        self._start_foxglove()
        # The workers start in the background: the first big request waits for them if it comes
        # within the second or two they take, nothing else does.
        self._warm_up = asyncio.create_task(self.offload.start())
        self._plan_files_watch = asyncio.create_task(self.watch_plan_files())
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        # Everything built so far lives as long as the server: keep it out of the collector's
        # scans, so that a full collection (a pause of milliseconds) does not hit the loop.
        gc.collect()
        gc.freeze()
        self.marker.write(self.instance_id)
        self.loop.start()
        if self.camera is not None:
            self.camera.start()  # after the loop: its frames are stamped on the loop's clock
        if self.mavlink is not None:
            self.mavlink.start()  # after the loop: its first frame is what the ground stations see

    async def stop(self) -> None:
        self.stopping.set()
        if self._plan_files_watch is not None:
            self._plan_files_watch.cancel()
        self.hub.close_all()
        if self._advice_task is not None:
            self._advice_task.cancel()
            self._advice_task = None
        if self.mavlink is not None:
            await asyncio.to_thread(self.mavlink.stop)  # its leases released, its sockets closed
        await asyncio.to_thread(self.loop.stop)
        if self.camera is not None:
            await asyncio.to_thread(self.camera.close)  # the video files closed whole
        await asyncio.to_thread(self.backend.close)  # after the loop: no period may use a closed line
        self.commands.fail_all(Busy("the server is stopping"))
        recorder = self.supervisor.recorder
        if recorder is not None:
            await asyncio.to_thread(recorder.close)  # waits for run.mcap's writer to finish the file
        await self.retention.idle()  # a pass under way finishes (rmtree is not interrupted halfway)
        live = self.supervisor.live
        if live is not None:
            await asyncio.to_thread(live.close)
        if self.scene is not None:
            try:
                self.scene.stop()
            except Exception:
                log.exception("3D scene: stop failed")
        try:
            if self._warm_up is not None:
                await self._warm_up
        except Exception:  # noqa: BLE001 - a pool that did not start has nothing to stop
            log.exception("the worker processes did not start")
        await asyncio.to_thread(self.offload.stop)
        self.retunes.cancel()
        await asyncio.to_thread(self.long_offload.stop, wait=False)  # a retune's tens of seconds: ended, not awaited
        self.marker.remove()  # last: a stop that did not get this far counts as unclean
