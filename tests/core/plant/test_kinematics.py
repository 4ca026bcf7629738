import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from acrov_core.plant.kinematics import (
    PITCH_GUARD_RAD,
    J,
    J_entries,
    J_inv,
    R,
    T_Theta,
    euler_rates,
    quaternion_wxyz,
    reduced_J_inv,
)

ANGLE = st.floats(-math.pi, math.pi)
#: Pitch within the guard, where J is exact.
PITCH = st.floats(-PITCH_GUARD_RAD, PITCH_GUARD_RAD)


@pytest.mark.parametrize("angles", [(0.0, 0.0, 0.0), (0.1, -0.2, 0.3), (1.0, 0.5, -2.0), (-0.4, 1.2, 3.0)])
def test_rotation_is_orthonormal(angles):
    rot = R(*angles)
    assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)


@pytest.mark.parametrize(
    ("angles", "body", "earth"),
    [
        # Pure yaw of 90 deg: body x points east.
        ((0.0, 0.0, math.pi / 2), [1, 0, 0], [0, 1, 0]),
        # Nose-up pitch of 90 deg: body x points up (-z in NED).
        ((0.0, math.pi / 2, 0.0), [1, 0, 0], [0, 0, -1]),
        # Roll of 90 deg to starboard: body y points down.
        ((math.pi / 2, 0.0, 0.0), [0, 1, 0], [0, 0, 1]),
    ],
)
def test_rotation_known_values(angles, body, earth):
    assert_allclose(R(*angles) @ np.array(body, float), earth, atol=1e-12)


def test_rotation_is_zyx_composition():
    phi, theta, psi = 0.3, -0.2, 1.1
    rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
    ry = np.array([[math.cos(theta), 0, math.sin(theta)], [0, 1, 0], [-math.sin(theta), 0, math.cos(theta)]])
    rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    assert_allclose(R(phi, theta, psi), rz @ ry @ rx, atol=1e-12)


def test_J_is_block_diagonal_and_inverts():
    angles = (0.2, 0.4, -0.7)
    j = J(*angles)
    assert_allclose(j[:3, 3:], 0.0)
    assert_allclose(j[3:, :3], 0.0)
    assert_allclose(j @ J_inv(*angles), np.eye(6), atol=1e-12)


def test_T_Theta_maps_pitch_rate_at_level():
    assert_allclose(T_Theta(0.0, 0.0) @ [0.0, 0.3, 0.0], [0.0, 0.3, 0.0])


@pytest.mark.parametrize("theta", [math.pi / 2, -math.pi / 2, 1.5707963, 10.0])
def test_singularity_guard_keeps_J_finite(theta):
    j = J(0.1, theta, 0.2)
    assert np.all(np.isfinite(j))
    # The guard clamps to 89 deg: same as asking for it directly.
    assert_allclose(T_Theta(0.1, theta), T_Theta(0.1, math.copysign(PITCH_GUARD_RAD, theta)))


def _J_from_entries(entries: tuple[float, ...]) -> np.ndarray:
    r11, r12, r13, r21, r22, r23, r31, r32, r33, t12, t13, t22, t23, t32, t33 = entries
    out = np.zeros((6, 6))
    out[:3, :3] = [[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]]
    out[3:, 3:] = [[1.0, t12, t13], [0.0, t22, t23], [0.0, t32, t33]]
    return out


@given(ANGLE, PITCH, ANGLE)
def test_J_entries_are_J(phi, theta, psi):
    assert_allclose(_J_from_entries(J_entries(phi, theta, psi)), J(phi, theta, psi), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("theta", [math.pi / 2, -math.pi / 2, 10.0])
def test_J_entries_guard_pitch_in_both_blocks(theta):
    assert J_entries(0.1, theta, 0.2) == J_entries(0.1, math.copysign(PITCH_GUARD_RAD, theta), 0.2)


@given(ANGLE, st.floats(-2.0, 2.0), st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
def test_euler_rates_are_T_Theta_omega(phi, theta, omega):
    """Whatever the pitch: beyond the guard both use the guarded one."""
    assert_allclose(euler_rates(phi, theta, *omega), T_Theta(phi, theta) @ np.array(omega), rtol=1e-9, atol=1e-12)


@given(ANGLE, PITCH)
def test_reduced_J_inv_is_the_depth_and_pitch_diagonal_of_J_inv(phi, theta):
    j_inv = J_inv(phi, theta, 0.0)
    assert_allclose(reduced_J_inv(phi, theta), (j_inv[2, 2], j_inv[4, 4]), rtol=1e-12, atol=1e-12)


@given(ANGLE, ANGLE, ANGLE)
def test_quaternion_wxyz_is_R(phi, theta, psi):
    w, x, y, z = quaternion_wxyz(phi, theta, psi)
    assert_allclose(w * w + x * x + y * y + z * z, 1.0, rtol=1e-12)
    # The rotation matrix of a unit quaternion (scalar first).
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    assert_allclose(rot, R(phi, theta, psi), atol=1e-12)
