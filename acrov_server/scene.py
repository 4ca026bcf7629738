"""The viser 3D scene of the vehicle, fed from telemetry frames.

World frame. The viser world *is* the earth frame NED of the simulator: x north, y east,
z down, origin on the water surface above the pool's centre; the scene's up direction is
set to -z, so nothing is converted (a z-up remap is where sign errors hide). The vehicle
node sits at the centre of the hull (the model's centre of buoyancy) at
``z = depth_m + h / 2`` (telemetry depth is the top of the hull, 0 at the surface) and
carries the body frame (x forward, y starboard, z down) rotated by Fossen's zyx Euler
angles, R = Rz(yaw) Ry(pitch) Rx(roll). viser takes quaternions scalar-first (``wxyz``):
:func:`acrov_core.plant.kinematics.quaternion_wxyz` (re-exported here).

Content: the hull as a box of the AC-ROV's size with its body axes, a translucent ghost at
the reference depth and pitch, one arrow per thruster (length proportional to its force,
red when saturated, a grey line marking the limit both ways), the water surface, the pool's
bottom and hexagonal walls, the past track, and the planned trajectory as a depth-time
profile on a board beside the pool with a marker at the trajectory's current time.

Threading. :meth:`SceneHandle.update` only stores the latest frame (the control loop
calls it and must never wait); the scene's own thread pushes the newest frame to viser at
``rate_hz`` and drops the ones in between.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from typing import Any, Mapping, Sequence

import numpy as np
import viser

from acrov_core.plant.kinematics import quaternion_wxyz
from acrov_core.closed_loop.simulation import SimConfig
from acrov_core.plant.thrusters import ARROW_M_PER_N, ThrusterGeometry, arrow_m_per_n
from acrov_core.plant.thrusters import thruster_layout as _core_layout

__all__ = ["SceneHandle", "start_scene", "quaternion_wxyz", "thruster_layout", "ThrusterGeometry", "ARROW_M_PER_N"]

#: Forces below this are not drawn [N] (the thrusters' dead zone is 0.02 N).
ARROW_MIN_N = 0.01
#: Past track kept in the trail [s of vehicle time] and its sampling [s].
TRAIL_S = 120.0
TRAIL_STEP_S = 0.2
#: Width of the trajectory board [m], over the trajectory's whole duration; it stands east of
#: the pool's centre (y = BOARD_Y_M) with time running south (-x), i.e. left to right for the
#: initial camera, which looks east at the vehicle's side (pitch seen in profile).
BOARD_WIDTH_M = 2.0
BOARD_Y_M = 0.7
#: Pool: a hexagon 4 m wide across its corners.
POOL_RADIUS_M = 2.0

_HULL_COLOR = (250, 200, 40)
_GHOST_COLOR = (60, 220, 255)
_THRUST_COLOR = (60, 230, 120)
_SATURATED_COLOR = (255, 40, 40)
_LIMIT_COLOR = (95, 105, 120)
_TRAIL_COLOR = (255, 140, 40)
_PLAN_COLOR = (60, 220, 255)


def thruster_layout(config: SimConfig) -> list[ThrusterGeometry]:
    """Body-frame mounts and force directions of thrusters 1-6 (:func:`acrov_core.plant.thrusters.thruster_layout`)."""
    return _core_layout(config.thrusters)


def _num(mapping: Mapping[str, Any] | None, key: str, default: float = 0.0) -> float:
    """A finite float from a telemetry dict, or ``default`` (frames may miss fields)."""
    if not mapping:
        return default
    value = mapping.get(key, default)
    try:
        value = float(value)
    except (TypeError, ValueError):
        return default
    return value if math.isfinite(value) else default


def _hexagon(radius: float, z: float) -> np.ndarray:
    angles = np.arange(6) * (math.pi / 3.0)
    return np.stack([radius * np.cos(angles), radius * np.sin(angles), np.full(6, z)], axis=1)


def _polyline_segments(points: np.ndarray) -> np.ndarray:
    """(N, 3) points -> (N-1, 2, 3) segments for ``add_line_segments``."""
    return np.stack([points[:-1], points[1:]], axis=1).astype(np.float32)


class SceneHandle:
    """A running 3D scene; feed it frames with :meth:`update`, end it with :meth:`stop`.

    Use :func:`start_scene` to make one.
    """

    def __init__(self, server: viser.ViserServer, config: SimConfig, *, rate_hz: float) -> None:
        self.server = server
        self.config = config
        self.rate_hz = rate_hz
        self._thrusters = thruster_layout(config)
        #: Arrow length per newton [m/N], by the vehicle's largest thruster limit (arrow_m_per_n).
        self._arrow_scale = arrow_m_per_n(config.thrusters.limit_n)
        self._latest: Mapping[str, Any] | None = None
        self._latest_seq = 0
        self._pushed_seq = 0
        self._drawn_seq = 0  # the frame the last finished push drew
        self._trajectory: list[Mapping[str, Any]] | None = None
        self._trajectory_dirty = False
        self._trail: deque[tuple[float, float, float, float]] = deque()
        # Every frame goes through here for the trail, so coalescing the drawing loses no track.
        # deque.append/popleft are atomic: the only hand-off between the two threads.
        self._inbox: deque[Mapping[str, Any]] = deque(maxlen=4096)
        self._trail_dirty = False
        self._last_trail_push = 0.0
        self._board_x0 = 0.5 * BOARD_WIDTH_M
        self._board_y = BOARD_Y_M
        self._plan_t0, self._plan_duration = 0.0, 1.0
        self._plan_times = np.zeros(0)
        self._plan_depths = np.zeros(0)
        self._pushes = 0
        self._ticks = 0
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._build_static()
        self._build_dynamic()
        self._thread = threading.Thread(target=self._run, name="acrov-scene", daemon=True)
        self._thread.start()

    # --- public API -------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port viser bound (viser moves to the next free port when the asked one is taken)."""
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        host = "127.0.0.1" if host in ("0.0.0.0", "") else host
        host = f"[{host}]" if ":" in host else host  # an IPv6 literal
        return f"http://{host}:{self.port}"

    @property
    def pushes(self) -> int:
        """How many frames were pushed to viser so far (coalesced ones are not counted)."""
        return self._pushes

    @property
    def ticks(self) -> int:
        """How many of its periods (``1/rate_hz``) the scene thread has finished: at most one push each."""
        return self._ticks

    @property
    def updates(self) -> int:
        """How many frames :meth:`update` was given."""
        return self._latest_seq

    @property
    def drawn(self) -> int:
        """The number (1-based, in :meth:`update` order) of the frame the scene shows now (0: none yet)."""
        return self._drawn_seq

    def update(self, frame: Mapping[str, Any]) -> None:
        """Keep ``frame`` as the latest telemetry frame; the scene thread draws it (never blocks)."""
        self._latest = frame
        self._inbox.append(frame)
        self._latest_seq += 1

    def set_trajectory(self, points: Sequence[Mapping[str, Any]] | None) -> None:
        """Show the planned trajectory (dicts with t_s, depth_m, pitch_rad), or hide it with None."""
        self._trajectory = list(points) if points else None
        self._trajectory_dirty = True
        self._wake.set()

    def stop(self) -> None:
        """Stop the scene thread and the viser server (its port is free when this returns)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5.0)
        self.server.stop()

    def __enter__(self) -> "SceneHandle":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- construction -----------------------------------------------------------------
    def _build_static(self) -> None:
        scene = self.server.scene
        env = self.config.environment
        bottom = env.pool_depth_m
        scene.set_up_direction("-z")  # NED: up is -z
        surface = _hexagon(POOL_RADIUS_M, 0.0)
        floor = _hexagon(POOL_RADIUS_M, bottom)
        faces = np.array([[0, i, i + 1] for i in range(1, 5)], dtype=np.uint32)
        scene.add_mesh_simple("/pool/surface", surface.astype(np.float32), faces, color=(40, 120, 200),
                              opacity=0.18, side="double", cast_shadow=False, receive_shadow=False)
        scene.add_mesh_simple("/pool/bottom", floor.astype(np.float32), faces, color=(52, 60, 70),
                              side="double", cast_shadow=False)
        # A 10 cm grid on the bottom (inside the hexagon) to judge distances.
        scene.add_grid("/pool/bottom_grid", width=2.4, height=2.4, plane="xy", cell_size=0.1, section_size=0.5,
                       cell_color=(75, 85, 100), section_color=(105, 115, 130), position=(0.0, 0.0, bottom - 0.003))
        ring = np.concatenate([surface, surface[:1]])
        ring_floor = np.concatenate([floor, floor[:1]])
        edges = np.concatenate([_polyline_segments(ring), _polyline_segments(ring_floor),
                                np.stack([surface, floor], axis=1).astype(np.float32)])
        scene.add_line_segments("/pool/walls", edges, (90, 160, 220), thickness=0.006)
        end_x = self._board_x0 - BOARD_WIDTH_M
        scene.add_label("/pool/surface_label", "water surface", position=(end_x, self._board_y, 0.0),
                        anchor="bottom-left", font_screen_scale=0.8)
        scene.add_label("/pool/bottom_label", f"pool bottom {bottom * 100:.0f} cm", position=(end_x, self._board_y, bottom),
                        anchor="bottom-left", font_screen_scale=0.8)
        self._build_board(bottom)
        cam = self.server.initial_camera
        cam.up = (0.0, 0.0, -1.0)
        # A diver's view from under the surface, west of the vehicle, looking east at its port side.
        cam.position = (0.25, -0.7, 0.38)
        cam.look_at = (0.0, 0.25, 0.47)

    def _build_board(self, bottom: float) -> None:
        """Depth ticks every 10 cm on the trajectory board (labels every 20 cm)."""
        x0, y = self._board_x0, self._board_y
        ticks = []
        for k in range(int(round(bottom * 10)) + 1):
            z = 0.1 * k
            ticks.append(((x0, y, z), (x0 - BOARD_WIDTH_M, y, z)))
            if k % 2 == 0:
                self.server.scene.add_label(f"/board/tick_{k}", f"{z * 100:.0f} cm", position=(x0 + 0.02, y, z),
                                            anchor="center-right", font_screen_scale=0.8)
        self.server.scene.add_line_segments("/board/grid", np.array(ticks, dtype=np.float32), (70, 80, 95),
                                             thickness=0.002)
        self.server.scene.add_label("/board/title", "planned depth vs time →",
                                    position=(x0, y, -0.08), font_screen_scale=0.8)

    def _build_dynamic(self) -> None:
        scene = self.server.scene
        v = self.config.vehicle
        dims = (v.hull_length_m, v.hull_width_m, v.hull_height_m)
        z0 = 0.5 * v.hull_height_m
        self._vehicle = scene.add_frame("/vehicle", axes_length=0.11, axes_radius=0.0025, position=(0.0, 0.0, z0))
        scene.add_box("/vehicle/hull", _HULL_COLOR, dims, opacity=0.5, cast_shadow=False)
        scene.add_box("/vehicle/hull_edges", (30, 30, 30), dims, wireframe=True)
        # The ghost's frame is the reference: same x, y and yaw as the vehicle, reference depth and pitch.
        self._ghost = scene.add_frame("/ghost", axes_length=0.08, axes_radius=0.002, position=(0.0, 0.0, z0))
        scene.add_box("/ghost/hull", _GHOST_COLOR, dims, opacity=0.12, cast_shadow=False, receive_shadow=False)
        scene.add_box("/ghost/edges", _GHOST_COLOR, dims, wireframe=True)
        scale = self._arrow_scale
        limits = []
        self._arrows = []
        for i, (th, unit) in enumerate(zip(self._thrusters, self.config.thrusters.geometry_units)):
            p, d = np.array(th.position), np.array(th.direction)
            # The tails of the arrows at the forward and the reverse limit (a T200's differ).
            limits.append((p - d * unit.forward_n * scale, p - d * unit.reverse_n * scale))
            self._arrows.append(scene.add_arrows(
                f"/vehicle/thrust_{i + 1}", np.array([[p, p + 0.05 * d]], dtype=np.float32), _THRUST_COLOR,
                shaft_radius=0.005, head_radius=0.012, head_length=0.022, visible=False))
        scene.add_line_segments("/vehicle/thrust_limits", np.array(limits, dtype=np.float32), _LIMIT_COLOR,
                                thickness=0.001)
        self._trail_handle = scene.add_line_segments(
            "/trail", np.zeros((1, 2, 3), dtype=np.float32), _TRAIL_COLOR, thickness=0.004, visible=False)
        self._plan_handle = scene.add_line_segments(
            "/board/plan", np.zeros((1, 2, 3), dtype=np.float32), _PLAN_COLOR, thickness=0.006, visible=False)
        self._plan_marker = scene.add_icosphere("/board/now", radius=0.02, color=(255, 255, 255), visible=False)
        self._hud = self.server.gui.add_markdown("waiting for telemetry...")

    # --- the scene thread -------------------------------------------------------------
    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            next_t += period
            self._wake.wait(max(0.0, next_t - time.monotonic()))
            self._wake.clear()
            if self._stop.is_set():
                break
            try:
                self._tick()
            except Exception as exc:  # noqa: BLE001 - the scene must never take the server down
                print(f"acrov scene: frame skipped ({type(exc).__name__}: {exc})")
            self._ticks += 1
            if time.monotonic() - next_t > period:  # fell behind: do not try to catch up
                next_t = time.monotonic()

    def _tick(self) -> None:
        if self._trajectory_dirty:
            self._trajectory_dirty = False
            self._draw_plan(self._trajectory)
        self._drain_inbox()
        seq = self._latest_seq
        frame = self._latest
        if frame is None or seq == self._pushed_seq:
            return
        self._pushed_seq = seq
        with self.server.atomic():
            self._draw_frame(frame)
        self._pushes += 1
        self._drawn_seq = seq

    def _draw_frame(self, frame: Mapping[str, Any]) -> None:
        truth = frame.get("truth") or frame.get("state") or {}
        half_h = 0.5 * self.config.vehicle.hull_height_m
        x, y = _num(truth, "x_m"), _num(truth, "y_m")
        z = _num(truth, "depth_m") + half_h
        roll, pitch, yaw = _num(truth, "roll_rad"), _num(truth, "pitch_rad"), _num(truth, "yaw_rad")
        self._vehicle.position = (x, y, z)
        self._vehicle.wxyz = quaternion_wxyz(roll, pitch, yaw)
        ref = frame.get("reference") or {}
        self._ghost.position = (x, y, _num(ref, "depth_m", z - half_h) + half_h)
        self._ghost.wxyz = quaternion_wxyz(0.0, _num(ref, "pitch_rad"), yaw)
        self._draw_thrust(frame.get("thrust_n") or [], frame.get("saturated") or [])
        self._push_trail()
        self._draw_marker(frame.get("trajectory"))
        self._draw_hud(frame, truth, ref)

    def _draw_thrust(self, thrust: Sequence[float], saturated: Sequence[bool]) -> None:
        for i, (arrow, th) in enumerate(zip(self._arrows, self._thrusters)):
            force = float(thrust[i]) if i < len(thrust) and math.isfinite(float(thrust[i])) else 0.0
            if abs(force) < ARROW_MIN_N:
                arrow.visible = False
                continue
            p, d = np.array(th.position), np.array(th.direction)
            # Drawn as a push: the tip on the thruster, the tail out along -force, so the usual
            # downward thrust of the floating vehicle shows above the hull rather than inside it.
            arrow.points = np.array([[p - d * force * self._arrow_scale, p]], dtype=np.float32)
            red = i < len(saturated) and bool(saturated[i])
            arrow.colors = np.array(_SATURATED_COLOR if red else _THRUST_COLOR, dtype=np.uint8)
            arrow.visible = True

    def _drain_inbox(self) -> None:
        half_h = 0.5 * self.config.vehicle.hull_height_m
        while self._inbox:
            frame = self._inbox.popleft()
            truth = frame.get("truth") or frame.get("state") or {}
            self._add_trail(_num(frame, "t"), _num(truth, "x_m"), _num(truth, "y_m"), _num(truth, "depth_m") + half_h)

    def _add_trail(self, t: float, x: float, y: float, z: float) -> None:
        trail = self._trail
        if trail and t < trail[-1][0] - 1e-6:  # vehicle time went back: a new run
            trail.clear()
        if not trail or t - trail[-1][0] >= TRAIL_STEP_S - 1e-6:  # tolerance: times are sums of floats
            trail.append((t, x, y, z))
            self._trail_dirty = True
        while trail and trail[0][0] < t - TRAIL_S:
            trail.popleft()

    def _push_trail(self) -> None:
        # The trail is the heaviest message and the least urgent: at most 4 Hz.
        trail = self._trail
        now = time.monotonic()
        if self._trail_dirty and len(trail) >= 2 and now - self._last_trail_push >= 0.25:
            pts = np.array([p[1:] for p in trail], dtype=np.float32)
            self._trail_handle.points = _polyline_segments(pts)
            self._trail_handle.visible = True
            self._trail_dirty = False
            self._last_trail_push = now

    def _board_point(self, t_s: float, depth_m: float, duration_s: float) -> tuple[float, float, float]:
        return (self._board_x0 - BOARD_WIDTH_M * t_s / duration_s, self._board_y, depth_m)

    def _draw_plan(self, points: list[Mapping[str, Any]] | None) -> None:
        if not points or len(points) < 2:
            self._plan_handle.visible = False
            self._plan_marker.visible = False
            return
        t0 = _num(points[0], "t_s")
        duration = max(_num(points[-1], "t_s") - t0, 1e-6)
        self._plan_t0, self._plan_duration = t0, duration
        self._plan_times = np.array([_num(p, "t_s") for p in points])
        self._plan_depths = np.array([_num(p, "depth_m") for p in points])
        # At most ~2000 segments: decimate long tables (a 100 000-point upload stays cheap).
        step = max(1, len(points) // 2000)
        index = np.unique(np.append(np.arange(0, len(points), step), len(points) - 1))
        pts = np.array([self._board_point(self._plan_times[i] - t0, self._plan_depths[i], duration) for i in index],
                       dtype=np.float32)
        self._plan_handle.points = _polyline_segments(pts)
        self._plan_handle.visible = True

    def _draw_marker(self, trajectory: Mapping[str, Any] | None) -> None:
        if not trajectory or not self._plan_handle.visible:
            self._plan_marker.visible = False
            return
        elapsed = _num(trajectory, "elapsed_s")
        duration = _num(trajectory, "duration_s", self._plan_duration) or self._plan_duration
        elapsed = min(max(elapsed, 0.0), duration)
        depth = self._plan_depth(self._plan_t0 + elapsed)
        self._plan_marker.position = self._board_point(elapsed, depth, self._plan_duration)
        self._plan_marker.visible = True

    def _plan_depth(self, t_s: float) -> float:
        """Planned depth at ``t_s``, linear between the table's points."""
        return float(np.interp(t_s, self._plan_times, self._plan_depths))

    def _draw_hud(self, frame: Mapping[str, Any], truth: Mapping[str, Any], ref: Mapping[str, Any]) -> None:
        if self._pushes % 5:  # text at a quarter of the rate is plenty for a human
            return
        mode = frame.get("mode")
        mode_text = mode.get("active", "?") if isinstance(mode, Mapping) else str(mode or "?")
        self._hud.content = (
            f"**t** {_num(frame, 't'):.1f} s &nbsp; **mode** {mode_text}  \n"
            f"**depth** {_num(truth, 'depth_m') * 100:.1f} cm (ref {_num(ref, 'depth_m') * 100:.1f})  \n"
            f"**pitch** {math.degrees(_num(truth, 'pitch_rad')):.1f} deg "
            f"(ref {math.degrees(_num(ref, 'pitch_rad')):.1f})"
        )


def start_scene(*, host: str, port: int, config: SimConfig, rate_hz: float = 30.0) -> SceneHandle:
    """Start the viser server and the scene's thread; returns its handle.

    Parameters
    ----------
    host, port : str, int
        Where viser listens (it takes the next free port if ``port`` is busy: read
        :attr:`SceneHandle.port`).
    config : SimConfig
        The vehicle's geometry, thrusters and pool.
    rate_hz : float
        How often the newest frame is pushed to the browsers (20 Hz or more).
    """
    if not (1.0 <= rate_hz <= 120.0):
        raise ValueError(f"rate_hz must be in [1, 120], got {rate_hz}")
    server = viser.ViserServer(host=host, port=port, verbose=False)
    server.gui.configure_theme(dark_mode=True, show_share_button=False, show_logo=False)
    try:
        return SceneHandle(server, config, rate_hz=rate_hz)
    except BaseException:
        server.stop()
        raise
