"""The reduced depth-pitch model (eq. 3.10-3.13): parameters, equilibrium and steady state."""

from __future__ import annotations

import math

import numpy as np
from numpy.testing import assert_allclose

from acrov_core.plant.reduced_model import ReducedModel
from acrov_core.plant.vehicle import VehicleParams
from acrov_core.plant.vertical_pair import VerticalPair

MODEL = ReducedModel.from_vehicle(VehicleParams())
PAIR = VerticalPair(l1_m=0.06, limit_n=1.1)
D5 = math.radians(5.0)


def test_parameters_are_app_e():
    iy = 3.0 * (0.154 ** 2 + 0.152 ** 2) / 12.0  # homogeneous box, 0.0117 kg m^2
    assert_allclose([MODEL.mass_kg, MODEL.inertia_kgm2, MODEL.damping_heave_nspm, MODEL.damping_pitch_nmsprad,
                     MODEL.floatability_n, MODEL.righting_moment_nm], [3.0, iy, 12.0, 0.17, -1.2, 0.6])
    heavier = ReducedModel.from_vehicle(VehicleParams(), added_mass_kg=2.0, added_inertia_kgm2=0.001)
    assert_allclose([heavier.mass_kg, heavier.inertia_kgm2], [5.0, iy + 0.001])


def test_holding_depth_takes_the_floatability():
    # Ch. 7.3.2: the buoy makes W - B = -1.2 N, so about 1.2 N of downward thrust holds the depth,
    # 0.6 N on each vertical thruster; scenario 2's +0.2 N of buoyancy makes it 1.4 N.
    assert_allclose(MODEL.heave_force_n(0.0, 0.0), 1.2)
    assert_allclose(MODEL.hold_force_n, 1.2)
    assert_allclose(PAIR.split(MODEL.hold_force_n, 0.0), (0.6, 0.6))
    buoyant = ReducedModel.from_vehicle(VehicleParams(floatability_n=-1.4))
    assert_allclose(buoyant.hold_force_n, 1.4)
    assert_allclose(MODEL.steady_heave_rate_mps(MODEL.hold_force_n), 0.0, atol=1e-15)


def test_holding_five_degrees_of_pitch_nears_the_rear_thrusters_limit():
    # W zG sin(5 deg) = 0.052 N m, 0.87 N of differential thrust at L1 = 0.06 m: on top of
    # the 1.2 N that holds depth the rear thruster gives about 1.04 N of its 1.1 N.
    moment = MODEL.pitch_moment_nm(D5, 0.0, 0.0)
    assert_allclose(moment, 0.0523, rtol=1e-3)
    assert_allclose(moment / PAIR.l1_m, 0.872, rtol=1e-3)
    f_front, f_rear = PAIR.split(MODEL.hold_force_n, moment)
    assert_allclose([f_front, f_rear], [0.164, 1.036], atol=1e-3)
    assert_allclose(MODEL.steady_pitch_rad(moment), D5)


def test_steady_envelope():
    # Full thrust down (2.2 N) against the 1.2 N of floatability: (2.2 - 1.2) / 12 = 8.3 cm/s.
    assert_allclose(MODEL.steady_heave_rate_mps(2.2), 1.0 / 12.0)
    assert_allclose(MODEL.steady_heave_rate_mps(-2.2), -3.4 / 12.0)
    # With the depth held, 0.06 N m is left for pitch: asin(0.06 / 0.6) = 5.74 deg.
    assert_allclose(math.degrees(MODEL.steady_pitch_rad(PAIR.pitch_room_nm(MODEL.hold_force_n))), 5.739, atol=1e-3)
    assert MODEL.steady_pitch_rad(1.0) == math.pi / 2


def test_inverse_dynamics_on_arrays_matches_scalars():
    rate, acc = np.array([0.0, 0.05, -0.1]), np.array([0.0, 0.01, 0.02])
    pitch, pitch_rate, pitch_acc = np.array([0.0, D5, -D5]), np.array([0.0, 0.01, 0.0]), np.array([0.0, 0.0, 0.1])
    assert_allclose(MODEL.heave_force_n(rate, acc), [MODEL.heave_force_n(float(r), float(a)) for r, a in zip(rate, acc)])
    assert_allclose(MODEL.pitch_moment_nm(pitch, pitch_rate, pitch_acc),
                    [MODEL.pitch_moment_nm(float(p), float(q), float(a)) for p, q, a in zip(pitch, pitch_rate, pitch_acc)],
                    rtol=1e-15)
    assert_allclose(MODEL.heave_force_n(0.05, 0.01), 3.0 * 0.01 + 12.0 * 0.05 + 1.2)


def test_linear_plants_are_the_models_denominators():
    assert MODEL.heave_denominator == (3.0, 12.0, 0.0)
    assert MODEL.pitch_denominator == (MODEL.inertia_kgm2, 0.17, 0.6)
