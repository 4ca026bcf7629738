"""The pitch reserve of l1_ext_sat's depth-first shaping (acrov_core.controllers.l1_extended.scheduled_reserve)
and the PITCH_FIRST gains that turn it on with the feedforward."""

import math

import pytest
from numpy.testing import assert_allclose

from acrov_core.controllers.l1_extended import PITCH_FIRST, L1ExtSatController, L1ExtSatGains, scheduled_reserve
from acrov_core.signals import Reference, SensorSample

RIGHTING_NM = 0.6  # App. E: W zG
MARGIN_RAD = math.radians(0.9)
MARGIN = L1ExtSatGains().pitch_reserve_margin_rad


def reserve(pitch_deg: float, error_m: float = 0.0) -> float:
    return scheduled_reserve(math.radians(pitch_deg), error_m, righting_moment_nm=RIGHTING_NM, margin_rad=MARGIN_RAD,
                             depth_lag_m=0.03)


def test_it_holds_the_pitch_within_the_margin_against_the_righting_moment():
    assert_allclose(reserve(5.0), RIGHTING_NM * math.sin(math.radians(5.0 - 0.9)))
    assert_allclose(reserve(-5.0), reserve(5.0))  # symmetric in the sign of the pitch


@pytest.mark.parametrize("pitch_deg", [0.0, 0.5, 0.9])
def test_a_target_within_the_margin_needs_no_reserve(pitch_deg):
    assert reserve(pitch_deg) == 0.0


def test_it_fades_out_when_the_depth_falls_behind():
    full = reserve(5.0)
    assert reserve(5.0, error_m=-0.03) == full
    assert_allclose(reserve(5.0, error_m=0.045), 0.5 * full)
    assert reserve(5.0, error_m=0.06) == 0.0


def test_the_defaults_keep_the_heave_first_and_the_margin_inside_the_settling_band():
    g = L1ExtSatGains()
    assert not g.pitch_reserve
    assert 0.0 < g.pitch_reserve_margin_rad < math.radians(1.0)


def test_the_controller_keeps_it_only_for_a_pitched_target_and_when_on():
    def kept(pitch_deg: float, **gains: bool) -> float:
        ctrl = L1ExtSatController(gains)
        ctrl.step(SensorSample(t_s=0.0, depth_m=0.4, roll_rad=0.0, pitch_rad=math.radians(pitch_deg), yaw_rad=0.0,
                               depth_rate_mps=0.0, roll_rate_radps=0.0, pitch_rate_radps=0.0, yaw_rate_radps=0.0),
                  Reference.hold(0.4, math.radians(pitch_deg)))
        return ctrl.pitch_reserve_nm

    expected = L1ExtSatController().context.vehicle.righting_moment_nm * math.sin(math.radians(5.0) - MARGIN)
    assert_allclose(kept(5.0, pitch_reserve=True), expected)
    assert kept(0.0, pitch_reserve=True) == 0.0
    assert kept(5.0) == 0.0


# --- PITCH_FIRST end to end (about 5 s) -----------------------------------------------------

@pytest.fixture(scope="module")
def pitch_first():
    from acrov_core.runner import run_scenario
    runs = {(sc, c): run_scenario(sc, c, gains=PITCH_FIRST if c == "l1_ext_sat" else None).metrics
            for sc in ("nominal", "pool-nominal") for c in ("pid", "l1_ext_sat", "l1_ext_pid")}
    for off in PITCH_FIRST:     # each mechanism alone, on App. E's plant
        runs["nominal", off] = run_scenario("nominal", "l1_ext_sat", gains={**PITCH_FIRST, off: False}).metrics
    return runs


@pytest.mark.parametrize("scenario", ["nominal", "pool-nominal"])
def test_pitch_first_settles_the_pitch_as_fast_as_pid_and_tracks_like_l1_ext_pid(pitch_first, scenario):
    sat = pitch_first[scenario, "l1_ext_sat"]
    assert sat.pitch.settling_time_s is not None
    assert sat.pitch.settling_time_s <= pitch_first[scenario, "pid"].pitch.settling_time_s
    assert sat.depth.ss_rmse_m <= 1.1 * pitch_first[scenario, "l1_ext_pid"].depth.ss_rmse_m
    assert not sat.surfaced


@pytest.mark.parametrize("off", sorted(PITCH_FIRST))
def test_each_of_its_two_mechanisms_is_needed(pitch_first, off):
    # Without the reserve the shaping gives the moment up in the dive; without the feedforward the
    # depth lags the dive beyond 3 cm and the reserve fades out. PID: 6.0 s.
    assert pitch_first["nominal", off].pitch.settling_time_s > 20.0
