"""The thesis' comparison metrics (ch. 8.7, Table 8.3) computed from a run's time series.

Definitions
-----------
The project's definitions, implemented exactly; ``docs/metrics.md`` holds the same text.

- Depth is the depth of the top of the hull, where the pressure sensor is taken to be: 0 at
  the surface, positive down. Errors are the true value minus the reference.
- Reference changes are read from the reference columns: the reference is changing between
  two consecutive samples that differ by more than 1e-9 (m or rad). The first reference
  change of an axis starts at the last sample before its reference first changes (t = 0 s
  for the thesis' depth, t = 20 s for its pitch); the first level is the value at which the
  reference next stays constant, reached at the first sample of that constant stretch; the
  next reference change starts at the last sample of that stretch (or the end of the run).
  A run whose reference never changes is all first level, from its first sample.
- Settling time, per DOF, of the first level: from the start of the first reference change to
  the first time after which the error stays within the band (depth 2 cm, pitch 1 deg) until
  the next reference change; null if never. Our clarification: the settling instant cannot
  precede the moment the reference reaches the first level (a controller that tracks the
  ramp perfectly settles at the end of the ramp).
- Steady-state maximum error and RMSE: over [settling instant, end of run], ramps included,
  impact windows of that DOF (from each impact to its recovery, or to the end of the run if
  it never recovers) excluded. If the DOF never settles they are computed from the moment
  the reference reaches the first level instead; null if it never reaches it.
- RMS force: sqrt(mean((F5 + F6)^2)) over the whole run, with F5, F6 the actual forces of the
  vertical thrusters (positive down).
- Input noise: the largest |F_i - F_i,smooth| over both vertical thrusters after the depth
  settling instant (the same fallback as the steady-state metrics), with F_i,smooth a centred
  1 s moving average (the mean of the samples within 0.5 s either side); samples within
  0.5 s of either end of the run, whose window is cut short, are left out.
- Saturation fraction: per vertical thruster, the fraction of control periods at its limit
  (its command was saturated).
- Per impact: recovery time from the impact's start until the depth error is back within
  2 cm and stays there for 2 s (pitch: 1 deg); the 2 s must lie inside the run, else null.
  Maximum overshoot: the largest |error| from the impact's start to its recovery (to the end
  of the run if it never recovers).
- Surfaced: depth < 0 at any time after the first depth level has first been reached, i.e.
  after the vehicle's depth first comes within 2 cm of the first level or passes it, while
  the reference is deeper than the 2 cm band (a plan that ends at the surface, as a dam
  scan's return does, reaches it without "surfacing").
- Depth error at 15 s: depth minus reference at t = 15 s (linear between samples); null if
  the run is shorter.
- Non-finite samples (a diverged run) count as outside every band and are left out of every
  maximum and mean; a metric with no finite sample to use is null.

Times are in seconds, depths in metres, angles in radians, forces in newtons.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from acrov_core.jsonable import finite_or_none
from .thesis_data import THESIS_TABLE_8_3, ThesisEntry
from acrov_core.recording.timeseries import ImpactRecord, TimeSeries

__all__ = [
    "DEPTH_BAND_M",
    "PITCH_BAND_RAD",
    "RECOVERY_HOLD_S",
    "SMOOTHING_WINDOW_S",
    "ERROR_AT_S",
    "FirstLevel",
    "first_level",
    "settling_index",
    "recovery_index",
    "moving_average",
    "DepthMetrics",
    "PitchMetrics",
    "ImpactMetrics",
    "RunMetrics",
    "compute_metrics",
    "ThesisEntry",
    "THESIS_TABLE_8_3",
]


#: Settling and recovery band of the depth error [m].
DEPTH_BAND_M = 0.02
#: Settling and recovery band of the pitch error [rad].
PITCH_BAND_RAD = math.radians(1.0)
#: How long the error must stay in its band after an impact [s].
RECOVERY_HOLD_S = 2.0
#: Span of the centred moving average of the input noise [s].
SMOOTHING_WINDOW_S = 1.0
#: Time of the depth error the thesis' first level is programmed for [s] (ch. 8.7).
ERROR_AT_S = 15.0
_REF_TOL = 1e-9
_TIME_TOL = 1e-6
# An error of exactly the band is inside it, whatever the rounding of depth - reference.
_BAND_TOL = 1e-12


# --- building blocks -------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class FirstLevel:
    """The first level of one axis's reference (indices into the run's samples).

    ``start`` is the last sample before the first change, ``reached`` the first sample at the
    first level (None if the run ends first), ``next_change`` the last sample before the next
    change (the last sample of the run if none).
    """

    start: int
    reached: int | None
    next_change: int
    level: float


def first_level(ref: np.ndarray) -> FirstLevel | None:
    """The first reference change of one axis and its level; None for an empty run.

    Parameters
    ----------
    ref : ndarray
        Reference column [m or rad], one value per control period.
    """
    n = len(ref)
    if n == 0:
        return None
    moving = np.abs(np.diff(ref)) > _REF_TOL  # interval k joins samples k and k+1
    changes = np.flatnonzero(moving)
    if changes.size == 0:
        return FirstLevel(start=0, reached=0, next_change=n - 1, level=float(ref[0]))
    start = int(changes[0])
    steady = np.flatnonzero(~moving[start:]) + start
    if steady.size == 0:
        return FirstLevel(start=start, reached=None, next_change=n - 1, level=float(ref[-1]))
    reached = int(steady[0])
    later = changes[changes > reached]
    next_change = int(later[0]) if later.size else n - 1
    return FirstLevel(start=start, reached=reached, next_change=next_change, level=float(ref[reached]))


def settling_index(error: np.ndarray, band: float, begin: int, end: int) -> int | None:
    """First index i in [begin, end] after which |error| <= band up to ``end``; None if never.

    Non-finite errors count as outside the band.
    """
    if begin > end:
        return None
    inside = np.abs(error[begin:end + 1]) <= band + _BAND_TOL
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        return begin
    last = int(outside[-1]) + begin
    return None if last == end else last + 1


def recovery_index(t: np.ndarray, error: np.ndarray, band: float, begin: int,
                   hold_s: float = RECOVERY_HOLD_S) -> int | None:
    """First index i >= begin from which |error| <= band for ``hold_s`` inside the run; None if never.

    A sample inside the band starts a recovery when the next sample outside it comes more than
    ``hold_s`` later; when none comes, the recovery needs ``hold_s`` left before the run's end
    (and no later start has more). Vectorised over the samples (a loop over them cost about
    1.5 ms a run of a campaign's four pushes); the comparisons are the same floats.
    """
    n = len(t)
    if begin >= n:
        return None
    inside = np.abs(error) <= band + _BAND_TOL
    bad = np.flatnonzero(~inside)
    starts = np.flatnonzero(inside[begin:]) + begin
    if starts.size == 0:
        return None
    k = np.searchsorted(bad, starts)
    followed = k < bad.size  # False from some start on: the bad samples all lie before it
    next_bad_t = t[bad[np.minimum(k, bad.size - 1)]] if bad.size else np.zeros(starts.size)
    held = followed & (next_bad_t - t[starts] > hold_s + _TIME_TOL)
    decided = held | ~followed
    if not decided.any():
        return None
    first = int(np.argmax(decided))
    i = int(starts[first])
    if followed[first] or t[-1] - t[i] >= hold_s - _TIME_TOL:
        return i
    return None


def moving_average(t: np.ndarray, x: np.ndarray, window_s: float = SMOOTHING_WINDOW_S) -> np.ndarray:
    """Centred moving average: the mean of the samples within ``window_s / 2`` of each time.

    Non-finite samples are left out of the means (NaN where a window has none).
    """
    finite = np.isfinite(x)
    csum = np.concatenate([[0.0], np.cumsum(np.where(finite, x, 0.0))])
    ccount = np.concatenate([[0], np.cumsum(finite)])
    lo = np.searchsorted(t, t - 0.5 * window_s - _TIME_TOL, side="left")
    hi = np.searchsorted(t, t + 0.5 * window_s + _TIME_TOL, side="right")
    count = ccount[hi] - ccount[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, (csum[hi] - csum[lo]) / np.maximum(count, 1), np.nan)


def _max_abs(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.max(np.abs(x))) if x.size else None


def _rms(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(math.sqrt(np.mean(x * x))) if x.size else None


# --- result models -------------------------------------------------------------------------

class DepthMetrics(BaseModel):
    """Depth metrics of a run [s, m]; None when not reached (module docstring)."""

    model_config = ConfigDict(frozen=True)

    settling_time_s: float | None
    ss_max_error_m: float | None
    ss_rmse_m: float | None
    error_at_15s_m: float | None


class PitchMetrics(BaseModel):
    """Pitch metrics of a run [s, rad]; None when not reached."""

    model_config = ConfigDict(frozen=True)

    settling_time_s: float | None
    ss_max_error_rad: float | None
    ss_rmse_rad: float | None


class ImpactMetrics(BaseModel):
    """Recovery from one impact [s, N s, m, rad]; None when never recovered or not in the run."""

    model_config = ConfigDict(frozen=True)

    t_s: float
    impulse_ns: float
    recovery_time_s: float | None
    max_overshoot_m: float | None
    pitch_recovery_time_s: float | None
    pitch_max_overshoot_rad: float | None


class RunMetrics(BaseModel):
    """All the metrics of a run: the JSON of ``acrov run --json`` minus the run's identity."""

    model_config = ConfigDict(frozen=True)

    depth: DepthMetrics
    pitch: PitchMetrics
    rms_force_n: float | None
    input_noise_n: float | None
    saturation_fraction: tuple[float, float] = Field(description="Thrusters 5 and 6")
    surfaced: bool
    impacts: list[ImpactMetrics]


# --- computation ---------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class _Axis:
    """One DOF's settling analysis."""

    level: FirstLevel | None
    settle: int | None
    settling_time_s: float | None

    @property
    def steady_from(self) -> int | None:
        """Where the steady-state window starts: settling, else the first level's reach."""
        if self.settle is not None:
            return self.settle
        return self.level.reached if self.level is not None else None


def _axis(t: np.ndarray, ref: np.ndarray, error: np.ndarray, band: float) -> _Axis:
    level = first_level(ref)
    if level is None or level.reached is None:
        return _Axis(level, None, None)
    settle = settling_index(error, band, level.reached, level.next_change)
    return _Axis(level, settle, None if settle is None else float(t[settle] - t[level.start]))


def _impact_window(t: np.ndarray, error: np.ndarray, band: float, impact: ImpactRecord,
                   hold_s: float) -> tuple[int, int, int | None]:
    """(first index, end index exclusive of the window, recovery index or None)."""
    begin = int(np.searchsorted(t, impact.t_s - _TIME_TOL, side="left"))
    rec = recovery_index(t, error, band, begin, hold_s)
    return begin, (len(t) if rec is None else rec), rec


def _steady_stats(error: np.ndarray, begin: int | None,
                  windows: list[tuple[int, int]]) -> tuple[float | None, float | None]:
    """(max |error|, RMSE) from ``begin`` to the end, impact windows [a, b) left out."""
    if begin is None:
        return None, None
    mask = np.zeros(len(error), dtype=bool)
    mask[begin:] = True
    for a, b in windows:
        mask[a:b] = False
    e = error[mask]
    return _max_abs(e), _rms(e)


def _surfaced(depth: np.ndarray, reference: np.ndarray, level: FirstLevel | None, band: float) -> bool:
    if level is None or depth.size == 0:
        return False
    direction = 1.0 if level.level >= depth[0] or not math.isfinite(depth[0]) else -1.0
    offset = depth - level.level
    reached = np.flatnonzero((np.abs(offset) <= band + _BAND_TOL) | (direction * offset >= 0.0))
    if reached.size == 0:
        return False
    after = slice(reached[0], None)
    return bool(np.any((depth[after] < 0.0) & (reference[after] > band + _BAND_TOL)))


def compute_metrics(ts: TimeSeries, *, depth_band_m: float = DEPTH_BAND_M, pitch_band_rad: float = PITCH_BAND_RAD,
                    hold_s: float = RECOVERY_HOLD_S, smoothing_window_s: float = SMOOTHING_WINDOW_S) -> RunMetrics:
    """The metrics of one run (definitions in the module docstring and ``docs/metrics.md``).

    Parameters
    ----------
    ts : TimeSeries
        The run: true depth (top of the hull) and pitch, their references, the actual thrust
        ``thrust_n[:, 4:6]`` of thrusters 5 and 6 (positive down), ``saturated[:, 4:6]`` and
        the impacts.
    depth_band_m, pitch_band_rad : float
        Settling and recovery bands [m, rad] (2 cm, 1 deg).
    hold_s : float
        Time the error must stay in band to count as recovered [s] (2 s).
    smoothing_window_s : float
        Span of the centred moving average of the input noise [s] (1 s).
    """
    t = np.asarray(ts.t_s, dtype=float)
    n = len(t)
    depth = np.asarray(ts.depth_m, dtype=float)
    e_z = depth - np.asarray(ts.ref_depth_m, dtype=float)
    e_th = np.asarray(ts.pitch_rad, dtype=float) - np.asarray(ts.ref_pitch_rad, dtype=float)
    width = max(6, *ts.front_columns, *ts.rear_columns) if n == 0 else -1  # an empty run keeps its shape
    thrust = np.asarray(ts.thrust_n, dtype=float).reshape(n, width)
    saturated = np.asarray(ts.saturated, dtype=bool).reshape(n, width)
    front, rear = list(ts.front_columns), list(ts.rear_columns)
    if front == [4] and rear == [5]:  # the AC-ROV's pair: the columns themselves (the same floats as ever)
        f, sat = thrust[:, 4:6], saturated[:, 4:6]
    else:  # a general geometry: the front and rear vertical thrusters summed, either saturated
        f = np.column_stack([thrust[:, front].sum(axis=1), thrust[:, rear].sum(axis=1)])
        sat = np.column_stack([saturated[:, front].any(axis=1), saturated[:, rear].any(axis=1)])

    z_axis = _axis(t, np.asarray(ts.ref_depth_m, dtype=float), e_z, depth_band_m)
    th_axis = _axis(t, np.asarray(ts.ref_pitch_rad, dtype=float), e_th, pitch_band_rad)

    impacts, z_windows, th_windows = [], [], []
    for imp in ts.impacts:
        zb, ze, zr = _impact_window(t, e_z, depth_band_m, imp, hold_s)
        tb, te, tr = _impact_window(t, e_th, pitch_band_rad, imp, hold_s)
        z_windows.append((zb, ze))
        th_windows.append((tb, te))
        impacts.append(ImpactMetrics(
            t_s=float(imp.t_s),
            impulse_ns=float(imp.impulse_ns),
            recovery_time_s=None if zr is None else float(t[zr] - imp.t_s),
            max_overshoot_m=_max_abs(e_z[zb:ze + 1]),  # the window includes its recovery sample
            pitch_recovery_time_s=None if tr is None else float(t[tr] - imp.t_s),
            pitch_max_overshoot_rad=_max_abs(e_th[tb:te + 1]),
        ))

    z_max, z_rmse = _steady_stats(e_z, z_axis.steady_from, z_windows)
    th_max, th_rmse = _steady_stats(e_th, th_axis.steady_from, th_windows)

    noise = None
    start = z_axis.steady_from
    if start is not None and n:
        # A cut window is not centred: its mean is biased by the last samples' own noise.
        full = (t >= t[0] + 0.5 * smoothing_window_s - _TIME_TOL) & (t <= t[-1] - 0.5 * smoothing_window_s + _TIME_TOL)
        full[:start] = False
        residual = [(f[:, i] - moving_average(t, f[:, i], smoothing_window_s))[full] for i in range(2)]
        noise = _max_abs(np.concatenate(residual))

    error_15 = None
    if n and t[0] - _TIME_TOL <= ERROR_AT_S <= t[-1] + _TIME_TOL:
        error_15 = finite_or_none(np.interp(ERROR_AT_S, t, e_z))

    return RunMetrics(
        depth=DepthMetrics(settling_time_s=z_axis.settling_time_s, ss_max_error_m=z_max, ss_rmse_m=z_rmse,
                           error_at_15s_m=error_15),
        pitch=PitchMetrics(settling_time_s=th_axis.settling_time_s, ss_max_error_rad=th_max, ss_rmse_rad=th_rmse),
        rms_force_n=_rms(f[:, 0] + f[:, 1]) if n else None,
        input_noise_n=noise,
        saturation_fraction=(float(sat[:, 0].mean()), float(sat[:, 1].mean())) if n else (0.0, 0.0),
        surfaced=_surfaced(depth, ts.ref_depth_m, z_axis.level, depth_band_m),
        impacts=impacts,
    )
