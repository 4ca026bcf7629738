"""A campaign through a real Dask cluster on loop-back: a scheduler and two workers as subprocesses.

One worker is killed (SIGKILL) while the campaign runs; the scheduler reruns its tasks on the
other and the results hold every run once, equal to the local campaign's rows. The surviving
worker then flies a Saltelli campaign, equal to the local one too.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from acrov_core.campaigns import load_spec, run_campaign

from .conftest import rows_by_run, write_spec

pytest.importorskip("distributed")

DASK = str(Path(sys.executable).with_name("dask"))


def _spawn(*args: str, log: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen([DASK, *args], stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc: subprocess.Popen[Any]) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def _wait(predicate, what: str, timeout_s: float = 90.0) -> None:
    deadline = time.monotonic() + timeout_s  # a guard against a hung test, not the thing tested
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture()
def cluster(tmp_path):
    """(scheduler address, [worker processes]) on 127.0.0.1, free ports; every process ended after."""
    info = tmp_path / "scheduler.json"
    procs = [_spawn("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                    str(info), log=tmp_path / "scheduler.log")]
    try:
        _wait(lambda: info.exists() and info.stat().st_size > 0, "the scheduler")
        address = json.loads(info.read_text())["address"]
        workers = [_spawn("worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
                          "--no-dashboard", "--name", f"w{i}", log=tmp_path / f"worker{i}.log") for i in range(2)]
        procs += workers
        yield address, workers
    finally:
        for p in reversed(procs):
            _stop(p)


def test_a_campaign_on_dask_survives_a_killed_worker(cluster, small_campaign, tiny_saltelli, tmp_path):
    from distributed import Client

    address, workers = cluster
    with Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
    _, reference = small_campaign
    spec = write_spec(tmp_path)
    out = tmp_path / "out"
    campaign = subprocess.Popen([sys.executable, "-m", "acrov_core.cli", "campaign", "run", str(spec), "--out",
                                 str(out), "--dask", address, "--no-progress"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        results = out / "results.csv"
        _wait(lambda: results.exists() and results.read_text().count("\n") >= 2 or campaign.poll() is not None,
              "a first row")
        rows_at_kill = results.read_text().count("\n") - 1
        os.kill(workers[0].pid, signal.SIGKILL)
        stdout, stderr = campaign.communicate(timeout=120)
    finally:
        _stop(campaign)
    assert campaign.returncode == 0, stderr
    assert 1 <= rows_at_kill < 12, "the worker was killed mid-campaign"
    assert workers[0].wait(timeout=10) == -signal.SIGKILL
    rows = rows_by_run(results)
    assert sorted(rows) == sorted((str(i), c) for i in range(6) for c in ("pid", "l1_ext_sat"))
    assert rows == rows_by_run(reference)
    assert "ran 12" in stdout and "dask" in stdout

    saltelli_spec, saltelli_reference = tiny_saltelli
    summary = run_campaign(load_spec(saltelli_spec), tmp_path / "saltelli", dask=address, progress=False)
    assert (summary.total, summary.ran) == (16, 16)
    assert rows_by_run(summary.results) == rows_by_run(saltelli_reference)
