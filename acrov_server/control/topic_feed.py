"""The topics of a run, off the control loop: the MCAP writer of a recording and the live Foxglove server.

Both are a :class:`TopicFeed`: the loop hands it each period's recorded row (the tuple the
CSV writer writes, already built) and each event, with one ``SimpleQueue.put`` (O(1), never
waits); the feed's own thread turns them into messages (:class:`acrov_core.recording.topics.MessageMaker`)
and writes them. The thread takes the interpreter lock like any other, in short pieces (one
period's messages at a time).

- :class:`McapSink` writes ``run.mcap`` beside the recording's CSV and finishes a chunk (and
  flushes the file) at least every ``flush_interval_s`` of wall clock, so a killed server
  leaves a file readable up to its last second or so.
- :class:`FoxgloveSink` publishes the same topics on a Foxglove WebSocket server
  (``foxglove-sdk``; its own threads serve the clients, bounded per client by the SDK's
  ``message_backlog_size``, oldest dropped).

A feed behind by more than ``max_queue`` items drops the new ones and counts them
(:attr:`TopicFeed.dropped`): the loop never waits on a disk or a client.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from acrov_core.recording.mcap_file import McapRun
from acrov_core.recording.recordings import RECORDING_COLUMNS, extra_thruster_columns
from acrov_core.recording.topics import TOPICS, MessageMaker, SceneGeometry, encode

from acrov_server.priority import at_default_priority

__all__ = ["TopicFeed", "McapSink", "FoxgloveSink", "start_foxglove", "row_columns"]

log = logging.getLogger("acrov.server")

_CLOSE = object()


def row_columns(geometry: SceneGeometry) -> tuple[str, ...]:
    """The names of a recorded row's values for a vehicle: the recording's columns, then thrusters 7, 8, ..."""
    return (*RECORDING_COLUMNS, *extra_thruster_columns(len(geometry.thrusters)))
#: Items a feed may fall behind by before it drops new ones (a minute at 100 Hz, with events).
MAX_QUEUE = 12_000


class TopicFeed:
    """A thread that takes rows and events from the loop and hands them to ``self`` as dicts.

    Subclasses implement :meth:`on_row`, :meth:`on_event`, :meth:`on_meta`, :meth:`on_tick`
    (at least every ``tick_s`` of wall clock) and :meth:`on_close`.
    """

    def __init__(self, name: str, *, tick_s: float = 1.0, max_queue: int = MAX_QUEUE,
                 clock: Callable[[], float] = time.monotonic, columns: tuple[str, ...] = RECORDING_COLUMNS) -> None:
        self.name = name
        #: The names of a row's values (``Recorder.row``'s tuple): the recording's columns, then thrusters 7,
        #: 8, ... of a vehicle with more than six (:func:`row_columns`).
        self.columns = columns
        self.dropped = 0
        self.errors = 0
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._max_queue = max_queue
        self._tick_s = tick_s
        self._clock = clock
        self._closing = False
        self._logged: set[str] = set()
        self._thread = threading.Thread(target=self._run, name=f"acrov-{name}", daemon=True)
        self._thread.start()

    # --- the loop's side: O(1), never waits ------------------------------------------------
    def _put(self, item: tuple[str, Any]) -> None:
        if self._closing:
            return
        if self._queue.qsize() >= self._max_queue:
            self.dropped += 1
            return
        self._queue.put(item)

    def row(self, values: Sequence[Any]) -> None:
        """One period's recorded row, in :data:`~acrov_core.recording.recordings.RECORDING_COLUMNS` order."""
        self._put(("row", values))

    def event(self, record: Mapping[str, Any]) -> None:
        """One event as ``events.jsonl`` has it (``kind``, ``t_s``, ``wall`` and its data)."""
        self._put(("event", record))

    def meta(self, meta: Mapping[str, Any]) -> None:
        self._put(("meta", dict(meta)))

    def image(self, t_s: float, jpeg: bytes) -> None:
        """A camera picture (JPEG) at vehicle time ``t_s`` [s], for ``/camera`` (from the camera's thread)."""
        self._put(("image", (t_s, jpeg)))

    def close(self, *, wait: bool = True, timeout_s: float = 10.0) -> None:
        """Finish what is queued, then close (``wait``: until the thread is done)."""
        if not self._closing:
            self._closing = True
            self._queue.put((_CLOSE, None))
        if wait:
            self._thread.join(timeout=timeout_s)
            if self._thread.is_alive():
                log.error("%s did not finish within %g s", self.name, timeout_s)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    # --- the feed's thread -------------------------------------------------------------------
    def _run(self) -> None:
        last_tick = self._clock()
        while True:
            try:
                kind, payload = self._queue.get(timeout=max(0.0, last_tick + self._tick_s - self._clock()))
            except queue.Empty:
                kind, payload = "", None
            if kind is _CLOSE:
                break
            try:
                if kind == "row":
                    self.on_row(dict(zip(self.columns, payload)))
                elif kind == "event":
                    self.on_event(payload)
                elif kind == "meta":
                    self.on_meta(payload)
                elif kind == "image":
                    self.on_image(*payload)
                if self._clock() - last_tick >= self._tick_s:
                    last_tick = self._clock()
                    self.on_tick()
            except Exception as exc:  # noqa: BLE001 - a disk or a client must never stop the feed
                self._failed(kind or "tick", exc)
        try:
            self.on_close()
        except Exception as exc:  # noqa: BLE001
            self._failed("close", exc)

    def _failed(self, what: str, exc: Exception) -> None:
        self.errors += 1
        if what not in self._logged:
            self._logged.add(what)
            log.warning("%s: %s failed (%s); going on (logged once)", self.name, what, exc)

    def on_row(self, row: dict[str, Any]) -> None:
        raise NotImplementedError

    def on_event(self, event: Mapping[str, Any]) -> None:
        raise NotImplementedError

    def on_meta(self, meta: dict[str, Any]) -> None:
        pass

    def on_image(self, t_s: float, jpeg: bytes) -> None:
        pass

    def on_tick(self) -> None:
        pass

    def on_close(self) -> None:
        pass


class McapSink(TopicFeed):
    """``run.mcap`` of a recording, written by its own thread, a chunk finished every ``flush_interval_s``.

    Parameters
    ----------
    path : Path
        The file (created now: a recording that cannot start says so).
    meta : mapping
        The recording's ``meta.json`` at its start.
    geometry : SceneGeometry
        What ``/scene`` draws.
    flush_interval_s : float
        Wall-clock period of the chunk's end and the file's flush [s].
    """

    def __init__(self, path: Path, *, meta: Mapping[str, Any], geometry: SceneGeometry,
                 flush_interval_s: float = 1.0) -> None:
        self.path = path
        self._run_file = McapRun(path, meta=meta, geometry=geometry)
        self._last_meta: dict[str, Any] = dict(meta)
        super().__init__("mcap-writer", tick_s=flush_interval_s, columns=row_columns(geometry))

    @property
    def counts(self) -> dict[str, int]:
        return dict(self._run_file.counts)

    def on_row(self, row: dict[str, Any]) -> None:
        self._run_file.row(row)

    def on_event(self, event: Mapping[str, Any]) -> None:
        self._run_file.event(event)

    def on_meta(self, meta: dict[str, Any]) -> None:
        self._last_meta = meta
        self._run_file.meta(meta)

    def on_image(self, t_s: float, jpeg: bytes) -> None:
        self._run_file.image(t_s, jpeg)

    def on_tick(self) -> None:
        self._run_file.flush()

    def on_close(self) -> None:
        self._run_file.close(self._last_meta)


class FoxgloveSink(TopicFeed):
    """The topics live on a Foxglove WebSocket server (``foxglove-sdk``), channels advertised as they start.

    Parameters
    ----------
    host, port : str, int
        Where the server listens (port 0: any free port, :attr:`port` says which).
    geometry : SceneGeometry
        What ``/scene`` draws.
    mode : mapping, optional
        The mode and ``armed`` at the start (the first ``/mode`` message).
    """

    def __init__(self, *, host: str, port: int, geometry: SceneGeometry, mode: Mapping[str, Any] | None = None,
                 backlog: int = 256) -> None:
        import foxglove

        # The SDK logs every invalid client message at ERROR through Python's logging, from its
        # own threads: an unauthenticated client could have the server write 400 000 lines in
        # 30 s, holding the interpreter lock the control loop needs (benchmarks/hostile_load/
        # --doors all). Silenced; the SDK answers the client with a status message either way.
        # (Only the first call in a process counts: it must come before any Foxglove sink.)
        foxglove.set_log_level("CRITICAL")
        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._server = at_default_priority(lambda: foxglove.start_server(
            name="AC-ROV", host=host, port=port, context=self._context, message_backlog_size=backlog))
        self.host = host
        self.port = int(self._server.port)
        self._channels: dict[str, Any] = {}
        self._maker = MessageMaker(geometry, mode=mode)
        # Every channel is advertised from the start (a client sees the topics before they carry data).
        for name in TOPICS:
            if name != "/link":
                self._channel(name)
        super().__init__("foxglove-live", tick_s=1.0, columns=row_columns(geometry))

    @property
    def url(self) -> str:
        shown = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"ws://{'[' + shown + ']' if ':' in shown else shown}:{self.port}"

    def _channel(self, topic: str) -> Any:
        channel = self._channels.get(topic)
        if channel is None:
            t = self._maker.topics[topic]
            schema = self._foxglove.Schema(name=t.schema_name, encoding="jsonschema", data=t.schema_bytes)
            channel = self._channels[topic] = self._foxglove.Channel(topic, schema=schema, message_encoding="json",
                                                                     context=self._context)
        return channel

    def _publish(self, messages: Any) -> None:
        for topic, ns, message in messages:
            self._channel(topic).log(encode(message), log_time=ns)

    def on_row(self, row: dict[str, Any]) -> None:
        self._publish(self._maker.row(row))

    def on_event(self, event: Mapping[str, Any]) -> None:
        self._publish(self._maker.event(event))

    def on_close(self) -> None:
        self._server.stop()


def start_foxglove(*, host: str, port: int, geometry: SceneGeometry,
                   mode: Mapping[str, Any] | None = None) -> FoxgloveSink:
    """Start the live Foxglove server (raises what the SDK raises if it cannot listen)."""
    return FoxgloveSink(host=host, port=port, geometry=geometry, mode=mode)
