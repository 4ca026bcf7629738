"""The PID tuning assistant: step test, identification, safety adjustment, nominal run, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from acrov_core.analysis.margins import pid_loop_margins
from acrov_core.analysis.pid_tuning import IPDTModel, ipdt_pid_gains, ipdt_step_response
from acrov_core.analysis.step_test import StepResponse, open_loop_step
from acrov_core.analysis.tuning import (
    identify_ipdt,
    identify_s_shaped,
    nominal_bounds_check,
    rule_gains,
    safe_gains,
    tune_pid,
)
from acrov_core.cli import main

# The simulated vehicle's depth axis: K = 1 / D33 = 1/12 m/(N s); dead time = lag sum
# M/D (0.25 s) + thruster time constant (0.05 s) + sensor latency (0.03 s) = 0.33 s.
K_TRUE = 1.0 / 12.0
L_TRUE = 0.33


# --------------------------------------------------------------------------------------
# Step test
# --------------------------------------------------------------------------------------
def test_step_test_layout():
    r = open_loop_step("depth", seed=0)
    assert r.dof == "depth" and r.step_size == 0.6 and r.bias == pytest.approx(1.2)
    assert r.period_s == pytest.approx(0.1)
    assert r.t_s[0] == pytest.approx(-3.0) and r.t_s[-1] == pytest.approx(8.0) and 0.0 in r.t_s
    assert abs(r.output[r.baseline].mean()) < 1e-12  # relative to the baseline level
    assert r.output[-1] > 0.3  # dived: 0.6 N / 12 N s/m = 5 cm/s for ~7.7 s


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_depth_step_identifies_the_simulated_ipdt(seed):
    model, drift = identify_ipdt(open_loop_step("depth", seed=seed))
    assert_allclose(model.gain_per_s, K_TRUE, rtol=0.03)
    assert 0.22 < model.dead_time_s < 0.42  # L_TRUE within the 2 mm noise at 5 cm/s
    # the bias leaves the thrusters' backlash (0.02 N) unbalanced: rising ~1.7 mm/s
    assert -3e-3 < drift < -0.5e-3


def test_identify_ipdt_removes_the_baseline_drift():
    model = IPDTModel(gain_per_s=0.05, dead_time_s=0.8)
    t = np.round(np.arange(-30, 81) * 0.1, 9)
    rng = np.random.default_rng(3)
    drift = -0.004  # m/s, present before and after the step
    y = ipdt_step_response(model, t, step_amplitude=0.6) + drift * t + 0.001 * rng.standard_normal(t.size)
    step = StepResponse(dof="depth", t_s=t, output=y - y[t < 0].mean(), step_size=0.6, bias=1.2)
    fitted, removed = identify_ipdt(step)
    assert_allclose(removed, drift, rtol=0.1)
    assert_allclose(fitted.gain_per_s, 0.05, rtol=0.02)
    assert_allclose(fitted.dead_time_s, 0.8, rtol=0.06)  # 1 mm noise on a 3 s baseline
    # without removing it, the slope would be 13 % off
    assert abs((0.05 * 0.6 + drift) / (0.05 * 0.6) - 1) > 0.1


def test_pitch_step_is_s_shaped_with_the_righting_stiffness():
    model = identify_s_shaped(open_loop_step("pitch", seed=0))
    assert_allclose(model.static_gain, 1.0 / 0.6, rtol=0.05)  # 1 / (W z_G)
    assert 0.03 < model.delay_time_s < 0.2 and 0.2 < model.rise_time_s < 0.7


# --------------------------------------------------------------------------------------
# Rules and the safety adjustment
# --------------------------------------------------------------------------------------
def test_zn_on_an_ipdt_is_the_reaction_curve_rule():
    g = rule_gains(IPDTModel(gain_per_s=0.1, dead_time_s=2.0), "zn")
    assert g.ti_s is not None and g.td_s is not None
    assert_allclose([g.kp, g.ti_s, g.td_s], [1.2 / 0.2, 4.0, 1.0])


def test_ipdt_rules_refuse_an_s_shaped_model():
    model = identify_s_shaped(open_loop_step("pitch", seed=0))
    with pytest.raises(ValueError, match="use 'zn'|takes 'zn'"):
        rule_gains(model, "istse")


def test_thesis_pool_model_needs_no_adjustment():
    # a = 0.274, L = 5.81 s: the thesis' gains (4.89, 0.46, 13.92), safe at T = 0.1 s as they are
    stages = safe_gains(IPDTModel(gain_per_s=0.274 / 5.81, dead_time_s=5.81), "istse", "depth")
    assert [s.stage for s in stages] == ["rule"] and stages[0].meets_floors
    assert_allclose([stages[0].gains.kp, stages[0].gains.ki, stages[0].gains.kd], [4.89, 0.46, 13.92], rtol=2e-3)


def test_simulated_depth_model_needs_the_sampling_correction():
    model = IPDTModel(gain_per_s=K_TRUE, dead_time_s=L_TRUE)
    stages = safe_gains(model, "istse", "depth")
    rule, final = stages[0], stages[-1]
    assert not rule.meets_floors and rule.findings  # the tool says why
    assert [s.stage for s in stages] == ["rule", "sampling correction"] and final.meets_floors
    expected = ipdt_pid_gains(IPDTModel(gain_per_s=K_TRUE, dead_time_s=L_TRUE + 0.15), "ISTSE")
    assert_allclose([final.gains.kp, final.gains.ki, final.gains.kd], [expected.kp, expected.ki, expected.kd])
    m = pid_loop_margins(final.gains.kp, final.gains.ki, final.gains.kd, axis="depth")
    assert m.gain_margin_db is not None and m.phase_margin_deg is not None
    assert m.gain_margin_db >= 6.0 and m.phase_margin_deg >= 30.0


def test_no_adjust_reports_the_rule_only():
    stages = safe_gains(IPDTModel(gain_per_s=K_TRUE, dead_time_s=L_TRUE), "istse", "depth", adjust=False)
    assert len(stages) == 1 and not stages[0].meets_floors


def test_pitch_zn_is_unstable_at_100_ms_and_is_reduced():
    model = identify_s_shaped(open_loop_step("pitch", seed=0))
    stages = safe_gains(model, "zn", "pitch")
    assert not stages[0].margins.closed_loop_stable
    assert stages[-1].stage == "gain reduction" and stages[-1].meets_floors
    assert stages[-1].gains.ti_s == stages[1].gains.ti_s and stages[-1].gains.kp < stages[1].gains.kp


# --------------------------------------------------------------------------------------
# End to end
# --------------------------------------------------------------------------------------
def test_tuned_depth_gains_meet_the_core_pid_bounds(tmp_path):
    result = tune_pid("depth", figure=tmp_path / "depth.png")
    assert result.criterion == "istse" and result.safe
    assert result.nominal_checks is not None and result.nominal is not None
    assert all(result.nominal_checks.values()), result.nominal_checks
    n = result.nominal
    assert n["depth"]["settling_time_s"] <= 45.0 and n["depth"]["ss_rmse_m"] < 0.05
    assert math.degrees(n["pitch"]["ss_rmse_rad"]) < 1.5 and not n["surfaced"]
    assert 0.9 <= n["rms_force_n"] <= 2.2
    assert set(result.gains) == {"depth_kp", "depth_ki", "depth_kd"}
    assert (tmp_path / "depth.png").stat().st_size > 10_000


def test_nominal_bounds_check_flags_each_bound():
    summary = {"depth": {"settling_time_s": None, "ss_rmse_m": 0.06}, "pitch": {"ss_rmse_rad": math.radians(2)},
               "surfaced": True, "rms_force_n": 2.5}
    assert not any(nominal_bounds_check(summary).values())


def test_cli_tune_depth_json(tmp_path, capsys):
    code = main(["tune", "pid", "--dof", "depth", "--criterion", "itse", "--out", str(tmp_path), "--json"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 0 and payload["criterion"] == "itse" and payload["safe"] is True
    assert payload["stages"][0]["stage"] == "rule" and payload["model"]["L_s"] > 0
    assert (tmp_path / "tune-pid-depth-itse.png").exists()


def test_cli_tune_pitch_human(tmp_path, capsys):
    assert main(["tune", "pid", "--dof", "pitch", "--no-run", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "S-shaped response (Fig. 4.3)" in out and "pitch loop is unstable" in out
    assert "Safety adjustment applied" in out and "gain reduction" in out


def test_cli_tune_rejects_a_table_4_1_rule_on_pitch(tmp_path, capsys):
    assert main(["tune", "pid", "--dof", "pitch", "--criterion", "ise", "--out", str(tmp_path)]) == 2
    assert "use zn" in capsys.readouterr().err
