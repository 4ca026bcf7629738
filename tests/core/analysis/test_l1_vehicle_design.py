"""The L1 family's design rules carried to another vehicle (acrov_core/analysis/l1_vehicle_design.py)."""

import pytest

from acrov_core.analysis.l1_vehicle_design import (L1_FAMILY, candidate_gains, designed_l1_gains, flight_score,
                                                   scaled_l1_gains)
from acrov_core.analysis.validation import validate_gain_change
from acrov_core.controllers.registry import make_controller
from acrov_core.experiments.runner import run_scenario
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.controllers.registry import controller_class
from acrov_core.experiments.plant_files import load_plant
from acrov_core.experiments.scenarios import Scenario
from acrov_core.plant.vehicle import VehicleParams


@pytest.mark.parametrize("controller", L1_FAMILY)
def test_the_rules_give_back_the_defaults_on_the_vehicle_they_were_designed_on(controller):
    defaults = controller_class(controller).Gains().model_dump()
    changed = scaled_l1_gains(controller, VehicleParams())
    # App. E's Iy is 0.011714 kg m^2, the default's 0.0117: only that rounding (and its km_d echo) is left.
    assert set(changed) <= {"mtheta_kgm2", "pitch_km_d"}
    assert changed.get("mtheta_kgm2", defaults["mtheta_kgm2"]) == pytest.approx(defaults["mtheta_kgm2"], rel=2e-3)
    assert changed.get("pitch_km_d", 0.0) == pytest.approx(defaults["pitch_km_d"], abs=1e-4)


def test_the_bluerov2s_tables_are_the_designs_output_and_pass_the_validator():
    """The plant file's [gains.l1], [gains.l1_ext_np], [gains.l1_ext_sat] are designed_l1_gains' (not edited by hand)."""
    spec = load_plant("bluerov2-heavy")
    context = Scenario(name="b", plant="bluerov2-heavy").config().controller_context()
    for controller in ("l1", "l1_ext_np", "l1_ext_sat"):
        gains, fraction, verdict = designed_l1_gains(controller, context)
        assert spec.gains[controller] == gains, controller
        assert verdict.ok and not any("fixed-gain" in w for w in verdict.warnings), (controller, verdict.warnings)
        assert fraction < 1.0  # the depth rate gains cut below their scaled values


def test_a_controller_outside_the_family_is_refused():
    with pytest.raises(ValueError, match="the L1 design rules cover"):
        scaled_l1_gains("pid", VehicleParams())


def test_the_bluerov2s_l1_ext_pid_is_the_flown_design_where_the_rules_one_limit_cycles():
    """[gains.l1_ext_pid] is flown_l1_gains' choice (augmentation 0.2, rate 0.1): the rule's design, accepted by the
    validator, never settles in flight; this one is accepted, settles, and beats the carried-over defaults. (The
    search itself flies 32 runs, 8 s: its choice is checked here, its candidates one flight each.)"""
    scenario = load_scenario("bluerov2-nominal")
    context = scenario.config().controller_context()
    defaults = controller_class("l1_ext_pid").Gains().model_dump()

    def fly(gains: dict[str, float]):
        return run_scenario(scenario, "l1_ext_pid", gains={**defaults, **gains}, engine="auto").metrics

    base = fly({})
    ruled, _, verdict = designed_l1_gains("l1_ext_pid", context)
    assert verdict.ok and not any("fixed-gain" in w for w in verdict.warnings)  # the linear check passes it ...
    assert flight_score(fly(ruled), base) is None  # ... and it never settles in depth
    scaled = scaled_l1_gains("l1_ext_pid", context.vehicle)
    chosen = {k: v for k, v in candidate_gains(scaled, defaults, augmentation=0.2, rate=0.1).items() if v != defaults[k]}
    assert load_plant("bluerov2-heavy").gains["l1_ext_pid"] == chosen
    verdict = validate_gain_change(make_controller("l1_ext_pid", context=context), chosen)
    assert verdict.ok and not verdict.warnings
    flown = fly(chosen)
    score = flight_score(flown, base)
    assert score is not None and score < 2.0
    assert flown.depth.settling_time_s is not None and base.depth.settling_time_s is not None
    assert flown.depth.settling_time_s <= base.depth.settling_time_s
