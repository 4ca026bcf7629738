"""The hardware link's codec: the documented bytes, the CRC, COBS, resynchronisation, bit flips."""

from __future__ import annotations

import math
import random
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acrov_core.sensing import link_codec as lc
from acrov_core.sensing.link_codec import (
    DecodeError,
    FrameSplitter,
    LinkDecodeError,
    SensorFlags,
    SensorPacket,
    StatusFlags,
    StatusPacket,
    ThrustFlags,
    ThrustPacket,
)

DOC = Path(__file__).resolve().parents[3] / "docs" / "hardware-link.md"


def golden(name: str) -> bytes:
    """The hex block marked ``<!-- golden: name -->`` in docs/hardware-link.md."""
    match = re.search(rf"<!-- golden: {re.escape(name)} -->\s*```\s*\n(.*?)```", DOC.read_text(), re.S)
    assert match, f"no golden block {name!r} in {DOC}"
    return bytes.fromhex(match.group(1))


EXAMPLE_SENSOR = SensorPacket(seq=258, vehicle_time_s=12.3, depth_m=0.4012, roll_rad=0.0123, pitch_rad=-0.0456,
                              yaw_rad=1.5708, roll_rate_radps=0.01, pitch_rate_radps=-0.02, yaw_rate_radps=0.0,
                              flags=SensorFlags.LEAK)
EXAMPLE_FAULT = SensorPacket(seq=7, vehicle_time_s=0.7, depth_m=math.nan, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0,
                             roll_rate_radps=0.0, pitch_rate_radps=0.0, yaw_rate_radps=0.0,
                             flags=SensorFlags.PRESSURE_FAULT | SensorFlags.BOOT)
EXAMPLE_THRUST = ThrustPacket(seq=1000, sensor_seq=258, ttl_s=0.5, thrust_n=(0.0, 0.25, -0.25, 0.0, 1.1, -0.375),
                              flags=ThrustFlags.ARMED)
EXAMPLE_STATUS = StatusPacket(seq=77, thrust_seq=1000, applied_n=(0.0, 0.25, -0.25, 0.0, 1.1, -0.375),
                              flags=StatusFlags.ARMED, rx_errors=2)
EXAMPLE_WATCHDOG = StatusPacket(seq=78, thrust_seq=1000, applied_n=(0.0,) * 6, flags=StatusFlags.WATCHDOG_TRIPPED,
                                rx_errors=2)


# --- golden bytes: the document's examples, byte for byte ------------------------------------
def test_crc_check_value() -> None:
    assert lc.crc16_ccitt_false(b"123456789") == 0x29B1
    assert lc.crc16_ccitt_false(b"") == 0xFFFF


def test_sensor_packet_golden_bytes() -> None:
    assert lc.encode_sensor(EXAMPLE_SENSOR) == golden("sensor-packet")
    assert lc.frame_sensor(EXAMPLE_SENSOR) == golden("sensor-frame")
    assert lc.encode_sensor(EXAMPLE_FAULT) == golden("sensor-packet-fault")
    assert len(golden("sensor-packet")) == lc.SENSOR_PACKET_BYTES == 28


def test_sensor_golden_bytes_decode_to_the_documented_values() -> None:
    got = lc.decode_sensor_frame(golden("sensor-frame")[:-1])
    assert got.seq == 258 and got.vehicle_time_s == pytest.approx(12.3) and got.flags == SensorFlags.LEAK
    assert got.values() == pytest.approx(EXAMPLE_SENSOR.values(), abs=1e-9)
    fault = lc.decode_sensor(golden("sensor-packet-fault"))
    assert math.isnan(fault.depth_m) and fault.flags == SensorFlags.PRESSURE_FAULT | SensorFlags.BOOT


def test_thrust_and_status_golden_bytes() -> None:
    assert lc.encode_thrust(EXAMPLE_THRUST) == golden("thrust-packet")
    assert lc.encode_status(EXAMPLE_STATUS) == golden("status-packet")
    assert lc.encode_status(EXAMPLE_WATCHDOG) == golden("status-packet-watchdog")
    t = lc.decode_thrust(golden("thrust-packet"))
    assert (t.seq, t.sensor_seq, t.ttl_s, t.flags) == (1000, 258, 0.5, ThrustFlags.ARMED)
    assert t.thrust_n == pytest.approx(EXAMPLE_THRUST.thrust_n, abs=1e-12)
    s = lc.decode_status(golden("status-packet-watchdog"))
    assert s.flags == StatusFlags.WATCHDOG_TRIPPED and s.applied_n == (0.0,) * 6 and s.rx_errors == 2


def test_cobs_known_vectors() -> None:
    # Cheshire & Baker's examples (as on Wikipedia's COBS page).
    vectors = {b"": b"\x01", b"\x00": b"\x01\x01", b"\x00\x00": b"\x01\x01\x01",
               b"\x11\x22\x00\x33": b"\x03\x11\x22\x02\x33", b"\x11\x00\x00\x00": b"\x02\x11\x01\x01\x01",
               bytes(range(1, 255)): b"\xff" + bytes(range(1, 255)) + b"\x01",
               bytes(range(0, 255)): b"\x01\xff" + bytes(range(1, 255)) + b"\x01"}
    for raw, encoded in vectors.items():
        assert lc.cobs_encode(raw) == encoded
        assert lc.cobs_decode(encoded) == raw


def test_refusals_name_the_reason() -> None:
    good = golden("sensor-packet")
    cases = {DecodeError.length: good[:-1], DecodeError.version: b"\x02" + good[1:],
             DecodeError.kind: good[:1] + b"\x54" + good[2:], DecodeError.crc: good[:-1] + bytes([good[-1] ^ 1])}
    for reason, data in cases.items():
        with pytest.raises(LinkDecodeError) as err:
            lc.decode_sensor(data)
        assert err.value.reason is reason
    with pytest.raises(LinkDecodeError) as err:
        lc.cobs_decode(b"\x05\x01\x02")
    assert err.value.reason is DecodeError.cobs


def test_encoding_refuses_what_a_field_cannot_hold() -> None:
    with pytest.raises(ValueError, match="pitch_rad"):
        lc.encode_sensor(SensorPacket(0, 0.0, 0.0, 0.0, 3.3, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="thrust_n"):
        lc.encode_thrust(ThrustPacket(0, 0, 0.5, (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match="ttl_s"):
        lc.encode_thrust(ThrustPacket(0, 0, 70.0, (0.0,) * 6))


def test_sequence_distance_wraps() -> None:
    assert lc.seq_delta(0, 65535) == 1 and lc.seq_delta(65535, 0) == -1
    assert lc.seq_delta(5, 5) == 0 and lc.seq_delta(10, 5) == 5 and lc.seq_delta(5, 10) == -5


# --- properties -------------------------------------------------------------------------------
i16 = st.integers(-32767, 32767)
raw_angles = st.tuples(i16, i16, i16)


@st.composite
def sensor_packets(draw: st.DrawFn) -> SensorPacket:
    nan_or = lambda lsb, s: st.one_of(st.just(math.nan), s.map(lambda r: r * lsb))  # noqa: E731
    angles = [draw(nan_or(lc.ANGLE_LSB_RAD, i16)) for _ in range(3)]
    rates = [draw(nan_or(lc.RATE_LSB_RADPS, i16)) for _ in range(3)]
    return SensorPacket(
        seq=draw(st.integers(0, 65535)), vehicle_time_s=draw(st.integers(0, 2**32 - 1)) * 1e-3,
        depth_m=draw(nan_or(lc.DEPTH_LSB_M, st.integers(-(2**31) + 1, 2**31 - 1))), roll_rad=angles[0],
        pitch_rad=angles[1], yaw_rad=angles[2], roll_rate_radps=rates[0], pitch_rate_radps=rates[1],
        yaw_rate_radps=rates[2], flags=SensorFlags(draw(st.integers(0, 15))))


def same_values(a: SensorPacket, b: SensorPacket) -> bool:
    return all((math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, rel=1e-12, abs=1e-12)
               for x, y in zip(a.values(), b.values())) and (a.seq, a.flags) == (b.seq, b.flags)


@given(sensor_packets())
def test_sensor_round_trip(p: SensorPacket) -> None:
    wire = lc.frame_sensor(p)
    assert wire.count(0) == 1 and wire[-1] == 0
    back = lc.decode_sensor_frame(wire[:-1])
    assert same_values(back, p) and back.vehicle_time_s == pytest.approx(p.vehicle_time_s)
    assert lc.encode_sensor(back) == lc.encode_sensor(p)  # bytes -> values -> the same bytes


@given(st.binary(max_size=600))
def test_cobs_round_trip(data: bytes) -> None:
    encoded = lc.cobs_encode(data)
    assert 0 not in encoded and len(encoded) <= len(data) + len(data) // 254 + 1
    assert lc.cobs_decode(encoded) == data


@given(st.integers(0, 65535), st.integers(0, 65535), st.integers(0, 65535),
       st.tuples(*[i16] * 6), st.integers(0, 3))
def test_thrust_and_status_round_trip(seq: int, other: int, ttl_ms: int, raw: tuple[int, ...], flags: int) -> None:
    forces = tuple(r * lc.THRUST_LSB_N for r in raw)
    t = ThrustPacket(seq, other, ttl_ms * 1e-3, forces, ThrustFlags(flags))  # type: ignore[arg-type]
    assert lc.encode_thrust(lc.decode_thrust(lc.encode_thrust(t))) == lc.encode_thrust(t)
    assert lc.decode_thrust(lc.encode_thrust(t)).thrust_n == pytest.approx(forces, abs=1e-12)
    s = StatusPacket(seq, other, forces, StatusFlags(flags), rx_errors=ttl_ms)  # type: ignore[arg-type]
    assert lc.encode_status(lc.decode_status(lc.encode_status(s))) == lc.encode_status(s)


def decode_stream(chunks: list[bytes]) -> tuple[list[SensorPacket], FrameSplitter, int]:
    splitter, good, bad = FrameSplitter(), [], 0
    for chunk in chunks:
        for frame in splitter.feed(chunk):
            try:
                good.append(lc.decode_sensor_frame(frame))
            except LinkDecodeError:
                bad += 1
    return good, splitter, bad


@settings(max_examples=150, deadline=None)  # no wall-clock limit: the machine is shared
@given(st.lists(st.tuples(st.binary(max_size=120), sensor_packets()), min_size=1, max_size=6),
       st.integers(1, 40))
def test_garbage_between_frames_resynchronises(pieces: list[tuple[bytes, SensorPacket]], chunk: int) -> None:
    """Whatever lies between frames, every frame after the next delimiter decodes; nothing else does."""
    stream = b"".join(garbage + lc.frame_sensor(p) for garbage, p in pieces)
    chunks = [stream[i:i + chunk] for i in range(0, len(stream), chunk)]  # any read size
    good, _, _ = decode_stream(chunks)
    got = [lc.encode_sensor(g) for g in good]
    allowed = [lc.encode_sensor(p) for _, p in pieces]
    # A frame is lost only when garbage without a trailing zero ran into it (the two merge).
    must = [lc.encode_sensor(p) for garbage, p in pieces if not garbage or garbage[-1] == 0]
    assert all(m in got for m in must)
    assert all(g in allowed for g in got)  # garbage never decodes as a packet


def test_endless_garbage_is_bounded_and_the_next_frame_decodes() -> None:
    good, splitter, _ = decode_stream([b"\x55" * 10_000, b"\x00", lc.frame_sensor(EXAMPLE_SENSOR)])
    assert [lc.encode_sensor(g) for g in good] == [golden("sensor-packet")]
    assert splitter.stats.oversize == 1 and splitter.stats.bytes_discarded == 10_000


def flips(data: bytes) -> list[bytes]:
    return [data[:i] + bytes([data[i] ^ (1 << b)]) + data[i + 1:] for i in range(len(data)) for b in range(8)]


@settings(max_examples=40, deadline=None)
@given(sensor_packets())
def test_every_single_bit_flip_of_a_sensor_frame_is_refused(p: SensorPacket) -> None:
    """A flip anywhere on the line (payload, CRC, COBS codes, delimiter) never yields a wrong packet."""
    wire = lc.frame_sensor(p)
    for flipped in flips(wire[:-1]):
        good, _, bad = decode_stream([b"\x00", flipped, b"\x00", wire])
        assert [lc.encode_sensor(g) for g in good] == [lc.encode_sensor(p)] and bad >= 1
    for flipped in flips(lc.encode_sensor(p)):
        with pytest.raises(LinkDecodeError):
            lc.decode_sensor(flipped)


def test_every_single_bit_flip_of_a_datagram_is_refused() -> None:
    for flipped in flips(golden("thrust-packet")):
        with pytest.raises(LinkDecodeError):
            lc.decode_thrust(flipped)
    for flipped in flips(golden("status-packet")):
        with pytest.raises(LinkDecodeError):
            lc.decode_status(flipped)


def test_crc_is_the_table_driven_ccitt_false_it_replaced() -> None:
    """binascii.crc_hqx against the bitwise definition (poly 0x1021, init 0xFFFF), chained or not."""
    def bitwise(data: bytes, crc: int = 0xFFFF) -> int:
        for byte in data:
            crc ^= byte << 8
            for _ in range(8):
                crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        return crc

    rng = random.Random(7)
    for n in (0, 1, 2, 27, 28, 300):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert lc.crc16_ccitt_false(data) == bitwise(data)
        assert lc.crc16_ccitt_false(data[n // 2:], lc.crc16_ccitt_false(data[:n // 2])) == bitwise(data)
