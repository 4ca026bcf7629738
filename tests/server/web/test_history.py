"""The flight history behind ``GET /api/history``: a bounded ring on the web side, read in windows.

The ring is checked on frames we build (times, a reset, its bound, the thinning); the route on a
live server (its columns match the frames, the window and its validation).
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import httpx
import pytest

from acrov_client import AcrovClient
from acrov_server.web.history import COLUMNS, FlightHistory
from acrov_server.testing import LiveServer

from ..conftest import TOKEN, wait_for


def frame(t: float, *, depth: float = 0.1, target: float | None = 0.2, depth_valid: bool | None = None,
          attitude_valid: bool = True) -> Any:
    """What the history reads of a telemetry frame (no validity block unless ``depth_valid`` is given)."""
    validity = None if depth_valid is None else SimpleNamespace(
        depth=SimpleNamespace(valid=depth_valid), attitude=SimpleNamespace(valid=attitude_valid))
    return SimpleNamespace(t=t, state=SimpleNamespace(depth_m=depth, pitch_rad=0.01),
                           reference=SimpleNamespace(depth_m=depth + 0.01, pitch_rad=0.0, target_depth_m=target,
                                                     target_pitch_rad=None),
                           thrust_n=[0.0, 0.0, 0.0, 0.0, 0.5, -0.5], validity=validity)


def test_a_window_is_the_last_seconds_oldest_first() -> None:
    h = FlightHistory(0.1)
    for k in range(100):
        h.append(frame(k * 0.1, depth=k * 0.01))
    rows = h.window(2.0)
    assert rows[0, 0] == pytest.approx(7.9) and rows[-1, 0] == pytest.approx(9.9)  # 9.9 - 2.0 = 7.9 included
    assert list(rows[-1, 1:3]) == pytest.approx([0.99, 1.0])
    assert rows[-1, COLUMNS.index("target_depth_m")] == pytest.approx(0.2)
    assert math.isnan(rows[-1, COLUMNS.index("target_pitch_rad")])  # manual axis: no target
    assert list(rows[-1, -2:]) == [0.5, -0.5]


def test_an_invalid_measurement_is_a_gap_not_a_held_value() -> None:
    h = FlightHistory(0.1)
    h.append(frame(0.0, depth=0.2, depth_valid=True))
    h.append(frame(0.1, depth=0.2, depth_valid=False))  # the held reading of a failed sensor
    h.append(frame(0.2, depth=0.2, depth_valid=True, attitude_valid=False))
    rows = h.window(60.0)
    depth, pitch = COLUMNS.index("depth_m"), COLUMNS.index("pitch_rad")
    assert rows[0, depth] == pytest.approx(0.2) and math.isnan(rows[1, depth])
    assert not math.isnan(rows[1, pitch]) and math.isnan(rows[2, pitch]) and rows[2, depth] == pytest.approx(0.2)
    assert rows[1, COLUMNS.index("reference_depth_m")] == pytest.approx(0.21)  # the reference is not a measurement


def test_the_ring_is_bounded_and_wraps() -> None:
    h = FlightHistory(0.1, keep_s=5.0)
    for k in range(200):
        h.append(frame(k * 0.1))
    assert len(h) == h.capacity == 51
    rows = h.window(1e9)
    assert len(rows) == 51 and rows[-1, 0] == pytest.approx(19.9) and rows[0, 0] == pytest.approx(14.9)
    assert all(b > a for a, b in zip(rows[:-1, 0], rows[1:, 0]))  # oldest first across the wrap


def test_a_long_window_is_thinned_and_keeps_the_newest() -> None:
    h = FlightHistory(0.1)
    for k in range(5000):
        h.append(frame(k * 0.1))
    rows = h.window(500.0, max_samples=100)
    assert len(rows) <= 100 and rows[-1, 0] == pytest.approx(499.9)


def test_time_going_back_is_a_new_vehicle() -> None:
    h = FlightHistory(0.1)
    for k in range(30):
        h.append(frame(10.0 + k * 0.1))
    h.append(frame(0.0))
    assert len(h) == 1 and h.window(60.0)[0, 0] == 0.0
    assert len(FlightHistory(0.1).window(60.0)) == 0


@pytest.mark.e2e
def test_the_route_serves_the_frames_and_validates_its_window(shared: LiveServer) -> None:
    with AcrovClient(shared.url, token=TOKEN) as client:
        client.reset_sim(seed=1)
        last = wait_for(client, lambda f: f["t"] > 3.0)
    with httpx.Client(base_url=shared.url, timeout=10.0) as http:
        # The whole flight since the reset (a few hundred periods: not thinned), the frame in it.
        body = http.get("/api/history", params={"seconds": 600}).json()
        assert set(body) == {"instance_id", *COLUMNS}
        assert body["instance_id"] == last["instance_id"]
        t = body["t_s"]
        assert len(t) == len(body["depth_m"]) == len(body["thrust6_n"]) and t == sorted(t)
        assert t[0] < 1.0 and last["t"] <= t[-1], (t[0], t[-1])  # the reset started it afresh
        short = http.get("/api/history", params={"seconds": 2.0}).json()["t_s"]
        assert short and short[-1] - short[0] <= 2.0 + 1e-9
        i = t.index(last["t"])  # the very frame the socket sent, stored whole
        assert body["depth_m"][i] == last["state"]["depth_m"]
        assert body["thrust5_n"][i] == last["thrust_n"][4]
        assert body["target_depth_m"][i] == last["reference"]["target_depth_m"]
        for bad in ("0", "-1", "601", "nan", "inf", "x"):
            r = http.get("/api/history", params={"seconds": bad})
            assert r.status_code == 422 and r.json()["code"] == "invalid_input", (bad, r.text)
            assert "seconds" in r.text
        config = http.get("/api/config").json()
        env = config["envelope"]
        assert env["depth_max_m"] == config["depth_max_m"] and 0.05 < env["max_descent_rate_mps"] < 0.12
        assert config["history_s"] == 600.0
        assert http.get("/api/token").status_code == 401
        assert http.get("/api/token", headers={"Authorization": "Bearer wrong-token-0123456"}).json()["code"] == \
            "unauthorized"
        assert http.get("/api/token", headers={"Authorization": f"Bearer {TOKEN}"}).json()["ok"] is True


def test_a_vehicle_with_more_vertical_thrusters_sums_each_group() -> None:
    """The BlueROV2 Heavy's groups (vertical_groups): 5+6 front, 7+8 rear, into thrust5_n and thrust6_n."""
    h = FlightHistory(0.1, groups=((4, 5), (6, 7)))
    eight = frame(0.0)
    eight.thrust_n = [9.0, 9.0, 9.0, 9.0, 1.0, 2.0, -3.0, -4.5]
    h.append(eight)
    assert list(h.window(1.0)[-1, -2:]) == [3.0, -7.5]
