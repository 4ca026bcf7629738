"""The pitch reserve of l1_ext_sat's depth-first shaping (acrov_core.controllers.l1_extended.scheduled_reserve)."""

import math

import pytest
from numpy.testing import assert_allclose

from acrov_core.controllers.l1_extended import (
    L1ExtSatController,
    L1ExtSatGains,
    pitch_hold_moment_nm,
    scheduled_reserve,
)
from acrov_core.signals import Reference, SensorSample

RIGHTING_NM = 0.6  # App. E: W zG
MARGIN_RAD = math.radians(0.9)
REACH_N, L1_M = 2.2, 0.06   # App. E's vertical pair


def moment(pitch_deg: float) -> float:
    return pitch_hold_moment_nm(math.radians(pitch_deg), righting_moment_nm=RIGHTING_NM, margin_rad=MARGIN_RAD)


def reserve(pitch_deg: float, error_m: float = 0.0, need_n: float = 1.2) -> float:
    return scheduled_reserve(moment(pitch_deg), error_m, need_n, depth_lag_m=0.03, heave_reach_n=REACH_N, l1_m=L1_M,
                             tolerance_n=0.05)


def test_it_holds_the_pitch_within_the_margin_against_the_righting_moment():
    assert_allclose(moment(5.0), RIGHTING_NM * math.sin(math.radians(5.0 - 0.9)))
    assert_allclose(moment(-5.0), moment(5.0))  # symmetric in the sign of the pitch
    assert reserve(5.0) == moment(5.0)


@pytest.mark.parametrize("pitch_deg", [0.0, 0.5, 0.9])
def test_a_target_within_the_margin_needs_no_reserve(pitch_deg):
    assert reserve(pitch_deg) == 0.0


def test_it_fades_out_when_the_depth_falls_behind():
    full = reserve(5.0)
    assert reserve(5.0, error_m=-0.03) == full
    assert_allclose(reserve(5.0, error_m=0.045), 0.5 * full)
    assert reserve(5.0, error_m=0.06) == 0.0


def test_it_fades_out_when_the_heave_need_does_not_fit_beside_it():
    cap = REACH_N - moment(5.0) / L1_M          # 1.48 N at 5 deg
    assert reserve(5.0, need_n=cap - 0.05) == moment(5.0)
    assert_allclose(reserve(5.0, need_n=cap), 0.5 * moment(5.0))
    assert reserve(5.0, need_n=cap + 0.05) == 0.0


def test_the_defaults_keep_it_with_its_margin_inside_the_settling_band():
    g = L1ExtSatGains()
    assert g.pitch_reserve and g.depth_feedforward
    assert 0.0 < g.pitch_reserve_margin_rad < math.radians(1.0)


def _hold(ctrl: L1ExtSatController, depth_m: float, pitch_deg: float, periods: int = 1) -> None:
    for _ in range(periods):
        ctrl.step(SensorSample(t_s=0.0, depth_m=depth_m, roll_rad=0.0, pitch_rad=math.radians(pitch_deg), yaw_rad=0.0,
                               depth_rate_mps=0.0, roll_rate_radps=0.0, pitch_rate_radps=0.0, yaw_rate_radps=0.0),
                  Reference.hold(depth_m, math.radians(pitch_deg)))


def test_the_controller_keeps_it_only_for_a_pitched_target_and_when_on():
    def kept(pitch_deg: float, **gains: bool) -> float:
        ctrl = L1ExtSatController(gains)
        _hold(ctrl, 0.4, pitch_deg)
        return ctrl.pitch_reserve_nm

    ctrl = L1ExtSatController()
    expected = pitch_hold_moment_nm(math.radians(5.0), righting_moment_nm=ctrl.context.vehicle.righting_moment_nm,
                                    margin_rad=ctrl.gains.pitch_reserve_margin_rad)
    assert_allclose(kept(5.0), expected)        # a new controller's heave need: u_a = 0, it fits
    assert kept(0.0) == 0.0
    assert kept(5.0, pitch_reserve=False) == 0.0


# --- end to end (about 2 s): each of the two mechanisms is needed for the pitch through the pitched dive -----

@pytest.fixture(scope="module")
def ablated():
    from acrov_core.experiments.runner import run_scenario
    return {off: run_scenario("nominal", "l1_ext_sat", gains={off: False}).metrics
            for off in ("pitch_reserve", "depth_feedforward")}


@pytest.mark.parametrize("off", ["pitch_reserve", "depth_feedforward"])
def test_each_of_the_two_mechanisms_is_needed(ablated, off):
    # Without the reserve the shaping gives the moment up in the dive; without the feedforward the
    # depth lags the dive beyond 3 cm and the reserve fades out. With both: 5.0 s, PID's 6.0 s
    # (test_comparison_e2e).
    assert ablated[off].pitch.settling_time_s > 20.0


def test_a_general_geometrys_cap_replaces_the_pairs():
    """``cap_n`` (the polygon's heave room beside the hold moment, in the need's direction) decides the fade:
    the same need fits under a roomier cap and not under a tighter one; without it, the pair's cap."""
    m = moment(5.0)
    pair_cap = REACH_N - m / L1_M
    kw = dict(depth_lag_m=0.03, heave_reach_n=REACH_N, l1_m=L1_M, tolerance_n=0.05)
    assert scheduled_reserve(m, 0.0, pair_cap, cap_n=None, **kw) == pytest.approx(0.5 * m)  # on the pair's cap
    assert scheduled_reserve(m, 0.0, pair_cap, cap_n=pair_cap + 0.05, **kw) == pytest.approx(m)
    assert scheduled_reserve(m, 0.0, pair_cap, cap_n=pair_cap - 0.05, **kw) == 0.0
