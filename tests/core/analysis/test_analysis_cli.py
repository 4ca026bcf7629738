"""``acrov analyze ...`` handlers, driven through argparse as the top-level CLI will."""

from __future__ import annotations

import argparse
import json
from typing import Any

import pytest

from acrov_core.analysis.l1_condition import L1Design, appendix_c_design
from acrov_core.cli import analyze as cli
from acrov_core.errors import UserError
from acrov_core.experiments.thesis_data import (
    THESIS_APPENDIX_C_L1_CONDITION,
    THESIS_EXTENDED_L1_MARGINS,
    THESIS_TABLE_6_1_NOMINAL,
)


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="acrov")
    cli.add_subparsers(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def run_json(argv: list[str], capsys) -> tuple[int, dict[str, Any]]:
    code = run(argv + ["--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)  # raises if anything but one JSON document was printed


def test_l1_condition_thesis_json(capsys):
    code, payload = run_json(["analyze", "l1-condition", "--design", "appendix-c", "--quadrature", "thesis"], capsys)
    assert code == 0 and payload["satisfied"] is True
    for field in ("g_l1_norm", "bound", "rho_in", "L_rho_r"):
        assert round(payload[field], 4) == THESIS_APPENDIX_C_L1_CONDITION[field], field


def test_l1_condition_converged_human(capsys):
    assert run(["analyze", "l1-condition"]) == 0
    out = capsys.readouterr().out
    assert "converged quadrature: satisfied" in out and "||G||_L1" in out and "0.0164" in out


def test_l1_condition_feedthrough(capsys):
    _, payload = run_json(["analyze", "l1-condition", "--quadrature", "thesis", "--with-feedthrough"], capsys)
    assert payload["include_feedthrough"] is True and round(payload["rho_in"], 4) == 0.3042


def test_registered_design_is_used_and_failure_exits_1(capsys):
    slow_filter = L1Design.model_validate({**appendix_c_design().model_dump(), "k": 1.0, "name": "slow"})
    cli.register_l1_design("slow-filter", lambda: slow_filter)
    try:
        code, payload = run_json(["analyze", "l1-condition", "--design", "slow-filter", "--quadrature", "thesis"],
                                 capsys)
    finally:
        del cli.L1_DESIGNS["slow-filter"]
    assert code == 1 and payload["satisfied"] is False and payload["design"] == "slow"


def test_run_l1_condition_takes_a_design_object(capsys):
    assert cli.run_l1_condition(appendix_c_design(), quadrature="thesis", as_json=True) == 0
    assert json.loads(capsys.readouterr().out)["design"] == "appendix-c"


def test_margins_json_table_6_1(capsys, tmp_path):
    png = tmp_path / "n.png"
    code, payload = run_json(["analyze", "margins", "--gamma", "1e5", "--filter-pole", "1", "--kp", "3",
                              "--ki", "0.5", "--kd", "0.2", "--nyquist", str(png)], capsys)
    assert code == 0
    table_6_1 = next(c for c in THESIS_EXTENDED_L1_MARGINS if c.source == "Table 6.1")
    nominal_gm_db, nominal_pm_deg = THESIS_TABLE_6_1_NOMINAL
    assert abs(payload["gain_margin_db"] - table_6_1.gain_margin_db) < 0.1
    assert abs(payload["phase_margin_deg"] - table_6_1.phase_margin_deg) < 0.5
    assert abs(payload["nominal"]["gain_margin_db"] - nominal_gm_db) < 0.1
    assert abs(payload["nominal"]["phase_margin_deg"] - nominal_pm_deg) < 0.5
    assert payload["nyquist_png"] == str(png) and png.stat().st_size > 10_000


def test_margins_human(capsys):
    assert run(["analyze", "margins", "--gamma", "5000", "--kp", "15", "--ki", "2.5"]) == 0
    out = capsys.readouterr().out
    assert "gain margin" in out and "8.964 dB" in out


def test_nasf_conditions_table_8_1_fails_with_reasons(capsys):
    code, payload = run_json(["analyze", "nasf-conditions"], capsys)  # defaults: Table 8.1
    assert code == 1 and payload["satisfied"] is False
    assert [a["failed"] for a in payload["axes"]] == [["i", "i_det", "iii"], ["i", "i_det", "ii", "iii", "hurwitz"]]


def test_nasf_conditions_human_pass(capsys):
    assert run(["analyze", "nasf-conditions", "--c0", "0.1", "--c1", "0.3", "--kp", "1", "--ki", "0.042",
                "--kd", "1"]) == 0
    out = capsys.readouterr().out
    assert ": satisfied" in out and "FAIL" not in out


@pytest.mark.parametrize(("argv", "option"), [
    (["analyze", "l1-condition", "--design", "no-such-design"], "--design"),
    (["analyze", "l1-condition", "--quadrature", "simpson"], "--quadrature"),
    (["analyze", "l1-condition", "--rtol", "0"], "--rtol"),
    (["analyze", "margins", "--gamma", "-1"], "--gamma"),
    (["analyze", "margins", "--filter-pole", "0"], "--filter-pole"),
    (["analyze", "margins", "--kd", "nan"], "--kd"),
    (["analyze", "margins", "--nyquist", "plot.pdf"], "--nyquist"),
    (["analyze", "margins", "--nyquist", "/nonexistent-dir/plot.png"], "--nyquist"),
    (["analyze", "nasf-conditions", "--c0", "0"], "--c0"),
    (["analyze", "nasf-conditions", "--kp", "1", "0.4", "--ki", "0.1"], "--kp"),
    (["analyze", "nasf-conditions", "--beta", "-1"], "--beta"),
])
def test_user_errors_name_the_option(argv, option, capsys):
    with pytest.raises(UserError, match=option):
        run(argv)
    assert capsys.readouterr().out == ""


def test_analyze_needs_a_command():
    with pytest.raises(SystemExit):
        run(["analyze"])


def test_l1_design_prints_the_plant_files_table_when_the_rules_design_flies(capsys):
    """l1's rule design settles and scores under 2 on bluerov2-nominal: it is the design, flown once, and the
    plant file's [gains.l1] is that table."""
    from acrov_core.experiments.plant_files import load_plant

    code, payload = run_json(["analyze", "l1-design", "--controller", "l1", "--scenario", "bluerov2-nominal"], capsys)
    assert code == 0
    assert payload["flown"] == 1 and payload["augmentation_fraction"] == 1.0 and payload["score"] <= 2.0
    assert payload["gains"] == load_plant("bluerov2-heavy").gains["l1"]


def test_l1_design_refuses_a_controller_outside_the_family():
    with pytest.raises(UserError, match="--controller: the L1 design rules cover"):
        run(["analyze", "l1-design", "--controller", "pid", "--scenario", "bluerov2-nominal"])
