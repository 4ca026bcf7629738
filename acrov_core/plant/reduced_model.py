"""The reduced depth-pitch model of the AC-ROV (eq. 3.10-3.13), roll 0.

Heave and pitch decoupled from the other degrees of freedom, in the earth frame (eq. 3.13)
with the roll at zero:

    Mz z_dd + Dz z_d - (W - B) = tau_z
    Mtheta theta_dd + Dtheta theta_d + W zG sin(theta) = tau_theta

z the depth (positive down) [m], theta the pitch (positive nose-up) [rad], tau_z the heave
force (positive down) [N] and tau_theta the pitch moment [N m]. W - B is the floatability:
negative when the vehicle floats (ch. 7.3.2: -1.2 N with the buoy), so holding a depth takes
``-(W - B)`` of downward thrust; W zG is the righting moment (App. E: 0.6 N m). At theta = 0
the body and earth frames agree, so the linearisation is the same in both (eq. 3.10-3.12).

:class:`ReducedModel` is the one copy of these equations: the wrench a plan needs (its
feasibility), the steady envelope (rates and pitch the thrusters allow) and the linear
plants of the stability margins all come from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeVar

import numpy as np

if TYPE_CHECKING:
    from .vehicle import VehicleParams

__all__ = ["ReducedModel"]

#: A float, or a numpy array handled elementwise.
FloatOrArray = TypeVar("FloatOrArray", float, np.ndarray)


def _sin(x: FloatOrArray) -> FloatOrArray:
    """sin(x): math.sin for a float (a scalar caller's exact value), numpy for an array."""
    if isinstance(x, np.ndarray):
        return np.sin(x)  # type: ignore[no-any-return]  # numpy's stubs type sin of an array as Any
    return math.sin(x)


@dataclass(frozen=True, slots=True)
class ReducedModel:
    """The 2-DOF heave-pitch model of eq. 3.13 (roll 0), SI units.

    Parameters
    ----------
    mass_kg : float
        Mz, the mass in heave including any added mass [kg].
    inertia_kgm2 : float
        Mtheta, the pitch inertia including any added inertia [kg m^2].
    damping_heave_nspm : float
        Dz, linear heave damping [N s/m].
    damping_pitch_nmsprad : float
        Dtheta, linear pitch damping [N m s/rad].
    floatability_n : float
        W - B [N]; negative floats.
    righting_moment_nm : float
        W zG [N m], the metacentric restoring moment.
    quadratic_damping_heave_ns2pm2 : float
        D_n33, the quadratic heave damping [N s^2/m^2]: not in the linear model (the
        margins, the feasibility's wrench), only in the steady rate a force settles to.
    """

    mass_kg: float
    inertia_kgm2: float
    damping_heave_nspm: float
    damping_pitch_nmsprad: float
    floatability_n: float
    righting_moment_nm: float
    quadratic_damping_heave_ns2pm2: float = 0.0

    @classmethod
    def from_vehicle(cls, vehicle: VehicleParams, *, added_mass_kg: float = 0.0,
                     added_inertia_kgm2: float = 0.0) -> "ReducedModel":
        """The model of a vehicle: Mz = m + A33, Mtheta = Iy + A55, Dz = D33, Dtheta = D55 (App. E).

        App. E neglects the added mass (its A33 = A55 = 0); the vehicle's own added mass is
        included, and ``added_mass_kg`` and ``added_inertia_kgm2`` add more (a box of the
        AC-ROV's size has about 2 kg in heave). The quadratic damping D_n is not in this
        linear model: it is the plant's, not the linear design's; its heave term is kept for
        :meth:`steady_heave_rate_mps` only.
        """
        return cls(
            mass_kg=vehicle.mass_kg + vehicle.added_mass_heave_kg + added_mass_kg,
            inertia_kgm2=vehicle.inertia_kgm2[1] + vehicle.added_inertia_pitch_kgm2 + added_inertia_kgm2,
            damping_heave_nspm=vehicle.damping_heave_nspm,
            damping_pitch_nmsprad=vehicle.damping_pitch_nmsprad,
            floatability_n=vehicle.floatability_n,
            righting_moment_nm=vehicle.righting_moment_nm,
            quadratic_damping_heave_ns2pm2=vehicle.quadratic_damping_heave_ns2pm2,
        )

    # --- the wrench a motion needs (inverse dynamics) --------------------------------
    def heave_force_n(self, depth_rate_mps: FloatOrArray, depth_acc_mps2: FloatOrArray) -> FloatOrArray:
        """tau_z = Mz z_dd + Dz z_d - (W - B) [N] (eq. 3.13), for floats or arrays."""
        return self.mass_kg * depth_acc_mps2 + self.damping_heave_nspm * depth_rate_mps - self.floatability_n

    def pitch_moment_nm(self, pitch_rad: FloatOrArray, pitch_rate_radps: FloatOrArray,
                        pitch_acc_radps2: FloatOrArray) -> FloatOrArray:
        """tau_theta = Mtheta theta_dd + Dtheta theta_d + W zG sin(theta) [N m] (eq. 3.13), for floats or arrays."""
        return (self.inertia_kgm2 * pitch_acc_radps2 + self.damping_pitch_nmsprad * pitch_rate_radps
                + self.righting_moment_nm * _sin(pitch_rad))

    # --- equilibrium and steady state --------------------------------------------------
    @property
    def hold_force_n(self) -> float:
        """The heave force that holds a depth at rest, -(W - B) [N] (positive down: the vehicle floats)."""
        return -self.floatability_n

    @property
    def damped_heave(self) -> bool:
        """Whether a constant heave force settles to a rate (some linear or quadratic heave damping)."""
        return self.damping_heave_nspm > 0 or self.quadratic_damping_heave_ns2pm2 > 0

    def steady_heave_rate_mps(self, tau_z: float) -> float:
        """The depth rate w a constant heave force settles to [m/s]: Dz w + D_n33 w |w| = tau_z + (W - B).

        Positive descends; (tau_z + (W - B)) / Dz without quadratic damping. Written
        2 F / (Dz + sqrt(Dz^2 + 4 D_n33 |F|)), the root of the quadratic that does not cancel
        (exact when D_n33 = 0). Needs :attr:`damped_heave` (without damping no rate is steady).
        """
        force = tau_z + self.floatability_n
        quadratic = self.quadratic_damping_heave_ns2pm2
        if quadratic == 0.0:
            return force / self.damping_heave_nspm
        linear = self.damping_heave_nspm
        return 2.0 * force / (linear + math.sqrt(linear * linear + 4.0 * quadratic * abs(force)))

    def steady_pitch_rad(self, tau_theta: float) -> float:
        """The largest |pitch| a constant pitch moment of magnitude ``tau_theta`` [N m] holds [rad].

        ``asin(|tau_theta| / (W zG))``, and pi/2 when the moment outweighs the righting
        moment (or W zG = 0): every pitch is then reachable.
        """
        wzg = self.righting_moment_nm
        ratio = abs(tau_theta) / wzg if wzg > 0 else 1.0
        return math.asin(min(1.0, ratio))

    # --- linear plants (theta = 0) ---------------------------------------------------
    @property
    def heave_denominator(self) -> tuple[float, float, float]:
        """Coefficients of ``Mz s^2 + Dz s``: depth over heave force is ``1 / (Mz s^2 + Dz s)``."""
        return (self.mass_kg, self.damping_heave_nspm, 0.0)

    @property
    def pitch_denominator(self) -> tuple[float, float, float]:
        """Coefficients of ``Mtheta s^2 + Dtheta s + W zG``: pitch over moment, sin(theta) ~ theta."""
        return (self.inertia_kgm2, self.damping_pitch_nmsprad, self.righting_moment_nm)
