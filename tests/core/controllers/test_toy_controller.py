"""A controller is one class that describes itself: a toy P controller, registered here and nowhere else.

Registering the class is the only edit: it then appears in the registry, in ``acrov
compare``'s default grid with its colour and estimates, and in the gain validator, which
checks its edits against its own linearisation (or warns on every edit when it has none).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path
from typing import ClassVar, Iterator

import pytest
from pydantic import BaseModel, ConfigDict, Field

from acrov_core.cli import analyze as cli
from acrov_core.analysis.validation import no_check_warning, validate_gain_change
from acrov_core.experiments.compare import DEFAULT_CONTROLLERS, estimate_panels, plot_comparison, run_grid
from acrov_core.controllers.base import Controller, Estimate
from acrov_core.controllers.pid import PIDController, PIDLinearisation, PIDLoop
from acrov_core.controllers.registry import (
    BUILT_IN,
    controller_class,
    controller_names,
    make_controller,
    register,
    unregister,
)
from acrov_core.errors import UserError
from acrov_core.signals import Reference, SensorSample, Wrench


class ToyPGains(BaseModel):
    """A proportional law per axis."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    depth_kp: float = Field(8.0, ge=0, le=1e4, allow_inf_nan=False, description="Depth proportional gain [N/m]")
    pitch_kp: float = Field(0.2, ge=0, le=1e3, allow_inf_nan=False, description="Pitch proportional gain [N m/rad]")


class ToyP(Controller[ToyPGains]):
    """u = Kp (r - y) per axis: no integrator, no filter, no state but the last error."""

    name: ClassVar[str] = "toy_p"
    Gains = ToyPGains
    description = "Toy proportional controller (tests)"
    colour = "tab:cyan"
    estimates = (Estimate("toy_depth_error_m", "depth error", "cm", scale=100.0),)

    def reset(self) -> None:
        self.error_m = 0.0

    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None:
        self.reset()

    def step(self, sample: SensorSample, reference: Reference) -> Wrench:
        self.error_m = reference.depth_m - sample.depth_m
        return Wrench(self.gains.depth_kp * self.error_m,
                      self.gains.pitch_kp * (reference.pitch_rad - sample.pitch_rad))

    def internal_state(self) -> dict[str, float]:
        return {"toy_depth_error_m": self.error_m}

    @classmethod
    def linearisation(cls, gains: ToyPGains) -> PIDLinearisation:
        return PIDLinearisation(
            depth=PIDLoop(gains.depth_kp, 0.0, 0.0, 0.0, ("depth_kp", "integral gain", "derivative gain")),
            pitch=PIDLoop(gains.pitch_kp, 0.0, 0.0, 0.0, ("pitch_kp", "integral gain", "derivative gain")),
        )


class ToyUnchecked(ToyP):
    """The same law without a linearisation: the validator has nothing to check it with."""

    name: ClassVar[str] = "toy_unchecked"

    @classmethod
    def linearisation(cls, gains: ToyPGains) -> None:  # type: ignore[override]
        return None


@pytest.fixture
def toy() -> Iterator[type[ToyP]]:
    register(ToyP)
    yield ToyP
    unregister(ToyP.name)


@pytest.fixture
def unchecked() -> Iterator[type[ToyUnchecked]]:
    register(ToyUnchecked)
    yield ToyUnchecked
    unregister(ToyUnchecked.name)


@pytest.fixture
def short_scenario(tmp_path: Path) -> Path:
    """The thesis' profile for 3 s: enough for every controller to produce its time series."""
    path = tmp_path / "short.toml"
    path.write_text('description = "3 s of the thesis profile"\nduration_s = 3.0\nseed = 1\n\n'
                    '[trajectory]\nkind = "thesis"\n')
    return path


# --------------------------------------------------------------------------------------
# Registry
# --------------------------------------------------------------------------------------
def test_registry_lists_the_six_in_order():
    assert controller_names() == ["pid", "nasf", "l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat"]
    assert tuple(controller_class(n) for n in controller_names()) == BUILT_IN


def test_registered_toy_is_a_controller_by_name(toy):
    assert controller_names()[-1] == "toy_p"
    ctrl = make_controller("toy_p", {"depth_kp": 5.0})
    assert isinstance(ctrl, ToyP) and ctrl.gains == ToyPGains(depth_kp=5.0)
    out = ctrl.step(SensorSample(0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), Reference.hold(0.4, 0.0))
    assert out.tau_z_n == pytest.approx(0.5)


def test_cleanup_leaves_the_built_ins(toy):
    unregister("toy_p")
    assert "toy_p" not in controller_names()
    with pytest.raises(UserError, match="unknown controller 'toy_p'"):
        make_controller("toy_p")
    register(ToyP)  # for the fixture's own cleanup


def test_register_refuses_a_taken_name_or_a_non_controller(toy):
    register(ToyP)  # the same class again: nothing changes
    assert controller_names().count("toy_p") == 1

    class Impostor(ToyP):
        name: ClassVar[str] = "pid"

    with pytest.raises(ValueError, match="'pid' is taken by acrov_core.controllers.pid.PIDController"):
        register(Impostor)
    with pytest.raises(TypeError, match="not a concrete Controller subclass"):
        register(ToyPGains)  # type: ignore[type-var]
    with pytest.raises(ValueError, match="built-in"):
        unregister("pid")
    assert controller_class("pid") is PIDController


def test_a_broken_controller_module_fails_the_registry_import(monkeypatch):
    # None in sys.modules makes the import raise ImportError, as a syntax or import error would.
    monkeypatch.setitem(sys.modules, "acrov_core.controllers.nasf", None)
    monkeypatch.delitem(sys.modules, "acrov_core.controllers.registry")
    with pytest.raises(ImportError, match="acrov_core.controllers.nasf"):
        importlib.import_module("acrov_core.controllers.registry")


# --------------------------------------------------------------------------------------
# acrov compare
# --------------------------------------------------------------------------------------
def test_toy_runs_in_the_default_comparison_with_its_colour_and_estimates(toy, short_scenario, tmp_path):
    assert list(DEFAULT_CONTROLLERS) == [*(cls.name for cls in BUILT_IN), "toy_p"]
    runs = run_grid([str(short_scenario)], workers=1, progress=False)
    assert [r.controller for r in runs] == list(DEFAULT_CONTROLLERS)
    mine = runs[-1]
    assert mine.summary["controller"] == "toy_p" and mine.summary["duration_s"] == 3.0
    assert [(r.controller, e.key) for r, e in estimate_panels(runs) if r is mine] == [("toy_p", "toy_depth_error_m")]
    paths = plot_comparison(runs, tmp_path / "figures")
    assert [p.name for p in paths] == ["short-positions.png", "short-thrusters.png", "short-estimates.png"]


# --------------------------------------------------------------------------------------
# The gain validator
# --------------------------------------------------------------------------------------
def test_toy_edits_are_checked_against_its_linearisation(toy):
    ctrl = make_controller("toy_p")
    fine = validate_gain_change(ctrl, {"depth_kp": 40.0})
    assert fine.ok and fine.errors == []
    assert fine.warnings == ["integral gain = 0: the floatability (1.2 N) leaves a steady depth error of 3 cm"]
    assert fine.details["depth_margins"]["closed_loop_stable"] and "depth_authority" not in fine.details
    unstable = validate_gain_change(ctrl, {"depth_kp": 100.0})
    assert not unstable.ok and unstable.errors == ["depth loop is unstable (closed-loop pole outside the unit circle)"]
    thin = validate_gain_change(ctrl, {"pitch_kp": 1.0})
    assert thin.ok and "pitch gain margin 4.2 dB is 1.8 dB below the 6 dB floor" in thin.warnings
    zero = validate_gain_change(ctrl, {"depth_kp": 0.0})
    assert not zero.ok and zero.errors[0].startswith("depth_kp and integral gain are both 0: nothing holds the depth")


def test_toy_in_the_analysis_cli(toy, capsys):
    parser = argparse.ArgumentParser(prog="acrov")
    cli.add_subparsers(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["analyze", "gains", "--controller", "toy_p", "--set", "depth_kp=100"])
    assert args.func(args) == 1
    assert "error:   depth loop is unstable" in capsys.readouterr().out


def test_toy_without_a_linearisation_is_warned_on_every_edit(unchecked):
    ctrl = make_controller("toy_unchecked")
    expected = ("no stability check exists for controller 'toy_unchecked': its gains are not checked against "
                "the margins")
    assert no_check_warning("toy_unchecked") == expected
    for change in ({}, {"depth_kp": 100.0}, {"pitch_kp": 3.0}):  # even what the toy_p check refuses
        verdict = validate_gain_change(ctrl, change)
        assert verdict.ok and verdict.warnings == [expected] and verdict.details == {}
    refused = validate_gain_change(ctrl, {"depth_kp": -1.0})  # the values are still validated
    assert not refused.ok and refused.errors[0].startswith("depth_kp: input should be greater than or equal to 0")
