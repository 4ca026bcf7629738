"""The roll-disk vehicle of thesis App. A.2: parameters, and the geometry of its five rotors.

The AC-ROV hull (App. E's box, inertia and damping, :class:`~acrov_core.plant.vehicle.VehicleParams`)
with four thrusters and an internal disk instead of the AC-ROV's six thrusters:

- thrusters 1 and 2 (yaw): horizontal, thrust along e = (cos 45, sin 45, 0), at
  r = +-L2 (sin 45, -cos 45, 0) from the centre of buoyancy, so tau_yaw = L2 (T1 - T2);
- thrusters 3 and 4 (pitch): vertical (thrust down positive), at x = +L1 (front) and
  x = -L1 (rear), so tau_pitch = L1 (T4 - T3);
- each pair is counter-rotating (handedness +1, -1), the usual practice that keeps a
  pair pushing together (surge, heave) from twisting the vehicle; pushing differentially
  (yaw, pitch) their load torques then add, which is the thesis' Q = [c (Q1 - Q2),
  s (Q1 - Q2), -Q3 - Q4];
- every motor lies in the (x, y) plane (A.2) and drives its propeller through a
  right-angle gear ("under an angle of pi/2"): motor axes (c, -s, 0), (-c, s, 0) for
  thrusters 1, 2 and +x, -x for 3, 4 (the signs of A.3.2's tau_ctm rows and of A.4.2's
  roll sum);
- the disk replaces a propeller on the same kind of right-angle gear: its motor along
  (c, s, 0), the disk along (-c, s, 0) (A.4.2's roll term cos(pi/4)(-J_disk + J_m) and
  A.4.3's pitch term +sin(pi/4) tau_ctdisk), 45 deg from x: not parallel to x, so it
  also torques pitch.

``docs/roll-disk.md`` gives the reason of every value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from acrov_core.plant.propellers import YoergerParams
from acrov_core.plant.vehicle import VehicleParams

__all__ = [
    "DISK_INERTIAS_KGM2",
    "DiskSize",
    "RollDiskParams",
    "Rotor",
    "rotors",
    "stall_torque_for",
    "DISK",
]

#: Table A.1's three disks [kg m^2].
DISK_INERTIAS_KGM2: dict[str, float] = {"small": 3.52e-5, "medium": 4.56e-5, "big": 5.1e-5}

DiskSize = Literal["small", "medium", "big"]

#: Index of the disk's motor among the rotors (thrusters 1-4 are 0-3).
DISK = 4

_C45 = math.cos(math.pi / 4)

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]


def stall_torque_for(thrust_n: float, *, thrust_coefficient: float, load_coefficient: float, gear_ratio: float,
                     no_load_speed_radps: float) -> float:
    """Stall torque [N m] of the DC motor whose torque-speed line meets the propeller's load at ``thrust_n``.

    A DC motor gives at most tau_s (1 - |w| / w0) in the direction it turns. The propeller at
    thrust T turns at n = sqrt(T / C_T) (eq. 3.22), the motor at w = G n, and it must give
    the load Kq n^2 / G there (Table A.1's Q, through the gear): tau_s = Kq n^2 / G / (1 - w / w0).

    Parameters
    ----------
    thrust_n : float
        The largest steady thrust [N].
    thrust_coefficient : float
        C_T [N s^2/rad^2] (propeller speed).
    load_coefficient : float
        Kq [N m s^2/rad^2] (propeller speed).
    gear_ratio : float
        G, motor speed over propeller speed.
    no_load_speed_radps : float
        w0 [rad/s].
    """
    n = math.sqrt(thrust_n / thrust_coefficient)
    w = gear_ratio * n
    if w >= no_load_speed_radps:
        raise ValueError(f"the motor cannot reach {thrust_n} N below its no-load speed {no_load_speed_radps} rad/s")
    return load_coefficient * n * n / gear_ratio / (1.0 - w / no_load_speed_radps)


#: The stall torque of our decision (docs/roll-disk.md): the AC-ROV's 1.1 N per thruster at the
#: motors' 1500 rad/s no-load speed, Table A.1's Kq, our C_T, a 1:1 gear (about 0.0106 N m).
_STALL_TORQUE_NM = stall_torque_for(1.1, thrust_coefficient=1.2e-5, load_coefficient=9.25e-8, gear_ratio=1.0,
                                    no_load_speed_radps=1500.0)


class RollDiskParams(BaseModel):
    """Physical parameters of the four-thruster vehicle with its internal disk (App. A)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    hull: VehicleParams = Field(
        VehicleParams(floatability_n=0.0),
        description="The AC-ROV hull (App. E); neutral (W = B, App. E's assumption): only orientation is studied")
    rotor_inertia_kgm2: Positive = Field(5.7e-7, le=1.0, description="J_m, each motor's rotor (Table A.1)")
    propeller_inertia_kgm2: Positive = Field(1.59e-6, le=1.0, description="J_p, each propeller (Table A.1)")
    load_coefficient_nms2prad2: Positive = Field(
        9.25e-8, le=1.0, description="Kq of Q = Kq n|n| at the propeller's speed n (Table A.1)")
    thrust_coefficient_ns2prad2: Positive = Field(
        1.2e-5, le=1.0, description="C_T of T = C_T n|n| (eq. 3.22; the project's: 1.1 N at about 300 rad/s)")
    gear_ratio: float = Field(1.0, ge=0.1, le=20.0, allow_inf_nan=False,
                              description="G, motor speed over propeller (or disk) speed, the right-angle gears")
    yaw_lever_m: float = Field(0.06, gt=0, le=1.0, allow_inf_nan=False,
                               description="L2, thrusters 1-2's lever arm about z [m] (the digest's L2)")
    pitch_lever_m: float = Field(0.06, gt=0, le=1.0, allow_inf_nan=False,
                                 description="L1, thrusters 3-4's distance from the centre along x [m] (the digest's L1)")
    disk_inertia_kgm2: Positive = Field(DISK_INERTIAS_KGM2["small"], le=1.0,
                                        description="J_disk about its axis (Table A.1: 3.52e-5, 4.56e-5, 5.1e-5)")
    disk_axis_angle_rad: float = Field(
        3.0 * math.pi / 4.0, ge=-math.pi, le=math.pi, allow_inf_nan=False,
        description="Angle of the disk's axis from x in the (x, y) plane [rad]; its motor's is 90 deg less")
    disk_drag_nms2prad2: Positive = Field(
        1.9e-10, le=1.0, description="Air drag of the spinning disk, D w|w| [N m s^2/rad^2] (laminar estimate)")
    motor_stall_torque_nm: Positive = Field(
        _STALL_TORQUE_NM, le=10.0, description="tau_s of every motor's torque-speed line [N m]")
    motor_no_load_speed_radps: Positive = Field(
        1500.0, le=1e5, description="w0, where every motor's torque falls to zero (A.5.2: 1500 rad/s) [rad/s]")
    gyroscopic: bool = Field(False, description="Model the rotors' gyroscopic torques -nu x (J w) (A.3.2)")

    def with_changes(self, **changes: object) -> "RollDiskParams":
        """A validated copy with some fields changed (the model is frozen)."""
        return RollDiskParams.model_validate({**self.model_dump(), **changes})

    def thruster_yoerger(self) -> YoergerParams:
        """Eq. 3.14 of a thruster at its motor's shaft: J_m + J_p / G^2, Kq / G^3, C_T / G^2."""
        g = self.gear_ratio
        return YoergerParams(shaft_inertia_kgm2=self.rotor_inertia_kgm2 + self.propeller_inertia_kgm2 / g ** 2,
                             shaft_damping_nms2prad2=self.load_coefficient_nms2prad2 / g ** 3,
                             thrust_coefficient_ns2prad2=self.thrust_coefficient_ns2prad2 / g ** 2)

    def disk_yoerger(self) -> YoergerParams:
        """Eq. 3.14 of the disk at its motor's shaft: J_m + J_disk / G^2, its air drag / G^3 (it makes no thrust)."""
        g = self.gear_ratio
        return YoergerParams(shaft_inertia_kgm2=self.rotor_inertia_kgm2 + self.disk_inertia_kgm2 / g ** 2,
                             shaft_damping_nms2prad2=self.disk_drag_nms2prad2 / g ** 3,
                             thrust_coefficient_ns2prad2=1.0)  # unused: the disk pushes no water


Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Rotor:
    """One motor with what it drives, in the body frame.

    ``momentum_axis`` H is the angular momentum per unit motor speed of the motor's rotor
    plus its propeller or disk, J_m a + (J / G) b [kg m^2]: the body feels -H w_dot
    (counter torques) and -nu x H w (gyroscopic). A thruster pushes along ``thrust_axis``
    u at ``position_m``; its propeller turns about b = ``handedness`` u, so the water's
    load torque on it, -Kq n|n| b, is -(Kq / C_T) T handedness u.
    """

    name: str
    motor_axis: Vec3
    driven_axis: Vec3
    momentum_axis: Vec3
    thrust_axis: Vec3
    position_m: Vec3
    handedness: float
    yoerger: YoergerParams
    pushes: bool


def rotors(params: RollDiskParams) -> tuple[Rotor, ...]:
    """Thrusters 1-4 and the disk's motor (index :data:`DISK`), with their axes (see the module)."""
    c = s = _C45
    e: Vec3 = (c, s, 0.0)
    down: Vec3 = (0.0, 0.0, 1.0)
    jm, g = params.rotor_inertia_kgm2, params.gear_ratio
    thruster = params.thruster_yoerger()

    def make(name: str, a: Vec3, u: Vec3, r: Vec3, hand: float, driven_inertia: float,
             yoerger: YoergerParams, pushes: bool = True) -> Rotor:
        b = (hand * u[0], hand * u[1], hand * u[2])
        h = tuple(jm * ai + driven_inertia / g * bi for ai, bi in zip(a, b))
        return Rotor(name, a, b, (h[0], h[1], h[2]), u, r, hand, yoerger, pushes)

    l1, l2, jp = params.pitch_lever_m, params.yaw_lever_m, params.propeller_inertia_kgm2
    ang = params.disk_axis_angle_rad
    disk_axis: Vec3 = (math.cos(ang), math.sin(ang), 0.0)
    disk_motor: Vec3 = (math.cos(ang - math.pi / 2), math.sin(ang - math.pi / 2), 0.0)
    return (
        make("thruster 1", (c, -s, 0.0), e, (l2 * s, -l2 * c, 0.0), 1.0, jp, thruster),
        make("thruster 2", (-c, s, 0.0), e, (-l2 * s, l2 * c, 0.0), -1.0, jp, thruster),
        make("thruster 3", (1.0, 0.0, 0.0), down, (l1, 0.0, 0.0), 1.0, jp, thruster),
        make("thruster 4", (-1.0, 0.0, 0.0), down, (-l1, 0.0, 0.0), -1.0, jp, thruster),
        make("disk", disk_motor, disk_axis, (0.0, 0.0, 0.0), 1.0, params.disk_inertia_kgm2, params.disk_yoerger(),
             pushes=False),
    )
