"""``acrov retune``: identify from a recording, design gains, validate, compare (parsing and printing only).

The work is :func:`acrov_core.assistant.retune.retune`. Nothing is applied: the report proposes
gains, which the pilot applies with the ordinary gain edit (PATCH /api/controller/gains).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from acrov_core.assistant.retune import GainsReport, RetuneResult

__all__ = ["add_subparsers", "retune_command", "format_retune"]


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``retune`` on the ``acrov`` parser."""
    p = sub.add_parser("retune", help="identify the plant from a recording, design gains on it, validate them and "
                                      "compare them with the current ones in simulation")
    p.add_argument("path", help="a server recording folder (recordings/ID) or an acrov run --out folder")
    p.add_argument("--controller", default="pid", help="the controller to design: pid (the tuning assistant) or l1, l1_ext_pid, l1_ext_np, "
                        "l1_ext_sat (the L1 design rules); default pid")
    p.add_argument("--plant", default=None, metavar="NAME|FILE",
                   help="the recording's plant (default: the one the recording names, else appendix-e)")
    p.add_argument("--out", default=None, metavar="PLANT.toml", help="write the identified plant here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=retune_command)


def _gains_line(name: str, r: "GainsReport") -> str:
    settle = "none" if r.settling_time_s is None else f"{r.settling_time_s:.1f} s"
    loop = r.margins.get("depth_margins") or r.margins.get("depth_fixed_gain_margins")
    pm = None if loop is None else loop.get("phase_margin_deg")
    margin = "" if loop is None else f"  depth PM {'inf' if pm is None else f'{pm:.0f} deg'}"
    condition = r.margins.get("l1_condition")
    if condition:  # eq. 5.27: ||G||_L1 against its bound (only sufficient; the defaults exceed it too)
        margin += f"  ||G||_L1 {condition['g_l1_norm'] / condition['bound']:.2f} x bound"
    return (f"  {name:<9} settling {settle:>8}  depth RMSE {100 * r.depth_rmse_m:5.2f} cm  pitch RMSE "
            f"{math.degrees(r.pitch_rmse_rad):5.2f} deg  RMS thrust {r.rms_force_n:5.2f} N{margin}  "
            f"validator {'ok' if r.validator_ok else 'REFUSES'}")


def format_retune(result: "RetuneResult") -> str:
    """The readable report: the identified parameters, then current and proposed side by side."""
    lines = [f"Retune of {result.recording} (plant {result.recording_plant!r}, scenario {result.scenario!r}, "
             f"{result.controller})", "Identified (95 % interval; NO: not fixed by this recording, kept):"]
    for p in result.parameters:
        was = "" if p.recording_plant_value is None else f"  (plant {p.recording_plant_value:.4g})"
        kept = "  KEPT at the plant's value: outside its range" if p.kept_because else ""
        lines.append(f"  {p.key:<44} {p.value:>10.4g}  [{p.ci_low:.4g}, {p.ci_high:.4g}]  "
                     f"{'yes' if p.identifiable else 'NO'}{was}{kept}")
    lines.append("Design: " + "; ".join(result.design))
    lines.append("On the identified plant, simulated:")
    lines.append(_gains_line("current", result.current))
    lines.append(_gains_line("proposed", result.proposed))
    changed = {k: v for k, v in result.proposed.gains.items() if result.current.gains.get(k) != v}
    lines.append("Proposed change (not applied; PATCH /api/controller/gains applies it): "
                 + json.dumps(changed))
    return "\n".join(lines)


def retune_command(args: argparse.Namespace) -> int:
    """Handler of ``acrov retune``."""
    from acrov_core.assistant.retune import retune

    result = retune(Path(args.path), controller=args.controller, plant=args.plant,
                    out=Path(args.out) if args.out else None)
    if args.json:
        print(json.dumps(result.model_dump(mode="json"), allow_nan=False))
    else:
        print(format_retune(result))
        if args.out:
            print(f"Wrote {args.out}")
    return 0
