"""The vertical thruster pair: heave and pitch from thrusters 5 and 6 (eq. 7.1-7.4).

Depth and pitch are driven by the two vertical thrusters only: thruster 5 at the front
(body x = +L1) and thruster 6 at the rear (x = -L1). With ``F5`` and ``F6`` their forces,
positive pushing the vehicle *down*, and the force coefficient K folded in, eq. 7.4 with
the blade pitches of eq. 7.2 gives

    tau_z = F5 + F6,    tau_theta = L1 (F6 - F5),

so the pair's two *modes* are the common push ``c = tau_z / 2`` and the differential push
``d = tau_theta / (2 L1)``, with ``F5 = c - d`` and ``F6 = c + d``. Each thruster saturates
at ``limit`` (ch. 8.2: about 1.1 N), so the reachable wrenches form the diamond
``|c| + |d| <= limit``: heave alone reaches ``2 limit``, pitch alone ``2 limit L1``, and
either one uses up the other's room.

:class:`VerticalPair` holds this algebra once, for the allocation, the controllers that
shape their command to fit it, the feasibility of a plan and the server's pilot scaling.
:meth:`~VerticalPair.split`, :meth:`~VerticalPair.combine` and the per-axis needs accept
floats or numpy arrays (elementwise); the rooms and the depth-first fit are scalar.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, TypeVar

import numpy as np

__all__ = ["VerticalPair", "PairReach", "DepthFirstFit", "pair_fit_depth_first", "pair_heave_room_n",
           "pair_pitch_room_nm"]

#: A float, or a numpy array handled elementwise.
FloatOrArray = TypeVar("FloatOrArray", float, np.ndarray)


class PairReach(NamedTuple):
    """The largest wrench of each axis alone: heave force [N] and pitch moment [N m]."""

    heave_n: float
    pitch_nm: float


class DepthFirstFit(NamedTuple):
    """A wrench fitted inside the pair's reach, heave first (:meth:`VerticalPair.fit_depth_first`).

    ``tau_z_n`` [N] and ``tau_theta_nm`` [N m] are the fitted wrench, ``f_front_n`` and
    ``f_rear_n`` [N] the thrusts of thrusters 5 and 6 that give it (positive down);
    ``heave_limited`` and ``pitch_limited`` say which axis was cut to fit.
    """

    tau_z_n: float
    tau_theta_nm: float
    f_front_n: float
    f_rear_n: float
    heave_limited: bool
    pitch_limited: bool


def pair_fit_depth_first(limit_n: float, l1_m: float, tau_z: float, tau_theta: float, pitch_reserve_nm: float,
                         out: np.ndarray) -> None:
    """:meth:`VerticalPair.fit_depth_first` of a pair ``limit_n`` [N], ``l1_m`` [m], into ``out`` (6,).

    Written in the subset numba compiles (the L1 family's output kernel fits with this very
    function): the fitted heave [N] and pitch [N m], the front and rear thrusts [N], then whether
    each axis was cut (1.0 / 0.0). Python's ``min`` and ``max`` written out as they order their arguments.
    """
    common = 0.5 * tau_z
    reserve = pitch_reserve_nm if pitch_reserve_nm > 0.0 else 0.0
    kept = (reserve if reserve < abs(tau_theta) else abs(tau_theta)) / (2.0 * l1_m)
    bound = limit_n - kept if limit_n - kept > 0.0 else 0.0
    c = common if common < bound else bound  # _clip: max(-bound, min(bound, x)), zeros' signs included
    c = c if c > -bound else -bound
    room = limit_n - abs(c)
    diff = 0.5 * tau_theta / l1_m
    d = diff if diff < room else room
    d = d if d > -room else -room
    out[0], out[1], out[2], out[3] = 2.0 * c, 2.0 * d * l1_m, c - d, c + d
    out[4], out[5] = (1.0 if c != common else 0.0), (1.0 if d != diff else 0.0)


def pair_heave_room_n(limit_n: float, l1_m: float, tau_theta: float) -> float:
    """:meth:`VerticalPair.heave_room_n` of a pair ``limit_n`` [N], ``l1_m`` [m]: the largest |tau_z| [N] beside
    ``tau_theta`` [N m].

    In the subset numba compiles (``l1_ext_sat``'s augmentation kernel takes its room with it);
    ``max(0.0, x)`` written out as Python orders it (0.0 unless x is larger).
    """
    room = 2.0 * limit_n - abs(tau_theta) / l1_m
    return room if room > 0.0 else 0.0


def pair_pitch_room_nm(limit_n: float, l1_m: float, tau_z: float) -> float:
    """:meth:`VerticalPair.pitch_room_nm` of a pair ``limit_n`` [N], ``l1_m`` [m]: the largest |tau_theta| [N m]
    beside ``tau_z`` [N].

    In the subset numba compiles, as :func:`pair_heave_room_n`; ``min(limit, h)`` written out as
    Python orders it (the limit unless h is smaller).
    """
    half = 0.5 * abs(tau_z)
    return 2.0 * l1_m * (limit_n - (half if half < limit_n else limit_n))


def _clip(x: float, bound: float) -> float:
    """``x`` within [-bound, bound] (bound >= 0); the operation order the controllers rely on."""
    return max(-bound, min(bound, x))


@dataclass(frozen=True, slots=True)
class VerticalPair:
    """Thrusters 5 (front) and 6 (rear): the split of eq. 7.4, its reach and its saturation.

    Parameters
    ----------
    l1_m : float
        Lever arm L1 of each vertical thruster from the centre of buoyancy [m], > 0.
    limit_n : float
        Force limit of each thruster [N], > 0 (``math.inf``: no saturation).
    """

    l1_m: float
    limit_n: float

    # --- eq. 7.4 and its inverse ------------------------------------------------------
    def split(self, tau_z: FloatOrArray, tau_theta: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray]:
        """The thrusts that give a wrench, without saturation (eq. 7.4 inverted).

        Parameters
        ----------
        tau_z : float or numpy.ndarray
            Heave force [N], positive down.
        tau_theta : float or numpy.ndarray
            Pitch moment [N m], positive nose-up.

        Returns
        -------
        (f_front, f_rear) : tuple
            ``F5 = tau_z / 2 - tau_theta / (2 L1)`` and ``F6 = tau_z / 2 + tau_theta / (2 L1)`` [N].
        """
        common = 0.5 * tau_z
        diff = 0.5 * tau_theta / self.l1_m
        return common - diff, common + diff

    def combine(self, f_front: FloatOrArray, f_rear: FloatOrArray) -> tuple[FloatOrArray, FloatOrArray]:
        """The wrench of two thrusts (eq. 7.4): ``tau_z = F5 + F6``, ``tau_theta = L1 (F6 - F5)``.

        Parameters
        ----------
        f_front, f_rear : float or numpy.ndarray
            Thrusts of thrusters 5 and 6 [N], positive down.

        Returns
        -------
        (tau_z, tau_theta) : tuple
            Heave force [N] and pitch moment [N m].
        """
        return f_front + f_rear, self.l1_m * (f_rear - f_front)

    # --- reach ------------------------------------------------------------------------
    @property
    def reach(self) -> PairReach:
        """Each axis alone at full thrust: heave ``2 limit`` [N], pitch ``2 limit L1`` [N m]."""
        return PairReach(heave_n=2.0 * self.limit_n, pitch_nm=2.0 * self.limit_n * self.l1_m)

    def heave_room_n(self, tau_theta: float) -> float:
        """Largest |tau_z| [N] the pair gives while producing ``tau_theta`` [N m].

        ``2 limit - |tau_theta| / L1``, or 0 when the pitch moment alone saturates a thruster.
        """
        return pair_heave_room_n(self.limit_n, self.l1_m, tau_theta)

    def pitch_room_nm(self, tau_z: float) -> float:
        """Largest |tau_theta| [N m] the pair gives while producing ``tau_z`` [N].

        ``2 L1 (limit - |tau_z| / 2)``, or 0 when the heave force alone saturates both thrusters.
        """
        return pair_pitch_room_nm(self.limit_n, self.l1_m, tau_z)

    def heave_alone_n(self, tau_z: FloatOrArray) -> FloatOrArray:
        """Thrust [N] each thruster spends on the heave force ``tau_z`` [N] alone: ``|tau_z| / 2``."""
        return abs(tau_z) / 2.0

    def pitch_alone_n(self, tau_theta: FloatOrArray, tau_z_held: float) -> FloatOrArray:
        """Thrust [N] the busier thruster needs for ``tau_theta`` [N m] on top of a held heave force [N].

        ``|tau_z_held| / 2 + |tau_theta| / (2 L1)``: the depth is only held (no heave
        manoeuvre), so this is what the pitch alone asks of the pair.
        """
        return abs(tau_z_held) / 2.0 + abs(tau_theta) / (2.0 * self.l1_m)

    # --- saturation -------------------------------------------------------------------
    def fit_depth_first(self, tau_z: float, tau_theta: float, pitch_reserve_nm: float = 0.0) -> DepthFirstFit:
        """Fit a wrench inside the pair's reach, keeping the heave force first.

        Depth precision comes first (a dam scan at constant depth): the common push is
        clipped to ``+-limit``, then the differential push to what is left of the busier
        thruster, ``limit - |c|``. So the heave force is kept whenever ``|tau_z| <= 2 limit``
        and the pitch moment gives way; a wrench already within reach is returned unchanged.

        Parameters
        ----------
        tau_z : float
            Requested heave force [N], positive down.
        tau_theta : float
            Requested pitch moment [N m], positive nose-up.
        pitch_reserve_nm : float
            Pitch moment [N m] kept for the pitch before the heave takes the rest: the common
            push is clipped to ``limit - min(|tau_theta|, reserve) / (2 L1)``. 0 (the default)
            is heave first without reserve.

        Returns
        -------
        DepthFirstFit
            The fitted wrench ``(2 c, 2 d L1)``, the thrusts ``(c - d, c + d)`` and which axis was cut.
        """
        out = np.empty(6)
        pair_fit_depth_first(self.limit_n, self.l1_m, float(tau_z), float(tau_theta), float(pitch_reserve_nm), out)
        z, t, front, rear, heave, pitch = out.tolist()
        return DepthFirstFit(tau_z_n=z, tau_theta_nm=t, f_front_n=front, f_rear_n=rear, heave_limited=heave != 0.0,
                             pitch_limited=pitch != 0.0)
