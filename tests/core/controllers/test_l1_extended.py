"""Extended L1 augmentations (eq. 6.2-6.4) and our saturation-aware one."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from hypothesis import given
from hypothesis import strategies as st

from acrov_core.controllers.l1_extended import (
    L1ExtPIDController,
    L1ExtSatController,
    PIDAugmentation,
    bleed_integral,
    nonlinear_p,
    np_delta,
    vertical_heave_room,
)
from acrov_core.signals import Reference, SensorSample


def sample(depth, zdot=0.0, pitch=0.0):
    return SensorSample(t_s=0.0, depth_m=depth, roll_rad=0.0, pitch_rad=pitch, yaw_rad=0.0, depth_rate_mps=zdot,
                        roll_rate_radps=0.0, pitch_rate_radps=0.0, yaw_rate_radps=0.0)


def test_nonlinear_p_outer_and_inner_zones():
    assert nonlinear_p(0.5, 25.0, 100.0, 0.1, 0.1) == pytest.approx(25 * 0.5 ** 0.1)
    assert nonlinear_p(-0.5, 25.0, 100.0, 0.1, 0.1) == pytest.approx(-25 * 0.5 ** 0.1)
    assert nonlinear_p(0.05, 25.0, 100.0, 0.1, 0.1) == pytest.approx(100 * 0.05 / 0.1 ** 0.9)
    assert nonlinear_p(float("nan"), 1, 1, 0.5, 1) == 0.0


def test_nonlinear_p_is_continuous_when_a1_equals_a2():
    d = 0.2
    assert nonlinear_p(d, 3.0, 3.0, 0.5, d) == pytest.approx(nonlinear_p(d * (1 + 1e-9), 3.0, 3.0, 0.5, d), rel=1e-6)


def test_delta_is_floored_where_r_crosses_zero():
    assert np_delta(100.0, 0.1, 1.0) == pytest.approx(10.0)
    assert np_delta(-3.0, 0.1, 1.0) == pytest.approx(1.0)


def test_pid_augmentation_step_by_hand():
    a = PIDAugmentation()
    out = a.update(0.1, 0.2, kp=15.0, ki=1.0, kd=5.0, dt=0.1, filter_s=0.0, integral_limit=5.0)
    assert out == pytest.approx(-(1.5 + 0.01 + 1.0))


def test_heave_room():
    assert vertical_heave_room(0.0, 1.1, 0.06) == pytest.approx(2.2)
    assert vertical_heave_room(0.06, 1.1, 0.06) == pytest.approx(1.2)
    assert vertical_heave_room(1.0, 1.1, 0.06) == 0.0


def test_l1_ext_pid_adds_the_pid_outside_the_filter():
    ctrl = L1ExtPIDController({"aug_derivative_filter_s": 0.0})
    ctrl.step(sample(0.3), Reference.hold(0.4, 0.0))
    up = ctrl.internal_state()["aug_u_p_depth_n"]
    assert up == pytest.approx(-(15.0 * -0.1 + 1.0 * -0.1 * 0.1))


def test_sat_augmentation_is_bounded_and_does_not_integrate_an_impact():
    ctrl = L1ExtSatController()
    ref = Reference.hold(0.5, 0.0)
    for _ in range(50):                               # pushed 30 cm deep, rising
        ctrl.step(sample(0.8, zdot=-0.2), ref)
    s = ctrl.internal_state()
    assert abs(s["aug_u_p_depth_n"]) <= ctrl.gains.depth_authority_n + 1e-12
    # Frozen outside the error band (only the back-calculation moves it): l1_ext_pid winds up.
    pid = L1ExtPIDController()
    for _ in range(50):
        pid.step(sample(0.8, zdot=-0.2), ref)
    assert abs(s["aug_depth_integral_n"]) < 0.05 < abs(pid.internal_state()["aug_depth_integral_n"])


def test_sat_equals_pid_inside_the_band():
    b = L1ExtSatController()
    shared = L1ExtPIDController.Gains.model_fields
    a = L1ExtPIDController({k: v for k, v in b.gains.model_dump().items() if k in shared})
    ref = Reference.hold(0.4, 0.0)
    for d in np.linspace(0.38, 0.41, 20):
        wa, wb = a.step(sample(d), ref), b.step(sample(d), ref)
        a.feedback(wa, (False, False))
        b.feedback(wb, (False, False))
        assert wb.tau_z_n == pytest.approx(wa.tau_z_n)


@pytest.mark.parametrize(("integral", "excess", "fraction", "expected"), [
    (-5.0, -3.25, 0.05, -5.0 + 0.1625),   # pushing beyond the clip the same way: shrinks
    (0.4, -1.12, 0.05, 0.4),             # a clip against P or D: the integral is left alone
    (0.1, 4.0, 0.5, 0.0),                # shrinks to zero, never past it
    (0.0, 2.0, 1.0, 0.0),
])
def test_bleed_integral_by_hand(integral, excess, fraction, expected):
    assert bleed_integral(integral, excess, fraction) == pytest.approx(expected)


finite = st.floats(-50, 50, allow_nan=False)


@given(finite, finite, st.floats(0, 1))
def test_bleed_integral_only_ever_shrinks(integral, excess, fraction):
    out = bleed_integral(integral, excess, fraction)
    assert abs(out) <= abs(integral)
    assert out * integral >= 0.0


def test_sat_integral_does_not_wind_against_a_saturated_push():
    """Held 30 cm deep with the thrusters saturated upwards: nothing may build up for later."""
    ctrl = L1ExtSatController()
    ref = Reference.hold(0.5, 0.0)
    for _ in range(100):
        w = ctrl.step(sample(0.8), ref)
        ctrl.feedback(w, (True, False))
    assert abs(ctrl.internal_state()["aug_depth_integral_n"]) < 0.05


# --------------------------------------------------------------------------------------
# Saturation rules of the augmentations' integrators
# --------------------------------------------------------------------------------------
def _run(ctrl, steps, s, ref, saturated):
    for _ in range(steps):
        ctrl.feedback(ctrl.output, saturated)
        ctrl.step(s, ref)


def test_ext_pid_integrator_has_no_anti_windup_only_its_bound():
    """The thesis' plain PID (eq. 6.2): it integrates through a saturation, up to its bound."""
    ctrl = L1ExtPIDController()
    _run(ctrl, 600, sample(0.3), Reference.hold(0.4, 0.0), (True, False))
    assert ctrl.internal_state()["aug_depth_integral_n"] == pytest.approx(ctrl.gains.aug_depth_integral_limit_n)


def test_sat_integrator_is_frozen_while_the_axis_saturates_inside_the_band():
    ref = Reference.hold(0.4, 0.0)
    free = L1ExtSatController()
    _run(free, 20, sample(0.39), ref, (False, False))         # 1 cm: inside the 3 cm band
    assert free.internal_state()["aug_depth_integral_n"] > 0.0
    held = L1ExtSatController()
    _run(held, 20, sample(0.39), ref, (True, False))
    assert held.internal_state()["aug_depth_integral_n"] == 0.0


def test_augmentations_hold_on_a_non_finite_error():
    a = PIDAugmentation()
    kw: dict[str, Any] = dict(kp=15.0, ki=1.0, kd=5.0, dt=0.1, filter_s=0.1, integral_limit=5.0)
    first = a.update(0.1, 0.0, **kw)
    assert a.update(float("nan"), 0.0, **kw) == first and a.integral == pytest.approx(-0.01)


@pytest.mark.parametrize("scenario", ["nominal", "bluerov2-nominal"])
@pytest.mark.parametrize("depth_priority", [True, False])
def test_l1_ext_sat_room_is_the_pairs_or_the_polygons_ranges(scenario, depth_priority):
    """The augmentation kernel's thrust room (``_sat_room``) is, float for float, the room the class computed in
    Python before it was a kernel: the vertical pair's heave and pitch rooms, or a general geometry's polygon's
    ranges (``HeavePitchReach``), each clipped to the authority and never deepening a saturation."""
    import math

    from acrov_core.controllers.l1_extended import _sat_room
    from acrov_core.experiments.runner import build_simulation
    from acrov_core.experiments.scenarios import load_scenario

    sim, _ = build_simulation(load_scenario(scenario), "l1_ext_sat", engine="python",
                              gains={"depth_priority": depth_priority, "depth_authority_n": 20.0,
                                     "pitch_authority_nm": 2.0})
    ctrl = sim.controller
    assert isinstance(ctrl, L1ExtSatController)
    pair, reach, g = ctrl.pair, ctrl.reach, ctrl.gains
    assert (reach is None) == (scenario == "nominal")
    scale_z = pair.reach.heave_n if reach is None else max(abs(x) for x in reach.heave_range_n(0.0))
    scale_t = pair.reach.pitch_nm if reach is None else max(abs(x) for x in reach.pitch_range_nm(0.0))
    rng = np.random.default_rng(3)
    bound = 0
    for u_z, u_theta, reserve in zip(rng.uniform(-1.2, 1.2, 400) * scale_z, rng.uniform(-1.2, 1.2, 400) * scale_t,
                                     rng.uniform(0.0, 0.5, 400) * scale_t):
        u_z, u_theta, reserve = float(u_z), float(u_theta), float(reserve)
        if reach is None:
            heave = (pair.reach.heave_n - min(abs(u_theta), reserve) / pair.l1_m if depth_priority
                     else pair.heave_room_n(u_theta))
            (hl, hh), (pl, ph) = (-heave, heave), (-pair.pitch_room_nm(u_z), pair.pitch_room_nm(u_z))
        else:
            moment = math.copysign(min(abs(u_theta), reserve), u_theta) if depth_priority else u_theta
            (hl, hh), (pl, ph) = reach.heave_range_n(moment), reach.pitch_range_nm(u_z)
        az, at = g.depth_authority_n, g.pitch_authority_nm
        expected = (max(min(hl - u_z, 0.0), -az), max(min(pl - u_theta, 0.0), -at),
                    min(max(hh - u_z, 0.0), az), min(max(ph - u_theta, 0.0), at))
        got = tuple(float(x) for x in _sat_room(ctrl._aug_params(), ctrl._out, reserve, u_z, u_theta))
        assert np.array(got).tobytes() == np.array(expected).tobytes()
        bound += sum(0.0 < abs(x) < a for x, a in zip(got, (az, at, az, at)))
    assert bound > 20  # the room itself, not only the authority or zero, bounds u_p in many of the samples
