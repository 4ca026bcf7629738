import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from acrov_core.plant.thrusters import (
    DeadZoneMode,
    SaturationPriority,
    ThrusterBank,
    ThrusterParams,
    allocate,
    allocation_matrix,
)

P = ThrusterParams()
finite = st.floats(-3, 3, allow_nan=False)


@given(finite, finite, finite, finite, finite)
def test_allocation_round_trip_within_limits(tz, tt, x, y, n):
    scale = 0.2  # small enough to stay unsaturated
    alloc = allocate(tz * scale, tt * scale * 0.05, x * scale, y * scale, n * scale * 0.05, P)
    if not alloc.saturated.any():
        tau = allocation_matrix(P) @ alloc.thrust_n
        assert_allclose(tau, [x * scale, y * scale, tz * scale, 0.0, tt * scale * 0.05, n * scale * 0.05],
                        atol=1e-12)


@given(finite, finite, finite, finite, finite)
def test_allocation_never_exceeds_limit(tz, tt, x, y, n):
    alloc = allocate(tz * 10, tt, x * 10, y * 10, n, P)
    assert np.all(np.abs(alloc.thrust_n) <= P.limit_n + 1e-12)
    assert np.array_equal(alloc.saturated, np.abs(alloc.requested_n) >= P.limit_n * (1 - 1e-9))


def test_vertical_convention_front_and_rear():
    # Nose-up moment comes from the rear thruster (6) pushing down harder.
    alloc = allocate(1.2, 0.03, 0, 0, 0, P)
    f5, f6 = alloc.thrust_n[4:]
    assert f5 + f6 == pytest.approx(1.2)
    assert P.l1_m * (f6 - f5) == pytest.approx(0.03)
    assert f6 > f5


def test_nan_request_gives_zero_not_nan():
    alloc = allocate(float("nan"), 0.0, 0.0, 0.0, 0.0, P)
    assert np.all(np.isfinite(alloc.thrust_n))


def test_depth_priority_keeps_heave_when_pitch_saturates():
    params = ThrusterParams(priority=SaturationPriority.depth)
    alloc = allocate(1.2, 0.2, 0, 0, 0, params)
    assert alloc.thrust_n[4] + alloc.thrust_n[5] == pytest.approx(1.2)
    assert alloc.saturated[5]
    clip = allocate(1.2, 0.2, 0, 0, 0, P)
    assert clip.thrust_n[4] + clip.thrust_n[5] < 1.2


def test_dead_zone_hysteresis_and_lag():
    bank = ThrusterBank(ThrusterParams(dead_zone_n=0.05, hysteresis_n=0.02, time_constant_s=0.05))
    bank.command([0.03] * 6)
    for _ in range(50):
        bank.step(0.01)
    assert bank.force_n[0] == 0.0  # in the dead zone
    bank.command([0.5] * 6)
    for _ in range(100):
        bank.step(0.01)
    assert bank.force_n[0] == pytest.approx(0.49, abs=1e-4)  # backlash lags by half the width
    bank.command([0.495] * 6)
    bank.step(0.01)
    assert bank.force_n[0] == pytest.approx(0.49, abs=1e-4)  # inside the backlash: no change
    fresh = ThrusterBank(ThrusterParams(dead_zone_n=0, hysteresis_n=0, time_constant_s=0.05))
    fresh.command([1.0] * 6)
    mean = fresh.step(0.05)
    assert fresh.force_n[0] == pytest.approx(1 - np.exp(-1), rel=1e-9)  # first-order response
    assert mean[0] == pytest.approx(np.exp(-1), rel=1e-9)  # its mean over the step: 1 - (1 - e^-1)


# --------------------------------------------------------------------------------------
# Fig. 7.4's characteristic: hysteresis (a state), dead zone modes, per-thruster asymmetry
# --------------------------------------------------------------------------------------
def test_hysteresis_output_depends_on_the_direction_of_approach():
    params = ThrusterParams(dead_zone_n=0.0, hysteresis_n=0.2, time_constant_s=0.0)
    rising, falling = ThrusterBank(params), ThrusterBank(params)
    for c in (0.0, 0.15, 0.3):
        rising.command([c] * 6)
    for c in (0.6, 0.45, 0.3):
        falling.command([c] * 6)
    rising.step(0.01)
    falling.step(0.01)
    assert_allclose([rising.force_n[4], falling.force_n[4]], [0.2, 0.4], rtol=1e-12)  # 0.3 -+ half the width
    # A loop: up to 1 and back down to 0 comes back at +0.1, not 0 (the backlash remembers).
    loop = ThrusterBank(params)
    outputs = []
    for c in [*np.linspace(0, 1, 11), *np.linspace(1, 0, 11)]:
        loop.command([c] * 6)
        outputs.append(loop.step(0.01)[0])
    assert_allclose(outputs[-1], 0.1, atol=1e-12)
    assert_allclose(outputs[10], 0.9, atol=1e-12)


def test_dead_zone_cut_and_shift():
    cut = ThrusterBank(ThrusterParams(dead_zone_n=0.2, hysteresis_n=0.0, time_constant_s=0.0))
    shift = ThrusterBank(ThrusterParams(dead_zone_n=0.2, hysteresis_n=0.0, time_constant_s=0.0,
                                        dead_zone_mode=DeadZoneMode.shift))
    for bank in (cut, shift):
        bank.command([0.1, -0.1, 0.5, -0.5, 0.0, 0.2])
        bank.step(0.01)
    assert_allclose(cut.force_n, [0.0, 0.0, 0.5, -0.5, 0.0, 0.2], atol=1e-12)
    assert_allclose(shift.force_n, [0.0, 0.0, 0.3, -0.3, 0.0, 0.0], atol=1e-12)  # eq. 3.24: continuous


def test_forward_and_reverse_gains_per_thruster():
    params = ThrusterParams(dead_zone_n=0.0, hysteresis_n=0.0, time_constant_s=0.0,
                            forward_gain=(1, 1, 1, 1, 0.9, 1.1), reverse_gain=(1, 1, 1, 1, 0.6, 0.7))
    bank = ThrusterBank(params)
    bank.command([0, 0, 0, 0, 0.5, 0.5])
    bank.step(0.01)
    assert_allclose(bank.force_n[4:], [0.45, 0.55], rtol=1e-12)
    bank.command([0, 0, 0, 0, -0.5, -0.5])
    bank.step(0.01)
    assert_allclose(bank.force_n[4:], [-0.3, -0.35], rtol=1e-12)


def test_app_e_characteristic_is_unchanged():
    bank = ThrusterBank(ThrusterParams())
    assert not bank.propellers and not bank._asymmetric and not bank._shift
