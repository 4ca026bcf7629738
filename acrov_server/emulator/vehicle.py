"""The emulated AC-ROV: our physics behind the real link's wire formats.

The vehicle side of docs/hardware-link.md, with the testbed's two boards:

- the **sensor board** sends a sensor packet every sensor period (100 ms) of vehicle time on
  a pseudo-terminal (its slave's name is the serial device the server opens), built from
  :meth:`acrov_core.closed_loop.simulation.Plant.sample` (the simulator's noise, quantisation, latency);
- the **power stage** takes thrust datagrams on a UDP port, applies the newest, zeroes its
  outputs when a command's TTL runs out (its watchdog) and answers each datagram with a
  status packet.

Threads (nothing here waits on the control API, which runs in uvicorn's loop): the physics
(one plant step of 10 ms of vehicle time per wake-up, paced at ``time_scale`` against the
wall clock), the UDP receiver, and one delivery thread per direction of the tether
(:class:`~.faults.FaultyLine`).
"""

from __future__ import annotations

import errno
import logging
import math
import os
import random
import socket
import threading
import time
import tty
from dataclasses import dataclass, replace
from typing import Any

from acrov_core.sensing import link_codec as lc
from acrov_core.plant.environment import EventSchedule
from acrov_core.sensing.sensor_faults import RANGE_DEPTH_M, RANGE_PITCH_RAD
from acrov_core.closed_loop.simulation import Plant, SimConfig

from .faults import FaultBoard, FaultKind, FaultyLine

__all__ = ["EmulatedVehicle", "PowerStage", "flip_random_bit"]

log = logging.getLogger("acrov.emulator")

#: The physics falls this far behind the wall clock (vehicle seconds) before it gives up catching up.
_MAX_BEHIND_S = 0.5


def flip_random_bit(packet: bytes, rng: random.Random) -> bytes:
    """``packet`` with one bit flipped (``corrupt``): the receiver's CRC must refuse it."""
    i = rng.randrange(len(packet) * 8)
    data = bytearray(packet)
    data[i // 8] ^= 1 << (i % 8)
    return bytes(data)


def _saturate(value: float, lsb: float, bits: int) -> float:
    """What firmware does with a value its field cannot hold: the nearest one it can (NaN stays NaN)."""
    if math.isnan(value):
        return value
    top = ((1 << (bits - 1)) - 1) * lsb
    return max(-top, min(top, value))


@dataclass(slots=True)
class PowerStage:
    """The Rabbit module's state: the command it applies and its watchdog (vehicle time)."""

    command_n: tuple[float, ...] = (0.0,) * 6
    last_seq: int | None = None
    last_sensor_seq: int = 0
    deadline_t_s: float = 0.0
    armed: bool = False
    watchdog_tripped: bool = False
    watchdog_trips: int = 0
    received: int = 0
    applied: int = 0
    stale: int = 0          # older or repeated sequence numbers dropped
    rx_errors: int = 0      # datagrams refused (CRC, length, version, kind)
    status_seq: int = 0

    @property
    def output_n(self) -> tuple[float, ...]:
        return self.command_n if self.armed and not self.watchdog_tripped else (0.0,) * 6


class EmulatedVehicle:
    """The vehicle, its sensor board and its power stage, on a pty and a UDP port (see the module docstring).

    Parameters
    ----------
    config : SimConfig
        The physics (the scenario's; plant files will come in through the same place).
    events : EventSchedule or None
        The scenario's impacts and buoyancy changes.
    seed : int
        Sensor noise and the faults' random draws.
    time_scale : float
        Vehicle seconds per wall-clock second.
    thrust_port : int
        UDP port of the power stage (0: a free one).
    host : str
        Address the power stage listens on (loop-back by default).
    status : bool
        Answer each thrust datagram with a status packet.
    """

    def __init__(self, config: SimConfig, *, events: EventSchedule | None = None, seed: int = 0,
                 time_scale: float = 1.0, thrust_port: int = 0, host: str = "127.0.0.1", status: bool = True) -> None:
        self.config = config
        self.time_scale = time_scale
        self.status_enabled = status
        self.plant = Plant(config, seed=seed, events=events)
        self.faults = FaultBoard(lambda: self.plant.t_s)
        self.power = PowerStage()
        self._lock = threading.Lock()  # the power stage's state (UDP thread vs physics thread)
        self._stop = threading.Event()
        self.sensor_seq = 0
        self.sensor_sent = 0
        self.tx_overflow = 0  # bytes the pty could not take (nobody reading)
        self._stuck: lc.SensorPacket | None = None
        self._peer: tuple[str, int] | None = None
        rng = random.Random(seed)
        # The pty: the slave stays open here too, so the device outlives a server that closes it
        # (a restarted server opens it again); raw, so no byte is translated (CR/LF, echo).
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self._master)
        os.set_blocking(self._master, False)
        self.serial_device = os.ttyname(self._slave)
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.udp.bind((host, thrust_port))
        except OSError:
            self._close_fds()
            raise
        self.udp.settimeout(0.1)
        self.thrust_port: int = self.udp.getsockname()[1]
        self.sensor_line = FaultyLine("sensor", self.faults, self._write_frame, time_scale=time_scale,
                                      rng=random.Random(rng.random()), corrupt=flip_random_bit)
        self.thrust_line = FaultyLine("thrust", self.faults, self._power_stage_receive, time_scale=time_scale,
                                      rng=random.Random(rng.random()), corrupt=flip_random_bit)
        self._rng = rng
        self._threads = [threading.Thread(target=self._physics, name="emulator-physics", daemon=True),
                         threading.Thread(target=self._udp_receive, name="emulator-udp", daemon=True)]

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> "EmulatedVehicle":
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        """Stop every thread and release the pty and the port."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self.sensor_line.close()
        self.thrust_line.close()
        self._close_fds()

    def _close_fds(self) -> None:
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self.udp.close()

    # --- the sensor board -----------------------------------------------------------------
    def _write_serial(self, frame: bytes) -> None:
        try:
            written = os.write(self._master, frame)
        except OSError as exc:  # nobody reads and the pty is full: the bytes are lost, as on a line
            if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EIO):
                raise
            written = 0
        self.tx_overflow += len(frame) - written

    def _write_frame(self, packet: bytes) -> None:
        self._write_serial(lc.cobs_encode(packet) + b"\x00")

    def inject_garbage(self, data: bytes) -> None:
        """Raw bytes on the serial line between two packets (the line's noise; tests of resynchronisation)."""
        self._write_serial(data)

    def _sensor_packet(self) -> lc.SensorPacket:
        s = self.plant.sample()
        packet = lc.SensorPacket(
            seq=self.sensor_seq, vehicle_time_s=self.plant.t_s,
            depth_m=_saturate(s.depth_m, lc.DEPTH_LSB_M, 32), roll_rad=_saturate(s.roll_rad, lc.ANGLE_LSB_RAD, 16),
            pitch_rad=_saturate(s.pitch_rad, lc.ANGLE_LSB_RAD, 16), yaw_rad=_saturate(s.yaw_rad, lc.ANGLE_LSB_RAD, 16),
            roll_rate_radps=_saturate(s.roll_rate_radps, lc.RATE_LSB_RADPS, 16),
            pitch_rate_radps=_saturate(s.pitch_rate_radps, lc.RATE_LSB_RADPS, 16),
            yaw_rate_radps=_saturate(s.yaw_rate_radps, lc.RATE_LSB_RADPS, 16),
            flags=lc.SensorFlags.BOOT if self.plant.t_s < 1.0 else lc.SensorFlags(0))
        return self._sensor_faults(packet)

    def _sensor_faults(self, p: lc.SensorPacket) -> lc.SensorPacket:
        board = self.faults
        stuck = board.find(FaultKind.sensor_stuck)
        if stuck is None:
            self._stuck = None
        else:
            self._stuck = self._stuck or p
            s = self._stuck
            p = replace(s, seq=p.seq, vehicle_time_s=p.vehicle_time_s, flags=p.flags)
        if self._hit(FaultKind.sensor_nan):
            nan = math.nan
            p = replace(p, depth_m=nan, roll_rad=nan, pitch_rad=nan, yaw_rad=nan, roll_rate_radps=nan,
                        pitch_rate_radps=nan, yaw_rate_radps=nan)
        if self._hit(FaultKind.sensor_range):
            p = replace(p, depth_m=RANGE_DEPTH_M, pitch_rad=RANGE_PITCH_RAD)
        flags = p.flags
        if board.find(FaultKind.depth_fault) is not None:
            flags |= lc.SensorFlags.PRESSURE_FAULT
        if board.find(FaultKind.leak) is not None:
            flags |= lc.SensorFlags.LEAK
        return replace(p, flags=flags)

    def _hit(self, kind: FaultKind) -> bool:
        f = self.faults.find(kind)
        return f is not None and (f.rate >= 1.0 or self._rng.random() < f.rate)

    def _send_sensor_packet(self) -> None:
        packet = self._sensor_packet()
        self.sensor_seq = (self.sensor_seq + 1) & 0xFFFF  # a packet lost on the line still used its number
        self.sensor_sent += 1
        # ``corrupt`` flips a bit of the packet before framing, so the CRC (not COBS) must catch it.
        payload = lc.encode_sensor(packet)
        self.sensor_line.submit(payload)

    # --- the power stage ------------------------------------------------------------------
    def _udp_receive(self) -> None:
        while not self._stop.is_set():
            try:
                data, peer = self.udp.recvfrom(2048)
            except socket.timeout:
                continue
            except OSError:
                return
            self._peer = peer
            self.thrust_line.submit(data)

    def _power_stage_receive(self, data: bytes) -> None:
        """One datagram reaches the power stage (after the tether's faults)."""
        if self.faults.find(FaultKind.power_stage_freeze) is not None:
            return  # hung: it neither applies nor answers
        with self._lock:
            ps = self.power
            ps.received += 1
            try:
                cmd = lc.decode_thrust(data)
            except lc.LinkDecodeError:
                ps.rx_errors += 1
                return
            if ps.last_seq is not None and lc.seq_delta(cmd.seq, ps.last_seq) <= 0:
                ps.stale += 1
                return
            ps.last_seq, ps.last_sensor_seq = cmd.seq, cmd.sensor_seq
            ps.command_n = cmd.thrust_n
            ps.armed = bool(cmd.flags & lc.ThrustFlags.ARMED)
            ps.deadline_t_s = self.plant.t_s + cmd.ttl_s
            ps.watchdog_tripped = False
            ps.applied += 1
            status = self._status_packet() if self.status_enabled else None
        if status is not None and self._peer is not None and self.faults.find(FaultKind.link_cut) is None:
            try:
                self.udp.sendto(status, self._peer)
            except OSError:
                pass

    def _status_packet(self) -> bytes:
        ps = self.power
        ps.status_seq = (ps.status_seq + 1) & 0xFFFF
        flags = (lc.StatusFlags.WATCHDOG_TRIPPED if ps.watchdog_tripped else lc.StatusFlags(0)) | \
            (lc.StatusFlags.ARMED if ps.armed else lc.StatusFlags(0))
        out = ps.output_n
        return lc.encode_status(lc.StatusPacket(seq=ps.status_seq, thrust_seq=ps.last_seq or 0,
                                                applied_n=(out[0], out[1], out[2], out[3], out[4], out[5]),
                                                flags=flags, rx_errors=ps.rx_errors))

    def _watchdog(self) -> tuple[float, ...]:
        """The outputs for the next plant step; the TTL runs out here (a frozen power stage keeps its outputs)."""
        with self._lock:
            ps = self.power
            frozen = self.faults.find(FaultKind.power_stage_freeze) is not None
            if not frozen and not ps.watchdog_tripped and ps.last_seq is not None \
                    and self.plant.t_s >= ps.deadline_t_s:
                ps.watchdog_tripped = True
                ps.watchdog_trips += 1
            return ps.output_n

    # --- physics --------------------------------------------------------------------------
    def _physics(self) -> None:
        dt = self.config.plant_dt_s
        per_packet = max(1, int(round(self.config.sensors.period_s / dt)))
        wall_dt = dt / self.time_scale
        steps = 0
        start = time.monotonic()
        try:
            while not self._stop.is_set():
                if steps % per_packet == 0:
                    self._send_sensor_packet()
                self.plant.advance(dt, list(self._watchdog()))
                steps += 1
                due = start + steps * wall_dt
                rest = due - time.monotonic()
                if rest > 0:
                    time.sleep(rest)
                elif -rest * self.time_scale > _MAX_BEHIND_S:  # the machine stalled: carry on from now
                    start = time.monotonic() - steps * wall_dt
        except Exception:  # the emulator's own bug: say so, the control API still answers
            log.exception("emulator physics failed")

    # --- what the control API reads -------------------------------------------------------
    def truth(self) -> dict[str, Any]:
        """The plant's true state and what the power stage applies (``GET /truth``)."""
        tr = self.plant.truth()
        with self._lock:
            ps = self.power
            power = {"command_n": list(ps.command_n), "output_n": list(ps.output_n), "armed": ps.armed,
                     "watchdog_tripped": ps.watchdog_tripped, "watchdog_trips": ps.watchdog_trips,
                     "last_thrust_seq": ps.last_seq, "last_sensor_seq": ps.last_sensor_seq,
                     "received": ps.received, "applied": ps.applied, "stale": ps.stale, "rx_errors": ps.rx_errors,
                     "frozen": self.faults.find(FaultKind.power_stage_freeze) is not None}
        return {"t_s": tr.t_s, "depth_m": tr.depth_m, "pitch_rad": tr.pitch_rad, "roll_rad": tr.roll_rad,
                "yaw_rad": tr.yaw_rad, "x_m": tr.x_m, "y_m": tr.y_m, "depth_rate_mps": tr.depth_rate_mps,
                "pitch_rate_radps": tr.pitch_rate_radps, "thrust_n": list(self.plant.thrust_n),
                "power_stage": power, "sensor_seq": self.sensor_seq, "sensor_sent": self.sensor_sent,
                "tx_overflow_bytes": self.tx_overflow,
                "lines": {"sensor": dict(self.sensor_line.counts), "thrust": dict(self.thrust_line.counts)}}
