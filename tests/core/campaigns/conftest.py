"""The small campaigns shared by the campaign tests (impacts.toml cut to 35 s: its first push).

- ``small_campaign``: 6 Latin-hypercube samples x 2 controllers; four plant keys and two impact keys (the
  push's force and its point of application);
- ``tiny_saltelli``: Saltelli's design, 16 runs of PID.
"""

from pathlib import Path

import pytest

from acrov_core.campaigns import load_spec, run_campaign
from acrov_core.campaigns.results import read_results

SPEC = """
name = "small"
scenario = "impacts"
controllers = ["pid", "l1_ext_sat"]
duration_s = 35.0
metrics = ["depth.ss_rmse_m", "depth.error_at_15s_m", "pitch.ss_max_error_rad", "rms_force_n"]

[sampling]
method = "lhs"
samples = {samples}
seed = 4

[parameters]
vehicle.damping_heave_nspm = {{ distribution = "uniform", low = 4.0, high = 20.0, source = "test" }}
vehicle.floatability_n = {{ distribution = "normal", mean = -1.2, std = 0.2, low = -1.6, high = -0.8, source = "t" }}
thrusters.forward_gain = {{ distribution = "log-normal", median = 1.0, sigma = 0.1, source = "test" }}
thrusters.dead_zone_n = {{ distribution = "choice", values = [0.0, 0.02, 0.1], source = "test" }}
impacts.force_scale = {{ distribution = "uniform", low = 0.5, high = 1.5, source = "test" }}
impacts.lever_arm_x_m = {{ distribution = "uniform", low = 0.0, high = 0.05, source = "test" }}
"""


#: Saltelli's design, 4 base samples x (2 parameters + 2) = 16 runs of PID (35 s: the first push, scaled).
SALTELLI_SPEC = """
name = "tiny-saltelli"
scenario = "impacts"
controllers = ["pid"]
duration_s = 35.0
metrics = ["depth.settling_time_s", "depth.ss_rmse_m", "rms_force_n"]

[sampling]
method = "saltelli"
samples = 4
seed = 2

[parameters]
vehicle.damping_heave_nspm = { distribution = "uniform", low = 4.0, high = 20.0, source = "test" }
impacts.force_scale = { distribution = "uniform", low = 0.5, high = 2.0, source = "test" }
"""


def write_spec(folder: Path, samples: int = 6) -> Path:
    path = folder / "small.toml"
    path.write_text(SPEC.format(samples=samples))
    return path


def rows_by_run(results: Path) -> dict[tuple[str, str], dict[str, str]]:
    rows = list(read_results(results))
    keyed = {(r["sample_id"], r["controller"]): r for r in rows}
    assert len(keyed) == len(rows), "a run was written twice"
    return keyed


@pytest.fixture(scope="session")
def small_campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(the spec file, the results.csv of the whole campaign run locally on 2 processes)."""
    folder = tmp_path_factory.mktemp("campaign")
    spec = write_spec(folder)
    summary = run_campaign(load_spec(spec), folder / "out", workers=2, progress=False)
    assert (summary.total, summary.ran) == (12, 12)
    return spec, summary.results


@pytest.fixture(scope="session")
def tiny_saltelli(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(the spec file, the results.csv of the whole Saltelli campaign run in this process)."""
    folder = tmp_path_factory.mktemp("saltelli")
    spec = folder / "tiny.toml"
    spec.write_text(SALTELLI_SPEC)
    summary = run_campaign(load_spec(spec), folder / "out", workers=1, progress=False)
    assert (summary.total, summary.ran) == (16, 16)
    return spec, summary.results
