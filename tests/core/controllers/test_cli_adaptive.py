"""`acrov compare` and `acrov book-example` through the core's CLI."""

from __future__ import annotations

import json

from acrov_core.cli import main


def test_compare_json_is_one_array_of_run_objects(tmp_path, capsys):
    rc = main(["compare", "--scenarios", "nominal", "--controllers", "pid", "l1", "--json", "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    runs = json.loads(out)
    assert [(r["scenario"], r["controller"]) for r in runs] == [("nominal", "pid"), ("nominal", "l1")]
    assert {"seed", "duration_s", "depth", "pitch", "surfaced"} <= set(runs[0])
    assert (tmp_path / "nominal-positions.png").exists()
    assert (tmp_path / "nominal-estimates.png").exists()


def test_compare_unknown_controller_exits_2_with_one_line(capsys):
    assert main(["compare", "--controllers", "nope", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0]
