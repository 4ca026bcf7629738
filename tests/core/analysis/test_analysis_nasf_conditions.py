"""NASF gain conditions of App. B, recovered from Fossen's Lyapunov derivation."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from acrov_core.analysis.nasf_conditions import lyapunov_matrices, nasf_axis_conditions, nasf_conditions
from acrov_core.experiments.thesis_data import THESIS_TABLE_8_1_NASF_GAINS

positive = st.floats(min_value=0.01, max_value=10.0, allow_nan=False)
non_negative = st.one_of(st.just(0.0), positive)


@settings(max_examples=200, deadline=None)
@given(c0=positive, c1=positive, kp=positive, ki=non_negative, kd=positive)
def test_matrices_solve_the_lyapunov_equation(c0, c1, kp, ki, kd):
    a, b, c, p, q = lyapunov_matrices(c0, c1, kp, ki, kd)
    assert_allclose(p @ b, c.T, atol=1e-12)  # cross term cancelled by the update law
    assert_allclose(a.T @ p + p @ a, -q, atol=1e-9)
    assert np.allclose(p, p.T)


@settings(max_examples=300, deadline=None)
@given(c0=positive, c1=positive, kp=positive, ki=positive, kd=positive)
def test_closed_form_conditions_equal_numeric_definiteness(c0, c1, kp, ki, kd):
    beta = 1e-3
    _, _, _, p, q = lyapunov_matrices(c0, c1, kp, ki, kd)
    eig_p = np.linalg.eigvalsh(p)
    scale = max(1.0, np.abs(p).max())
    if abs(eig_p.min()) < 1e-9 * scale or min(abs(q[1, 1] - beta), abs(q[2, 2] - beta)) < 1e-9:
        return  # on the boundary, floating point decides
    numeric = bool(eig_p.min() > 0 and q[1, 1] > beta and q[2, 2] > beta)
    lyapunov_names = {"i", "i_det", "ii", "iii"}
    result = nasf_axis_conditions(c0, c1, kp, ki, kd, beta=beta)
    closed_form = all(x.satisfied for x in result.inequalities if x.name in lyapunov_names)
    assert closed_form == numeric


@settings(max_examples=300, deadline=None)
@given(c0=positive, c1=positive, kp=positive, ki=non_negative, kd=positive)
def test_conditions_imply_stable_error_dynamics(c0, c1, kp, ki, kd):
    result = nasf_axis_conditions(c0, c1, kp, ki, kd)
    if all(x.satisfied for x in result.inequalities if x.name != "hurwitz"):
        a = lyapunov_matrices(c0, c1, kp, ki, kd)[0]
        if ki == 0:
            a = a[1:, 1:]
        assert np.all(np.linalg.eigvals(a).real < 0)
        assert "hurwitz" not in result.failed


@settings(max_examples=200, deadline=None)
@given(c0=positive, c1=positive, kp=positive, ki=positive, kd=positive)
def test_conditions_mean_positive_real_combined_error(c0, c1, kp, ki, kd):
    # (ii) and (iii) with beta -> 0 are Re[C (jwI - A)^-1 B] >= 0 for every w.
    result = nasf_axis_conditions(c0, c1, kp, ki, kd, beta=1e-9)
    if {"ii", "iii"} & set(result.failed):
        return
    s = 1j * np.logspace(-3, 3, 400)
    h = (c1 * s ** 2 + c0 * s) / (s ** 3 + kd * s ** 2 + kp * s + ki)
    assert np.all(h.real >= -1e-12)


def test_pd_case_reduces_to_the_printed_appendix_b():
    # K_i = 0: (i)-(iii) are App. B's printed (i) (c0 Kd + c1 Kp) c1 > c0^2, (ii) 2 c0 Kp > beta,
    # (iii) 2 (c1 Kd - c0) > beta, and there is no determinant condition.
    c0, c1, kp, kd, beta = 0.2, 0.5, 2.0, 1.5, 0.01
    r = nasf_axis_conditions(c0, c1, kp, 0.0, kd, beta=beta)
    by_name = {x.name: x for x in r.inequalities}
    assert "i_det" not in by_name
    assert_allclose([by_name["i"].lhs, by_name["i"].rhs], [(c0 * kd + c1 * kp) * c1, c0 ** 2])
    assert_allclose(by_name["ii"].lhs, 2 * c0 * kp)
    assert_allclose(by_name["iii"].lhs, 2 * (c1 * kd - c0))
    assert r.satisfied


# Table 8.1 as printed: c0 = 0.3 on e, c1 = 0.1 on e_dot (eq. 4.11).
TABLE_8_1_LITERAL = [
    # axis, failing set, {name: margin}
    ("depth", ["i", "i_det", "iii"], {"i": 0.04 - 0.09, "iii": 2 * (0.1 - 0.3) - 1e-3, "ii": 2 * (0.3 - 0.0042) - 1e-3}),
    ("pitch", ["i", "i_det", "ii", "iii", "hurwitz"], {"ii": 2 * (0.12 - 0.2) - 1e-3, "hurwitz": 0.24 - 2.0}),
]


@pytest.mark.parametrize(("axis", "failed", "margins"), TABLE_8_1_LITERAL)
def test_table_8_1_as_printed_fails(axis, failed, margins):
    result = nasf_conditions(**dict[str, Any](THESIS_TABLE_8_1_NASF_GAINS))
    conditions = {a.axis: a for a in result.axes}[axis]
    assert conditions.failed == failed
    by_name = {x.name: x for x in conditions.inequalities}
    for name, margin in margins.items():
        assert_allclose(by_name[name].margin, margin, atol=1e-12)
    assert not result.satisfied


def test_table_8_1_depth_gains_satisfy_with_weights_swapped():
    # y_A = 0.1 e + 0.3 e_dot: every recovered condition holds for the depth gains.
    r = nasf_axis_conditions(0.1, 0.3, 1.0, 0.042, 1.0, axis="depth")
    assert r.satisfied, r.failed
    by_name = {x.name: x for x in r.inequalities}
    assert_allclose(by_name["ii"].lhs, 2 * (0.1 - 0.3 * 0.042))
    assert_allclose(by_name["iii"].lhs, 2 * (0.3 - 0.1))


def test_table_8_1_pitch_gains_cannot_satisfy_any_weights():
    # Kd Kp = 0.24 < Ki = 2: s^3 + 0.6 s^2 + 0.4 s + 2 has roots in the right half-plane,
    # so no c0, c1 make the Lyapunov argument work.
    assert np.any(np.roots([1.0, 0.6, 0.4, 2.0]).real > 0)
    for c0 in np.logspace(-3, 2, 30):
        for c1 in np.logspace(-3, 2, 30):
            assert not nasf_axis_conditions(c0, c1, 0.4, 2.0, 0.6).satisfied


HAND_MADE = [
    # (c0, c1, kp, ki, kd, failing set)
    (0.1, 1.0, 1.0, 0.0, 1.0, []),                             # PD, fine
    (1.0, 0.1, 1.0, 0.0, 1.0, ["i", "iii"]),                   # PD, zero of y_A too slow for Kd
    (1.0, 1.0, 1.0, 1.5, 2.0, ["ii"]),                         # integral too strong: c0 Kp < c1 Ki
    (0.5, 1.0, 1.0, 0.1, 0.4, ["iii"]),                        # derivative too weak: c1 Kd < c0
    (0.5, 1.0, 1.0, 0.1, 0.5005, ["iii"]),                     # just short of beta: 2 (0.5005 - 0.5) = 0.001
    (0.1, 1.0, 1.0, 0.2, 1.0, ["i_det", "ii"]),                # det P < 0 along with (ii)
    (0.1, 1.0, 1.0, 0.5, 0.5, ["i_det", "ii", "hurwitz"]),     # marginal: Kd Kp = Ki
    (0.1, 1.0, 0.2, 0.5, 0.5, ["i_det", "ii", "hurwitz"]),     # unstable PID error dynamics
]


@pytest.mark.parametrize(("c0", "c1", "kp", "ki", "kd", "failed"), HAND_MADE)
def test_hand_made_cases(c0, c1, kp, ki, kd, failed):
    r = nasf_axis_conditions(c0, c1, kp, ki, kd, beta=1e-3)
    assert r.failed == failed
    assert r.satisfied == (not failed)
    for x in r.inequalities:
        assert x.satisfied == (x.margin > 0)
        assert_allclose(x.margin, x.lhs - x.rhs)


@settings(max_examples=400, deadline=None)
@given(c0=positive, c1=positive, kp=positive, ki=non_negative, kd=positive)
def test_p_conditions_follow_from_q_conditions_and_hurwitz(c0, c1, kp, ki, kd):
    # Lyapunov's theorem: A Hurwitz, Q >= 0 and (A, Q^1/2) observable give P > 0, so
    # {(i), (i_det), (ii), (iii)} is equivalent to {(ii), (iii), hurwitz}.
    r = nasf_axis_conditions(c0, c1, kp, ki, kd)
    margins = {x.name: x.margin for x in r.inequalities}
    if min(abs(m) for m in margins.values()) < 1e-9:
        return  # boundary cases are decided by rounding
    by_name = {x.name: x.satisfied for x in r.inequalities}
    lyapunov = all(v for k, v in by_name.items() if k != "hurwitz")
    assert lyapunov == (by_name["ii"] and by_name["iii"] and by_name["hurwitz"])


def test_det_condition_value():
    r = nasf_axis_conditions(0.5, 1.0, 1.0, 0.1, 0.6)
    det = {x.name: x for x in r.inequalities}["i_det"]
    p = lyapunov_matrices(0.5, 1.0, 1.0, 0.1, 0.6)[3]
    # det P = Ki (lhs - rhs): the inequality is det P > 0 divided by Ki > 0
    assert_allclose(np.linalg.det(p), 0.1 * det.margin, rtol=1e-10)


def test_invalid_arguments():
    with pytest.raises(ValueError):
        nasf_axis_conditions(0.0, 0.1, 1.0, 0.0, 1.0)
    with pytest.raises(ValueError):
        nasf_axis_conditions(0.3, 0.1, -1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="same number"):
        nasf_conditions(0.3, 0.1, [1.0, 0.4], [0.042], [1.0, 0.6])
