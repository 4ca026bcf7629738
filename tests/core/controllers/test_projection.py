"""The projection operator (App. D.3): properties and hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acrov_core.controllers.projection import (
    DEFAULT_BOUND,
    DEFAULT_EPSILON,
    convex_f,
    proj,
    proj_elementwise,
    projected_step,
)

finite = st.floats(min_value=-1e9, max_value=1e9, allow_nan=False, allow_infinity=False)
any_float = st.floats(allow_nan=True, allow_infinity=True)


def test_convex_f_is_zero_inside_and_one_on_the_bound():
    b, eps = 200.0, 0.1
    assert convex_f(np.array([b / math.sqrt(1 + eps)]), b, eps) == pytest.approx(0.0, abs=1e-12)
    assert convex_f(np.array([b]), b, eps) == pytest.approx(1.0)
    assert convex_f(np.zeros(2), b, eps) == pytest.approx(-1.0 / eps)


def test_proj_passes_the_update_inside_and_inwards():
    y = np.array([3.0, -4.0])
    assert np.array_equal(proj(np.array([1.0, 1.0]), y), y)
    theta = np.array([DEFAULT_BOUND, 0.0])                  # on the bound, f = 1
    inward = np.array([-1.0, 2.0])
    assert np.array_equal(proj(theta, inward), inward)


def test_proj_removes_the_outward_component_on_the_bound():
    theta = np.array([DEFAULT_BOUND, 0.0])
    out = proj(theta, np.array([5.0, 2.0]))
    assert out == pytest.approx([0.0, 2.0])                 # f = 1: the normal part goes entirely


def test_proj_scales_the_outward_component_by_one_minus_f():
    b, eps = 10.0, 0.1
    r = 0.5 * (b / math.sqrt(1 + eps) + b)                   # between f = 0 and f = 1
    f = convex_f(np.array([r]), b, eps)
    out = proj_elementwise(np.array([r]), np.array([2.0]), b, eps)
    assert out[0] == pytest.approx(2.0 * (1.0 - f))
    assert proj(np.array([r, 0.0]), np.array([2.0, 0.0]), b, eps)[0] == pytest.approx(2.0 * (1.0 - f))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=1, max_size=60),
       st.floats(min_value=1e-3, max_value=1e9), st.floats(min_value=1e-4, max_value=1.0),
       st.floats(min_value=1e-3, max_value=1e3), st.floats(min_value=1e-3, max_value=5.0))
def test_vector_estimate_never_leaves_its_ball(ys, gain, dt, bound, eps):
    theta = np.zeros(2)
    for y in ys:
        theta = projected_step(theta, np.array(y), gain, dt, bound, eps, elementwise=False)
        assert np.all(np.isfinite(theta))
        assert float(np.linalg.norm(theta)) <= bound * (1 + 1e-12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(any_float, any_float, any_float), min_size=1, max_size=60),
       st.floats(min_value=1e-3, max_value=1e9), st.floats(min_value=1e-4, max_value=1.0))
def test_elementwise_estimates_never_leave_their_bounds_even_with_nan_inputs(ys, gain, dt):
    bounds = np.array([2.0, 0.3, 200.0])
    theta = np.zeros(3)
    for y in ys:
        theta = projected_step(theta, np.array(y), gain, dt, bounds, DEFAULT_EPSILON, elementwise=True)
        assert np.all(np.isfinite(theta))
        assert np.all(np.abs(theta) <= bounds)


def test_invalid_bounds_are_rejected():
    with pytest.raises(ValueError):
        convex_f(np.zeros(1), 0.0)
    with pytest.raises(ValueError):
        proj_elementwise(np.zeros(1), np.zeros(1), -1.0)
