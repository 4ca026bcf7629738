"""The PID autopilot's AC_PID-style guards: anti-windup, NaN inputs, filtered derivative, bumpless edits."""

from __future__ import annotations

import math
from typing import Any

import pytest

from acrov_core.controllers.pid import PIDAxis, PIDController
from acrov_core.signals import Reference, SensorSample, Wrench

NAN = float("nan")
DT = 0.1


def sample(depth=0.3, pitch=0.0, zdot=0.0, qdot=0.0, valid=True):
    return SensorSample(t_s=0.0, depth_m=depth, roll_rad=0.0, pitch_rad=pitch, yaw_rad=0.0, depth_rate_mps=zdot,
                        roll_rate_radps=0.0, pitch_rate_radps=qdot, yaw_rate_radps=0.0, valid=valid)


def run(ctrl, steps, s, ref, saturated=(False, False)):
    """``steps`` periods on a constant sample, the allocation reporting ``saturated`` before each.

    (The flag a step sees is what :meth:`feedback` said of the period before.)
    """
    w = Wrench(0.0, 0.0)
    for _ in range(steps):
        ctrl.feedback(w, saturated)
        w = ctrl.step(s, ref)
    return w


# --------------------------------------------------------------------------------------
# Anti-windup: while the axis saturates, the integrator may only shrink
# --------------------------------------------------------------------------------------
def test_integrator_does_not_grow_while_the_depth_saturates():
    ctrl = PIDController()
    ref = Reference.hold(0.4, 0.0)                      # 10 cm too shallow: e > 0 pushes down
    run(ctrl, 10, sample(0.3), ref)
    built = ctrl.depth.integral
    assert built == pytest.approx(10 * 0.46 * 0.1 * DT)  # Ki e dt per period
    run(ctrl, 50, sample(0.3), ref, saturated=(True, False))
    assert ctrl.depth.integral == built


def test_integrator_does_not_start_while_saturated():
    ctrl = PIDController()
    run(ctrl, 20, sample(0.3, pitch=0.1), Reference.hold(0.4, 0.0), saturated=(True, True))
    assert ctrl.depth.integral == 0.0 and ctrl.pitch.integral == 0.0


def test_integrator_unwinds_while_saturated():
    ctrl = PIDController()
    run(ctrl, 10, sample(0.3), Reference.hold(0.4, 0.0))
    built = ctrl.depth.integral
    run(ctrl, 3, sample(0.5), Reference.hold(0.4, 0.0), saturated=(True, False))  # the error reversed
    assert ctrl.depth.integral == pytest.approx(built - 3 * 0.46 * 0.1 * DT)


def test_each_axis_follows_its_own_saturation_flag():
    ctrl = PIDController()
    run(ctrl, 10, sample(0.3, pitch=-0.1), Reference.hold(0.4, 0.0), saturated=(False, True))
    assert ctrl.depth.integral > 0.0 and ctrl.pitch.integral == 0.0


def test_plain_pid_winds_up_to_its_bound():
    """anti_windup = False is the thesis' plain PID: it integrates through a saturation, up to its bound."""
    ctrl = PIDController({"anti_windup": False})
    run(ctrl, 1000, sample(0.0), Reference.hold(0.4, 0.0), saturated=(True, False))
    assert ctrl.depth.integral == pytest.approx(ctrl.gains.depth_integral_limit_n)


@pytest.mark.parametrize("limit", [0.5, 2.2])
def test_integral_term_is_bounded(limit):
    ctrl = PIDController({"depth_integral_limit_n": limit})
    run(ctrl, 2000, sample(0.0), Reference.hold(1.0, 0.0))
    assert ctrl.depth.integral == pytest.approx(limit)
    run(ctrl, 4000, sample(2.0), Reference.hold(1.0, 0.0))
    assert ctrl.depth.integral == pytest.approx(-limit)


# --------------------------------------------------------------------------------------
# NaN guards: a non-finite or invalid sample holds the output and freezes the state
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [
    sample(depth=NAN), sample(zdot=math.inf), sample(pitch=NAN), sample(qdot=-math.inf), sample(valid=False),
])
def test_bad_sample_holds_the_output_and_freezes_the_state(bad):
    ctrl = PIDController()
    ref = Reference.hold(0.4, 0.05)
    good = run(ctrl, 5, sample(0.3), ref)
    state = ctrl.internal_state()
    out = ctrl.step(bad, ref)
    assert all(math.isfinite(v) for v in (out.tau_z_n, out.tau_theta_nm))
    # The axis with the bad value holds; the other may go on (its inputs are fine).
    if not (bad.valid and math.isfinite(bad.depth_m) and math.isfinite(bad.depth_rate_mps)):
        assert out.tau_z_n == good.tau_z_n
        assert ctrl.internal_state()["pid_depth_integral_n"] == state["pid_depth_integral_n"]
    if not (bad.valid and math.isfinite(bad.pitch_rad) and math.isfinite(bad.pitch_rate_radps)):
        assert out.tau_theta_nm == good.tau_theta_nm
        assert ctrl.internal_state()["pid_pitch_integral_nm"] == state["pid_pitch_integral_nm"]


def test_nan_reference_holds_the_output():
    ctrl = PIDController()
    good = run(ctrl, 3, sample(0.3), Reference.hold(0.4, 0.0))
    assert ctrl.step(sample(0.3), Reference(NAN, NAN, 0.0, 0.0, 0.0, 0.0)) == good


def test_axis_recovers_after_a_nan():
    axis = PIDAxis()
    kw: dict[str, Any] = dict(kp=1.0, ki=0.5, kd=0.0, dt=DT, filter_s=0.0, integral_limit=10.0)
    first = axis.update(0.2, 0.0, **kw)
    assert axis.update(NAN, 0.0, **kw) == first
    assert axis.update(0.2, 0.0, **kw) == pytest.approx(0.2 + 2 * 0.5 * 0.2 * DT)


# --------------------------------------------------------------------------------------
# Derivative: the measured rate through a first-order filter
# --------------------------------------------------------------------------------------
def test_derivative_is_low_pass_filtered():
    kd, tf = 13.92, 0.1
    alpha = DT / (tf + DT)
    ctrl = PIDController({"depth_kp": 0.0, "depth_ki": 0.0, "derivative_filter_s": tf})
    s = sample(0.4, zdot=-0.1)                       # rising at 10 cm/s at the reference depth
    expected = 0.0
    for _ in range(4):
        expected += alpha * (kd * 0.1 - expected)
        assert ctrl.step(s, Reference.hold(0.4, 0.0)).tau_z_n == pytest.approx(expected)
    assert expected < kd * 0.1                       # still short of the unfiltered term


def test_zero_filter_time_constant_is_no_filter():
    ctrl = PIDController({"depth_kp": 0.0, "depth_ki": 0.0, "derivative_filter_s": 0.0})
    assert ctrl.step(sample(0.4, zdot=-0.1), Reference.hold(0.4, 0.0)).tau_z_n == pytest.approx(1.392)


def test_derivative_uses_the_measured_rate_not_a_difference_of_samples():
    ctrl = PIDController({"depth_kp": 0.0, "depth_ki": 0.0, "derivative_filter_s": 0.0})
    ref = Reference.hold(0.4, 0.0)
    ctrl.step(sample(0.3), ref)
    assert ctrl.step(sample(0.5), ref).tau_z_n == 0.0  # a 20 cm jump at zero rate: no derivative kick


# --------------------------------------------------------------------------------------
# Gain edits
# --------------------------------------------------------------------------------------
def test_integral_gain_edit_keeps_the_integral_term():
    ctrl = PIDController()
    ref = Reference.hold(0.4, 0.0)
    run(ctrl, 20, sample(0.4), Reference.hold(0.5, 0.0))
    before = ctrl.step(sample(0.4), Reference.hold(0.4, 0.0))
    term = ctrl.depth.integral
    ctrl.set_gains({"depth_ki": 5.0})
    assert ctrl.depth.integral == term
    assert ctrl.step(sample(0.4), ref).tau_z_n == pytest.approx(before.tau_z_n)  # zero error: I only


def test_engage_is_bumpless():
    ctrl = PIDController()
    s, ref = sample(0.42, pitch=0.02, zdot=0.01), Reference.hold(0.4, 0.0)
    ctrl.engage(s, Wrench(1.2, 0.01), ref)
    assert ctrl.depth.output == pytest.approx(1.2) and ctrl.pitch.output == pytest.approx(0.01)


# --------------------------------------------------------------------------------------
# The derivative's depth rate: the observer's (ours) or the measured depth differenced (the thesis')
# --------------------------------------------------------------------------------------
def test_difference_derivative_differentiates_the_measured_depth():
    ctrl = PIDController({"depth_derivative": "difference", "derivative_filter_s": 0.0, "depth_kp": 0.0,
                          "depth_ki": 0.0, "depth_kd": 10.0})
    ref = Reference.hold(0.3, 0.0)

    def at(t, depth):  # the observer's rate is a decoy: the difference must not read it
        return SensorSample(t_s=t, depth_m=depth, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0, depth_rate_mps=5.0,
                            roll_rate_radps=0.0, pitch_rate_radps=0.0, yaw_rate_radps=0.0)

    assert ctrl.step(at(0.0, 0.30), ref).tau_z_n == 0.0  # no previous sample: no kick
    assert ctrl.step(at(0.1, 0.31), ref).tau_z_n == pytest.approx(-10.0 * 0.1)  # kd (0 - 0.01 / 0.1)
    assert ctrl.step(at(0.3, 0.33), ref).tau_z_n == pytest.approx(-10.0 * 0.1)  # over the samples' own step
    observer = PIDController({"derivative_filter_s": 0.0, "depth_kp": 0.0, "depth_ki": 0.0, "depth_kd": 10.0})
    assert observer.step(at(0.0, 0.30), ref).tau_z_n == pytest.approx(-50.0)  # the default reads the observer
