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


# --------------------------------------------------------------------------------------
# Saturation and NaN rules (conditional integration; an unusable sample holds everything)
# --------------------------------------------------------------------------------------
def run(ctrl, steps, s, ref, saturated=(False, False)):
    """``steps`` periods on a constant sample; each step sees ``saturated`` as the last period's report."""
    for _ in range(steps):
        ctrl.feedback(ctrl.output, saturated)
        ctrl.step(s, ref)


def test_integrator_does_not_grow_while_the_axis_saturates():
    ctrl = NASFController()
    ref = Reference.hold(0.4, 0.0)
    run(ctrl, 10, sample(depth=0.3), ref)                    # e = y - r = -0.1 m
    assert ctrl.integral[0] == pytest.approx(-0.1 * 0.1 * 10)
    built = ctrl.integral.copy()
    run(ctrl, 30, sample(depth=0.3), ref, saturated=(True, False))
    assert ctrl.integral[0] == built[0]


def test_integrator_does_not_start_while_saturated():
    ctrl = NASFController()
    run(ctrl, 20, sample(depth=0.3, pitch=0.1), Reference.hold(0.4, 0.0), saturated=(True, True))
    assert list(ctrl.integral) == [0.0, 0.0]


def test_integrator_unwinds_while_saturated():
    ctrl = NASFController()
    run(ctrl, 10, sample(depth=0.3), Reference.hold(0.4, 0.0))
    built = float(ctrl.integral[0])
    run(ctrl, 3, sample(depth=0.5), Reference.hold(0.4, 0.0), saturated=(True, False))
    assert ctrl.integral[0] == pytest.approx(built + 3 * 0.1 * 0.1)


def test_adaptation_goes_on_while_saturated_within_its_safety_ranges():
    """Only int(e) is conditional: the estimates keep adapting (bounded by SAFETY_BOUNDS)."""
    ctrl = NASFController({"gamma": 1e3})
    run(ctrl, 200, sample(depth=0.3), Reference.hold(0.4, 0.0), saturated=(True, False))
    assert ctrl.internal_state()["nasf_wmb_n"] == -10.0       # the lower end of W - B's range


@pytest.mark.parametrize("bad", [
    sample(depth=float("nan")), sample(zdot=math.inf), sample(pitch=float("nan")), sample(roll=float("nan")),
    sample(qdot=-math.inf), SensorSample(0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, valid=False),
])
def test_unusable_sample_holds_the_output_and_freezes_the_state(bad):
    ctrl = NASFController()
    ref = Reference.hold(0.4, 0.0)
    run(ctrl, 5, sample(depth=0.3), ref)
    held, theta, integral = ctrl.output, ctrl.theta_hat.copy(), ctrl.integral.copy()
    assert ctrl.step(bad, ref) == held
    assert np.array_equal(ctrl.theta_hat, theta) and np.array_equal(ctrl.integral, integral)


def test_nan_reference_holds_the_output():
    ctrl = NASFController()
    run(ctrl, 3, sample(depth=0.3), Reference.hold(0.4, 0.0))
    held = ctrl.output
    assert ctrl.step(sample(depth=0.3), Reference(float("nan"), 0.0, 0.0, 0.0, 0.0, 0.0)) == held
