"""Quadratic damping, added mass and point loads of the plant (eq. 3.6, 3.21 per axis), against analytic results."""

import math
from typing import Any

import numpy as np
from numpy.testing import assert_allclose

from acrov_core.plant.kinematics import J_entries
from acrov_core.closed_loop.simulation import Plant, SimConfig
from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.plant.vehicle import DynamicsConstants, VehicleParams, _coriolis, state_derivative

IDEAL = ThrusterParams(dead_zone_n=0.0, hysteresis_n=0.0, time_constant_s=0.0)
#: Fully immersed and neutral (W = B): no restoring force in heave, so only damping acts.
NEUTRAL: dict[str, Any] = dict(floatability_n=0.0)


def deep_plant(**vehicle: float) -> Plant:
    return Plant(SimConfig(vehicle=VehicleParams(**{**NEUTRAL, **vehicle}), thrusters=IDEAL), initial_depth_m=0.3)


def test_app_e_vehicle_has_no_new_terms():
    c = Plant(SimConfig()).constants
    assert not c.quadratic and not c.added_mass
    assert c.mass == VehicleParams().mass_diag


def test_quadratic_damping_free_decay_is_hyperbolic():
    """m_total w_dot = -k |w| w: w(t) = w0 / (1 + k w0 t / m_total), with the added mass in m_total."""
    k, added, w0 = 11.5, 2.43, 0.2
    plant = deep_plant(damping_heave_nspm=0.0, quadratic_damping_heave_ns2pm2=k, added_mass_heave_kg=added)
    plant.state[8] = w0
    m_total = 3.0 + added
    for t in (0.5, 1.0, 2.0):
        plant.advance(t - plant.t_s, [0.0] * 6)
        assert_allclose(plant.state[8], w0 / (1.0 + k * w0 * t / m_total), rtol=1e-7)
    # and the distance covered, (m/k) ln(1 + k w0 t / m)
    assert_allclose(plant.truth().depth_m - 0.3, m_total / k * math.log(1.0 + k * w0 * 2.0 / m_total), rtol=1e-7)


def test_added_mass_lengthens_the_heave_time_constant_to_m_plus_ma_over_d():
    """A force step F on a linear-damped hull: w(t) = F/D (1 - exp(-D t / (m + Ma)))."""
    force, d, added = 0.6, 12.0, 2.43
    for ma in (0.0, added):
        plant = deep_plant(added_mass_heave_kg=ma)
        tau = (3.0 + ma) / d
        plant.advance(tau, [0, 0, 0, 0, force / 2, force / 2])  # to the nearest plant step
        assert_allclose(plant.state[8], force / d * (1.0 - math.exp(-d * plant.t_s / (3.0 + ma))), rtol=1e-6)
        assert abs(plant.t_s - tau) < 0.006


def test_added_mass_does_not_change_weight_or_floating():
    plain, heavy = VehicleParams(), VehicleParams(added_mass_heave_kg=2.4, added_inertia_pitch_kgm2=0.01)
    assert heavy.weight_n == plain.weight_n and heavy.buoyancy_n == plain.buoyancy_n
    assert Plant(SimConfig(vehicle=heavy)).truth().depth_m == Plant(SimConfig(vehicle=plain)).truth().depth_m
    assert heavy.total_mass_diag[2] == 5.4 and heavy.mass_diag[2] == 3.0


def test_quadratic_rotational_damping_decay():
    """Pitch on a hull with no righting moment: q(t) = q0 / (1 + k q0 t / I_total)."""
    k, q0 = 0.0051, 1.0
    plant = deep_plant(damping_pitch_nmsprad=0.0, righting_moment_nm=0.0, quadratic_damping_pitch_nms2prad2=k,
                       added_inertia_pitch_kgm2=0.0094)
    plant.state[10] = q0
    inertia = VehicleParams().inertia_kgm2[1] + 0.0094
    plant.advance(1.0, [0.0] * 6)
    assert_allclose(plant.state[10], q0 / (1.0 + k * q0 / inertia), rtol=1e-6)


def test_coriolis_with_added_mass_does_no_work():
    """nu . C(nu) nu = 0 (C skew-symmetric, Fossen), with and without the added mass."""
    rng = np.random.default_rng(3)
    for vehicle in (VehicleParams(coriolis=True),
                    VehicleParams(coriolis=True, added_mass_surge_kg=2.4, added_mass_heave_kg=1.0,
                                  added_inertia_yaw_kgm2=0.01)):
        c = DynamicsConstants.build(vehicle, pool_depth_m=1.2, bottom_stiffness_npm=1.0, bottom_damping_nspm=0.0)
        for _ in range(5):
            nu = rng.normal(size=6)
            assert abs(float(np.dot(nu, _coriolis(c, *nu)))) < 1e-12


def test_point_load_moment_is_r_cross_body_force():
    c = Plant(SimConfig(vehicle=VehicleParams(**NEUTRAL))).constants
    phi, theta, psi = 0.1, 0.2, -0.4
    state = [0.0, 0.0, 0.5, phi, theta, psi] + [0.0] * 6
    force, arm = (0.3, -0.2, 1.0), (0.06, 0.01, -0.076)
    with_arm = state_derivative(state, [0.0] * 6, force, c, ((force, arm),))
    central = state_derivative(state, [0.0] * 6, force, c)
    r = np.array(J_entries(phi, theta, psi)[:9]).reshape(3, 3)  # body -> earth
    moment = np.cross(arm, r.T @ np.array(force))
    assert_allclose(np.array(with_arm[9:]) - np.array(central[9:]), moment / np.array(c.mass[3:]), rtol=1e-12)
    assert with_arm[:9] == central[:9]  # the force itself is the same
