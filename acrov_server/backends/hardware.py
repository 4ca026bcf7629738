"""The real AC-ROV: the sensor line (pyserial) and the thrusters' power stage (UDP), docs/hardware-link.md.

One :meth:`HardwareBackend.step` is one control period, as on the simulator: the newest
valid sensor packet -> the very :func:`~acrov_core.closed_loop.simulation.control_period` that
``acrov run`` uses (controller or manual wrench, allocation, saturation) -> one thrust
datagram. Nothing in it waits: the serial line is read by its own thread
(:class:`~.link.SensorLink`), which leaves only the newest sample in a slot; the datagram
goes out on a non-blocking socket and the power stage's status packets are read without
waiting. The loop may wait for the next packet (:meth:`wait_for_sample`), never past its
own deadline.

The depth rate is not measured (the board does not send it): it is estimated here, by the
simulator's own observer (:class:`~acrov_core.sensing.sensors.DepthRateEstimator`, the same gains).
A channel whose value is unusable this period (fault bit, NaN, out of range) holds its
last good value and the sample is marked ``valid=False``; a period without a new packet
holds the last sample likewise. Failsafes read :attr:`HardwareBackend.link` and
:attr:`HardwareBackend.period_results` after each step.
"""

from __future__ import annotations

import errno
import math
import os
import socket
import time
from collections import deque
from typing import Any, Callable
from urllib.parse import urlsplit

from acrov_core.sensing import link_codec as lc
from acrov_core.controllers.base import ControlLaw
from acrov_core.errors import UserError
from acrov_core.sensing.sample_check import SensorStatus
from acrov_core.sensing.sensors import DepthRateEstimator, alpha_beta_gains
from acrov_core.signals import Reference, SensorSample, Wrench
from acrov_core.closed_loop.plant_outputs import TrueState
from acrov_core.closed_loop.simulation import Frame, SimConfig, control_period

from .base import Backend
from .link import Fault, LinkLimits, LinkStats, SensorLink, SensorPacketResult, SerialPort

__all__ = ["HardwareBackend", "ThrustLink", "parse_udp_url", "open_serial", "DEFAULT_BAUD", "DEFAULT_TTL_S"]

DEFAULT_BAUD = 115200
#: The thrust packets' time to live (vehicle time): five periods at 10 Hz.
DEFAULT_TTL_S = 0.5
_SERIAL_READ_TIMEOUT_S = 0.05  # the reader thread checks for a stop this often when the line is silent


def parse_udp_url(text: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` -> (host, port); a :class:`UserError` (one line, exit 2) for anything else."""
    try:
        url = urlsplit(text)
        port = url.port
    except ValueError:
        port, url = None, None
    if url is None or url.scheme != "udp" or not url.hostname or port is None or port == 0 \
            or url.path not in ("", "/") or url.query or url.fragment:
        raise UserError(f"--thrusters {text!r}: expected udp://HOST:PORT (e.g. udp://192.168.0.20:5005)")
    return url.hostname, port


def open_serial(device: str, baud: int) -> Callable[[], SerialPort]:
    """A function opening ``device`` at ``baud`` (8N1, raw); the first call is checked here (exit 2 if it fails)."""
    import serial

    if not os.path.exists(device):
        raise UserError(f"--serial {device}: no such device (is the USB-RS485 adapter plugged in?)")

    def opener() -> SerialPort:
        return serial.Serial(device, baudrate=baud, timeout=_SERIAL_READ_TIMEOUT_S)

    try:
        opener().close()
    except (serial.SerialException, OSError, ValueError) as exc:
        raise UserError(f"--serial {device}: cannot open it ({exc})") from None
    return opener


class ThrustLink:
    """The UDP socket to the power stage: one non-blocking datagram out per period, status packets in."""

    def __init__(self, host: str, port: int, *, clock: Callable[[], float] = time.perf_counter) -> None:
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise UserError(f"--thrusters udp://{host}:{port}: cannot resolve {host!r} ({exc.strerror})") from None
        family, _, _, _, address = infos[0]
        self.address = address
        self.clock = clock
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.seq = 0
        self.sent = 0
        self.send_errors = 0
        self.status_received = 0
        self.status_errors = 0
        self.last_status: lc.StatusPacket | None = None
        self.last_status_s: float | None = None
        self.sent_at: float | None = None

    def send(self, packet: lc.ThrustPacket) -> bool:
        """Send one datagram now; never waits (a full buffer or no route is counted, the period goes on)."""
        try:
            self.sock.sendto(lc.encode_thrust(packet), self.address)
        except OSError:  # BlockingIOError, ECONNREFUSED from an earlier ICMP, ENETUNREACH...
            self.send_errors += 1
            return False
        self.sent_at = self.clock()
        self.sent += 1
        return True

    def next_seq(self) -> int:
        seq, self.seq = self.seq, (self.seq + 1) & 0xFFFF
        return seq

    def poll_status(self, limit: int = 16) -> None:
        """Read the status packets waiting (at most ``limit``), without waiting."""
        for _ in range(limit):
            try:
                data = self.sock.recv(512)
            except BlockingIOError:
                return
            except OSError as exc:  # ECONNREFUSED: nobody listens on the port (yet)
                if exc.errno != errno.ECONNREFUSED:
                    self.status_errors += 1
                continue
            try:
                status = lc.decode_status(data)
            except lc.LinkDecodeError:
                self.status_errors += 1
                continue
            self.status_received += 1
            self.last_status, self.last_status_s = status, self.clock()

    def stats(self, now_s: float) -> dict[str, Any]:
        st = self.last_status
        return dict(thrust_sent=self.sent, thrust_send_errors=self.send_errors,
                    status_received=self.status_received, status_errors=self.status_errors,
                    status_age_s=None if self.last_status_s is None else now_s - self.last_status_s,
                    status_lag=None if st is None else lc.seq_delta((self.seq - 1) & 0xFFFF, st.thrust_seq),
                    watchdog_tripped=None if st is None else bool(st.flags & lc.StatusFlags.WATCHDOG_TRIPPED),
                    power_stage_rx_errors=None if st is None else st.rx_errors)

    def close(self) -> None:
        self.sock.close()


class HardwareBackend(Backend):
    """The real vehicle on the link of docs/hardware-link.md (see the module docstring).

    Parameters
    ----------
    config : SimConfig
        The vehicle's parameters (limits, geometry, sensor period) from the scenario.
    controller : ControlLaw
        The depth-pitch controller.
    sensors : SensorLink
        The sensor line (its reader thread is started here).
    thrusters : ThrustLink
        The power stage's UDP socket.
    ttl_s : float
        Each thrust packet's time to live (vehicle time) [s].
    clock : callable
        The wall clock of the link's arrival times (``time.perf_counter``, the loop's).
    """

    name = "hardware"
    simulated = False
    paced = True

    def __init__(self, config: SimConfig, controller: ControlLaw, *, sensors: SensorLink, thrusters: ThrustLink,
                 ttl_s: float = DEFAULT_TTL_S, clock: Callable[[], float] = time.perf_counter) -> None:
        self._config = config
        self.controller: ControlLaw | None = controller
        self.sensors = sensors
        self.thrusters = thrusters
        self.ttl_s = ttl_s
        self.clock = clock
        self.pair = config.thrusters.vertical_pair()
        p = config.sensors
        self.estimator = DepthRateEstimator(*alpha_beta_gains(p.depth_rate_accel_std_mps2, p.depth_noise_m,
                                                              p.period_s), p.period_s)
        self._t = 0.0
        self._steps = 0
        self._applied = Wrench(0.0, 0.0)
        self._last_frame: Frame | None = None
        self._last_sample: SensorSample | None = None
        self._used: SensorPacketResult | None = None   # the sample behind the last good values
        self._depth_m = 0.0
        self._attitude: tuple[float, ...] = (0.0,) * 6
        self._output = (True, False)  # (armed, estop) for the thrust packets' flags
        self.stale_periods = 0
        self.fresh = False
        self.sample_age_s: float | None = None
        self.period_results: tuple[SensorPacketResult, ...] = ()
        self._good_t = self._depth_good_t = 0.0  # vehicle time of the last usable attitude and depth
        self._status = SensorStatus(0.0, False, True, True, False, (), 0.0, 0.0)
        self.link: LinkStats = LinkStats()
        #: (when sent, wall time from a packet's arrival to the datagram computed from it) [s], recent ones.
        self.latencies_s: deque[tuple[float, float]] = deque(maxlen=4_000)  # 400 s at 10 Hz: a health read sorts them
        sensors.start()

    @classmethod
    def open(cls, config: SimConfig, controller: ControlLaw, *, serial_device: str, baud: int = DEFAULT_BAUD,
             thrusters_url: str, ttl_s: float = DEFAULT_TTL_S, limits: LinkLimits | None = None) -> "HardwareBackend":
        """Open the serial device and the UDP socket; :class:`UserError` (exit 2) when either is wrong."""
        host, port = parse_udp_url(thrusters_url)
        opener = open_serial(serial_device, baud)
        thrust = ThrustLink(host, port)
        try:
            sensors = SensorLink(opener, limits=limits)
        except Exception:
            thrust.close()
            raise
        return cls(config, controller, sensors=sensors, thrusters=thrust, ttl_s=ttl_s)

    # --- the Backend interface --------------------------------------------------------------
    @property
    def config(self) -> SimConfig:
        return self._config

    @property
    def t_s(self) -> float:
        return self._t

    @property
    def applied(self) -> Wrench:
        return self._applied

    @property
    def last_frame(self) -> Frame | None:
        return self._last_frame

    def link_stats(self) -> LinkStats | None:
        return self.link

    def latencies_ms(self, window_s: float | None = None) -> list[float]:
        """Packet arrival to thrust datagram sent [ms], over the last ``window_s`` of wall time (all kept: None).

        Read by the web side: a copy of a deque the loop appends to (no lock needed in CPython).
        """
        recent = list(self.latencies_s)
        if window_s is not None and recent:
            recent = [x for x in recent if x[0] >= recent[-1][0] - window_s]
        return [lat * 1e3 for _, lat in recent]

    def set_output(self, *, armed: bool, estop: bool) -> None:
        self._output = (armed, estop)

    def wait_for_sample(self, timeout_s: float) -> bool:
        return self.sensors.wait(timeout_s)

    def set_controller(self, controller: ControlLaw, *, reference: Reference | None) -> None:
        if self._last_sample is not None:
            controller.engage(self._last_sample, self._applied, reference)
        self.controller = controller

    def step(self, *, reference: Reference | None, manual: Wrench | None,
             horizontal: tuple[float, float, float]) -> Frame:
        """One period: the newest sample, the controller, one thrust datagram (never waits)."""
        result = self.sensors.take()
        self.period_results = self.sensors.drain()
        self._status = self._verdict(result)
        sample = self._sample(result)
        self._last_sample = sample
        if reference is None:
            reference = Reference.hold(0.0, 0.0) if self._last_frame is None else self._last_frame.reference
        out = control_period(self.controller, sample, reference, manual=manual, horizontal=horizontal,
                             thrusters=self._config.thrusters, pair=self.pair)
        self._applied = out.applied
        self._send(out.allocation.thrust_n.tolist(), result)
        self.thrusters.poll_status()
        frame = Frame(t_s=self._t, sample=sample, truth=self._measured_state(sample), reference=reference,
                      wrench=out.wrench, applied=out.applied, allocation=out.allocation,
                      thrust_n=self._actual_thrust(out.allocation.thrust_n.tolist()), internals=out.internals)
        self._last_frame = frame
        self.link = self._stats()
        self._steps += 1
        self._t = self._steps * self.period_s
        return frame

    def close(self) -> None:
        """Stop the reader thread, close the serial device and the socket."""
        self.sensors.close()
        self.thrusters.close()

    @property
    def sensor_status(self) -> SensorStatus:
        return self._status

    # --- pieces of a step -----------------------------------------------------------------
    def _verdict(self, result: SensorPacketResult | None) -> SensorStatus:
        """This period's packet as the failsafes see it (a frozen depth counts as a failed one)."""
        t = self._t
        if result is None or result.packet is None or not result.accepted:
            return SensorStatus(t, False, False, False, self._status.leak, ("missing",), t - self._good_t,
                                t - self._depth_good_t)
        faults = result.faults
        depth_ok = result.depth_ok and Fault.depth_stuck not in faults
        if result.attitude_ok:
            self._good_t = t
        if depth_ok:
            self._depth_good_t = t
        reasons = tuple(sorted(f.value for f in faults if f is not Fault.leak))
        return SensorStatus(t, True, depth_ok, result.attitude_ok, Fault.leak in faults, reasons, t - self._good_t,
                            0.0 if depth_ok else t - self._depth_good_t)

    def zero_depth(self, offset_m: float) -> None:
        # The depth held for the controller moves with the zero (the link checks the raw packets).
        self._depth_m -= offset_m - self.depth_offset_m
        self.depth_offset_m = offset_m

    def _sample(self, result: SensorPacketResult | None) -> SensorSample:
        """The controller's sample: the new packet's usable channels, the last good values for the rest."""
        self.fresh = result is not None
        depth_new: float | None = None
        valid = False
        if result is not None and result.packet is not None:
            p = result.packet
            self._used = result
            self.sample_age_s = self.clock() - result.arrival_s
            if result.depth_ok:
                self._depth_m = depth_new = p.depth_m - self.depth_offset_m
            if result.attitude_ok:
                self._attitude = p.values()[1:]
            valid = result.good
        else:
            self.stale_periods += 1
            if self._used is not None:
                self.sample_age_s = self.clock() - self._used.arrival_s
        rate = self.estimator.update(depth_new)  # no new depth: it only predicts
        roll, pitch, yaw, droll, dpitch, dyaw = self._attitude
        return SensorSample(t_s=self._t, depth_m=self._depth_m, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw,
                            depth_rate_mps=rate, roll_rate_radps=droll, pitch_rate_radps=dpitch,
                            yaw_rate_radps=dyaw, valid=valid)

    def _send(self, thrust_n: list[float], result: SensorPacketResult | None) -> None:
        armed, estop = self._output
        flags = (lc.ThrustFlags.ARMED if armed and not estop else lc.ThrustFlags(0)) | \
            (lc.ThrustFlags.ESTOP if estop else lc.ThrustFlags(0))
        forces = tuple(max(-32.0, min(32.0, f)) if math.isfinite(f) else 0.0 for f in thrust_n)
        used = self._used.packet if self._used is not None and self._used.packet is not None else None
        packet = lc.ThrustPacket(seq=self.thrusters.next_seq(), sensor_seq=0 if used is None else used.seq,
                                 ttl_s=self.ttl_s, thrust_n=(forces[0], forces[1], forces[2], forces[3], forces[4],
                                                             forces[5]), flags=flags)
        if self.thrusters.send(packet) and result is not None and self.thrusters.sent_at is not None:
            sent = self.thrusters.sent_at
            self.latencies_s.append((sent, sent - result.arrival_s))

    def _actual_thrust(self, commanded: list[float]) -> list[float]:
        """What the power stage says it drives, when it said so within the TTL; else the command."""
        st, at = self.thrusters.last_status, self.thrusters.last_status_s
        if st is not None and at is not None and self.clock() - at <= self.ttl_s:
            return list(st.applied_n)
        return commanded

    def _measured_state(self, s: SensorSample) -> TrueState:
        # The hardware has no truth: the frame carries the measurement (never shown as truth).
        return TrueState(t_s=s.t_s, eta=(0.0, 0.0, s.depth_m, s.roll_rad, s.pitch_rad, s.yaw_rad), nu=(0.0,) * 6,
                         depth_m=s.depth_m, depth_rate_mps=s.depth_rate_mps, pitch_rate_radps=s.pitch_rate_radps)

    def _stats(self) -> LinkStats:
        now = self.clock()
        used = self._used.packet if self._used is not None else None
        return LinkStats(**self.sensors.stats(now), **self.thrusters.stats(now), sample_age_s=self.sample_age_s,
                         fresh=self.fresh, stale_periods=self.stale_periods,
                         sample_seq=None if used is None else used.seq,
                         sample_time_s=None if used is None else used.vehicle_time_s)
