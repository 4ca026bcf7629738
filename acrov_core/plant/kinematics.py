"""Fossen's kinematics of a 6-DOF marine vehicle (thesis eq. 3.2-3.5).

eta = [x, y, z, phi, theta, psi] in the earth frame (NED, z down), nu = [u, v, w, p, q, r] in
the body frame, and eta_dot = J(Theta) nu with J = blockdiag(R(Theta), T_Theta(Theta)),
R = Rz(psi) Ry(theta) Rx(phi) (zyx convention).

The matrices (:func:`R`, :func:`T_Theta`, :func:`J`, :func:`J_inv`) are the definitions;
:func:`J_entries`, :func:`euler_rates` and :func:`reduced_J_inv` are their plain-float fast
paths for the simulator's inner loop and the controllers (tests tie them to the matrices),
and :func:`quaternion_wxyz` is R as the unit quaternion a 3D view takes.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "PITCH_GUARD_RAD",
    "R",
    "T_Theta",
    "J",
    "J_inv",
    "J_entries",
    "euler_rates",
    "reduced_J_inv",
    "guarded_pitch",
    "quaternion_wxyz",
]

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


def J_entries(phi: float, theta: float, psi: float) -> tuple[float, ...]:
    """J(Theta)'s entries as plain floats: the fast path of :func:`J` (eq. 3.2-3.5).

    For the simulator's derivative, which runs tens of thousands of times per simulated
    minute: one call, no array. The pitch is guarded (:func:`guarded_pitch`) for both
    blocks, as in :func:`J_inv`; within the guard the entries are those of :func:`J`.

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch and yaw (rad).

    Returns
    -------
    tuple of float
        15 entries: R row by row, ``r11, r12, r13, r21, r22, r23, r31, r32, r33`` (eq. 3.3),
        then T_Theta's ``t12, t13, t22, t23, t32, t33`` (eq. 3.4); its other entries are
        ``t11 = 1`` and ``t21 = t31 = 0``.
    """
    cphi, sphi = math.cos(phi), math.sin(phi)
    if not -PITCH_GUARD_RAD <= theta <= PITCH_GUARD_RAD:  # two comparisons, not a call: the hot path
        theta = guarded_pitch(theta)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    tth = sth / cth  # the sine and cosine are at hand: cheaper than math.tan, equal within rounding
    return (
        cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth,
        spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi,
        -sth, cth * sphi, cth * cphi,
        sphi * tth, cphi * tth, cphi, -sphi, sphi / cth, cphi / cth,
    )


def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """Theta_dot = T_Theta(Theta) [p, q, r] in plain floats: the fast path of :func:`T_Theta` (eq. 3.4).

    For what the sensors see at every plant step (the gyro's body rates as Euler-angle rates);
    the pitch is guarded (:func:`guarded_pitch`).

    Parameters
    ----------
    phi, theta : float
        Roll and pitch (rad).
    p, q, r : float
        Body angular rates (rad/s).

    Returns
    -------
    tuple of float
        (phi_dot, theta_dot, psi_dot) (rad/s).
    """
    cphi, sphi = math.cos(phi), math.sin(phi)
    if not -PITCH_GUARD_RAD <= theta <= PITCH_GUARD_RAD:  # two comparisons, not a call: the hot path
        theta = guarded_pitch(theta)
    tth = math.tan(theta)
    return p + sphi * tth * q + cphi * tth * r, cphi * q - sphi * r, (sphi * q + cphi * r) / math.cos(theta)


def reduced_J_inv(phi: float, theta: float) -> tuple[float, float]:
    """Diagonal of the depth-pitch inverse kinematics, nu_r = J_r^-1 eta_dot_r (eq. 3.5 reduced).

    The z and theta rows of :func:`J_inv` with the horizontal rates left out, as the
    thesis' reduced model does (eq. 3.10-3.13): w = cos(phi) cos(theta) z_dot and
    q = cos(phi) theta_dot. No pitch guard is needed (nothing is divided).

    Parameters
    ----------
    phi, theta : float
        Roll and pitch (rad).

    Returns
    -------
    tuple of float
        ``(cos(phi) cos(theta), cos(phi))``, dimensionless.
    """
    cphi = math.cos(phi)
    return cphi * math.cos(theta), cphi


def quaternion_wxyz(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Scalar-first unit quaternion (w, x, y, z) of R = Rz(psi) Ry(theta) Rx(phi) (eq. 3.3).

    The product of the three elementary half-angle quaternions, body -> earth as :func:`R`.

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch and yaw (rad).
    """
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
