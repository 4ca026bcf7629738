"""Model-following feedforward of the depth reference through an L1 design (ours, for ``l1_ext_sat``).

The L1 loop makes the vehicle behave like its design model (eq. 5.22, 5.30), per axis

    M z_ddot = -(Dz + km_d) z_dot - km_p z + km_p r + u_ff,

driven by ``k_g r = km_p r`` (eq. 5.25). Driven by ``k_g r`` alone that model lags a ramp of
rate v by ``(Dz + km_d) v / km_p``: for ``l1_ext_sat``'s design (Dz 2 N s/m, km_d 4 N s/m,
km_p 3 N/m) 4.6 cm on the thesis' 2.3 cm/s dives, which its augmentation's PID only partly
takes back. The input that makes the model follow a smooth reference exactly is

    u_ff = M r_ddot + (Dz + km_d) r_dot,

a force of some 0.14 N on those dives. It is zero while the reference holds, so at a constant
depth (a dam scan's rows, an impact's recovery) the loop is unchanged, and it depends on the
reference only, so it adds nothing to the feedback loops the gain check linearises. Added
outside the L1 filter like the augmentation u_p, it reaches the predictor as known input and
the estimates keep describing the plant.
"""

from __future__ import annotations

from .kernel import kernel

__all__ = ["model_following_force_n"]


@kernel
def model_following_force_n(ref_rate_mps: float, ref_acc_mps2: float, mass_kg: float, damping_nspm: float) -> float:
    """``M r_ddot + D r_dot`` [N]: what the design model needs to follow the reference exactly.

    A kernel (:mod:`.kernel`): ``l1_ext_sat``'s augmentation kernel calls it, compiled or not;
    its arguments positional there (numba takes no keyword-only ones), by name elsewhere.

    Parameters
    ----------
    ref_rate_mps : float
        The depth reference's rate r_dot [m/s], positive down.
    ref_acc_mps2 : float
        Its acceleration r_ddot [m/s^2].
    mass_kg : float
        The design model's mass M [kg] (``mz_kg``).
    damping_nspm : float
        The design model's damping, the assumed hull damping plus u_m's rate gain,
        ``dz_nspm + depth_km_d`` [N s/m].
    """
    return mass_kg * ref_acc_mps2 + damping_nspm * ref_rate_mps
