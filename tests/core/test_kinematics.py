import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from acrov_core.kinematics import PITCH_GUARD_RAD, J, J_inv, R, T_Theta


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
