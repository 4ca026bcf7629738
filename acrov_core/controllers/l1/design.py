"""The vehicle's L1 design (eq. 5.29-5.31): its gains, matrices, measured state and frame mapping."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from acrov_core.plant.kinematics import reduced_J_inv
from ...signals import Reference, SensorSample, Wrench
from ..kernel import kernel, py_max
from ..projection import DEFAULT_EPSILON
from .law import AdaptationLaw

__all__ = ["Positive", "NonNeg", "L1Gains", "measured_state", "sample_is_usable", "reference_is_usable",
           "VehicleDesign", "earth_to_body", "body_to_earth", "earth_from_body"]

Positive = Annotated[float, Field(gt=0, le=1e9, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, le=1e9, allow_inf_nan=False)]


class L1Gains(BaseModel):
    """L1 design parameters (SI; the mapping to Table 8.2 / App. C is in docs/thesis-comparison.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    depth_km_p: NonNeg = Field(4.5, description="u_m depth position gain k_m [N/m] (App. C: 150 x 0.01 = 1.5)")
    depth_km_d: NonNeg = Field(0.0, description="u_m depth rate gain [N s/m] (App. C: 20 x 0.01 = 0.2)")
    pitch_km_p: NonNeg = Field(0.3, description="u_m pitch position gain [N m/rad] (App. C: 10 x 0.01 = 0.1)")
    pitch_km_d: NonNeg = Field(0.0, description="u_m pitch rate gain [N m s/rad] (App. C: 15 x 0.01 = 0.15)")
    depth_k: Positive = Field(2.0, description="Filter gain k_z; C(s) bandwidth omega k [rad/s] (Table 8.2: 0.141)")
    pitch_k: Positive = Field(4.0, description="Filter gain k_theta [rad/s] (Table 8.2: 0.15)")
    omega: Positive = Field(1.0, description="Known input gain omega (SI forces: 1; App. C: 100/156.6)")
    adaptation: AdaptationLaw = Field("piecewise", description="'piecewise' (H&C sec. 3.3) or 'gradient' (eq. 5.24)")
    depth_gamma: NonNeg = Field(1e3, description="Gradient law: Gamma_z (Q = I) (Table 8.2: 7e5 in scaled units)")
    pitch_gamma: NonNeg = Field(1e2, description="Gradient law: Gamma_theta (Q = I) (Table 8.2: 7e4)")
    substeps: int = Field(20, ge=1, le=1000, description="Gradient law: adaptation sub-steps per period")
    depth_bound_n: Positive = Field(2.0, description="Projection bound on depth theta_hat, sigma_hat [N] "
                                                     "(ch. 8.6.2: 200 in App. C's scaling = 2 N)")
    pitch_bound_nm: Positive = Field(0.3, description="Projection bound on pitch theta_hat, sigma_hat [N m]")
    epsilon: Positive = Field(DEFAULT_EPSILON, le=10, description="Projection tolerance eps (eq. D.5)")
    mz_kg: Positive = Field(3.0, description="Mz in Am, Bm [kg] (Remark 2: constant body-frame value)")
    dz_nspm: NonNeg = Field(12.0, description="Dz in A [N s/m] (App. E)")
    mtheta_kgm2: Positive = Field(0.0117, description="Mtheta in Am, Bm [kg m^2] (App. E: Iy)")
    dtheta_nmsprad: NonNeg = Field(0.17, description="Dtheta in A [N m s/rad] (App. E)")
    depth_priority: bool = Field(True, description="Shape the wrench so the vertical pair never clips, heave "
                                                   "first (ours; the thesis' allocation clips each thruster)")


def measured_state(sample: SensorSample) -> np.ndarray:
    """X = [z, theta, z_dot, theta_dot] from a sensor packet (depth of the top of the hull)."""
    return np.array([sample.depth_m, sample.pitch_rad, sample.depth_rate_mps, sample.pitch_rate_radps])


def sample_is_usable(sample: SensorSample) -> bool:
    """A valid packet with finite values (else the controller holds its output)."""
    isfinite = math.isfinite   # checked every period: a chain of calls, not a generator
    return (sample.valid and isfinite(sample.depth_m) and isfinite(sample.pitch_rad) and isfinite(sample.roll_rad)
            and isfinite(sample.depth_rate_mps) and isfinite(sample.pitch_rate_radps))


def reference_is_usable(r: Reference) -> bool:
    """Every value of the reference finite."""
    isfinite = math.isfinite
    return (isfinite(r.depth_m) and isfinite(r.pitch_rad) and isfinite(r.depth_rate_mps)
            and isfinite(r.pitch_rate_radps) and isfinite(r.depth_acc_mps2) and isfinite(r.pitch_acc_radps2))


@dataclass(frozen=True)
class VehicleDesign:
    """The continuous-time matrices of eq. 5.29-5.31 for given gains."""

    a: np.ndarray
    bm: np.ndarray
    km: np.ndarray
    am: np.ndarray
    c: np.ndarray

    @classmethod
    def from_gains(cls, g: L1Gains) -> "VehicleDesign":
        m = np.array([g.mz_kg, g.mtheta_kgm2])
        d = np.array([g.dz_nspm, g.dtheta_nmsprad])
        a = np.zeros((4, 4))
        a[0, 2] = a[1, 3] = 1.0
        a[2, 2], a[3, 3] = -d / m
        bm = np.zeros((4, 2))
        bm[2, 0], bm[3, 1] = 1.0 / m
        km = np.array([[g.depth_km_p, 0.0, g.depth_km_d, 0.0], [0.0, g.pitch_km_p, 0.0, g.pitch_km_d]])
        c = np.zeros((2, 4))
        c[0, 0] = c[1, 1] = 1.0
        return cls(a=a, bm=bm, km=km, am=a - bm @ km, c=c)


def earth_to_body(u_earth: np.ndarray | Sequence[float], roll: float, pitch: float) -> tuple[float, float]:
    """tau = J^T u for the reduced depth-pitch rows: (cos(phi)cos(theta) u_z, cos(phi) u_theta)."""
    j_z, j_theta = reduced_J_inv(roll, pitch)
    return j_z * float(u_earth[0]), j_theta * float(u_earth[1])


kernel(reduced_J_inv)  # earth_from_body calls it: compiled with it, from its own source


@kernel
def earth_from_body(tau_z_n: float, tau_theta_nm: float, roll: float, pitch: float) -> tuple[float, float]:
    """Inverse of :func:`earth_to_body` (u_z [N], u_theta [N m]); the kernels' form of :func:`body_to_earth`."""
    j_z, j_theta = reduced_J_inv(roll, pitch)
    return tau_z_n / py_max(j_z, 1e-3), tau_theta_nm / py_max(j_theta, 1e-3)


def body_to_earth(tau: Wrench, roll: float, pitch: float) -> np.ndarray:
    """Inverse of :func:`earth_to_body` (the applied wrench back in the earth frame)."""
    return np.array(earth_from_body(tau.tau_z_n, tau.tau_theta_nm, roll, pitch))
