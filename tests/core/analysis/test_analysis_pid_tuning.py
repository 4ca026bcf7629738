"""PID tuning from step responses (ch. 4.2.2, Fig. 4.2-4.3, Table 4.1)."""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
import pytest
from numpy.testing import assert_allclose

from acrov_core.analysis.pid_tuning import (
    IPDTModel,
    fit_ipdt,
    fit_s_shaped,
    ipdt_pd_gains,
    ipdt_pid_gains,
    ipdt_step_response,
    ziegler_nichols_open_loop,
)


def test_thesis_depth_gains_from_istse():
    # Kp = a3/(K L) = a3/a and Td = a5 L fix a = 1.34/4.89 and L = 13.92/(4.89 * 0.49);
    # the rule then predicts Ki = Kp / (a4 L) independently: the printed 0.46.
    a, big_l = 0.274, 5.81
    gains = ipdt_pid_gains(IPDTModel(gain_per_s=a / big_l, dead_time_s=big_l), "ISTSE")
    assert_allclose([gains.kp, gains.ki, gains.kd], [4.89, 0.46, 13.92], rtol=2e-3)


# Hand-computed for K = 0.1 /s, L = 2 s (K L = 0.2): Kp = a3 / 0.2, Ti = a4 L, Td = a5 L.
TABLE_4_1_PID = [
    ("ISE", 6.85, 6.85 / 2.98, 6.85 * 1.18),
    ("ITSE", 6.80, 6.80 / 3.32, 6.80 * 1.06),
    ("ISTSE", 6.70, 6.70 / 3.66, 6.70 * 0.98),
]
TABLE_4_1_PD = [("ISE", 5.15, 5.15 * 0.98), ("ITSE", 4.80, 4.80 * 0.90), ("ISTSE", 4.50, 4.50 * 0.90)]


@pytest.mark.parametrize(("criterion", "kp", "ki", "kd"), TABLE_4_1_PID)
def test_table_4_1_pid_rows(criterion, kp, ki, kd):
    g = ipdt_pid_gains(IPDTModel(gain_per_s=0.1, dead_time_s=2.0), criterion)
    assert_allclose([g.kp, g.ki, g.kd], [kp, ki, kd], rtol=1e-12)


@pytest.mark.parametrize(("criterion", "kp", "kd"), TABLE_4_1_PD)
def test_table_4_1_pd_rows(criterion, kp, kd):
    g = ipdt_pd_gains(IPDTModel(gain_per_s=0.1, dead_time_s=2.0), criterion)
    assert_allclose([g.kp, g.ki, g.kd], [kp, 0.0, kd], rtol=1e-12)
    assert g.ti_s is None


def test_unknown_criterion():
    with pytest.raises(ValueError, match="ISTSE"):
        ipdt_pid_gains(IPDTModel(gain_per_s=0.1, dead_time_s=2.0), cast(Any, "IAE"))  # deliberately unknown: the refusal


def test_ziegler_nichols_open_loop():
    g = ziegler_nichols_open_loop(10.0, 2.0)
    assert g.ti_s is not None and g.td_s is not None
    assert_allclose([g.kp, g.ti_s, g.td_s, g.ki, g.kd], [6.0, 4.0, 1.0, 1.5, 6.0])
    assert_allclose(g.ki * g.kd, g.kp ** 2 / 4)  # the rule's fingerprint
    assert_allclose(ziegler_nichols_open_loop(10.0, 2.0, process_gain=2.0).kp, 3.0)


def test_thesis_pitch_gains_are_not_ziegler_nichols():
    kp, ki, kd = 0.1, 0.3, 0.05  # ch. 8.3.1
    assert not math.isclose(ki * kd, kp ** 2 / 4, rel_tol=0.5)


# --- IPDT recovery (Fig. 4.2) --------------------------------------------------------
IPDT_CASES = [
    # K [1/s], L [s], step time [s], amplitude, lag [s], noise std, expected L, rtol
    (0.047, 5.81, 0.0, 1.0, 0.0, 0.0, 5.81, 1e-6),   # the thesis' depth model, exact
    (0.047, 5.81, 3.0, 0.5, 0.0, 0.0, 5.81, 1e-6),   # step at 3 s, half amplitude
    (0.2, 1.0, 1.0, -2.0, 0.0, 0.0, 1.0, 1e-6),      # negative step
    (0.05, 2.0, 1.0, 1.0, 1.5, 0.0, 3.5, 2e-3),      # extra lag: asymptote's L = L + lag
    (0.05, 2.0, 1.0, 1.0, 0.0, 0.002, 2.0, 2e-2),    # noisy
]


@pytest.mark.parametrize(("k", "big_l", "t0", "u0", "lag", "noise", "l_expected", "rtol"), IPDT_CASES)
def test_fit_recovers_ipdt(k, big_l, t0, u0, lag, noise, l_expected, rtol):
    t = np.arange(0.0, 80.0, 0.1)
    y = 0.3 + ipdt_step_response(IPDTModel(gain_per_s=k, dead_time_s=big_l), t, step_time_s=t0,
                                 step_amplitude=u0, lag_s=lag)
    y += np.random.default_rng(1).normal(0.0, noise, t.size) if noise else 0.0
    model = fit_ipdt(t, y, step_time_s=t0, step_amplitude=u0)
    assert_allclose(model.dead_time_s, l_expected, rtol=rtol)
    assert_allclose(model.gain_per_s, k, rtol=max(rtol, 1e-6))


def test_fit_then_tune_gives_the_thesis_depth_gains():
    t = np.arange(0.0, 60.0, 0.1)
    y = ipdt_step_response(IPDTModel(gain_per_s=0.274 / 5.81, dead_time_s=5.81), t)
    gains = ipdt_pid_gains(fit_ipdt(t, y))
    assert_allclose([gains.kp, gains.ki, gains.kd], [4.89, 0.46, 13.92], rtol=2e-3)


def test_fit_rejects_flat_and_non_integrating_responses():
    t = np.arange(0.0, 10.0, 0.1)
    with pytest.raises(ValueError, match="does not move"):
        fit_ipdt(t, np.ones_like(t))
    with pytest.raises(ValueError, match="dead time"):
        fit_ipdt(t, 0.1 * t)  # a ramp from t = 0 has no dead time


# --- S-shaped response (Fig. 4.3) ----------------------------------------------------
def second_order(t, k, tau1, tau2):
    return k * (1 - (tau1 * np.exp(-t / tau1) - tau2 * np.exp(-t / tau2)) / (tau1 - tau2))


@pytest.mark.parametrize(("k", "tau1", "tau2"), [(1.0, 5.0, 1.0), (0.5, 3.0, 0.5), (2.0, 10.0, 4.0)])
def test_s_shaped_tangent_construction(k, tau1, tau2):
    t_star = tau1 * tau2 / (tau1 - tau2) * math.log(tau1 / tau2)  # inflection point
    slope = k * (math.exp(-t_star / tau1) - math.exp(-t_star / tau2)) / (tau1 - tau2)
    tu = t_star - float(second_order(np.array(t_star), k, tau1, tau2)) / slope
    ta = k / slope
    t = np.arange(0.0, 12 * tau1, 0.01)
    model = fit_s_shaped(t, second_order(t, k, tau1, tau2))
    assert_allclose([model.delay_time_s, model.rise_time_s, model.static_gain], [tu, ta, k], rtol=2e-3)
