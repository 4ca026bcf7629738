"""The floatability W - B the vehicle flies with, from the heave force balance over a window.

Along the heave axis (ch. 7.3, App. E's reduced model) ``(m + A33) w' = tau_z + (W - B) - D33 w
- Dn33 w |w|``, depth and tau_z positive down. Averaged over a window of T seconds the
acceleration's mean is exact, ``(w_end - w_start) / T``, so no derivative of a noisy rate is
taken; what is left is

    W - B = (m + A33) (w_end - w_start) / T + D33 mean(w) + Dn33 mean(w |w|) - mean(tau_z).

Any controller's thrust serves (the PID's integral, the L1 and NASF compensations are all in
tau_z), so a change of W - B between two windows is a payload picked up or dropped, or a
buoyancy change, in newtons; divided by g, in kilograms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from acrov_core.plant.vehicle import VehicleParams

__all__ = ["HeaveBalance", "WindowEstimate"]


@dataclass(frozen=True, slots=True)
class WindowEstimate:
    """One window's estimate: W - B [N] over [t_start_s, t_end_s]."""

    t_start_s: float
    t_end_s: float
    floatability_n: float


@dataclass
class HeaveBalance:
    """Windows of ``window_s`` of vehicle time; :meth:`add` returns each window's estimate as it closes.

    Parameters
    ----------
    vehicle : VehicleParams
        Its mass, added mass and heave damping.
    window_s : float
        The window's length [s].
    """

    vehicle: VehicleParams
    window_s: float = 3.0
    _t: list[float] = field(default_factory=list)
    _w: list[float] = field(default_factory=list)
    _tau: list[float] = field(default_factory=list)

    def reset(self) -> None:
        """Forget the open window (a gap, a surfacing: the next one starts afresh)."""
        self._t.clear()
        self._w.clear()
        self._tau.clear()

    def add(self, t_s: float, depth_rate_mps: float, tau_z_n: float) -> WindowEstimate | None:
        """One period's rate [m/s] and applied heave force [N]; the window's estimate when it closes."""
        if self._t and t_s < self._t[-1]:
            self.reset()  # time went back: a new run
        self._t.append(t_s)
        self._w.append(depth_rate_mps)
        self._tau.append(tau_z_n)
        span = self._t[-1] - self._t[0]
        if span < self.window_s:
            return None
        estimate = self._estimate(span)
        self.reset()
        return estimate

    def _estimate(self, span_s: float) -> WindowEstimate:
        v = self.vehicle
        n = len(self._w)
        mean_w = sum(self._w) / n
        mean_ww = sum(w * abs(w) for w in self._w) / n
        mean_tau = sum(self._tau) / n
        inertia = (v.mass_kg + v.added_mass_heave_kg) * (self._w[-1] - self._w[0]) / span_s
        wb = inertia + v.damping_heave_nspm * mean_w + v.quadratic_damping_heave_ns2pm2 * mean_ww - mean_tau
        return WindowEstimate(self._t[0], self._t[-1], wb)
