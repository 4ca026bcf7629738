"""Margins of the extended L1 example (ch. 6.4, Tables 6.1-6.5) and of the vehicle PID loops."""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose

from acrov_core.analysis.margins import (
    Margins,
    extended_l1_loop,
    extended_l1_margins,
    extended_l1_nyquist,
    loop_margins,
    nominal_l1_loop,
    pid_loop,
    pid_loop_margins,
)
from acrov_core.experiments.thesis_data import THESIS_EXTENDED_L1_MARGINS, THESIS_TABLE_6_1_NOMINAL, PublishedMargins


def _tolerances(pm_printed: float) -> tuple[float, float]:
    # The thesis' GMs look truncated to 0.1 dB (7.96 -> 7.9, 8.96 -> 8.9): allow 0.1 dB.
    # PMs printed to the degree: half a degree of rounding, plus 0.1 deg for the thesis'
    # gridded MATLAB margins (Table 6.3's 92 deg is 92.52 here).
    return 0.1, (0.5 if pm_printed != round(pm_printed) else 0.6)


@pytest.mark.parametrize("case", THESIS_EXTENDED_L1_MARGINS, ids=[p.source for p in THESIS_EXTENDED_L1_MARGINS])
def test_published_extended_margins(case: PublishedMargins):
    result = extended_l1_margins(case.gamma, case.filter_pole_rad_s, case.kp, case.ki, case.kd)
    gm_tol, pm_tol = _tolerances(case.phase_margin_deg)
    assert result.gain_margin_db is not None and result.phase_margin_deg is not None
    assert_allclose(result.gain_margin_db, case.gain_margin_db, atol=gm_tol)
    assert_allclose(result.phase_margin_deg, case.phase_margin_deg, atol=pm_tol)
    assert result.closed_loop_stable


def test_table_6_1_nominal():
    nominal = extended_l1_margins(1e5, 1.0, 3.0, 0.5, 0.2).nominal
    gm_db, pm_deg = THESIS_TABLE_6_1_NOMINAL
    assert nominal.gain_margin_db is not None and nominal.phase_margin_deg is not None
    assert_allclose(nominal.gain_margin_db, gm_db, atol=0.1)
    assert_allclose(nominal.phase_margin_deg, pm_deg, atol=0.5)


@pytest.mark.parametrize("gamma", [1e3, 1e4, 1e5, 1e6])
def test_nominal_gain_margin_closed_form(gamma):
    # a = 1: L = Gamma / (s ((s + 1)^2 + Gamma)); phase -180 deg at w^2 = 1 + Gamma where
    # L = -Gamma / (2 (1 + Gamma)), so GM = 2 (1 + Gamma) / Gamma.
    m = loop_margins(nominal_l1_loop(gamma, 1.0))
    assert m.gain_margin_db is not None and m.phase_crossover_rad_s is not None
    assert_allclose(m.gain_margin_db, 20 * math.log10(2 * (1 + gamma) / gamma), atol=1e-6)
    assert_allclose(m.phase_crossover_rad_s, math.sqrt(1 + gamma), rtol=1e-6)


def _loop_from_block_diagram(gamma, a, kp, ki, kd):
    """State space of Fig. 6.4 broken at the plant input, built from eq. 6.5-6.8 directly.

    States x (plant), xh (predictor), th (theta_hat), xf (C(s) theta_hat), xi (int x).
    u = -xf - KP x - KI xi - KD x_dot with x_dot = -x + u_in; output -u (return ratio).
    """
    # u = cu @ state + du * u_in
    cu = np.array([-kp + kd, 0.0, 0.0, -1.0, -ki])
    du = -kd
    a_mat = np.array([
        [-1.0, 0, 0, 0, 0],                    # x' = -x + u_in
        [0, -1.0, 1.0, 0, 0],                  # xh' = -xh + th + u
        [gamma, -gamma, 0, 0, 0],              # th' = -Gamma (xh - x)
        [0, 0, a, -a, 0],                      # xf' = -a xf + a th
        [1.0, 0, 0, 0, 0],                     # xi' = x
    ])
    a_mat[1] += cu
    b = np.array([[1.0], [du], [0], [0], [0]])
    return ct.ss(a_mat, b, -cu.reshape(1, -1), [[-du]])


@pytest.mark.parametrize(("gamma", "a", "kp", "ki", "kd"),
                         [(1e5, 1.0, 3.0, 0.5, 0.2), (5000.0, 2.0, 15.0, 2.5, 0.2), (100.0, 0.5, 1.0, 0.0, 0.0)])
def test_derived_loop_matches_block_diagram(gamma, a, kp, ki, kd):
    ours = extended_l1_loop(gamma, a, kp, ki, kd)
    reference = _loop_from_block_diagram(gamma, a, kp, ki, kd)
    for w in (0.01, 0.3, 1.0, 5.0, 50.0, math.sqrt(gamma), 1e4):
        assert_allclose(ours(1j * w), reference(1j * w), rtol=1e-7)


def test_infinite_margins_are_json_null():
    m = loop_margins(ct.tf([1.0], [1.0, 1.0]))  # |L| < 1 and phase > -90 deg everywhere
    assert m.gain_margin_db is None and m.phase_margin_deg is None and m.closed_loop_stable
    payload = json.loads(m.model_dump_json())
    assert payload["gain_margin_db"] is None and payload["phase_margin_deg"] is None


def test_unstable_closed_loop_is_flagged():
    m = loop_margins(ct.tf([10.0], [1.0, 3.0, 3.0, 1.0]))  # 10 / (s + 1)^3: GM = 8 -> unstable
    assert not m.closed_loop_stable
    assert m.gain_margin_db is not None
    assert_allclose(m.gain_margin_db, 20 * math.log10(0.8), atol=1e-6)


def _brute_force_margins(loop, period_s):
    """Margins from a dense frequency sweep of L(exp(j w T)): an independent check."""
    w = np.linspace(1e-3, math.pi / period_s * 0.9999, 400_000)
    resp = np.squeeze(loop(np.exp(1j * w * period_s)))
    mag, phase = np.abs(resp), np.unwrap(np.angle(resp))
    k = np.flatnonzero(np.diff(np.sign(mag - 1.0)))[0]
    pm = 180.0 + math.degrees(phase[k])
    j = np.flatnonzero(np.diff(np.sign(np.sin(phase))) != 0)
    j = j[np.cos(phase[j]) < 0]
    gm = -20 * math.log10(min(mag[i] for i in j))
    return gm, pm


@pytest.mark.parametrize(("axis", "gains"), [("depth", (4.89, 0.46, 13.92)), ("pitch", (0.1, 0.3, 0.05))])
def test_pid_loop_margins_against_frequency_sweep(axis, gains):
    loop = pid_loop(*gains, axis=axis)
    m = pid_loop_margins(*gains, axis=axis)
    gm, pm = _brute_force_margins(loop, 0.1)
    assert m.gain_margin_db is not None and m.phase_margin_deg is not None
    assert_allclose(m.gain_margin_db, gm, atol=0.01)
    assert_allclose(m.phase_margin_deg, pm, atol=0.01)
    assert m.closed_loop_stable


def test_pid_loop_equals_the_controller_code():
    """pid_loop(z) reproduces PIDAxis.update on the exactly sampled plant with a 1-sample delay."""
    from acrov_core.controllers.pid import PIDAxis

    kp, ki, kd, period, tf = 4.89, 0.46, 13.92, 0.1, 0.1
    plant = ct.ss(ct.tf([1.0], [3.0, 12.0, 0.0]))
    # states of a realisation with outputs [y, y_dot]
    sys = ct.ss([[0.0, 1.0], [0.0, -4.0]], [[0.0], [1.0 / 3.0]], [[1.0, 0.0], [0.0, 1.0]], [[0.0], [0.0]])
    assert_allclose(sys[0, 0](0.7j), plant(0.7j))
    sysd = ct.c2d(sys, period, "zoh")
    rng = np.random.default_rng(3)
    u_in = rng.normal(size=200)
    x = np.zeros(2)
    axis, outputs, delayed = PIDAxis(), [], 0.0
    for u in u_in:
        y, y_dot = sysd.C @ x
        outputs.append(-delayed)  # return ratio: minus the command that reaches the plant now
        delayed = axis.update(-y, -y_dot, kp=kp, ki=ki, kd=kd, dt=period, filter_s=tf,
                              integral_limit=1e12, saturated=False, anti_windup=False)
        x = sysd.A @ x + sysd.B[:, 0] * u
    loop = pid_loop(kp, ki, kd, axis="depth", period_s=period, derivative_filter_s=tf)
    expected = ct.forced_response(loop, T=np.arange(200) * period, U=u_in).outputs
    assert_allclose(outputs, expected, atol=1e-9)


def test_longer_period_costs_phase():
    fast = pid_loop_margins(4.89, 0.46, 13.92, period_s=0.02)
    slow = pid_loop_margins(4.89, 0.46, 13.92, period_s=0.2)
    assert slow.phase_margin_deg is not None and fast.phase_margin_deg is not None
    assert slow.phase_margin_deg < fast.phase_margin_deg


def test_nyquist_png(tmp_path):
    path = extended_l1_nyquist(1e5, 1.0, 3.0, 0.5, 0.2, tmp_path / "nyquist.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_margins_model_fields():
    assert set(Margins.model_fields) >= {"gain_margin_db", "phase_margin_deg", "closed_loop_stable"}
    dumped = extended_l1_margins(1e5, 1.0, 3.0, 0.5, 0.2).model_dump()
    assert set(dumped["nominal"]) >= {"gain_margin_db", "phase_margin_deg"}
