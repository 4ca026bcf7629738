"""``acrov analyze ...``: the stability-analysis commands.

``add_subparsers(subparsers)`` registers ``analyze`` with

- ``l1-condition``: the L1 sufficient condition (eq. 5.27) of a named design,
- ``margins``: gain and phase margins of the extended L1 example (ch. 6.4),
- ``nasf-conditions``: the recovered NASF gain conditions (App. B),
- ``gains``: a dry run of :func:`acrov_core.analysis.validation.validate_gain_change`, the
  check the operator server runs on every gain edit.

Each handler prints a short table, or with ``--json`` exactly one JSON object. Exit codes:
0 when the checked property holds (condition satisfied, closed loop stable), 1 when it does
not; user mistakes raise :class:`acrov_core.errors.UserError` (the top-level CLI exits 2).
Designs for ``l1-condition`` come from :data:`L1_DESIGNS` (``appendix-c``, and ``current``: the
default design of our ``l1`` controller, :func:`acrov_core.analysis.controller_designs.current_l1_design`);
:func:`register_l1_design` adds one, and :func:`run_l1_condition` takes a design object directly.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any, Callable, cast

from ..analysis.l1_condition import L1Design, Quadrature, appendix_c_design, l1_condition
from ..analysis.nasf_conditions import DEFAULT_BETA, nasf_conditions
from ..controllers.registry import controller_names
from ..errors import UserError

__all__ = [
    "L1_DESIGNS",
    "register_l1_design",
    "add_subparsers",
    "run_l1_condition",
    "l1_condition_command",
    "margins_command",
    "nasf_conditions_command",
    "gains_command",
    "parse_assignment",
]

L1_DESIGNS: dict[str, Callable[[], L1Design]] = {"appendix-c": appendix_c_design}
"""Named designs for ``--design``: name -> factory returning an :class:`L1Design`."""


def _current_design() -> L1Design:
    from ..analysis.controller_designs import current_l1_design  # imports the controller only when asked

    return current_l1_design()

_QUADRATURES = ("thesis", "converged")


def register_l1_design(name: str, factory: Callable[[], L1Design]) -> None:
    """Make ``acrov analyze l1-condition --design NAME`` evaluate ``factory()``."""
    L1_DESIGNS[name] = factory


register_l1_design("current", _current_design)


def add_subparsers(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> argparse.ArgumentParser:
    """Register ``analyze`` and its sub-commands on a top-level ``add_subparsers()`` object.

    Returns
    -------
    argparse.ArgumentParser
        The ``analyze`` parser.
    """
    analyze = subparsers.add_parser("analyze", help="stability analysis: L1 condition, margins, NASF conditions",
                                    description=__doc__.split("\n\n")[1] if __doc__ else None)
    commands = analyze.add_subparsers(dest="analyze_command", metavar="COMMAND", required=True)

    p = commands.add_parser("l1-condition", help="L1 sufficient condition ||G||_L1 < bound (eq. 5.27, App. C)")
    p.add_argument("--design", default="appendix-c", help="design name (default appendix-c)")
    p.add_argument("--quadrature", default="converged",
                   help="thesis (App. C's 15 s, 0.01 s rectangle rule) or converged (default)")
    p.add_argument("--with-feedthrough", action="store_true",
                   help="count the Dirac part of s(sI-Am)^-1 in rho_in (the thesis does not)")
    p.add_argument("--rtol", type=float, default=1e-4, help="relative tolerance of the converged norms")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=l1_condition_command)

    p = commands.add_parser("margins", help="margins of the extended L1 example (ch. 6.4, Tables 6.1-6.5)")
    p.add_argument("--gamma", type=float, default=1e5, help="adaptation gain Gamma (default 1e5)")
    p.add_argument("--filter-pole", type=float, default=1.0, help="a in C(s) = a/(s+a) [rad/s] (default 1)")
    p.add_argument("--kp", type=float, default=3.0, help="PID augmentation KP (default 3)")
    p.add_argument("--ki", type=float, default=0.5, help="PID augmentation KI (default 0.5)")
    p.add_argument("--kd", type=float, default=0.2, help="PID augmentation KD (default 0.2)")
    p.add_argument("--nyquist", metavar="FILE.png", help="write the Nyquist plot (Fig. 6.5) to this PNG")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=margins_command)

    p = commands.add_parser("nasf-conditions", help="NASF gain conditions (App. B, recovered)")
    p.add_argument("--c0", type=float, default=0.3, help="weight of e in y_A = c0 e + c1 e_dot (Table 8.1: 0.3)")
    p.add_argument("--c1", type=float, default=0.1, help="weight of e_dot (Table 8.1: 0.1)")
    p.add_argument("--kp", type=float, nargs="+", default=[1.0, 0.4], help="Kp per axis (Table 8.1: 1 0.4)")
    p.add_argument("--ki", type=float, nargs="+", default=[0.042, 2.0], help="Ki per axis (Table 8.1: 0.042 2)")
    p.add_argument("--kd", type=float, nargs="+", default=[1.0, 0.6], help="Kd per axis (Table 8.1: 1 0.6)")
    p.add_argument("--beta", type=float, default=DEFAULT_BETA, help=f"beta > 0 of App. B (default {DEFAULT_BETA:g})")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=nasf_conditions_command)

    p = commands.add_parser("gains", help="dry run of the server's gain-edit check (validate_gain_change)")
    p.add_argument("--controller", default="pid", help=f"one of {', '.join(controller_names())} (default pid)")
    p.add_argument("--set", dest="assignments", metavar="KEY=VALUE", action="append", default=[],
                   help="proposed gain, repeatable (values: numbers, nan, inf, true/false, JSON)")
    p.add_argument("--plant", default=None, metavar="NAME|FILE",
                   help="the vehicle the check assumes: a plant name (the data folder's plants/, then the shipped "
                        "ones) or a plant file (default appendix-e)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=gains_command)

    p = commands.add_parser("l1-design", help="the L1 family's gains for a vehicle by the design rules, checked in "
                                              "flight (the plant files' [gains.<controller>] tables)")
    p.add_argument("--controller", required=True, help="one of l1, l1_ext_pid, l1_ext_np, l1_ext_sat")
    p.add_argument("--scenario", required=True, help="the flight the design is judged on, e.g. bluerov2-nominal "
                                                     "(its plant is the vehicle)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=l1_design_command)
    result: argparse.ArgumentParser = analyze
    return result


# --------------------------------------------------------------------------------------
def _finite(value: float, option: str, *, positive: bool = False, non_negative: bool = False) -> float:
    if not math.isfinite(value):
        raise UserError(f"{option}: must be a finite number, got {value}")
    if positive and value <= 0:
        raise UserError(f"{option}: must be > 0, got {value:g}")
    if non_negative and value < 0:
        raise UserError(f"{option}: must be >= 0, got {value:g}")
    return value


def _fmt(value: float | None, unit: str = "", digits: int = 4) -> str:
    if value is None:
        return "inf"
    return f"{value:.{digits}g}{(' ' + unit) if unit else ''}"


def _table(rows: list[tuple[str, str]]) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def run_l1_condition(design: L1Design, *, quadrature: str = "converged", include_feedthrough: bool = False,
                     rtol: float = 1e-4, as_json: bool = False) -> int:
    """Evaluate and print the L1 condition of ``design``; 0 if satisfied, else 1."""
    if quadrature not in _QUADRATURES:
        raise UserError(f"--quadrature: must be one of {', '.join(_QUADRATURES)}, got {quadrature!r}")
    if not (math.isfinite(rtol) and 0 < rtol < 0.1):
        raise UserError(f"--rtol: must be in (0, 0.1), got {rtol:g}")
    result = l1_condition(design, quadrature=cast(Quadrature, quadrature),  # checked above
                          include_feedthrough=include_feedthrough, rtol=rtol)
    if as_json:
        print(result.model_dump_json())
    else:
        verdict = "satisfied" if result.satisfied else "NOT satisfied"
        print(f"L1 condition (eq. 5.27), design {result.design}, {result.quadrature} quadrature: {verdict}")
        print(_table([
            ("||G||_L1", f"{result.g_l1_norm:.4f}"),
            ("bound", f"{result.bound:.4f}"),
            ("margin", f"{result.margin:.4g}"),
            ("rho_in", f"{result.rho_in:.4f}" + (" (with feedthrough)" if result.include_feedthrough else "")),
            ("rho_r", f"{result.rho_r:.4f}"),
            ("L_rho_r", f"{result.L_rho_r:.4f}"),
            ("||H C k_g||_L1", f"{result.kg_c_h_l1_norm:.4f}"),
            ("grid", f"{result.horizon_s:g} s horizon, {result.step_s:g} s step"
                     + (f", last change {result.rel_change:.1e}" if result.rel_change is not None else "")
                     + ("" if result.converged else " (NOT converged)")),
        ]))
    return 0 if result.satisfied else 1


def l1_condition_command(args: argparse.Namespace) -> int:
    """Handler of ``acrov analyze l1-condition``."""
    factory = L1_DESIGNS.get(args.design)
    if factory is None:
        raise UserError(f"--design: unknown design {args.design!r}; known: {', '.join(sorted(L1_DESIGNS))}")
    return run_l1_condition(factory(), quadrature=args.quadrature, include_feedthrough=args.with_feedthrough,
                            rtol=args.rtol, as_json=args.json)


def _png_path(value: str) -> Path:
    path = Path(value)
    if path.suffix.lower() != ".png":
        raise UserError(f"--nyquist: the file must end in .png, got {value!r}")
    if not path.parent.is_dir():
        raise UserError(f"--nyquist: directory {str(path.parent)!r} does not exist")
    return path


def margins_command(args: argparse.Namespace) -> int:
    """Handler of ``acrov analyze margins``."""
    gamma = _finite(args.gamma, "--gamma", positive=True)
    pole = _finite(args.filter_pole, "--filter-pole", positive=True)
    kp, ki, kd = (_finite(getattr(args, g), f"--{g}", non_negative=True) for g in ("kp", "ki", "kd"))
    png = _png_path(args.nyquist) if args.nyquist else None
    # python-control pulls in matplotlib.pyplot (about 1 s): only this command pays for it.
    from ..analysis.margins import extended_l1_margins, extended_l1_nyquist

    result = extended_l1_margins(gamma, pole, kp, ki, kd)
    if png is not None:
        extended_l1_nyquist(gamma, pole, kp, ki, kd, png)
    if args.json:
        payload = result.model_dump(mode="json")
        if png is not None:
            payload["nyquist_png"] = str(png)
        print(json.dumps(payload))
    else:
        n = result.nominal
        print(f"Extended L1 example (ch. 6.4): Gamma {gamma:g}, C(s) = {pole:g}/(s+{pole:g}), "
              f"KP {kp:g}, KI {ki:g}, KD {kd:g}")
        print(_table([
            ("", f"{'nominal L1':>14}  {'PID extended':>14}"),
            ("gain margin", f"{_fmt(n.gain_margin_db, 'dB'):>14}  {_fmt(result.gain_margin_db, 'dB'):>14}"),
            ("phase margin", f"{_fmt(n.phase_margin_deg, 'deg'):>14}  {_fmt(result.phase_margin_deg, 'deg'):>14}"),
            ("phase crossover", f"{_fmt(n.phase_crossover_rad_s, 'rad/s'):>14}  "
                                f"{_fmt(result.phase_crossover_rad_s, 'rad/s'):>14}"),
            ("gain crossover", f"{_fmt(n.gain_crossover_rad_s, 'rad/s'):>14}  "
                               f"{_fmt(result.gain_crossover_rad_s, 'rad/s'):>14}"),
            ("closed loop", f"{'stable' if n.closed_loop_stable else 'UNSTABLE':>14}  "
                            f"{'stable' if result.closed_loop_stable else 'UNSTABLE':>14}"),
        ]))
        if png is not None:
            print(f"Nyquist plot written to {png}")
    return 0 if result.closed_loop_stable else 1


def nasf_conditions_command(args: argparse.Namespace) -> int:
    """Handler of ``acrov analyze nasf-conditions``."""
    c0 = _finite(args.c0, "--c0", positive=True)
    c1 = _finite(args.c1, "--c1", positive=True)
    beta = _finite(args.beta, "--beta", positive=True)
    gains = {g: [_finite(v, f"--{g}", non_negative=True) for v in getattr(args, g)] for g in ("kp", "ki", "kd")}
    if not len(gains["kp"]) == len(gains["ki"]) == len(gains["kd"]):
        raise UserError("--kp, --ki, --kd: give the same number of values (one per axis), got "
                        f"{len(gains['kp'])}, {len(gains['ki'])}, {len(gains['kd'])}")
    result = nasf_conditions(c0, c1, gains["kp"], gains["ki"], gains["kd"], beta=beta)
    if args.json:
        print(result.model_dump_json())
    else:
        verdict = "satisfied" if result.satisfied else "NOT satisfied"
        print(f"NASF conditions (App. B, recovered), y_A = {c0:g} e + {c1:g} e_dot, beta {beta:g}: {verdict}")
        for axis in result.axes:
            print(f"{axis.axis}: Kp {axis.kp:g}, Ki {axis.ki:g}, Kd {axis.kd:g}")
            for q in axis.inequalities:
                status = "ok  " if q.satisfied else "FAIL"
                print(f"  {status} ({q.name}) {q.expression}: {q.lhs:.4g} vs {q.rhs:.4g}, margin {q.margin:+.4g}")
    return 0 if result.satisfied else 1


def parse_assignment(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` -> (key, value): a number (``nan``, ``inf`` included), true/false, JSON, else the text."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise UserError(f"--set: expected KEY=VALUE, got {text!r}")
    lowered = raw.lower()
    if lowered in ("true", "false"):
        return key, lowered == "true"
    for number in (int, float):  # float() reads nan and inf: the dry run must show their errors
        try:
            return key, number(raw)
        except ValueError:
            pass
    try:
        return key, json.loads(raw)
    except json.JSONDecodeError:
        return key, raw


def gains_command(args: argparse.Namespace) -> int:
    """Handler of ``acrov analyze gains``: 0 if the change would be accepted, 1 if refused."""
    from ..analysis.validation import validate_gain_change
    from ..controllers.registry import make_controller

    changes = dict(parse_assignment(a) for a in args.assignments)
    context = None
    if args.plant is not None:
        from acrov_core.experiments.plant_files import load_plant

        context = load_plant(args.plant).config().controller_context()
    controller = make_controller(args.controller, context=context)  # UserError for an unknown name
    verdict = validate_gain_change(controller, changes)
    if args.json:
        print(json.dumps(verdict.model_dump(mode="json"), allow_nan=False))
    else:
        shown = ", ".join(f"{k} = {v!r}" for k, v in changes.items()) or "no change (the defaults)"
        print(f"Gain change for {controller.name}: {shown}: {'ACCEPTED' if verdict.ok else 'REFUSED'}")
        for e in verdict.errors:
            print(f"  error:   {e}")
        for w in verdict.warnings:
            print(f"  warning: {w}")
        for key in ("depth_margins", "pitch_margins", "depth_fixed_gain_margins", "pitch_fixed_gain_margins"):
            m = verdict.details.get(key)
            if m is not None:
                print(f"  {key.replace('_', ' ')}: GM {_fmt(m['gain_margin_db'], 'dB')}, "
                      f"PM {_fmt(m['phase_margin_deg'], 'deg')}, "
                      f"{'stable' if m['closed_loop_stable'] else 'UNSTABLE'}")
        l1 = verdict.details.get("l1_condition")
        if l1 is not None:
            print(f"  L1 condition: ||G||_L1 {l1['g_l1_norm']:.4g} vs bound {l1['bound']:.4g}, "
                  f"{'satisfied' if l1['satisfied'] else 'violated'}")
    return 0 if verdict.ok else 1


def l1_design_command(args: argparse.Namespace) -> int:
    """Handler of ``acrov analyze l1-design``: the design as a ``[gains.<controller>]`` table; 1 if none flies."""
    from ..analysis.l1_vehicle_design import L1_FAMILY, flown_l1_gains
    from ..experiments.scenarios import load_scenario

    if args.controller not in L1_FAMILY:
        raise UserError(f"--controller: the L1 design rules cover {', '.join(L1_FAMILY)}, not {args.controller!r}")
    design = flown_l1_gains(args.controller, load_scenario(args.scenario))
    if args.json:
        print(json.dumps(None if design is None else design.model_dump(mode="json"), allow_nan=False))
    elif design is None:
        print(f"No design of {args.controller} settles on {args.scenario} as well as the defaults: keep them.")
    else:
        print(f"# augmentation x{design.augmentation_fraction:g}, depth rate gains x{design.rate_fraction:g}; "
              f"flown {design.flown}: depth settling {design.depth_settling_s:g} s, depth RMSE "
              f"{design.depth_ss_rmse_m * 1000:.2f} mm, pitch RMSE {design.pitch_ss_rmse_rad * 1000:.1f} mrad, "
              f"score {design.score:.2f} of 2")
        print(f"[gains.{args.controller}]")
        for key, value in design.gains.items():
            print(f"{key} = {value!r}")
    return 0 if design is not None else 1
