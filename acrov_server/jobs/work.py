"""The server's big jobs, as plain functions of picklable values, run in worker processes.

Parsing a 16 MB JSON body holds the interpreter lock for about a quarter of a second (a
single C call): in the server's own process that would take the control loop's thread off
the CPU for as long. These functions run in :class:`acrov_server.jobs.offload.Offload`'s worker
processes instead and return small, compact results (arrays, bytes, plain dicts). Every
user mistake comes back as a :class:`Refused` value rather than an exception (exceptions with
custom constructors do not always survive pickling).
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from acrov_core.analysis.damping_advice import DampingSuggestion
from acrov_core.analysis.margins import Axis
from acrov_core.controllers.base import Controller, ControllerContext
from acrov_core.controllers.registry import controller_class
from acrov_core.plant.environment import EnvironmentParams
from acrov_core.errors import UserError, describe_errors
from acrov_core.plant.thrusters import ThrusterParams
from acrov_core.trajectories import (
    MAX_POINTS,
    DamScanParams,
    Interpolation,
    Trajectory,
    TrajectoryError,
    check_feasibility,
    dam_scan,
    trajectory_from_csv,
)
from acrov_core.trajectories.schema import describe_validation_error
from acrov_core.plant.vehicle import VehicleParams

__all__ = ["suggest_damping", "Refused", "Limits", "PlanArrays", "GainCheck", "check_plan", "parse_plan", "scan_plan",
           "sendable_controller", "check_gains", "encode_plan", "run_metrics", "run_series", "run_retune", "SERIES_MAX_SAMPLES", "warm_up"]

#: The most samples ``GET /api/runs/{id}/series`` sends (a chart is a few hundred pixels wide; a
#: replay at 10 Hz of a 10-minute run is 6000 rows).
SERIES_MAX_SAMPLES = 20_000


@dataclass(frozen=True, slots=True)
class Refused:
    """A user mistake: HTTP ``status`` with these messages (each names the field and the rule)."""

    problems: list[str]
    loc: tuple[str, ...] = ("body",)
    status: int = 422


@dataclass(frozen=True, slots=True)
class Limits:
    """What a plan must fit: the vehicle, its thrusters, the depth limits and the pool they come from."""

    vehicle: VehicleParams
    thrusters: ThrusterParams
    depth_min_m: float
    depth_max_m: float
    environment: EnvironmentParams


@dataclass(frozen=True, slots=True)
class PlanArrays:
    name: str
    interpolation: Interpolation
    t_s: np.ndarray
    depth_m: np.ndarray
    pitch_rad: np.ndarray
    warnings: list[str] = field(default_factory=list)
    #: Why the plan could not be saved in the data folder (:mod:`.plan_files`); None: saved, or not asked.
    save_error: str | None = None


@dataclass(frozen=True, slots=True)
class GainCheck:
    """A gain change's check: refused when ``ok`` is False; ``gains`` is what would be applied."""

    ok: bool
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    gains: dict[str, Any] = field(default_factory=dict)
    validator: str = "ranges"


def warm_up() -> bool:
    """Nothing: the first job of a worker, so that its imports are paid before a request waits on it."""
    return True


# --- plans -----------------------------------------------------------------------------------
def check_plan(trajectory: Trajectory, limits: Limits) -> PlanArrays | Refused:
    """``trajectory`` as arrays, when it is feasible within ``limits`` (else the problems)."""
    verdict = check_feasibility(trajectory, vehicle=limits.vehicle, thrusters=limits.thrusters,
                                environment=limits.environment, depth_min_m=limits.depth_min_m,
                                depth_max_m=limits.depth_max_m)
    if not verdict.ok:
        return Refused(list(verdict.errors))
    t, depth, pitch = trajectory.arrays()
    return PlanArrays(trajectory.name, trajectory.interpolation, t, depth, pitch, list(verdict.warnings))


def _from_json(text: str) -> Trajectory | Refused:
    try:
        data: Any = json.loads(text)
    except json.JSONDecodeError as exc:
        return Refused([f"body: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"])
    points = data.get("points") if isinstance(data, dict) else None
    if isinstance(points, list) and len(points) > MAX_POINTS:
        return Refused([f"points: {len(points)} points, at most {MAX_POINTS}"], ("points",))
    try:  # strict JSON, as every body: "0.5" or true is no number (files stay lenient: Trajectory.validated)
        return Trajectory.model_validate_json(text, strict=True)
    except ValidationError as exc:
        raise TrajectoryError(describe_validation_error(exc), source="body") from None


def parse_plan(body: bytes, content_type: str, name: str, limits: Limits) -> PlanArrays | Refused:
    """An uploaded plan (the core's JSON schema, or CSV ``t_s,depth_m,pitch_rad``), checked for feasibility."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        return Refused(["body: not UTF-8 text"])
    try:
        if "csv" in content_type or "text/plain" in content_type:
            lines = text.count("\n")
            if lines > MAX_POINTS + 2:
                return Refused([f"points: {lines} lines, at most {MAX_POINTS} points"])
            trajectory: Trajectory | Refused = trajectory_from_csv(text, name=name, source="body")
        else:
            trajectory = _from_json(text)
    except TrajectoryError as exc:
        return Refused(list(exc.problems))
    return trajectory if isinstance(trajectory, Refused) else check_plan(trajectory, limits)


def scan_plan(params: DamScanParams, limits: Limits) -> PlanArrays | Refused:
    """A dam scan generated from ``params``, checked for feasibility."""
    try:
        trajectory = dam_scan(params)
    except (ValueError, ValidationError) as exc:
        return Refused([f"body: {exc}"])
    return check_plan(trajectory, limits)


def encode_plan(summary: dict[str, Any], interpolation: str, t_s: np.ndarray, depth_m: np.ndarray,
                pitch_rad: np.ndarray) -> bytes:
    """``GET /api/trajectories/{id}``'s body: the summary and the plan in the core's JSON schema."""
    points = [{"t_s": t, "depth_m": d, "pitch_rad": p}
              for t, d, p in zip(t_s.tolist(), depth_m.tolist(), pitch_rad.tolist())]
    plan = {"name": summary["name"], "points": points, "interpolation": interpolation}
    return json.dumps({**summary, "trajectory": plan}, allow_nan=False, separators=(",", ":")).encode()


# --- gains -----------------------------------------------------------------------------------
def _describe(exc: ValidationError) -> list[str]:
    return describe_errors(exc, prefix="gains.")


def sendable_controller(name: str) -> type[Controller[Any]]:
    """Controller ``name``'s class, as :func:`check_gains` takes it in a worker process.

    The class itself is sent, by reference (its module and name), so that a controller
    registered in code after the workers started (``registry.register``) is checked there
    too. One the workers could not import is refused here with the reason.
    """
    cls = controller_class(name)
    try:
        pickle.dumps(cls)
    except (pickle.PicklingError, AttributeError, TypeError) as exc:
        raise UserError(f"controller {name!r}: its class {cls.__qualname__} cannot reach the gain-check worker "
                        f"processes ({exc}): define it at the top level of an importable module") from None
    return cls


def check_gains(cls: type[Controller[Any]], base: dict[str, Any], changes: dict[str, Any],
                context: ControllerContext) -> GainCheck:
    """Range checks (the gains' pydantic model, strict), then the core's stability validator.

    ``cls`` is the controller's class (:func:`sendable_controller`); ``base`` its gains now;
    ``changes`` the partial edit over them.
    """
    from acrov_core.analysis.validation import validate_gain_change

    try:
        controller = cls(base, context=context)
        proposed = controller.proposed_gains(changes)
    except ValidationError as exc:
        return GainCheck(ok=False, errors=_describe(exc))
    try:
        # An overflow means a loop no margin can be computed for (gains at the ends of their ranges):
        # raised, so it is refused below with the reason, rather than a warning in the log and infs
        # in the analysis. Underflow and 0/0 stay quiet: the margins' own arithmetic meets them
        # (an infinite gain margin) for ordinary gains.
        with np.errstate(over="raise"):
            verdict = validate_gain_change(controller, changes)
    except ValidationError as exc:
        return GainCheck(ok=False, errors=_describe(exc), validator="acrov_core.analysis.validation")
    except (np.linalg.LinAlgError, ArithmeticError, ValueError) as exc:
        # Gains in range whose loop is not finite (an L1 design with a mass of 1e-300 kg): no margin can be
        # computed, so nothing is proven; refused, not a 500 (schemathesis' coverage phase found one).
        return GainCheck(ok=False, errors=[f"gains: the stability analysis cannot be computed for these gains "
                                           f"({exc}): refused, nothing is proven"],
                         validator="acrov_core.analysis.validation")
    return GainCheck(ok=bool(verdict.ok), errors=list(verdict.errors), warnings=list(verdict.warnings),
                     gains=proposed.model_dump(mode="json"), validator="acrov_core.analysis.validation")


def suggest_damping(cls: type[Controller[Any]], gains: dict[str, Any], context: ControllerContext,
                    axis: Axis) -> DampingSuggestion | None:
    """The advisor's gain change for an oscillating ``axis`` (:func:`~acrov_core.analysis.damping_advice.damping_suggestion`)."""
    from acrov_core.analysis.damping_advice import damping_suggestion

    return damping_suggestion(cls(gains, context=context), axis)


# --- recordings ------------------------------------------------------------------------------
def run_series(path: Path, since_s: float | None, until_s: float | None, max_samples: int,
               max_bytes: int | None) -> dict[str, Any] | Refused:
    """A recording's replay series (the fields of :class:`~acrov_server.web.schemas.RunSeriesOut`), times as recorded.

    Parameters
    ----------
    path : Path
        The run's folder.
    since_s, until_s : float or None
        The window [since_s, until_s) of vehicle time [s] (None: from the start, to the end).
    max_samples : int
        At most this many rows, evenly thinned, the last one kept.
    max_bytes : int or None
        Read only this much of ``telemetry.csv`` (the whole rows of a run still being written).
    """
    from acrov_server.control.recording import load_timeseries

    try:
        ts = load_timeseries(path, max_bytes=max_bytes)
    except (UserError, ValueError) as exc:
        return Refused([str(exc)])
    t = ts.t_s
    keep = np.ones(t.shape, dtype=bool)
    if since_s is not None:
        keep &= t >= since_s - 1e-9
    if until_s is not None:
        keep &= t < until_s - 1e-9
    index = np.flatnonzero(keep)
    if not index.size:
        return Refused([f"no rows in the window [{since_s}, {until_s}) s: the run spans "
                        f"[{t[0]:g}, {t[-1]:g}] s"], loc=("query",))
    stride = max(1, -(-index.size // max_samples))
    picked = index[::-1][::stride][::-1]  # thinned from the newest back: the last row is the run's last

    def col(x: np.ndarray) -> list[float | None]:
        return [None if not np.isfinite(v) else float(v) for v in x[picked]]

    return {"id": path.name, "rows": int(index.size), "t_s": [float(v) for v in t[picked]],
            "depth_m": col(ts.depth_meas_m), "reference_depth_m": col(ts.ref_depth_m),
            "pitch_rad": col(ts.pitch_meas_rad), "reference_pitch_rad": col(ts.ref_pitch_rad),
            "roll_rad": col(ts.roll_meas_rad), "yaw_rad": col(ts.yaw_meas_rad),
            "thrust5_n": col(_group_sum(ts.thrust_cmd_n, ts.front_columns)),
            "thrust6_n": col(_group_sum(ts.thrust_cmd_n, ts.rear_columns)),
            "saturated5": [bool(v) for v in np.any(ts.saturated[picked][:, list(ts.front_columns)], axis=1)],
            "saturated6": [bool(v) for v in np.any(ts.saturated[picked][:, list(ts.rear_columns)], axis=1)]}


def _group_sum(block: np.ndarray, columns: tuple[int, ...]) -> np.ndarray:
    """The front or the rear vertical thrusters' summed force [N] (one column: that column, as it was)."""
    if len(columns) == 1:
        return block[:, columns[0]]
    total: np.ndarray = block[:, list(columns)].sum(axis=1)
    return total


def run_metrics(path: Path, since_s: float | None, until_s: float | None,
                max_bytes: int | None) -> dict[str, Any] | Refused:
    """The Table 8.3 metrics of a recording (a long one is seconds of parsing)."""
    from acrov_server.control.recording import recording_metrics

    try:
        return recording_metrics(path, since_s=since_s, until_s=until_s, max_bytes=max_bytes)
    except (UserError, ValueError) as exc:
        return Refused([str(exc)])


def run_retune(path: Path, controller: str, max_bytes: int | None) -> dict[str, Any] | Refused:
    """``acrov retune`` of a recording for ``controller`` (:func:`acrov_core.assistant.retune.retune`).

    Seconds of work (an identification, a design, two simulated runs of the scenario): in a worker,
    never on the server's process. Nothing is applied; the report's proposed gains are for the
    ordinary gain edit.
    """
    from acrov_core.assistant.retune import retune

    try:
        return retune(path, controller=controller, max_bytes=max_bytes).model_dump(mode="json")
    except (UserError, ValueError) as exc:  # named by the run's id: a client has no use for the server's paths
        return Refused([str(exc).replace(str(path), f"run {path.name}")])
