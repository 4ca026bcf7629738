"""The ground station's MAVLink link to an ArduSub vehicle: one reader thread, the newest of each message.

The reader thread (never the control loop) reads the socket, keeps the newest ATTITUDE,
SCALED_PRESSURE2, SERVO_OUTPUT_RAW, HEARTBEAT, SYS_STATUS, VFR_HUD, GLOBAL_POSITION_INT and the STATUSTEXTs, answers nothing
but sends the GCS HEARTBEAT at 1 Hz of the vehicle's time. The loop's thread sends through :meth:`VehicleLink.send`
(a lock around pymavlink's packer, never a wait on the network: UDP sends do not block).
"""

from __future__ import annotations

import select
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from acrov_core.errors import UserError

__all__ = ["VehicleLink", "Received", "GCS_SYSTEM_ID", "GCS_COMPONENT_ID"]

#: MAV_GCS_SYSID's default (ArduSub accepts pilot input only from it).
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink2.MAV_COMP_ID_MISSIONPLANNER
_KEPT = ("ATTITUDE", "SCALED_PRESSURE2", "SERVO_OUTPUT_RAW", "HEARTBEAT", "SYS_STATUS", "VFR_HUD",
         "GLOBAL_POSITION_INT")


@dataclass(frozen=True, slots=True)
class Received:
    """A message and its arrival (the loop's wall clock, ``time.perf_counter``)."""

    msg: Any
    arrival_s: float
    count: int  # how many of this type arrived so far (tells a new one from the one seen before)


def _autopilot(heartbeat: Any) -> bool:
    """A HEARTBEAT from an autopilot (not a GCS, a companion computer's service or a camera)."""
    return bool(heartbeat.autopilot != mavlink2.MAV_AUTOPILOT_INVALID and heartbeat.type != mavlink2.MAV_TYPE_GCS)


class VehicleLink:
    """The MAVLink connection to the vehicle (see the module docstring).

    Parameters
    ----------
    url : str
        pymavlink's connection string (``udpin:0.0.0.0:14550``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``).
    clock : callable
        The wall clock of the arrival times.
    heartbeat_s : float
        Wall time between two GCS HEARTBEATs [s]: 1 s of the vehicle's time (``1 / time_scale`` when
        an emulated vehicle runs compressed, else its FS_GCS_TIMEOUT of 5 s trips at time scale 5).
    """

    def __init__(self, url: str, *, clock: Callable[[], float] = time.perf_counter, heartbeat_s: float = 1.0) -> None:
        try:
            self.conn = mavutil.mavlink_connection(url, source_system=GCS_SYSTEM_ID,
                                                   source_component=GCS_COMPONENT_ID, dialect="ardupilotmega")
        except Exception as exc:  # noqa: BLE001 - pymavlink raises anything from a bad URL
            raise UserError(f"--vehicle {url}: cannot open it ({exc})") from None
        self.url = url
        self.clock = clock
        self.heartbeat_s = heartbeat_s
        self._lock = threading.Lock()
        self._new = threading.Condition()
        self._latest: dict[str, Received] = {}
        self._counts: dict[str, int] = {}
        self.texts: deque[tuple[float, int, str]] = deque(maxlen=50)
        self.acks: deque[tuple[float, int, int]] = deque(maxlen=50)
        self.params: dict[str, float] = {}
        self.vehicle_system: int | None = None
        self.sent = 0
        self.send_errors = 0
        self.bad_data = 0
        self.foreign = 0  # messages from another system than the vehicle's (ignored)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ardusub-link", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        try:
            self.conn.close()
        except OSError:
            pass

    # --- out ------------------------------------------------------------------------------
    def send(self, msg: Any) -> bool:
        """Send now (never waits); False if the OS refused it (counted)."""
        try:
            with self._lock:
                self.conn.mav.send(msg)
        except OSError:
            self.send_errors += 1
            return False
        self.sent += 1
        return True

    @property
    def target(self) -> int:
        return self.vehicle_system or 1

    def command(self, command: int, *params: float) -> bool:
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        return self.send(mavlink2.MAVLink_command_long_message(self.target, 1, command, 0, *p))

    def heartbeat(self) -> bool:
        return self.send(mavlink2.MAVLink_heartbeat_message(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID,
                                                            0, 0, mavlink2.MAV_STATE_ACTIVE, 3))

    # --- in -------------------------------------------------------------------------------
    def latest(self, kind: str) -> Received | None:
        return self._latest.get(kind)

    def count(self, kind: str) -> int:
        return self._counts.get(kind, 0)

    def wait_for(self, kind: str, after: int, timeout_s: float) -> bool:
        """Wait until more than ``after`` messages of ``kind`` arrived (True) or ``timeout_s`` passed."""
        deadline = time.monotonic() + timeout_s
        with self._new:
            while self._counts.get(kind, 0) <= after:
                rest = deadline - time.monotonic()
                if rest <= 0:
                    return False
                self._new.wait(rest)
        return True

    def _run(self) -> None:
        next_heartbeat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_heartbeat:
                next_heartbeat = now + self.heartbeat_s
                self.heartbeat()
            try:
                fd = self.conn.port.fileno()
                ready, _, _ = select.select([fd], [], [], min(0.05, max(0.0, next_heartbeat - now)))
            except (OSError, ValueError):
                return
            if not ready:
                continue
            for _ in range(64):
                try:
                    msg = self.conn.recv_msg()
                except (OSError, mavlink2.MAVError):
                    self.bad_data += 1
                    break
                if msg is None:
                    break
                self._take(msg)

    def _take(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.bad_data += 1
            return
        arrival = self.clock()
        if kind == "HEARTBEAT" and not _autopilot(msg):
            return  # a ground station, BlueOS' companion services, a camera: not the vehicle's autopilot
        if kind == "HEARTBEAT" and self.vehicle_system is None:
            self.vehicle_system = msg.get_srcSystem()  # the first autopilot heard is the one flown
        if self.vehicle_system is not None and msg.get_srcSystem() != self.vehicle_system:
            self.foreign += 1  # another system on the network or the router: never taken for the vehicle's
            return
        if kind == "STATUSTEXT":
            self.texts.append((arrival, int(msg.severity), str(msg.text)))
        elif kind == "COMMAND_ACK":
            self.acks.append((arrival, int(msg.command), int(msg.result)))
        elif kind == "PARAM_VALUE":
            self.params[str(msg.param_id)] = float(msg.param_value)
        if kind not in _KEPT and kind not in ("STATUSTEXT", "COMMAND_ACK", "PARAM_VALUE"):
            return
        with self._new:
            n = self._counts.get(kind, 0) + 1
            self._counts[kind] = n
            self._latest[kind] = Received(msg, arrival, n)
            self._new.notify_all()
