"""App. A.5's qualitative findings, on our honestly chosen values (docs/roll-disk.md), never tuned to them.

Each of scenarios 1, 2, 3 and 4-big is run once for the module (about 1 s each).
"""

import pytest

from acrov_core.roll_disk import load_roll_disk_scenario, run_roll_disk
from acrov_core.roll_disk.runner import RollDiskRun


@pytest.fixture(scope="module")
def runs() -> dict[str, RollDiskRun]:
    out = {}
    for name in ("roll-disk-1", "roll-disk-2", "roll-disk-3"):
        out[name] = run_roll_disk(load_roll_disk_scenario(name), gyroscopic=False)
    big = load_roll_disk_scenario("roll-disk-4-big")
    out["big"] = run_roll_disk(big, gyroscopic=False)
    out["big-gyro"] = run_roll_disk(big, gyroscopic=True)
    return out


def _ptp(run: RollDiskRun, axis: str) -> float:
    return run.summary()[axis]["peak_to_peak_rad"]


def test_the_disk_at_least_halves_the_roll_range(runs):
    assert _ptp(runs["roll-disk-2"], "roll") < 0.5 * _ptp(runs["roll-disk-1"], "roll")


@pytest.mark.xfail(strict=True, reason=(
    "ours does better than 'about half': roll peak to peak 0.914 deg without the disk, 0.083 deg with it (9 %); "
    "the thesis' 8.5 -> 4.2 deg (49 %) came with its disk saturating at 1500 rad/s, ours peaks at 991 rad/s"))
def test_the_disk_about_halves_the_roll_range(runs):
    ratio = _ptp(runs["roll-disk-2"], "roll") / _ptp(runs["roll-disk-1"], "roll")
    assert 0.3 < ratio < 0.7


def test_pitch_is_worse_with_the_disk_and_restored_by_the_feedforward(runs):
    without, disk, ff = (_ptp(runs[n], "pitch") for n in ("roll-disk-1", "roll-disk-2", "roll-disk-3"))
    assert disk > 1.5 * without
    assert ff < without
    s3 = runs["roll-disk-3"].summary()["pitch"]
    assert max(abs(s3["min_rad"]), abs(s3["max_rad"])) < 0.3 * 3.141592653589793 / 180  # "under 0.3 deg"


def test_feedforward_keeps_the_roll_of_scenario_2(runs):
    assert _ptp(runs["roll-disk-3"], "roll") < 0.5 * _ptp(runs["roll-disk-1"], "roll")


def test_the_big_disk_gyroscopic_torques_grow_its_roll_several_times(runs):
    assert _ptp(runs["big-gyro"], "roll") > 3.0 * _ptp(runs["big"], "roll")


def test_yaw_follows_its_oscillation(runs):
    for run in runs.values():
        yaw = run.summary()["yaw"]
        assert yaw["min_rad"] == pytest.approx(-0.785, abs=0.03) and yaw["max_rad"] == pytest.approx(0.785, abs=0.03)


def test_the_disk_stays_within_its_motor_limit(runs):
    for run in runs.values():
        assert run.summary()["disk"]["speed_max_radps"] <= 1500.0
