"""``acrov campaign report``: the page, the figures, and the statistics on rows of known structure."""

import numpy as np

from acrov_core.campaigns.report import analyse
from acrov_core.cli import main


def _rows(n: int = 60) -> list[dict[str, str]]:
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(n):
        a, b, c = (float(x) for x in rng.uniform(0, 1, 3))
        fails = a > 0.7  # failure driven by a alone; the RMSE grows with b
        rows.append({"controller": "pid", "a": repr(a), "b": repr(b), "c": repr(c),
                     "depth.settling_time_s": "" if fails else "3.0", "depth.ss_rmse_m": repr(0.01 + b),
                     "surfaced": "false"})
    return rows


def test_failure_probability_and_the_parameter_that_drives_it():
    rows = _rows()
    rep = analyse(rows, ["a", "b", "c"], ["depth.settling_time_s", "depth.ss_rmse_m"])
    never = sum(r["depth.settling_time_s"] == "" for r in rows)
    assert rep.p_never_settled == never / len(rows) and rep.p_surfaced == 0.0
    assert rep.target == "failure" and rep.ranked[0] == "a"
    assert rep.spearman["b"]["depth.ss_rmse_m"] == 1.0
    assert abs(rep.spearman["c"]["failure"]) < 0.3


def test_report_of_a_campaign(small_campaign, tmp_path, capsys):
    _, results = small_campaign
    assert main(["campaign", "report", str(results.parent)]) == 0
    page = (results.parent / "report.html").read_text()
    for controller in ("pid", "l1_ext_sat"):
        assert f"<h2>{controller}</h2>" in page
        assert (results.parent / f"{controller}-metrics.png").stat().st_size > 1000
        assert (results.parent / f"{controller}-envelope.png").stat().st_size > 1000
    assert main(["campaign", "report", str(tmp_path)]) == 2
    assert "not a campaign's results folder" in capsys.readouterr().err
