"""`acrov serve --plant`: the server flies the scenario on the plant given, and refuses a bad one before it starts."""

from __future__ import annotations

from pathlib import Path

from acrov_core.experiments.plant_files import load_plant
from acrov_server.cli import main as cli_main
from acrov_server.web.runtime import Runtime

from .conftest import settings_for


def test_the_server_flies_the_scenario_on_the_plant_given(tmp_path: Path):
    runtime = Runtime(settings_for(tmp_path, record=False, plant="pool"))
    assert runtime.scenario.plant == "pool" and runtime.config.vehicle == load_plant("pool").vehicle
    assert Runtime(settings_for(tmp_path, record=False)).config.vehicle.damping_heave_nspm == 12.0


def test_serve_with_an_unknown_plant_exits_2(tmp_path: Path, capsys):
    assert cli_main(["serve", "--plant", "nope", "--port", "0", "--viser-port", "0", "--runs", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown plant 'nope'" in err
