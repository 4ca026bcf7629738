"""Saltelli's design and the Sobol' indices of ``acrov campaign report``.

The estimator is checked without the simulator, on the Ishigami function, through the report's
own code path (:func:`acrov_core.campaigns.report.analyse` on rows as read from a results file):
equal to scipy.stats.sobol_indices drawing its own design, and near the literature's analytic
values. Then a small real campaign: its rows, a resume, and the report's table and chart.
"""

import math
import random
import shutil
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from acrov_core.campaigns import CampaignSpec, apply_values, load_spec, run_campaign
from acrov_core.campaigns.executor import plan
from acrov_core.campaigns.report import analyse
from acrov_core.campaigns.sampling import design
from acrov_core.campaigns.sensitivity import sobol_indices, split_saltelli
from acrov_core.campaigns.spec import base_scenario
from acrov_core.cli import main

from .conftest import SALTELLI_SPEC, rows_by_run

# Ishigami (a = 7, b = 0.1) on U(-pi, pi)^3: Saltelli et al., Global Sensitivity Analysis. The Primer (2008),
# and scipy's docs: S1 = (0.3139, 0.4424, 0), ST = (0.5576, 0.4424, 0.2437).
ISHIGAMI_S1 = [0.3139, 0.4424, 0.0]
ISHIGAMI_ST = [0.5576, 0.4424, 0.2437]


def _ishigami(x: np.ndarray) -> np.ndarray:
    return np.sin(x[0]) + 7.0 * np.sin(x[1]) ** 2 + 0.1 * x[2] ** 4 * np.sin(x[0])


def _spec(n: int, seed: int = 3, **extra) -> CampaignSpec:
    uniform = {"distribution": "uniform", "low": -math.pi, "high": math.pi, "source": "Ishigami"}
    return CampaignSpec.model_validate({
        "name": "ishigami", "scenario": "nominal", "sampling": {"method": "saltelli", "samples": n, "seed": seed},
        "parameters": {"x1": uniform, "x2": uniform, "x3": uniform}, **extra})


def test_saltelli_design_is_a_b_and_each_ab_i():
    spec = _spec(8)
    points = design(spec.parameters, spec.sampling)
    assert len(points) == 8 * (3 + 2) and design(spec.parameters, spec.sampling) == points
    x = np.array([[p[k] for k in ("x1", "x2", "x3")] for p in points])
    a, b = x[:8], x[8:16]
    assert not np.isin(a, b).any()
    for i in range(3):
        ab = x[16 + 8 * i:24 + 8 * i]
        assert_allclose(ab[:, i], b[:, i], rtol=0, atol=0)
        others = [j for j in range(3) if j != i]
        assert_allclose(ab[:, others], a[:, others], rtol=0, atol=0)
    outputs = np.arange(40.0)[None]
    split = split_saltelli(outputs, 8, 3)
    assert split["f_A"].shape == (1, 8) and split["f_AB"].shape == (3, 1, 8)
    assert split["f_AB"][2, 0, 0] == 32.0


CAMPAIGNS = Path(__file__).parents[3] / "acrov_core" / "data" / "campaigns"


@pytest.mark.parametrize("name,runs", [("thesis-uncertainty", 1002), ("thesis-sobol", 768)])
def test_the_shipped_specs_load(name, runs):
    """Every range of the shipped campaigns passes the models' checks (nothing is flown)."""
    spec = load_spec(CAMPAIGNS / f"{name}.toml")
    assert len(plan(spec, base_scenario(spec))) == runs
    assert all(p.source for p in spec.parameters.values())


def test_every_saltelli_sample_flies_the_same_noise():
    spec = load_spec(CAMPAIGNS / "thesis-sobol.toml")
    tasks = plan(spec, base_scenario(spec))
    assert len(tasks) == spec.sampling.samples * (len(spec.parameters) + 2) * len(spec.controller_names())
    assert {t.seed for t in tasks} == {base_scenario(spec).seed + spec.sampling.seed}


def test_sobol_indices_of_ishigami_through_the_report():
    """The report's code path on rows of a known function: scipy's own estimate, the literature's values."""
    n = 4096
    spec = _spec(n)
    points = design(spec.parameters, spec.sampling)
    y = _ishigami(np.array([[p[k] for p in points] for k in ("x1", "x2", "x3")]))
    rows = [{"sample_id": str(i), "controller": "f", **{k: repr(v) for k, v in p.items()},
             "depth.ss_rmse_m": repr(float(y[i])), "surfaced": "false"} for i, p in enumerate(points)]
    random.Random(0).shuffle(rows)  # results.csv is in completion order
    rep = analyse(rows, ["x1", "x2", "x3"], ["depth.ss_rmse_m"], saltelli_n=n)
    sob = rep.sobol
    assert sob is not None and sob.outputs == ["depth.ss_rmse_m"]
    assert "failure (the same in every run)" in rep.sobol_note
    dists = [stats.uniform(loc=-math.pi, scale=2 * math.pi)] * 3
    scipy_own = stats.sobol_indices(func=lambda x: _ishigami(x), n=n, dists=dists, rng=3)
    assert_allclose(sob.first_order[0], scipy_own.first_order, rtol=1e-10, atol=1e-12)
    assert_allclose(sob.total_order[0], scipy_own.total_order, rtol=1e-10, atol=1e-12)
    assert_allclose(sob.first_order[0], ISHIGAMI_S1, atol=0.01)
    assert_allclose(sob.total_order[0], ISHIGAMI_ST, atol=0.01)
    for est, ci, truth in ((sob.first_order, sob.first_ci, ISHIGAMI_S1), (sob.total_order, sob.total_ci,
                                                                          ISHIGAMI_ST)):
        assert (ci[0, 0] <= est[0]).all() and (est[0] <= ci[1, 0]).all()
        assert (ci[0, 0] <= truth).all() and (np.array(truth) <= ci[1, 0]).all()
        assert (ci[1, 0] - ci[0, 0] < 0.1).all()
    again = sobol_indices({"y": [float(r["depth.ss_rmse_m"]) for r in sorted(rows, key=lambda r: int(r["sample_id"]))]},
                          ["x1", "x2", "x3"], n)
    assert_allclose(again.first_ci[:, 0], sob.first_ci[:, 0], rtol=0, atol=0)  # seeded: a report is the same twice


def test_a_saltelli_campaign_resumes_and_reports_its_indices(tiny_saltelli, tmp_path, capsys):
    spec_path, results = tiny_saltelli
    spec = load_spec(spec_path)
    rows = rows_by_run(results)
    assert sorted(rows) == sorted((str(i), "pid") for i in range(16))
    assert {r["seed"] for r in rows.values()} == {"3"}  # impacts.toml's seed 1 + 2, every sample
    out = tmp_path / "out"
    shutil.copytree(results.parent, out)
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    (out / "results.csv").write_text("".join(lines[:7]))  # a campaign stopped after 6 runs
    assert main(["campaign", "report", str(out)]) == 0
    assert "no Sobol&#x27; indices: 6 of the design&#x27;s 16 points have run" in (out / "report.html").read_text()
    resumed = run_campaign(spec, out, workers=1, progress=False)
    assert (resumed.already_done, resumed.ran) == (6, 10)
    assert rows_by_run(out / "results.csv") == rows

    assert main(["campaign", "report", str(out)]) == 0
    page = (out / "report.html").read_text()
    assert "Saltelli's design of 4 base samples, 16 points" in page
    assert "Sobol' indices, parameter x output" in page and (out / "pid-sobol.png").stat().st_size > 1000
    ordered = [rows[(str(i), "pid")] for i in range(16)]
    rmse = [float(r["depth.ss_rmse_m"]) for r in ordered]
    expected = sobol_indices({"depth.ss_rmse_m": rmse}, list(spec.parameters), 4)
    rep = analyse(ordered, list(spec.parameters), spec.metrics, saltelli_n=4)
    assert rep.sobol is not None
    k = rep.sobol.outputs.index("depth.ss_rmse_m")
    assert_allclose(rep.sobol.total_order[k], expected.total_order[0], rtol=0, atol=0)
    for j, p in enumerate(spec.parameters):
        assert f"ST {rep.sobol.total_order[k, j]:.2f} [" in page and f"<td>{p}</td>" in page


@pytest.mark.parametrize("change,message", [
    (("samples = 4", "samples = 6"), "saltelli needs a power of two of base samples (at least 2), got 6: try 4 or 8"),
    (("impacts.force_scale", "impacts.force_scal"), "parameters.impacts.force_scal: no impact key 'force_scal'"),
    (('scenario = "impacts"', 'scenario = "nominal"'), "the scenario has no impacts for impacts.force_scale"),
    (("low = 0.5, high = 2.0", "low = 0.5, high = 20.0"),
     "parameters.impacts.force_scale = 20: force_n: Input should be less than or equal to 100 (narrow its bounds)"),
    (("impacts.force_scale = { distribution = \"uniform\", low = 0.5, high = 2.0",
      "impacts.duration_s = { distribution = \"uniform\", low = 0.1, high = 20.0"),
     "parameters.impacts.duration_s = 20: duration_s: Input should be less than or equal to 10"),
    (("impacts.force_scale = { distribution = \"uniform\", low = 0.5, high = 2.0",
      "impacts.lever_arm_x_m = { distribution = \"uniform\", low = -2.0, high = 0.1"),
     "parameters.impacts.lever_arm_x_m = -2: lever_arm_m.0: Input should be greater than or equal to -1"),
])
def test_bad_saltelli_and_impact_keys_are_one_line(tmp_path, capsys, change: tuple[str, str], message):
    path = tmp_path / "s.toml"
    path.write_text(SALTELLI_SPEC.replace(*change, 1))
    assert path.read_text() != SALTELLI_SPEC
    assert main(["campaign", "run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_impact_keys_apply_to_every_impact(tiny_saltelli):
    base = base_scenario(load_spec(tiny_saltelli[0]))
    sc = apply_values(base, {"impacts.force_scale": 0.5, "impacts.duration_s": 0.2, "impacts.lever_arm_x_m": 0.03})
    assert [i.force_n for i in sc.impacts] == [1.0, 3.0, 2.0, 4.0]  # impacts.toml's 2, 6, 4, 8 N halved
    assert {i.duration_s for i in sc.impacts} == {0.2} and {i.lever_arm_m for i in sc.impacts} == {(0.03, 0.0, 0.0)}
    assert [i.t_s for i in sc.impacts] == [i.t_s for i in base.impacts] and base.impacts[0].force_n == 2.0
