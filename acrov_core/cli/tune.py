"""``acrov tune pid``: the PID tuning assistant (parsing and printing only).

The logic is :func:`acrov_core.analysis.tuning.tune_pid`. Exit code 0 when the final gains
meet the margin floors (and, with the nominal run, every bound of
:data:`~acrov_core.analysis.tuning.NOMINAL_PID_BOUNDS`), 1 when not;
user mistakes raise :class:`~acrov_core.errors.UserError` (exit 2).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import UserError

if TYPE_CHECKING:  # imported when the command runs: `acrov --help` stays fast
    from ..analysis.tuning import TuningResult

__all__ = ["add_subparsers", "tune_pid_command", "format_tuning"]


def add_subparsers(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> argparse.ArgumentParser:
    """Register ``tune pid`` on the top-level sub-commands."""
    from ..analysis.pid_tuning import CRITERIA  # not ..tuning: it imports python-control

    tune = subparsers.add_parser("tune", help="tuning assistant: PID gains from an open-loop step test (ch. 4.2.2)")
    commands = tune.add_subparsers(dest="tune_command", metavar="COMMAND", required=True)
    p = commands.add_parser("pid", help="step test, IPDT / S-shaped model, Table 4.1 or ZN gains, safety check, "
                                        "nominal run")
    p.add_argument("--dof", required=True, choices=("depth", "pitch"), help="axis to tune")
    p.add_argument("--criterion", choices=CRITERIA, default=None,
                   help="ise, itse, istse (Table 4.1, depth) or zn (open-loop Ziegler-Nichols); "
                        "default istse for depth, zn for pitch")
    p.add_argument("--plant", default=None, metavar="NAME|FILE",
                   help="plant of the step test and the nominal run: a plant name (the data folder's plants/, "
                        "then the shipped ones) or a plant file (default appendix-e)")
    p.add_argument("--seed", type=int, default=0, help="sensor-noise seed of the step test (default 0)")
    p.add_argument("--no-adjust", action="store_true",
                   help="report the rule's gains as they are, without the safety adjustments")
    p.add_argument("--no-run", action="store_true", help="skip the 180 s nominal run")
    p.add_argument("--out", default="runs", help="folder for the figure (default runs/)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=tune_pid_command)
    result: argparse.ArgumentParser = tune
    return result


def _fmt(value: float | None, unit: str, digits: int = 3) -> str:
    return "inf" if value is None else f"{value:.{digits}g} {unit}"


def format_tuning(result: TuningResult) -> str:
    """The human-readable report of a :class:`~acrov_core.analysis.tuning.TuningResult`."""
    m = result.model
    lines = []
    if result.dof == "depth":
        lines.append(f"Step test (simulated AC-ROV): heave force step {result.step_size:g} N; baseline drift "
                     f"{1000 * result.baseline_drift_per_s:.2f} mm/s removed")
        lines.append(f"IPDT model (eq. 4.3, Fig. 4.2): K = {m['K_per_s']:.4g} m/(N s), L = {m['L_s']:.3g} s, "
                     f"a = K L = {m['a']:.4g} m/N")
    else:
        lines.append(f"Step test (simulated AC-ROV): pitch moment step {result.step_size:g} N m")
        lines.append(f"S-shaped response (Fig. 4.3): Tu = {m['Tu_s']:.3g} s, Ta = {m['Ta_s']:.3g} s, "
                     f"K = {m['K']:.4g} rad/(N m)")
    f = result.floors
    lines.append(f"Discrete margins at T = {result.period_s:g} s (floors {f.soft_gain_margin_db:g} dB, "
                 f"{f.soft_phase_margin_deg:g} deg; hard {f.hard_gain_margin_db:g} dB, {f.hard_phase_margin_deg:g} deg):")
    for stage in result.stages:
        g, mg = stage.gains, stage.margins
        verdict = "meets the floors" if stage.meets_floors else "UNSAFE: " + "; ".join(stage.findings)
        lines.append(f"  {stage.stage:<19} Kp {g.kp:<8.4g} Ki {g.ki:<8.4g} Kd {g.kd:<8.4g} "
                     f"GM {_fmt(mg.gain_margin_db, 'dB'):<9} PM {_fmt(mg.phase_margin_deg, 'deg'):<9} {verdict}")
        if stage.stage != "rule":
            lines.append(f"  {'':<19} ({stage.note})")
    if len(result.stages) > 1:
        lines.append(f"Safety adjustment applied: the {result.criterion.upper()} rule's gains miss the floors at "
                     f"T = {result.period_s:g} s; using the '{result.final.stage}' gains.")
    lines.append("Gains: " + ", ".join(f"{k} = {v:.4g}" for k, v in result.gains.items())
                 + ("" if result.safe else "  (NOT SAFE: no adjustment met the floors)"))
    if result.nominal is not None:
        n = result.nominal
        settle = n["depth"]["settling_time_s"]
        lines.append(f"Nominal run ({n['duration_s']:g} s, other axis at its default gains): "
                     f"settling {_fmt(settle, 's')}, ss depth RMSE {100 * n['depth']['ss_rmse_m']:.2f} cm, "
                     f"pitch RMSE {math.degrees(n['pitch']['ss_rmse_rad']):.2f} deg, RMS force "
                     f"{n['rms_force_n']:.2f} N, surfaced {'yes' if n['surfaced'] else 'no'}")
        failed = [k for k, ok in (result.nominal_checks or {}).items() if not ok]
        lines.append("PID bounds of a nominal run: " + ("all met" if not failed else "NOT met: " + ", ".join(failed)))
    if result.figure_png:
        lines.append(f"Figure: {result.figure_png}")
    return "\n".join(lines)


def tune_pid_command(args: argparse.Namespace) -> int:
    """Handler of ``acrov tune pid``."""
    from ..analysis.tuning import tune_pid

    if args.seed < 0:
        raise UserError(f"--seed: must be >= 0, got {args.seed}")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out: cannot create {str(out)!r}: {exc.strerror}") from None
    criterion = args.criterion
    if args.dof == "pitch" and criterion not in (None, "zn"):
        raise UserError(f"--criterion {criterion}: Table 4.1's rules are for the integrating depth response; "
                        "pitch is S-shaped: use zn")
    name = criterion or ("istse" if args.dof == "depth" else "zn")
    figure = out / f"tune-pid-{args.dof}-{name}.png"
    try:
        result = tune_pid(args.dof, criterion, plant=args.plant, seed=args.seed, adjust=not args.no_adjust,
                          nominal_run=not args.no_run, figure=figure)
    except ValueError as exc:  # the step response gave no model (e.g. a broken sensor)
        raise UserError(f"tuning failed: {exc}") from None
    if args.json:
        payload = result.model_dump(mode="json")
        print(json.dumps(payload, allow_nan=False))
    else:
        print(format_tuning(result))
    ok = result.safe and (result.nominal_checks is None or all(result.nominal_checks.values()))
    return 0 if ok else 1
