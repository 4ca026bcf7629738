"""The model-following feedforward of l1_ext_sat (acrov_core.controllers.feedforward)."""

from __future__ import annotations

import pytest

from acrov_core.controllers.feedforward import model_following_force_n
from acrov_core.controllers.l1_extended import L1ExtSatController
from acrov_core.signals import Reference, SensorSample, Wrench


def sample(depth: float, zdot: float = 0.0) -> SensorSample:
    return SensorSample(t_s=0.0, depth_m=depth, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0, depth_rate_mps=zdot,
                        roll_rate_radps=0.0, pitch_rate_radps=0.0, yaw_rate_radps=0.0)


DIVING = Reference(0.5, 0.0, 0.023, 0.0, 0.01, 0.0)


def test_it_is_the_input_that_makes_the_design_model_follow_the_reference():
    assert model_following_force_n(0.023, 0.01, mass_kg=3.0, damping_nspm=6.0) == pytest.approx(3.0 * 0.01 + 6.0 * 0.023)
    assert model_following_force_n(0.0, 0.0, mass_kg=3.0, damping_nspm=6.0) == 0.0


def test_the_controller_adds_it_from_its_design_model_while_the_reference_moves():
    ctrl = L1ExtSatController()
    g = ctrl.gains
    ctrl.step(sample(0.5, 0.023), DIVING)
    expected = g.mz_kg * 0.01 + (g.dz_nspm + g.depth_km_d) * 0.023
    assert ctrl.internal_state()["aug_feedforward_depth_n"] == pytest.approx(expected)
    ctrl.step(sample(0.5), Reference.hold(0.5, 0.0))
    assert ctrl.internal_state()["aug_feedforward_depth_n"] == 0.0


def test_it_is_outside_the_pid_so_the_pid_matches_without_it():
    on, off = L1ExtSatController(), L1ExtSatController({"depth_feedforward": False})
    for ctrl in (on, off):
        ctrl.step(sample(0.49, 0.02), DIVING)
    s_on, s_off = on.internal_state(), off.internal_state()
    assert s_off["aug_feedforward_depth_n"] == 0.0
    assert s_on["aug_u_p_depth_n"] - s_on["aug_feedforward_depth_n"] == pytest.approx(s_off["aug_u_p_depth_n"])
    assert s_on["aug_u_p_unclipped_depth_n"] == pytest.approx(s_off["aug_u_p_unclipped_depth_n"])


@pytest.mark.parametrize("current", [Wrench(1.2, 0.0), Wrench(1.6, 0.03)])
def test_engaging_on_a_moving_reference_is_bumpless(current):
    ctrl = L1ExtSatController()
    s = sample(0.49, 0.02)
    ctrl.engage(s, current, DIVING)
    out = ctrl.step(s, DIVING)
    assert ctrl.internal_state()["aug_feedforward_depth_n"] > 0.1      # it is there from the first period
    assert out.tau_z_n == pytest.approx(current.tau_z_n, abs=1e-9)
    assert out.tau_theta_nm == pytest.approx(current.tau_theta_nm, abs=1e-9)


def test_its_output_follows_the_smoothed_reference_without_a_jump():
    # The thesis' dive start: the reference's rate and acceleration are continuous, so is u_ff.
    from acrov_core.experiments.runner import run_scenario
    ts = run_scenario("nominal", "l1_ext_sat", duration_s=60.0).timeseries
    ff = ts.internals["aug_feedforward_depth_n"]
    assert ff.max() > 0.1
    assert abs(ff[1:] - ff[:-1]).max() < 0.01   # N per 0.1 s period
