"""The PID tuning assistant: step test, model, rule, safety check, nominal run (ch. 4.2.2).

:func:`tune_pid` does what ``acrov tune pid`` prints:

1. **Step test** on the vehicle (:func:`~acrov_core.analysis.step_test.open_loop_step`): the
   simulated AC-ROV now, the same command sequence on hardware later.
2. **Model.** Depth, an integrator plus dead time (eq. 4.3, Fig. 4.2): the baseline's
   linear trend (the bias never balances the floatability exactly) is removed, then
   :func:`~acrov_core.analysis.pid_tuning.fit_ipdt` reads ``K`` and ``L`` from the
   asymptote's tangent. Pitch, self-regulating (Fig. 4.3): the baseline's mean is removed
   and :func:`~acrov_core.analysis.pid_tuning.fit_s_shaped` reads ``T_u``, ``T_a`` and the
   static gain from the inflection tangent, the settled value being the mean of the second
   half of the record.
3. **Rule.** ISE, ITSE, ISTSE (Table 4.1, IPDT, depth only) or open-loop Ziegler-Nichols
   (``zn``; for an integrating response the reaction-curve form ``K_p = 1.2 / (K L)``,
   ``T_i = 2 L``, ``T_d = L / 2``). Defaults: ISTSE for depth, ZN for pitch, as the thesis.
4. **Safety check** of the discrete loop the controller closes at the sample period
   (:func:`~acrov_core.analysis.margins.pid_loop_margins`) against the floors of
   :mod:`acrov_core.analysis.validation` (6 dB, 30 deg). The rules are continuous-time
   and know nothing of the 100 ms sample period. If the rule's gains miss the floors, the
   tool says so and applies, explicitly and in this order:

   a. *sampling correction*: the rule again with the dead time plus the delays sampling
      adds, ``L + T/2 + T`` (zero-order hold, half a period on average; computational delay,
      the one period :func:`pid_loop` models). Standard practice for digital PID
      (Astrom & Hagglund), and it keeps the rule's form;
   b. *gain reduction*: all three gains scaled down together in 0.5 dB steps (``T_i`` and
      ``T_d`` kept) until the floors are met, at most 40 dB.

   ``adjust=False`` reports the rule's gains as they are.
5. **Nominal run** (``run_scenario("nominal", "pid")``, 180 s) with the tuned axis and the
   other axis at its default gains, checked against :data:`NOMINAL_PID_BOUNDS`.

Measured on the simulated vehicle (seed 0): depth ``K = 0.0835 m/(N s)``, ``L = 0.31 s``
(the model's lag sum is 0.33 s: 0.25 s of M/D, 0.05 s of thruster lag, 0.03 s of sensor
latency), far shorter than the pool's ``L = 5.81 s`` implied by the thesis' gains, so the
rule's gains are ten times the thesis' and miss the floors at T = 0.1 s; see
``docs/tuning-safety.md`` for the figures.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .margins import Margins, pid_loop_margins
from .pid_tuning import (
    CRITERIA,
    Criterion,
    IPDTModel,
    PIDGainSet,
    SShapedModel,
    fit_ipdt,
    fit_s_shaped,
    ipdt_pid_gains,
    ziegler_nichols_open_loop,
)
from .step_test import StepResponse, open_loop_step
from .validation import DEFAULT_FLOORS, MarginFloors, margin_findings, meets_floors

if TYPE_CHECKING:
    from acrov_core.closed_loop.simulation import SimConfig
    from acrov_core.plant.vehicle import VehicleParams

__all__ = [
    "CRITERIA",
    "DEFAULT_CRITERION",
    "NOMINAL_PID_BOUNDS",
    "TuningStage",
    "TuningResult",
    "identify_ipdt",
    "identify_s_shaped",
    "rule_gains",
    "safe_gains",
    "nominal_bounds_check",
    "tune_pid",
    "plot_tuning",
]

Dof = Literal["depth", "pitch"]
DEFAULT_CRITERION = {"depth": "istse", "pitch": "zn"}

NOMINAL_PID_BOUNDS = {
    # What `acrov run nominal --controller pid` must achieve with the shipped PID gains.
    "depth_settling_time_s_max": 45.0,
    "depth_ss_rmse_m_max": 0.05,
    "pitch_ss_rmse_deg_max": 1.5,
    "rms_force_n_min": 0.9,
    "rms_force_n_max": 2.2,
}
GAIN_STEP_DB = 0.5
MAX_REDUCTION_DB = 40.0


class TuningStage(BaseModel):
    """Gains at one stage of the assistant and their discrete-time margins."""

    model_config = ConfigDict(frozen=True)

    stage: str = Field(description="'rule', 'sampling correction' or 'gain reduction'")
    note: str = Field(description="What was done, with the numbers")
    gains: PIDGainSet
    margins: Margins
    meets_floors: bool
    findings: list[str] = Field(description="Margin messages (empty when the floors are met)")


class TuningResult(BaseModel):
    """Everything ``acrov tune pid`` reports."""

    model_config = ConfigDict(frozen=True)

    dof: Dof
    criterion: str
    step_size: float = Field(description="Input step [N for depth, N m for pitch]")
    baseline_drift_per_s: float = Field(description="Trend removed from the depth record [m/s]; 0 for pitch")
    model: dict[str, float] = Field(description="Identified model (IPDT: K, L, a; S-shaped: T_u, T_a, K)")
    period_s: float = Field(description="Control period the margins are computed at [s]")
    floors: MarginFloors
    stages: list[TuningStage] = Field(description="The rule, then any safety adjustment, in order")
    safe: bool = Field(description="The final gains meet the margin floors")
    gains: dict[str, float] = Field(description="Final gains as PIDGains fields of this axis")
    nominal: dict[str, Any] | None = Field(None, description="Summary of the nominal run with the final gains")
    nominal_checks: dict[str, bool] | None = Field(None, description="Each bound of NOMINAL_PID_BOUNDS: met?")
    figure_png: str | None = None

    @property
    def final(self) -> TuningStage:
        return self.stages[-1]


# --------------------------------------------------------------------------------------
# Model identification
# --------------------------------------------------------------------------------------
def _baseline_trend(step: StepResponse) -> tuple[float, float]:
    base = step.baseline
    if base.sum() < 3:
        return 0.0, 0.0
    slope, intercept = np.polyfit(step.t_s[base], step.output[base], 1)
    return float(slope), float(intercept)


def identify_ipdt(step: StepResponse) -> tuple[IPDTModel, float]:
    """IPDT model of a depth step (Fig. 4.2) after removing the baseline's linear trend.

    Returns
    -------
    (IPDTModel, drift) : the model, and the trend removed [m/s]
    """
    slope, intercept = _baseline_trend(step)
    y = step.output - (slope * step.t_s + intercept)
    return fit_ipdt(step.t_s, y, step_time_s=0.0, step_amplitude=step.step_size), slope


def identify_s_shaped(step: StepResponse) -> SShapedModel:
    """T_u, T_a and static gain of a pitch step (Fig. 4.3), settled value from the second half."""
    after = step.t_s > 0.0
    final = float(step.output[step.t_s >= 0.5 * step.t_s[-1]].mean())
    # No extra smoothing: the pitch settles in about 4 samples at 10 Hz, a moving average would
    # flatten the inflection tangent.
    if after.sum() < 5:
        raise ValueError("the pitch record is too short after the step")
    return fit_s_shaped(step.t_s, step.output, step_time_s=0.0, step_amplitude=step.step_size, final_value=final,
                        smooth_samples=1, window_samples=1)


def rule_gains(model: IPDTModel | SShapedModel, criterion: str, *, extra_delay_s: float = 0.0) -> PIDGainSet:
    """Gains by ``criterion`` for ``model``, with ``extra_delay_s`` added to its dead time.

    Parameters
    ----------
    model : IPDTModel or SShapedModel
    criterion : {"ise", "itse", "istse", "zn"}
    extra_delay_s : float
        Added to ``L`` (IPDT) or ``T_u`` (S-shaped) [s].

    Returns
    -------
    PIDGainSet
    """
    if isinstance(model, IPDTModel):
        big_l = model.dead_time_s + extra_delay_s
        if criterion == "zn":
            # Reaction-curve form for an integrating response: T_a / K of Fig. 4.3 is 1 / slope.
            return ziegler_nichols_open_loop(1.0 / model.gain_per_s, big_l)
        shifted = IPDTModel(gain_per_s=model.gain_per_s, dead_time_s=big_l)
        return ipdt_pid_gains(shifted, cast(Criterion, criterion.upper()))  # checked against the table there
    if criterion != "zn":
        raise ValueError(f"criterion {criterion!r} is an IPDT rule (Table 4.1); an S-shaped response takes 'zn'")
    return ziegler_nichols_open_loop(model.rise_time_s, model.delay_time_s + extra_delay_s,
                                     process_gain=model.static_gain)


# --------------------------------------------------------------------------------------
# Safety
# --------------------------------------------------------------------------------------
def _stage(name: str, note: str, gains: PIDGainSet, dof: Dof, period_s: float, filter_s: float,
           vehicle: VehicleParams | None,
           floors: MarginFloors) -> TuningStage:
    margins = pid_loop_margins(gains.kp, gains.ki, gains.kd, axis=dof, period_s=period_s,
                               derivative_filter_s=filter_s, vehicle=vehicle)
    errors, warnings = margin_findings(dof, margins, floors)
    return TuningStage(stage=name, note=note, gains=gains, margins=margins, meets_floors=meets_floors(margins, floors),
                       findings=errors + warnings)


def _scaled(gains: PIDGainSet, factor: float, db: float) -> PIDGainSet:
    return PIDGainSet(rule=f"{gains.rule}, -{db:g} dB", kp=gains.kp * factor, ki=gains.ki * factor,
                      kd=gains.kd * factor, ti_s=gains.ti_s, td_s=gains.td_s)


def safe_gains(model: IPDTModel | SShapedModel, criterion: str, dof: Dof, *, period_s: float = 0.1,
               derivative_filter_s: float = 0.1, vehicle: VehicleParams | None = None,
               floors: MarginFloors = DEFAULT_FLOORS,
               adjust: bool = True) -> list[TuningStage]:
    """The rule's gains, then the safety adjustments they need (module docstring, step 4).

    Parameters
    ----------
    model : IPDTModel or SShapedModel
    criterion : str
    dof : {"depth", "pitch"}
    period_s : float
        Control period T [s].
    derivative_filter_s : float
        The PID's derivative filter [s] (``PIDGains.derivative_filter_s``).
    vehicle : VehicleParams, optional
        Plant of the margin computation.
    floors : MarginFloors
    adjust : bool
        False: stop after the rule.

    Returns
    -------
    list of TuningStage
        The last stage holds the gains to use (check its ``meets_floors``).
    """
    args = (dof, period_s, derivative_filter_s, vehicle, floors)
    stages = [_stage("rule", f"{criterion.upper()} on the identified model", rule_gains(model, criterion), *args)]
    if stages[-1].meets_floors or not adjust:
        return stages
    extra = 1.5 * period_s
    stages.append(_stage("sampling correction",
                         f"dead time + T/2 (hold) + T (computational delay) = +{extra:g} s",
                         rule_gains(model, criterion, extra_delay_s=extra), *args))
    if stages[-1].meets_floors:
        return stages
    base = stages[-1].gains
    for n in range(1, int(MAX_REDUCTION_DB / GAIN_STEP_DB) + 1):
        db = n * GAIN_STEP_DB
        stage = _stage("gain reduction", f"Kp, Ki, Kd of the sampling correction x {10 ** (-db / 20):.3g} "
                                         f"(-{db:g} dB; T_i, T_d kept)",
                       _scaled(base, 10.0 ** (-db / 20.0), db), *args)
        if stage.meets_floors:
            stages.append(stage)
            return stages
    return stages


# --------------------------------------------------------------------------------------
# Nominal run
# --------------------------------------------------------------------------------------
def nominal_bounds_check(summary: dict[str, Any]) -> dict[str, bool]:
    """Each bound of :data:`NOMINAL_PID_BOUNDS` on a run summary: met?"""
    b = NOMINAL_PID_BOUNDS
    settle = summary["depth"]["settling_time_s"]
    pitch_deg = math.degrees(summary["pitch"]["ss_rmse_rad"])
    return {
        "depth_settled_within_45_s": settle is not None and settle <= b["depth_settling_time_s_max"],
        "depth_ss_rmse_below_5_cm": summary["depth"]["ss_rmse_m"] < b["depth_ss_rmse_m_max"],
        "pitch_ss_rmse_below_1_5_deg": pitch_deg < b["pitch_ss_rmse_deg_max"],
        "never_surfaced": not summary["surfaced"],
        "rms_force_0_9_to_2_2_n": b["rms_force_n_min"] <= summary["rms_force_n"] <= b["rms_force_n_max"],
    }


def _axis_fields(dof: Dof, gains: PIDGainSet) -> dict[str, float]:
    return {f"{dof}_kp": gains.kp, f"{dof}_ki": gains.ki, f"{dof}_kd": gains.kd}


# --------------------------------------------------------------------------------------
# The assistant
# --------------------------------------------------------------------------------------
def tune_pid(dof: Dof, criterion: str | None = None, *, config: SimConfig | None = None,
             plant: str | None = None, seed: int = 0, adjust: bool = True,
             nominal_run: bool = True, figure: str | Path | None = None,
             floors: MarginFloors = DEFAULT_FLOORS) -> TuningResult:
    """Tune the PID of one axis from an open-loop step test (module docstring).

    Parameters
    ----------
    dof : {"depth", "pitch"}
    criterion : {"ise", "itse", "istse", "zn"}, optional
        Default: ISTSE for depth, ZN for pitch (the thesis' choices).
    config : SimConfig, optional
        The simulated vehicle (default: ``plant``'s, else App. E's AC-ROV).
    plant : str, optional
        A plant name or plant file (``--plant``): the step test's vehicle when ``config`` is
        not given, and the nominal run's plant.
    seed : int
        Sensor-noise seed of the step test.
    adjust : bool
        Apply the safety adjustments if the rule's gains miss the floors.
    nominal_run : bool
        Run the nominal scenario with the final gains.
    figure : str or Path, optional
        PNG path for the step response and the fitted model.
    floors : MarginFloors

    Returns
    -------
    TuningResult
    """
    from ..controllers.pid import PIDGains
    from acrov_core.closed_loop.simulation import SimConfig

    if dof not in ("depth", "pitch"):
        raise ValueError(f"dof must be 'depth' or 'pitch', not {dof!r}")
    criterion = (criterion or DEFAULT_CRITERION[dof]).lower()
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, not {criterion!r}")
    if dof == "pitch" and criterion != "zn":
        raise ValueError(f"criterion {criterion!r} is an IPDT rule (Table 4.1, depth); pitch is S-shaped: use zn")
    if config is None:
        from acrov_core.experiments.plant_files import load_plant

        config = load_plant(plant).config() if plant is not None else SimConfig()
    step = open_loop_step(dof, config=config, seed=seed)
    model: IPDTModel | SShapedModel
    if dof == "depth":
        model, drift = identify_ipdt(step)
        model_numbers = {"K_per_s": model.gain_per_s, "L_s": model.dead_time_s, "a": model.a}
    else:
        shaped = identify_s_shaped(step)
        model, drift = shaped, 0.0
        model_numbers = {"Tu_s": shaped.delay_time_s, "Ta_s": shaped.rise_time_s, "K": shaped.static_gain}
    stages = safe_gains(model, criterion, dof, period_s=config.control_period_s,
                        derivative_filter_s=PIDGains().derivative_filter_s, vehicle=config.vehicle,
                        floors=floors, adjust=adjust)
    final = stages[-1]
    gains = _axis_fields(dof, final.gains)
    nominal = checks = None
    if nominal_run:
        from acrov_core.experiments.runner import run_scenario
        from acrov_core.experiments.scenarios import load_scenario

        nominal = run_scenario(load_scenario("nominal", plant=plant), "pid", gains=gains).summary()
        checks = nominal_bounds_check(nominal)
    png = None
    if figure is not None:
        png = str(plot_tuning(step, model, drift, final, figure))
    return TuningResult(dof=dof, criterion=criterion, step_size=step.step_size, baseline_drift_per_s=drift,
                        model=model_numbers, period_s=config.control_period_s, floors=floors, stages=stages,
                        safe=final.meets_floors, gains=gains, nominal=nominal, nominal_checks=checks,
                        figure_png=png)


# --------------------------------------------------------------------------------------
# Figure
# --------------------------------------------------------------------------------------
def plot_tuning(step: StepResponse, model: IPDTModel | SShapedModel, drift: float, final: TuningStage,
                path: str | Path) -> Path:
    """PNG of the step response (as fitted) with the model's tangent construction (Fig. 4.2 / 4.3).

    Depth in cm, pitch in degrees: a figure for people.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    t = step.t_s
    if isinstance(model, IPDTModel):
        scale, unit = 100.0, "cm"
        slope, intercept = _baseline_trend(step)
        y = step.output - (slope * t + intercept)
        fit = model.gain_per_s * step.step_size * np.clip(t - model.dead_time_s, 0.0, None)
        label = f"IPDT fit: K = {model.gain_per_s:.4g} m/(N s), L = {model.dead_time_s:.3g} s"
        marks = [(model.dead_time_s, f"L = {model.dead_time_s:.2f} s")]
        title = f"Depth step {step.step_size:g} N (baseline drift {1000 * drift:.2f} mm/s removed)"
    else:
        scale, unit = math.degrees(1.0), "deg"
        y = step.output
        y_end = model.static_gain * step.step_size
        tu, ta = model.delay_time_s, model.rise_time_s
        fit = np.clip((t - tu) / ta, 0.0, 1.0) * y_end
        label = f"tangent: Tu = {tu:.3g} s, Ta = {ta:.3g} s, K = {model.static_gain:.3g} rad/(N m)"
        marks = [(tu, f"Tu = {tu:.2f} s"), (tu + ta, "Tu + Ta")]
        title = f"Pitch step {step.step_size:g} N m"
    fig = Figure(figsize=(8.0, 4.8))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(t, scale * y, ".", color="tab:blue", markersize=4, label="measured (sensor, 10 Hz)")
    ax.plot(t, scale * fit, "-", color="tab:red", label=label)
    for i, (x, text) in enumerate(marks):
        ax.axvline(x, color="0.6", linestyle=":", linewidth=1)
        ax.annotate(text, (x, 0.06 + 0.07 * i), xycoords=("data", "axes fraction"), xytext=(3, 0),
                    textcoords="offset points", fontsize=8)
    ax.axvline(0.0, color="k", linewidth=0.8)
    g = final.gains
    ax.set(xlabel="time from the step [s]", ylabel=f"change [{unit}]",
           title=f"{title}\nfinal gains ({final.stage}): Kp {g.kp:.4g}, Ki {g.ki:.4g}, Kd {g.kd:.4g}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path
