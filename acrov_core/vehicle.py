"""The AC-ROV: its parameters (thesis App. E, ch. 7) and its 6-DOF rigid-body dynamics.

Fossen's model (eq. 3.6-3.9) in the body frame, origin at the centre of buoyancy:

    M nu_dot + C_RB(nu) nu + D (nu - nu_c) + g(eta) = tau + tau_ext
    eta_dot = J(Theta) nu

M = diag(m, m, m, Ix, Iy, Iz) (added mass neglected, App. E), D diagonal linear damping,
C_RB optional (off by default: the vehicle is slow, the thesis neglects it), g(eta) the
restoring forces of :mod:`acrov_core.hydrostatics` with the free surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, computed_field

from . import hydrostatics
from .kinematics import J_entries

__all__ = ["VehicleParams", "DynamicsConstants", "STATE_SIZE", "state_derivative"]

#: eta (6) then nu (6).
STATE_SIZE = 12

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class VehicleParams(BaseModel):
    """Physical parameters of the AC-ROV (App. E; Table 7.1; ch. 7.3.2).

    App. E models the hull as a homogeneous box and assumes W = B = 30 N with g = 10 m/s^2;
    the experimental vehicle carries a buoy, so the net floatability W - B is -1.2 N.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    mass_kg: Positive = Field(3.0, description="Mass m [kg] (Table 7.1)")
    gravity_mps2: Positive = Field(10.0, description="Gravity g [m/s^2]; App. E uses 10")
    hull_length_m: Positive = Field(0.154, description="Box length l [m] (App. E)")
    hull_width_m: Positive = Field(0.149, description="Box width wi [m] (App. E)")
    hull_height_m: Positive = Field(0.152, description="Box height h [m] (App. E)")
    damping_surge_nspm: NonNegative = Field(14.0, description="D11 [N s/m] (App. E)")
    damping_sway_nspm: NonNegative = Field(13.0, description="D22 [N s/m] (App. E)")
    damping_heave_nspm: NonNegative = Field(12.0, description="D33 [N s/m] (App. E)")
    damping_roll_nmsprad: NonNegative = Field(0.15, description="D44 [N m s/rad] (App. E)")
    damping_pitch_nmsprad: NonNegative = Field(0.17, description="D55 [N m s/rad] (App. E)")
    damping_yaw_nmsprad: NonNegative = Field(0.18, description="D66 [N m s/rad] (App. E)")
    floatability_n: float = Field(
        -1.2,
        ge=-10.0,
        le=10.0,
        allow_inf_nan=False,
        description="Net W - B [N] when fully immersed; negative floats (ch. 7.3.2: -1.2 N with the buoy)",
    )
    righting_moment_nm: NonNegative = Field(
        0.6, description="W zG [N m], metacentric restoring moment (App. E: zG = 0.02 m, W = 30 N)"
    )
    coriolis: bool = Field(False, description="Include rigid-body Coriolis C_RB(nu) (off: the thesis neglects it)")

    @computed_field  # type: ignore[prop-decorator]
    @property
    def weight_n(self) -> float:
        """Weight W = m g [N]."""
        return self.mass_kg * self.gravity_mps2

    @computed_field  # type: ignore[prop-decorator]
    @property
    def buoyancy_n(self) -> float:
        """Buoyancy B of the fully immersed vehicle [N], B = W - floatability."""
        return self.weight_n - self.floatability_n

    @property
    def inertia_kgm2(self) -> tuple[float, float, float]:
        """(Ix, Iy, Iz) of the homogeneous box [kg m^2] (App. E)."""
        m, l, w, h = self.mass_kg, self.hull_length_m, self.hull_width_m, self.hull_height_m
        return (m * (w * w + h * h) / 12.0, m * (l * l + h * h) / 12.0, m * (w * w + l * l) / 12.0)

    @property
    def mass_diag(self) -> tuple[float, ...]:
        """Diagonal of M [kg, kg, kg, kg m^2, kg m^2, kg m^2]."""
        return (self.mass_kg, self.mass_kg, self.mass_kg, *self.inertia_kgm2)

    @property
    def damping_diag(self) -> tuple[float, ...]:
        """Diagonal of D (linear damping, App. E)."""
        return (
            self.damping_surge_nspm,
            self.damping_sway_nspm,
            self.damping_heave_nspm,
            self.damping_roll_nmsprad,
            self.damping_pitch_nmsprad,
            self.damping_yaw_nmsprad,
        )

    def with_changes(self, **changes: object) -> "VehicleParams":
        """A validated copy with some fields changed (the model is frozen)."""
        return VehicleParams.model_validate({**self.model_dump(exclude={"weight_n", "buoyancy_n"}), **changes})


@dataclass(slots=True)
class DynamicsConstants:
    """Plain floats the integrator reads in its inner loop (no pydantic access there).

    ``buoyancy`` and ``current_earth`` are mutable: events change them during a run.
    """

    mass: tuple[float, ...]
    damping: tuple[float, ...]
    weight: float
    buoyancy: float
    righting_moment: float
    hull_height: float
    coriolis: bool
    pool_depth: float
    bottom_stiffness: float
    bottom_damping: float
    current_earth: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def build(
        cls,
        vehicle: VehicleParams,
        *,
        pool_depth_m: float,
        bottom_stiffness_npm: float,
        bottom_damping_nspm: float,
        current_earth_mps: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> "DynamicsConstants":
        cx, cy, cz = current_earth_mps  # a fresh tuple of three, whatever sequence the caller gave
        return cls(
            mass=vehicle.mass_diag,
            damping=vehicle.damping_diag,
            weight=vehicle.weight_n,
            buoyancy=vehicle.buoyancy_n,
            righting_moment=vehicle.righting_moment_nm,
            hull_height=vehicle.hull_height_m,
            coriolis=vehicle.coriolis,
            pool_depth=pool_depth_m,
            bottom_stiffness=bottom_stiffness_npm,
            bottom_damping=bottom_damping_nspm,
            current_earth=(cx, cy, cz),
        )


def state_derivative(
    state: list[float],
    tau_body: list[float],
    force_earth: tuple[float, float, float],
    params: "DynamicsConstants",
) -> list[float]:
    """d/dt [eta, nu] of Fossen's model (eq. 3.6-3.9), in plain floats for speed.

    Parameters
    ----------
    state : list of float
        [x, y, z, phi, theta, psi, u, v, w, p, q, r] (m, rad, m/s, rad/s); z is the depth of
        the centre of buoyancy.
    tau_body : list of float
        Thruster forces and moments in the body frame [N, N m] (6).
    force_earth : tuple of float
        External force in the earth frame at the origin [N] (impacts, bottom contact).
    params : DynamicsConstants
        Plain-float constants of the vehicle and its environment.
    """
    _, _, z, phi, theta, psi, u, v, w, p, q, r = state
    # J(Theta) as plain floats (eq. 3.2-3.5), pitch guarded: R body -> earth, T_Theta for the Euler rates.
    r11, r12, r13, r21, r22, r23, r31, r32, r33, th12, th13, th22, th23, th32, th33 = J_entries(phi, theta, psi)
    fx, fy, fz = force_earth
    fz += hydrostatics.bottom_contact_force(
        z + 0.5 * params.hull_height, r31 * u + r32 * v + r33 * w, params.pool_depth, params.bottom_stiffness, params.bottom_damping
    )
    # Earth-frame vectors into the body frame with R^T.
    fbx = r11 * fx + r21 * fy + r31 * fz
    fby = r12 * fx + r22 * fy + r32 * fz
    fbz = r13 * fx + r23 * fy + r33 * fz
    cx, cy, cz = params.current_earth
    ur = u - (r11 * cx + r21 * cy + r31 * cz)
    vr = v - (r12 * cx + r22 * cy + r32 * cz)
    wr = w - (r13 * cx + r23 * cy + r33 * cz)
    # Restoring forces with the free surface (hydrostatics.restoring): the net weight acts along
    # the earth's z, so its body components are R's third row (sin(theta) = -r31, cos(theta) sin(phi) = r32, ...).
    wmb = params.weight - params.buoyancy * hydrostatics.hull_immersion(z, params.hull_height)
    wzg = params.righting_moment
    g1 = -wmb * r31
    g2 = -wmb * r32
    g3 = -wmb * r33
    g4 = wzg * r32
    g5 = -wzg * r31
    m1, m2, m3, m4, m5, m6 = params.mass
    d1, d2, d3, d4, d5, d6 = params.damping
    t1, t2, t3, t4, t5, t6 = tau_body
    if params.coriolis:
        m = m1
        ix, iy, iz = m4, m5, m6
        c1, c2, c3 = m * (q * w - r * v), m * (r * u - p * w), m * (p * v - q * u)
        c4, c5, c6 = (iz - iy) * q * r, (ix - iz) * r * p, (iy - ix) * p * q
    else:
        c1 = c2 = c3 = c4 = c5 = c6 = 0.0
    return [
        r11 * u + r12 * v + r13 * w,
        r21 * u + r22 * v + r23 * w,
        r31 * u + r32 * v + r33 * w,
        p + th12 * q + th13 * r,
        th22 * q + th23 * r,
        th32 * q + th33 * r,
        (t1 + fbx - c1 - d1 * ur - g1) / m1,
        (t2 + fby - c2 - d2 * vr - g2) / m2,
        (t3 + fbz - c3 - d3 * wr - g3) / m3,
        (t4 - c4 - d4 * p - g4) / m4,
        (t5 - c5 - d5 * q - g5) / m5,
        (t6 - c6 - d6 * r) / m6,
    ]
