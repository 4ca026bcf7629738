"""NASF (eq. 4.6-4.18) against hand-computed steps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acrov_core.controllers.nasf import NASFController, body_acceleration, combined_error, regressor
from acrov_core.signals import Reference, SensorSample


def sample(depth=0.3, pitch=0.0, roll=0.0, zdot=0.0, qdot=0.0, pdot=0.0):
    return SensorSample(t_s=0.0, depth_m=depth, roll_rad=roll, pitch_rad=pitch, yaw_rad=0.0, depth_rate_mps=zdot,
                        roll_rate_radps=pdot, pitch_rate_radps=qdot, yaw_rate_radps=0.0)


def test_regressor_matches_eq_4_14():
    phi = regressor(np.array([0.5, -0.2]), w=0.1, q=0.3, roll=0.0, pitch=math.radians(30))
    c = math.cos(math.radians(30))
    assert phi == pytest.approx(np.array([[0.5, 0.1, -c, 0, 0, 0], [0, 0, 0, -0.2, 0.3, 0.5]]))


def test_body_acceleration_level_is_the_earth_acceleration():
    assert body_acceleration(np.array([0.2, -0.1]), 0.0, 0.0, 0.0, 0.0, 0.3) == pytest.approx([0.2, -0.1])


def test_body_acceleration_includes_the_derivative_of_the_inverse_kinematics():
    # theta = 10 deg, theta_dot = 0.5 rad/s, z_dot = 0.2 m/s, level roll:
    th = math.radians(10)
    a = body_acceleration(np.array([0.0, 0.0]), 0.0, th, 0.0, 0.5, 0.2)
    assert a[0] == pytest.approx(-math.sin(th) * 0.5 * 0.2)
    assert a[1] == pytest.approx(0.0)


def test_combined_error():
    assert combined_error(np.array([0.1, 0.2]), np.array([1.0, -1.0]), 0.3, 0.1) == pytest.approx([0.13, -0.04])


def test_first_step_by_hand():
    ctrl = NASFController()
    w = ctrl.step(sample(depth=0.3), Reference.hold(0.4, 0.0))
    # e = -0.1; int(e) = -0.01; a_n = 0 - 1(-0.1) - 0.042(-0.01) - 0 = 0.10042
    assert w.tau_z_n == pytest.approx(3.0 * 0.10042 + 1.2)
    assert w.tau_theta_nm == pytest.approx(0.0)
    # y_A = 0.3 (-0.1) = -0.03; d(W-B)/dt = -Gamma (-1)(1)(-0.03) = -0.03 over 0.1 s
    state = ctrl.internal_state()
    assert state["nasf_wmb_n"] == pytest.approx(-1.2 - 0.003)
    assert state["nasf_mz_kg"] == 3.0 and state["nasf_dz_nspm"] == 0.2       # not adapted (thesis)
    assert state["nasf_zgw_nm"] == pytest.approx(0.05)                       # sin(0) = 0


def test_adapt_mask_selects_parameters():
    ctrl = NASFController({"adapt": (True, True, True, True, True, True)})
    ctrl.step(sample(depth=0.3, zdot=0.1), Reference(0.4, 0.0, 0.0, 0.0, 0.5, 0.0))
    s = ctrl.internal_state()
    assert s["nasf_mz_kg"] != 3.0 and s["nasf_dz_nspm"] != 0.2


def test_pitch_estimate_adapts_with_pitch_error():
    ctrl = NASFController()
    ctrl.step(sample(pitch=0.1), Reference.hold(0.3, 0.0))
    # y_A,theta = 0.03; d(zGW)/dt = -sin(0.1) cos(0) 0.03
    assert ctrl.internal_state()["nasf_zgw_nm"] == pytest.approx(0.05 - 0.1 * math.sin(0.1) * 0.03)


def test_estimates_stay_in_their_safety_ranges():
    ctrl = NASFController({"gamma": 1e4, "adapt": (True,) * 6})
    for _ in range(200):
        ctrl.step(sample(depth=2.0, zdot=1.0), Reference(0.0, 0.0, 0.0, 0.0, 5.0, 0.0))
    s = ctrl.internal_state()
    assert 0.3 <= s["nasf_mz_kg"] <= 30 and -10 <= s["nasf_wmb_n"] <= 10
