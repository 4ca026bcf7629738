"""Properties every adaptive controller must have: finite outputs, dropouts, bumpless engage."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acrov_core.controllers.registry import controller_names, make_controller
from acrov_core.signals import Reference, SensorSample, Wrench

ADAPTIVE = ["nasf", "l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat"]


def sample(t=0.0, depth=0.4, pitch=0.0, roll=0.0, zdot=0.0, qdot=0.0, pdot=0.0, valid=True):
    return SensorSample(t_s=t, depth_m=depth, roll_rad=roll, pitch_rad=pitch, yaw_rad=0.0, depth_rate_mps=zdot,
                        roll_rate_radps=pdot, pitch_rate_radps=qdot, yaw_rate_radps=0.0, valid=valid)


def test_all_adaptive_controllers_are_registered():
    assert set(ADAPTIVE) <= set(controller_names())


bounded = st.floats(min_value=-2.0, max_value=2.0, allow_nan=False)
angle = st.floats(min_value=-1.2, max_value=1.2, allow_nan=False)
packet = st.tuples(bounded, angle, st.floats(min_value=-0.5, max_value=0.5), bounded, bounded,
                   st.floats(min_value=-0.3, max_value=0.3), st.sampled_from(["ok", "repeat", "invalid", "nan"]))


@pytest.mark.parametrize("name", ADAPTIVE + ["pid"])
@settings(max_examples=25, deadline=None)
@given(packets=st.lists(packet, min_size=1, max_size=80), ref_depth=st.floats(0.0, 1.0), ref_pitch=angle)
def test_outputs_stay_finite_for_bounded_inputs_and_dropouts(name, packets, ref_depth, ref_pitch):
    ctrl = make_controller(name)
    last = sample()
    ref = Reference(ref_depth, ref_pitch, 0.01, 0.0, 0.0, 0.0)
    for i, (z, th, ph, zd, qd, pd, kind) in enumerate(packets):
        t = 0.1 * i
        if kind == "repeat":
            s = last
        elif kind == "invalid":
            s = sample(t, last.depth_m, last.pitch_rad, last.roll_rad, last.depth_rate_mps, last.pitch_rate_radps,
                       valid=False)
        elif kind == "nan":
            s = sample(t, math.nan, th, ph, math.nan, qd, pd)
        else:
            s = sample(t, z, th, ph, zd, qd, pd)
            last = s
        w = ctrl.step(s, ref)
        assert math.isfinite(w.tau_z_n) and math.isfinite(w.tau_theta_nm)
        ctrl.feedback(Wrench(max(-2.2, min(2.2, w.tau_z_n)), max(-0.13, min(0.13, w.tau_theta_nm))),
                      (abs(w.tau_z_n) > 2.2, abs(w.tau_theta_nm) > 0.13))
        assert all(math.isfinite(v) for v in ctrl.internal_state().values())


@pytest.mark.parametrize("name", ADAPTIVE)
@pytest.mark.parametrize("current", [Wrench(1.2, 0.0), Wrench(0.8, 0.05), Wrench(-0.5, -0.02)])
def test_engage_is_bumpless(name, current):
    ctrl = make_controller(name)
    s = sample(depth=0.45, pitch=0.05, zdot=0.01, qdot=-0.02)
    ref = Reference(0.5, 0.08, 0.0, 0.0, 0.0, 0.0)
    ctrl.engage(s, current, ref)
    out = ctrl.step(s, ref)
    assert out.tau_z_n == pytest.approx(current.tau_z_n, abs=1e-9)
    assert out.tau_theta_nm == pytest.approx(current.tau_theta_nm, abs=1e-9)


@pytest.mark.parametrize("name", ADAPTIVE)
def test_engage_default_reference_holds_the_sample(name):
    ctrl = make_controller(name)
    s = sample(depth=0.3)
    ctrl.engage(s, Wrench(1.2, 0.0))
    assert ctrl.step(s, Reference.hold(0.3, 0.0)).tau_z_n == pytest.approx(1.2, abs=1e-9)


@pytest.mark.parametrize("name", ADAPTIVE)
def test_invalid_sample_holds_the_output(name):
    ctrl = make_controller(name)
    ref = Reference.hold(0.4, 0.0)
    w1 = ctrl.step(sample(depth=0.3), ref)
    w2 = ctrl.step(sample(depth=5.0, valid=False), ref)
    assert w2 == w1


@pytest.mark.parametrize("name", ADAPTIVE)
def test_internal_state_is_a_flat_dict_of_floats(name):
    ctrl = make_controller(name)
    ctrl.step(sample(), Reference.hold(0.4, 0.0))
    state = ctrl.internal_state()
    assert state and all(isinstance(k, str) and isinstance(v, float) for k, v in state.items())


@pytest.mark.parametrize("name", ["l1", "l1_ext_pid", "l1_ext_sat"])
def test_gain_edit_keeps_the_output_continuous(name):
    ctrl = make_controller(name)
    ref = Reference.hold(0.4, 0.0)
    s = sample(depth=0.38)
    for _ in range(20):
        w = ctrl.step(s, ref)
        ctrl.feedback(w, (False, False))
    ctrl.set_gains({"depth_k": 3.0})
    assert ctrl.step(s, ref).tau_z_n == pytest.approx(w.tau_z_n, abs=1e-9)
