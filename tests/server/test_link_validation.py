"""Per-packet validation of the sensor line and the hardware backend's period, without processes."""

from __future__ import annotations

import math
import os
import socket
from dataclasses import replace

import pytest

from acrov_core.sensing import link_codec as lc
from acrov_core.controllers.registry import make_controller
from acrov_core.sensing.link_codec import SensorFlags, SensorPacket
from acrov_core.experiments.scenarios import load_scenario
from acrov_core.signals import Reference, Wrench
from acrov_server.backends.hardware import HardwareBackend, ThrustLink, parse_udp_url
from acrov_server.backends.link import Fault, LinkLimits, Reject, SensorLink, SensorValidator
from acrov_core.errors import UserError


def packet(seq: int, t_s: float | None = None, depth_m: float = 0.3, pitch_rad: float = 0.01,
           flags: SensorFlags = SensorFlags(0)) -> SensorPacket:
    return SensorPacket(seq=seq, vehicle_time_s=seq * 0.1 if t_s is None else t_s, depth_m=depth_m + seq * 1e-3,
                        roll_rad=0.0, pitch_rad=pitch_rad, yaw_rad=0.1, roll_rate_radps=0.0,
                        pitch_rate_radps=0.001 * (seq % 7), yaw_rate_radps=0.0, flags=flags)


def test_sequence_gaps_duplicates_reorders_and_restarts() -> None:
    v = SensorValidator()
    verdicts = [v.check(0.0, packet(s)) for s in (10, 11, 13, 12, 13, 14)]
    assert [r.reject for r in verdicts] == [None, None, None, Reject.reordered, Reject.duplicate, None]
    assert verdicts[2].lost_before == 1 and verdicts[3].lost_before == -1
    assert (v.counts["lost"], v.counts["reordered"], v.counts["duplicates"], v.counts["accepted"]) == (0, 1, 1, 4)
    assert v.check(0.0, packet(20)).lost_before == 5 and v.counts["lost"] == 5
    # across the wrap of the 16-bit sequence number
    w = SensorValidator()
    assert [w.check(0.0, packet(s, t_s=1.0 + i)).reject for i, s in enumerate((65534, 65535, 0, 1))] == [None] * 4
    assert w.counts["lost"] == 0
    # the board restarted: its boot bit, or a jump far back
    assert v.check(0.0, packet(3, flags=SensorFlags.BOOT)).reject is None and v.counts["restarts"] == 1
    assert v.check(0.0, packet(4)).lost_before == 0


def test_values_and_flags_become_faults() -> None:
    v = SensorValidator(LinkLimits(depth_max_m=10.0))
    nan = v.check(0.0, replace(packet(1), depth_m=math.nan, pitch_rate_radps=math.nan))
    assert nan.accepted and not nan.good and {Fault.depth_nan, Fault.imu_nan} <= nan.faults
    assert not nan.depth_ok and not nan.attitude_ok
    far = v.check(0.0, replace(packet(2), depth_m=150.0, pitch_rad=2.0))
    assert {Fault.depth_range, Fault.imu_range} <= far.faults
    flagged = v.check(0.0, packet(3, flags=SensorFlags.PRESSURE_FAULT | SensorFlags.LEAK))
    assert flagged.faults == {Fault.depth_flag, Fault.leak} and not flagged.depth_ok and flagged.attitude_ok
    leak_only = v.check(0.0, packet(4, flags=SensorFlags.LEAK))
    assert leak_only.good  # a leak is the leak failsafe's business: the values are fine
    assert v.counts["good"] == 1 and v.faults["leak"] == 2


def test_a_stuck_sensor_after_stuck_s_of_vehicle_time() -> None:
    v = SensorValidator(LinkLimits(stuck_s=1.0))
    frozen = packet(0)
    out = [v.check(0.0, replace(frozen, seq=s, vehicle_time_s=s * 0.1)) for s in range(15)]
    assert all(Fault.depth_stuck not in r.faults for r in out[:10])
    assert all({Fault.depth_stuck, Fault.imu_stuck} <= r.faults for r in out[10:])
    assert v.stuck_s == pytest.approx(1.4)
    moving = v.check(0.0, packet(15))
    assert Fault.depth_stuck not in moving.faults and v.stuck_s == 0.0


class _NoPort:
    in_waiting = 0

    def read(self, size: int = 1) -> bytes:
        return b""

    def reset_input_buffer(self) -> None:
        pass

    def close(self) -> None:
        pass


def test_the_link_keeps_the_newest_sample_and_counts_resyncs() -> None:
    link = SensorLink(lambda: _NoPort())
    frames = b"".join(lc.frame_sensor(packet(s)) for s in (1, 2))
    link.feed(frames[:7], 1.0)  # a partial frame: nothing yet
    assert link.take() is None
    link.feed(frames[7:], 2.0)
    newest = link.take()
    assert newest is not None and newest.packet is not None and newest.packet.seq == 2 and newest.arrival_s == 2.0
    assert link.superseded == 1 and link.take() is None  # taken once
    link.feed(b"\x13\x37garbage\x00" + lc.frame_sensor(packet(3)), 3.0)
    stats = link.stats(3.5)
    assert stats["framing_errors"] + stats["crc_errors"] == 1 and stats["resyncs"] == 1
    assert stats["last_accepted_age_s"] == pytest.approx(0.5) and stats["last_seq"] == 3
    results = link.drain()
    assert [r.reject for r in results] == [None, None, Reject.cobs, None]
    assert link.drain() == ()
    link.close()


@pytest.mark.parametrize("url", ["tcp://1.2.3.4:5", "udp://host", "udp://:5005", "udp://h:0", "udp://h:99999",
                                 "udp://h:5/x", "h:5005", ""])
def test_malformed_thruster_urls(url: str) -> None:
    with pytest.raises(UserError, match="expected udp://HOST:PORT"):
        parse_udp_url(url)


def test_parse_udp_url() -> None:
    assert parse_udp_url("udp://192.168.0.20:5005") == ("192.168.0.20", 5005)
    assert parse_udp_url("udp://[::1]:7") == ("::1", 7)


def test_one_period_on_the_backend_sends_one_datagram_from_the_newest_sample() -> None:
    """The sample -> controller -> allocation of the simulator, one datagram out, nothing waited for."""
    config = load_scenario("nominal").config()
    power_stage = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    power_stage.bind(("127.0.0.1", 0))
    power_stage.settimeout(2.0)
    link = SensorLink(lambda: _NoPort())
    controller = make_controller("pid", {}, context=config.controller_context())
    backend = HardwareBackend(config, controller, sensors=link,
                              thrusters=ThrustLink("127.0.0.1", power_stage.getsockname()[1]), ttl_s=0.5)
    try:
        backend.set_output(armed=True, estop=False)
        empty = backend.step(reference=Reference.hold(0.4, 0.0), manual=None, horizontal=(0.0, 0.0, 0.0))
        assert not empty.sample.valid and backend.link.stale_periods == 1
        link.feed(lc.frame_sensor(packet(5)) + lc.frame_sensor(packet(6)), backend.clock())
        frame = backend.step(reference=Reference.hold(0.4, 0.0), manual=None, horizontal=(0.0, 0.0, 0.0))
        assert frame.sample.valid and frame.sample.depth_m == pytest.approx(0.306) and frame.t_s == 0.1
        first = lc.decode_thrust(power_stage.recv(64))
        second = lc.decode_thrust(power_stage.recv(64))
        assert (first.seq, second.seq, second.sensor_seq, second.ttl_s) == (0, 1, 6, 0.5)
        assert second.flags == lc.ThrustFlags.ARMED
        assert second.thrust_n == pytest.approx(frame.allocation.thrust_n.tolist(), abs=1e-3)
        assert backend.link.superseded == 1 and backend.link.fresh and len(backend.latencies_ms()) == 1
        backend.set_output(armed=False, estop=True)
        backend.step(reference=None, manual=Wrench(0.0, 0.0), horizontal=(0.0, 0.0, 0.0))
        off = lc.decode_thrust(power_stage.recv(64))
        assert off.flags == lc.ThrustFlags.ESTOP and off.thrust_n == (0.0,) * 6
    finally:
        backend.close()
        power_stage.close()
    assert not link._thread.is_alive()


def test_cli_rejects_bad_hardware_flags_on_one_line(capsys: pytest.CaptureFixture[str], tmp_path, monkeypatch) -> None:
    from acrov_server.cli import main

    monkeypatch.chdir(tmp_path)
    master, slave = os.openpty()
    pts = os.ttyname(slave)
    cases = [
        (["serve", "--backend", "hardware"], "--backend hardware needs --serial DEV and --thrusters udp://HOST:PORT"),
        (["serve", "--backend", "hardware", "--serial", pts], "needs --thrusters udp://HOST:PORT"),
        (["serve", "--serial", pts], "--serial and --thrusters are for --backend hardware"),
        (["serve", "--backend", "hardware", "--serial", str(tmp_path / "ttyUSB9"), "--thrusters", "udp://127.0.0.1:9"],
         "no such device"),
        (["serve", "--backend", "hardware", "--serial", pts, "--thrusters", "tcp://127.0.0.1:9"],
         "expected udp://HOST:PORT"),
        (["serve", "--backend", "hardware", "--serial", pts, "--thrusters", "udp://127.0.0.1:9", "--baud", "fast"],
         "--baud"),
        (["emulate", "--time-scale", "0"], "--time-scale"),
        (["emulate", "--thrust-port", "70000"], "--thrust-port"),
    ]
    try:
        for argv, expected in cases:
            code = _exit_code(main, argv)
            err = capsys.readouterr().err
            assert code == 2, (argv, err)
            assert expected in err and len(err.strip().splitlines()) == 1, (argv, err)
    finally:
        os.close(master)
        os.close(slave)


def _exit_code(main, argv: list[str]) -> int:
    try:
        return int(main(argv))
    except SystemExit as exc:  # argparse's usage errors
        return int(exc.code or 0)
