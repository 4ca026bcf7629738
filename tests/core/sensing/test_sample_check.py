"""The packet check and the injected sensor faults: what the controller gets, and the verdict."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest

from acrov_core.sensing.sample_check import SampleCheck, SampleReason
from acrov_core.sensing.sensor_faults import (
    RANGE_DEPTH_M,
    RANGE_PITCH_RAD,
    SensorFault,
    SensorFaultKind,
    SensorFaults,
)
from acrov_core.signals import SensorSample

PERIOD_S = 0.1


def packet(t_s: float, depth_m: float = 0.3, pitch_rad: float = 0.01, **flags: bool) -> SensorSample:
    # A small ripple: a real sensor never repeats its depth for long.
    ripple = 0.001 * ((round(t_s / PERIOD_S)) % 3)
    return SensorSample(t_s, depth_m + ripple, 0.0, pitch_rad, 0.0, 0.0, 0.0, 0.0, 0.0, **flags)


def check() -> SampleCheck:
    return SampleCheck(depth_limits_m=(-0.5, 2.5), max_depth_rate_mps=1.0, stuck_s=2.0)


def feed(c: SampleCheck, packets: list[SensorSample | None], t0: float = 0.0) -> list[SensorSample]:
    return [c.admit(p, t0 + i * PERIOD_S) for i, p in enumerate(packets)]


def test_good_packets_pass_unchanged() -> None:
    c = check()
    packets = [packet(i * PERIOD_S) for i in range(50)]
    assert feed(c, list(packets)) == packets
    assert c.status.ok and c.status.reasons == () and c.status.since_good_s == 0.0


@pytest.mark.parametrize(("bad", "reason"), [
    (dict(depth_m=math.nan), SampleReason.depth_nonfinite),
    (dict(depth_m=RANGE_DEPTH_M), SampleReason.depth_out_of_range),
    (dict(depth_m=1.5), SampleReason.depth_jump),  # 1.2 m in 0.1 s
    (dict(depth_fault=True), SampleReason.depth_fault),
])
def test_a_bad_depth_is_replaced_by_the_last_good_one_and_the_attitude_goes_on(bad: dict[str, Any], reason: str) -> None:
    c = check()
    feed(c, [packet(i * PERIOD_S) for i in range(10)])
    last_good = packet(0.9).depth_m
    raw = dataclasses.replace(packet(1.0, pitch_rad=0.05), **bad)
    out = c.admit(raw, 1.0)
    assert out.valid and out.depth_m == last_good and out.depth_rate_mps == 0.0
    assert out.pitch_rad == 0.05  # the IMU's part still reaches the controller
    assert not c.status.depth_ok and c.status.attitude_ok and c.status.received
    assert c.status.reasons == (reason,)
    assert c.status.since_depth_good_s == pytest.approx(0.1)
    assert c.status.since_good_s == 0.0  # the packet still came: the link is fine


def test_a_lost_packet_holds_the_last_good_values_invalid_and_ages() -> None:
    c = check()
    feed(c, [packet(i * PERIOD_S) for i in range(10)])
    held = feed(c, [None] * 6, t0=1.0)
    assert all(not h.valid and h.depth_m == packet(0.9).depth_m for h in held)
    assert [h.t_s for h in held] == pytest.approx([1.0 + 0.1 * i for i in range(6)])
    assert not c.status.received and c.status.reasons == (SampleReason.missing,)
    assert c.status.since_good_s == pytest.approx(0.6)
    assert c.admit(packet(1.6), 1.6).valid and c.status.since_good_s == 0.0


def test_a_frozen_depth_is_stuck_after_stuck_s_not_before() -> None:
    c = check()
    frozen = [SensorSample(i * PERIOD_S, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) for i in range(30)]
    verdicts = []
    for p in frozen:
        c.admit(p, p.t_s)
        verdicts.append(c.status.depth_ok)
    first_bad = verdicts.index(False)
    assert first_bad * PERIOD_S == pytest.approx(2.0)
    assert not any(verdicts[first_bad:]) and all(verdicts[:first_bad])
    assert c.status.reasons == (SampleReason.depth_stuck,)


def test_no_stuck_check_when_asked_for_none() -> None:
    c = SampleCheck(depth_limits_m=(-0.5, 2.5), stuck_s=None)
    for i in range(100):
        c.admit(SensorSample(i * PERIOD_S, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), i * PERIOD_S)
    assert c.status.ok


def test_a_nonfinite_attitude_makes_the_whole_packet_unusable() -> None:
    c = check()
    feed(c, [packet(i * PERIOD_S) for i in range(5)])
    out = c.admit(dataclasses.replace(packet(0.5), pitch_rad=math.inf), 0.5)
    assert not out.valid and out.pitch_rad == packet(0.4).pitch_rad
    assert not c.status.attitude_ok and c.status.reasons == (SampleReason.attitude_nonfinite,)


def test_a_dropped_packet_passes_as_sent_and_counts_as_missing() -> None:
    c = check()
    dropped = dataclasses.replace(packet(0.0), valid=False, depth_rate_mps=0.02)
    assert c.admit(dropped, 0.0) is dropped
    assert c.status.reasons == (SampleReason.missing,)


@pytest.mark.parametrize("kind", list(SensorFaultKind))
def test_each_fault_does_what_its_name_says_for_its_duration_only(kind: SensorFaultKind) -> None:
    faults = SensorFaults()
    faults.add(SensorFault(kind, start_t_s=1.0, duration_s=0.5))
    before, during, after = packet(0.9), packet(1.2, pitch_rad=0.07), packet(1.5)
    assert faults.apply(before) == before
    out = faults.apply(during)
    if kind is SensorFaultKind.link_cut:
        assert out is None
    else:
        assert out is not None
        expected = {
            SensorFaultKind.sensor_range: dataclasses.replace(during, depth_m=RANGE_DEPTH_M, pitch_rad=RANGE_PITCH_RAD),
            SensorFaultKind.depth_fault: dataclasses.replace(during, depth_fault=True),
            SensorFaultKind.leak: dataclasses.replace(during, leak=True),
        }.get(kind)
        if kind is SensorFaultKind.sensor_nan:
            assert all(math.isnan(v) for v in (out.depth_m, out.roll_rad, out.pitch_rad, out.yaw_rad,
                                                out.roll_rate_radps, out.pitch_rate_radps, out.yaw_rate_radps))
        elif kind is SensorFaultKind.sensor_stuck:
            # The packet at the fault's start repeats (its stamp advances).
            assert out.pitch_rad == during.pitch_rad and out.t_s == during.t_s
            later = faults.apply(packet(1.3, depth_m=0.4, pitch_rad=0.02))
            assert later is not None and later.depth_m == during.depth_m and later.pitch_rad == 0.07
        else:
            assert out == expected
    assert faults.apply(after) == after
    assert faults.faults == ()  # a finished fault is forgotten


def test_a_fault_without_duration_lasts_until_cleared() -> None:
    faults = SensorFaults()
    faults.add(SensorFault(SensorFaultKind.link_cut, start_t_s=0.0))
    assert faults.apply(packet(1e5)) is None
    assert faults.active(1e5) == {SensorFaultKind.link_cut}
    faults.clear()
    assert faults.apply(packet(1e5)) == packet(1e5)
