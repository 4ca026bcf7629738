"""The pitch reserve of l1_ext_sat's depth-first shaping (acrov_core.controllers.l1_extended.scheduled_reserve)."""

import math

import pytest
from numpy.testing import assert_allclose

from acrov_core.controllers.l1_extended import L1ExtSatGains, scheduled_reserve

RIGHTING_NM = 0.6  # App. E: W zG
MARGIN_RAD = math.radians(0.9)


def reserve(pitch_deg: float, rate_mps: float, error_m: float = 0.0, full_rate_mps: float = 0.02) -> float:
    return scheduled_reserve(math.radians(pitch_deg), rate_mps, error_m, righting_moment_nm=RIGHTING_NM,
                             margin_rad=MARGIN_RAD, full_rate_mps=full_rate_mps, depth_lag_m=0.03)


def test_during_a_depth_change_it_holds_the_pitch_within_the_margin_against_the_righting_moment():
    assert_allclose(reserve(5.0, 0.03), RIGHTING_NM * math.sin(math.radians(5.0 - 0.9)))
    assert_allclose(reserve(-5.0, -0.03), reserve(5.0, 0.03))  # symmetric in the sign of pitch and rate


@pytest.mark.parametrize("pitch_deg", [0.0, 0.5, 0.9])
def test_a_target_within_the_margin_needs_no_reserve(pitch_deg):
    assert reserve(pitch_deg, 0.03) == 0.0


def test_it_fades_in_with_the_depth_reference_rate_and_is_off_at_a_constant_depth():
    full = reserve(5.0, 0.02)
    assert reserve(5.0, 0.0) == 0.0
    assert_allclose(reserve(5.0, 0.01), 0.5 * full)
    assert reserve(5.0, 0.05) == full


def test_it_fades_out_when_the_depth_falls_behind():
    full = reserve(5.0, 0.03)
    assert reserve(5.0, 0.03, error_m=-0.03) == full
    assert_allclose(reserve(5.0, 0.03, error_m=0.045), 0.5 * full)
    assert reserve(5.0, 0.03, error_m=0.06) == 0.0


def test_a_zero_full_rate_turns_it_off():
    assert reserve(5.0, 0.03, full_rate_mps=0.0) == 0.0


def test_the_defaults_keep_the_heave_first_and_the_margin_inside_the_settling_band():
    g = L1ExtSatGains()
    assert g.pitch_reserve_full_rate_mps == 0.0
    assert 0.0 < g.pitch_reserve_margin_rad < math.radians(1.0)


# --- the pitch-first preset, end to end (about 4 s) ---------------------------------------

@pytest.fixture(scope="module")
def pitch_first():
    from acrov_core.controllers.l1_extended import PITCH_FIRST_DIVES
    from acrov_core.runner import run_scenario
    return {(sc, c): run_scenario(sc, c, gains=PITCH_FIRST_DIVES if c == "l1_ext_sat" else None).metrics
            for sc in ("nominal", "pool-nominal") for c in ("pid", "l1_ext_sat", "l1_ext_pid")}


@pytest.mark.parametrize("scenario", ["nominal", "pool-nominal"])
def test_pitch_first_preset_settles_the_pitch_as_fast_as_pid_and_tracks_like_l1_ext_pid(pitch_first, scenario):
    sat = pitch_first[scenario, "l1_ext_sat"]
    assert sat.pitch.settling_time_s is not None
    assert sat.pitch.settling_time_s <= pitch_first[scenario, "pid"].pitch.settling_time_s
    assert sat.depth.ss_rmse_m <= 1.1 * pitch_first[scenario, "l1_ext_pid"].depth.ss_rmse_m
    assert not sat.surfaced
