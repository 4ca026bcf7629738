"""Retune from a dive: identify the plant from a recording, design gains on it, validate, compare.

The chain is today's tools, one after the other: :func:`~acrov_core.identification.identify.identify`
on the recording's free decays, steps and holds (both axes, each parameter with its 95 %
interval and whether it is identifiable); the identifiable estimates replace the recording's
plant's values; for the PID, :func:`~acrov_core.analysis.tuning.tune_pid` designs each axis on
that plant (its step test, Table 4.1 / Ziegler-Nichols, the safety adjustments); for the L1
family, the L1 design rules (:mod:`acrov_core.analysis.l1_vehicle_design`) do; the stability validator
checks the proposal against the current gains; and the scenario the recording flew (else
``nominal``) is simulated on the identified plant with the current and with the proposed gains,
side by side (settling, RMSE, RMS thrust, margins). Nothing is applied: the pilot applies a
proposal with the ordinary gain edit. NASF is not designed (no design rule for it here).
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, Field

from acrov_core.errors import UserError

if TYPE_CHECKING:
    from acrov_core.experiments.plant_files import PlantSpec
    from acrov_core.identification.identify import IdentificationResult

__all__ = ["ParameterReport", "GainsReport", "RetuneResult", "retune", "RETUNED_CONTROLLERS", "DEFAULT_HOLD"]

#: The controllers retune designs: the PID (the tuning assistant) and the L1 family (the L1 design rules).
RETUNED_CONTROLLERS = ("pid", "l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat")
#: Held at the plant's values: at a pool dive's speeds (a few cm/s) w |w| is a hundredth of w, so the
#: quadratic dampings trade off against the linear ones and the recording cannot separate them
#: (freed, the heave's drifts to several times its plausible range while the linear one goes to 0).
DEFAULT_HOLD = ("vehicle.quadratic_damping_heave_ns2pm2", "vehicle.quadratic_damping_pitch_nms2prad2")


class ParameterReport(BaseModel):
    """One identified parameter (plant-file key and units)."""

    key: str
    value: float
    ci_low: float
    ci_high: float
    identifiable: bool
    recording_plant_value: float | None = Field(description="The recording's plant file's value")
    kept_because: str | None = Field(None, description="Identifiable, but outside the plant file's range: "
                                                       "the plant's value is kept (why)")


class GainsReport(BaseModel):
    """A set of gains on the identified plant: the validator's verdict and a simulated run of the scenario."""

    gains: dict[str, Any]
    validator_ok: bool
    errors: list[str]
    warnings: list[str]
    margins: dict[str, Any] = Field(description="The validator's margins: depth_margins and pitch_margins (PID), "
                                   "depth_ and pitch_fixed_gain_margins (extended L1), l1_condition (L1 family)")
    settling_time_s: float | None
    depth_rmse_m: float = Field(description="Steady-state depth RMSE of the scenario's run [m]")
    pitch_rmse_rad: float
    rms_force_n: float


class RetuneResult(BaseModel):
    recording: str
    recording_plant: str
    scenario: str
    controller: str
    parameters: list[ParameterReport]
    residual_rms: dict[str, float]
    current: GainsReport
    proposed: GainsReport
    design: list[str] = Field(description="How each axis' proposal was obtained")


def retune(path: Path, *, controller: str = "pid", plant: str | None = None,
           out: Path | None = None, max_bytes: int | None = None) -> RetuneResult:
    """Identify, design, validate and compare (module docstring); ``out``: write the identified plant there.

    ``max_bytes``: read only this much of the recording's CSV (the whole rows of a run still being written).

    Raises
    ------
    UserError
        Not a recording, a controller that is not designed yet, an identification that fails,
        or an identified plant outside the plant file's ranges.
    """
    from acrov_core.identification.plant_update import recording_plant
    from acrov_core.experiments.plant_files import load_plant
    from acrov_core.identification.identify import IdentificationError, Prior, find_segments, identify, \
        vertical_characteristic
    from acrov_core.recording.recordings import load_timeseries

    if controller not in RETUNED_CONTROLLERS:
        raise UserError(f"--controller {controller}: retune designs {', '.join(RETUNED_CONTROLLERS)} only "
                        "(no design rule for the others)")
    if not path.exists() or (path.is_dir() and not any((path / n).is_file()
                                                       for n in ("telemetry.csv", "timeseries.csv"))):
        raise UserError(f"{path}: not a recording (a folder with telemetry.csv or timeseries.csv)")
    ts = load_timeseries(path, max_bytes=max_bytes)
    plant_name = plant or recording_plant(path)
    spec = load_plant(plant_name)
    try:
        prior = Prior.from_plant(spec)
        c = vertical_characteristic(ts, spec)
        result = identify(ts, spec, find_segments(ts, prior, ("heave", "pitch"), characteristic=c),
                          hold=list(DEFAULT_HOLD), characteristic=c)
    except IdentificationError as exc:
        raise UserError(f"{path}: {exc}") from None
    identified, refused = _identified(result, spec, name=(out.stem if out else "retuned"), source=path)
    flat = spec.file_data()
    parameters = [ParameterReport(key=k, value=e.value, ci_low=e.ci_low, ci_high=e.ci_high,
                                  identifiable=e.identifiable, recording_plant_value=_lookup(flat, k),
                                  kept_because=refused.get(k))
                  for k, e in result.params.items()]
    with tempfile.TemporaryDirectory() as tmp:
        plant_file = out if out is not None else Path(tmp) / "retuned.toml"
        try:
            plant_file.write_text(identified.to_toml())
        except OSError as exc:
            raise UserError(f"--out: cannot write {str(plant_file)!r}: {exc.strerror}") from None
        scenario = _recording_scenario(path)
        current = _current_gains(path, controller)
        if controller == "pid":
            proposed, notes = _design(identified.config(), current)
        else:
            proposed, notes = _design_l1(controller, identified.config(), current)
        reports = [_report(gains, current, str(plant_file), scenario, controller)
                   for gains in (current, {**current, **proposed})]
    if reports[1].depth_rmse_m > reports[0].depth_rmse_m:  # said, not hidden: the pilot decides with the figures
        notes.append(f"simulated on the identified plant, the proposal tracks depth worse than the current gains "
                     f"(RMSE {100 * reports[1].depth_rmse_m:.2f} cm against {100 * reports[0].depth_rmse_m:.2f} cm): "
                     "keeping the current gains is advised")
    return RetuneResult(recording=str(path), recording_plant=spec.name, scenario=scenario, controller=controller,
                        parameters=parameters, residual_rms=dict(result.residual_rms), current=reports[0],
                        proposed=reports[1], design=notes)


def _identified(result: "IdentificationResult", spec: "PlantSpec", *, name: str,
                source: Path) -> tuple["PlantSpec", dict[str, str]]:
    """The plant with each identifiable estimate that its ranges admit; those refused, with why."""
    from acrov_core.identification.plant_update import identified_plant

    refused: dict[str, str] = {}
    for key, est in result.params.items():
        if not est.identifiable:
            continue
        try:
            identified_plant(_keeping(result, {key}), spec, name=name, source=source)
        except UserError as exc:
            refused[key] = str(exc)
    kept = _keeping(result, {k for k, e in result.params.items() if e.identifiable and k not in refused})
    return identified_plant(kept, spec, name=name, source=source), refused


def _keeping(result: "IdentificationResult", keys: set[str]) -> "IdentificationResult":
    """``result`` with only the estimates of ``keys`` identifiable (the others are not written)."""
    params = {k: e if k in keys else replace(e, identifiable=False) for k, e in result.params.items()}
    return replace(result, params=params)


def _lookup(data: dict[str, Any], key: str) -> float | None:
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return float(node) if isinstance(node, (int, float)) else None


def _recording_scenario(path: Path) -> str:
    """The scenario the recording flew (meta.json or metrics.json), else ``nominal``."""
    from acrov_core.experiments.scenarios import scenario_names
    from acrov_core.recording.recordings import read_meta

    folder = path if path.is_dir() else path.parent
    name = read_meta(folder).get("scenario")
    if not isinstance(name, str):
        try:
            name = json.loads((folder / "metrics.json").read_text()).get("scenario")
        except (OSError, ValueError, AttributeError):
            name = None
    return name if isinstance(name, str) and name in scenario_names() else "nominal"


def _current_gains(path: Path, controller: str) -> dict[str, Any]:
    """The gains of ``controller`` the recording flew (meta.json's), else its defaults (App. E's for the PID)."""
    from acrov_core.controllers.registry import controller_class
    from acrov_core.recording.recordings import read_meta

    folder = path if path.is_dir() else path.parent
    meta = read_meta(folder)
    gains = meta.get("gains")
    base: dict[str, Any] = controller_class(controller).Gains().model_dump(mode="json")
    flown = meta.get("controller", controller)  # an acrov run folder's meta names none: its gains are the run's
    if flown == controller and isinstance(gains, dict) and set(gains) <= set(base):
        return {**base, **gains}
    return base


def _design(config: Any, current: dict[str, Any]) -> tuple[dict[str, float], list[str]]:
    """Both axes' PID gains designed on ``config``, and how each was obtained.

    The tuning assistant first (step test, rule, its safety adjustments); when none of its
    stages meets the margin floors at this period, the rule's gains are scaled down (and given
    derivative lead) until the validator accepts them with every margin above the soft floors
    (:func:`~acrov_core.analysis.damping_advice.damping_suggestion`); when nothing passes, the
    axis keeps its current gains.
    """
    from acrov_core.analysis.damping_advice import damping_suggestion
    from acrov_core.analysis.tuning import tune_pid
    from acrov_core.controllers.pid import PIDController

    gains: dict[str, float] = {}
    notes: list[str] = []
    context = config.controller_context()
    for dof in ("depth", "pitch"):
        try:
            tuned = tune_pid(dof, config=config, nominal_run=False)
        except ValueError as exc:
            raise UserError(f"the {dof} design failed on the identified plant: {exc}") from None
        if tuned.safe:
            gains.update(tuned.gains)
            notes.append(f"{dof}: the {tuned.criterion.upper()} rule ({tuned.final.stage})")
            continue
        start = PIDController({**current, **tuned.gains}, context=context)
        suggestion = damping_suggestion(start, dof)
        if suggestion is None:
            notes.append(f"{dof}: no design meets the margin floors on the identified plant: current gains kept")
            continue
        gains.update({**tuned.gains, **suggestion.changes})
        notes.append(f"{dof}: the {tuned.criterion.upper()} rule's gains miss the floors at this period; scaled "
                     f"until the validator accepts them")
    return gains, notes


def _design_l1(controller: str, config: Any, current: dict[str, Any]) -> tuple[dict[str, float], list[str]]:
    """The L1 design rules' gains on ``config`` (:func:`~acrov_core.analysis.l1_vehicle_design.designed_l1_gains`).

    The rules carry the controller's default design (made for App. E's vehicle) over to the identified
    one: its design model, the stiffness scaled by the heave mass and the righting moment, the
    reference model's damping ratio, the force bounds by the weight and W zG, and the depth rate gains
    cut to the smallest fraction the validator accepts with the margins' floors met. The gains the
    rules leave at their defaults keep the run's values. When no fraction passes, the current gains
    are kept, with the validator's reasons.
    """
    from acrov_core.analysis.l1_vehicle_design import designed_l1_gains

    try:
        gains, fraction, verdict = designed_l1_gains(controller, config.controller_context())
    except ValueError as exc:
        raise UserError(f"the L1 design failed on the identified plant: {exc}") from None
    model = (f"the L1 design rules on the identified plant: design model Mz {gains.get('mz_kg', current['mz_kg']):.4g} "
             f"kg, Dz {gains.get('dz_nspm', current['dz_nspm']):.4g} N s/m, Mtheta "
             f"{gains.get('mtheta_kgm2', current['mtheta_kgm2']):.4g} kg m^2; stiffness, damping ratio and force "
             f"bounds carried over from the default design; depth rate gains at {fraction:g} of their scaled values")
    if not verdict.ok:
        return {}, [model, "the validator refuses the design on the identified plant: current gains kept ("
                    + "; ".join(verdict.errors) + ")"]
    return gains, [model]


def _report(gains: dict[str, Any], current: dict[str, Any], plant_file: str, scenario: str,
            controller: str) -> GainsReport:
    """Validator and simulated run of ``controller`` with ``gains`` on the identified plant."""
    from acrov_core.analysis.validation import validate_gain_change
    from acrov_core.controllers.registry import controller_class
    from acrov_core.experiments.runner import run_scenario
    from acrov_core.experiments.scenarios import load_scenario

    sc = load_scenario(scenario, plant=plant_file)
    base = controller_class(controller)(current, context=sc.config().controller_context())
    verdict = validate_gain_change(base, {k: v for k, v in gains.items() if current.get(k) != v})
    summary = run_scenario(sc, controller, gains=gains).summary()
    return GainsReport(gains=gains, validator_ok=verdict.ok, errors=list(verdict.errors),
                       warnings=list(verdict.warnings),
                       margins={k: v for k, v in verdict.details.items()
                                if k.endswith("_margins") or k == "l1_condition"},
                       settling_time_s=summary["depth"]["settling_time_s"], depth_rmse_m=summary["depth"]["ss_rmse_m"],
                       pitch_rmse_rad=summary["pitch"]["ss_rmse_rad"], rms_force_n=summary["rms_force_n"])
