"""L1 sufficient condition (eq. 5.27 / C.4) and the L1 norm quadratures (App. C, App. D.2)."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydantic import ValidationError

from acrov_core.analysis.l1_condition import (
    L1Design,
    appendix_c_design,
    filter_realisation,
    impulse_samples,
    l1_condition,
    l1_norm,
)
from acrov_core.experiments.thesis_data import THESIS_APPENDIX_C_L1_CONDITION

# App. C as printed (four decimals): half a unit of the last printed digit.
HALF_LAST_DIGIT = 5e-5


@pytest.fixture(scope="module")
def thesis_result():
    return l1_condition(appendix_c_design(), quadrature="thesis")


@pytest.fixture(scope="module")
def converged_result():
    return l1_condition(appendix_c_design(), quadrature="converged")


@pytest.mark.parametrize(("field", "printed"), THESIS_APPENDIX_C_L1_CONDITION.items())
def test_thesis_quadrature_reproduces_appendix_c(thesis_result, field, printed):
    assert_allclose(getattr(thesis_result, field), printed, rtol=0, atol=HALF_LAST_DIGIT)


def test_thesis_quadrature_is_the_listing_grid(thesis_result):
    assert thesis_result.satisfied
    assert (thesis_result.horizon_s, thesis_result.step_s) == (15.0, 0.01)


def test_appendix_c_reference_model_poles():
    # App. C's Am: depth poles -0.127, -3.94; pitch -0.61, -3.50 (reference doc, ch. 5.5).
    poles = np.sort(np.linalg.eigvals(appendix_c_design().am).real)
    assert_allclose(poles, [-3.9398, -3.5015, -0.6100, -0.1269], atol=5e-4)


def test_converged_quadrature_is_lower_and_satisfied(converged_result, thesis_result):
    r = converged_result
    assert r.converged and r.satisfied
    assert r.rel_change is not None and r.rel_change < 1e-4
    assert_allclose(r.g_l1_norm, 0.01641, atol=3e-5)
    assert_allclose(r.rho_in, 0.20105, atol=1e-4)
    # The rectangle rule over-counts the t = 0 sample; the 15 s horizon cuts the slow
    # depth pole's tail (-0.127 /s): ||H C k_g|| goes from 0.99987 to 1 (a unit DC gain).
    assert r.g_l1_norm < thesis_result.g_l1_norm
    assert_allclose(r.kg_c_h_l1_norm, 1.0, atol=1e-6)
    assert thesis_result.kg_c_h_l1_norm < 0.99995
    assert r.horizon_s > 100 and r.step_s < 0.005


def test_feedthrough_adds_exactly_rho_0(thesis_result):
    # s (sI - Am)^-1 = I + Am (sI - Am)^-1: the Dirac adds 1 to every row's norm.
    with_d = l1_condition(appendix_c_design(), quadrature="thesis", include_feedthrough=True)
    assert_allclose(with_d.s_resolvent_l1_norm - thesis_result.s_resolvent_l1_norm, 1.0, atol=1e-12)
    assert_allclose(with_d.rho_in, 0.3042, atol=5e-5)
    assert with_d.g_l1_norm == thesis_result.g_l1_norm
    assert with_d.satisfied and with_d.bound < thesis_result.bound


def test_condition_can_fail():
    # A slower filter (k = 1 instead of 30) leaves much more of H in G = H (I - C).
    design = appendix_c_design().model_copy(update={"k": 1.0})
    result = l1_condition(L1Design.model_validate(design.model_dump()), quadrature="thesis")
    assert not result.satisfied and result.margin < 0


# --- the L1 norm itself --------------------------------------------------------------
def damped_sine(sigma: float, omega: float):
    """h(t) = exp(-sigma t) sin(omega t): omega / ((s + sigma)^2 + omega^2)."""
    a = np.array([[0.0, 1.0], [-(sigma ** 2 + omega ** 2), -2 * sigma]])
    return a, np.array([[0.0], [1.0]]), np.array([[omega, 0.0]])


def damped_sine_l1(sigma: float, omega: float) -> float:
    # int_0^inf exp(-sigma t) |sin(omega t)| dt = omega / (sigma^2 + omega^2) coth(pi sigma / (2 omega))
    return omega / (sigma ** 2 + omega ** 2) / math.tanh(math.pi * sigma / (2 * omega))


@pytest.mark.parametrize(("sigma", "omega"), [(0.5, 3.0), (0.1, 1.0), (2.0, 20.0)])
def test_converged_norm_matches_closed_form(sigma, omega):
    norm = l1_norm(*damped_sine(sigma, omega), quadrature="converged", rtol=1e-5)
    assert norm.converged
    assert_allclose(norm.value, damped_sine_l1(sigma, omega), rtol=5e-5)


def test_first_order_norm_is_dc_gain():
    # 2 / (s + 4): positive impulse response, L1 norm = DC gain = 0.5. The stopping rule is a
    # relative change below rtol; with second-order convergence the error is about a third of it.
    assert_allclose(l1_norm([[-4.0]], [[1.0]], [[2.0]], rtol=1e-4).value, 0.5, rtol=1e-4)
    assert_allclose(l1_norm([[-4.0]], [[1.0]], [[2.0]], rtol=1e-6).value, 0.5, rtol=1e-6)


def test_row_sum_definition():
    # Two inputs, one output: ||G||_L1 adds the entries of the row (eq. D.3).
    norm = l1_norm([[-1.0, 0.0], [0.0, -2.0]], np.eye(2), [[1.0, -1.0]])
    assert_allclose(norm.entries, [[1.0, 0.5]], rtol=1e-5)
    assert_allclose(norm.value, 1.5, rtol=1e-5)


def test_trapezoid_converges_at_second_order_in_the_step():
    sys, exact = damped_sine(0.5, 3.0), damped_sine_l1(0.5, 3.0)
    errors = [abs(l1_norm(*sys, horizon_s=60.0, step_s=dt, refine=False).value - exact)
              for dt in (0.04, 0.02, 0.01)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.0 < r < 5.0 for r in ratios), ratios


def test_norm_converges_with_horizon_and_step_for_appendix_c():
    design = appendix_c_design()
    from acrov_core.analysis.l1_condition import _systems  # the G realisation under test

    g = _systems(design)["g"]
    reference = l1_condition(design).g_l1_norm
    by_horizon = [l1_norm(*g, horizon_s=h, step_s=0.0025, refine=False).value
                  for h in (7.5, 15.0, 30.0)]
    by_step = [l1_norm(*g, horizon_s=120.0, step_s=dt, refine=False).value
               for dt in (0.02, 0.01, 0.005)]
    # The horizon's effect alone: against the same step on a horizon long enough for the tail.
    same_step = l1_norm(*g, horizon_s=240.0, step_s=0.0025, refine=False).value
    gaps_h = [abs(v - same_step) for v in by_horizon]
    gaps_dt = [abs(v - reference) for v in by_step]
    assert gaps_h[0] > gaps_h[1] > gaps_h[2]
    assert gaps_dt[0] > gaps_dt[1] > gaps_dt[2]
    assert gaps_dt[2] / reference < 1e-3


def test_impulse_samples_are_exact():
    a, b, c = damped_sine(0.5, 3.0)
    t = np.arange(0.0, 10.0 + 1e-9, 0.05)
    h = impulse_samples(a, b, c, 10.0, 0.05)[:, 0, 0]
    assert_allclose(h, np.exp(-0.5 * t) * np.sin(3.0 * t), atol=1e-12)


def test_unstable_system_is_rejected():
    with pytest.raises(ValueError, match="stable"):
        l1_norm([[0.1]], [[1.0]], [[1.0]])


# --- designs -------------------------------------------------------------------------
def test_explicit_integrator_filter_equals_default():
    m = 2
    base = appendix_c_design()
    explicit = base.model_copy(update={"d_a": [[0.0] * m] * m, "d_b": np.eye(m).tolist(), "d_c": np.eye(m).tolist()})
    explicit = L1Design.model_validate(explicit.model_dump())
    a, b = l1_condition(base, quadrature="thesis"), l1_condition(explicit, quadrature="thesis")
    assert_allclose(a.g_l1_norm, b.g_l1_norm, rtol=1e-12)


def test_filter_realisation_matches_its_transfer_function():
    # D(s) = 1 / (s (s + 1)) per channel: C(s) = w k / (s^2 + s + w k).
    base = appendix_c_design()
    d_a = [[0, 1, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1], [0, 0, 0, -1]]
    d_b = [[0, 0], [1, 0], [0, 0], [0, 1]]
    d_c = [[1, 0, 0, 0], [0, 0, 1, 0]]
    design = L1Design.model_validate({**base.model_dump(), "d_a": d_a, "d_b": d_b, "d_c": d_c, "k": 2.0})
    af, bf, cf, df = filter_realisation(design)
    wk = 2.0 * 100 / 156.6
    for w in (0.1, 1.0, 7.0):
        s = 1j * w
        got = cf @ np.linalg.solve(s * np.eye(4) - af, bf) + df
        assert_allclose(got, wk / (s * s + s + wk) * np.eye(2), atol=1e-12)
    assert math.isfinite(l1_condition(design, quadrature="thesis").g_l1_norm)


def test_design_validation():
    base = appendix_c_design().model_dump()
    with pytest.raises(ValidationError, match="Hurwitz"):
        L1Design.model_validate({**base, "a_m": np.eye(4).tolist()})
    with pytest.raises(ValidationError, match="shapes"):
        L1Design.model_validate({**base, "c_out": [[1, 0, 0, 0]]})
    with pytest.raises(ValidationError, match="d_a, d_b, d_c"):
        L1Design.model_validate({**base, "d_a": [[0.0]]})
    with pytest.raises(ValidationError):
        L1Design.model_validate({**base, "rho_0": -0.1})


def test_design_accepts_numpy_and_round_trips_json():
    design = appendix_c_design()
    again = L1Design.model_validate_json(design.model_dump_json())
    assert_allclose(again.am, design.am)
    assert isinstance(design.a_m, list)


def test_python_control_agrees_on_g_frequency_response():
    # G(s) = H(s) (I - C(s)) from our series realisation vs python-control's own algebra.
    from acrov_core.analysis.l1_condition import _systems

    design = appendix_c_design()
    g = ct.ss(*_systems(design)["g"])
    wk = design.omega_matrix[0, 0] * design.k_matrix[0, 0]
    h = ct.ss(design.am, design.bm, np.eye(4), np.zeros((4, 2)))
    for w in (0.05, 1.0, 20.0):
        resp_g = g(1j * w)
        expected = h(1j * w) * (1.0 - wk / (1j * w + wk))
        assert_allclose(resp_g, expected, rtol=1e-9, atol=1e-14)
