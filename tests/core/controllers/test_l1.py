"""L1 blocks (eq. 5.20-5.31) against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acrov_core.controllers.l1 import (
    FilteredControlLaw,
    GradientAdaptation,
    L1Controller,
    L1Family,
    L1Law,
    MatrixProduct,
    PiecewiseConstantAdaptation,
    VehicleDesign,
    feedforward_gain,
    lyapunov_p,
    zoh,
)
from acrov_core.controllers.registry import make_controller
from acrov_core.signals import Reference, SensorSample, Wrench


def test_zoh_of_a_double_integrator():
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    ad, bd = zoh(a, b, 0.1)
    assert ad == pytest.approx(np.array([[1.0, 0.1], [0.0, 1.0]]))
    assert bd[:, 0] == pytest.approx([0.005, 0.1])


def test_zoh_returns_its_own_arrays():
    a = np.array([[0.0, 1.0], [-2.0, -0.5]])
    b = np.array([[0.0], [1.0]])
    ad, bd = zoh(a, b, 0.1)
    ad[0, 0] = 99.0                                   # the remembered result is not touched
    again, _ = zoh(a, b, 0.1)
    assert again[0, 0] != 99.0 and np.array_equal(zoh(a, b, 0.1)[1], bd)


@pytest.mark.parametrize("name", ["l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat"])
def test_float_products_equal_numpys_for_the_vehicle_matrices(name):
    """The per-period products on floats give numpy's numbers bit for bit (rows of <= 2 nonzeros)."""
    ctrl = make_controller(name)
    assert isinstance(ctrl, L1Family)
    law = ctrl.law
    assert law.piecewise is not None
    matrices = [law.predictor.ad, law.predictor.bd, law.piecewise.gain, -law.piecewise.bd_inv, law.kg,
                -ctrl.design.km]
    rng = np.random.default_rng(7)
    for a in matrices:
        product = MatrixProduct(a)
        assert product.sparse
        for scale in (1e-4, 1e-2, 1.0, 10.0):
            for _ in range(200):
                x = rng.normal(size=a.shape[1]) * scale
                assert product(x.tolist()) == (a @ x).tolist()


def test_a_dense_matrix_goes_through_numpy():
    a = np.array([[1.0, 2.0, 3.0], [0.5, -1.0, 0.25]])
    product = MatrixProduct(a)
    assert not product.sparse
    x = [0.1, 0.2, 0.3]
    assert product(x) == (a @ np.array(x)).tolist()


def test_lyapunov_solution():
    am = np.array([[0.0, 1.0], [-1.0, -1.4]])
    p = lyapunov_p(am)
    assert am.T @ p + p @ am == pytest.approx(-np.eye(2))
    assert p == pytest.approx(np.array([[0.7 + 1 / 1.4, 0.5], [0.5, 1 / 1.4]]))   # solved by hand


def test_feedforward_gain_is_the_position_gain():
    d = VehicleDesign.from_gains(L1Controller().gains)
    kg = feedforward_gain(d.am, d.bm, d.c)
    assert kg == pytest.approx(np.diag([4.5, 0.3]))


def test_filter_first_step_by_hand():
    f = FilteredControlLaw(k=2.0, omega=1.0, dt_s=0.1, m=1)
    u = f.update(np.array([0.0]), np.array([1.0]))
    assert u[0] == pytest.approx(1.0 - math.exp(-0.2))


def test_gradient_step_by_hand():
    p = np.eye(2)
    bm = np.array([[0.0], [2.0]])
    g = GradientAdaptation(p, bm, n_regressors=2, gamma=10.0, bound=100.0)
    g.step(np.array([0.0, 0.5]), np.array([3.0, 1.0]), 0.01)
    # y = -phi (x_tilde^T P b) = -[3, 1] * 1.0; W += 0.01 * 10 * y
    assert g.w[:, 0] == pytest.approx([-0.3, -0.1])


def _matched_plant_run(law_name, sigma_true, steps=30, **kw):
    am = np.array([[0.0, 1.0], [-2.0, -3.0]])
    bm = np.array([[0.0], [0.5]])
    c = np.array([[1.0, 0.0]])
    law = L1Law(am=am, bm=bm, c=c, dt_s=0.1, k=np.array([5.0]), omega=np.array([1.0]), law=law_name, **kw)
    ad, bd = zoh(am, bm, 0.1)
    x = np.zeros(2)
    law.reset(x)
    for _ in range(steps):
        law.observe(x, np.array([np.max(np.abs(x)), 1.0]))
        u = law.command(np.array([0.0]))
        law.propagate(u)
        x = ad @ x + bd @ (u + sigma_true)
    return law, x


def test_piecewise_law_recovers_a_constant_matched_disturbance_exactly():
    law, x = _matched_plant_run("piecewise", np.array([0.8]), bound=5.0, steps=150)
    assert law.sigma_hat[0] == pytest.approx(0.8, abs=1e-9)
    assert x[0] == pytest.approx(0.0, abs=1e-3)          # the filter has cancelled it


def test_piecewise_law_is_bounded_by_the_projection_bound():
    law, _ = _matched_plant_run("piecewise", np.array([50.0]), bound=2.0, steps=5)
    assert abs(law.sigma_hat[0]) <= 2.0


def test_piecewise_estimate_is_dead_beat_on_the_predictor():
    am = np.array([[0.0, 1.0], [-2.0, -3.0]])
    bm = np.array([[0.0], [0.5]])
    pc = PiecewiseConstantAdaptation(am, bm, 0.1, bound=10.0)
    x_tilde = np.array([0.02, -0.1])
    est = pc.gain @ x_tilde
    ad, bd = zoh(am, pc.bbar, 0.1)
    assert ad @ x_tilde + bd @ est == pytest.approx(np.zeros(2), abs=1e-12)


def test_gradient_law_with_substeps_stays_stable_at_100_ms():
    law, x = _matched_plant_run("gradient", np.array([0.8]), steps=400, gamma=200.0, bound=5.0, substeps=20)
    assert np.all(np.isfinite(x)) and abs(x[0]) < 0.05
    assert law.sigma_hat[0] == pytest.approx(0.8, abs=0.1)


def test_vehicle_l1_starts_from_zero_estimates():
    s = L1Controller().internal_state()
    assert s["l1_sigma_hat_depth_n"] == 0.0 and s["l1_theta_hat_depth_n"] == 0.0


def test_depth_first_shaping_keeps_heave():
    ctrl = L1Controller()
    fit = ctrl.pair.fit_depth_first(2.0, 0.2)       # 1.0 N each, 0.1 N of room -> 0.012 N m
    assert fit.tau_z_n == pytest.approx(2.0) and fit.tau_theta_nm == pytest.approx(2 * 0.1 * 0.06)
    assert (fit.heave_limited, fit.pitch_limited) == (False, True)


def test_predictor_sees_the_applied_input():
    ctrl = L1Controller()
    s = SensorSample(t_s=0.0, depth_m=0.4, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0, depth_rate_mps=0.0,
                     roll_rate_radps=0.0, pitch_rate_radps=0.0, yaw_rate_radps=0.0)
    ctrl.step(s, Reference.hold(0.4, 0.0))
    ctrl.feedback(Wrench(0.5, 0.0), (True, False))
    assert ctrl.known_input is not None
    assert ctrl.known_input[0] == pytest.approx(0.5 - ctrl.u_m[0])


# --------------------------------------------------------------------------------------
# Saturation and NaN rules: no integrator to wind up, estimates within their projection bound
# --------------------------------------------------------------------------------------
def _sample(depth, valid=True):
    return SensorSample(t_s=0.0, depth_m=depth, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0, depth_rate_mps=0.0,
                        roll_rate_radps=0.0, pitch_rate_radps=0.0, yaw_rate_radps=0.0, valid=valid)


def _saturated_run(ctrl, steps, depth, ref, limit=2.2):
    """Held at ``depth`` while the heave command is clipped at ``limit`` [N], and reported so."""
    for _ in range(steps):
        w = ctrl.step(_sample(depth), ref)
        applied = Wrench(max(-limit, min(limit, w.tau_z_n)), w.tau_theta_nm)
        ctrl.feedback(applied, (applied != w, False))


def test_saturation_does_not_wind_up_the_l1_command():
    """u_a is a low-pass filter of bounded estimates, not an integrator: under a lasting
    saturation it settles, and sigma_hat stays inside its projection bound."""
    ctrl = L1Controller()
    ref = Reference.hold(0.4, 0.0)
    _saturated_run(ctrl, 300, 1.5, ref)                       # 1.1 m too deep, thrust clipped
    settled = ctrl.u_a.copy()
    _saturated_run(ctrl, 300, 1.5, ref)
    assert abs(ctrl.internal_state()["l1_sigma_hat_depth_n"]) <= ctrl.gains.depth_bound_n
    assert ctrl.u_a == pytest.approx(settled, abs=1e-9)


@pytest.mark.parametrize("depth", [float("nan"), math.inf])
def test_non_finite_sample_holds_the_output_and_the_estimates(depth):
    ctrl = L1Controller()
    ref = Reference.hold(0.4, 0.0)
    for _ in range(5):
        out = ctrl.step(_sample(0.3), ref)
        ctrl.feedback(out, (False, False))
    sigma = ctrl.internal_state()["l1_sigma_hat_depth_n"]
    assert ctrl.step(_sample(depth), ref) == out
    assert ctrl.internal_state()["l1_sigma_hat_depth_n"] == sigma
    assert np.isfinite(ctrl.law.predictor.x_hat).all()      # open loop on the held input


def test_the_predictor_rediscretised_in_place_runs_forward_euler():
    """The discretisation study swaps the predictor's matrices in the law's buffer (docs/figures)."""
    am = np.array([[0.0, 1.0], [-2.0, -3.0]])
    bm = np.array([[0.0], [0.5]])
    law = L1Law(am=am, bm=bm, c=np.array([[1.0, 0.0]]), dt_s=0.1, k=np.array([5.0]), omega=np.array([1.0]),
                law="gradient", gamma=10.0, substeps=1)
    law.reset(np.array([0.1, 0.0]))
    law.predictor.discretise(exact=False)
    law.propagate(np.array([0.2]))
    euler = np.array([0.1, 0.0]) + 0.1 * (am @ np.array([0.1, 0.0]) + bm[:, 0] * 0.2)
    assert law.predictor.x_hat == pytest.approx(euler, abs=1e-15)
