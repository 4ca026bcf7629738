"""The vertical pair: eq. 7.4 and its inverse, the reach of saturating thrusters, the depth-first fit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from acrov_core.plant.thrusters import SaturationPriority, ThrusterParams, allocate
from acrov_core.plant.vertical_pair import VerticalPair

PAIR = ThrusterParams().vertical_pair()  # L1 = 0.06 m, 1.1 N each
heave = st.floats(-10.0, 10.0, allow_nan=False)
moment = st.floats(-1.0, 1.0, allow_nan=False)
thrust = st.floats(-5.0, 5.0, allow_nan=False)
arm = st.floats(0.01, 0.5, allow_nan=False)


@given(heave, moment, arm)
def test_combine_undoes_split(tau_z, tau_theta, l1):
    pair = VerticalPair(l1_m=l1, limit_n=1.1)
    assert_allclose(pair.combine(*pair.split(tau_z, tau_theta)), (tau_z, tau_theta), rtol=1e-12, atol=1e-12)


@given(thrust, thrust, arm)
def test_split_undoes_combine(f_front, f_rear, l1):
    pair = VerticalPair(l1_m=l1, limit_n=1.1)
    assert_allclose(pair.split(*pair.combine(f_front, f_rear)), (f_front, f_rear), rtol=1e-12, atol=1e-12)


def test_split_convention_front_and_rear():
    # Nose-up comes from the rear thruster 6 pushing down harder (eq. 7.4, thruster 5 at x = +L1).
    f_front, f_rear = PAIR.split(1.2, 0.03)
    assert (f_front, f_rear) == pytest.approx((0.35, 0.85))


def test_split_and_combine_work_on_arrays_elementwise():
    tau_z, tau_theta = np.array([1.2, -0.4, 2.0]), np.array([0.03, 0.0, -0.05])
    f_front, f_rear = PAIR.split(tau_z, tau_theta)
    for i in range(3):
        assert (f_front[i], f_rear[i]) == PAIR.split(float(tau_z[i]), float(tau_theta[i]))
    assert_allclose(PAIR.combine(f_front, f_rear), (tau_z, tau_theta), atol=1e-15)


def test_reach_is_where_the_thrusters_saturate():
    reach = PAIR.reach
    assert reach.heave_n == pytest.approx(2.2) and reach.pitch_nm == pytest.approx(2 * 1.1 * 0.06)
    assert PAIR.split(reach.heave_n, 0.0) == pytest.approx((1.1, 1.1))
    assert PAIR.split(0.0, reach.pitch_nm) == pytest.approx((-1.1, 1.1))
    assert PAIR.heave_room_n(0.0) == reach.heave_n and PAIR.pitch_room_nm(0.0) == pytest.approx(reach.pitch_nm)
    assert PAIR.heave_room_n(reach.pitch_nm) == pytest.approx(0.0, abs=1e-12)
    assert PAIR.pitch_room_nm(reach.heave_n) == 0.0
    # Holding depth against W-B = -1.2 N leaves 0.5 N of each thruster for pitch: 0.06 N m.
    assert PAIR.pitch_room_nm(1.2) == pytest.approx(0.06)
    assert PAIR.heave_alone_n(1.2) == pytest.approx(0.6)
    assert PAIR.pitch_alone_n(0.06, 1.2) == pytest.approx(1.1)


@given(heave, moment)
def test_depth_first_fit_keeps_heave_and_respects_the_limits(tau_z, tau_theta):
    fit = PAIR.fit_depth_first(tau_z, tau_theta)
    limit = PAIR.limit_n
    assert abs(fit.f_front_n) <= limit + 1e-12 and abs(fit.f_rear_n) <= limit + 1e-12
    assert_allclose(PAIR.combine(fit.f_front_n, fit.f_rear_n), (fit.tau_z_n, fit.tau_theta_nm), atol=1e-12)
    if abs(tau_z) <= PAIR.reach.heave_n:
        assert fit.tau_z_n == pytest.approx(tau_z, abs=1e-12) and not fit.heave_limited
    else:
        assert fit.tau_z_n == pytest.approx(np.sign(tau_z) * PAIR.reach.heave_n) and fit.heave_limited
    # The pitch gives way towards zero, never past it, and only as much as the heave needs.
    assert fit.tau_theta_nm * tau_theta >= 0.0 and abs(fit.tau_theta_nm) <= abs(tau_theta) + 1e-15
    assert fit.tau_theta_nm == pytest.approx(np.clip(tau_theta, -PAIR.pitch_room_nm(tau_z),
                                                     PAIR.pitch_room_nm(tau_z)), abs=1e-12)
    if max(abs(f) for f in PAIR.split(tau_z, tau_theta)) < limit * (1 - 1e-9):
        assert (fit.tau_z_n, fit.tau_theta_nm) == pytest.approx((tau_z, tau_theta), abs=1e-12)
        assert not (fit.heave_limited or fit.pitch_limited)


def test_depth_first_fit_gives_up_pitch_first():
    fit = PAIR.fit_depth_first(2.0, 0.2)  # 1.0 N each for heave leaves 0.1 N: 0.012 N m of pitch
    assert (fit.tau_z_n, fit.tau_theta_nm) == pytest.approx((2.0, 0.012))
    assert (fit.f_front_n, fit.f_rear_n) == pytest.approx((0.9, 1.1))
    assert (fit.heave_limited, fit.pitch_limited) == (False, True)


@given(heave, moment)
def test_allocation_uses_the_pair(tau_z, tau_theta):
    depth = ThrusterParams(priority=SaturationPriority.depth)
    fit = depth.vertical_pair().fit_depth_first(tau_z, tau_theta)
    assert tuple(allocate(tau_z, tau_theta, 0, 0, 0, depth).thrust_n[4:]) == (fit.f_front_n, fit.f_rear_n)
    clipped = np.clip(PAIR.split(tau_z, tau_theta), -PAIR.limit_n, PAIR.limit_n)
    assert tuple(allocate(tau_z, tau_theta, 0, 0, 0, ThrusterParams()).thrust_n[4:]) == tuple(clipped)


def test_a_pitch_reserve_keeps_pitch_moment_from_the_heave():
    from acrov_core.plant.thrusters import ThrusterParams
    from acrov_core.plant.vertical_pair import VerticalPair

    pair = ThrusterParams().vertical_pair()
    plain = pair.fit_depth_first(2.2, 0.05)
    kept = pair.fit_depth_first(2.2, 0.05, pitch_reserve_nm=0.03)
    assert plain.tau_theta_nm == 0.0 and plain.tau_z_n == 2.2  # heave first takes everything
    assert kept.tau_theta_nm == pytest.approx(0.03) and kept.tau_z_n == pytest.approx(2.2 - 0.03 / pair.l1_m)
    assert pair.fit_depth_first(1.0, 0.01, pitch_reserve_nm=0.03) == pair.fit_depth_first(1.0, 0.01)  # within reach
