"""``acrov identify``: heave and pitch parameters from a recording (parsing, files and printing only).

The work is :mod:`acrov_core.identification.identify`. PATH is a server recording folder
(``runs/recordings/ID/``: ``telemetry.csv`` and ``meta.json``) or an ``acrov run --out``
folder (``timeseries.csv``, ``metrics.json``). The plant (starting values, the anchor, the
thrusters' characteristic, the sensors) is ``--plant``, else the one the recording names
(``meta.json``'s ``plant``, or the plant of ``metrics.json``'s scenario), else ``appendix-e``.
Residual plots (one PNG per segment) are drawn only with ``--plots DIR``. Bad input raises
:class:`~acrov_core.errors.UserError` (one line, exit 2).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

from ..errors import UserError

if TYPE_CHECKING:
    from acrov_core.identification.identify import Axis, IdentificationResult
    from acrov_core.experiments.plant_files import PlantSpec

__all__ = ["add_subparsers", "identify_command", "format_identification", "segment_span"]

_AXES: dict[str, Sequence["Axis"]] = {"heave": ("heave",), "pitch": ("pitch",), "both": ("heave", "pitch")}


def segment_span(text: str) -> tuple[float, float]:
    """A ``--segment T0:T1`` value: two finite times [s], T0 < T1."""
    parts = text.split(":")
    try:
        t0, t1 = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T0:T1 in seconds, got {text!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1)) or t0 >= t1:
        raise argparse.ArgumentTypeError(f"expected finite times T0 < T1, got {text!r}")
    return t0, t1


def add_subparsers(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register ``identify`` on the ``acrov`` parser."""
    from acrov_core.identification.identify import ANCHORS, PARAMETERS

    p = sub.add_parser("identify", help="estimate heave and pitch parameters from a recording (least squares)")
    p.add_argument("path", help="a server recording folder (runs/recordings/ID) or an acrov run --out folder")
    p.add_argument("--model", choices=tuple(_AXES), default="heave", help="axis to identify (default heave)")
    p.add_argument("--segment", dest="segments", type=segment_span, action="append", default=[],
                   metavar="T0:T1", help="fit this span [s] (repeatable; default: the free decays, steps and holds "
                                         "found)")
    p.add_argument("--anchor", choices=ANCHORS, default="gain",
                   help="what fixes the force scale: the plant's thruster gain (default) or its mass plus added mass")
    p.add_argument("--hold", action="append", default=[], metavar="KEY",
                   choices=[i.key for i in PARAMETERS.values()],
                   help="hold this parameter at the plant's value (repeatable), e.g. thrusters.time_constant_s")
    p.add_argument("--plant", default=None, metavar="NAME|FILE",
                   help="the recording's plant (default: the one the recording names, else appendix-e)")
    p.add_argument("--out", default=None, metavar="PLANT.toml",
                   help="write the plant with the identifiable estimates replaced (ranges checked)")
    p.add_argument("--plots", default=None, metavar="DIR", help="write a residual plot (PNG) per segment here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=identify_command)


def _write_plant(result: "IdentificationResult", plant: "PlantSpec", out: Path, source: Path) -> None:
    """The plant with the identifiable estimates replaced, range-checked, written to ``out``."""
    from acrov_core.identification.plant_update import identified_plant

    try:
        new = identified_plant(result, plant, name=out.stem, source=source)
    except UserError as exc:
        raise UserError(f"--out {out}: {exc}") from None
    try:
        out.write_text(new.to_toml())
    except OSError as exc:
        raise UserError(f"--out: cannot write {str(out)!r}: {exc.strerror}") from None


def _plots(result: "IdentificationResult", folder: Path) -> list[Path]:
    from acrov_core.experiments.figures import plot_segment_fit

    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--plots: cannot create {str(folder)!r}: {exc.strerror}") from None
    paths = []
    for i, f in enumerate(result.segments, start=1):
        s = f.segment
        name = folder / f"segment{i:02d}-{s.axis}-{s.kind}-{s.t0_s:g}-{s.t1_s:g}s.png"
        paths.append(plot_segment_fit(f.t_s, f.measured, f.model, name, axis=s.axis,
                                      title=f"{s.axis} {s.kind} {s.t0_s:g}-{s.t1_s:g} s, "
                                            f"RMS residual {_residual(f.rms_residual, s.axis)}"))
    return paths


def _residual(value: float, axis: str) -> str:
    return f"{1000 * value:.2f} mm" if axis == "heave" else f"{math.degrees(value):.3f} deg"


def format_identification(result: "IdentificationResult", *, source: str, plant: str) -> str:
    """The readable report: a table of the estimates (value, 95 % CI, identifiable), what was held, the segments."""
    lines = [f"Identification of {source} on plant {plant!r} (anchor: {result.anchor}; units of the plant-file keys)"]
    width = max([len(k) for k in (*result.params, *result.fixed)] + [9])
    lines.append(f"  {'parameter':<{width}}  {'value':>10}  {'95 % CI':^25}  identifiable")
    for key, e in result.params.items():
        ci = f"[{e.ci_low:.4g}, {e.ci_high:.4g}]"
        lines.append(f"  {key:<{width}}  {e.value:>10.4g}  {ci:^25}  {'yes' if e.identifiable else 'NO'}")
    for key, (value, why) in result.fixed.items():
        lines.append(f"  {key:<{width}}  {value:>10.4g}  {'(held)':^25}  {why}")
    lines.append(f"Segments ({len(result.segments)}):")
    for f in result.segments:
        s = f.segment
        lines.append(f"  {s.axis:<5}  {s.kind:<10}  {s.t0_s:7.2f} - {s.t1_s:7.2f} s  "
                     f"RMS residual {_residual(f.rms_residual, s.axis)}")
    rms = ", ".join(f"{'depth' if k == 'depth_m' else 'pitch'} {_residual(v, 'heave' if k == 'depth_m' else 'pitch')}"
                    for k, v in result.residual_rms.items())
    lines.append(f"Residual RMS: {rms}; condition number of J: {result.condition_number:.3g}")
    if any(not e.identifiable for e in result.params.values()):
        lines.append("A parameter marked NO is not fixed by these segments (its interval is wider than half its "
                     "value): it is not written by --out.")
    return "\n".join(lines)


def identify_command(args: argparse.Namespace) -> int:
    """Handler of ``acrov identify``."""
    from acrov_core.identification.identify import (
        IdentificationError,
        check_segments,
        find_segments,
        identify,
        Prior,
        vertical_characteristic,
    )
    from acrov_core.experiments.plant_files import load_plant
    from acrov_core.recording.recordings import load_timeseries

    path = Path(args.path)
    if not path.exists():
        raise UserError(f"{path}: no such recording (a folder with telemetry.csv or timeseries.csv)")
    if path.is_dir() and not any((path / n).is_file() for n in ("telemetry.csv", "timeseries.csv")):
        raise UserError(f"{path}: not a recording (no telemetry.csv or timeseries.csv)")
    ts = load_timeseries(path)
    from acrov_core.identification.plant_update import recording_plant

    plant_name = args.plant or recording_plant(path)
    plant = load_plant(plant_name)
    axes = _AXES[args.model]
    try:
        prior = Prior.from_plant(plant)
        c = vertical_characteristic(ts, plant)
        segments = (check_segments(ts, prior, args.segments, axes) if args.segments
                    else find_segments(ts, prior, axes, characteristic=c))
        result = identify(ts, plant, segments, anchor=args.anchor, hold=args.hold, characteristic=c)
    except IdentificationError as exc:
        raise UserError(f"{path}: {exc}") from None
    if args.plots:
        _plots(result, Path(args.plots))
    if args.out:
        _write_plant(result, plant, Path(args.out), path)
    if args.json:
        print(json.dumps(result.to_json(), allow_nan=False))
    else:
        print(format_identification(result, source=str(path), plant=plant.name))
        if args.plots:
            print(f"Plots: {args.plots}/segment*.png")
        if args.out:
            print(f"Wrote {args.out}")
    return 0
