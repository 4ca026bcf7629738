"""The controllers as kernels give the floats they gave before they were kernels, compiled or not.

``data/run_fingerprints.json`` holds sha256 of every array of whole runs recorded with the
controllers as they were before issue 35 (``run_fingerprints.py``): every controller on App. E's
plant, the pool's and the BlueROV2 Heavy, gain variants that take the other branches, and a
bumpless switch with a gain edit. Each is run here with the kernels interpreted and compiled.
"""

from __future__ import annotations

import json

import pytest

from acrov_core.controllers.registry import BUILT_IN, make_controller

from run_fingerprints import CASES, RECORDED, VARIANTS, fingerprint, switched_fingerprint

RUNS = json.loads(RECORDED.read_text())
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
    from acrov_core.experiments.runner import build_simulation

    compiled, _ = build_simulation("nominal", "l1", engine="compiled")
    reference, _ = build_simulation("nominal", "l1", engine="python")
    assert compiled.controller.kernels_compiled and not reference.controller.kernels_compiled
    ctrl = make_controller("pid")
    ctrl.use_compiled_kernels()
    assert ctrl.kernels_compiled
    ctrl.use_compiled_kernels(False)
    assert not ctrl.kernels_compiled
