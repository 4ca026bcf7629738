"""Feasibility of a plan: can the vertical thrusters fly it?

:func:`check_feasibility` samples the plan and computes, at each sample, the wrench the
reduced earth-frame model needs (eq. 3.13, roll 0; :class:`~acrov_core.plant.reduced_model.ReducedModel`),

    tau_z = Mz z_dd + Dz z_d - (W - B),   tau_theta = Mtheta theta_dd + Dtheta theta_d + W zG sin(theta),

then the thrusts of the vertical pair (eq. 7.4 inverted; :class:`~acrov_core.plant.vertical_pair.VerticalPair`),
F5 = (tau_z - tau_theta / L1) / 2 and F6 = (tau_z + tau_theta / L1) / 2 (positive down).
:func:`envelope` gives the steady rates and pitch the pair allows, and the depth limits:
the surface and the scenario's pool bottom (``EnvironmentParams.pool_depth_m``) minus the
hull height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator

import numpy as np
from pydantic import BaseModel, Field

from acrov_core.plant.environment import EnvironmentParams
from acrov_core.plant.heave_pitch_reach import HeavePitchReach, heave_pitch_reach
from acrov_core.plant.reduced_model import ReducedModel
from ..signals import Reference
from acrov_core.plant.thruster_geometry import vertical_groups
from acrov_core.plant.thrusters import ThrusterParams, allocator_for
from acrov_core.plant.vehicle import VehicleParams
from acrov_core.plant.vertical_pair import VerticalPair
from .schema import Trajectory

__all__ = ["Envelope", "Feasibility", "envelope", "check_feasibility"]

_FEASIBILITY_DT_S = 0.05
_MIN_SAMPLES_PER_INTERVAL = 16
_CHUNK = 400_000
#: Margin [N] under which a need equal to the limit is not "over" it (rounding).
_TOL_N = 1e-9


class Envelope(BaseModel):
    """What the vertical thrusters allow: the reduced model at steady state (eq. 3.13) with the pair (eq. 7.4).

    ``max_descent_rate_mps`` = (2 limit + (W - B)) / Dz and ``max_ascent_rate_mps`` =
    (2 limit - (W - B)) / Dz are steady rates at zero pitch (with the plant's quadratic heave
    damping, the root of Dz w + D_n33 w |w| = F: :meth:`ReducedModel.steady_heave_rate_mps
    <acrov_core.plant.reduced_model.ReducedModel.steady_heave_rate_mps>`); ``max_pitch_rad`` is the largest
    steady pitch with the depth held: asin(L1 (2 limit - |W - B|) / (W zG)).
    """

    limit_n: float = Field(description="Each vertical thruster's force limit [N]")
    floatability_n: float = Field(description="W - B [N]; negative floats")
    hold_thrust_n: float = Field(description="Each vertical thruster's share of holding depth, -(W-B)/2 [N]")
    max_descent_rate_mps: float = Field(description="Steady descent rate at full thrust, zero pitch [m/s]")
    max_ascent_rate_mps: float = Field(description="Steady ascent rate at full thrust, zero pitch [m/s]")
    max_pitch_rad: float = Field(description="Largest steady |pitch| with the depth held [rad]")
    depth_min_m: float = Field(description="Shallowest allowed depth of the top of the hull [m]")
    depth_max_m: float = Field(description="Deepest allowed depth of the top of the hull [m]")
    pool_depth_m: float = Field(description="Depth of the pool bottom the limits were built for [m]")


class Feasibility(BaseModel):
    """The verdict of :func:`check_feasibility`: refuse if ``ok`` is False.

    ``peak_thrust_n`` is the largest |F5|, |F6| the plan needs and ``peak_thrust_t_s`` when.
    """

    ok: bool
    errors: list[str]
    warnings: list[str]
    envelope: Envelope
    peak_thrust_n: tuple[float, float]
    peak_thrust_t_s: tuple[float, float]


def envelope(vehicle: VehicleParams, thrusters: ThrusterParams, *, environment: EnvironmentParams | None = None,
             depth_min_m: float = 0.0, depth_max_m: float | None = None) -> Envelope:
    """The vehicle's steady envelope (rates, pitch) for the vertical pair, and its depth limits.

    Parameters
    ----------
    vehicle : VehicleParams
    thrusters : ThrusterParams
    environment : EnvironmentParams, optional
        The pool; defaults to the thesis' 1.2 m deep test pool.
    depth_min_m : float
        Shallowest allowed depth [m] (default: the surface).
    depth_max_m : float, optional
        Deepest allowed depth [m]; defaults to the pool's depth minus the hull height.

    Returns
    -------
    Envelope
    """
    pool_depth_m = (environment or EnvironmentParams()).pool_depth_m
    model = ReducedModel.from_vehicle(vehicle)
    pair = thrusters.vertical_pair()
    if thrusters.units is None:  # the AC-ROV: its pair's diamond, both ways alike
        heave_up_n, heave_down_n = -pair.reach.heave_n, pair.reach.heave_n
        # The pitch moment left once the pair holds the depth, and the pitch it holds against W zG.
        pitch_moment_nm = pair.pitch_room_nm(model.hold_force_n)
    else:  # a general geometry: its heave-pitch polygon (the T200s push more forward than in reverse)
        reach = heave_pitch_reach(thrusters.units)
        heave_up_n, heave_down_n = reach.heave_range_n(0.0)
        low, high = reach.pitch_range_nm(model.hold_force_n)
        pitch_moment_nm = max(0.0, min(-low, high))
    damped = model.damped_heave
    descent = model.steady_heave_rate_mps(heave_down_n) if damped else math.inf
    ascent = -model.steady_heave_rate_mps(heave_up_n) if damped else math.inf
    return Envelope(
        limit_n=pair.limit_n,
        floatability_n=model.floatability_n,
        hold_thrust_n=model.hold_force_n / 2.0,
        max_descent_rate_mps=max(0.0, descent),
        max_ascent_rate_mps=max(0.0, ascent),
        max_pitch_rad=model.steady_pitch_rad(pitch_moment_nm),
        depth_min_m=depth_min_m,
        depth_max_m=pool_depth_m - vehicle.hull_height_m if depth_max_m is None else depth_max_m,
        pool_depth_m=pool_depth_m,
    )


def _sample_times(t: np.ndarray, dt: float) -> Iterator[np.ndarray]:
    """Times covering every interval at ``dt`` (at least 16 per interval), in chunks."""
    if len(t) == 1:
        yield t.copy()
        return
    h = np.diff(t)
    counts = np.maximum(_MIN_SAMPLES_PER_INTERVAL, np.ceil(h / dt)).astype(np.int64)
    start = 0
    while start < len(h):
        stop, total = start, 0
        while stop < len(h) and (total == 0 or total + counts[stop] <= _CHUNK):
            total += counts[stop]
            stop += 1
        c = counts[start:stop]
        idx = np.repeat(np.arange(start, stop), c)
        offsets = np.arange(total) - np.repeat(np.cumsum(c) - c, c)
        chunk = t[idx] + h[idx] * offsets / np.repeat(c, c)
        if stop == len(h):
            chunk = np.append(chunk, t[-1])
        yield chunk
        start = stop


@dataclass
class _Worst:
    """The largest value of one criterion over the samples, when, and when first over a bound."""

    value: float = -math.inf
    t_s: float = 0.0
    first_over_s: float | None = None

    def update(self, t: np.ndarray, x: np.ndarray, bound: float) -> None:
        k = int(np.argmax(x))
        if x[k] > self.value:
            self.value, self.t_s = float(x[k]), float(t[k])
        if self.first_over_s is None:
            over = np.flatnonzero(x > bound)
            if over.size:
                self.first_over_s = float(t[over[0]])


def _signed(x: float, digits: int) -> str:
    """``x`` with a sign and ``digits`` decimals, without "-0.000"."""
    return f"{round(x, digits) + 0.0:+.{digits}f}"


def _state(ref: Reference) -> str:
    """The plan's state at one time, in the units an operator reads."""
    return (f"depth {ref.depth_m:.3f} m, depth rate {_signed(ref.depth_rate_mps, 3)} m/s, depth acceleration "
            f"{_signed(ref.depth_acc_mps2, 4)} m/s^2, pitch {_signed(math.degrees(ref.pitch_rad), 1)} deg, "
            f"pitch rate {_signed(math.degrees(ref.pitch_rate_radps), 2)} deg/s")


def check_feasibility(trajectory: Trajectory, *, vehicle: VehicleParams | None = None,
                      thrusters: ThrusterParams | None = None, environment: EnvironmentParams | None = None,
                      depth_min_m: float = 0.0, depth_max_m: float | None = None,
                      warn_fraction: float = 0.85) -> Feasibility:
    """Whether the vertical thrusters can fly a plan, from the reduced model.

    The plan is sampled every 0.05 s (at least 16 samples between consecutive points); at
    each sample the needed tau_z, tau_theta and F5, F6 are computed (module docstring).

    Errors (the plan is refused, ``ok`` False):

    - a point's depth outside [``depth_min_m``, ``depth_max_m``] (default: the surface and
      the pool's depth minus the hull height); the interpolation never overshoots, so
      bounding the points bounds the whole plan;
    - the heave alone needs more than the pair gives, |tau_z| / 2 > limit (a descent or ascent
      too fast or too abrupt: the depth cannot follow whatever happens to pitch);
    - the pitch alone, with the depth only held, needs more than the thrusters give,
      |W - B| / 2 + |tau_theta| / (2 L1) > limit (e.g. a pitch beyond the steady envelope).

    Warnings (the plan is flown): each axis alone is within the envelope but both together
    need more than the limit on a thruster (transient saturation: depth or pitch lags, as the
    thesis' PID saturated thruster 6 diving nose-up, ch. 8.3), or a thruster needs more than
    ``warn_fraction`` of its limit.

    Parameters
    ----------
    trajectory : Trajectory
    vehicle : VehicleParams, optional
        Defaults to the nominal AC-ROV.
    thrusters : ThrusterParams, optional
        Defaults to the nominal thrusters (1.1 N, L1 = 0.06 m).
    environment : EnvironmentParams, optional
        The pool (its ``pool_depth_m`` bounds the depth); defaults to the thesis' 1.2 m pool.
    depth_min_m, depth_max_m : float
        Depth bounds of every point [m]; ``depth_max_m`` defaults to the pool's depth minus the hull height.
    warn_fraction : float
        Fraction of the limit above which a thruster's need is warned about, in (0, 1].
    """
    vehicle = vehicle or VehicleParams()
    thrusters = thrusters or ThrusterParams()
    if not 0.0 < warn_fraction <= 1.0:
        raise ValueError(f"warn_fraction must be in (0, 1], got {warn_fraction}")
    env = envelope(vehicle, thrusters, environment=environment, depth_min_m=depth_min_m, depth_max_m=depth_max_m)
    model = ReducedModel.from_vehicle(vehicle)
    pair = thrusters.vertical_pair()
    errors: list[str] = []
    warnings: list[str] = []
    errors += _depth_bound_errors(trajectory, env, vehicle)
    if thrusters.units is not None:
        return _on_geometry(trajectory, model, env, thrusters, errors, warn_fraction)

    limit, fl, hold = env.limit_n, env.floatability_n, model.hold_force_n
    holds_depth = pair.heave_alone_n(hold) <= limit
    if not holds_depth:
        errors.append(f"the vertical thrusters cannot hold any depth: W-B = {fl:.2f} N needs {abs(fl) / 2:.2f} N "
                      f"on each, limit {limit:.2f} N")
    heave, pitch_alone, thrust = _worst_needs(trajectory, model, pair)

    if heave.value > limit + _TOL_N:
        errors.append(_heave_error(trajectory, heave, env, model, pair))
    if pitch_alone.value > limit + _TOL_N and holds_depth:
        errors.append(_pitch_error(trajectory, pitch_alone, env, model, pair))
    for k, worst in enumerate(thrust):
        number = 5 + k
        ref = trajectory.reference(worst.t_s)
        if worst.value > limit + _TOL_N:
            if not errors:
                warnings.append(
                    f"at t = {worst.t_s:.1f} s the plan needs {worst.value:.2f} N on thruster {number}, limit "
                    f"{limit:.2f} N (first over it at t = {worst.first_over_s:.1f} s; {_state(ref)}): each axis alone "
                    f"is within the envelope but together they saturate thruster {number}, so depth or pitch will lag"
                )
        elif worst.value > warn_fraction * limit:
            warnings.append(
                f"at t = {worst.t_s:.1f} s the plan needs {worst.value:.2f} N on thruster {number}, "
                f"{100 * worst.value / limit:.0f} % of its {limit:.2f} N limit ({_state(ref)}): little margin "
                f"left for disturbances"
            )
    return Feasibility(ok=not errors, errors=errors, warnings=warnings, envelope=env,
                       peak_thrust_n=(thrust[0].value, thrust[1].value),
                       peak_thrust_t_s=(thrust[0].t_s, thrust[1].t_s))


def _on_geometry(trajectory: Trajectory, model: ReducedModel, env: Envelope, thrusters: ThrusterParams,
                 errors: list[str], warn_fraction: float) -> Feasibility:
    """:func:`check_feasibility` on a general geometry: the needs as loads of its heave-pitch polygon.

    A load is the fraction of the polygon's reach a wrench uses in its direction
    (:meth:`~acrov_core.plant.heave_pitch_reach.HeavePitchReach.load`): heave alone (the pitch
    moment at 0), pitch alone (the depth only held) and both, as the pair's three checks.
    ``peak_thrust_n`` is the busiest front and rear vertical thruster of the allocation's
    pseudo-inverse (what it commands when nothing saturates).
    """
    assert thrusters.units is not None
    reach = heave_pitch_reach(thrusters.units)
    hold = model.hold_force_n
    warnings: list[str] = []
    holds_depth = float(reach.load(hold, 0.0)) <= 1.0 + _TOL_N
    if not holds_depth:
        low, high = reach.heave_range_n(0.0)
        errors.append(f"the vertical thrusters cannot hold any depth: W-B = {env.floatability_n:.2f} N needs "
                      f"{hold:+.2f} N of heave, they give {low:+.2f} to {high:+.2f} N")
    heave, pitch_alone, both, peaks = _worst_loads(trajectory, model, reach, thrusters)
    if heave.value > 1.0 + _TOL_N:
        errors.append(_geometry_heave_error(trajectory, heave, env, model, reach))
    if pitch_alone.value > 1.0 + _TOL_N and holds_depth:
        errors.append(_geometry_pitch_error(trajectory, pitch_alone, env, model, reach))
    ref = trajectory.reference(both.t_s)
    if both.value > 1.0 + _TOL_N:
        if not errors:
            warnings.append(f"at t = {both.t_s:.1f} s the plan needs {100 * both.value:.0f} % of the vertical "
                            f"thrusters' reach (first over it at t = {both.first_over_s:.1f} s; {_state(ref)}): each "
                            "axis alone is within the envelope but together they exceed it, so depth or pitch will "
                            "lag")
    elif both.value > warn_fraction:
        warnings.append(f"at t = {both.t_s:.1f} s the plan needs {100 * both.value:.0f} % of the vertical thrusters' "
                        f"reach ({_state(ref)}): little margin left for disturbances")
    return Feasibility(ok=not errors, errors=errors, warnings=warnings, envelope=env,
                       peak_thrust_n=(peaks[0].value, peaks[1].value), peak_thrust_t_s=(peaks[0].t_s, peaks[1].t_s))


def _worst_loads(trajectory: Trajectory, model: ReducedModel, reach: HeavePitchReach, thrusters: ThrusterParams
                 ) -> tuple[_Worst, _Worst, _Worst, tuple[_Worst, _Worst]]:
    """The largest loads over the plan (heave alone, pitch alone, both) and the front and rear peak thrusts [N]."""
    hold = model.hold_force_n
    pinv = allocator_for(thrusters).pinv
    groups = vertical_groups(thrusters.geometry_units)
    heave, pitch_alone, both = _Worst(), _Worst(), _Worst()
    peaks = (_Worst(), _Worst())
    for t in _sample_times(trajectory.arrays()[0], _FEASIBILITY_DT_S):
        r = trajectory.sample(t)
        tau_z = model.heave_force_n(r.depth_rate_mps, r.depth_acc_mps2)
        tau_th = model.pitch_moment_nm(r.pitch_rad, r.pitch_rate_radps, r.pitch_acc_radps2)
        bound = 1.0 + _TOL_N
        heave.update(t, reach.load(tau_z, 0.0 * tau_z), bound)
        pitch_alone.update(t, reach.load(np.full_like(tau_th, hold), tau_th), bound)
        both.update(t, reach.load(tau_z, tau_th), bound)
        thrust = np.abs(np.outer(tau_z, pinv[:, 2]) + np.outer(tau_th, pinv[:, 4]))
        for worst, group in zip(peaks, groups):
            if group:
                worst.update(t, np.max(thrust[:, list(group)], axis=1), math.inf)
    return heave, pitch_alone, both, peaks


def _rate_cause(rate: float, env: Envelope) -> str | None:
    """Why a heave is out of reach when its depth rate [m/s] is beyond the envelope's; None when it is not."""
    if rate > env.max_descent_rate_mps:
        return (f"descent rate {rate:.3f} m/s exceeds the {env.max_descent_rate_mps:.3f} m/s the vertical "
                f"thrusters allow at W-B = {env.floatability_n:.1f} N")
    if -rate > env.max_ascent_rate_mps:
        return (f"ascent rate {-rate:.3f} m/s exceeds the {env.max_ascent_rate_mps:.3f} m/s the vertical "
                f"thrusters allow at W-B = {env.floatability_n:.1f} N")
    return None


def _geometry_heave_error(trajectory: Trajectory, worst: _Worst, env: Envelope, model: ReducedModel,
                          reach: HeavePitchReach) -> str:
    ref = trajectory.reference(worst.t_s)
    rate = ref.depth_rate_mps
    tau_z = model.heave_force_n(rate, ref.depth_acc_mps2)
    low, high = reach.heave_range_n(0.0)
    cause = _rate_cause(rate, env)
    if cause is None:
        cause = (f"depth acceleration {ref.depth_acc_mps2:+.4f} m/s^2 at a depth rate of {rate:+.3f} m/s needs a "
                 f"heave force of {tau_z:+.2f} N: make the move longer")
    return (f"at t = {worst.t_s:.1f} s the plan needs {100 * worst.value:.0f} % of the heave the vertical thrusters "
            f"give ({tau_z:+.2f} N, they give {low:+.2f} to {high:+.2f} N; first over it at t = "
            f"{worst.first_over_s:.1f} s): {cause}")


def _geometry_pitch_error(trajectory: Trajectory, worst: _Worst, env: Envelope, model: ReducedModel,
                          reach: HeavePitchReach) -> str:
    ref = trajectory.reference(worst.t_s)
    tau_th = model.pitch_moment_nm(ref.pitch_rad, ref.pitch_rate_radps, ref.pitch_acc_radps2)
    low, high = reach.pitch_range_nm(model.hold_force_n)
    if abs(ref.pitch_rad) > env.max_pitch_rad:
        cause = (f"pitch {math.degrees(ref.pitch_rad):+.1f} deg exceeds the {math.degrees(env.max_pitch_rad):.1f} deg "
                 f"the thrusters can hold at depth (W zG = {model.righting_moment_nm:g} N m, W-B = "
                 f"{env.floatability_n:.1f} N)")
    else:
        cause = (f"pitch rate {math.degrees(ref.pitch_rate_radps):+.2f} deg/s and acceleration "
                 f"{math.degrees(ref.pitch_acc_radps2):+.2f} deg/s^2 at {math.degrees(ref.pitch_rad):+.1f} deg need "
                 f"more pitch moment than the thrusters give with the depth held: make the move longer")
    return (f"at t = {worst.t_s:.1f} s the plan needs {100 * worst.value:.0f} % of the pitch moment the vertical "
            f"thrusters give with the depth held ({tau_th:+.3f} N m, they give {low:+.3f} to {high:+.3f} N m; first "
            f"over it at t = {worst.first_over_s:.1f} s): {cause}")


def _worst_needs(trajectory: Trajectory, model: ReducedModel,
                 pair: VerticalPair) -> tuple[_Worst, _Worst, tuple[_Worst, _Worst]]:
    """The largest per-thruster needs over the plan: heave alone, pitch alone, and F5, F6 [N]."""
    limit, hold = pair.limit_n, model.hold_force_n
    heave, pitch_alone = _Worst(), _Worst()
    thrust = (_Worst(), _Worst())
    for t in _sample_times(trajectory.arrays()[0], _FEASIBILITY_DT_S):
        r = trajectory.sample(t)
        tau_z = model.heave_force_n(r.depth_rate_mps, r.depth_acc_mps2)
        tau_th = model.pitch_moment_nm(r.pitch_rad, r.pitch_rate_radps, r.pitch_acc_radps2)
        heave.update(t, pair.heave_alone_n(tau_z), limit + _TOL_N)
        pitch_alone.update(t, pair.pitch_alone_n(tau_th, hold), limit + _TOL_N)
        f_front, f_rear = pair.split(tau_z, tau_th)
        thrust[0].update(t, np.abs(f_front), limit + _TOL_N)
        thrust[1].update(t, np.abs(f_rear), limit + _TOL_N)
    return heave, pitch_alone, thrust


def _depth_bound_errors(trajectory: Trajectory, env: Envelope, vehicle: VehicleParams) -> list[str]:
    problems = []
    for i, p in enumerate(trajectory.points):
        if p.depth_m < env.depth_min_m:
            problems.append(f"points[{i}].depth_m = {p.depth_m:g} m (t = {p.t_s:g} s) is above the shallowest "
                            f"allowed depth {env.depth_min_m:g} m")
        elif p.depth_m > env.depth_max_m:
            problems.append(f"points[{i}].depth_m = {p.depth_m:g} m (t = {p.t_s:g} s) is below the deepest allowed "
                            f"depth {env.depth_max_m:.3f} m (pool {env.pool_depth_m:g} m minus the hull height "
                            f"{vehicle.hull_height_m:g} m unless set)")
    if len(problems) > 5:
        problems = problems[:5] + [f"and {len(problems) - 5} more points outside the depth limits"]
    return problems


def _worst_thruster(ref: Reference, model: ReducedModel, pair: VerticalPair) -> tuple[int, float]:
    """(number, |force| [N]) of the more loaded vertical thruster for one reference."""
    tau_z = model.heave_force_n(ref.depth_rate_mps, ref.depth_acc_mps2)
    tau_th = model.pitch_moment_nm(ref.pitch_rad, ref.pitch_rate_radps, ref.pitch_acc_radps2)
    f_front, f_rear = pair.split(tau_z, tau_th)
    f5, f6 = abs(f_front), abs(f_rear)
    return (5, f5) if f5 >= f6 else (6, f6)


def _heave_error(trajectory: Trajectory, worst: _Worst, env: Envelope, model: ReducedModel,
                 pair: VerticalPair) -> str:
    ref = trajectory.reference(worst.t_s)
    number, force = _worst_thruster(ref, model, pair)
    rate = ref.depth_rate_mps
    cause = _rate_cause(rate, env)
    if cause is None:
        cause = (f"depth acceleration {ref.depth_acc_mps2:+.4f} m/s^2 at a depth rate of {rate:+.3f} m/s needs a "
                 f"heave force of {2 * worst.value:.2f} N, the pair gives at most {2 * env.limit_n:.2f} N: "
                 f"make the move longer")
    return (f"at t = {worst.t_s:.1f} s the plan needs {force:.2f} N on thruster {number}, limit {env.limit_n:.2f} N "
            f"(first over it at t = {worst.first_over_s:.1f} s): {cause}")


def _pitch_error(trajectory: Trajectory, worst: _Worst, env: Envelope, model: ReducedModel,
                 pair: VerticalPair) -> str:
    ref = trajectory.reference(worst.t_s)
    number, force = _worst_thruster(ref, model, pair)
    pitch = abs(ref.pitch_rad)
    if pitch > env.max_pitch_rad:
        cause = (f"pitch {math.degrees(ref.pitch_rad):+.1f} deg exceeds the {math.degrees(env.max_pitch_rad):.1f} deg "
                 f"the thrusters can hold at depth (L1 = {pair.l1_m:g} m, W zG = "
                 f"{model.righting_moment_nm:g} N m, W-B = {env.floatability_n:.1f} N)")
    else:
        cause = (f"pitch rate {math.degrees(ref.pitch_rate_radps):+.2f} deg/s and acceleration "
                 f"{math.degrees(ref.pitch_acc_radps2):+.2f} deg/s^2 at {math.degrees(ref.pitch_rad):+.1f} deg need "
                 f"more pitch moment than the thrusters give with the depth held: make the move longer")
    return (f"at t = {worst.t_s:.1f} s the plan needs {force:.2f} N on thruster {number}, limit {env.limit_n:.2f} N "
            f"(first over it at t = {worst.first_over_s:.1f} s): {cause}")

