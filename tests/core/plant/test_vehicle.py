"""Restoring forces, free surface, equilibria of the simulated AC-ROV (App. E, ch. 7.3.2)."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from acrov_core.plant import hydrostatics
from acrov_core.plant.kinematics import PITCH_GUARD_RAD, J
from acrov_core.closed_loop.simulation import Plant, SimConfig
from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.plant.vehicle import VehicleParams, state_derivative

# No thruster characteristic: the statics are about the hull, not the motors.
IDEAL = ThrusterParams(dead_zone_n=0.0, hysteresis_n=0.0, time_constant_s=0.0)


def settle(plant: Plant, thrust, seconds: float) -> None:
    for _ in range(int(seconds * 10)):
        plant.advance(0.1, thrust)


ANGLE = st.floats(-math.pi, math.pi)
PITCH = st.floats(-PITCH_GUARD_RAD, PITCH_GUARD_RAD)  # within the guard, where J is exact
RATE = st.floats(-2.0, 2.0)
#: The default vehicle's plain-float constants (the plant's derivative reads them).
CONSTANTS = Plant(SimConfig()).constants


@given(ANGLE, PITCH, ANGLE, st.lists(RATE, min_size=6, max_size=6))
def test_plant_eta_dot_is_J_nu(phi, theta, psi, nu):
    """The plant's kinematics are Fossen's eta_dot = J(Theta) nu (eq. 3.2-3.5)."""
    state = [0.3, -0.2, 0.5, phi, theta, psi, *nu]
    eta_dot = state_derivative(state, [0.0] * 6, (0.0, 0.0, 0.0), CONSTANTS)[:6]
    assert_allclose(eta_dot, J(phi, theta, psi) @ np.array(nu), rtol=1e-9, atol=1e-12)


@given(ANGLE, PITCH, st.floats(-0.2, 1.0))
def test_plant_restoring_is_hydrostatics_restoring(phi, theta, z):
    """At rest with no thrust, M nu_dot = -g(eta) (eq. 3.6), the free surface included."""
    c = CONSTANTS
    nu_dot = state_derivative([0.0, 0.0, z, phi, theta, 0.4] + [0.0] * 6, [0.0] * 6, (0.0, 0.0, 0.0), c)[6:]
    g = hydrostatics.restoring(np.array([0.0, 0.0, z, phi, theta, 0.4]), weight_n=c.weight, buoyancy_n=c.buoyancy,
                               righting_moment_nm=c.righting_moment, hull_height_m=c.hull_height)
    assert_allclose(np.array(c.mass) * nu_dot, -g, rtol=1e-9, atol=1e-12)


def test_app_e_inertia():
    ix, iy, iz = VehicleParams().inertia_kgm2
    assert_allclose([ix, iy, iz], [0.0113, 0.0117, 0.0115], atol=6e-5)


def test_restoring_vector_fossen_form():
    v = VehicleParams()
    eta = np.array([0, 0, 1.0, 0.1, 0.2, 0])  # fully immersed
    g = hydrostatics.restoring(eta, weight_n=v.weight_n, buoyancy_n=v.buoyancy_n,
                               righting_moment_nm=0.6, hull_height_m=v.hull_height_m)
    wmb = -1.2
    assert_allclose(g, [wmb * math.sin(0.2), -wmb * math.cos(0.2) * math.sin(0.1),
                        -wmb * math.cos(0.2) * math.cos(0.1), 0.6 * math.cos(0.2) * math.sin(0.1),
                        0.6 * math.sin(0.2), 0.0])


def test_floats_at_surface_with_expected_freeboard():
    plant = Plant(SimConfig(thrusters=IDEAL), initial_depth_m=0.3)
    settle(plant, [0.0] * 6, 40.0)
    v = VehicleParams()
    # W = B f: f = 30 / 31.2, so the top sticks out (1 - f) h = 5.8 mm.
    expected = -(1 - v.weight_n / v.buoyancy_n) * v.hull_height_m
    assert_allclose(plant.truth().depth_m, expected, atol=2e-4)
    assert -0.007 < plant.truth().depth_m < -0.005


def test_about_1_2_n_of_downward_thrust_holds_depth():
    plant = Plant(SimConfig(thrusters=IDEAL), initial_depth_m=0.5)
    settle(plant, [0, 0, 0, 0, 0.6, 0.6], 20.0)
    assert abs(plant.truth().depth_m - 0.5) < 1e-6
    plant2 = Plant(SimConfig(thrusters=IDEAL), initial_depth_m=0.5)
    settle(plant2, [0, 0, 0, 0, 0.5, 0.5], 5.0)
    assert plant2.truth().depth_m < 0.45  # 1.0 N is not enough: it rises


def test_no_thrust_from_propellers_out_of_water():
    plant = Plant(SimConfig(thrusters=IDEAL))  # floating at rest
    submerged = Plant(SimConfig(thrusters=IDEAL), initial_depth_m=0.5)
    # The vertical propellers sit near the top of the hull: partly out of the water at the surface.
    assert 0.0 < plant.immersion[4] < 1.0
    assert submerged.immersion == [1.0] * 6
    lifted = Plant(SimConfig(thrusters=IDEAL), initial_depth_m=-0.2)
    assert lifted.immersion == [0.0] * 6


def test_pool_bottom_stops_the_vehicle():
    config = SimConfig(thrusters=IDEAL)
    plant = Plant(config, initial_depth_m=0.5)
    settle(plant, [0, 0, 0, 0, 1.1, 1.1], 30.0)
    bottom = config.environment.pool_depth_m - config.vehicle.hull_height_m
    assert abs(plant.truth().depth_m - bottom) < 0.005
    assert abs(plant.truth().depth_rate_mps) < 1e-3


def test_max_descent_rate_matches_envelope():
    plant = Plant(SimConfig(thrusters=IDEAL), initial_depth_m=0.1)
    settle(plant, [0, 0, 0, 0, 1.1, 1.1], 2.0)
    # (2.2 - 1.2) N / 12 N s/m
    assert_allclose(plant.truth().depth_rate_mps, 1.0 / 12.0, rtol=0.01)


def test_roll_is_unactuated_but_stable():
    plant = Plant(SimConfig(thrusters=IDEAL), initial_depth_m=0.5)
    plant.state[3] = 0.2  # 11 deg roll
    settle(plant, [0, 0, 0, 0, 0.6, 0.6], 10.0)
    assert abs(plant.truth().roll_rad) < 1e-3


def test_pitch_righting_moment_and_thrust_differential():
    plant = Plant(SimConfig(thrusters=IDEAL), initial_depth_m=0.5)
    # 0.87 N of differential thrust holds about 5 deg (W zG sin(theta) = L1 dF).
    settle(plant, [0, 0, 0, 0, 0.6 - 0.435, 0.6 + 0.435], 15.0)
    assert_allclose(plant.truth().pitch_rad, math.asin(0.06 * 0.87 / 0.6), rtol=1e-3)
