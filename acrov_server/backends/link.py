"""The PC's side of the sensor line: per-packet validation, link statistics, and the serial reader thread.

Three layers, each testable alone:

- :class:`SensorValidator` (pure, no I/O): one decoded packet (or a refused frame) in, one
  :class:`SensorPacketResult` out: accepted or rejected (:class:`Reject`), with the
  channels' :class:`Fault` s (fault bits, NaN, out of range, stuck values, leak) and the
  sequence numbers lost before it; it keeps the counts that :class:`LinkStats` reports;
- :class:`SensorLink`: a daemon thread reading the serial device (pyserial), cutting frames
  (:class:`~acrov_core.sensing.link_codec.FrameSplitter`), validating them, and keeping only the
  newest accepted sample (a bounded slot: the control loop takes it, never waits for it
  longer than its own deadline) and the recent results (bounded);
- :class:`LinkStats`: an immutable snapshot of all of it, in ``/api/health`` and every
  telemetry frame (``link``).

Clocks: ``arrival_s`` and ages are wall-clock (``time.perf_counter``, the loop's clock);
``stuck_s`` is vehicle time (the packets' own timestamps).
"""

from __future__ import annotations

import enum
import logging
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from pydantic import ConfigDict

from acrov_core.sensing import link_codec as lc
from acrov_core.sensing.link_codec import DecodeError, LinkDecodeError, SensorFlags, SensorPacket

__all__ = ["Reject", "Fault", "SensorPacketResult", "LinkLimits", "LinkStats", "SensorValidator", "SensorLink",
           "SerialPort", "BAD_FAULTS", "DEPTH_FAULTS", "ATTITUDE_FAULTS"]

log = logging.getLogger("acrov.server")


class Reject(str, enum.Enum):
    """Why a frame or packet is not used at all (the first five are :class:`~acrov_core.sensing.link_codec.DecodeError`)."""

    cobs = "cobs"
    length = "length"
    version = "version"
    kind = "kind"
    crc = "crc"
    duplicate = "duplicate"    # a sequence number already received
    reordered = "reordered"    # older than the newest received (arrived late): useless for control


class Fault(str, enum.Enum):
    """What is wrong with an accepted packet's measurements (a packet may have several)."""

    depth_flag = "depth_flag"      # the board's pressure-fault bit
    depth_nan = "depth_nan"        # no depth measurement
    depth_range = "depth_range"    # depth outside LinkLimits
    depth_stuck = "depth_stuck"    # the same depth for ``stuck_s`` of vehicle time
    imu_flag = "imu_flag"          # the board's IMU-fault bit
    imu_nan = "imu_nan"            # an angle or rate missing
    imu_range = "imu_range"        # an angle or rate outside LinkLimits
    imu_stuck = "imu_stuck"        # the same six angles and rates for ``stuck_s``
    leak = "leak"                  # the leak bit


#: Faults that make a channel's value unusable this period (the last good value is held instead).
DEPTH_FAULTS = frozenset({Fault.depth_flag, Fault.depth_nan, Fault.depth_range})
ATTITUDE_FAULTS = frozenset({Fault.imu_flag, Fault.imu_nan, Fault.imu_range})
BAD_FAULTS = DEPTH_FAULTS | ATTITUDE_FAULTS


@dataclass(frozen=True, slots=True)
class SensorPacketResult:
    """The verdict on one frame of the sensor line."""

    arrival_s: float                      # wall clock (perf_counter) when its bytes were read
    packet: SensorPacket | None           # None: the frame did not decode
    reject: Reject | None = None
    faults: frozenset[Fault] = frozenset()
    lost_before: int = 0                  # sequence numbers skipped just before it (-1: a late one came back)

    @property
    def accepted(self) -> bool:
        """Decoded, in sequence: the link delivered it (its values may still be faulty)."""
        return self.reject is None

    @property
    def good(self) -> bool:
        """Accepted with every channel usable (no fault bit, NaN or out-of-range value; stuck and leak allowed)."""
        return self.reject is None and not (self.faults & BAD_FAULTS)

    @property
    def depth_ok(self) -> bool:
        return self.reject is None and not (self.faults & DEPTH_FAULTS)

    @property
    def attitude_ok(self) -> bool:
        return self.reject is None and not (self.faults & ATTITUDE_FAULTS)


@dataclass(frozen=True, slots=True)
class LinkLimits:
    """Plausible values: beyond them a measurement is refused as out of range."""

    depth_min_m: float = -1.0
    depth_max_m: float = 100.0
    roll_max_rad: float = math.pi
    pitch_max_rad: float = math.pi / 2   # zyx Euler pitch is within +-pi/2 by definition
    yaw_max_rad: float = math.pi + 0.01  # one quantum of slack for a board that wraps at +-pi
    rate_max_radps: float = 10.0
    stuck_s: float = 2.0                 # identical values this long (vehicle time) are a stuck sensor


@dataclass(frozen=True)
class LinkStats:
    """The hardware link now (``/api/health`` and each telemetry frame's ``link``); counts since the start."""

    __pydantic_config__ = ConfigDict(use_attribute_docstrings=True)

    received: int = 0
    """Sensor packets that decoded (CRC right), in sequence or not"""
    accepted: int = 0
    """Sensor packets in sequence (neither duplicate nor late)"""
    good: int = 0
    """Accepted packets with every channel usable"""
    lost: int = 0
    """Sequence numbers never received"""
    duplicates: int = 0
    """Packets received twice"""
    reordered: int = 0
    """Packets that arrived after a newer one (dropped)"""
    restarts: int = 0
    """Times the board's sequence restarted (boot bit, or a jump far back)"""
    crc_errors: int = 0
    """Frames whose CRC did not match"""
    framing_errors: int = 0
    """Frames with broken COBS, a wrong length, version or kind"""
    resyncs: int = 0
    """Good frames right after refused bytes (the receiver found the stream again)"""
    bytes_discarded: int = 0
    """Bytes dropped in runs too long to be a frame"""
    faults: dict[str, int] = field(default_factory=dict)
    """Accepted packets with each fault (depth_nan, imu_range, depth_stuck, leak, ...)"""
    stuck: bool = False
    """A channel's values have not changed for ``stuck_s`` of vehicle time"""
    stuck_s: float = 0.0
    """How long (vehicle time) the longest-unchanged channel has been unchanged [s]"""
    leak: bool = False
    """The last accepted packet's leak bit"""
    sensor_flags: int = 0
    """The last accepted packet's flag bits"""
    last_seq: int | None = None
    """Sequence number of the newest accepted packet"""
    rate_hz: float | None = None
    """Accepted packets per wall-clock second, over the last 20"""
    last_accepted_age_s: float | None = None
    """Wall-clock time since the newest accepted packet arrived [s]"""
    last_good_age_s: float | None = None
    """Wall-clock time since the newest good packet arrived [s] (the sensor-link failsafe's input)"""
    sample_age_s: float | None = None
    """Age of the sample the last control period used, arrival to that period [s]"""
    fresh: bool = False
    """The last control period had a new sample (else it held the previous one)"""
    sample_seq: int | None = None
    """Sequence number of the packet behind the last control period's sample (None: none yet)"""
    sample_time_s: float | None = None
    """The vehicle's timestamp of that packet [s] (the board's clock, wraps after 49.7 days)"""
    stale_periods: int = 0
    """Control periods without a new sample"""
    superseded: int = 0
    """Accepted samples never used (a newer one arrived before the next period)"""
    serial_open: bool = False
    """The serial device is open (the reader reopens it every second after an error)"""
    serial_errors: int = 0
    """Errors reading the serial device"""
    thrust_sent: int = 0
    """Thrust datagrams sent"""
    thrust_send_errors: int = 0
    """Thrust datagrams the OS refused (would block, no route)"""
    status_received: int = 0
    """Valid status packets from the power stage"""
    status_errors: int = 0
    """Status datagrams refused (CRC, length, version, kind)"""
    status_age_s: float | None = None
    """Wall-clock time since the last valid status packet [s] (None: none yet)"""
    status_lag: int | None = None
    """Thrust packets sent since the one the last status echoed"""
    watchdog_tripped: bool | None = None
    """The power stage's last status said its TTL ran out (None: no status yet)"""
    power_stage_rx_errors: int | None = None
    """Thrust datagrams the power stage refused, as it last said"""
    vehicle_armed: bool | None = None
    """ArduSub backend: the vehicle's HEARTBEAT armed bit (None: another backend, or no HEARTBEAT yet)"""
    vehicle_mode: int | None = None
    """ArduSub backend: the vehicle's custom mode (19 MANUAL, 2 ALT_HOLD...)"""
    vehicle_state: int | None = None
    """ArduSub backend: the HEARTBEAT's system_status (3 standby, 4 active, 5 critical: a failsafe)"""
    vehicle_text: str | None = None
    """ArduSub backend: the vehicle's last STATUSTEXT"""
    thrust_error_n: float | None = None
    """ArduSub backend: the largest |asked - commanded| thrust of a thruster [N], commanded from SERVO_OUTPUT_RAW"""
    rc_channels_us: list[int] | None = None
    """ArduSub backend: RC channels 1-6 (pitch, roll, throttle, yaw, forward, lateral) last sent [us]"""
    pwm_expected_us: list[int] | None = None
    """ArduSub backend: the motor PWMs ArduSub's MANUAL mix gives for those channels [us]"""
    servo_us: list[int] | None = None
    """ArduSub backend: the motor PWMs the vehicle last reported (SERVO_OUTPUT_RAW) [us]"""


class SensorValidator:
    """Per-packet validation of the sensor line (pure: the caller gives the arrival time)."""

    _WINDOW = 64          # sequence numbers remembered for duplicate detection
    _RESTART_BACK = 1000  # a jump this far back is the board restarting, not a late packet

    def __init__(self, limits: LinkLimits | None = None) -> None:
        self.limits = limits or LinkLimits()
        self.counts: dict[str, int] = {"received": 0, "accepted": 0, "good": 0, "lost": 0, "duplicates": 0,
                                       "reordered": 0, "restarts": 0, "crc_errors": 0, "framing_errors": 0,
                                       "resyncs": 0}
        self.faults: dict[str, int] = {}
        self.last: SensorPacket | None = None
        self._recent: deque[int] = deque(maxlen=self._WINDOW)
        self._refused_since_good = False
        self._depth_run: tuple[int, float] | None = None      # (raw value, vehicle time it started)
        self._imu_run: tuple[tuple[int, ...], float] | None = None
        self.stuck_s = 0.0

    def refused(self, arrival_s: float, reason: DecodeError) -> SensorPacketResult:
        """A frame that did not decode."""
        self.counts["crc_errors" if reason is DecodeError.crc else "framing_errors"] += 1
        self._refused_since_good = True
        return SensorPacketResult(arrival_s, None, Reject(reason.value))

    def bytes_dropped(self) -> None:
        """The splitter dropped an oversize run: the next good frame is a resynchronisation."""
        self._refused_since_good = True

    def check(self, arrival_s: float, p: SensorPacket) -> SensorPacketResult:
        """The verdict on a decoded packet; updates the counts."""
        self.counts["received"] += 1
        if self._refused_since_good:
            self.counts["resyncs"] += 1
            self._refused_since_good = False
        reject, lost = self._sequence(p)
        if reject is not None:
            self.counts["duplicates" if reject is Reject.duplicate else "reordered"] += 1
            self.counts["lost"] += lost
            return SensorPacketResult(arrival_s, p, reject, lost_before=lost)
        self.counts["lost"] += lost
        self.counts["accepted"] += 1
        faults = self._faults(p)
        for f in faults:
            self.faults[f.value] = self.faults.get(f.value, 0) + 1
        if not faults & BAD_FAULTS:
            self.counts["good"] += 1
        self.last = p
        return SensorPacketResult(arrival_s, p, None, faults, lost)

    def _sequence(self, p: SensorPacket) -> tuple[Reject | None, int]:
        seq = p.seq
        last = self.last
        if last is None:
            self._recent.append(seq)
            return None, 0
        d = lc.seq_delta(seq, last.seq)
        if d > 0:
            self._recent.append(seq)
            return None, d - 1
        if seq in self._recent:
            return Reject.duplicate, 0
        if d < -self._RESTART_BACK or p.flags & SensorFlags.BOOT:
            self.counts["restarts"] += 1
            self._recent.clear()
            self._recent.append(seq)
            self._depth_run = self._imu_run = None
            return None, 0
        self._recent.append(seq)
        return Reject.reordered, -1  # it had been counted lost when a newer one came first

    def _faults(self, p: SensorPacket) -> frozenset[Fault]:
        lim, out = self.limits, set()
        if p.flags & SensorFlags.PRESSURE_FAULT:
            out.add(Fault.depth_flag)
        if p.flags & SensorFlags.IMU_FAULT:
            out.add(Fault.imu_flag)
        if p.flags & SensorFlags.LEAK:
            out.add(Fault.leak)
        if math.isnan(p.depth_m):
            out.add(Fault.depth_nan)
        elif not lim.depth_min_m <= p.depth_m <= lim.depth_max_m:
            out.add(Fault.depth_range)
        imu = p.values()[1:]
        if any(math.isnan(v) for v in imu):
            out.add(Fault.imu_nan)
        elif abs(p.roll_rad) > lim.roll_max_rad or abs(p.pitch_rad) > lim.pitch_max_rad \
                or abs(p.yaw_rad) > lim.yaw_max_rad or any(abs(r) > lim.rate_max_radps for r in imu[3:]):
            out.add(Fault.imu_range)
        out |= self._stuck(p)
        return frozenset(out)

    def _stuck(self, p: SensorPacket) -> set[Fault]:
        """Identical raw values (to the wire's resolution) for ``stuck_s`` of the packets' own time."""
        t, out = p.vehicle_time_s, set()
        depth = None if math.isnan(p.depth_m) else round(p.depth_m / lc.DEPTH_LSB_M)
        imu_values = p.values()[1:]
        imu = None if any(math.isnan(v) for v in imu_values) else tuple(round(v * 1e4) for v in imu_values)
        runs = []
        if depth is None or self._depth_run is None or self._depth_run[0] != depth:
            self._depth_run = None if depth is None else (depth, t)
        if self._depth_run is not None:
            runs.append(t - self._depth_run[1])
            if t - self._depth_run[1] >= self.limits.stuck_s:
                out.add(Fault.depth_stuck)
        if imu is None or self._imu_run is None or self._imu_run[0] != imu:
            self._imu_run = None if imu is None else (imu, t)
        if self._imu_run is not None:
            runs.append(t - self._imu_run[1])
            if t - self._imu_run[1] >= self.limits.stuck_s:
                out.add(Fault.imu_stuck)
        self.stuck_s = max(runs, default=0.0)
        return out


class SerialPort(Protocol):
    """What :class:`SensorLink` needs of a ``serial.Serial``."""

    @property
    def in_waiting(self) -> int: ...

    def read(self, size: int = 1) -> bytes: ...

    def reset_input_buffer(self) -> None: ...

    def close(self) -> None: ...


class SensorLink:
    """The serial reader thread and what it keeps for the control loop (see the module docstring).

    Parameters
    ----------
    open_port : callable
        Opens the serial device (``serial.Serial(dev, baud, timeout=...)``); called again
        after a read error, once a second.
    limits : LinkLimits or None
        Plausibility limits and the stuck-sensor time.
    clock : callable
        The wall clock of arrival times (the control loop's).
    keep_results : int
        Recent per-packet results kept for :meth:`drain` (older ones are dropped).
    """

    def __init__(self, open_port: Callable[[], SerialPort], *, limits: LinkLimits | None = None,
                 clock: Callable[[], float] = time.perf_counter, keep_results: int = 256) -> None:
        self._open_port = open_port
        self.clock = clock
        self.validator = SensorValidator(limits)
        self.splitter = lc.FrameSplitter()
        self._lock = threading.Lock()
        self._latest: SensorPacketResult | None = None   # newest accepted, not yet taken
        self._last_accepted: SensorPacketResult | None = None
        self._last_good: SensorPacketResult | None = None
        self._results: deque[SensorPacketResult] = deque(maxlen=keep_results)
        self._arrivals: deque[float] = deque(maxlen=20)
        self.superseded = 0
        self.serial_errors = 0
        self.serial_open = False
        self.new_sample = threading.Event()
        self._stop = threading.Event()
        self._port: SerialPort | None = open_port()  # the first open fails loudly (a missing device is exit 2)
        self.serial_open = True
        self._port.reset_input_buffer()  # what the line buffered before we came is stale
        self._thread = threading.Thread(target=self._run, name="acrov-sensor-link", daemon=True)

    def start(self) -> "SensorLink":
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except Exception:  # noqa: BLE001 - closing a port that is gone
                pass
        self.serial_open = False

    # --- the reader thread ------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            port = self._port
            if port is None:
                if self._stop.wait(1.0):
                    return
                self._reopen()
                continue
            try:
                data = port.read(max(1, port.in_waiting))  # returns at the first byte or the port's timeout
            except Exception as exc:  # noqa: BLE001 - serial.SerialException, OSError: the device went away
                self._port_failed(port, exc)
                continue
            if data:
                self.feed(data, self.clock())

    def _reopen(self) -> None:
        try:
            self._port = self._open_port()
            self.serial_open = True
            log.warning("sensor line reopened")
        except Exception:  # noqa: BLE001 - still gone: try again in a second
            self._port = None

    def _port_failed(self, port: SerialPort, exc: Exception) -> None:
        self.serial_errors += 1
        self.serial_open = False
        log.warning("sensor line read failed (%s): reopening every second", exc)
        try:
            port.close()
        except Exception:  # noqa: BLE001
            pass
        self._port = None

    def feed(self, data: bytes, arrival_s: float) -> list[SensorPacketResult]:
        """Bytes from the line (the reader thread calls this; tests may too)."""
        dropped = self.splitter.stats.oversize
        frames = self.splitter.feed(data)
        if self.splitter.stats.oversize != dropped:
            self.validator.bytes_dropped()
        out = []
        for frame in frames:
            try:
                packet = lc.decode_sensor_frame(frame)
            except LinkDecodeError as exc:
                result = self.validator.refused(arrival_s, exc.reason)
            else:
                result = self.validator.check(arrival_s, packet)
            out.append(result)
        if out:
            self._publish(out)
        return out

    def _publish(self, results: list[SensorPacketResult]) -> None:
        with self._lock:
            self._results.extend(results)
            for r in results:
                if not r.accepted:
                    continue
                if self._latest is not None:
                    self.superseded += 1
                self._latest = self._last_accepted = r
                self._arrivals.append(r.arrival_s)
                if r.good:
                    self._last_good = r
            if self._latest is not None:  # under the lock: a take() in between cannot leave it set for nothing
                self.new_sample.set()

    # --- what the control loop takes ----------------------------------------------------------
    def take(self) -> SensorPacketResult | None:
        """The newest accepted sample not yet taken (None: nothing new since the last call)."""
        with self._lock:
            latest, self._latest = self._latest, None
            self.new_sample.clear()
        return latest

    def drain(self) -> tuple[SensorPacketResult, ...]:
        """Every result since the last drain, oldest first (at most ``keep_results``)."""
        with self._lock:
            out = tuple(self._results)
            self._results.clear()
        return out

    def wait(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for a new accepted sample (the GIL is released)."""
        return self.new_sample.wait(timeout_s)

    def stats(self, now_s: float) -> dict[str, Any]:
        """The sensor line's part of :class:`LinkStats` at ``now_s`` (wall clock)."""
        v = self.validator
        with self._lock:
            arrivals = list(self._arrivals)
            accepted, good = self._last_accepted, self._last_good
            faults = dict(v.faults)
            counts = dict(v.counts)
        last = accepted.packet if accepted is not None else None
        span = arrivals[-1] - arrivals[0] if len(arrivals) > 1 else 0.0
        return dict(
            **counts, faults=faults, stuck=bool(accepted and accepted.faults & {Fault.depth_stuck, Fault.imu_stuck}),
            stuck_s=v.stuck_s, leak=bool(last is not None and last.flags & SensorFlags.LEAK),
            sensor_flags=int(last.flags) if last is not None else 0, last_seq=None if last is None else last.seq,
            rate_hz=(len(arrivals) - 1) / span if span > 0 else None,
            last_accepted_age_s=None if accepted is None else now_s - accepted.arrival_s,
            last_good_age_s=None if good is None else now_s - good.arrival_s,
            superseded=self.superseded, serial_open=self.serial_open, serial_errors=self.serial_errors,
            bytes_discarded=self.splitter.stats.bytes_discarded)
