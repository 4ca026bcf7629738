"""The thesis profile scaled to the BlueROV2, flown through the ArduSub backend and on the plain simulator.

In process, the emulated ArduSub in lock step with the backend's answers, without a missed sample
(:mod:`acrov_server.ardusub_profile`): for every controller, the settling time and steady-state
RMSE of the sensor's depth within 20 % of the same controller's on the simulator, with the same
scenario, seed (the same noise draws), start at rest and controller as made. What remains between
the two is ArduSub's path itself: the answer acting one plant step (10 ms) after its sample, and
the whole microseconds of the RC channels and PWMs near the T200's dead band
(``benchmarks/ardusub_gap_study.py``, docs/ardusub.md "Measured"). The served path in real time
(``acrov serve`` against ``acrov emulate``) is ``benchmarks/ardusub_profiles.py`` without
``--in-process``.
"""

from __future__ import annotations

import pytest

from acrov_server.ardusub_profile import fly_on_simulator, fly_through_ardusub

CONTROLLERS = ("pid", "nasf", "l1", "l1_ext_pid", "l1_ext_np", "l1_ext_sat")


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_profile_flies_through_ardusub_as_on_the_simulator(controller: str) -> None:
    (sub, stale), sim = fly_through_ardusub(controller, seconds=60.0), fly_on_simulator(controller)
    print(f"{controller}: through ArduSub {sub} ({stale} periods without a sample); on the simulator {sim}")
    assert stale <= 2  # every period answered a sample of its own (the point of the lock step)
    assert sub["settling_time_s"] is not None and sim["settling_time_s"] is not None
    assert sub["settling_time_s"] == pytest.approx(sim["settling_time_s"], rel=0.2)
    assert sub["ss_rmse_m"] == pytest.approx(sim["ss_rmse_m"], rel=0.2)
