"""Yoerger's one-state propeller model (eq. 3.14, 3.22): exact solution, step response, amplitude-dependent lag."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad, solve_ivp

from acrov_core.plant.propellers import YoergerParams, YoergerPropeller, yoerger_speed
from acrov_core.plant.thrusters import PropellerModel, ThrusterBank, ThrusterParams

P = YoergerParams()


def numeric_speed(n0: float, torque: float, t: float) -> float:
    k, j = P.shaft_damping_nms2prad2, P.shaft_inertia_kgm2
    sol = solve_ivp(lambda _, n: [(torque - k * n[0] * abs(n[0])) / j], (0.0, t), [n0], rtol=1e-12, atol=1e-10)
    return float(sol.y[0, -1])


@pytest.mark.parametrize(("n0", "torque", "t"), [
    (0.0, 1e-3, 0.1), (500.0, 1e-3, 0.05), (-300.0, 5e-4, 0.2), (200.0, 0.0, 0.3), (-100.0, -1e-3, 0.02),
    (50.0, -2e-3, 0.5),
])
def test_closed_form_speed_solves_eq_3_14(n0, torque, t):
    assert_allclose(yoerger_speed(n0, torque, t, P), numeric_speed(n0, torque, t), rtol=1e-8, atol=1e-8)


def test_step_response_from_rest_is_tanh_squared():
    """From rest, n = a tanh(a K t / J): T(t) = T_ss tanh^2(t / t_c), t_c = J / (a K), a = sqrt(tau / K)."""
    prop = YoergerPropeller(P)
    target = 0.6
    torque = prop.torque_for_thrust(target)
    a = math.sqrt(torque / P.shaft_damping_nms2prad2)
    t_c = P.shaft_inertia_kgm2 / (a * P.shaft_damping_nms2prad2)
    times = np.arange(1, 61) * 0.01
    thrust = [prop.advance(torque, 0.01) and prop.thrust_n for _ in times]
    assert_allclose(thrust, target * np.tanh(times / t_c) ** 2, rtol=1e-9)
    assert_allclose(prop.thrust_n, target, rtol=1e-3)  # steady state: the command


def test_lag_is_slower_near_zero_thrust():
    """Linearised at a steady thrust T0, the thrust's time constant is J / (2 K n0): large T0, fast."""
    fast, slow = P.thrust_time_constant_s(1.1), P.thrust_time_constant_s(0.1)
    assert_allclose(fast / slow, math.sqrt(0.1 / 1.1), rtol=1e-12)
    prop = YoergerPropeller(P)
    prop.set_thrust(1.0)
    prop.advance(prop.torque_for_thrust(1.01), P.thrust_time_constant_s(1.0))
    assert_allclose(prop.thrust_n, 1.0 + 0.01 * (1.0 - math.exp(-1.0)), rtol=2e-5)  # small step: first order


@pytest.mark.parametrize(("n0", "rtol"), [(50.0, 1e-5), (-150.0, 1e-5)])  # Simpson; the second reverses in the step
def test_mean_thrust_over_a_step_is_the_integral(n0, rtol):
    prop = YoergerPropeller(P, speed_radps=n0)
    torque, dt = prop.torque_for_thrust(0.5), 0.01
    exact, _ = quad(lambda t: prop.thrust_at(yoerger_speed(n0, torque, t, P)), 0.0, dt, epsabs=1e-14)
    assert_allclose(prop.advance(torque, dt), exact / dt, rtol=rtol)


def test_bank_runs_yoerger_on_the_chosen_thrusters_only():
    params = ThrusterParams(dead_zone_n=0.0, hysteresis_n=0.0, time_constant_s=0.0,
                            propeller_model=(PropellerModel.lag,) * 4 + (PropellerModel.yoerger,) * 2)
    bank = ThrusterBank(params)
    assert sorted(bank.propellers) == [4, 5]
    bank.command([0.5] * 6)
    bank.step(0.01)
    assert bank.force_n[0] == 0.5  # static map: at once
    assert 0.0 < bank.force_n[4] < 0.5  # the shaft spins up
    for _ in range(200):
        bank.step(0.01)
    assert_allclose(bank.force_n[4:], [0.5, 0.5], rtol=1e-6)
    bank.reset([0.0, 0.0, 0.0, 0.0, -0.3, 0.2])
    assert_allclose([bank.propellers[4].thrust_n, bank.propellers[5].thrust_n], [-0.3, 0.2], rtol=1e-12)
