"""Schemathesis benchmark (not a test): a long run over the whole OpenAPI document, stateful phase included.

Starts ``acrov serve --rate 10`` on loop-back (``benchmarks.hostile_load``'s start-up), then
runs schemathesis' CLI against its ``/openapi.json`` with every check enabled (server errors,
status code / content type / response schema conformance, unsupported methods, ignored auth,
negative data rejection, positive data acceptance, the stateful phase's links) and the hooks of
``tests/server/openapi_fuzz_hooks.py`` (the token on every case, the state snapshot compared
around each refused case). Prints the cases run, the server errors and the failures by check,
from schemathesis' JUnit report.

Targets (issue 27): at least 10 000 cases, 0 server errors, 0 conformance failures.

Run: ``.venv/bin/python benchmarks/openapi_fuzz_bench.py [--max-examples 60] [--only REGEX]
[--keep-report DIR] [--json]`` (about 20-40 minutes for 10 000 cases on a quiet 2-core machine).
``--only`` runs the operations whose path matches (e.g. ``'^/api/marks'``) to reproduce one
failure; ``--keep-report`` keeps the JUnit report and the VCR cassette of every request and
answer (the failing case's body is there).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import shutil
import time
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.hostile_load.common import TOKEN, SetupError, start_server, stop_server  # noqa: E402

HOOKS = Path(__file__).resolve().parents[1] / "tests" / "server" / "openapi_fuzz_hooks.py"
TARGET_CASES = 10_000

_CONFIG = """seed = 1
workers = 1
continue-on-failure = true
request-timeout = 30

[cache]
enabled = false

[generation]
max-examples = {max_examples}
with-security-parameters = false

[checks]
enabled = true
refusal_changes_nothing.enabled = true

[phases.stateful]
enabled = true

# Refusals by checks JSON Schema cannot express, each a documented 422 of its operation: a gain
# change's stability (the validator's conditions and norms, against the gains flying), a plan's
# feasibility and CSV content, a dam scan's level count, a replay window with no rows. A
# schema-valid case they refuse is no conformance failure; every other check still applies.
[[operations]]
include-path = {semantic}
checks.positive_data_acceptance.expected-statuses = ["2xx", "3xx", "401", "403", "404", "409", "422", "429", "5xx"]

# The dry run answers every refusal with 200 and ok false (the console shows the reasons): a
# schema-violating change is "accepted" there by design.
[[operations]]
include-path = ["/api/controller/gains/validate"]
checks.negative_data_rejection.enabled = false
"""
#: The operations whose 422 may refuse a schema-valid case (see the config above).
SEMANTIC_422 = ["/api/controller", "/api/controller/gains", "/api/trajectories", "/api/trajectories/dam-scan",
                "/api/runs/{run_id}/series"]


def run(max_examples: int, *, only: str | None = None, keep_report: Path | None = None) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="acrov-fuzz-") as tmp:
        root = Path(tmp)
        server = start_server(10.0, root)
        try:
            config = root / "schemathesis.toml"
            config.write_text(_CONFIG.format(max_examples=max_examples, semantic=json.dumps(SEMANTIC_422)))
            env = {**os.environ, "SCHEMATHESIS_HOOKS": str(HOOKS), "ACROV_FUZZ_URL": server.url,
                   "ACROV_FUZZ_TOKEN": TOKEN, "NO_COLOR": "1"}
            started = time.monotonic()
            # The token as schemathesis' own header too: its ignored_auth check then knows the credentials
            # are real and probes without them (the hooks' header alone reads as generated, "likely invalid").
            proc = subprocess.run([sys.executable, "-m", "schemathesis.cli", "--config-file", str(config), "run",
                                   f"{server.url}/openapi.json", "-H", f"Authorization: Bearer {TOKEN}",
                                   "--no-color", "--report", "junit,vcr", "--report-dir", str(root / "report"),
                                   *(["--include-path-regex", only] if only else [])],
                                  cwd=root, env=env, capture_output=True, text=True)
            elapsed = time.monotonic() - started
            figures = _junit(root / "report")
            if keep_report is not None:
                shutil.copytree(root / "report", keep_report, dirs_exist_ok=True)
            figures.update({"exit_code": proc.returncode, "elapsed_s": elapsed, "max_examples": max_examples,
                            "summary": _summary_lines(proc.stdout + proc.stderr)})
            return figures
        finally:
            stop_server(server.proc)


def _junit(folder: Path) -> dict[str, Any]:
    failures: Counter[str] = Counter()
    operations = 0
    for path in folder.glob("*.xml"):
        for case in ET.parse(path).getroot().iter("testcase"):
            operations += 1
            for failure in [*case.iter("failure"), *case.iter("error")]:
                text = (failure.get("message") or "") + (failure.text or "")
                # The check's line (e.g. "- ST205 Allow header mismatch"), not the case id's, with the operation.
                lines = [line.strip() for line in text.splitlines() if line.strip()]
                check = next((line for line in lines if line.startswith("- ")), lines[0] if lines else "failure")
                failures[f"{case.get('name', '?')}: {check[:120]}"] += 1
    return {"operations": operations, "failures": dict(failures)}


def _summary_lines(output: str) -> list[str]:
    """schemathesis' own summary (the cases generated, passed and failed, per check)."""
    lines = output.splitlines()
    start = next((i for i, line in enumerate(lines) if "SUMMARY" in line), max(0, len(lines) - 40))
    return lines[start:]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--max-examples", type=int, default=60,
                        help="cases per operation and phase (default 60: over 10 000 in all)")
    parser.add_argument("--only", metavar="REGEX", help="only the operations whose path matches this regex")
    parser.add_argument("--keep-report", metavar="DIR", type=Path,
                        help="copy the JUnit report and the VCR cassette (every request and answer) here")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    try:
        f = run(args.max_examples, only=args.only, keep_report=args.keep_report)
    except SetupError as exc:
        print(f"openapi_fuzz_bench: set-up failed: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(f))
        return 0
    print(f"schemathesis over /openapi.json, max-examples {f['max_examples']}, stateful phase on: "
          f"{f['operations']} operations in {f['elapsed_s']:.0f} s, exit code {f['exit_code']}")
    print(f"failures by check (target: none; at least {TARGET_CASES} cases): {f['failures'] or 'none'}")
    print("\n".join(f["summary"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
