"""Fossen's kinematics of a 6-DOF marine vehicle (thesis eq. 3.2-3.5).

eta = [x, y, z, phi, theta, psi] in the earth frame (NED, z down), nu = [u, v, w, p, q, r] in
the body frame, and eta_dot = J(Theta) nu with J = blockdiag(R(Theta), T_Theta(Theta)),
R = Rz(psi) Ry(theta) Rx(phi) (zyx convention).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PITCH_GUARD_RAD", "R", "T_Theta", "J", "J_inv", "guarded_pitch"]

#: T_Theta is singular at theta = +-90 deg; pitch is clamped this far from it (rad).
PITCH_GUARD_RAD = math.radians(89.0)


def guarded_pitch(theta: float) -> float:
    """Pitch clamped to +-PITCH_GUARD_RAD so that T_Theta stays invertible (rad)."""
    return max(-PITCH_GUARD_RAD, min(PITCH_GUARD_RAD, theta))


def R(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation body -> earth, R = Rz(psi) Ry(theta) Rx(phi) (eq. 3.3).

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch and yaw (rad).
    """
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def T_Theta(phi: float, theta: float) -> np.ndarray:
    """Euler-angle rate transform, Theta_dot = T_Theta [p, q, r] (eq. 3.4).

    The pitch is guarded (see :func:`guarded_pitch`) so the result is always finite.
    """
    theta = guarded_pitch(theta)
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    return np.array(
        [
            [1.0, sphi * tth, cphi * tth],
            [0.0, cphi, -sphi],
            [0.0, sphi / cth, cphi / cth],
        ]
    )


def J(phi: float, theta: float, psi: float) -> np.ndarray:
    """Fossen's 6x6 kinematic transform J(Theta) = blockdiag(R, T_Theta) (eq. 3.2-3.5).

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch and yaw (rad). Pitch is guarded near +-90 deg.

    Returns
    -------
    numpy.ndarray
        (6, 6) matrix mapping nu (body) to eta_dot (earth).
    """
    out = np.zeros((6, 6))
    out[:3, :3] = R(phi, theta, psi)
    out[3:, 3:] = T_Theta(phi, theta)
    return out


def J_inv(phi: float, theta: float, psi: float) -> np.ndarray:
    """Inverse of :func:`J`: R^T on the linear block, T_Theta^-1 on the angular one."""
    theta = guarded_pitch(theta)
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    out = np.zeros((6, 6))
    out[:3, :3] = R(phi, theta, psi).T
    out[3:, 3:] = np.array(
        [
            [1.0, 0.0, -sth],
            [0.0, cphi, cth * sphi],
            [0.0, -sphi, cth * cphi],
        ]
    )
    return out
