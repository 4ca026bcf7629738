"""The overrun alert: every overrun is counted, the alert rises on a pattern or a stall."""

from pathlib import Path

from acrov_server.web.runtime import Runtime

from .conftest import settings_for


def active_codes(vehicle) -> set[str]:
    return {a["code"] for a in vehicle.alerts.active()}


def test_one_hiccup_is_counted_not_alerted_a_pattern_or_a_stall_is(tmp_path: Path):
    vehicle = Runtime(settings_for(tmp_path, record=False, time_scale=1.0)).supervisor
    vehicle.note_overrun(0.002)
    assert vehicle.monitor.overruns == 1
    assert "overrun" not in active_codes(vehicle)
    vehicle.note_overrun(0.002)
    vehicle.note_overrun(0.002)
    assert "overrun" in active_codes(vehicle)
    stalled = Runtime(settings_for(tmp_path / "b", record=False, time_scale=1.0)).supervisor
    stalled.note_overrun(0.25)  # longer than the 100 ms period
    assert "overrun" in active_codes(stalled)
