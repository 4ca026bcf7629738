"""Identification of the heave and pitch plant from a recording (output error, nonlinear least squares).

The model is the plant's own 1-DOF heave and pitch (:func:`acrov_core.plant.vehicle.state_derivative`
reduced to one axis, the vehicle fully submerged and level, Fossen's D(nu) = D_l + D_n |nu|,
Fossen 2011 eq. 6.61 per axis; the X_u u + X_u|u| u|u| of thesis eq. 3.21):

    (m + A33) w_dot  = -D33 w - D_n33 w |w| + (W - B) + tau_z             (heave, eq. 3.6-3.9 row 3)
    (Iy + A55) q_dot = -D55 q - D_n55 q |q| - W zG sin(theta) + tau_theta  (pitch, eq. 3.6-3.9 row 5)
    d_dot = w,  theta_dot = q

with the thrusters' heave force and pitch moment through the plant's geometry matrix,
tau_z = sum_i B[heave, i] F_i and tau_theta = sum_i B[pitch, i] F_i
(:func:`~acrov_core.plant.thrusters.allocation_matrix`; on the AC-ROV eq. 7.4's
tau_z = F5 + F6, tau_theta = L1 (F6 - F5), on the BlueROV2 Heavy its four vertical T200s). The
thrusters read are those with a heave or pitch entry (:func:`heave_pitch_rows`). Each
thruster's force F_i follows the recorded saturated command (``thrust_cmd`` columns) through
the plant's known characteristic (backlash ``hysteresis_n`` and dead zone ``dead_zone_n``,
:class:`~acrov_core.plant.thrusters.ThrusterBank`, not identified), a gain (``forward_gain`` on a
positive output, ``reverse_gain`` on a negative one, one value for all the thrusters read, the
vertical thrusters' mean to start; it is written back to those)
and the first-order lag ``time_constant_s`` (integrated exactly: F = u + (F0 - u) e^(-t/T)
within a control period). The depth d (top of the hull) and the pitch theta are simulated
over each segment from an initial state that is fitted with the parameters (two nuisance
parameters per segment and axis), and compared with the *measured* depth and pitch at the
row times less the sensors' latency (output error).

Scale. Divided by the inertia, the equations hold only ratios: depth and commands alone
cannot tell (m + A33, D33, D_n33, W - B, gain) from the same five times any factor. One of
them anchors the force scale: ``anchor="gain"`` (default) takes the thruster gains from the
plant file (bench-calibrated thrust, Fig. 7.4; the hold's W - B = -tau_z then follows) and
estimates the inertias; ``anchor="mass"`` takes m + A33 and Iy + A55 from the plant file and
estimates the gains. A free decay (no thrust) carries no force scale, so its damping is
absolute only with ``anchor="mass"``.

Fit: :func:`scipy.optimize.least_squares` (trust region reflective, bounds) on residuals
divided by the sensor's noise (``depth_noise_m``, ``angle_noise_rad`` and the quantum), so
heave and pitch weigh alike in a joint fit. Confidence: cov = s^2 (J^T J)^-1 at the solution,
s^2 = RSS / (N - p), 95 % intervals from Student's t; (J^T J)^-1 by SVD of the column-scaled
J, a direction with a singular value below 1e-7 of the largest counting as unbounded. A
parameter is *identifiable* when its interval is finite and its half-width at most half its
value or below its absolute resolution (:data:`PARAMETERS`).

Segments (:func:`find_segments`, rules in :class:`DetectionRules`): see ``docs/identification.md``.
Only what is passed in is read; nothing is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Literal, Sequence

import numpy as np
from scipy import optimize, stats

from acrov_core.experiments.plant_files import PlantSpec
from acrov_core.plant.thrusters import ThrusterBank, allocation_matrix, vertical_thrusters
from acrov_core.recording.timeseries import TimeSeries

__all__ = [
    "Axis",
    "Anchor",
    "AXES",
    "ANCHORS",
    "PARAMETERS",
    "ParameterInfo",
    "DetectionRules",
    "Segment",
    "Prior",
    "Estimate",
    "SegmentFit",
    "IdentificationResult",
    "IdentificationError",
    "HeavePitchRows",
    "heave_pitch_rows",
    "vertical_characteristic",
    "find_segments",
    "check_segments",
    "identify",
    "plant_values",
]

Axis = Literal["heave", "pitch"]
Anchor = Literal["gain", "mass"]
AXES: tuple[Axis, ...] = ("heave", "pitch")
ANCHORS: tuple[Anchor, ...] = ("gain", "mass")


class IdentificationError(ValueError):
    """The data cannot be identified as asked (no usable segment, a bad segment)."""


@dataclass(frozen=True)
class ParameterInfo:
    """One identified parameter: its plant-file key, axis, bounds [unit of the key] and resolution."""

    key: str
    axes: tuple[Axis, ...]
    low: float
    high: float
    scale: float
    resolution: float


#: Internal name -> its description. ``M`` and ``I`` are the *total* inertias m + A33 [kg] and
#: Iy + A55 [kg m^2] in the fit; they are reported under the added-mass keys as total minus rigid.
PARAMETERS: dict[str, ParameterInfo] = {
    "M": ParameterInfo("vehicle.added_mass_heave_kg", ("heave",), 0.05, 100.0, 5.0, 0.05),
    "Dl": ParameterInfo("vehicle.damping_heave_nspm", ("heave",), 0.0, 100.0, 1.0, 0.05),
    "Dn": ParameterInfo("vehicle.quadratic_damping_heave_ns2pm2", ("heave",), 0.0, 500.0, 10.0, 0.5),
    "F": ParameterInfo("vehicle.floatability_n", ("heave",), -10.0, 10.0, 1.0, 0.02),
    "I": ParameterInfo("vehicle.added_inertia_pitch_kgm2", ("pitch",), 1e-4, 1.0, 0.02, 5e-4),
    "Dq": ParameterInfo("vehicle.damping_pitch_nmsprad", ("pitch",), 0.0, 10.0, 0.05, 0.005),
    "Dnq": ParameterInfo("vehicle.quadratic_damping_pitch_nms2prad2", ("pitch",), 0.0, 10.0, 0.005, 5e-4),
    "R": ParameterInfo("vehicle.righting_moment_nm", ("pitch",), 0.0, 10.0, 0.5, 0.01),
    "T": ParameterInfo("thrusters.time_constant_s", ("heave", "pitch"), 0.0, 1.0, 0.2, 0.01),
    "Kf": ParameterInfo("thrusters.forward_gain", ("heave", "pitch"), 0.05, 5.0, 1.0, 0.02),
    "Kr": ParameterInfo("thrusters.reverse_gain", ("heave", "pitch"), 0.05, 5.0, 1.0, 0.02),
}

#: Lag pre-roll before a segment [s]: the thrust state at its start is simulated from this far back.
_PRE_ROLL_S = 5.0
#: Largest integration step [s] (RK4; the pitch period is about 1.2 s on the pool plant).
_H_MAX_S = 0.05
#: A singular value below this fraction of the largest is a direction the data do not fix.
_RCOND = 1e-7


@dataclass(frozen=True)
class DetectionRules:
    """The thresholds of :func:`find_segments` (SI units).

    Attributes
    ----------
    submerged_margin_m : float
        The hull's top (and the vertical propellers, pitch included) at least this far below
        the surface, and its bottom this far above the pool's.
    jump_heave_n, jump_pitch_nm : float
        A change of the thrusters' commanded heave force [N] / pitch moment [N m]
        (after the dead zone and backlash) between two rows that counts as a step.
    zero_heave_n, zero_pitch_nm : float
        At most this command counts as no thrust (a free decay).
    moving_m, moving_rad : float
        A free decay must move the measured depth [m] / pitch [rad] by at least this.
    hold_m, hold_rad : float
        A hold keeps the measured depth [m] / pitch [rad] within this range.
    min_duration_s, hold_min_duration_s, max_duration_s : float
        Shortest segment, shortest hold, longest segment (a longer one is cut) [s].
    pre_step_s : float
        A step segment starts this long before the jump (the state before it).
    """

    submerged_margin_m: float = 0.02
    jump_heave_n: float = 0.1
    jump_pitch_nm: float = 0.005
    zero_heave_n: float = 1e-6
    zero_pitch_nm: float = 1e-6
    moving_m: float = 0.03
    moving_rad: float = math.radians(3.0)
    hold_m: float = 0.02
    hold_rad: float = math.radians(1.0)
    min_duration_s: float = 1.5
    hold_min_duration_s: float = 3.0
    max_duration_s: float = 15.0
    pre_step_s: float = 1.0


@dataclass(frozen=True)
class Segment:
    """A stretch of the recording fitted on one axis: [t0_s, t1_s] (inclusive, vehicle time [s])."""

    t0_s: float
    t1_s: float
    kind: str  # "free_decay", "step", "hold" or "given"
    axis: Axis


@dataclass(frozen=True)
class HeavePitchRows:
    """The thrusters that make heave or pitch, and their heave [N/N] and pitch [N m/N] entries of B.

    ``thrusters`` are column indices of the recording's thruster blocks (4 and 5 on the AC-ROV;
    on the BlueROV2 Heavy the four verticals, and the horizontals, whose pitch moment comes
    with surge, if their mounts give one); ``heave`` and ``pitch`` the geometry matrix's rows
    at those columns, so tau_z = heave . F and tau_theta = pitch . F.
    """

    thrusters: tuple[int, ...]
    heave: tuple[float, ...]
    pitch: tuple[float, ...]


def heave_pitch_rows(plant: PlantSpec) -> HeavePitchRows:
    """The :class:`HeavePitchRows` of a plant's thruster geometry (``allocation_matrix``).

    Raises
    ------
    IdentificationError
        If no thruster makes heave (the plant check refuses such a geometry at load).
    """
    b = allocation_matrix(plant.thrusters)
    used = tuple(i for i in range(b.shape[1]) if abs(b[2, i]) > 1e-12 or abs(b[4, i]) > 1e-12)
    if not any(abs(b[2, i]) > 1e-12 for i in used):
        raise IdentificationError(f"plant {plant.name}: no thruster makes a heave force")
    return HeavePitchRows(thrusters=used, heave=tuple(float(b[2, i]) for i in used),
                          pitch=tuple(float(b[4, i]) for i in used))


@dataclass(frozen=True)
class Prior:
    """What the fit takes from the plant file: starting values, the anchors, the known physics.

    Built by :meth:`from_plant`; every value in SI units as in :class:`~acrov_core.plant.vehicle.VehicleParams`.
    """

    values: dict[str, float]
    mass_kg: float
    inertia_pitch_kgm2: float
    l1_m: float
    hull_height_m: float
    pool_depth_m: float
    propeller_top_m: float
    latency_s: float
    depth_sigma_m: float
    angle_sigma_rad: float
    plant: PlantSpec
    rows: HeavePitchRows

    @classmethod
    def from_plant(cls, plant: PlantSpec) -> "Prior":
        """The prior of a plant (its values start the fit; gains: the mean of its vertical thrusters')."""
        v, th, s = plant.vehicle, plant.thrusters, plant.sensors
        iy = v.inertia_kgm2[1]
        rows = heave_pitch_rows(plant)
        vertical = vertical_thrusters(th)
        values = {
            "M": v.mass_kg + v.added_mass_heave_kg, "Dl": v.damping_heave_nspm,
            "Dn": v.quadratic_damping_heave_ns2pm2, "F": v.floatability_n,
            "I": iy + v.added_inertia_pitch_kgm2, "Dq": v.damping_pitch_nmsprad,
            "Dnq": v.quadratic_damping_pitch_nms2prad2, "R": v.righting_moment_nm, "T": th.time_constant_s,
            "Kf": sum(th.forward_gain[i] for i in vertical) / len(vertical),
            "Kr": sum(th.reverse_gain[i] for i in vertical) / len(vertical),
        }
        # Depth of the hull's top at which the vertical propellers' tops reach the surface (level) [m]:
        # on a general geometry the highest of its vertical mounts, tilted by the farthest from the CB.
        mount_z, lever = th.vertical_mount_z_m, th.l1_m
        if th.units is not None:
            mounts = [th.units[i].position_m for i in vertical]
            mount_z, lever = min(m[2] for m in mounts), max(abs(m[0]) for m in mounts)
        prop_top = 0.5 * th.propeller_diameter_m - mount_z - 0.5 * v.hull_height_m
        return cls(values=values, mass_kg=v.mass_kg, inertia_pitch_kgm2=iy, l1_m=lever,
                   hull_height_m=v.hull_height_m, pool_depth_m=plant.environment.pool_depth_m,
                   propeller_top_m=prop_top, latency_s=s.latency_s,
                   depth_sigma_m=_sigma(s.depth_noise_m, s.depth_quantum_m),
                   angle_sigma_rad=_sigma(s.angle_noise_rad, s.angle_quantum_rad), plant=plant, rows=rows)


def _sigma(noise: float, quantum: float) -> float:
    """Standard deviation of a noisy, quantised channel, floored (the residuals' unit)."""
    return max(math.sqrt(noise * noise + quantum * quantum / 12.0), 1e-4)


@dataclass(frozen=True)
class Estimate:
    """One estimated parameter in its plant-file unit, with its 95 % interval."""

    value: float
    ci_low: float
    ci_high: float
    identifiable: bool


@dataclass
class SegmentFit:
    """A fitted segment: where, what, its RMS residual [m or rad], and the traces (for plots)."""

    segment: Segment
    rms_residual: float
    t_s: np.ndarray
    measured: np.ndarray
    model: np.ndarray


@dataclass
class IdentificationResult:
    """The estimates by plant-file key, what was held fixed and why, and the fitted segments."""

    params: dict[str, Estimate]
    fixed: dict[str, tuple[float, str]]
    segments: list[SegmentFit]
    residual_rms: dict[str, float]
    anchor: Anchor
    condition_number: float
    internal: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, object]:
        """The object ``acrov identify --json`` prints (units: those of the plant-file keys)."""
        return {
            "params": {k: {"value": e.value, "ci_low": e.ci_low, "ci_high": e.ci_high,
                           "identifiable": e.identifiable} for k, e in self.params.items()},
            "fixed": {k: {"value": v, "reason": why} for k, (v, why) in self.fixed.items()},
            "segments": [{"t0_s": s.segment.t0_s, "t1_s": s.segment.t1_s, "kind": s.segment.kind,
                          "axis": s.segment.axis, "rms_residual": s.rms_residual} for s in self.segments],
            "residual_rms": self.residual_rms,
            "anchor": self.anchor,
        }


# --- the thrusters' known characteristic ---------------------------------------------------
def vertical_characteristic(ts: TimeSeries, plant: PlantSpec) -> np.ndarray:
    """The commands of the thrusters read (:func:`heave_pitch_rows`) through the plant's backlash and
    dead zone, gains 1 [N], shape (n, len(thrusters)): thrusters 5 and 6 on the AC-ROV.

    The characteristic runs once per control period on the held command, from the start of
    the recording (the backlash's state is the history of the commands).

    Raises
    ------
    IdentificationError
        If the recording holds fewer thruster columns than the plant has thrusters.
    """
    th = plant.thrusters
    if ts.thrust_cmd_n.shape[1] < th.count:
        raise IdentificationError(f"the recording holds {ts.thrust_cmd_n.shape[1]} thruster columns, plant "
                                  f"{plant.name} has {th.count} thrusters (is it the recording's plant?)")
    used = heave_pitch_rows(plant).thrusters
    bank = ThrusterBank(th.model_copy(update={"forward_gain": (1.0,) * th.count, "reverse_gain": (1.0,) * th.count}))
    out = np.empty((len(ts), len(used)))
    for k, row in enumerate(ts.thrust_cmd_n):
        out[k] = [bank.characteristic(float(row[i]), i) for i in used]
    return out


# --- segment finding -------------------------------------------------------------------
def _submerged(ts: TimeSeries, prior: Prior, margin_m: float) -> np.ndarray:
    """Rows where hull and vertical propellers are fully under water and clear of the bottom."""
    d = ts.depth_meas_m
    tilt = prior.l1_m * np.abs(np.sin(ts.pitch_meas_rad))
    top_ok = d >= max(0.0, prior.propeller_top_m) + tilt + margin_m
    bottom_ok = d + prior.hull_height_m <= prior.pool_depth_m - margin_m
    return np.asarray(top_ok & bottom_ok & np.isfinite(d) & np.isfinite(ts.pitch_meas_rad))


def _axis_signals(ts: TimeSeries, c: np.ndarray, prior: Prior, axis: Axis) -> tuple[np.ndarray, np.ndarray]:
    """(input, measured output) of an axis: heave force [N] and depth [m], or pitch moment [N m] and pitch [rad]."""
    if axis == "heave":
        return c @ np.asarray(prior.rows.heave), np.asarray(ts.depth_meas_m, dtype=float)
    return c @ np.asarray(prior.rows.pitch), np.asarray(ts.pitch_meas_rad, dtype=float)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (first, last) index of each run of True."""
    out, start = [], None
    for k, ok in enumerate(mask):
        if ok and start is None:
            start = k
        elif not ok and start is not None:
            out.append((start, k - 1))
            start = None
    if start is not None:
        out.append((start, len(mask) - 1))
    return out


def _still_tail(y: np.ndarray, a: int, b: int, still: float) -> int:
    """First row of the longest tail of [a, b] whose output stays within ``still``."""
    lo = hi = y[b]
    k = b
    while k > a and max(hi, y[k - 1]) - min(lo, y[k - 1]) <= still:
        k -= 1
        lo, hi = min(lo, y[k]), max(hi, y[k])
    return k


def _classify(u: np.ndarray, y: np.ndarray, t: np.ndarray, a: int, b: int, after_jump: bool, axis: Axis,
              rules: DetectionRules) -> list[tuple[int, int, str]]:
    """The segments of a piece of constant command [a, b]: (first row, last row, kind), maybe none.

    No command and a moving output: a free decay. A tail that stays still long enough: a hold,
    and what comes before it, if it follows a jump, a step.
    """
    zero = rules.zero_heave_n if axis == "heave" else rules.zero_pitch_nm
    moving = rules.moving_m if axis == "heave" else rules.moving_rad
    still = rules.hold_m if axis == "heave" else rules.hold_rad
    if np.all(np.abs(u[a:b + 1]) <= zero) and float(np.ptp(y[a:b + 1])) >= moving:
        return [(a, b, "free_decay")]
    out = []
    k = _still_tail(y, a, b, still)
    if t[b] - t[k] >= rules.hold_min_duration_s:
        out.append((k, b, "hold"))
        b = k - 1
    if after_jump and b > a and t[b] - t[a] >= rules.min_duration_s:
        out.insert(0, (a, b, "step"))
    return out


def find_segments(ts: TimeSeries, prior: Prior, axes: Sequence[Axis], rules: DetectionRules = DetectionRules(),
                  characteristic: np.ndarray | None = None) -> list[Segment]:
    """The free decays, steps and holds of a recording, per axis.

    Rows where the vehicle is fully submerged (:class:`DetectionRules`) are cut into pieces
    at each jump of the axis' command (after the known dead zone and backlash); each piece
    longer than ``min_duration_s`` is a free decay (no command, the output moves), a hold
    (the output stays within ``hold_*`` for ``hold_min_duration_s``) or, when it starts at a
    jump, a step (from ``pre_step_s`` before the jump). Pieces are cut at ``max_duration_s``.

    Parameters
    ----------
    ts : TimeSeries
        The recording.
    prior : Prior
        The plant's geometry and characteristic.
    axes : sequence of {"heave", "pitch"}
    rules : DetectionRules
    characteristic : numpy.ndarray, optional
        :func:`vertical_characteristic` of ``ts`` if already computed.

    Returns
    -------
    list of Segment
        In time order per axis, heave first.
    """
    c = vertical_characteristic(ts, prior.plant) if characteristic is None else characteristic
    t = np.asarray(ts.t_s, dtype=float)
    usable = _submerged(ts, prior, rules.submerged_margin_m)
    found: list[Segment] = []
    for axis in axes:
        u, y = _axis_signals(ts, c, prior, axis)
        jump = rules.jump_heave_n if axis == "heave" else rules.jump_pitch_nm
        last_end = -math.inf
        for first, last in _runs(usable):
            cuts = [k for k in range(first + 1, last + 1) if abs(u[k] - u[k - 1]) >= jump]
            starts = [first, *cuts]
            ends = [*(k - 1 for k in cuts), last]
            for a, b in zip(starts, ends):
                if t[b] - t[a] < rules.min_duration_s:
                    continue
                for lo, hi, kind in _classify(u, y, t, a, b, a in cuts, axis, rules):
                    t0 = float(t[lo])
                    if kind == "step":  # from a little before the jump, not into the segment before
                        t0 = float(t[max(first, int(np.searchsorted(t, max(t[lo] - rules.pre_step_s, last_end),
                                                                              side="right")))])
                    last_end = float(min(t[hi], t0 + rules.max_duration_s))
                    found.append(Segment(t0, last_end, kind, axis))
    return found


def check_segments(ts: TimeSeries, prior: Prior, spans: Sequence[tuple[float, float]], axes: Sequence[Axis],
                   rules: DetectionRules = DetectionRules()) -> list[Segment]:
    """Segments the user gave (``--segment T0:T1``), on each axis, checked.

    Raises
    ------
    IdentificationError
        A span outside the recording, with fewer than 10 rows, or where the vehicle is not
        fully submerged (the model has no free surface).
    """
    t = np.asarray(ts.t_s, dtype=float)
    usable = _submerged(ts, prior, rules.submerged_margin_m)
    out = []
    for t0, t1 in spans:
        rows = np.flatnonzero((t >= t0 - 1e-9) & (t <= t1 + 1e-9))
        if t0 < t[0] - 1e-9 or t1 > t[-1] + 1e-9:
            raise IdentificationError(f"segment {t0:g}:{t1:g} s is outside the recording ({t[0]:g} to {t[-1]:g} s)")
        if rows.size < 10:
            raise IdentificationError(f"segment {t0:g}:{t1:g} s holds {rows.size} rows (at least 10 needed)")
        dry = rows[~usable[rows]]
        if dry.size:
            raise IdentificationError(f"segment {t0:g}:{t1:g} s: the vehicle is not fully submerged (or is at the "
                                      f"bottom) at {t[dry[0]]:g} s")
        out += [Segment(float(t[rows[0]]), float(t[rows[-1]]), "given", axis) for axis in axes]
    return out


# --- the model over one segment ----------------------------------------------------------
@dataclass
class _SegmentData:
    """A segment prepared once: its rows, the integration grid, where the outputs fall."""

    segment: Segment
    rows: np.ndarray  # the recording's rows of the outputs
    t_out: np.ndarray  # their row times [s]
    y: np.ndarray  # measured output [m or rad]
    c: np.ndarray  # characteristic output of the thrusters read from the pre-roll's first row [N], (n, k)
    periods: np.ndarray  # length of each of those rows' periods [s]
    step_h: np.ndarray  # integration steps [s]
    step_row: np.ndarray  # index into c of each step's period
    step_offset: np.ndarray  # time from that period's start to the step's start [s]
    out_step: np.ndarray  # number of steps done when each output is taken


def _prepare(ts: TimeSeries, seg: Segment, c: np.ndarray, prior: Prior) -> _SegmentData:
    """The integration grid of a segment: breakpoints at command changes and at output times less the latency."""
    t = np.asarray(ts.t_s, dtype=float)
    rows = np.flatnonzero((t >= seg.t0_s - 1e-9) & (t <= seg.t1_s + 1e-9))
    period = float(np.median(np.diff(t))) if len(t) > 1 else 0.1
    lat = prior.latency_s
    t_obs = t[rows] - lat  # the measurement at a row is the state this long before
    first = int(np.searchsorted(t, t[rows[0]] - _PRE_ROLL_S - lat, side="left"))
    first = max(0, min(first, int(np.searchsorted(t, t_obs[0], side="right")) - 1))
    tt = t[first:rows[-1] + 1]
    periods = np.append(np.diff(tt), period)
    switch = tt[(tt > t_obs[0]) & (tt < t_obs[-1])]
    marks = np.unique(np.round(np.concatenate([t_obs, switch]), 9))
    hs, srow, soff, out_step = [], [], [], [0]
    for a, b in zip(marks[:-1], marks[1:]):
        n = max(1, math.ceil((b - a) / _H_MAX_S - 1e-9))
        j = max(0, int(np.searchsorted(tt, 0.5 * (a + b), side="right")) - 1)
        for i in range(n):
            hs.append((b - a) / n)
            srow.append(j)
            soff.append(a + i * (b - a) / n - tt[j])
        if np.any(np.isclose(t_obs, b, atol=1e-8)):
            out_step.append(len(hs))
    return _SegmentData(segment=seg, rows=rows, t_out=t[rows], y=_axis_signals(ts, c, prior, seg.axis)[1][rows],
                        c=c[first:rows[-1] + 1], periods=periods, step_h=np.array(hs), step_row=np.array(srow, int),
                        step_offset=np.array(soff), out_step=np.array(out_step, int))


def _gain(c: np.ndarray, kf: float, kr: float) -> np.ndarray:
    """The characteristic times the side's gain [N]."""
    return np.where(c > 0.0, kf * c, kr * c)


def _thrust_at_steps(data: _SegmentData, u: np.ndarray, tc: float) -> np.ndarray:
    """The lagged input at each step's start, middle and end, shape (steps, 3) [N or N m].

    Exact first-order response F = u_j + (F_j - u_j) exp(-tau / T) within period j, F_j at
    its start by the same recursion from a steady state at the pre-roll's first row.
    """
    if tc < 1e-6:
        return np.repeat(u[data.step_row][:, None], 3, axis=1)
    f = np.empty(len(u))
    f[0] = u[0]
    decay = np.exp(-data.periods / tc)
    for j in range(len(u) - 1):
        f[j + 1] = u[j] + (f[j] - u[j]) * decay[j]
    rows = data.step_row
    tau = data.step_offset[:, None] + data.step_h[:, None] * np.array([0.0, 0.5, 1.0])
    result: np.ndarray = u[rows][:, None] + (f[rows] - u[rows])[:, None] * np.exp(-tau / tc)
    return result


def _simulate(data: _SegmentData, p: dict[str, float], x0: float, v0: float, prior: Prior) -> np.ndarray:
    """The model's output (depth [m] or pitch [rad]) at the segment's rows (RK4, see the module docstring)."""
    gained = _gain(data.c, p["Kf"], p["Kr"])
    if data.segment.axis == "heave":
        u = gained @ np.asarray(prior.rows.heave)
        inertia, lin, quad, const, spring = p["M"], p["Dl"], p["Dn"], p["F"], 0.0
    else:
        u = gained @ np.asarray(prior.rows.pitch)
        inertia, lin, quad, const, spring = p["I"], p["Dq"], p["Dnq"], 0.0, p["R"]
    force = _thrust_at_steps(data, u, p["T"]).tolist()
    inv = 1.0 / inertia
    sin = math.sin

    def accel(x: float, v: float, f: float) -> float:
        return (f + const - lin * v - quad * v * abs(v) - spring * sin(x)) * inv

    try:
        return _integrate(data, accel, force, x0, v0)
    except (ValueError, OverflowError):  # the trial parameters diverge (sin(inf)): a point the fit must reject
        return np.full(len(data.out_step), np.inf)


def _integrate(data: _SegmentData, accel: Callable[[float, float, float], float], force: list[list[float]],
               x0: float, v0: float) -> np.ndarray:
    """RK4 over the segment's steps (see the module docstring); the output at its output rows."""
    x, v = x0, v0
    xs = [x]
    for h, (fa, fm, fb) in zip(data.step_h.tolist(), force):
        k1x, k1v = v, accel(x, v, fa)
        k2x, k2v = v + 0.5 * h * k1v, accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v, fm)
        k3x, k3v = v + 0.5 * h * k2v, accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v, fm)
        k4x, k4v = v + h * k3v, accel(x + h * k3x, v + h * k3v, fb)
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        xs.append(x)
    result: np.ndarray = np.asarray(xs)[data.out_step]
    return result


# --- the fit -----------------------------------------------------------------------------
def _initial_state(data: _SegmentData) -> tuple[float, float]:
    """Output and its rate at the segment's start from the first measurements (a line through 5 rows)."""
    n = min(5, len(data.y))
    slope = float(np.polyfit(data.t_out[:n] - data.t_out[0], data.y[:n], 1)[0]) if n >= 2 else 0.0
    return float(data.y[0]), slope


def _free_parameters(datas: Sequence[_SegmentData], anchor: Anchor,
                     hold: Sequence[str] = ()) -> tuple[list[str], dict[str, str]]:
    """The parameters the fit moves, and those it holds with the reason (``hold``: plant-file keys)."""
    axes = {d.segment.axis for d in datas}
    fixed: dict[str, str] = {}
    free: list[str] = []
    c = np.concatenate([d.c for d in datas])
    for name, info in PARAMETERS.items():
        if not axes.intersection(info.axes):
            continue
        if info.key in hold:
            fixed[name] = "held at the plant file's value (as asked)"
        elif anchor == "gain" and name in ("Kf", "Kr"):
            fixed[name] = "anchor: the force scale is the plant file's thruster gain"
        elif anchor == "mass" and name in ("M", "I"):
            fixed[name] = "anchor: the force scale is the plant file's mass plus added mass"
        elif name == "Kf" and not np.any(c > 1e-9):
            fixed[name] = "not excited: no positive vertical thrust in the segments"
        elif name == "Kr" and not np.any(c < -1e-9):
            fixed[name] = "not excited: no negative vertical thrust in the segments"
        else:
            free.append(name)
    return free, fixed


def _variances(jac: np.ndarray, scale: np.ndarray, s2: float) -> tuple[np.ndarray, float]:
    """Diagonal of s^2 (J^T J)^-1 for the unscaled parameters, and the condition number of J.

    By SVD of the column-scaled J = U S V^T: var_i = s^2 scale_i^2 sum_k V_ik^2 / S_k^2. A
    direction with S_k below ``_RCOND`` S_max is one the data do not fix: a parameter with a
    share in it (|V_ik| > 1e-3) has an unbounded variance.
    """
    _, sv, vt = np.linalg.svd(jac, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    good = sv > _RCOND * sv[0]
    var = np.sum(vt[good] ** 2 / sv[good, None] ** 2, axis=0)
    var[np.any(np.abs(vt[~good]) > 1e-3, axis=0)] = math.inf
    return s2 * var * scale**2, cond


def identify(ts: TimeSeries, plant: PlantSpec, segments: Sequence[Segment], *, anchor: Anchor = "gain",
             hold: Sequence[str] = (), characteristic: np.ndarray | None = None) -> IdentificationResult:
    """Fit the heave and/or pitch model to the measured depth and pitch of the segments.

    Parameters
    ----------
    ts : TimeSeries
        The recording (measured depth and pitch, saturated thruster commands).
    plant : PlantSpec
        The recording's plant: starting values, the anchor, the characteristic, the sensors.
    segments : sequence of Segment
        What to fit (:func:`find_segments` or :func:`check_segments`); one axis or both
        (a joint fit shares the lag and the gains).
    anchor : {"gain", "mass"}
        What fixes the force scale (module docstring).
    hold : sequence of str
        Plant-file keys (of :data:`PARAMETERS`) held at the plant's values, e.g. the lag and
        gain of an earlier step test while a free decay gives the damping.
    characteristic : numpy.ndarray, optional
        :func:`vertical_characteristic` of ``ts`` if already computed.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    IdentificationError
        No segment, fewer rows than parameters, or ``hold`` names an unknown key.
    """
    unknown = sorted(set(hold) - {i.key for i in PARAMETERS.values()})
    if unknown:
        raise IdentificationError(f"cannot hold {', '.join(unknown)}: one of "
                                  f"{', '.join(i.key for i in PARAMETERS.values())}")
    if not segments:
        raise IdentificationError("no usable segment (free decay, thrust step or hold, fully submerged)")
    prior = Prior.from_plant(plant)
    c = vertical_characteristic(ts, plant) if characteristic is None else characteristic
    datas = [_prepare(ts, s, c, prior) for s in segments]
    free, fixed_why = _free_parameters(datas, anchor, hold)
    sigma = {"heave": prior.depth_sigma_m, "pitch": prior.angle_sigma_rad}
    base = dict(prior.values)
    scale = np.array([max(abs(base[n]), PARAMETERS[n].scale) for n in free]
                     + [0.01, 0.05] * len(datas))  # initial output [m or rad] and rate [m/s or rad/s]
    low = np.array([PARAMETERS[n].low for n in free] + [-np.inf] * (2 * len(datas)))
    high = np.array([PARAMETERS[n].high for n in free] + [np.inf] * (2 * len(datas)))
    x0 = np.array([base[n] for n in free] + [v for d in datas for v in _initial_state(d)])
    x0 = np.clip(x0, low + 1e-6 * scale, high - 1e-6 * scale)

    def unpack(z: np.ndarray) -> tuple[dict[str, float], np.ndarray]:
        x = z * scale
        p = dict(base)
        p.update(zip(free, x[:len(free)].tolist()))
        return p, x[len(free):]

    def residuals(z: np.ndarray) -> np.ndarray:
        p, states = unpack(z)
        parts = [(_simulate(d, p, states[2 * i], states[2 * i + 1], prior) - d.y) / sigma[d.segment.axis]
                 for i, d in enumerate(datas)]
        return np.concatenate(parts)

    n_obs = sum(len(d.y) for d in datas)
    if n_obs <= len(x0):
        raise IdentificationError(f"{n_obs} samples for {len(x0)} unknowns: give longer segments")
    if not np.all(np.isfinite(residuals(x0 / scale))):
        raise IdentificationError("the model diverges from the plant file's values on these segments (check the "
                                  "plant's thruster geometry and the segments' axis): nothing to fit from")
    fit = optimize.least_squares(residuals, x0 / scale, bounds=(low / scale, high / scale), x_scale=1.0,
                                 method="trf", xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=200 * len(x0))
    dof = n_obs - len(x0)
    s2 = float(np.sum(fit.fun**2)) / dof
    var, cond = _variances(fit.jac, scale, s2)
    p, _ = unpack(fit.x)
    tq = float(stats.t.ppf(0.975, dof))
    params = {}
    for i, name in enumerate(free):
        half = tq * math.sqrt(var[i]) if np.isfinite(var[i]) else math.inf
        params[name] = _estimate(name, p[name], half, prior)
    fixed = {PARAMETERS[n].key: (_report_value(n, base[n], prior), why) for n, why in fixed_why.items()}
    fits = _segment_fits(datas, p, fit.x * scale, len(free), prior)
    rms = {f"{'depth_m' if a == 'heave' else 'pitch_rad'}": float(np.sqrt(np.mean(np.concatenate(
        [f.model - f.measured for f in fits if f.segment.axis == a])**2)))
        for a in AXES if any(f.segment.axis == a for f in fits)}
    return IdentificationResult(params={PARAMETERS[n].key: e for n, e in params.items()}, fixed=fixed,
                                segments=fits, residual_rms=rms, anchor=anchor, condition_number=cond,
                                internal={n: p[n] for n in free})


def _report_value(name: str, value: float, prior: Prior) -> float:
    """An internal value in its plant-file unit: the added mass / inertia is the total less the rigid body's."""
    if name == "M":
        return value - prior.mass_kg
    if name == "I":
        return value - prior.inertia_pitch_kgm2
    return value


def _estimate(name: str, value: float, half: float, prior: Prior) -> Estimate:
    """The 95 % interval clipped to the parameter's bounds, and whether it is identifiable."""
    info = PARAMETERS[name]
    ok = math.isfinite(half) and (half <= 0.5 * abs(value) or half <= info.resolution)
    lo, hi = max(value - half, info.low), min(value + half, info.high)
    return Estimate(value=_report_value(name, value, prior), ci_low=_report_value(name, lo, prior),
                    ci_high=_report_value(name, hi, prior), identifiable=bool(ok))


def _segment_fits(datas: Sequence[_SegmentData], p: dict[str, float], x: np.ndarray, n_free: int,
                  prior: Prior) -> list[SegmentFit]:
    out = []
    for i, d in enumerate(datas):
        model = _simulate(d, p, float(x[n_free + 2 * i]), float(x[n_free + 2 * i + 1]), prior)
        out.append(SegmentFit(segment=d.segment, rms_residual=float(np.sqrt(np.mean((model - d.y) ** 2))),
                              t_s=d.t_out, measured=d.y, model=model))
    return out


# --- back into a plant file --------------------------------------------------------------
def plant_values(result: IdentificationResult, plant: PlantSpec) -> dict[str, object]:
    """The identifiable estimates as :meth:`~acrov_core.experiments.plant_files.PlantSpec.with_values` input.

    A gain replaces the vertical thrusters' entries (``vertical_thrusters``: 5 and 6 on the AC-ROV,
    5-8 on the BlueROV2, whose steps excite them) in the per-thruster tuple (the others keep theirs).
    """
    used = vertical_thrusters(plant.thrusters)
    out: dict[str, object] = {}
    for key, est in result.params.items():
        if not est.identifiable:
            continue
        if key in ("thrusters.forward_gain", "thrusters.reverse_gain"):
            gains = list(plant.value(key))
            for i in used:
                gains[i] = est.value
            out[key] = tuple(gains)
        else:
            out[key] = est.value
    return out
