"""Where a camera frame goes on the telemetry clock: at its capture time when the camera says it, else its arrival."""

from __future__ import annotations

import pytest

from acrov_server.media.camera import CapturedFrame
from acrov_server.media.camera_recorder import CameraRecorder, ClockNote, capture_latency_s


def _frame(arrival_mono: float, arrival_wall: float, **headers: str) -> CapturedFrame:
    return CapturedFrame(arrival_mono=arrival_mono, arrival_wall=arrival_wall, jpeg=b"", headers=headers)


@pytest.mark.parametrize(("headers", "latency"), [
    ({"x-capture-time": "999.9"}, pytest.approx(0.1)),  # our test camera
    ({"x-timestamp": "999.95"}, pytest.approx(0.05)),  # mjpg-streamer
    ({"x-capture-time": "1000.5"}, None),  # captured after it arrived: another clock
    ({"x-capture-time": "990.0"}, None),  # 10 s on the way: another clock
    ({"x-capture-time": "soon"}, None),
    ({}, None),
])
def test_a_capture_time_is_believed_only_when_plausible(headers: dict[str, str], latency: object) -> None:
    assert capture_latency_s(_frame(50.0, 1000.0, **headers)) == latency


def test_a_stamped_frame_goes_at_its_capture_and_jitter_never_reorders_frames() -> None:
    recorder = CameraRecorder("http://camera/stream", time_scale=2.0, period_wall_s=0.1)
    note = ClockNote(t_s=10.0, mono=50.0, run_path=None, mcap=None)
    arrived = _frame(50.05, 1000.0)  # no header: at its arrival, 0.05 s wall after the period
    assert recorder._vehicle_time(arrived, note, capture_latency_s(arrived)) == pytest.approx(10.1)
    stamped = _frame(50.08, 1000.0, **{"x-capture-time": "999.9"})  # captured 0.02 s wall before the period
    assert recorder._vehicle_time(stamped, note, capture_latency_s(stamped)) == pytest.approx(10.1)  # not 9.96
    assert recorder.capture_stamped == 1
    new_run = ClockNote(t_s=0.0, mono=60.0, run_path=None, mcap=None)  # a reset: the clock starts over
    assert recorder._vehicle_time(_frame(60.01, 1010.0), new_run, None) == pytest.approx(0.02)


def test_a_new_runs_first_frames_are_not_held_at_the_old_runs_last_stamp() -> None:
    """A reset 0.5 s into a run: the new run's clock starts at 0, its frames are not put at the old run's 0.5 s."""
    from pathlib import Path

    recorder = CameraRecorder("http://camera/stream", time_scale=1.0, period_wall_s=0.1)
    old = ClockNote(t_s=0.5, mono=50.0, run_path=Path("runs/a"), mcap=None)
    assert recorder._vehicle_time(_frame(50.0, 1000.0), old, None) == pytest.approx(0.5)
    new = ClockNote(t_s=0.0, mono=50.1, run_path=Path("runs/b"), mcap=None)
    assert recorder._vehicle_time(_frame(50.12, 1000.12), new, None) == pytest.approx(0.02)
