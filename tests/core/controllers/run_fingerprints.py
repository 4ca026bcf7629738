"""Fingerprints of whole closed-loop runs: every controller on every plant, as sha256 of their floats.

``python tests/core/controllers/run_fingerprints.py`` wrote ``data/run_fingerprints.json`` with the
controllers as they were before they became kernels (issue 35); ``test_kernel_identity.py`` checks
that the kernels, compiled and interpreted, still give these very floats.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from acrov_core.controllers.registry import BUILT_IN
from acrov_core.controllers.registry import make_controller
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


if __name__ == "__main__":
    RECORDED.write_text(json.dumps(all_fingerprints(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {RECORDED}", file=sys.stderr)
