"""The AC-ROV hardware link's wire formats as pure bytes <-> values (no sockets, no threads).

Shared by both ends: the server's :class:`~acrov_server.backends.hardware.HardwareBackend`
and ``acrov emulate``'s vehicle. The formats, byte by byte with examples, are in
``docs/hardware-link.md`` (wire format version 1); the golden-bytes tests assert that
document's hex against this module.

Three packets, all little-endian, each ending with a CRC-16/CCITT-FALSE of every byte
before it:

- :class:`SensorPacket` (vehicle -> PC, serial), framed with COBS and a zero delimiter
  (:func:`frame_sensor`, :class:`FrameSplitter`), so a receiver resynchronises at the next
  zero after garbage;
- :class:`ThrustPacket` (PC -> power stage, one UDP datagram), with a time-to-live after
  which the power stage zeroes its outputs by itself;
- :class:`StatusPacket` (power stage -> PC, one UDP datagram, optional).

Values are SI (m, rad, rad/s, N, s); on the wire they are fixed-point integers (the
``*_LSB`` constants). The most negative integer of a measurement field means "no
measurement" and decodes to NaN. Encoding refuses a value the field cannot hold
(:class:`ValueError`), so nothing is ever silently saturated here; the emulator saturates
explicitly, as firmware would.
"""

from __future__ import annotations

import binascii
import enum
import math
import struct
from dataclasses import dataclass, field

__all__ = [
    "WIRE_VERSION", "KIND_SENSOR", "KIND_THRUST", "KIND_STATUS",
    "DEPTH_LSB_M", "ANGLE_LSB_RAD", "RATE_LSB_RADPS", "THRUST_LSB_N",
    "SENSOR_PACKET_BYTES", "THRUST_PACKET_BYTES", "STATUS_PACKET_BYTES", "MAX_FRAME_BYTES",
    "SensorFlags", "ThrustFlags", "StatusFlags", "DecodeError", "LinkDecodeError",
    "SensorPacket", "ThrustPacket", "StatusPacket",
    "crc16_ccitt_false", "cobs_encode", "cobs_decode",
    "encode_sensor", "decode_sensor", "frame_sensor", "decode_sensor_frame",
    "encode_thrust", "decode_thrust", "encode_status", "decode_status",
    "seq_delta", "FrameSplitter", "SplitStats",
]

#: Wire format version carried in byte 0 of every packet; a receiver refuses any other.
WIRE_VERSION = 1
#: Byte 1 of every packet: which packet it is (ASCII 'S', 'T', 'P').
KIND_SENSOR = 0x53
KIND_THRUST = 0x54
KIND_STATUS = 0x50

#: Fixed-point scales: one least significant bit of each field in SI units.
DEPTH_LSB_M = 1e-4        # i32: 0.1 mm, +-214 km
ANGLE_LSB_RAD = 1e-4      # i16: 0.1 mrad, +-3.2767 rad (covers +-pi)
RATE_LSB_RADPS = 1e-3     # i16: 1 mrad/s, +-32.767 rad/s
THRUST_LSB_N = 1e-3       # i16: 1 mN, +-32.767 N
TIME_LSB_S = 1e-3         # u32: 1 ms, wraps after 49.7 days

_SENSOR = struct.Struct("<BBHIi6hH")   # + u16 CRC
_THRUST = struct.Struct("<BBHHH6hH")   # + u16 CRC
_STATUS = struct.Struct("<BBHH6hHH")   # + u16 CRC
_CRC = struct.Struct("<H")
SENSOR_PACKET_BYTES = _SENSOR.size + 2
THRUST_PACKET_BYTES = _THRUST.size + 2
STATUS_PACKET_BYTES = _STATUS.size + 2
#: A COBS frame longer than this (without its delimiter) is garbage: the splitter drops it.
MAX_FRAME_BYTES = 64

_I16_MIN, _I16_MAX = -(1 << 15), (1 << 15) - 1
_I32_MIN, _I32_MAX = -(1 << 31), (1 << 31) - 1


class SensorFlags(enum.IntFlag):
    """Status bits of a sensor packet (bits 4-15 are reserved: sent as 0, ignored on receipt)."""

    PRESSURE_FAULT = 1 << 0   # the pressure sensor did not answer or reported an error: depth not usable
    IMU_FAULT = 1 << 1        # the IMU did not answer or reported an error: angles and rates not usable
    LEAK = 1 << 2             # the hull's leak probe is wet
    BOOT = 1 << 3             # sent during the first second after the board started: its sequence restarted


class ThrustFlags(enum.IntFlag):
    """Bits of a thrust packet."""

    ARMED = 1 << 0            # clear: the power stage drives every output to zero (belt and braces)
    ESTOP = 1 << 1            # the pilot's e-stop is latched (outputs zero; for the power stage's own log)


class StatusFlags(enum.IntFlag):
    """Bits of a status packet."""

    WATCHDOG_TRIPPED = 1 << 0  # the last command's TTL expired: outputs are zero until a fresh command
    ARMED = 1 << 1             # the last command applied had ARMED set


class DecodeError(str, enum.Enum):
    """Why bytes are not a packet (frame-level rejects, before any value is looked at)."""

    cobs = "cobs"            # the COBS encoding is broken (a code byte points past the frame)
    length = "length"        # the decoded packet has the wrong size for its kind
    version = "version"      # byte 0 is not WIRE_VERSION
    kind = "kind"            # byte 1 is not the packet expected on this line
    crc = "crc"              # the CRC does not match


class LinkDecodeError(ValueError):
    """Bytes that are not a valid packet; ``reason`` says why."""

    def __init__(self, reason: DecodeError, message: str) -> None:
        super().__init__(message)
        self.reason = reason


# --- CRC and COBS ---------------------------------------------------------------------------
def crc16_ccitt_false(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final XOR.

    Its check value (of ``b"123456789"``) is 0x29B1. ``binascii.crc_hqx`` is this CRC (the
    XMODEM/HQX polynomial, MSB first) with the start value given, in C.
    """
    return binascii.crc_hqx(data, crc)


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: ``data`` with no zero byte left (the delimiter is not added).

    Each block is a code byte n (1-255) and n - 1 non-zero bytes; a block shorter than 255
    stands for its bytes and a zero, except at the end. Overhead: one byte per 254.
    """
    out = bytearray(b"\x00")
    code_at, code = 0, 1
    for byte in data:
        if byte:
            out.append(byte)
            code += 1
        if not byte or code == 0xFF:
            out[code_at] = code
            code_at, code = len(out), 1
            out.append(0)
    out[code_at] = code
    return bytes(out)


def cobs_decode(frame: bytes) -> bytes:
    """Inverse of :func:`cobs_encode` (``frame`` without its delimiter); raises :class:`LinkDecodeError`."""
    out = bytearray()
    i, n = 0, len(frame)
    while i < n:
        code = frame[i]
        end = i + code
        if code == 0 or end > n:
            raise LinkDecodeError(DecodeError.cobs, f"COBS code {code} at byte {i} of a {n}-byte frame")
        block = frame[i + 1:end]
        if 0 in block:
            raise LinkDecodeError(DecodeError.cobs, "a zero byte inside a COBS frame")
        out += block
        i = end
        if code < 0xFF and i < n:
            out.append(0)
    return bytes(out)


# --- fixed point ----------------------------------------------------------------------------
def _to_fixed(value: float, lsb: float, lo: int, hi: int, name: str, *, nan_ok: bool) -> int:
    if math.isnan(value):
        if not nan_ok:
            raise ValueError(f"{name}: NaN cannot be sent")
        return lo
    raw = round(value / lsb)
    if not lo < raw <= hi:  # lo itself is the "no measurement" sentinel
        raise ValueError(f"{name}: {value!r} does not fit ({(lo + 1) * lsb:g} .. {hi * lsb:g})")
    return raw


def _from_fixed(raw: int, lsb: float, sentinel: int) -> float:
    return math.nan if raw == sentinel else raw * lsb


def _check_u16(value: int, name: str) -> int:
    if not 0 <= value <= 0xFFFF:
        raise ValueError(f"{name}: {value} is not in 0..65535")
    return value


def seq_delta(new: int, old: int) -> int:
    """Signed distance from ``old`` to ``new`` on the 16-bit sequence circle (-32768..32767).

    Serial-number arithmetic (RFC 1982): 1 is the next packet, 0 a repeat, negative an older one.
    """
    d = (new - old) & 0xFFFF
    return d - 0x10000 if d >= 0x8000 else d


def _with_crc(body: bytes) -> bytes:
    return body + _CRC.pack(crc16_ccitt_false(body))


def _check_packet(data: bytes, size: int, kind: int, what: str) -> None:
    if len(data) != size:
        raise LinkDecodeError(DecodeError.length, f"{what} packet: {len(data)} bytes, expected {size}")
    if data[0] != WIRE_VERSION:
        raise LinkDecodeError(DecodeError.version, f"{what} packet: version {data[0]}, expected {WIRE_VERSION}")
    if data[1] != kind:
        raise LinkDecodeError(DecodeError.kind, f"{what} packet: kind 0x{data[1]:02x}, expected 0x{kind:02x}")
    (crc,) = _CRC.unpack_from(data, size - 2)
    if crc != crc16_ccitt_false(data[:-2]):
        raise LinkDecodeError(DecodeError.crc, f"{what} packet: CRC mismatch")


# --- sensor packet --------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class SensorPacket:
    """One sensor packet of the vehicle's board (every 100 ms in the thesis' testbed).

    Angles are zyx Euler angles; the rates are Euler-angle rates (the board applies
    T_Theta to the gyro's body rates, as the simulator's sensors do). NaN: no measurement.
    """

    seq: int
    vehicle_time_s: float
    depth_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_radps: float
    pitch_rate_radps: float
    yaw_rate_radps: float
    flags: SensorFlags = field(default=SensorFlags(0))

    def values(self) -> tuple[float, ...]:
        """The seven measurements in wire order (depth, angles, rates)."""
        return (self.depth_m, self.roll_rad, self.pitch_rad, self.yaw_rad,
                self.roll_rate_radps, self.pitch_rate_radps, self.yaw_rate_radps)


def encode_sensor(p: SensorPacket) -> bytes:
    """The 28-byte sensor packet (CRC included, not yet COBS-framed)."""
    stamp = round(p.vehicle_time_s / TIME_LSB_S)
    if not math.isfinite(p.vehicle_time_s) or stamp < 0:
        raise ValueError(f"vehicle_time_s: {p.vehicle_time_s!r} must be finite and >= 0")
    body = _SENSOR.pack(
        WIRE_VERSION, KIND_SENSOR, _check_u16(p.seq, "seq"), stamp & 0xFFFFFFFF,
        _to_fixed(p.depth_m, DEPTH_LSB_M, _I32_MIN, _I32_MAX, "depth_m", nan_ok=True),
        *(_to_fixed(v, ANGLE_LSB_RAD, _I16_MIN, _I16_MAX, n, nan_ok=True)
          for v, n in ((p.roll_rad, "roll_rad"), (p.pitch_rad, "pitch_rad"), (p.yaw_rad, "yaw_rad"))),
        *(_to_fixed(v, RATE_LSB_RADPS, _I16_MIN, _I16_MAX, n, nan_ok=True)
          for v, n in ((p.roll_rate_radps, "roll_rate_radps"), (p.pitch_rate_radps, "pitch_rate_radps"),
                       (p.yaw_rate_radps, "yaw_rate_radps"))),
        int(p.flags) & 0xFFFF,
    )
    return _with_crc(body)


def decode_sensor(data: bytes) -> SensorPacket:
    """A sensor packet from its 28 bytes (COBS already removed); raises :class:`LinkDecodeError`."""
    _check_packet(data, SENSOR_PACKET_BYTES, KIND_SENSOR, "sensor")
    _, _, seq, stamp, depth, roll, pitch, yaw, droll, dpitch, dyaw, flags = _SENSOR.unpack_from(data)
    return SensorPacket(
        seq=seq, vehicle_time_s=stamp * TIME_LSB_S, depth_m=_from_fixed(depth, DEPTH_LSB_M, _I32_MIN),
        roll_rad=_from_fixed(roll, ANGLE_LSB_RAD, _I16_MIN), pitch_rad=_from_fixed(pitch, ANGLE_LSB_RAD, _I16_MIN),
        yaw_rad=_from_fixed(yaw, ANGLE_LSB_RAD, _I16_MIN),
        roll_rate_radps=_from_fixed(droll, RATE_LSB_RADPS, _I16_MIN),
        pitch_rate_radps=_from_fixed(dpitch, RATE_LSB_RADPS, _I16_MIN),
        yaw_rate_radps=_from_fixed(dyaw, RATE_LSB_RADPS, _I16_MIN),
        flags=SensorFlags(flags & 0x000F),
    )


def frame_sensor(p: SensorPacket) -> bytes:
    """The sensor packet as sent on the serial line: COBS-encoded, then one zero byte."""
    return cobs_encode(encode_sensor(p)) + b"\x00"


def decode_sensor_frame(frame: bytes) -> SensorPacket:
    """A sensor packet from one COBS frame (without its zero delimiter)."""
    return decode_sensor(cobs_decode(frame))


# --- thrust and status packets ----------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ThrustPacket:
    """One command of the six thrusters (N; 5 and 6 positive down), valid for ``ttl_s``.

    ``sensor_seq`` is the sequence number of the sensor packet the command was computed
    from (latency measurements, recordings); ``ttl_s`` counts from the packet's receipt by
    the power stage, which zeroes its outputs when it runs out without a newer command.
    """

    seq: int
    sensor_seq: int
    ttl_s: float
    thrust_n: tuple[float, float, float, float, float, float]
    flags: ThrustFlags = field(default=ThrustFlags(0))


def encode_thrust(p: ThrustPacket) -> bytes:
    """The 24-byte thrust datagram."""
    if len(p.thrust_n) != 6:
        raise ValueError(f"thrust_n: {len(p.thrust_n)} values, expected 6")
    ttl_ms = round(p.ttl_s / TIME_LSB_S) if math.isfinite(p.ttl_s) else -1
    if not 0 <= ttl_ms <= 0xFFFF:
        raise ValueError(f"ttl_s: {p.ttl_s!r} is not in 0 .. 65.535 s")
    body = _THRUST.pack(
        WIRE_VERSION, KIND_THRUST, _check_u16(p.seq, "seq"), _check_u16(p.sensor_seq, "sensor_seq"), ttl_ms,
        *(_to_fixed(f, THRUST_LSB_N, _I16_MIN, _I16_MAX, f"thrust_n[{i}]", nan_ok=False)
          for i, f in enumerate(p.thrust_n)),
        int(p.flags) & 0xFFFF,
    )
    return _with_crc(body)


def decode_thrust(data: bytes) -> ThrustPacket:
    """A thrust packet from one datagram; raises :class:`LinkDecodeError`."""
    _check_packet(data, THRUST_PACKET_BYTES, KIND_THRUST, "thrust")
    _, _, seq, sensor_seq, ttl_ms, *forces, flags = _THRUST.unpack_from(data)
    # The sentinel is never sent (thrust has no "no value"): a receiver treats it as zero.
    thrust = _six([0.0 if f == _I16_MIN else f * THRUST_LSB_N for f in forces])
    return ThrustPacket(seq=seq, sensor_seq=sensor_seq, ttl_s=ttl_ms * TIME_LSB_S, thrust_n=thrust,
                        flags=ThrustFlags(flags & 0x0003))


def _six(values: list[float]) -> tuple[float, float, float, float, float, float]:
    a, b, c, d, e, f = values
    return (a, b, c, d, e, f)


@dataclass(frozen=True, slots=True)
class StatusPacket:
    """The power stage's answer to a thrust packet: what it applies now."""

    seq: int
    thrust_seq: int
    applied_n: tuple[float, float, float, float, float, float]
    flags: StatusFlags = field(default=StatusFlags(0))
    rx_errors: int = 0


def encode_status(p: StatusPacket) -> bytes:
    """The 24-byte status datagram."""
    body = _STATUS.pack(
        WIRE_VERSION, KIND_STATUS, _check_u16(p.seq, "seq"), _check_u16(p.thrust_seq, "thrust_seq"),
        *(_to_fixed(f, THRUST_LSB_N, _I16_MIN, _I16_MAX, f"applied_n[{i}]", nan_ok=False)
          for i, f in enumerate(p.applied_n)),
        int(p.flags) & 0xFFFF, min(p.rx_errors, 0xFFFF),
    )
    return _with_crc(body)


def decode_status(data: bytes) -> StatusPacket:
    """A status packet from one datagram; raises :class:`LinkDecodeError`."""
    _check_packet(data, STATUS_PACKET_BYTES, KIND_STATUS, "status")
    _, _, seq, thrust_seq, *applied, flags, rx_errors = _STATUS.unpack_from(data)
    return StatusPacket(seq=seq, thrust_seq=thrust_seq,
                        applied_n=_six([a * THRUST_LSB_N for a in applied]),
                        flags=StatusFlags(flags & 0x0003), rx_errors=rx_errors)


# --- the serial stream ------------------------------------------------------------------------
@dataclass(slots=True)
class SplitStats:
    """What a :class:`FrameSplitter` threw away (cumulative)."""

    frames: int = 0             # frames handed on (between two delimiters, not empty)
    oversize: int = 0           # runs longer than MAX_FRAME_BYTES without a delimiter (dropped)
    bytes_discarded: int = 0    # bytes of oversize runs


class FrameSplitter:
    """Cuts a byte stream at zero delimiters into COBS frames, memory bounded.

    Bytes before the first delimiter seen are a partial frame (the receiver started in the
    middle of one): they are handed on like any frame, and its CRC or COBS check refuses them.
    A run longer than :data:`MAX_FRAME_BYTES` is dropped up to the next delimiter.
    """

    def __init__(self, max_frame_bytes: int = MAX_FRAME_BYTES) -> None:
        self.max_frame_bytes = max_frame_bytes
        self._buf = bytearray()
        self._dropping = False
        self.stats = SplitStats()

    def feed(self, data: bytes) -> list[bytes]:
        """The complete frames in ``data`` (and what was buffered before it)."""
        frames: list[bytes] = []
        start = 0
        while True:
            zero = data.find(0, start)
            chunk = data[start:] if zero < 0 else data[start:zero]
            self._take(chunk)
            if zero < 0:
                return frames
            if self._dropping:
                self._dropping = False
            elif self._buf:
                frames.append(bytes(self._buf))
                self.stats.frames += 1
            self._buf.clear()
            start = zero + 1

    def _take(self, chunk: bytes) -> None:
        if self._dropping:
            self.stats.bytes_discarded += len(chunk)
            return
        self._buf += chunk
        if len(self._buf) > self.max_frame_bytes:
            self.stats.oversize += 1
            self.stats.bytes_discarded += len(self._buf)
            self._buf.clear()
            self._dropping = True
