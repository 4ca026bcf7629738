"""acrov_server/scene.py without a browser: frames and geometry, the coalescing thread, and stop()."""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np
import pytest
from viser import transforms as tf

from acrov_core.plant.kinematics import R
from acrov_core.closed_loop.simulation import SimConfig
from acrov_core.plant.thrusters import ThrusterParams, allocation_matrix
from acrov_server.scene import ARROW_M_PER_N, quaternion_wxyz, start_scene, thruster_layout
from acrov_server.testing import port_is_free

from ..waiting import until
from .conftest import free_port


def wait_ticks(scene: object, ticks: int, *, guard_s: float = 20.0) -> None:
    """Until the scene thread has finished ``ticks`` periods (the deadline only guards a hung thread)."""
    until(lambda: scene.ticks >= ticks, lambda: f"the scene thread is stuck at tick {scene.ticks}",  # type: ignore[attr-defined]
          guard_s=guard_s)


def wait_drawn(scene: object, *, guard_s: float = 20.0) -> None:
    """Until the scene shows the latest frame it was given."""
    until(lambda: scene.drawn == scene.updates, "the scene never drew its latest frame",  # type: ignore[attr-defined]
          guard_s=guard_s)


def frame(t: float, *, depth: float = 0.3, pitch: float = 0.05, thrust: list[float] | None = None,
          saturated: list[bool] | None = None) -> dict[str, Any]:
    return {
        "t": t, "mode": {"active": "auto", "auto_depth": True, "auto_pitch": True},
        "state": {"depth_m": depth, "pitch_rad": pitch},
        "truth": {"x_m": 0.1, "y_m": -0.2, "depth_m": depth, "roll_rad": 0.01, "pitch_rad": pitch, "yaw_rad": 0.3},
        "reference": {"depth_m": 0.4, "pitch_rad": 0.0},
        "thrust_n": thrust or [0.1, -0.1, 0.0, 0.0, 0.9, 1.1],
        "saturated": saturated or [False] * 5 + [True],
        "trajectory": {"id": "x", "elapsed_s": t, "duration_s": 60.0},
    }


@pytest.mark.parametrize("angles", [(0.0, 0.0, 0.0), (0.1, 0.2, 0.3), (-0.5, 0.3, 2.0), (0.0, -1.2, -2.5)])
def test_quaternion_is_fossen_zyx_scalar_first(angles: tuple[float, float, float]) -> None:
    q = quaternion_wxyz(*angles)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
    # viser's SO3 takes wxyz: its matrix must be the kinematics' R = Rz Ry Rx (body -> NED).
    np.testing.assert_allclose(tf.SO3(np.array(q)).as_matrix(), R(*angles), atol=1e-12)


def test_positive_pitch_lifts_the_nose_in_the_scene() -> None:
    # NED world, z down: the body x axis of a nose-up vehicle has a negative z component.
    nose = tf.SO3(np.array(quaternion_wxyz(0.0, math.radians(10), 0.0))) @ np.array([1.0, 0.0, 0.0])
    assert nose[2] < -0.1


def test_thruster_layout_reproduces_the_allocation_matrix() -> None:
    params = ThrusterParams()
    layout = thruster_layout(SimConfig(thrusters=params))
    B = np.zeros((6, 6))
    for i, th in enumerate(layout):
        r, d = np.array(th.position), np.array(th.direction)
        B[:3, i] = d
        B[3:, i] = np.cross(r, d)
    expected = allocation_matrix(params)
    # Roll is unactuated in eq. 7.4 (its row is zero); every other row must match.
    np.testing.assert_allclose(B[[0, 1, 2, 4, 5]], expected[[0, 1, 2, 4, 5]], atol=1e-12)
    assert layout[4].position[0] > 0 > layout[5].position[0]  # 5 front, 6 rear


def test_scene_draws_frames_coalesced_and_stop_releases_port() -> None:
    port = free_port()
    threads_before = {t.ident for t in threading.enumerate()}
    scene = start_scene(host="127.0.0.1", port=port, config=SimConfig(), rate_hz=30.0)
    try:
        assert scene.port == port and scene.url == f"http://127.0.0.1:{port}"
        scene.set_trajectory([{"t_s": 0.0, "depth_m": 0.0, "pitch_rad": 0.0},
                              {"t_s": 20.0, "depth_m": 0.4, "pitch_rad": 0.0},
                              {"t_s": 60.0, "depth_m": 0.4, "pitch_rad": 0.0}])
        # 300 frames as fast as possible: update() only stores the frame, and the pusher draws the
        # latest one once per tick (1/rate_hz), so the burst is coalesced: counted, not timed.
        ticks0 = scene.ticks
        for k in range(300):
            scene.update(frame(0.1 * k))
        burst_ticks = scene.ticks - ticks0  # the ticks the burst spanned (0 or 1 on an idle machine)
        wait_drawn(scene)
        assert scene.drawn == scene.updates == 300  # the latest frame is the one shown
        # At most one push per tick, and only the ticks during the burst and the one after it saw a new frame.
        assert 1 <= scene.pushes <= burst_ticks + 2 < 300
        assert scene._vehicle.position == pytest.approx((0.1, -0.2, 0.3 + 0.076))
        np.testing.assert_allclose(scene._vehicle.wxyz, quaternion_wxyz(0.01, 0.05, 0.3), atol=1e-6)
        assert scene._ghost.position[2] == pytest.approx(0.4 + 0.076)
        rear = scene._arrows[5]
        assert rear.visible and tuple(rear.colors.tolist()) == (255, 40, 40)  # saturated: red
        length = float(np.linalg.norm(rear.points[0, 1] - rear.points[0, 0]))
        assert length == pytest.approx(1.1 * ARROW_M_PER_N, rel=1e-5)  # length follows the force
        assert tuple(scene._arrows[4].colors.tolist()) != (255, 40, 40)
        assert not scene._arrows[2].visible  # no force, no arrow
        assert scene._plan_handle.visible and scene._plan_marker.visible
        assert scene._trail_handle.visible and len(scene._trail) >= 140  # every frame fed the trail
        # Frames slower than the ticks: each one is drawn, once and in order (what the scene shows is
        # never older than the latest frame), and no tick pushes without a new frame.
        for k in range(10):
            pushes, ticks = scene.pushes, scene.ticks
            scene.update(frame(30.0 + 0.1 * k))
            wait_drawn(scene)
            assert scene.drawn == scene.updates == 301 + k
            assert scene.pushes == pushes + 1 and scene.ticks > ticks
        idle_pushes, idle_ticks = scene.pushes, scene.ticks
        wait_ticks(scene, idle_ticks + 3)
        assert scene.pushes == idle_pushes  # nothing new: nothing pushed
    finally:
        scene.stop()
    assert port_is_free(port)
    assert not scene._thread.is_alive()
    leftovers = [t for t in threading.enumerate() if t.ident not in threads_before and t.name == "acrov-scene"]
    assert not leftovers
    scene.stop()  # idempotent


def test_scene_survives_bad_frames() -> None:
    scene = start_scene(host="127.0.0.1", port=free_port(), config=SimConfig())
    try:
        scene.update({"t": float("nan"), "truth": {"depth_m": "deep"}, "thrust_n": [float("inf")] * 6})
        scene.update({})
        wait_drawn(scene)
        scene.update(frame(1.0))
        wait_drawn(scene)
        assert scene.drawn == 3
        assert scene._vehicle.position[2] == pytest.approx(0.376)
        scene.set_trajectory(None)
        wait_ticks(scene, scene.ticks + 2)  # the plan is redrawn at the next tick
        assert not scene._plan_handle.visible
    finally:
        scene.stop()


def test_start_scene_rejects_a_slow_rate() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        start_scene(host="127.0.0.1", port=free_port(), config=SimConfig(), rate_hz=0.5)
