"""Gain and phase margins: the extended L1 loop of ch. 6.4 and the vehicle's PID loops.

Extended L1 example (ch. 6.4.1, eq. 6.5-6.8)
--------------------------------------------
Plant ``x' = -x + theta + u``, predictor ``xh' = -xh + theta_h + u``, adaptation
``theta_h' = -Gamma (xh - x)`` (no projection: the loop is linear while the projection is
inactive), control ``u = -C(s) (theta_h - r) + u_PID`` with ``C(s) = a / (s + a)`` and
``u_PID = -(K_P + K_I / s + K_D s) e``, ``e = x - r``.

Loop broken at the plant input (Fig. 6.4): the plant receives the injected ``u_in``, the
predictor keeps receiving the controller's own output ``u`` (it is part of the controller).
With ``r = theta = 0``, ``P(s) = K_P + K_I/s + K_D s`` and Laplace transforms:

    x       = u_in / (s + 1)
    xh      = (theta_h + u) / (s + 1)
    theta_h = -(Gamma / s) (xh - x)
    u       = -C theta_h - P x

Eliminating ``xh`` and then ``theta_h = -(u + P x) / C``::

    s (s + 1) theta_h = -Gamma (theta_h + u) + Gamma (s + 1) x
    u [s (s + 1) + Gamma (1 - C)] = -[P (s (s + 1) + Gamma) + Gamma C (s + 1)] x

so the return ratio ``L = -u / u_in`` (negative-feedback convention) is

    L_ext(s) = [(s + Gamma / (s + 1)) P(s) + Gamma C(s)] / [s (s + 1) + Gamma (1 - C(s))]

which is what the garbled eq. 6.9 prints ("-(s + Gamma/(s+1)) uPID + Gamma C(s)" over the
same denominator, uPID standing for the operator ``-P``), and ``P = 0`` gives eq. 6.10.
Table 6.1 (Gamma = 1e5, a = 1, K_P 3, K_I 0.5, K_D 0.2): 6.0 dB / 90.0 deg nominal and
7.96 dB / 99.8 deg extended, as printed (7.9 dB, 99.8 deg).

Vehicle PID loops
-----------------
``pid_loop`` builds the discrete loop the controller of ``acrov_core.controllers.pid``
closes at ``T = 0.1 s``: zero-order hold of the continuous axis plant (exact, ``c2d`` zoh; no
Pade), a one-sample computational delay ``z^-1``, the integral term ``K_i T z / (z - 1)``
(the controller adds ``K_i e T`` before using it) and the derivative ``K_d`` times the
measured rate through ``alpha z / (z - (1 - alpha))``, ``alpha = T / (T_f + T)``.

Margins are reported in dB and degrees. An infinite margin (no phase crossover, or no gain
crossover) is ``None``, which JSON writes as ``null``: JSON has no infinity and a huge
sentinel number would read as a real margin.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Literal, Mapping

import control as ct
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from acrov_core.plant.reduced_model import ReducedModel

if TYPE_CHECKING:
    from acrov_core.plant.vehicle import VehicleParams

__all__ = [
    "Margins",
    "ExtendedL1Margins",
    "extended_l1_loop",
    "nominal_l1_loop",
    "loop_margins",
    "extended_l1_margins",
    "nyquist_plot",
    "extended_l1_nyquist",
    "axis_plant",
    "pid_loop",
    "pid_loop_margins",
]

Axis = Literal["depth", "pitch"]


class Margins(BaseModel):
    """Stability margins of a loop (negative feedback, loop transfer function L)."""

    model_config = ConfigDict(frozen=True)

    # None = infinite: the Nyquist curve never crosses the negative real axis (gain margin)
    # or never leaves/enters the unit circle (phase margin). JSON cannot carry infinity.
    gain_margin_db: float | None = Field(description="Gain margin [dB]; null if infinite")
    phase_margin_deg: float | None = Field(description="Phase margin [deg]; null if infinite")
    phase_crossover_rad_s: float | None = Field(None, description="Frequency of the gain margin [rad/s]")
    gain_crossover_rad_s: float | None = Field(None, description="Frequency of the phase margin [rad/s]")
    closed_loop_stable: bool = Field(description="Poles of L / (1 + L) all stable")


class ExtendedL1Margins(Margins):
    """Margins of the PID-extended L1 loop (eq. 6.9) with those of the plain L1 loop (eq. 6.10)."""

    nominal: Margins
    gamma: float = Field(description="Adaptation gain Gamma")
    filter_pole_rad_s: float = Field(description="a in C(s) = a / (s + a) [rad/s]")
    kp: float
    ki: float
    kd: float


def _pid_operator(kp: float, ki: float, kd: float) -> ct.TransferFunction:
    s = ct.tf("s")
    return (kd * s * s + kp * s + ki) / s


def extended_l1_loop(gamma: float, filter_pole: float, kp: float = 0.0, ki: float = 0.0,
                     kd: float = 0.0) -> ct.TransferFunction:
    """Loop transfer function of the PID-extended L1 example broken at the plant input (eq. 6.9).

    Parameters
    ----------
    gamma : float
        Adaptation gain Gamma > 0.
    filter_pole : float
        ``a`` of ``C(s) = a / (s + a)`` [rad/s], > 0.
    kp, ki, kd : float
        PID augmentation gains (all zero: the plain L1 loop, eq. 6.10).

    Returns
    -------
    control.TransferFunction
        ``L(s)``, minimal (the plant pole at -1 cancels when a = 1).
    """
    if gamma <= 0 or filter_pole <= 0:
        raise ValueError("gamma and filter_pole must be positive")
    s = ct.tf("s")
    c = filter_pole / (s + filter_pole)
    denominator = s * (s + 1) + gamma * (1 - c)
    numerator = gamma * c
    if kp or ki or kd:
        numerator = numerator + (s + gamma / (s + 1)) * _pid_operator(kp, ki, kd)
    return ct.minreal(numerator / denominator, verbose=False)


def nominal_l1_loop(gamma: float, filter_pole: float) -> ct.TransferFunction:
    """Loop transfer function of the plain L1 example, ``Gamma C / (s (s + 1) + Gamma (1 - C))`` (eq. 6.10)."""
    return extended_l1_loop(gamma, filter_pole)


def _finite_or_none(value: float, convert: Callable[[float], float]) -> float | None:
    return float(convert(value)) if math.isfinite(value) and value > 0 else None


def _closed_loop_stable(loop: ct.LTI) -> bool:
    poles = ct.feedback(loop, 1).poles()
    if loop.isdtime(strict=True):
        return bool(np.all(np.abs(poles) < 1.0))
    return bool(np.all(poles.real < 0.0))


def loop_margins(loop: ct.LTI) -> Margins:
    """Gain and phase margins of a SISO loop ``L`` (continuous or discrete, negative feedback).

    Uses ``control.stability_margins`` (the smallest margin over all crossovers).

    Parameters
    ----------
    loop : control.TransferFunction or control.StateSpace
        Open-loop transfer function, loop broken where the margins are wanted.

    Returns
    -------
    Margins
        ``gain_margin_db``/``phase_margin_deg`` are None when infinite.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control warns on poles at the origin
        gm, pm, _sm, w_pc, w_gc, _wms = ct.stability_margins(loop)
    gm_db = _finite_or_none(gm, lambda g: 20.0 * math.log10(g))
    pm_deg = float(pm) if math.isfinite(pm) else None
    return Margins(
        gain_margin_db=gm_db,
        phase_margin_deg=pm_deg,
        phase_crossover_rad_s=float(w_pc) if gm_db is not None and math.isfinite(w_pc) else None,
        gain_crossover_rad_s=float(w_gc) if pm_deg is not None and math.isfinite(w_gc) else None,
        closed_loop_stable=_closed_loop_stable(loop),
    )


def extended_l1_margins(gamma: float, filter_pole: float, kp: float, ki: float, kd: float) -> ExtendedL1Margins:
    """Margins of the extended L1 loop (eq. 6.9) and of the plain L1 loop (eq. 6.10), Tables 6.1-6.5.

    Parameters
    ----------
    gamma : float
        Adaptation gain.
    filter_pole : float
        ``a`` of ``C(s) = a / (s + a)`` [rad/s].
    kp, ki, kd : float
        PID augmentation gains.

    Returns
    -------
    ExtendedL1Margins
    """
    extended = loop_margins(extended_l1_loop(gamma, filter_pole, kp, ki, kd))
    nominal = loop_margins(nominal_l1_loop(gamma, filter_pole))
    return ExtendedL1Margins(**extended.model_dump(), nominal=nominal, gamma=gamma,
                             filter_pole_rad_s=filter_pole, kp=kp, ki=ki, kd=kd)


def _frequency_grid(loops: Mapping[str, ct.LTI]) -> np.ndarray:
    nyquist = min((math.pi / lp.dt for lp in loops.values() if lp.isdtime(strict=True)), default=None)
    top = 0.999 * nyquist if nyquist else 1e5
    grids = [np.logspace(-3, math.log10(top), 4000)]
    # Lightly damped poles (eq. 6.10 has a resonance near sqrt(Gamma) with damping ~1/sqrt(Gamma))
    # need points spaced by their bandwidth, which no affordable log grid gives.
    for loop in loops.values():
        poles = loop.poles()
        if loop.isdtime(strict=True):
            poles = np.log(poles[np.abs(poles) > 0]) / loop.dt
        for p in poles:
            w0, width = abs(p), abs(p.real)
            if 0 < width < 0.05 * w0 < top:
                grids.append(w0 + width * np.linspace(-30.0, 30.0, 601))
    omega = np.unique(np.concatenate(grids))
    return omega[(omega > 0) & (omega <= top)]


def nyquist_plot(loops: Mapping[str, ct.LTI], path: str | Path, *, title: str = "",
                 xlim: tuple[float, float] = (-1.5, 1.5), ylim: tuple[float, float] = (-2.0, 1.5)) -> Path:
    """Write a Nyquist plot of one or more loops to a PNG file.

    The window defaults to Fig. 6.5's (-1.5..1.5 x -2..1.5): the curves of integrating loops
    leave it at low frequency, where nothing decides stability.

    Parameters
    ----------
    loops : mapping of label to control.LTI
        Loop transfer functions.
    path : str or Path
        Output PNG.
    title : str
    xlim, ylim : tuple of float
        Plot window (real and imaginary axes).

    Returns
    -------
    Path
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    omega = _frequency_grid(loops)
    fig = Figure(figsize=(6.4, 5.6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for label, loop in loops.items():
        points = np.squeeze(loop(np.exp(1j * omega * loop.dt) if loop.isdtime(strict=True) else 1j * omega))
        line, = ax.plot(points.real, points.imag, label=label)
        ax.plot(points.real, -points.imag, color=line.get_color(), linestyle=":")  # negative frequencies
    ax.plot([-1.0], [0.0], "r+", markersize=12, label="critical point -1")
    ax.axhline(0.0, color="0.7", linewidth=0.5)
    ax.axvline(0.0, color="0.7", linewidth=0.5)
    ax.set(xlim=xlim, ylim=ylim, xlabel="Real axis", ylabel="Imaginary axis", title=title)
    ax.legend(loc="lower right")
    ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=100)
    return path


def extended_l1_nyquist(gamma: float, filter_pole: float, kp: float, ki: float, kd: float,
                        path: str | Path) -> Path:
    """Fig. 6.5: Nyquist plots of the plain (eq. 6.10) and PID-extended (eq. 6.9) L1 loops."""
    loops = {
        "Classical L1 controller": nominal_l1_loop(gamma, filter_pole),
        "PID extended L1 controller": extended_l1_loop(gamma, filter_pole, kp, ki, kd),
    }
    title = f"Gamma = {gamma:g}, C(s) = {filter_pole:g}/(s+{filter_pole:g}), KP {kp:g}, KI {ki:g}, KD {kd:g}"
    return nyquist_plot(loops, path, title=title)


# --------------------------------------------------------------------------------------
# Vehicle PID loops
# --------------------------------------------------------------------------------------
def axis_plant(axis: Axis, *, vehicle: VehicleParams | None = None) -> ct.TransferFunction:
    """Continuous linearised plant of one axis, from force/torque to depth/pitch.

    depth: ``1 / (M_z s^2 + D_z s)``; pitch: ``1 / (I_y s^2 + D_theta s + W z_G)``
    (eq. 3.10-3.13 at theta = 0, body and earth frames agree), from
    :class:`~acrov_core.plant.reduced_model.ReducedModel`.

    Parameters
    ----------
    axis : {"depth", "pitch"}
    vehicle : acrov_core.plant.vehicle.VehicleParams, optional
        Defaults to the AC-ROV of App. E (3 kg, D_z 12 N s/m, I_y 0.0117 kg m^2,
        D_theta 0.17 N m s/rad, W z_G 0.6 N m).

    Returns
    -------
    control.TransferFunction
    """
    if vehicle is None:
        from acrov_core.plant.vehicle import VehicleParams

        vehicle = VehicleParams()
    model = ReducedModel.from_vehicle(vehicle)
    if axis == "depth":
        return ct.tf([1.0], list(model.heave_denominator))
    if axis == "pitch":
        return ct.tf([1.0], list(model.pitch_denominator))
    raise ValueError(f"axis must be 'depth' or 'pitch', not {axis!r}")


def pid_loop(kp: float, ki: float, kd: float, *, axis: Axis = "depth", period_s: float = 0.1,
             derivative_filter_s: float = 0.1, vehicle: VehicleParams | None = None) -> ct.TransferFunction:
    """Discrete loop transfer function of the vehicle PID, broken at the plant input.

    ``L(z) = z^-1 [(K_p + K_i T z / (z - 1)) P_y(z) + K_d alpha z / (z - (1 - alpha)) P_v(z)]``
    with ``P_y`` and ``P_v`` the zero-order-hold discretisations (exact) of the plant's
    position and rate outputs (``P(s)`` and ``s P(s)``), ``alpha = T / (T_f + T)``: the
    discrete laws of ``acrov_core.controllers.pid.PIDAxis`` fed with the sampled rate.

    Parameters
    ----------
    kp, ki, kd : float
        Gains [N/m, N/(m s), N s/m] (depth) or [N m/rad, ...] (pitch).
    axis : {"depth", "pitch"}
    period_s : float
        Control period T [s] (the sensors' 100 ms).
    derivative_filter_s : float
        Time constant T_f of the derivative's first-order filter [s] (0: none); the
        controller's default is 0.1 s.
    vehicle : acrov_core.plant.vehicle.VehicleParams, optional

    Returns
    -------
    control.TransferFunction
        Discrete, sampling time ``period_s``.
    """
    if period_s <= 0 or derivative_filter_s < 0:
        raise ValueError("period_s must be positive and derivative_filter_s non-negative")
    plant = axis_plant(axis, vehicle=vehicle)
    s = ct.tf("s")
    position = ct.c2d(plant, period_s, "zoh")
    rate = ct.c2d(ct.minreal(s * plant, verbose=False), period_s, "zoh")
    z = ct.tf([1.0, 0.0], [1.0], period_s)
    alpha = period_s / (derivative_filter_s + period_s)
    law = (kp + ki * period_s * z / (z - 1)) * position + kd * alpha * z / (z - (1 - alpha)) * rate
    return ct.minreal(law / z, verbose=False)


def pid_loop_margins(kp: float, ki: float, kd: float, *, axis: Axis = "depth", period_s: float = 0.1,
                     derivative_filter_s: float = 0.1, vehicle: VehicleParams | None = None) -> Margins:
    """Margins of the discrete vehicle PID loop (see :func:`pid_loop`).

    Parameters
    ----------
    kp, ki, kd : float
        PID gains.
    axis : {"depth", "pitch"}
    period_s : float
        Control period [s].
    derivative_filter_s : float
        Derivative filter time constant [s].
    vehicle : acrov_core.plant.vehicle.VehicleParams, optional

    Returns
    -------
    Margins
        Crossover frequencies in rad/s.
    """
    return loop_margins(pid_loop(kp, ki, kd, axis=axis, period_s=period_s,
                                 derivative_filter_s=derivative_filter_s, vehicle=vehicle))
