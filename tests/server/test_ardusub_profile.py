"""The thesis profile scaled to the BlueROV2, flown through the ArduSub backend and on the plain simulator.

In process and in compressed time, without a missed sample (:mod:`acrov_server.ardusub_profile`):
settling time and steady-state RMSE of the sensor's depth within 20 % of the simulator's. One
controller here (the test budget); every controller: ``benchmarks/ardusub_profiles.py --in-process``
(docs/ardusub.md, "Measured"). The served path in real time (``acrov serve`` against ``acrov
emulate``, the paced loop, the recordings) is the same benchmark without ``--in-process``.
"""

from __future__ import annotations

import pytest

from acrov_server.ardusub_profile import fly_on_simulator, fly_through_ardusub


@pytest.mark.parametrize("controller", ["pid"])
def test_the_profile_flies_through_ardusub_as_on_the_simulator(controller: str) -> None:
    (sub, stale), sim = fly_through_ardusub(controller, seconds=60.0, time_scale=4.0), fly_on_simulator(controller)
    print(f"{controller}: through ArduSub {sub} ({stale} periods without a sample); on the simulator {sim}")
    assert stale <= 2  # every period answered a sample of its own (the point of stepping after each ATTITUDE)
    assert sub["settling_time_s"] is not None and sim["settling_time_s"] is not None
    assert sub["settling_time_s"] == pytest.approx(sim["settling_time_s"], rel=0.2)
    assert sub["ss_rmse_m"] == pytest.approx(sim["ss_rmse_m"], rel=0.2)
