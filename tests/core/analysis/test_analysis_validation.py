"""validate_gain_change: the server's check on every gain edit, and its CLI dry run."""

from __future__ import annotations

import argparse
import json
import math
from typing import ClassVar

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydantic import BaseModel, ConfigDict, Field

from acrov_core.analysis.controller_designs import (
    AxisFeedback,
    L1Bounds,
    current_l1_design,
    fixed_gain_feedback,
    fixed_gain_loop,
    l1_design_from_gains,
)
from acrov_core.analysis.l1_condition import appendix_c_design, l1_condition
from acrov_core.analysis import margins
from acrov_core.analysis.margins import Margins, pid_loop
from acrov_core.analysis.validation import (
    AUTHORITY_HORIZON_S,
    GainVerdict,
    depth_authority,
    margin_findings,
    meets_floors,
    validate_gain_change,
)
from acrov_core.cli import analyze as cli
from acrov_core.controllers.base import Controller, ControllerContext
from acrov_core.controllers.l1 import L1Family
from acrov_core.errors import UserError
from acrov_core.controllers.registry import controller_class, make_controller
from acrov_core.signals import Wrench
from acrov_core.plant.vehicle import VehicleParams

NAN, INF = float("nan"), float("inf")

# (controller, change, accepted, substring that must appear in an error (refused) or a warning (accepted); None: silent)
CASES = [
    ("pid", {}, True, None),
    ("pid", {"depth_kp": 5.0, "pitch_ki": 0.25}, True, None),
    ("pid", {"depth_kd": NAN}, False, "depth_kd: must be a finite number"),
    ("pid", {"pitch_kp": INF}, False, "pitch_kp: must be a finite number"),
    ("pid", {"depth_ki": -0.1}, False, "depth_ki: input should be greater than or equal to 0"),
    ("pid", {"derivative_filter_s": -1.0}, False, "derivative_filter_s: input should be greater than or equal to 0"),
    ("pid", {"depth_integral_limit_n": 0.0}, False, "depth_integral_limit_n: input should be greater than 0"),
    ("pid", {"depth_kpp": 1.0}, False, "depth_kpp: unknown gain for controller 'pid'"),
    ("pid", {"depth_kd": 5000.0}, False, "depth loop is unstable"),
    ("pid", {"pitch_kd": 0.2}, True, "pitch gain margin 5.1 dB is 0.9 dB below the 6 dB floor"),
    ("pid", {"depth_kp": 52.0, "depth_ki": 91.0, "depth_kd": 7.9}, False, "depth phase margin 14.4 deg is 0.6 deg "
                                                                         "below the 15 deg hard floor"),
    ("pid", {"depth_kp": 0.0, "depth_ki": 0.0}, False, "nothing holds the depth"),
    ("pid", {"depth_ki": 0.0}, True, "depth_ki = 0: the floatability (1.2 N) leaves a steady depth error of 24.5 cm"),
    ("pid", {"pitch_kp": 0.0, "pitch_ki": 0.0, "pitch_kd": 0.0}, True, None),  # pitch rights itself (W z_G)
    ("nasf", {}, True, "NASF pitch: App. B conditions not met, no worse than with the default gains"),
    ("nasf", {"c0": 0.1, "c1": 0.3}, False, "NASF pitch (ii) fails"),
    ("nasf", {"pitch_ki": 3.0}, False, "NASF pitch Hurwitz error dynamics fails"),
    ("nasf", {"pitch_kp": 0.5}, True, "Hurwitz error dynamics by 1.7"),
    ("nasf", {"depth_kp": 0.01}, False, "NASF depth (ii) fails: 2 (c0 Kp - c1 Ki) > beta by 0.0034 "
                                        "(the default gains satisfy it)"),
    ("nasf", {"depth_kd": NAN}, False, "depth_kd: must be a finite number"),
    ("l1", {}, True, "the default design exceeds it too (x9.18)"),
    ("l1", {"pitch_k": 20.0}, False, "L1 condition (eq. 5.27) violated: ||G||_L1 = 4.244 exceeds the bound 0.2162 "
                                     "(x19.6), worse than the default design (x9.18)"),
    ("l1", {"pitch_k": 1.0}, True, "||G||_L1 = 10.28 exceeds the bound 1.774 (x5.79); the default design exceeds it"),
    ("l1", {"depth_km_p": 0.0}, False, "A_m = A - B_m k_m is not Hurwitz"),
    ("l1_ext_sat", {"dz_nspm": 0.0, "depth_km_d": 0.0}, False,
     "eigenvalues -12.5, -2.06, 0, 0; each axis needs km_p > 0 and some damping, dz_nspm + depth_km_d > 0"),
    ("l1", {"omega": -1.0}, False, "omega: input should be greater than 0"),
    ("l1", {"depth_k": 1e3}, False, "filter C(s) = omega k / (s + omega k) has a pole at 1000 rad/s, beyond the "
                                    "Nyquist frequency pi/T = 31.4 rad/s"),
    ("l1", {"mtheta_kgm2": 1e-6}, False, "reference model A_m has a pole at 1.7e+05 rad/s"),
    ("l1", {"depth_km_p": 1e-3}, False, "reference model A_m has a time constant of 1.2e+04 s"),
    ("l1", {"pitch_km_p": 3.0}, False, "its bound is not positive"),
    ("l1", {"pitch_km_d": 0.5}, False, "reference model A_m has a pole at 56.81 rad/s, beyond the Nyquist"),
    ("l1_ext_pid", {}, True, "default design exceeds it too"),
    ("l1_ext_pid", {"aug_depth_kd": 300.0}, False, "depth fixed-gain loop (u_m + u_p, adaptation frozen) is unstable"),
    ("l1_ext_sat", {"aug_depth_kd": 300.0}, False, "depth fixed-gain loop"),
    ("l1_ext_np", {}, True, "pitch fixed-gain loop (u_m + u_p, adaptation frozen) gain margin 5.1 dB"),
    ("l1_ext_np", {"np_alpha": 0.0}, False, "np_alpha: input should be greater than 0"),
]


@pytest.mark.parametrize(("name", "change", "accepted", "needle"), CASES,
                         ids=[f"{c[0]}-{'-'.join(c[1]) or 'defaults'}" for c in CASES])
def test_gain_change_table(name, change, accepted, needle):
    controller = make_controller(name)
    verdict = validate_gain_change(controller, change)
    assert verdict.ok is accepted, (verdict.errors, verdict.warnings)
    messages = verdict.errors if not accepted else verdict.warnings
    if needle is None:
        assert verdict.warnings == [] and verdict.errors == []
    else:
        assert any(needle in m for m in messages), messages
    if accepted:
        assert verdict.errors == []
        expected = {**controller.gains.model_dump(mode="json"), **change}
        assert verdict.gains == expected
    else:
        assert verdict.gains is None
    assert controller.gains == make_controller(name).gains  # validation never changes the controller


def test_every_value_error_is_reported_at_once():
    verdict = validate_gain_change(make_controller("pid"), {"depth_kd": NAN, "pitch_kp": -1.0, "foo": 2.0})
    assert not verdict.ok and len(verdict.errors) == 3
    assert [e.split(":")[0] for e in verdict.errors] == ["foo", "depth_kd", "pitch_kp"]
    assert verdict.details == {}  # no stability analysis on invalid values


def test_pid_defaults_margins_in_details():
    verdict = validate_gain_change(make_controller("pid"), {})
    depth, pitch = verdict.details["depth_margins"], verdict.details["pitch_margins"]
    # docs/stability-analysis.md, thesis gains with the 0.1 s derivative filter
    assert_allclose([depth["gain_margin_db"], depth["phase_margin_deg"]], [10.26, 108.8], atol=0.05)
    assert_allclose([pitch["gain_margin_db"], pitch["phase_margin_deg"]], [15.28, 89.0], atol=0.05)


def test_nasf_defaults_warn_on_both_axes_and_never_refuse():
    verdict = validate_gain_change(make_controller("nasf"), {})
    assert verdict.ok and len(verdict.warnings) == 2
    depth, pitch = verdict.warnings
    assert depth.startswith("NASF depth") and "(iii) by 0.401" in depth and "Hurwitz" not in depth
    assert pitch.startswith("NASF pitch") and "Hurwitz error dynamics by 1.76" in pitch


def test_nasf_improving_a_failing_axis_is_a_warning_worsening_an_error():
    nasf = make_controller("nasf")
    better = validate_gain_change(nasf, {"pitch_kd": 0.9})   # Kd Kp - Ki: -1.76 -> -1.64
    worse = validate_gain_change(nasf, {"pitch_kd": 0.5})    # -> -1.8
    assert better.ok and not worse.ok
    assert any("worse than the default gains (1.76)" in e for e in worse.errors)


def test_nasf_swapped_weights_satisfy_depth():
    verdict = validate_gain_change(make_controller("nasf"), {"c0": 0.1, "c1": 0.3, "pitch_kp": 0.4})
    depth = next(a for a in verdict.details["nasf_conditions"]["axes"] if a["axis"] == "depth")
    assert depth["satisfied"] is True


def test_validation_against_the_active_gains_not_the_defaults():
    pid = make_controller("pid", {"pitch_kd": 0.2})
    verdict = validate_gain_change(pid, {"depth_kp": 5.0})
    assert verdict.gains is not None
    assert verdict.ok and verdict.gains["pitch_kd"] == 0.2
    assert any("pitch gain margin" in w for w in verdict.warnings)


class _ToyGains(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    gain: float = Field(1.0, gt=0, allow_inf_nan=False)


class _Toy(Controller[_ToyGains]):
    name: ClassVar[str] = "toy"
    Gains = _ToyGains

    def reset(self) -> None:
        pass

    def engage(self, sample, current_output, reference=None) -> None:
        pass

    def step(self, sample, reference) -> Wrench:
        return Wrench(0.0, 0.0)


def test_unknown_controller_values_only_with_a_warning():
    ok = validate_gain_change(_Toy(), {"gain": 2.0})
    assert ok.ok and ok.gains == {"gain": 2.0}
    assert ok.warnings == ["no stability check exists for controller 'toy': its gains are not checked against "
                           "the margins"]
    bad = validate_gain_change(_Toy(), {"gain": -2.0})
    assert not bad.ok and bad.errors[0].startswith("gain: input should be greater than 0")


def test_margin_messages_and_floors():
    low = Margins(gain_margin_db=5.0, phase_margin_deg=12.0, closed_loop_stable=True)
    errors, warnings = margin_findings("pitch", low)
    assert errors == ["pitch phase margin 12.0 deg is 3.0 deg below the 15 deg hard floor"]
    assert warnings == ["pitch gain margin 5.0 dB is 1.0 dB below the 6 dB floor"]
    soft = Margins(gain_margin_db=7.0, phase_margin_deg=20.0, closed_loop_stable=True)
    assert margin_findings("pitch", soft)[1] == ["pitch phase margin 20.0 deg is 10.0 deg below the 30 deg floor"]
    infinite = Margins(gain_margin_db=None, phase_margin_deg=None, closed_loop_stable=True)
    assert meets_floors(infinite) and not meets_floors(low)
    unstable = Margins(gain_margin_db=10.0, phase_margin_deg=60.0, closed_loop_stable=False)
    assert margin_findings("depth", unstable)[0] == ["depth loop is unstable (closed-loop pole outside the unit circle)"]


def test_each_analysis_runs_once_per_set_of_numbers(monkeypatch):
    """The cache: an edit with new numbers analyses them, the same edit again analyses nothing.

    (Its speed is a benchmark's business: ``benchmarks/gain_check_bench.py``.)
    """
    import acrov_core.analysis.validation as validation

    calls = {"margins": 0, "l1": 0}

    def counting(name, fn):
        def wrapped(*args, **kwargs):
            calls[name] += 1
            return fn(*args, **kwargs)
        return wrapped

    monkeypatch.setattr(validation, "pid_loop_margins", counting("margins", margins.pid_loop_margins))
    monkeypatch.setattr(validation, "l1_condition", counting("l1", l1_condition))
    pid, l1 = make_controller("pid"), make_controller("l1_ext_pid")
    validate_gain_change(pid, {"depth_kp": 4.321, "pitch_kd": 0.0567})
    first = calls["margins"]
    assert first >= 1
    validate_gain_change(pid, {"depth_kp": 4.321, "pitch_kd": 0.0567})
    assert calls["margins"] == first  # the same numbers: from the cache
    validate_gain_change(l1, {"depth_k": 2.567, "aug_depth_kp": 12.0})
    norms = calls["l1"]
    assert norms >= 1
    for _ in range(5):
        validate_gain_change(l1, {"depth_k": 2.567, "aug_depth_kp": 12.0})
    assert calls["l1"] == norms


def test_verdict_is_json_serialisable():
    verdict = validate_gain_change(make_controller("l1_ext_sat"), {"aug_pitch_kp": 0.2})
    again = GainVerdict.model_validate_json(verdict.model_dump_json())
    assert again.ok == verdict.ok and again.warnings == verdict.warnings


# --------------------------------------------------------------------------------------
# Depth authority: the steady thrust for a sustained 10 cm error against the floatability
# --------------------------------------------------------------------------------------
ISSUE_EXAMPLE = {"depth_kp": 0.0001, "depth_ki": 1e-300, "depth_kd": 0}
FLOATABILITY_N = abs(VehicleParams().floatability_n)  # 1.2 N, the nominal vehicle floats


def _authority_warnings(verdict: GainVerdict) -> list[str]:
    return [w for w in verdict.warnings if w.startswith("depth loop authority")]


def test_issue_example_warns_that_the_depth_loop_cannot_hold():
    verdict = validate_gain_change(make_controller("pid"), ISSUE_EXAMPLE)
    assert verdict.ok and verdict.errors == []
    [warning] = _authority_warnings(verdict)
    assert "a sustained 10 cm depth error commands 1e-05 N of heave thrust" in warning
    assert "below the vehicle's 1.2 N floatability" in warning
    assert "cannot hold depth against its own buoyancy, it floats up" in warning
    assert warning.endswith("raise depth_kp or depth_ki")
    authority = verdict.details["depth_authority"]
    assert_allclose(authority["thrust_n"], 0.0001 * 0.1 + 1e-300 * 0.1 * AUTHORITY_HORIZON_S, rtol=1e-12)
    assert authority["floatability_n"] == -1.2 and authority["raise_gains"] == ["depth_kp", "depth_ki"]


# By hand from each law (e = 0.1 m, T = 30 s, defaults): see depth_authority's docstring.
DEFAULT_AUTHORITY_N = {
    "pid": 4.89 * 0.1 + 0.46 * 0.1 * 30,                            # Kp e + Ki e T
    "nasf": 3.0 * (1.0 * 0.1 + 0.042 * 0.1 * 30) + 1.0 * 0.3 * 0.1 * 30,  # Mz0 (Kp e + Ki e T) + Gamma c0 e T
    "l1": 4.5 * 0.1 + 2.0,                                          # km_p e + depth_bound_n / omega
    "l1_ext_pid": 4.5 * 0.1 + 15.0 * 0.1 + 1.0 * 0.1 * 30 + 2.0,    # + KP e + KI e T
    "l1_ext_np": 4.5 * 0.1 + 1.2 * 0.1 ** 0.5 + 2.0,                # + a1 |e|^alpha
    "l1_ext_sat": 3.0 * 0.1 + 6.0 * 0.03 + 2.0,                     # + KP band (I frozen outside the band)
}


@pytest.mark.parametrize("name", list(DEFAULT_AUTHORITY_N))
def test_defaults_have_the_authority_and_stay_silent(name):
    verdict = validate_gain_change(make_controller(name), {})
    assert verdict.ok and _authority_warnings(verdict) == []
    authority = verdict.details["depth_authority"]
    assert_allclose(authority["thrust_n"], DEFAULT_AUTHORITY_N[name], rtol=1e-12)
    assert_allclose(sum(authority["terms"].values()), authority["thrust_n"], rtol=1e-12)
    assert authority["thrust_n"] > FLOATABILITY_N


# (controller, the gains that put the figure exactly at 1.2 N, the field moved by +-1 %, the fields to raise)
THRESHOLDS = [
    ("pid", {"depth_kp": 6.0, "depth_ki": 0.2}, "depth_kp", "raise depth_kp or depth_ki"),  # 0.6 + 0.6
    ("nasf", {"gamma": 0.58}, "gamma", "raise depth_kp, depth_ki or gamma"),  # 0.678 + 0.9 gamma
    ("l1", {"depth_bound_n": 0.75}, "depth_bound_n", "raise depth_km_p or depth_bound_n"),  # 0.45 + bound
    ("l1_ext_np", {"depth_bound_n": 1.2 - 0.45 - 1.2 * 0.1 ** 0.5}, "depth_bound_n",
     "raise depth_km_p, np_depth_a1 or depth_bound_n"),
    ("l1_ext_sat", {"depth_bound_n": 0.72}, "depth_bound_n",
     "raise depth_km_p, aug_depth_kp, depth_error_band_m or depth_bound_n"),  # 0.3 + 0.18 + bound
]


@pytest.mark.parametrize(("name", "at", "field", "fields"), THRESHOLDS, ids=[t[0] for t in THRESHOLDS])
@pytest.mark.parametrize("factor", [0.99, 1.01], ids=["below", "above"])
def test_authority_threshold(name, at, field, fields, factor):
    change = {**at, field: at[field] * factor}
    verdict = validate_gain_change(make_controller(name), change)
    assert verdict.ok, verdict.errors
    thrust = verdict.details["depth_authority"]["thrust_n"]
    assert_allclose(thrust, FLOATABILITY_N, rtol=0.02)
    if factor < 1:
        assert thrust < FLOATABILITY_N
        [warning] = _authority_warnings(verdict)
        assert f"commands {thrust:.3g} N" in warning and "1.2 N floatability" in warning
        assert "floats up" in warning and warning.split("; ")[-1] == fields
    else:
        assert thrust > FLOATABILITY_N and _authority_warnings(verdict) == []


@pytest.mark.parametrize(("gamma", "warns"), [(1.0, False), (0.1, True)])
def test_l1_gradient_law_counts_what_it_adapts_within_the_horizon(gamma, warns):
    # Quasi-static gradient law: sigma_hat reaches 1 - exp(-T Gamma / (2 km_p^2)) of its bound in T.
    change = {"adaptation": "gradient", "depth_gamma": gamma}
    verdict = validate_gain_change(make_controller("l1"), change)
    share = 1.0 - math.exp(-AUTHORITY_HORIZON_S * gamma / (2 * 4.5 ** 2))
    assert_allclose(verdict.details["depth_authority"]["thrust_n"], 4.5 * 0.1 + 2.0 * share, rtol=1e-9)
    assert bool(_authority_warnings(verdict)) is warns


def test_authority_is_against_the_controllers_own_vehicle():
    heavy = ControllerContext(vehicle=VehicleParams().with_changes(floatability_n=2.0))
    verdict = validate_gain_change(make_controller("pid", context=heavy), {})
    [warning] = _authority_warnings(verdict)  # the default 1.87 N no longer holds 2 N
    assert "below the vehicle's 2 N floatability" in warning and "it sinks" in warning
    assert_allclose(verdict.details["depth_authority"]["floatability_n"], 2.0)


def test_authority_names_a_binding_bound_and_skips_refused_changes():
    capped = validate_gain_change(make_controller("pid"), {"depth_integral_limit_n": 0.1})
    [warning] = _authority_warnings(capped)  # 0.489 + 0.1 N: the bound, not depth_ki, is what to raise
    assert "I at its 0.1 N bound 0.1 N" in warning and warning.endswith("raise depth_kp or depth_integral_limit_n")
    refused = validate_gain_change(make_controller("pid"), {"depth_kp": 0.0, "depth_ki": 0.0})
    assert not refused.ok and refused.warnings == [] and "depth_authority" not in refused.details
    assert depth_authority(_Toy, _ToyGains(), VehicleParams()) is None


# --------------------------------------------------------------------------------------
# The designs the checks are built on
# --------------------------------------------------------------------------------------
def test_current_design_is_the_controllers_own():
    controller = make_controller("l1")
    assert isinstance(controller, L1Family)
    design = current_l1_design()
    assert_allclose(design.am, controller.design.am)
    assert_allclose(design.bm, controller.design.bm)
    assert_allclose(design.k_matrix, np.diag([controller.gains.depth_k, controller.gains.pitch_k]))
    assert design.omega == controller.gains.omega


def test_l1_condition_is_invariant_to_appendix_c_input_scaling():
    # App. C in SI: the listing's input unit is 0.01 N (B_m x 0.01), so k_m x 0.01 and B, d_gx = 25 x 0.01.
    iy = 3.0 * (0.154 ** 2 + 0.152 ** 2) / 12.0
    gains = make_controller("l1", {
        "mz_kg": 3.0, "dz_nspm": 12.0, "mtheta_kgm2": 4 * iy, "dtheta_nmsprad": 0.17 / 4,
        "depth_km_p": 1.5, "depth_km_d": 0.2, "pitch_km_p": 0.1, "pitch_km_d": 0.15,
        "omega": 100 / 156.6, "depth_k": 30.0, "pitch_k": 30.0}).gains
    si = l1_condition(l1_design_from_gains(gains, bounds=L1Bounds()))
    thesis = l1_condition(appendix_c_design())
    assert si.satisfied and thesis.satisfied
    assert_allclose([si.g_l1_norm, si.bound], [100 * thesis.g_l1_norm, 100 * thesis.bound], rtol=1e-3)
    assert_allclose(si.rho_in, thesis.rho_in, rtol=1e-3)


def test_fixed_gain_loop_reduces_to_the_pid_loop():
    feedback = AxisFeedback(axis="depth", kp=4.89, ki=0.46, kd_filtered=13.92, kd_raw=0.0,
                            derivative_filter_s=0.1, augmentation="test")
    z = np.exp(1j * np.array([0.05, 0.3, 2.0, 20.0]) * 0.1)
    assert_allclose(fixed_gain_loop(feedback)(z), pid_loop(4.89, 0.46, 13.92)(z), rtol=1e-9)


def test_fixed_gain_feedback_per_variant():
    pid = fixed_gain_feedback(controller_class("l1_ext_pid"), make_controller("l1_ext_pid").gains, "depth")
    assert pid is not None
    assert (pid.kp, pid.ki, pid.kd_filtered) == (4.5 + 15.0, 1.0, 5.0)
    g = make_controller("l1_ext_np").gains
    npl = fixed_gain_feedback(controller_class("l1_ext_np"), g, "pitch")
    assert npl is not None
    assert_allclose(npl.kp, g.pitch_km_p + 0.08 / 0.0175 ** 0.5)  # sector bound a / delta_min^(1 - alpha)
    plain = fixed_gain_feedback(controller_class("l1"), make_controller("l1").gains, "depth")
    assert plain is not None
    assert (plain.kp, plain.ki, plain.kd_filtered, plain.augmentation) == (4.5, 0.0, 0.0, "none (u_m only)")
    assert fixed_gain_feedback(controller_class("pid"), make_controller("pid").gains, "depth") is None


# --------------------------------------------------------------------------------------
# CLI: analyze gains, l1-condition --design current
# --------------------------------------------------------------------------------------
def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="acrov")
    cli.add_subparsers(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_analyze_gains_json(capsys):
    code = run(["analyze", "gains", "--controller", "pid", "--set", "depth_kd=nan", "--set", "pitch_kp=0.2",
                "--json"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 1 and payload["ok"] is False and payload["gains"] is None
    assert payload["errors"] == ["depth_kd: must be a finite number, got nan"]


def test_analyze_gains_human(capsys):
    assert run(["analyze", "gains", "--controller", "nasf"]) == 0
    out = capsys.readouterr().out
    assert "ACCEPTED" in out and "warning: NASF pitch" in out


@pytest.mark.parametrize(("text", "expected"), [
    ("depth_kp=4", ("depth_kp", 4)), ("x=1e3", ("x", 1000.0)), ("x=-0.5", ("x", -0.5)),
    ("anti_windup=false", ("anti_windup", False)), ("adaptation=gradient", ("adaptation", "gradient")),
    ("adapt=[true,false]", ("adapt", [True, False])),
])
def test_parse_assignment(text, expected):
    assert cli.parse_assignment(text) == expected


def test_parse_assignment_non_finite_and_malformed():
    assert math.isnan(cli.parse_assignment("k=nan")[1]) and cli.parse_assignment("k=inf")[1] == INF
    with pytest.raises(UserError, match="KEY=VALUE"):
        cli.parse_assignment("depth_kp")


def test_l1_condition_current_design(capsys):
    code = run(["analyze", "l1-condition", "--design", "current", "--json"])
    payload = json.loads(capsys.readouterr().out)
    assert code == 1 and payload["design"] == "current" and payload["satisfied"] is False
    assert payload["g_l1_norm"] > payload["bound"] > 0


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the overflow is the point: 1 / 5e-324
def test_a_vanishing_design_mass_is_refused_not_a_crash():
    from acrov_core.analysis.validation import validate_gain_change
    from acrov_core.controllers.registry import make_controller

    verdict = validate_gain_change(make_controller("l1"), {"mz_kg": 5e-324})
    assert not verdict.ok and any("not finite" in e for e in verdict.errors)
