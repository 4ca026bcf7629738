"""The bounded-rate setpoint shaper."""

from hypothesis import given, settings
from hypothesis import strategies as st

from acrov_server.control.shaping import Shaper


@settings(max_examples=50, deadline=None)
@given(start=st.floats(-1, 1), target=st.floats(-1, 1))
def test_reaches_the_target_within_rate_and_acceleration_bounds(start, target):
    s = Shaper(vmax=0.1, amax=0.1, snap=0.002)
    s.reset(start)
    s.target = target
    dt = 0.1
    prev_v = 0.0
    for _ in range(1000):
        pos, v, a = s.step(dt)
        assert abs(v) <= 0.1 + 1e-12
        assert abs(v - prev_v) <= 0.1 * dt + 1e-12 or s.settled
        prev_v = v
        if s.settled:
            break
    assert s.settled and s.pos == target
    # never beyond the target by more than the snap distance
    assert min(start, target) - 0.002 <= pos <= max(start, target) + 0.002


def test_rate_override_bounds_the_ascent():
    s = Shaper(vmax=0.1, amax=1.0, snap=0.002)
    s.reset(0.8)
    s.target = 0.0
    rates = [s.step(0.1, vmax=0.05)[1] for _ in range(40)]
    assert min(rates) >= -0.05 - 1e-12 and min(rates) < -0.049
