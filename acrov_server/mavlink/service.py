"""The MAVLink endpoint of the server: a thread of its own with its own event loop.

The thread (``acrov-mavlink``, niced) reads the frame the control loop publishes
(``Runtime.latest``: no work is added to the loop) and submits commands through
:meth:`Runtime.command`, the REST routes' path. Nothing here runs on the control loop's
thread or the web's event loop; every input is bounded (:mod:`.transport`), every peer's
writes wait in a queue of :data:`WRITE_QUEUE` (more are dropped), and MANUAL_CONTROL keeps
only the latest input per peer.

Reads (streams, parameter lists) go to every peer, except that a listening endpoint on a
non-loopback address serves signed peers only unless ``--public-reads``. Writes need
MAVLink 2 signing with SHA-256 of the pilot token; an unsigned one is ignored with a
STATUSTEXT at most every :data:`NOTICE_EVERY_S` saying the link is read-only.

What ground stations ask for on their own, over and over while connected (the home
position, messages, stream intervals, FTP), is a read (:data:`READ_COMMANDS`): answered to
every reader, signed or not, as ArduPilot answers it, with a COMMAND_ACK or an FTP NAK and
never a STATUSTEXT. A refusal's STATUSTEXT goes to a station once per command and reason
within :data:`NOTICE_EVERY_S` (an UNSUPPORTED command's once per station); an alert's raising
that is not critical is not repeated within that time either (:mod:`.alert_notices`).
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import threading
import time
from typing import TYPE_CHECKING, Any, Awaitable, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from acrov_core.errors import UserError
from acrov_core.plant.thrusters import vertical_thrusters

from acrov_server.control.pilot_input import PilotCommand
from acrov_server.control.prearm import failed
from acrov_server.control.refusals import PrearmRefused
from acrov_server.addresses import EndpointUrl, parse_endpoint
from .alert_notices import AlertNotices
from .arming import arming_check_value, prearm_failing
from .commands import BUTTONS, LOCAL_IGNORE_REQUIRED, VehicleCommands, depth_from_global, depth_from_local, \
    pilot_command, pitch_from_attitude, result_of, unknown_param_text
from .params import ParamSpec, failsafe_specs, gain_specs, prearm_specs, vehicle_specs
from .ftp import nak_payload
from .signing import SignedStreams, bad_signature, signing_key
from .streams import StreamRates, VehicleInfo, alert_texts, attitude, depth_messages, heartbeat, named_values, \
    servo_output, statustexts, sys_status
from .transport import Endpoint, Peer, open_endpoint

from .vehicle_runtime import VehicleRuntime

__all__ = ["MavlinkService", "WRITES", "READ_COMMANDS", "REQUESTABLE", "NOTICE_EVERY_S", "UPDATE_EVERY_S", "WRITE_QUEUE", "PEER_IDLE_S"]

log = logging.getLogger("acrov.mavlink")

#: Messages that change something: they need a signature.
WRITES = frozenset({"COMMAND_LONG", "COMMAND_INT", "SET_MODE", "MANUAL_CONTROL", "PARAM_SET",
                    "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET",
                    "RC_CHANNELS_OVERRIDE", "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT",
                    "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "PARAM_EXT_SET", "SET_HOME_POSITION",
                    "SET_GPS_GLOBAL_ORIGIN"})
#: Commands that only ask for something to be sent (or for a stream rate, which is fixed here):
#: answered to any peer that may read, signed or not, never with a STATUSTEXT.
READ_COMMANDS = frozenset({mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                           mavlink2.MAV_CMD_GET_HOME_POSITION, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                           mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION,
                           mavlink2.MAV_CMD_REQUEST_CAMERA_INFORMATION, mavlink2.MAV_CMD_REQUEST_CAMERA_SETTINGS,
                           mavlink2.MAV_CMD_REQUEST_STORAGE_INFORMATION,
                           mavlink2.MAV_CMD_REQUEST_FLIGHT_INFORMATION})
#: MAV_CMD_REQUEST_MESSAGE: the messages sent on request (the streams and AUTOPILOT_VERSION); any other is
#: FAILED, as ArduPilot answers a message it has no sender for (HOME_POSITION among them: no position, no home).
REQUESTABLE = frozenset({mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
                         mavlink2.MAVLINK_MSG_ID_SYS_STATUS, mavlink2.MAVLINK_MSG_ID_ATTITUDE,
                         mavlink2.MAVLINK_MSG_ID_VFR_HUD, mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                         mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2, mavlink2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW})
#: AUTOPILOT_VERSION.capabilities: MAVLink 2 (and its signing, which has no bit), the parameter protocol
#: with float values cast from their type, COMMAND_INT, the three targets, flight termination (the
#: e-stop). Not: missions, fences, rally points, FTP, terrain, compass calibration.
CAPABILITIES = (mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink2.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION)
NOTICE_EVERY_S = 60.0
#: COMPONENT_ARM_DISARM's param2 that forces the arm past failed pre-arm checks (ArduPilot's 21196): the
#: simulator only here (the supervisor refuses it on hardware).
FORCE_ARM_MAGIC = 21196
UPDATE_EVERY_S = 10.0
WRITE_QUEUE = 16
PEER_IDLE_S = 60.0  # a UDP peer not heard for this long is forgotten (its lease expires on its own)
_NICE = 5
_TICK_S = 0.02
_COMMAND_NAMES = {int(v): k for k, v in vars(mavlink2).items() if k.startswith("MAV_CMD_") and isinstance(v, int)}


#: PARAM_VALUE's param_index of a value sent unasked (ArduPilot's GCS::send_parameter_value: -1 as uint16).
UNKNOWN_PARAM_INDEX = 65535

class MavlinkService:
    """The ``--mavlink`` endpoints: sockets bound at construction, the thread started by :meth:`start`."""

    def __init__(self, runtime: VehicleRuntime, urls: tuple[str, ...], *, system_id: int, component_id: int,
                 public_reads: bool, rates: StreamRates | None = None) -> None:
        self.runtime = runtime
        self.system_id = system_id
        self.component_id = component_id
        self.rates = rates or StreamRates()
        self.commands = VehicleCommands(runtime)
        self.info = VehicleInfo(thrust_limit_n=runtime.config.thrusters.limit_n, boot_monotonic=time.monotonic(),
                                vertical=vertical_thrusters(runtime.config.thrusters))
        self.urls: list[EndpointUrl] = [parse_endpoint(u) for u in urls]
        streams = SignedStreams()
        key = signing_key(runtime.settings.token)
        self.endpoints: list[Endpoint] = []
        for url in self.urls:
            try:
                self.endpoints.append(open_endpoint(url, streams=streams, key=key, system_id=system_id,
                                                    component_id=component_id, public_reads=public_reads))
            except OSError as exc:
                self.close()
                raise UserError(f"--mavlink {url}: cannot open it: {exc.strerror or exc}") from None
        self.ignored_writes = 0
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._queues: dict[Peer, asyncio.Queue[Callable[[], Awaitable[None]]]] = {}
        self._manual: dict[Peer, PilotCommand] = {}
        self._alerts: dict[str, str] = {}
        self._alert_notices = AlertNotices(repeat_after_s=NOTICE_EVERY_S, update_every_s=UPDATE_EVERY_S)
        self._last_seq = -1
        self._due: dict[str, float] = {}
        self._started = threading.Event()

    # --- lifecycle ---------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._main, name="acrov-mavlink", daemon=True)
        self._thread.start()
        self._started.wait(timeout=10.0)

    def stop(self, timeout_s: float = 10.0) -> None:
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(stop.set)
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)
            if self._thread.is_alive():
                log.error("the MAVLink thread did not stop within %g s", timeout_s)
        self.close()

    def close(self) -> None:
        for endpoint in self.endpoints:
            for peer in list(endpoint.peers.values()):
                self.commands.release(peer)
            endpoint.close()

    def _main(self) -> None:
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), _NICE)  # the control loop comes first
        except (OSError, AttributeError):
            pass
        asyncio.run(self._run())

    async def _run(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        for endpoint in self.endpoints:
            endpoint.on_forget = self._forgotten
            await endpoint.start(self._loop, self._deliver)
        self._started.set()
        try:
            while not self._stop.is_set():
                self._tick(time.monotonic())
                try:
                    await asyncio.wait_for(self._stop.wait(), timeout=_TICK_S)
                except asyncio.TimeoutError:
                    pass
        finally:
            for endpoint in self.endpoints:
                endpoint.close()
            tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    # --- what the vehicle sends ----------------------------------------------------------------
    def _readers(self) -> list[Peer]:
        return [p for e in self.endpoints for p in e.peers.values() if p.valid and p.may_read]

    def _every(self, name: str, hz: float, now: float) -> bool:
        due = self._due.get(name, 0.0)
        if now < due:
            return False
        self._due[name] = max(due + 1.0 / hz, now - 0.5 / hz) if due else now + 1.0 / hz
        return True

    def _tick(self, now: float) -> None:
        self._forget_idle(now)
        frame = self.runtime.latest
        peers = self._readers()
        if frame is None or not peers:
            if frame is not None:
                self._alerts = {a.code: a.message for a in frame.alerts}
            return
        rates = self.rates
        out: list[Any] = []
        heartbeat_due = self._every("heartbeat", rates.heartbeat_hz, now)
        if self._every("sys_status", rates.sys_status_hz, now):
            out.append(self._sys_status(frame))
        if frame.seq != self._last_seq and self._every("attitude", rates.attitude_hz, now):
            self._last_seq = frame.seq
            out.append(attitude(frame, self.info, now))
        if self._every("depth", rates.depth_hz, now):
            out.extend(depth_messages(frame, self.info, now))
        if self._every("servo", rates.servo_hz, now):
            out.append(servo_output(frame, self.info, now))
        if self._every("named", rates.named_hz, now):
            out.extend(named_values(frame, self.info, now))
        up = {a.code for a in frame.alerts}
        texts = [(severity, text) for severity, text, code, raised in alert_texts(self._alerts, frame)
                 if self._alert_notices.due(code, severity, text, now, raised=raised, cleared=code not in up)]
        self._alerts = {a.code: a.message for a in frame.alerts}
        for peer in peers:
            if not peer.introduced:
                self._introduce(peer)
            if heartbeat_due:
                peer.send(heartbeat(frame, guided=peer.guided))
            for msg in out:
                peer.send(msg)
            for severity, text in texts:
                self._text(peer, severity, text)

    def _introduce(self, peer: Peer) -> None:
        """ARMING_CHECK, unasked, before a station's first HEARTBEAT from us.

        A station that connects to an armed vehicle judges its arming checks at that first
        HEARTBEAT, before it has read any parameter: MAVProxy then reads a missing ARMING_CHECK
        as off and says "Arming checks disabled". ArduPilot sends PARAM_VALUE unasked too (when
        a parameter changes), with the index -1 (65535, "unknown"), as here: a station keeps the
        value without counting it as one of the list it is loading (MAVProxy then still fetches
        the whole list at once, not the other 23 one by one).
        """
        peer.introduced = True
        _, gains, specs = self._params()
        spec = next(spec for spec in specs if spec.name == "ARMING_CHECK")
        peer.send(peer.parser.param_value_encode(spec.name.encode(), self._value(spec, gains), spec.mav_type,
                                                 len(specs), UNKNOWN_PARAM_INDEX))

    def _sys_status(self, frame: Any) -> Any:
        # The frame's checks and the loop's pre-dive checks (the snapshot's, published while disarmed).
        prearm_ok = not prearm_failing(frame) and not failed(self.runtime.snapshot.prearm)
        return sys_status(frame, prearm_ok=prearm_ok, prearm_enabled=arming_check_value(
            prearm=self.runtime.settings.prearm_settings()) != 0)

    def _forget_idle(self, now: float) -> None:
        for endpoint in self.endpoints:
            if endpoint.url.kind != "udpin":
                continue
            for peer in [p for p in endpoint.peers.values() if now - p.last_heard > PEER_IDLE_S]:
                endpoint.forget(peer)

    def _forgotten(self, peer: Peer) -> None:
        """A peer is gone: its queue, its pending input and its tasks go with it."""
        self._queues.pop(peer, None)
        self._manual.pop(peer, None)
        for task in list(peer.tasks):
            task.cancel()

    def _text(self, peer: Peer, severity: int, text: str) -> None:
        peer.chunk_id = (peer.chunk_id + 1) & 0xFFFF or 1
        for msg in statustexts(severity, text, chunk_id=peer.chunk_id):
            peer.send(msg)

    def _notice(self, peer: Peer, kind: str, severity: int, text: str, every_s: float = NOTICE_EVERY_S) -> None:
        if peer.notice_due(kind, every_s):
            self._text(peer, severity, text)

    # --- what it receives ------------------------------------------------------------------------
    def _deliver(self, peer: Peer, data: bytes) -> None:
        msgs = peer.parser.parse_buffer(data) or []
        for msg in msgs:
            try:
                self._handle(peer, msg)
            except Exception:  # a bug in one message's handling must not stop the endpoint
                log.exception("MAVLink message %s from %s", msg.get_type(), peer.name)

    def _handle(self, peer: Peer, msg: Any) -> None:
        endpoint = peer.endpoint
        kind = msg.get_type()
        if kind == "BAD_DATA":
            endpoint.counters.bad_data += 1
            return
        endpoint.counters.messages_in += 1
        if kind == "SETUP_SIGNING":  # signed or not, from anyone: the key never travels
            self._notice(peer, "setup_signing", mavlink2.MAV_SEVERITY_WARNING,
                         "SETUP_SIGNING refused: it would carry the key in clear. Set the key on the ground "
                         "station: SHA-256 of the pilot token (MAVProxy: signing key TOKEN)")
            return
        if bad_signature(msg):
            endpoint.counters.bad_signatures += 1
            self._notice(peer, "bad_signature", mavlink2.MAV_SEVERITY_WARNING,
                         "signature refused (wrong key or replayed): the key is SHA-256 of the pilot token")
            return
        if not peer.valid:
            peer.valid = True
            header = msg.get_header()
            peer.system_id, peer.component_id = header.srcSystem, header.srcComponent
        if msg._signed:
            if not peer.signed:
                peer.signed = True
                peer.parser.sign_from_now()
            self.commands.beat(peer)
        if kind in ("COMMAND_LONG", "COMMAND_INT") and self._for_us(msg):
            if getattr(msg, "confirmation", 0) > 0:  # the station re-sent it: our answer did not come in time
                endpoint.counters.retried_commands += 1
                peer.note_retry(int(msg.command))
            if int(msg.command) in READ_COMMANDS:
                if peer.may_read:
                    self._read_command(peer, msg)
                return
        if kind == "FILE_TRANSFER_PROTOCOL":
            if peer.may_read and self._for_us(msg):
                header = msg.get_header()
                peer.send(peer.parser.file_transfer_protocol_encode(msg.target_network, header.srcSystem,
                                                                    header.srcComponent, nak_payload(msg.payload)))
            return
        if kind in WRITES:
            if not self._for_us(msg):
                return
            if not msg._signed:
                self.ignored_writes += 1
                endpoint.counters.unsigned_writes += 1
                self._notice(peer, "read_only", mavlink2.MAV_SEVERITY_WARNING,
                             "this link is read-only: commands need MAVLink 2 signing with the pilot token's key")
                return
            self._write(peer, kind, msg)
            return
        if not peer.may_read:
            return
        if kind == "HEARTBEAT" and msg.type == mavlink2.MAV_TYPE_GCS:
            peer.system_id, peer.component_id = msg.get_srcSystem(), msg.get_srcComponent()
        elif kind == "PARAM_REQUEST_LIST" and self._for_us(msg):
            if peer.notice_due("param_list", 1.0):  # one list a second: a request is 40 answers
                self._spawn(peer, self._send_param_list(peer))
        elif kind == "PARAM_REQUEST_READ" and self._for_us(msg):
            self._param_read(peer, msg)
        elif kind == "MISSION_REQUEST_LIST" and self._for_us(msg):
            peer.send(peer.parser.mission_count_encode(peer.system_id, peer.component_id, 0,
                                                       getattr(msg, "mission_type", 0)))

    def _for_us(self, msg: Any) -> bool:
        target = getattr(msg, "target_system", 0)
        return target in (0, self.system_id)

    def _spawn(self, peer: Peer, coro: Awaitable[None]) -> None:
        task = asyncio.ensure_future(coro)
        peer.tasks.add(task)
        task.add_done_callback(peer.tasks.discard)

    # --- writes ----------------------------------------------------------------------------
    def _write(self, peer: Peer, kind: str, msg: Any) -> None:
        if kind == "MANUAL_CONTROL":
            self._manual_control(peer, msg)
            return
        if kind == "COMMAND_LONG" or kind == "COMMAND_INT":
            if msg.command == mavlink2.MAV_CMD_DO_FLIGHTTERMINATION and msg.param1 >= 0.5:
                self.commands.estop()  # at once: never behind other writes
                self._ack(peer, msg.command, int(mavlink2.MAV_RESULT_ACCEPTED))
                return
            self._queue(peer, lambda: self._command(peer, msg))
        elif kind == "SET_MODE":
            if not msg.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._ack(peer, mavlink2.MAVLINK_MSG_ID_SET_MODE, int(mavlink2.MAV_RESULT_UNSUPPORTED),
                          "SET_MODE: only custom (ArduSub) modes are flown: set MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
                return
            self._queue(peer, lambda: self._acked(peer, mavlink2.MAVLINK_MSG_ID_SET_MODE,
                                                  lambda: self.commands.set_mode(peer, msg.custom_mode)))
        elif kind == "PARAM_SET":
            self._queue(peer, lambda: self._param_set(peer, msg))
        elif kind in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET"):
            self._queue(peer, lambda: self._target(peer, kind, msg))
        else:
            self._notice(peer, f"unsupported_{kind}", mavlink2.MAV_SEVERITY_WARNING,
                         f"{kind} is not supported by this vehicle (docs/mavlink.md)", math.inf)

    def _queue(self, peer: Peer, job: Callable[[], Awaitable[None]]) -> None:
        queue = self._queues.get(peer)
        if queue is None:
            queue = self._queues[peer] = asyncio.Queue(maxsize=WRITE_QUEUE)
            self._spawn(peer, self._worker(queue))
        try:
            queue.put_nowait(job)
        except asyncio.QueueFull:
            peer.endpoint.counters.dropped_over_budget += 1
            self._notice(peer, "busy", mavlink2.MAV_SEVERITY_WARNING,
                         f"more than {WRITE_QUEUE} commands waiting: this one was dropped")

    async def _worker(self, queue: "asyncio.Queue[Callable[[], Awaitable[None]]]") -> None:
        while True:
            job = await queue.get()
            try:
                await job()
            except Exception:
                log.exception("MAVLink command failed")

    def _ack(self, peer: Peer, command: int, result: int, text: str | None = None) -> None:
        """COMMAND_ACK, and a refusal's reason as a STATUSTEXT: once per station and UNSUPPORTED command,
        once per command and reason within :data:`NOTICE_EVERY_S` (stations re-send what they were refused)."""
        peer.send(peer.parser.command_ack_encode(command, result, 0, 0, peer.system_id, peer.component_id))
        if text:
            severity = mavlink2.MAV_SEVERITY_INFO if result == mavlink2.MAV_RESULT_ACCEPTED else \
                mavlink2.MAV_SEVERITY_WARNING
            if result == mavlink2.MAV_RESULT_UNSUPPORTED:
                self._notice(peer, f"unsupported {command}", severity, text, math.inf)
            else:
                self._notice(peer, f"refused {command} {text}", severity, text)

    async def _acked(self, peer: Peer, command: int, action: Callable[[], Awaitable[Any]]) -> None:
        try:
            await action()
        except PrearmRefused as refused:
            # As ArduPilot: each failed check its own "PreArm: ..." line, the ground station's arming reason.
            peer.send(peer.parser.command_ack_encode(command, result_of(refused), 0, 0, peer.system_id,
                                                     peer.component_id))
            for check in refused.checks:
                text = f"PreArm: {check['name']}: {check['reason']}"
                self._notice(peer, f"prearm {text}", mavlink2.MAV_SEVERITY_CRITICAL, text)
            return
        except Exception as exc:
            result = result_of(exc)
            if result == mavlink2.MAV_RESULT_FAILED:
                log.exception("MAVLink command %s failed", command)
            name = _COMMAND_NAMES.get(command, "SET_MODE" if command == mavlink2.MAVLINK_MSG_ID_SET_MODE else
                                      str(command))
            self._ack(peer, command, result, f"{name.removeprefix('MAV_CMD_')}: {exc}")
            return
        self._ack(peer, command, int(mavlink2.MAV_RESULT_ACCEPTED))

    async def _command(self, peer: Peer, msg: Any) -> None:
        command = int(msg.command)
        if command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 not in (0.0, 1.0):
                self._ack(peer, command, int(mavlink2.MAV_RESULT_DENIED),
                          f"COMPONENT_ARM_DISARM: param1 {msg.param1:g} is neither 1 (arm) nor 0 (disarm)")
                return
            force = msg.param1 == 1.0 and int(msg.param2) == FORCE_ARM_MAGIC
            await self._acked(peer, command, lambda: self.commands.arm(peer, msg.param1 == 1.0, force=force))
        elif command == mavlink2.MAV_CMD_DO_SET_MODE:
            if not int(msg.param1) & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._ack(peer, command, int(mavlink2.MAV_RESULT_UNSUPPORTED),
                          "DO_SET_MODE: only custom (ArduSub) modes are flown: param1 must have "
                          "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
                return
            await self._acked(peer, command, lambda: self.commands.set_mode(peer, int(msg.param2)))
        elif command == mavlink2.MAV_CMD_DO_CHANGE_ALTITUDE:
            if int(msg.param2) not in (mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
                self._ack(peer, command, int(mavlink2.MAV_RESULT_DENIED),
                          f"DO_CHANGE_ALTITUDE: frame {int(msg.param2)} is not MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT) (3 "
                          "or 6): the altitude is relative to the surface, minus the depth")
                return
            await self._acked(peer, command, lambda: self.commands.setpoint(peer, depth_m=-float(msg.param1)))
        elif command == mavlink2.MAV_CMD_IMAGE_START_CAPTURE:  # a mark: one frame, whatever the interval asked
            await self._acked(peer, command, lambda: self.commands.mark(peer))
        else:
            name = _COMMAND_NAMES.get(command, str(command)).removeprefix("MAV_CMD_")
            self._ack(peer, command, int(mavlink2.MAV_RESULT_UNSUPPORTED),
                      f"{name} is not supported by this vehicle (docs/mavlink.md)")

    def _read_command(self, peer: Peer, msg: Any) -> None:
        """A command of :data:`READ_COMMANDS`, answered at once as ArduPilot answers it (COMMAND_ACK only)."""
        command = int(msg.command)
        if command == mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(peer, command, int(mavlink2.MAV_RESULT_ACCEPTED))
            peer.send(self._autopilot_version(peer))
        elif command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            sent = self._requested(peer, int(msg.param1))
            self._ack(peer, command, int(mavlink2.MAV_RESULT_ACCEPTED if sent else mavlink2.MAV_RESULT_FAILED))
            if sent is not None:
                peer.send(sent)
        elif command == mavlink2.MAV_CMD_GET_HOME_POSITION:
            # ArduPilot answers FAILED while its home is not set, and ArduSub sets it only from a position
            # estimate (GPS, DVL): this vehicle measures no horizontal position, so it has no home.
            self._ack(peer, command, int(mavlink2.MAV_RESULT_FAILED))
        else:  # stream rates are fixed (docs/mavlink.md), and there is no camera, storage or flight log
            self._ack(peer, command, int(mavlink2.MAV_RESULT_UNSUPPORTED))

    def _requested(self, peer: Peer, message_id: int) -> Any:
        """The message MAV_CMD_REQUEST_MESSAGE asks for, or None (FAILED)."""
        if message_id not in REQUESTABLE:
            return None
        if message_id == mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self._autopilot_version(peer)
        frame = self.runtime.latest
        if frame is None:
            return None
        now = time.monotonic()
        if message_id == mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
            return heartbeat(frame, guided=peer.guided)
        if message_id == mavlink2.MAVLINK_MSG_ID_SYS_STATUS:
            return self._sys_status(frame)
        if message_id == mavlink2.MAVLINK_MSG_ID_ATTITUDE:
            return attitude(frame, self.info, now)
        if message_id == mavlink2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW:
            return servo_output(frame, self.info, now)
        return next(m for m in depth_messages(frame, self.info, now) if m.get_msgId() == message_id)

    def _autopilot_version(self, peer: Peer) -> Any:
        return peer.parser.autopilot_version_encode(CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)

    async def _target(self, peer: Peer, kind: str, msg: Any) -> None:
        try:
            if kind == "SET_ATTITUDE_TARGET":
                pitch = pitch_from_attitude(msg)
                await self.commands.setpoint(peer, pitch_rad=pitch)
                peer.send(peer.parser.attitude_target_encode(int(self._ms()), 0b01000111, msg.q, 0, 0, 0, 0))
                return
            depth = depth_from_local(msg) if kind == "SET_POSITION_TARGET_LOCAL_NED" else depth_from_global(msg)
            await self.commands.setpoint(peer, depth_m=depth)
        except Exception as exc:
            self._text(peer, mavlink2.MAV_SEVERITY_WARNING, f"{kind.removeprefix('SET_')} refused: {exc}")
            if result_of(exc) == mavlink2.MAV_RESULT_FAILED:
                log.exception("MAVLink %s failed", kind)
            return
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            peer.send(peer.parser.position_target_local_ned_encode(self._ms(), mavlink2.MAV_FRAME_LOCAL_NED,
                                                                   LOCAL_IGNORE_REQUIRED, 0, 0, depth, 0, 0, 0,
                                                                   0, 0, 0, 0, 0))
        else:
            peer.send(peer.parser.position_target_global_int_encode(self._ms(), msg.coordinate_frame,
                                                                    LOCAL_IGNORE_REQUIRED, 0, 0, -depth, 0, 0, 0,
                                                                    0, 0, 0, 0, 0))

    def _ms(self) -> int:
        return int((time.monotonic() - self.info.boot_monotonic) * 1000) & 0xFFFFFFFF

    # --- MANUAL_CONTROL --------------------------------------------------------------------
    def _manual_control(self, peer: Peer, msg: Any) -> None:
        pressed = msg.buttons & ~peer.buttons
        peer.buttons = msg.buttons
        for bit, action in BUTTONS.items():
            if pressed >> bit & 1:
                self._button(peer, action)
        waiting = peer in self._manual
        self._manual[peer] = pilot_command(msg, stamp=time.monotonic())
        if not waiting:
            self._spawn(peer, self._send_manual(peer))

    async def _send_manual(self, peer: Peer) -> None:
        """The latest input of ``peer`` to the loop, one at a time (a burst is coalesced, never queued)."""
        while peer in self._manual:
            cmd = self._manual[peer]
            try:
                ignored = await self.commands.manual(peer, cmd)
            except Exception as exc:
                self._notice(peer, "manual_refused", mavlink2.MAV_SEVERITY_WARNING, f"MANUAL_CONTROL refused: {exc}")
                ignored = None
            else:
                if ignored is not None:
                    self._notice(peer, "manual_ignored", mavlink2.MAV_SEVERITY_INFO,
                                 f"MANUAL_CONTROL ignored: {ignored.value.replace('_', ' ')}")
            if self._manual.get(peer) is cmd:
                del self._manual[peer]

    def _button(self, peer: Peer, action: str) -> None:
        if action == "estop":
            self.commands.estop()
            self._text(peer, mavlink2.MAV_SEVERITY_CRITICAL, "E-STOP (button): thrusters off, latched; "
                                                             "switch to MANUAL to re-arm")
            return
        modes = {"manual": 19, "hold": 2, "stabilize": 0, "surface": 9}

        async def act() -> None:
            try:
                if action in modes:
                    await self.commands.set_mode(peer, modes[action])
                else:
                    await self.commands.arm(peer, action == "arm")
            except Exception as exc:
                self._text(peer, mavlink2.MAV_SEVERITY_WARNING, f"button {action}: {exc}")

        self._queue(peer, act)

    # --- parameters ------------------------------------------------------------------------
    def _params(self) -> tuple[str, dict[str, Any], list[ParamSpec]]:
        snap = self.runtime.snapshot
        return snap.controller, snap.gains, [*gain_specs(snap.controller), *failsafe_specs(), *prearm_specs(),
                                             *vehicle_specs(self.runtime.settings)]

    def _value(self, spec: ParamSpec, gains: dict[str, Any]) -> float:
        if spec.value is not None:
            return spec.value()
        value = getattr(self.runtime.settings, spec.field) if spec.read_only else gains.get(spec.field)
        return spec.encode(value)

    def _param_value(self, peer: Peer, specs: list[ParamSpec], index: int, value: float) -> None:
        spec = specs[index]
        peer.send(peer.parser.param_value_encode(spec.name.encode(), value, spec.mav_type, len(specs), index))

    async def _send_param_list(self, peer: Peer) -> None:
        _, gains, specs = self._params()
        for index, spec in enumerate(specs):
            self._param_value(peer, specs, index, self._value(spec, gains))
            await asyncio.sleep(0)  # let the socket's readers in between

    def _param_read(self, peer: Peer, msg: Any) -> None:
        active, gains, specs = self._params()
        index = int(msg.param_index)
        if index < 0:
            name = _name(msg.param_id)
            found = [i for i, s in enumerate(specs) if s.name == name]
            if not found:
                self._notice(peer, f"param_{name}", mavlink2.MAV_SEVERITY_WARNING, unknown_param_text(name, active))
                return
            index = found[0]
        if 0 <= index < len(specs):
            self._param_value(peer, specs, index, self._value(specs[index], gains))

    async def _param_set(self, peer: Peer, msg: Any) -> None:
        active, gains, specs = self._params()
        name = _name(msg.param_id)
        found = [i for i, s in enumerate(specs) if s.name == name]
        if not found:
            self._text(peer, mavlink2.MAV_SEVERITY_WARNING, f"PARAM_SET refused: {unknown_param_text(name, active)}")
            return
        index = found[0]
        spec = specs[index]
        try:
            answer = await self.commands.set_param(peer, spec, float(msg.param_value))
        except Exception as exc:
            if result_of(exc) == mavlink2.MAV_RESULT_FAILED:
                log.exception("PARAM_SET %s failed", name)
            # The unchanged value (what QGroundControl's editor then shows), and why.
            self._param_value(peer, specs, index, self._value(spec, self.runtime.snapshot.gains))
            text = f"{name} refused: {exc}"  # MAVProxy re-sends a PARAM_SET that did not take: once is enough
            self._notice(peer, f"param_set {text}", mavlink2.MAV_SEVERITY_WARNING, text)
            return
        self._param_value(peer, specs, index, spec.encode(answer.value))
        for warning in answer.warnings:
            self._text(peer, mavlink2.MAV_SEVERITY_INFO, f"{name}: {warning}")

    # --- for GET /api/health and tests -----------------------------------------------------
    def status(self) -> list[dict[str, Any]]:
        """Each endpoint: its address, peers and counters."""
        out = []
        for endpoint in self.endpoints:
            host, port = endpoint.local_address
            out.append({"url": str(endpoint.url), "local": f"{host}:{port}",
                        "peers": [{"name": p.name, "signed": p.signed, "lease": p.lease_id is not None,
                                   "retried": dict(p.retried)}
                                  for p in list(endpoint.peers.values())],
                        **vars(endpoint.counters)})
        return out


def _name(param_id: Any) -> str:
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", "replace")
    return str(param_id).rstrip("\x00").strip()

