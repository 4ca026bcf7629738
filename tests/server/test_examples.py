"""The examples a new user runs first: they fly to the end, or fail on one line."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run_example(name: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=240)


@pytest.mark.e2e
def test_dam_scan_flies_to_the_end_and_prints_metrics():
    proc = run_example("dam_scan.py", "--spawn", "--time-scale", "50", "--top", "0.2", "--bottom", "0.35",
                       "--step", "0.15", "--dwell", "3")
    assert proc.returncode == 0, proc.stderr
    assert "finished" in proc.stdout and "ss RMSE" in proc.stdout


def test_unreachable_server_is_one_line_exit_2():
    proc = run_example("dam_scan.py", "--url", "http://127.0.0.1:9", "--token", "x")
    assert proc.returncode == 2
    assert "cannot reach the server" in proc.stderr
    assert "Traceback" not in proc.stderr
