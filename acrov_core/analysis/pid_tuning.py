"""PID tuning from an open-loop step response (thesis ch. 4.2.2, Fig. 4.2-4.3, Table 4.1).

Pure math on sampled responses; running the step test on the vehicle is not done here.

Integrator plus dead time (IPDT, eq. 4.3, Fig. 4.2)
    ``G(s) = a / (s L) exp(-s L) = K exp(-s L) / s`` with ``K = a / L``. The tangent to the
    response's straight asymptote crosses the initial value at ``t_step + L`` and, at the
    step time, lies ``a u0`` below it (u0 the step amplitude). Visioli's (2001) rules
    (Table 4.1): PID ``K_p = a3 / (K L)``, ``T_i = a4 L``, ``T_d = a5 L``; PD
    ``K_p = a1 / (K L)``, ``T_d = a2 L``; ``K_i = K_p / T_i``, ``K_d = K_p T_d`` (eq. 4.2).
    The thesis' depth gains (ISTSE: K_p 4.89, K_i 0.46, K_d 13.92) correspond to
    ``a = 1.34 / 4.89 = 0.274`` and ``L = 13.92 / (4.89 * 0.49) = 5.81 s``, and then
    predict ``K_i = 4.89 / (1.83 * 5.81) = 0.460``, as printed.
S-shaped response (Fig. 4.3), Ziegler-Nichols open loop
    The tangent at the inflection point (steepest slope) crosses the initial value at
    ``t_step + T_u`` and the final value ``T_a`` later; ``K_p = 1.2 T_a / (K T_u)``,
    ``T_i = 2 T_u``, ``T_d = 0.5 T_u`` with ``K`` the static gain (the thesis prints the
    rule for ``K = 1``). The rule ties the gains: ``K_i K_d = K_p^2 / 4``; the thesis' pitch
    gains (0.1, 0.3, 0.05) do not satisfy it, so they were not taken from it as printed.

Times in seconds; gains in the units of output per input (e.g. N/m for depth from a force step).
"""

from __future__ import annotations

from typing import Literal, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "Criterion",
    "CRITERIA",
    "IPDT_PID_COEFFICIENTS",
    "IPDT_PD_COEFFICIENTS",
    "IPDTModel",
    "SShapedModel",
    "PIDGainSet",
    "fit_ipdt",
    "fit_s_shaped",
    "ipdt_step_response",
    "ipdt_pid_gains",
    "ipdt_pd_gains",
    "ziegler_nichols_open_loop",
]

Criterion = Literal["ISE", "ITSE", "ISTSE"]

#: The tuning assistant's criteria: Table 4.1's three (lower case) or "zn", open-loop Ziegler-Nichols.
CRITERIA = ("ise", "itse", "istse", "zn")

IPDT_PID_COEFFICIENTS: dict[str, tuple[float, float, float]] = {
    # Table 4.1 (Visioli 2001), PID columns (a3, a4, a5)
    "ISE": (1.37, 1.49, 0.59),
    "ITSE": (1.36, 1.66, 0.53),
    "ISTSE": (1.34, 1.83, 0.49),
}
IPDT_PD_COEFFICIENTS: dict[str, tuple[float, float]] = {
    # Table 4.1, PD columns (a1, a2)
    "ISE": (1.03, 0.49),
    "ITSE": (0.96, 0.45),
    "ISTSE": (0.9, 0.45),
}


class IPDTModel(BaseModel):
    """Integrator plus dead time ``K exp(-s L) / s`` (eq. 4.3)."""

    model_config = ConfigDict(frozen=True)

    gain_per_s: float = Field(description="K = a / L: output rate per unit input [output/(input s)]")
    dead_time_s: float = Field(gt=0, description="L: dead time [s]")

    @property
    def a(self) -> float:
        """``a = K L``, the tangent's intercept per unit input (Fig. 4.2)."""
        return self.gain_per_s * self.dead_time_s


class SShapedModel(BaseModel):
    """Tangent construction on an S-shaped step response (Fig. 4.3)."""

    model_config = ConfigDict(frozen=True)

    delay_time_s: float = Field(gt=0, description="T_u: step to the tangent's crossing of the initial value [s]")
    rise_time_s: float = Field(gt=0, description="T_a: tangent from initial to final value [s]")
    static_gain: float = Field(description="K: final change of the output per unit input")


class PIDGainSet(BaseModel):
    """PID gains in the parallel form of eq. 4.1 and the times of eq. 4.2."""

    model_config = ConfigDict(frozen=True)

    rule: str
    kp: float
    ki: float
    kd: float
    ti_s: float | None = Field(description="Integral time T_i [s]; None for a PD")
    td_s: float = Field(description="Derivative time T_d [s]")


def _arrays(t: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size < 5:
        raise ValueError("t and y must be 1-D of the same length (at least 5 samples)")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t must be strictly increasing")
    return t, y


def _initial_value(t: NDArray[np.float64], y: NDArray[np.float64], step_time_s: float) -> float:
    before = y[t <= step_time_s]
    return float(before.mean()) if before.size else float(y[0])


def _smoothed_slope(t: NDArray[np.float64], y: NDArray[np.float64], smooth_samples: int) -> NDArray[np.float64]:
    """dy/dt by central differences after a centred moving average (noise)."""
    if smooth_samples > 1:
        kernel = np.ones(smooth_samples) / smooth_samples
        pad = smooth_samples // 2
        y = np.convolve(np.pad(y, (pad, smooth_samples - 1 - pad), mode="edge"), kernel, mode="valid")
    result: np.ndarray = np.gradient(y, t)
    return result


def _line_fit(t: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float]:
    slope, intercept = np.polyfit(t, y, 1)
    return float(slope), float(intercept)


def fit_ipdt(t: ArrayLike, y: ArrayLike, *, step_time_s: float = 0.0, step_amplitude: float = 1.0,
             tail_fraction: float = 0.5, deviation_tolerance: float = 1e-4) -> IPDTModel:
    """Fit ``K exp(-s L) / s`` to a step response by the tangent of Fig. 4.2.

    The tangent is the straight asymptote of the integrating response: a least-squares line
    first through the last ``tail_fraction`` of the samples after the step, then through the
    longest final stretch that stays within ``max(4 sigma, deviation_tolerance * range)`` of
    it (sigma: the tail's residual noise). No differentiation, so noise does not pick the
    tangent.

    Parameters
    ----------
    t, y : array_like
        Sample times [s] and output.
    step_time_s : float
        Time of the input step [s].
    step_amplitude : float
        Input step size u0 (non-zero).
    tail_fraction : float
        Share of the post-step samples taken as surely on the asymptote.
    deviation_tolerance : float
        Distance from the line, relative to the response's range, still counted as on it.

    Returns
    -------
    IPDTModel

    Raises
    ------
    ValueError
        If the response does not move, or the tangent gives no positive dead time.
    """
    t, y = _arrays(t, y)
    if step_amplitude == 0:
        raise ValueError("step_amplitude must be non-zero")
    if not 0.0 < tail_fraction <= 1.0:
        raise ValueError("tail_fraction must be in (0, 1]")
    y0 = _initial_value(t, y, step_time_s)
    after = np.flatnonzero(t > step_time_s)
    span = float(np.ptp(y[after])) if after.size else 0.0
    if after.size < 4 or span == 0.0:
        raise ValueError("the response does not move after the step: no IPDT model")
    tail = after[-max(3, int(tail_fraction * after.size)):]
    m, q = _line_fit(t[tail], y[tail])
    sigma = float(np.std(y[tail] - (m * t[tail] + q)))
    off_line = np.abs(y[after] - (m * t[after] + q)) > max(4.0 * sigma, deviation_tolerance * span)
    first = after[np.flatnonzero(off_line)[-1] + 1] if off_line.any() else after[0]
    m, q = _line_fit(t[first:], y[first:])
    dead_time = (y0 - q) / m - step_time_s  # where the tangent meets the initial value
    if not dead_time > 0:
        raise ValueError(f"the tangent gives no positive dead time (L = {dead_time:.3g} s): not an IPDT response")
    return IPDTModel(gain_per_s=m / step_amplitude, dead_time_s=dead_time)


def fit_s_shaped(t: ArrayLike, y: ArrayLike, *, step_time_s: float = 0.0, step_amplitude: float = 1.0,
                 final_value: float | None = None, smooth_samples: int = 5, window_samples: int = 5
                 ) -> SShapedModel:
    """Read ``T_u`` and ``T_a`` from an S-shaped step response (Fig. 4.3).

    Parameters
    ----------
    t, y : array_like
        Sample times [s] and output.
    step_time_s : float
        Time of the input step [s].
    step_amplitude : float
        Input step size u0 (non-zero).
    final_value : float, optional
        Settled output; default: mean of the last 5 % of the samples.
    smooth_samples : int
        Moving-average width before differentiating.
    window_samples : int
        Half-width of the line fit around the inflection point.

    Returns
    -------
    SShapedModel
    """
    t, y = _arrays(t, y)
    if step_amplitude == 0:
        raise ValueError("step_amplitude must be non-zero")
    y0 = _initial_value(t, y, step_time_s)
    y_end = float(final_value) if final_value is not None else float(y[-max(1, t.size // 20):].mean())
    change = y_end - y0
    if change == 0:
        raise ValueError("the response does not move")
    slope = np.sign(change) * _smoothed_slope(t, y, smooth_samples)
    slope[t <= step_time_s] = -np.inf
    k = int(np.argmax(slope))
    lo, hi = max(0, k - window_samples), min(t.size, k + window_samples + 1)
    m, q = _line_fit(t[lo:hi], y[lo:hi])
    t_start = (y0 - q) / m
    delay, rise = t_start - step_time_s, change / m
    if not (delay > 0 and rise > 0):
        raise ValueError(f"tangent construction failed (T_u = {delay:.3g} s, T_a = {rise:.3g} s)")
    return SShapedModel(delay_time_s=delay, rise_time_s=rise, static_gain=change / step_amplitude)


def ipdt_step_response(model: IPDTModel, t: ArrayLike, *, step_time_s: float = 0.0,
                       step_amplitude: float = 1.0, lag_s: float = 0.0) -> NDArray[np.float64]:
    """Step response of ``K exp(-s L) / (s (lag s + 1))`` (exact; ``lag_s = 0``: pure IPDT).

    A test signal for :func:`fit_ipdt`; with a lag the asymptote's dead time is ``L + lag``.

    Parameters
    ----------
    model : IPDTModel
    t : array_like
        Sample times [s].
    step_time_s, step_amplitude : float
        Step time [s] and size.
    lag_s : float
        Time constant of an extra first-order lag [s].

    Returns
    -------
    ndarray
    """
    tau = np.clip(np.asarray(t, dtype=float) - step_time_s - model.dead_time_s, 0.0, None)
    ramp = tau if lag_s <= 0 else tau - lag_s * (1.0 - np.exp(-tau / lag_s))
    return model.gain_per_s * step_amplitude * ramp


def _gain_set(rule: str, kp: float, ti: float | None, td: float) -> PIDGainSet:
    return PIDGainSet(rule=rule, kp=kp, ki=0.0 if ti is None else kp / ti, kd=kp * td, ti_s=ti, td_s=td)


def ipdt_pid_gains(model: IPDTModel, criterion: Criterion = "ISTSE") -> PIDGainSet:
    """PID gains of Table 4.1 for an IPDT model: ``K_p = a3/(K L)``, ``T_i = a4 L``, ``T_d = a5 L``.

    Parameters
    ----------
    model : IPDTModel
    criterion : {"ISE", "ITSE", "ISTSE"}
        The thesis uses ISTSE.

    Returns
    -------
    PIDGainSet
    """
    a3, a4, a5 = _coefficients(IPDT_PID_COEFFICIENTS, criterion)
    big_l = model.dead_time_s
    return _gain_set(f"IPDT PID {criterion}", a3 / (model.gain_per_s * big_l), a4 * big_l, a5 * big_l)


def ipdt_pd_gains(model: IPDTModel, criterion: Criterion = "ISTSE") -> PIDGainSet:
    """PD gains of Table 4.1 for an IPDT model: ``K_p = a1/(K L)``, ``T_d = a2 L``.

    Parameters
    ----------
    model : IPDTModel
    criterion : {"ISE", "ITSE", "ISTSE"}

    Returns
    -------
    PIDGainSet
        ``ki = 0`` and ``ti_s = None``.
    """
    a1, a2 = _coefficients(IPDT_PD_COEFFICIENTS, criterion)
    big_l = model.dead_time_s
    return _gain_set(f"IPDT PD {criterion}", a1 / (model.gain_per_s * big_l), None, a2 * big_l)


def _coefficients(table: Mapping[str, tuple[float, ...]], criterion: str) -> tuple[float, ...]:
    try:
        return table[criterion]
    except KeyError:
        raise ValueError(f"criterion must be one of {sorted(table)}, not {criterion!r}") from None


def ziegler_nichols_open_loop(rise_time_s: float, delay_time_s: float, *, process_gain: float = 1.0) -> PIDGainSet:
    """Open-loop Ziegler-Nichols PID: ``K_p = 1.2 T_a / (K T_u)``, ``T_i = 2 T_u``, ``T_d = 0.5 T_u``.

    Parameters
    ----------
    rise_time_s : float
        T_a [s] (Fig. 4.3).
    delay_time_s : float
        T_u [s].
    process_gain : float
        Static gain K of the response (the thesis' printed rule has K = 1).

    Returns
    -------
    PIDGainSet
    """
    if rise_time_s <= 0 or delay_time_s <= 0 or process_gain == 0:
        raise ValueError("T_a and T_u must be positive and the process gain non-zero")
    kp = 1.2 * rise_time_s / (process_gain * delay_time_s)
    return _gain_set("Ziegler-Nichols open loop", kp, 2.0 * delay_time_s, 0.5 * delay_time_s)
