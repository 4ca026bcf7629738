"""Do the CLI's figures stay what they were? Runs the figure-printing commands and diffs them against a saved baseline.

A refactor must not change what ``acrov compare --json``, ``acrov run ... --json``,
``acrov book-example --json`` and ``acrov analyze ... --json`` print. This script runs each
of them, keeps every number at the precision the human tables print (6 significant digits,
more than any of them shows), and compares with ``benchmarks/figures_baseline.json``:
it prints each difference with its command and its place in the output, and exits 1 if
there is one. A change of figures made on purpose is re-baselined with ``--save`` (say why
in the commit).

Run: ``.venv/bin/python benchmarks/figures_check.py [--save]`` (about two minutes here).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

BASELINE = Path(__file__).with_name("figures_baseline.json")
SIGNIFICANT_DIGITS = 6

#: name -> arguments of ``acrov``: every command that prints the thesis' figures or ours.
COMMANDS: dict[str, list[str]] = {
    "compare": ["compare", "--json", "--no-progress", "--scenarios", "nominal", "buoyancy", "impacts",
                "light-damping"],
    "run-dam-scan-pid": ["run", "dam-scan", "--controller", "pid", "--json"],
    "run-dam-scan-l1_ext_sat": ["run", "dam-scan", "--controller", "l1_ext_sat", "--json"],
    "book-example": ["book-example", "--json"],
    "analyze-l1-condition": ["analyze", "l1-condition", "--json"],
    "analyze-l1-condition-thesis": ["analyze", "l1-condition", "--quadrature", "thesis", "--json"],
    "analyze-margins": ["analyze", "margins", "--json"],
    "analyze-nasf-conditions": ["analyze", "nasf-conditions", "--json"],
    "analyze-gains-pid": ["analyze", "gains", "--controller", "pid", "--set", "depth_kp=40", "--json"],
    "analyze-gains-l1": ["analyze", "gains", "--controller", "l1", "--set", "depth_gamma=1000", "--json"],
}

#: Keys whose values are where files went or how long the run took, not figures.
_NOT_FIGURES = {"out", "path", "csv", "figure", "png", "metrics_path", "csv_path", "figure_path", "wall_s",
                "elapsed_s", "real_time_factor"}


def rounded(value: Any) -> Any:
    """``value`` with every float at SIGNIFICANT_DIGITS; paths and timings dropped."""
    if isinstance(value, dict):
        return {k: rounded(v) for k, v in value.items() if k not in _NOT_FIGURES}
    if isinstance(value, list):
        return [rounded(v) for v in value]
    if isinstance(value, float) and math.isfinite(value) and value != 0.0:
        return float(f"{value:.{SIGNIFICANT_DIGITS}g}")
    return value


def run(args: list[str], out: Path) -> Any:
    acrov = Path(sys.executable).with_name("acrov")
    done = subprocess.run([str(acrov), *args, *(["--out", str(out)] if _takes_out(args) else [])],
                          capture_output=True, text=True, timeout=1800)
    try:
        printed = json.loads(done.stdout)
    except ValueError:  # an exit code without JSON is a failure; with it, a verdict (e.g. conditions unmet: 1)
        raise SystemExit(f"acrov {' '.join(args)} failed ({done.returncode}):\n{done.stderr[-3000:]}") from None
    return {"exit_code": done.returncode, "printed": rounded(printed)}


def _takes_out(args: list[str]) -> bool:
    return args[0] in ("compare", "run", "book-example")


def differences(old: Any, new: Any, where: str = "") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        found = [f"{where}.{k}: only in the baseline" for k in old.keys() - new.keys()]
        found += [f"{where}.{k}: new" for k in new.keys() - old.keys()]
        for k in sorted(old.keys() & new.keys()):
            found += differences(old[k], new[k], f"{where}.{k}")
        return found
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return [f"{where}: {len(old)} items in the baseline, {len(new)} now"]
        return [d for i, (a, b) in enumerate(zip(old, new)) for d in differences(a, b, f"{where}[{i}]")]
    return [] if old == new else [f"{where}: {old!r} -> {new!r}"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--save", action="store_true", help="write the figures as the new baseline")
    parser.add_argument("--only", nargs="+", choices=sorted(COMMANDS), help="these commands only")
    options = parser.parse_args(argv)
    import tempfile

    names = options.only or list(COMMANDS)
    with tempfile.TemporaryDirectory() as tmp:
        figures = {name: run(COMMANDS[name], Path(tmp) / name) for name in names}
    if options.save:
        saved = json.loads(BASELINE.read_text()) if BASELINE.exists() and options.only else {}
        saved.update(figures)
        BASELINE.write_text(json.dumps(saved, indent=1, sort_keys=True) + "\n")
        print(f"saved {len(figures)} commands' figures to {BASELINE}")
        return 0
    baseline = json.loads(BASELINE.read_text())
    found = [f"{name}{d}" for name in names for d in differences(baseline[name], figures[name])]
    for line in found:
        print(line)
    print(f"{len(names)} commands, {len(found)} differences from {BASELINE.name}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
