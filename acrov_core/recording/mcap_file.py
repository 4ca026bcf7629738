"""Writing a run as MCAP (``run.mcap``): the topics of :mod:`acrov_core.recording.topics`, with the ``mcap`` library.

Messages are JSON with JSON schemas, in zstd-compressed chunks with message indexes and a
summary, so that Foxglove and PlotJuggler open the file directly. ``meta.json``'s content is
an MCAP metadata record named ``acrov.meta`` (key ``json``), written at the start and
again on every change and at the end (a reader takes the last one).

A chunk is only readable once finished: :meth:`McapRun.flush` finishes the chunk in progress
and flushes the file, which the server's writer does at least every second, so a server
killed outright leaves a file whose messages up to its last finished chunk a stream reader
recovers (the truncated tail, and the missing summary, are what such a reader tolerates:
:func:`acrov_core.recording.recordings.read_mcap`). ``acrov recording export`` rewrites the whole
indexed file from the CSV.

:func:`write_timeseries` writes ``acrov run --out``'s file, :func:`export_recording` a recording
folder's.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO, Any, Callable, Iterable, Iterator, Mapping

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from acrov_core.errors import UserError
from .topics import MessageMaker, SceneGeometry, encode, row_from_csv, thruster_columns

__all__ = ["McapRun", "MCAP_NAME", "META_RECORD", "write_timeseries", "export_recording", "timeseries_rows"]

#: The file's name in a recording folder and in an ``acrov run --out`` folder.
MCAP_NAME = "run.mcap"
#: The metadata record holding ``meta.json``'s content (key ``json``).
META_RECORD = "acrov.meta"


class McapRun:
    """One run's MCAP file: :meth:`row` per period, :meth:`event` for anything else, then :meth:`close`.

    Parameters
    ----------
    out : Path or binary file
        Where to write (a path is created and closed by :meth:`close`).
    meta : mapping
        The run's metadata (``meta.json``); its ``mode`` and ``armed``, when present, are the
        first ``/mode`` message.
    geometry : SceneGeometry
        What ``/scene`` draws.
    chunk_size : int
        A chunk is finished past this many bytes (and by :meth:`flush`) [bytes].
    """

    def __init__(self, out: Path | IO[bytes], *, meta: Mapping[str, Any], geometry: SceneGeometry,
                 chunk_size: int = 1 << 20) -> None:
        self._own = isinstance(out, Path)
        self._fh: IO[bytes] = out.open("wb") if isinstance(out, Path) else out
        self._writer = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="acrov")
        self._channels: dict[str, int] = {}
        self._maker = MessageMaker(geometry, mode=_start_mode(meta))
        #: Messages written, per topic.
        self.counts: dict[str, int] = {}
        self.closed = False
        self.meta(meta)

    def _channel(self, topic: str) -> int:
        channel = self._channels.get(topic)
        if channel is None:  # registered on first use: /link only appears with the hardware link
            t = self._maker.topics[topic]
            schema = self._writer.register_schema(t.schema_name, SchemaEncoding.JSONSchema, t.schema_bytes)
            channel = self._channels[topic] = self._writer.register_channel(topic, MessageEncoding.JSON, schema)
        return channel

    def _write(self, messages: Iterable[tuple[str, int, dict[str, Any]]]) -> None:
        for topic, ns, message in messages:
            self._writer.add_message(self._channel(topic), log_time=ns, data=encode(message), publish_time=ns)
            self.counts[topic] = self.counts.get(topic, 0) + 1

    def row(self, row: Mapping[str, Any]) -> None:
        """One period (the recording's columns by name, ``internals`` as a dict or JSON)."""
        self._write(self._maker.row(row))

    def event(self, event: Mapping[str, Any]) -> None:
        """One event (a line of ``events.jsonl``)."""
        self._write(self._maker.event(event))

    def image(self, t_s: float, jpeg: bytes) -> None:
        """One camera picture (``/camera``, foxglove.CompressedImage) taken at vehicle time ``t_s`` [s]."""
        self._write([self._maker.image(t_s, jpeg)])

    def meta(self, meta: Mapping[str, Any]) -> None:
        """Record the run's metadata now (the last record is the one that counts)."""
        self._writer.add_metadata(META_RECORD, {"json": json.dumps(meta, default=str, allow_nan=False)})

    def flush(self) -> None:
        """Finish the chunk in progress and flush the file (what a killed writer leaves readable)."""
        self._writer.flush()

    def close(self, meta: Mapping[str, Any] | None = None) -> None:
        """Write ``meta`` (if given), the summary and the footer; close the file if it was opened here."""
        if self.closed:
            return
        self.closed = True
        if meta is not None:
            self.meta(meta)
        self._writer.finish()
        if self._own:
            self._fh.close()
        else:
            self._fh.flush()


def _start_mode(meta: Mapping[str, Any]) -> dict[str, Any] | None:
    mode = meta.get("mode")
    if not isinstance(mode, Mapping):
        return None
    return {**{k: mode.get(k) for k in ("active", "auto_depth", "auto_pitch")}, "armed": meta.get("armed")}


def timeseries_rows(ts: Any) -> Iterator[dict[str, Any]]:
    """The rows of a :class:`~acrov_core.recording.timeseries.TimeSeries` (``acrov run``'s), as the topics take them."""
    from .recorded_row import COLUMNS, THRUSTER_COLUMNS

    scalars = {name: getattr(ts, name).tolist() for name in COLUMNS}
    blocks = {attribute: getattr(ts, attribute).tolist() for attribute in THRUSTER_COLUMNS}
    internals = {k: v.tolist() for k, v in ts.internals.items()}
    count = ts.thrust_n.shape[1] if ts.thrust_n.ndim == 2 else len(THRUSTER_COLUMNS["thrust_n"])
    names = thruster_columns(count)  # each thruster of the vehicle (the BlueROV2's eight), by kind
    per_kind = len(names) // len(THRUSTER_COLUMNS)
    for n in range(len(ts)):
        row: dict[str, Any] = {name: values[n] for name, values in scalars.items()}
        for k, attribute in enumerate(THRUSTER_COLUMNS):
            values = blocks[attribute][n]
            for i, name in enumerate(names[k * per_kind:(k + 1) * per_kind]):
                value = values[i] if i < len(values) else None
                row[name] = int(value) if attribute == "saturated" and value is not None else value
        row["internals"] = {k: v[n] for k, v in internals.items()}
        yield row


def write_timeseries(path: Path, ts: Any, *, meta: Mapping[str, Any], geometry: SceneGeometry) -> dict[str, int]:
    """Write an ``acrov run`` time series as MCAP; the messages per topic."""
    run = McapRun(path, meta=meta, geometry=geometry)
    try:
        for row in timeseries_rows(ts):
            run.row(row)
    finally:
        run.close()
    return run.counts


def _events(path: Path) -> list[dict[str, Any]]:
    events_path = path / "events.jsonl"
    if not events_path.is_file():
        return []
    out = []
    for line in events_path.read_text(errors="replace").splitlines():
        try:
            event = json.loads(line)
        except ValueError:  # a line cut by a kill
            continue
        if isinstance(event, dict):
            out.append(event)
    return out


def export_recording(path: Path, out: Path | None = None, *,
                     geometry_of: Callable[[Mapping[str, Any]], SceneGeometry],
                     ) -> tuple[Path, dict[str, int]]:
    """Write the MCAP of a recording folder (a server recording or an ``acrov run --out`` folder).

    Rows come from its CSV (whole rows only), events from ``events.jsonl`` (each before the
    first row at or after its time), metadata from ``meta.json`` (``metrics.json`` for an
    ``acrov run`` folder). Returns the file written and its messages per topic. ``geometry_of``
    gives the scene geometry (hull, thrusters) of its metadata:
    :func:`acrov_core.experiments.recording_export.scenario_geometry` loads the recording's
    scenario and plant, which this layer does not know.

    Raises
    ------
    UserError
        If ``path`` is not a recording folder, or ``out`` cannot be written.
    """
    from .recorded_row import REQUIRED_COLUMNS
    from .recordings import read_meta, read_rows, recording_csv

    path = Path(path)
    if not path.is_dir():
        raise UserError(f"{path}: not a recording folder (a folder with telemetry.csv or timeseries.csv)")
    csv_path = recording_csv(path)
    meta = read_meta(path) if (path / "meta.json").exists() else _run_meta(path)
    index, rows = read_rows(csv_path, needed=REQUIRED_COLUMNS)
    events = sorted(_events(path), key=lambda e: float(e.get("t_s") or 0.0))
    target = out if out is not None else path / MCAP_NAME
    try:
        run = McapRun(target, meta=meta, geometry=geometry_of(meta))
    except OSError as exc:
        raise UserError(f"{target}: cannot write ({exc.strerror})") from None
    try:
        pending = 0
        for fields in rows:
            try:
                row = row_from_csv(index, fields)
            except ValueError as exc:
                raise UserError(f"{csv_path}: malformed row ({exc})") from None
            while pending < len(events) and float(events[pending].get("t_s") or 0.0) <= row["t_s"]:
                run.event(events[pending])
                pending += 1
            run.row(row)
        for event in events[pending:]:
            run.event(event)
    finally:
        run.close()
    return target, run.counts


def _run_meta(path: Path) -> dict[str, Any]:
    """An ``acrov run --out`` folder's metadata from its metrics.json (scenario, controller, seed)."""
    try:
        data = json.loads((path / "metrics.json").read_text())
    except (OSError, ValueError):
        return {"id": path.name}
    keep = ("scenario", "controller", "seed", "duration_s")
    return {"id": path.name, **{k: data[k] for k in keep if isinstance(data, dict) and k in data},
            "mode": {"active": "trajectory", "auto_depth": True, "auto_pitch": True}, "armed": True}
