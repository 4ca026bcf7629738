"""The Recordings panel's Retune button (issue 33), in Debian's Chromium against the real server: a dive
flown on the `pool` plant with App. E's PID gains is retuned in the server's worker, the report shows the
identified plant and the current and proposed gains side by side, and Apply is the ordinary gain edit."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Iterator

import pytest

from acrov_core.cli import main
from acrov_core.controllers.pid import PIDGains
from acrov_core.recording.recordings import load_timeseries

from .conftest import ARTIFACTS, ServerProcess
from .test_console import WAIT_MS, active_gains, open_console, wait_until

pytestmark = pytest.mark.browser

#: Sorts first among the server's runs (newest first by name), so it is listed whatever the server recorded.
RUN_ID = "zz-retune-pool-dive"


@pytest.fixture
def pool_dive(fresh: ServerProcess, tmp_path: Path) -> Iterator[Path]:
    """A recording in the server's runs folder: ``acrov run pool-nominal`` (the core's simulator, App. E's PID
    gains) with the meta.json a server recording has; removed afterwards (the other tests list the runs)."""
    assert main(["run", "pool-nominal", "--controller", "pid", "--out", str(tmp_path)]) == 0
    (flown,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    folder = fresh.log_path.parent / "runs" / "recordings" / RUN_ID  # acrov serve --runs DATA_DIR
    folder.mkdir(parents=True)
    shutil.copy(flown / "timeseries.csv", folder / "telemetry.csv")
    rows = len(load_timeseries(folder).t_s)
    meta = {"id": RUN_ID, "started": "2026-01-01T00:00:00+00:00", "finished": "2026-01-01T00:03:00+00:00",
            "rows": rows, "scenario": "pool-nominal", "plant": "pool", "controller": "pid",
            "gains": PIDGains().model_dump(mode="json"), "backend": "sim"}
    (folder / "meta.json").write_text(json.dumps(meta))
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def test_retune_shows_the_identified_plant_and_the_side_by_side_and_apply_is_the_gain_edit(
        page, fresh: ServerProcess, pool_dive: Path) -> None:
    open_console(page, fresh)
    page.get_by_test_id("runs-refresh").click()
    run = page.locator(f"li[data-run='{RUN_ID}']")
    run.wait_for(timeout=WAIT_MS)
    before = active_gains(fresh)
    run.get_by_test_id("run-retune-btn").click()
    box = f"document.querySelector(\"li[data-run='{RUN_ID}'] [data-testid=run-retune]\")"
    wait_until(page, f"() => {box}.dataset.state !== 'running'", timeout=180_000)  # seconds of work, shared CPUs
    assert page.evaluate(f"() => {box}.dataset.state") == "done", page.evaluate(f"() => {box}.textContent")
    # The identified plant: the heave damping with its interval, identifiable, beside the plant's value.
    rows = page.evaluate(f"() => [...{box}.querySelectorAll('[data-testid=retune-parameters] tr')]"
                         ".map(tr => [...tr.children].map(td => td.textContent))")
    heave = next(r for r in rows if r[0] == "damping_heave_nspm")
    assert heave[3] == "yes" and heave[4] == "3" and heave[2].startswith("[")
    assert abs(float(heave[1]) - 3.0) < 0.45  # within 15 % of the pool plant's 3 N s/m
    # The side by side: settling, RMSE, thrust and margins of the current and of the proposed gains.
    side = page.evaluate(f"() => [...{box}.querySelectorAll('[data-testid=retune-comparison] tr')]"
                         ".map(tr => [...tr.children].map(td => td.textContent))")
    figures = {r[0]: r[1:] for r in side[1:]}
    assert set(figures) == {"settling", "depth RMSE", "pitch RMSE", "RMS thrust", "depth PM", "pitch PM", "validator"}
    assert figures["validator"] == ["ok", "ok"] and all(v.endswith(" cm") for v in figures["depth RMSE"])
    current_cm, proposed_cm = (float(v.split()[0]) for v in figures["depth RMSE"])
    assert proposed_cm <= current_cm
    ARTIFACTS.mkdir(exist_ok=True)
    run.screenshot(path=str(ARTIFACTS / "retune-report.png"))
    # Nothing was applied by the retune; Apply sends the proposed change through the validator.
    assert active_gains(fresh) == before
    changes = {r[0]: float(r[2]) for r in page.evaluate(
        f"() => [...{box}.querySelectorAll('[data-testid=retune-gains] tr')].slice(1)"
        ".map(tr => [...tr.children].map(td => td.textContent))")}
    assert changes and set(changes) <= set(before)
    run.get_by_test_id("retune-apply").click()
    wait_until(page, "() => document.querySelector('[data-testid=message-text]').textContent"
                     ".includes(\"Applied the retune's gains\")")
    after = active_gains(fresh)
    for name, shown in changes.items():
        assert after[name] == pytest.approx(shown, rel=1e-3), name
    with fresh.api() as api:  # Revert: the ordinary edit's undo gives the gains back
        api.post("/api/controller/gains/revert").raise_for_status()
    assert active_gains(fresh) == before
