"""The AC-ROV: its parameters (thesis App. E, ch. 7) and its 6-DOF rigid-body dynamics.

Fossen's model (eq. 3.6-3.9) in the body frame, origin at the centre of buoyancy:

    M nu_dot + C(nu) nu + D(nu_r) nu_r + g(eta) = tau + tau_ext,   nu_r = nu - nu_c
    eta_dot = J(Theta) nu

- M = M_RB + M_A (eq. 3.6: "inertia including added mass"): M_RB = diag(m, m, m, Ix, Iy,
  Iz) of App. E's homogeneous box, M_A = diag(A_u, A_v, A_w, A_p, A_q, A_r) a diagonal
  added mass (the added-mass term (m - X_udot) of eq. 3.21, per axis). App. E neglects M_A:
  it defaults to 0. The added mass enters the inertia only; the weight and the hydrostatics
  use the rigid-body mass m.
- D(nu_r) = D_l + D_n |nu_r| per axis (Fossen's linear plus quadratic damping,
  D(nu) = D + D_n(nu), the X_u u + X_u|u| u|u| of eq. 3.21 per axis). App. E gives D_l;
  D_n defaults to 0. The linear velocities are relative to the current, the angular rates
  absolute.
- C(nu) = C_RB(nu) + C_A(nu), optional (off by default: the vehicle is slow, the thesis
  neglects it, ch. 3.3), for a diagonal M (origin at the centre of buoyancy, zG neglected).
- g(eta) the restoring forces of :mod:`acrov_core.plant.hydrostatics` with the free surface.
- tau_ext: an earth-frame force at the origin (bottom contact, central impacts) plus point
  loads, earth-frame forces applied at a body-frame lever arm r, whose moment is r x R^T F.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Sequence

from pydantic import BaseModel, ConfigDict, Field, computed_field

from acrov_core.plant import hydrostatics
from .kinematics import J_entries

__all__ = ["VehicleParams", "DynamicsConstants", "PointLoad", "STATE_SIZE", "state_derivative"]

#: eta (6) then nu (6).
STATE_SIZE = 12

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]

#: An earth-frame force [N] (north, east, down) and its point of application, a body-frame
#: lever arm from the centre of buoyancy [m].
PointLoad = tuple[tuple[float, float, float], tuple[float, float, float]]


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
    quadratic_damping_surge_ns2pm2: NonNegative = Field(
        0.0, description="Quadratic surge damping D_n11 [N s^2/m^2]: force D_n11 |u_r| u_r (0: App. E)")
    quadratic_damping_sway_ns2pm2: NonNegative = Field(0.0, description="Quadratic sway damping D_n22 [N s^2/m^2]")
    quadratic_damping_heave_ns2pm2: NonNegative = Field(0.0, description="Quadratic heave damping D_n33 [N s^2/m^2]")
    quadratic_damping_roll_nms2prad2: NonNegative = Field(
        0.0, description="Quadratic roll damping D_n44 [N m s^2/rad^2]")
    quadratic_damping_pitch_nms2prad2: NonNegative = Field(
        0.0, description="Quadratic pitch damping D_n55 [N m s^2/rad^2]")
    quadratic_damping_yaw_nms2prad2: NonNegative = Field(0.0, description="Quadratic yaw damping D_n66 [N m s^2/rad^2]")
    added_mass_surge_kg: NonNegative = Field(0.0, description="Added mass A11 = -X_udot [kg] (0: App. E neglects it)")
    added_mass_sway_kg: NonNegative = Field(0.0, description="Added mass A22 = -Y_vdot [kg]")
    added_mass_heave_kg: NonNegative = Field(0.0, description="Added mass A33 = -Z_wdot [kg]")
    added_inertia_roll_kgm2: NonNegative = Field(0.0, description="Added inertia A44 = -K_pdot [kg m^2]")
    added_inertia_pitch_kgm2: NonNegative = Field(0.0, description="Added inertia A55 = -M_qdot [kg m^2]")
    added_inertia_yaw_kgm2: NonNegative = Field(0.0, description="Added inertia A66 = -N_rdot [kg m^2]")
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
    inertia_roll_kgm2: float | None = Field(None, gt=0, le=100, allow_inf_nan=False,
                                            description="Ix [kg m^2] when measured (None: App. E's homogeneous box)")
    inertia_pitch_kgm2: float | None = Field(None, gt=0, le=100, allow_inf_nan=False,
                                             description="Iy [kg m^2] when measured (None: the homogeneous box)")
    inertia_yaw_kgm2: float | None = Field(None, gt=0, le=100, allow_inf_nan=False,
                                           description="Iz [kg m^2] when measured (None: the homogeneous box)")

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
        """(Ix, Iy, Iz) [kg m^2]: those given (``inertia_*_kgm2``), else the homogeneous box's (App. E)."""
        m, l, w, h = self.mass_kg, self.hull_length_m, self.hull_width_m, self.hull_height_m
        box = (m * (w * w + h * h) / 12.0, m * (l * l + h * h) / 12.0, m * (w * w + l * l) / 12.0)
        given = (self.inertia_roll_kgm2, self.inertia_pitch_kgm2, self.inertia_yaw_kgm2)
        if given == (None, None, None):
            return box
        return (given[0] or box[0], given[1] or box[1], given[2] or box[2])

    @property
    def mass_diag(self) -> tuple[float, ...]:
        """Diagonal of the rigid-body M_RB [kg, kg, kg, kg m^2, kg m^2, kg m^2] (App. E)."""
        return (self.mass_kg, self.mass_kg, self.mass_kg, *self.inertia_kgm2)

    @property
    def added_mass_diag(self) -> tuple[float, ...]:
        """Diagonal of the added mass M_A [kg, kg, kg, kg m^2, kg m^2, kg m^2]."""
        return (
            self.added_mass_surge_kg,
            self.added_mass_sway_kg,
            self.added_mass_heave_kg,
            self.added_inertia_roll_kgm2,
            self.added_inertia_pitch_kgm2,
            self.added_inertia_yaw_kgm2,
        )

    @property
    def total_mass_diag(self) -> tuple[float, ...]:
        """Diagonal of M = M_RB + M_A (eq. 3.6), what the accelerations divide by."""
        return tuple(m + a for m, a in zip(self.mass_diag, self.added_mass_diag))

    @property
    def quadratic_damping_diag(self) -> tuple[float, ...]:
        """Diagonal of D_n [N s^2/m^2 x3, N m s^2/rad^2 x3] (quadratic damping, 0 in App. E)."""
        return (
            self.quadratic_damping_surge_ns2pm2,
            self.quadratic_damping_sway_ns2pm2,
            self.quadratic_damping_heave_ns2pm2,
            self.quadratic_damping_roll_nms2prad2,
            self.quadratic_damping_pitch_nms2prad2,
            self.quadratic_damping_yaw_nms2prad2,
        )

    @property
    def damping_diag(self) -> tuple[float, ...]:
        """Diagonal of D_l (linear damping, App. E)."""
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
    ``mass`` is the diagonal of M = M_RB + M_A (what the accelerations divide by);
    ``quadratic`` and ``added_mass`` say whether D_n and M_A are non-zero, so that App. E's
    plant does no extra work per step.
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
    quadratic_damping: tuple[float, ...] = (0.0,) * 6
    quadratic: bool = False
    added_mass: bool = False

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
        quadratic = vehicle.quadratic_damping_diag
        return cls(
            mass=vehicle.total_mass_diag,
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
            quadratic_damping=quadratic,
            quadratic=any(d > 0.0 for d in quadratic),
            added_mass=any(a > 0.0 for a in vehicle.added_mass_diag),
        )


def state_derivative(
    state: list[float],
    tau_body: list[float],
    force_earth: tuple[float, float, float],
    params: "DynamicsConstants",
    point_loads: Sequence[PointLoad] = (),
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
    point_loads : sequence of PointLoad
        Forces whose *moment* about the origin is added: each (F_earth [N], r_body [m]) adds
        r x R^T F [N m]. Their force must already be in ``force_earth`` (it acts at the origin
        as at any other point of the rigid body).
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
    if params.quadratic:
        # D(nu_r) = D_l + D_n |nu_r| (eq. 3.21 per axis): the damping coefficient grows with the speed.
        n1, n2, n3, n4, n5, n6 = params.quadratic_damping
        d1, d2, d3 = d1 + n1 * abs(ur), d2 + n2 * abs(vr), d3 + n3 * abs(wr)
        d4, d5, d6 = d4 + n4 * abs(p), d5 + n5 * abs(q), d6 + n6 * abs(r)
    if point_loads:
        for (px, py, pz), (ax, ay, az) in point_loads:
            bx = r11 * px + r21 * py + r31 * pz
            by = r12 * px + r22 * py + r32 * pz
            bz = r13 * px + r23 * py + r33 * pz
            t4 += ay * bz - az * by
            t5 += az * bx - ax * bz
            t6 += ax * by - ay * bx
    if params.coriolis:
        c1, c2, c3, c4, c5, c6 = _coriolis(params, u, v, w, p, q, r)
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


def _coriolis(params: DynamicsConstants, u: float, v: float, w: float, p: float, q: float,
              r: float) -> tuple[float, float, float, float, float, float]:
    """C(nu) nu for a diagonal M [N, N m] (origin at the centre of buoyancy, zG neglected).

    Without added mass, C_RB(nu) nu of a body with M_RB = diag(m, m, m, Ix, Iy, Iz); with it,
    C_RB + C_A for the diagonal M_A (Fossen's C_A of a diagonal added mass), which for a
    diagonal M = diag(M1..M6) is the same expression with each axis' own mass (the Munk
    moments (M1 - M3) u w and the like appear).
    """
    if not params.added_mass:
        m = params.mass[0]
        ix, iy, iz = params.mass[3], params.mass[4], params.mass[5]
        return (m * (q * w - r * v), m * (r * u - p * w), m * (p * v - q * u),
                (iz - iy) * q * r, (ix - iz) * r * p, (iy - ix) * p * q)
    m1, m2, m3, m4, m5, m6 = params.mass
    return (m3 * w * q - m2 * v * r, m1 * u * r - m3 * w * p, m2 * v * p - m1 * u * q,
            (m3 - m2) * v * w + (m6 - m5) * q * r, (m1 - m3) * u * w + (m4 - m6) * r * p,
            (m2 - m1) * u * v + (m5 - m4) * p * q)
