"""``acrov recording rerun`` on a server recording: the recorded controller reproduces its commands.

One sim-backend server (time scale 20) flies a recording with every kind of stretch the rerun must
follow: the scenario's plan from a reset (a fresh controller at t = 0), a gain edit in flight, a
stop, manual periods, then auto depth engaged from manual (the bumpless engage) with pitch manual.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Iterator

import pytest

from acrov_client import AcrovClient
from acrov_core.identification.rerun import read_stream, rerun
from acrov_server.cli import main as cli_main
from acrov_server.testing import LiveServer

from .conftest import TOKEN

pytestmark = pytest.mark.e2e


def _until(server: LiveServer, t_s: float) -> None:
    """Wait for vehicle time ``t_s``; fails only if the loop stops running periods (no new one for 5 s)."""
    seq, changed = server.runtime.snapshot.seq, time.monotonic()
    while server.runtime.snapshot.t_s < t_s:
        snap = server.runtime.snapshot
        if snap.seq != seq:
            seq, changed = snap.seq, time.monotonic()
        assert time.monotonic() - changed < 5.0, f"the loop stopped at period {seq}, before vehicle time {t_s} s"
        time.sleep(0.02)


@pytest.fixture(scope="module")
def recorded(shared: LiveServer) -> Iterator[Path]:
    with AcrovClient(shared.url, token=TOKEN) as c:
        run = c.reset_sim(seed=5, controller="pid", default_gains=True, trajectory_id="scenario").run_id
        assert run is not None
        _until(shared, 15.0)
        c.patch_gains({"depth_kp": 5.5})
        _until(shared, 22.0)
        c.stop_trajectory()
        c.set_mode(active="manual")
        _until(shared, 25.0)
        c.set_mode(active="auto", auto_depth=True, auto_pitch=False)
        c.setpoint(depth_m=0.5)
        _until(shared, 33.0)
        c.reset_sim(seed=1)  # closes the run: every row on disk
    yield shared.settings.recordings_path / run


def test_the_recorded_controller_reproduces_its_commands(recorded: Path) -> None:
    result = rerun(read_stream(recorded), "pid")
    assert result.recorded_controller == "pid" and result.gain_changes_replayed == 1
    assert result.depth.max_diff is not None and result.depth.max_diff <= 1e-9
    assert result.pitch.max_diff is not None and result.pitch.max_diff <= 1e-9
    # the plan (both axes), then auto depth alone after the manual periods
    assert len(result.segments) == 2 and result.depth.periods > result.pitch.periods > 200


def test_another_controller_or_gains_give_a_difference(recorded: Path) -> None:
    stream = read_stream(recorded)
    other = rerun(stream, "l1")
    assert other.depth.rms_diff is not None and other.depth.rms_diff > 0.01
    assert other.gain_changes_replayed == 0
    tuned = rerun(stream, "pid", gains={"depth_kd": 8.0})  # fixed gains: the recorded edit is not replayed
    assert tuned.gain_changes_replayed == 0 and tuned.depth.rms_diff is not None and tuned.depth.rms_diff > 1e-3


def test_the_cli(recorded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["recording", "rerun", str(recorded), "--controller", "pid", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["depth"]["max_diff_n"] <= 1e-9 and out["pitch"]["max_diff_nm"] <= 1e-9 and len(out["segments"]) == 2
    assert cli_main(["recording", "rerun", str(recorded), "--controller", "nasf"]) == 0
    assert "RMS difference" in capsys.readouterr().out
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "telemetry.csv").write_text("t_s,depth_m\n0,0\n")
    for args in (["/no/such/run"], [str(recorded), "--controller", "bang"], [str(recorded), "--gains", "{x"],
                 [str(tmp_path / "old")]):
        argv = ["recording", "rerun", *args]
        if "--controller" not in argv:
            argv += ["--controller", "pid"]
        assert cli_main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, (args, err)
