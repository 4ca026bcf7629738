"""The limit-cycle detector: swings across a band count, lag, one overshoot and noise do not."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from acrov_core.sensing.oscillation import OscillationDetector

DT = 0.1


def feed(detector: OscillationDetector, errors, t0: float = 0.0) -> list[bool]:
    return [detector.update(t0 + i * DT, e) for i, e in enumerate(errors)]


def test_a_limit_cycle_is_found_after_three_cycles():
    d = OscillationDetector(0.015)
    out = feed(d, [0.04 * math.sin(2 * math.pi * i * DT / 2.4) for i in range(200)])
    first = out.index(True)
    # The first swing is the first crossing of -1.5 cm (half a period plus asin(1.5/4) / omega),
    # then one every half period: the sixth is 2.5 periods later.
    first_swing = 2.4 * (0.5 + math.asin(0.015 / 0.04) / (2 * math.pi))
    assert first * DT == pytest.approx(first_swing + 2.5 * 2.4, abs=DT)
    assert all(out[first:])


def test_lag_behind_a_ramp_and_noise_inside_the_band_are_not_oscillations():
    d = OscillationDetector(0.015)
    ramp_lag = [-0.05] * 150 + [0.01 * (-1) ** i for i in range(150)]
    assert not any(feed(d, ramp_lag))


def test_one_overshoot_after_an_impact_is_not_an_oscillation():
    d = OscillationDetector(0.015)
    impact = [0.15 * math.exp(-i * DT) for i in range(30)] + [-0.03] * 20 + [0.0] * 100
    assert not any(feed(d, impact))


def test_it_clears_when_the_swings_age_out_of_the_window():
    d = OscillationDetector(0.015, window_s=20.0)
    feed(d, [0.03 * (-1) ** (i // 5) for i in range(100)])
    assert d.oscillating
    assert not feed(d, [0.0] * 210, t0=10.0)[-1]


def test_non_finite_errors_are_skipped_and_reset_forgets():
    d = OscillationDetector(0.015)
    feed(d, [0.03 * (-1) ** (i // 5) for i in range(100)])
    assert d.update(10.0, float("nan"))
    d.reset()
    assert not d.oscillating


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError):
        OscillationDetector(0.0)
    with pytest.raises(ValueError):
        OscillationDetector(0.01, swings=1)


@given(st.lists(st.floats(-0.0149, 0.0149), min_size=1, max_size=400))
def test_noise_inside_the_band_never_counts(errors):
    assert not any(feed(OscillationDetector(0.015), errors))
