"""Restoring forces, floatability, the free surface and the pool bottom (App. E, ch. 7.3.2).

Fossen's restoring vector with the origin at the centre of buoyancy (CB) and the centre of
gravity at (0, 0, zG) (App. E):

    g(eta) = [(W - B) s(theta), -(W - B) c(theta) s(phi), -(W - B) c(theta) c(phi),
              W zG c(theta) s(phi), W zG s(theta), 0]

The free surface: the part of the hull above the water gives no buoyancy, so B scales
with the immersed fraction of the hull's height (tilt neglected: the vehicle stays within
about 10 deg), and the vehicle floats with the freeboard where W = B f. Propellers that are
out of the water give no thrust and partly immersed ones give proportionally less.

Depth convention: the reported depth is that of the top of the hull,
0 at the surface and positive down; the model's z (CB, hull centre) is depth + h/2.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "hull_immersion",
    "immersion_fraction",
    "restoring",
    "top_depth",
    "cb_depth",
    "floating_depth",
    "bottom_contact_force",
]


def hull_immersion(z_cb_m: float, hull_height_m: float) -> float:
    """Fraction of the hull's height below the surface, in [0, 1].

    Parameters
    ----------
    z_cb_m : float
        Depth of the centre of buoyancy (hull centre) [m].
    hull_height_m : float
        Hull height h [m].
    """
    f = (z_cb_m + 0.5 * hull_height_m) / hull_height_m
    return 0.0 if f <= 0.0 else (1.0 if f >= 1.0 else f)


def immersion_fraction(centre_depth_m: float, size_m: float) -> float:
    """Immersed fraction of a body of vertical size ``size_m`` centred at ``centre_depth_m`` [m]."""
    f = (centre_depth_m + 0.5 * size_m) / size_m
    return 0.0 if f <= 0.0 else (1.0 if f >= 1.0 else f)


def top_depth(z_cb_m: float, hull_height_m: float) -> float:
    """Depth of the top of the hull [m] (the reported depth) from the CB depth."""
    return z_cb_m - 0.5 * hull_height_m


def cb_depth(depth_m: float, hull_height_m: float) -> float:
    """CB depth z [m] from the reported depth (top of the hull)."""
    return depth_m + 0.5 * hull_height_m


def floating_depth(weight_n: float, buoyancy_n: float, hull_height_m: float) -> float:
    """Reported depth (top of hull) at which a floating vehicle is at rest [m].

    Negative: the top sticks out of the water. Returns the fully-immersed value 0.0 for a
    vehicle that is not positively buoyant (it sinks).
    """
    if buoyancy_n <= weight_n:
        return 0.0
    f = weight_n / buoyancy_n
    return -(1.0 - f) * hull_height_m


def restoring(eta: np.ndarray, *, weight_n: float, buoyancy_n: float, righting_moment_nm: float,
              hull_height_m: float) -> np.ndarray:
    """Restoring vector g(eta) with the free surface (App. E, Fossen form) [N, N m].

    Parameters
    ----------
    eta : array_like
        [x, y, z, phi, theta, psi] with z the CB depth (m, rad).
    weight_n, buoyancy_n : float
        W and the fully immersed B [N].
    righting_moment_nm : float
        W zG [N m].
    hull_height_m : float
        Hull height [m], for the free surface.
    """
    _, _, z, phi, theta, _ = eta
    wmb = weight_n - buoyancy_n * hull_immersion(z, hull_height_m)
    cth, sth, cphi, sphi = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    return np.array(
        [wmb * sth, -wmb * cth * sphi, -wmb * cth * cphi, righting_moment_nm * cth * sphi,
         righting_moment_nm * sth, 0.0]
    )


def bottom_contact_force(bottom_of_hull_m: float, heave_rate_mps: float, pool_depth_m: float,
                         stiffness_npm: float, damping_nspm: float) -> float:
    """Upward (negative z) contact force of the pool bottom on the hull [N].

    A spring-damper that acts only while the hull's bottom is below the pool bottom and
    never pulls the hull down (contact cannot stick).
    """
    penetration = bottom_of_hull_m - pool_depth_m
    if penetration <= 0.0:
        return 0.0
    push = stiffness_npm * penetration + damping_nspm * heave_rate_mps
    return -push if push > 0.0 else 0.0
