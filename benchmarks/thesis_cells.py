"""Table 8.3 beside ours on both plants, cell by cell: the tables of docs/thesis-comparison.md.

Runs the thesis' four controllers and ours (``l1_ext_sat``) on ``nominal``, ``buoyancy`` and
``impacts`` (App. E's plant) and on ``pool-nominal``, ``pool-buoyancy``, ``pool-impacts``
(the calibrated pool plant), then prints Markdown: the 60 scalar cells with the thesis'
value and ours on each plant (ratio, within 2x), the count within 2x, the rank order per
metric, and the impact outcomes (who surfaces, recovery order).

Run: ``.venv/bin/python benchmarks/thesis_cells.py [--workers 2] [--json PATH]`` (about a minute on 2 idle cores).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from acrov_core.identification.calibrate import CALIBRATION_CONTROLLERS, CELL_SPECS, table_cells, count_within
from acrov_core.experiments.compare import run_grid
from acrov_core.experiments.metrics import RunMetrics
from acrov_core.experiments.thesis_data import THESIS_TABLE_8_3, thesis_scenario

PLANTS = {"appendix-e": ("nominal", "buoyancy", "impacts"), "pool": ("pool-nominal", "pool-buoyancy", "pool-impacts")}
CONTROLLERS = (*CALIBRATION_CONTROLLERS, "l1_ext_sat")


def grid(workers: int) -> dict[str, dict[tuple[str, str], RunMetrics]]:
    """plant -> (Table 8.3 scenario, controller) -> metrics."""
    out: dict[str, dict[tuple[str, str], RunMetrics]] = {}
    for plant, scenarios in PLANTS.items():
        runs = run_grid(scenarios, CONTROLLERS, workers=workers, progress=False)
        out[plant] = {(str(thesis_scenario(r.scenario)), r.controller): r.metrics for r in runs}
    return out


def _fmt(value: float | None, scale: float) -> str:
    return "never" if value is None else f"{value * scale:.3g}"


def cell_table(runs: dict[str, dict[tuple[str, str], RunMetrics]]) -> str:
    """The 60 cells: thesis, App. E and pool, with the ratio and a mark when outside 2x."""
    cells = {p: table_cells(m) for p, m in runs.items()}
    lines = ["| scenario | controller | metric | thesis | appendix-e | ratio | pool | ratio |", "|---|---|---|---|---|---|---|---|"]
    for a, b in zip(cells["appendix-e"], cells["pool"]):
        def mark(c: Any) -> str:
            return f"{math.exp(c.log_ratio):.2f}" + ("" if c.within_2x else " **x**")
        lines.append(f"| {a.scenario} | {a.controller} | {a.metric} [{a.unit}] | {a.thesis * a.scale:.3g} | "
                     f"{_fmt(a.ours, a.scale)} | {mark(a)} | {_fmt(b.ours, b.scale)} | {mark(b)} |")
    counts = ", ".join(f"{p}: {count_within(c)}/{len(c)}" for p, c in cells.items())
    return "\n".join(lines) + f"\n\nWithin 2x: {counts}.\n"


def rank_table(runs: dict[str, dict[tuple[str, str], RunMetrics]]) -> str:
    """Per metric and scenario, the four controllers from smallest to largest: thesis vs each plant."""
    lines = ["| scenario | metric | thesis | appendix-e | pool |", "|---|---|---|---|---|"]
    for scenario in ("nominal", "buoyancy"):
        for spec in CELL_SPECS:
            thesis = {c: spec.thesis(THESIS_TABLE_8_3[scenario][c]) for c in CALIBRATION_CONTROLLERS}
            if any(v is None for v in thesis.values()):
                continue
            row = [scenario, spec.metric, _order(thesis)]
            for plant in PLANTS:
                row.append(_order({c: spec.ours(runs[plant][scenario, c]) for c in CALIBRATION_CONTROLLERS}))
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def _order(values: dict[str, float | None]) -> str:
    """Controllers from the smallest value to the largest (never last); ties share a rank."""
    key = {c: (math.inf if v is None else v) for c, v in values.items()}
    return " < ".join(sorted(key, key=lambda c: key[c]))


def impact_table(runs: dict[str, dict[tuple[str, str], RunMetrics]]) -> str:
    """Who surfaces, recoveries and overshoots per controller (thesis and both plants)."""
    lines = ["| controller | thesis | appendix-e | pool |", "|---|---|---|---|"]
    for c in CONTROLLERS:
        e = THESIS_TABLE_8_3["impacts"].get(c)
        thesis = ("-" if e is None else ("surfaces" if e.surfaced else f"{100 * (e.depth_max_overshoot_m or 0):.0f} cm")
                  + f", recovery {'/'.join(f'{t:g}' for t in e.depth_recovery_s)} s")
        row = [c, thesis]
        for plant in PLANTS:
            m = runs[plant]["impacts", c]
            rec = "/".join("never" if i.recovery_time_s is None else f"{i.recovery_time_s:.1f}" for i in m.impacts)
            over = "/".join("-" if i.max_overshoot_m is None else f"{100 * i.max_overshoot_m:.1f}" for i in m.impacts)
            row.append(f"{'**surfaces**' if m.surfaced else 'stays under'}; recovery {rec} s; overshoot {over} cm")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", default=None, help="also write every run's metrics there")
    args = parser.parse_args(argv)
    runs = grid(args.workers)
    if args.json:
        Path(args.json).write_text(json.dumps({p: {f"{s}/{c}": m.model_dump(mode="json") for (s, c), m in r.items()}
                                               for p, r in runs.items()}, indent=1))
    sys.stdout.write("## Cells\n\n" + cell_table(runs) + "\n## Ranks\n\n" + rank_table(runs) +
                     "\n## Impacts\n\n" + impact_table(runs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
