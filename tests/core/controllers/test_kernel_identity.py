"""The controllers as kernels give the floats they gave before they were kernels, compiled or not.

``data/run_fingerprints.json`` holds sha256 of every array of whole runs recorded with the
controllers as they were before issue 35 (``python tests/core/controllers/test_kernel_identity.py``
wrote it, on the tree before): every controller on App. E's plant, the pool's and the BlueROV2
Heavy, gain variants that take the other branches, and a bumpless switch with a gain edit. Each
is run here with the kernels interpreted and compiled.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from acrov_core.controllers.base import Controller
from acrov_core.controllers.registry import BUILT_IN, make_controller
from acrov_core.experiments.runner import build_simulation
from acrov_core.experiments.scenarios import load_scenario

RECORDED = Path(__file__).with_name("data") / "run_fingerprints.json"
#: (plant, scenario): one with impacts per plant (dives, a pitched segment, saturating pulses).
CASES = (("appendix-e", "impacts"), ("pool", "impacts"), ("bluerov2-heavy", "bluerov2-impacts"))
DURATION_S = 120.0
#: Gains that take the other branches (on App. E's plant).
VARIANTS = (("l1", {"adaptation": "gradient"}), ("l1", {"depth_priority": False}),
            ("pid", {"depth_derivative": "difference", "anti_windup": False}),
            ("nasf", {"adapt": [True] * 6}), ("l1_ext_sat", {"depth_priority": False, "pitch_reserve": False}),
            ("l1_ext_np", {"np_alpha": 0.7, "np_delta_frac": 0.0}))


def fingerprint(scenario: str, plant: str, controller: str, *, engine: str = "auto",
                gains: dict[str, Any] | None = None, compiled: bool | None = None) -> dict[str, str]:
    """sha256 of each recorded array of the run (the true and measured columns, thrusts, internals).

    ``compiled``: run the controller's kernels compiled (True) or interpreted (False) whatever
    the plant's engine; None: as the simulation chooses.
    """
    sc = load_scenario(scenario, plant=None if plant == "appendix-e" else plant)
    sim, _ = build_simulation(sc, controller, gains=gains, engine=engine)  # type: ignore[arg-type]
    if compiled is not None:
        _use_kernels(sim.controller, compiled)
    return series_fingerprint(sim.run(DURATION_S))


def _use_kernels(controller: Any, compiled: bool) -> None:
    use = getattr(controller, "use_compiled_kernels", None)
    if use is not None:
        use(compiled)


def switched_fingerprint(controller: str, *, engine: str = "auto", compiled: bool | None = None) -> dict[str, str]:
    """PID for 20 s, then ``controller`` engaged bumplessly, a gain edit at 40 s, to 60 s (App. E, impacts)."""
    sim, _ = build_simulation("impacts", "pid", engine=engine)  # type: ignore[arg-type]
    if compiled is not None:
        _use_kernels(sim.controller, compiled)
    for _ in range(200):
        sim.step()
    ctrl = make_controller(controller, context=sim.config.controller_context())
    sim.set_controller(ctrl)
    if compiled is not None:
        _use_kernels(ctrl, compiled)
    for _ in range(200):
        sim.step()
    field = {"pid": "depth_kp", "nasf": "depth_kp"}.get(controller, "depth_km_p")
    ctrl.set_gains({field: 1.5 * float(getattr(ctrl.gains, field))})
    for _ in range(200):
        sim.step()
    return series_fingerprint(sim.timeseries())


def series_fingerprint(ts: Any) -> dict[str, str]:
    """sha256 of each array of a :class:`~acrov_core.recording.timeseries.TimeSeries`."""
    out: dict[str, str] = {}
    for name, value in sorted(vars(ts).items()):
        if isinstance(value, np.ndarray):
            out[name] = hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()
    for name, value in sorted(ts.internals.items()):
        out[f"internals.{name}"] = hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()
    return out


def all_fingerprints(**kwargs: Any) -> dict[str, dict[str, str]]:
    out = {f"{plant}/{cls.name}": fingerprint(scenario, plant, cls.name, **kwargs)
           for plant, scenario in CASES for cls in BUILT_IN}
    for name, gains in VARIANTS:
        out[f"variant/{name}/{json.dumps(gains, sort_keys=True)}"] = fingerprint("impacts", "appendix-e", name,
                                                                                  gains=gains, **kwargs)
    for cls in BUILT_IN:
        out[f"switched/{cls.name}"] = switched_fingerprint(cls.name, **kwargs)
    return out



RUNS = json.loads(RECORDED.read_text()) if RECORDED.exists() else {}

KERNELS = [pytest.param(False, id="interpreted"), pytest.param(True, id="compiled")]


@pytest.mark.parametrize("compiled", KERNELS)
@pytest.mark.parametrize("controller", [cls.name for cls in BUILT_IN])
@pytest.mark.parametrize("plant,scenario", CASES)
def test_every_controller_on_every_plant_is_the_recorded_run_bit_for_bit(plant, scenario, controller, compiled):
    assert fingerprint(scenario, plant, controller, compiled=compiled) == RUNS[f"{plant}/{controller}"]


@pytest.mark.parametrize("compiled", KERNELS)
@pytest.mark.parametrize("controller,gains", VARIANTS, ids=[f"{c}-{'-'.join(g)}" for c, g in VARIANTS])
def test_the_other_branches_are_the_recorded_runs_bit_for_bit(controller, gains, compiled):
    got = fingerprint("impacts", "appendix-e", controller, gains=gains, compiled=compiled)
    assert got == RUNS[f"variant/{controller}/{json.dumps(gains, sort_keys=True)}"]


@pytest.mark.parametrize("compiled", KERNELS)
@pytest.mark.parametrize("controller", [cls.name for cls in BUILT_IN])
def test_a_bumpless_switch_and_a_gain_edit_are_the_recorded_run_bit_for_bit(controller, compiled):
    assert switched_fingerprint(controller, compiled=compiled) == RUNS[f"switched/{controller}"]


def test_the_compiled_engine_compiles_the_kernels_and_the_reference_engine_does_not():
    compiled, _ = build_simulation("nominal", "l1", engine="compiled")
    reference, _ = build_simulation("nominal", "l1", engine="python")
    assert isinstance(compiled.controller, Controller) and isinstance(reference.controller, Controller)
    assert compiled.controller.kernels_compiled and not reference.controller.kernels_compiled
    ctrl = make_controller("pid")
    ctrl.use_compiled_kernels()
    assert ctrl.kernels_compiled
    ctrl.use_compiled_kernels(False)
    assert not ctrl.kernels_compiled


if __name__ == "__main__":
    RECORDED.write_text(json.dumps(all_fingerprints(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {RECORDED}", file=sys.stderr)
