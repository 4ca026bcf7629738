"""The oscillation alert: raised while a driven axis limit-cycles, cleared by a controller switch."""

from pathlib import Path

from acrov_core.controllers.registry import make_controller
from acrov_server.web.runtime import Runtime

from .conftest import settings_for


def fly(vehicle, seconds: float) -> set[str]:
    """Tick the vehicle (no wall clock involved); the alert codes that were ever active."""
    seen: set[str] = set()
    end = vehicle.t_s + seconds
    while vehicle.t_s < end:
        vehicle.tick()
        seen |= {a["code"] for a in vehicle.alerts.active()}
    return seen


def start(tmp_path: Path, scenario: str, controller: str):
    runtime = Runtime(settings_for(tmp_path, record=False, scenario=scenario))
    vehicle = runtime.supervisor
    stored = runtime.store.get("scenario")
    assert stored is not None
    plan = stored.prepare()
    vehicle.reset(seed=1, controller=make_controller(controller, context=runtime.config.controller_context()),
                  plan=plan, default_gains=True, recorder_factory=lambda v: None)
    return vehicle


def test_a_limit_cycle_raises_the_alert_and_a_switch_clears_it(tmp_path: Path):
    vehicle = start(tmp_path, "light-damping", "l1_ext_pid")
    assert "oscillation" in fly(vehicle, 40.0)
    alert = vehicle.alerts.get("oscillation")
    assert alert is not None and "l1_ext_pid" in alert.message and "depth" in alert.message
    vehicle.switch_controller(make_controller("pid", context=vehicle.bank.context))
    assert not vehicle.alerts.is_active("oscillation")
    assert "oscillation" not in fly(vehicle, 40.0)


def test_the_thesis_profile_flown_well_raises_no_oscillation_alert(tmp_path: Path):
    vehicle = start(tmp_path, "nominal", "l1_ext_sat")
    assert "oscillation" not in fly(vehicle, 180.0)
