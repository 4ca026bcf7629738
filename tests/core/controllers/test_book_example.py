"""The book example of ch. 6.2-6.3: the extension removes plain L1's lag."""

from __future__ import annotations

import json

import numpy as np
import pytest

from acrov_core.experiments.book_example import (
    book_metrics,
    plot_book_example,
    run_book_example_cli,
    simulate_book_example,
)
from acrov_core.errors import UserError


@pytest.fixture(scope="module")
def runs():
    # 4e-4 s keeps the test short (4.9 s against 10.7 s at 2e-4 s, which gives the same metrics to
    # 0.15 %: plain L1's RMSE 20.68 against 20.71, the lags 1.45 s and 0.06 s both; the default
    # 1e-4 s is within 0.1 % of 2e-4 s).
    return {c: simulate_book_example(c, duration_s=30.0, dt_s=4e-4) for c in ("l1", "l1_ext_np")}


def test_plain_l1_rmse_is_ten_times_the_extension(runs):
    plain, ext = book_metrics(runs["l1"]), book_metrics(runs["l1_ext_np"])
    assert set(plain) == {"controller", "rmse", "max_error", "lag_s"}
    assert plain["rmse"] >= 10 * ext["rmse"]


def test_plain_l1_lags_the_reference(runs):
    # The reference model 1/(s^2 + 1.4 s + 1) alone delays a 0.2 rad/s sine by 1.4 s.
    lag = book_metrics(runs["l1"])["lag_s"]
    assert 1.0 < lag < 2.5
    assert abs(book_metrics(runs["l1_ext_np"])["lag_s"]) < lag / 2


def test_estimates_stay_in_the_ball(runs):
    for r in runs.values():
        assert np.all(np.linalg.norm(r.theta_hat, axis=1) <= 10.0 + 1e-9)


def test_figure_and_cli(tmp_path, runs, capsys, monkeypatch):
    path = plot_book_example(list(runs.values()), tmp_path / "fig.png")
    assert path.stat().st_size > 1000
    import acrov_core.experiments.book_example as be

    monkeypatch.setattr(be, "simulate_book_example", lambda c: runs[c])
    assert run_book_example_cli("l1", json_out=True, out_dir=tmp_path) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["controller"] == "l1" and obj["rmse"] > 0
    assert (tmp_path / "book-example-l1" / "figure.png").exists()


def test_unknown_controller_is_a_user_error():
    with pytest.raises(UserError):
        simulate_book_example("pid", duration_s=1.0)
