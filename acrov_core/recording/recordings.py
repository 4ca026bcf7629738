"""Reading recordings back: a server recording folder or an ``acrov run --out`` folder as a TimeSeries.

A server recording (``runs/recordings/ID/``) holds ``telemetry.csv`` (the columns of
:data:`~acrov_core.recording.recorded_row.COLUMNS`, the per-thruster columns of
:data:`~acrov_core.recording.recorded_row.THRUSTER_COLUMNS`, then :data:`SERVER_COLUMNS`) and
``meta.json``; an ``acrov run --out`` folder holds ``timeseries.csv`` (the same columns, the
controller's internals as plain columns) and ``metrics.json``. The writer of the first is
the server's (``acrov_server.control.recording``, which re-exports these readers); both are read
here, so the core's tools (``acrov identify``) read recordings without the server.
A last line without its newline (a row cut by a kill) is left out.

Both also hold ``run.mcap`` (:mod:`acrov_core.recording.mcap_file`), and :func:`load_timeseries` reads
one given as the path: :func:`read_mcap` turns its messages back into the recording's rows
(each column is a field of one topic, :data:`acrov_core.recording.topics.COLUMN_TOPIC`) and its last
``acrov.meta`` record into the metadata. It reads the file as a stream, so a file whose
writer was killed (no summary, a cut last chunk) gives its rows up to the last whole chunk.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acrov_core.errors import UserError
from .recorded_row import COLUMNS as SCALAR_COLUMNS
from .recorded_row import REQUIRED_COLUMNS, THRUSTER_COLUMNS
from .timeseries import ImpactRecord, TimeSeries

__all__ = ["SERVER_COLUMNS", "LINK_COLUMNS", "RECORDING_COLUMNS", "extra_thruster_columns", "read_meta", "load_timeseries", "recording_csv",
           "read_rows", "read_mcap", "McapContent"]

#: The link's counts a server recording has in every row: CSV column -> LinkStats field (empty on the simulator).
LINK_COLUMNS: dict[str, str] = {"link_accepted": "accepted", "link_lost": "lost", "link_crc_errors": "crc_errors",
                                "link_duplicates": "duplicates", "link_reordered": "reordered",
                                "link_last_good_age_s": "last_good_age_s"}
#: The columns a server recording adds after the thrusters' (``internals``, JSON, last: it is the long one).
SERVER_COLUMNS: tuple[str, ...] = ("mode", "controller", "driven_depth", "driven_pitch", "packet_fresh", "packet_seq",
                                   "packet_time_s", *LINK_COLUMNS, "internals")

#: ``telemetry.csv``'s header: the recorded row, the thrusters' columns, then the server's own.
RECORDING_COLUMNS: tuple[str, ...] = (*SCALAR_COLUMNS, *(name for names in THRUSTER_COLUMNS.values() for name in names),
                                      *SERVER_COLUMNS)


def extra_thruster_columns(count: int) -> tuple[str, ...]:
    """The columns a server recording appends after :data:`RECORDING_COLUMNS` for thrusters 7 to ``count``.

    ``thrust7_n``, ..., then ``thrust7_cmd_n``, ..., then ``saturated7``, ...: after the
    ``internals`` so that a six-thruster recording's layout (and every reader of it by
    position) is what it was; the readers find them by name (the BlueROV2 Heavy's eight).
    """
    return tuple(names[-1].replace("6", str(i + 1)) for names in THRUSTER_COLUMNS.values()
                 for i in range(len(names), count))


def read_meta(path: Path) -> dict[str, Any]:
    """A recording's ``meta.json``; ``{"id": folder name}`` if it is missing or unreadable.

    Always a dict with an ``id``; an interrupted run's ``interrupted`` and ``last_t_s`` come
    through as they are.
    """
    try:
        meta = json.loads((path / "meta.json").read_text())
    except (OSError, ValueError):
        return {"id": path.name}
    if not isinstance(meta, dict):
        return {"id": path.name}
    meta.setdefault("id", path.name)
    return meta


def recording_csv(path: Path) -> Path:
    """The CSV of a recording folder (``telemetry.csv``, else ``timeseries.csv``), or ``path`` itself.

    Raises :class:`UserError` (one line) when there is none.
    """
    if path.is_dir():
        for name in ("telemetry.csv", "timeseries.csv"):
            if (path / name).is_file():
                return path / name
        raise UserError(f"{path}: no telemetry.csv or timeseries.csv in it (not a recording)")
    if path.is_file():
        return path
    raise UserError(f"{path}: no such recording")


def read_rows(csv_path: Path, *, needed: tuple[str, ...], max_bytes: int | None = None
              ) -> tuple[dict[str, int], list[list[str]]]:
    """A recording CSV's header (column -> index) and its whole rows; :class:`UserError` if a ``needed`` column
    is missing. A row cut by a kill (or by ``max_bytes``: the flushed part of a recording being written) is left out.
    """
    try:
        with csv_path.open("rb") as fh:
            text = fh.read(-1 if max_bytes is None else max_bytes).decode(errors="replace")
    except OSError as exc:
        raise UserError(f"{csv_path}: cannot read ({exc.strerror})") from None
    text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if not header:
        raise UserError(f"{csv_path}: empty file")
    index = {name: i for i, name in enumerate(header)}
    missing = [c for c in needed if c not in index]
    if missing:
        raise UserError(f"{csv_path}: not a recording (missing columns {', '.join(missing)})")
    return index, [r for r in reader if r]


@dataclass
class McapContent:
    """What :func:`read_mcap` recovered: the rows (column -> value, :data:`RECORDING_COLUMNS` plus
    ``internals`` as a dict), the last metadata, the messages per topic, each topic's schema
    name, and whether the file ended cleanly (its footer read)."""

    rows: list[dict[str, Any]]
    meta: dict[str, Any]
    counts: dict[str, int]
    schemas: dict[str, str]
    complete: bool


def read_mcap(path: Path) -> McapContent:
    """A ``run.mcap`` read as a stream, up to its last whole record (a truncated tail tolerated).

    Raises :class:`UserError` if the file cannot be opened or is not MCAP.
    """
    import struct

    from mcap.exceptions import InvalidMagic, McapError
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    from .topics import COLUMN_TOPIC, ROW_TOPICS

    carried = {topic: [c for c, t in COLUMN_TOPIC.items() if t == topic] for topic in ROW_TOPICS}
    carried["/vehicle/state"] = [c for c in carried["/vehicle/state"] if c != "t_s"]
    rows: list[dict[str, Any]] = []
    meta: dict[str, Any] = {}
    counts: dict[str, int] = {}
    schema_names: dict[int, str] = {}
    topics: dict[int, str] = {}
    schemas: dict[str, str] = {}
    complete = False
    try:
        fh = path.open("rb")
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    with fh:
        try:
            for record in StreamReader(fh, record_size_limit=1 << 30).records:
                if isinstance(record, Schema):
                    schema_names[record.id] = record.name
                elif isinstance(record, Channel):
                    topics[record.id] = record.topic
                    schemas[record.topic] = schema_names.get(record.schema_id, "")
                elif isinstance(record, Message):
                    topic = topics.get(record.channel_id, "")
                    counts[topic] = counts.get(topic, 0) + 1
                    if topic in carried:
                        _take(rows, topic, json.loads(record.data), carried[topic])
                elif isinstance(record, Metadata) and record.name == "acrov.meta":
                    meta = json.loads(record.metadata.get("json", "{}"))
                elif isinstance(record, Footer):
                    complete = True
        except InvalidMagic:
            raise UserError(f"{path}: not an MCAP file") from None
        except (McapError, EOFError, struct.error, ValueError, OSError):  # cut by a kill: keep what was whole
            pass
    return McapContent(rows, meta if isinstance(meta, dict) else {}, counts, schemas, complete)


def _take(rows: list[dict[str, Any]], topic: str, message: dict[str, Any], columns: list[str]) -> None:
    """Put one row topic's message into the rows: ``/vehicle/state`` starts a period, the others fill it."""
    if topic == "/vehicle/state":
        rows.append({"t_s": message.get("t_s")})
    elif not rows or rows[-1].get("t_s") != message.get("t_s"):
        return  # a period whose first message was lost with a cut chunk
    row = rows[-1]
    for c in columns:
        if c in message:
            row[c] = message[c]
    if topic == "/thrusters":  # thrusters 7, 8, ... of a vehicle with more than six (topics.thrusters_topic)
        from .topics import is_thruster_column

        for c in message.keys() - row.keys():
            if is_thruster_column(c):
                row[c] = message[c]
    if topic == "/controller/estimates":
        row["internals"] = message.get("estimates") or {}


def _mcap_rows(path: Path) -> tuple[dict[str, int], list[list[Any]], dict[str, Any]]:
    """A run.mcap as read_rows gives a CSV: a header and rows (None as NaN, internals as JSON)."""
    content = read_mcap(path)
    if not content.rows:
        raise UserError(f"{path}: no rows recovered (not a recording, or cut before its first chunk)")
    from .topics import is_thruster_column

    count = max((int(c[len("saturated"):]) for c in content.rows[0] if c.startswith("saturated")
                 and is_thruster_column(c)), default=0)
    names = [*RECORDING_COLUMNS, *extra_thruster_columns(count)]  # the server's layout for its thrusters
    index = {name: i for i, name in enumerate(names)}
    text = {"mode", "controller"}
    rows = [[json.dumps(r.get("internals") or {}) if n == "internals" else
             (r.get(n) or "") if n in text else (math.nan if r.get(n) is None else r[n]) for n in names]
            for r in content.rows]
    return index, rows, content.meta


def load_timeseries(path: Path, *, since_s: float | None = None, until_s: float | None = None,
                    max_bytes: int | None = None) -> TimeSeries:
    """A recording (or ``acrov run``'s timeseries.csv) as a TimeSeries, optionally a window of it.

    A recording made before a column was added (:data:`~acrov_core.recording.recorded_row.ADDED_COLUMNS`)
    reads it as NaN. A window [since_s, until_s) is re-based to start at t = 0 (metrics count from the start).
    ``max_bytes`` reads only the flushed part of a recording still being written.
    """
    path = Path(path)
    csv_path = recording_csv(path)
    rows: list[list[Any]]
    if path.is_file() and path.suffix == ".mcap":
        index, rows, meta = _mcap_rows(path)
    else:
        meta = read_meta(path) if path.is_dir() else read_meta(path.parent) if (path.parent / "meta.json").exists() \
            else {}
        # Columns added since the first recordings may be missing (read as NaN): old recordings still load.
        index, csv_rows = read_rows(csv_path, needed=(*REQUIRED_COLUMNS, THRUSTER_COLUMNS["thrust_n"][0]),
                                    max_bytes=max_bytes)
        rows = list(csv_rows)
    t_col = index["t_s"]
    t0 = since_s or 0.0
    keep = [r for r in rows if r and (since_s is None or float(r[t_col]) >= since_s - 1e-9)
            and (until_s is None or float(r[t_col]) < until_s - 1e-9)]
    if not keep:
        raise UserError(f"{csv_path}: no rows in the requested window")
    try:
        return _to_timeseries(keep, index, meta, t0)
    except (ValueError, IndexError) as exc:
        raise UserError(f"{csv_path}: malformed row ({exc})") from None


def _thruster_names(attribute: str, index: dict[str, int]) -> tuple[str, ...]:
    """A per-thruster block's column names in a recording: thrusters 1-6, then 7, 8, ... while present.

    A vehicle with more than six thrusters (a plant file's ``[[thrusters.units]]``, e.g. the
    BlueROV2 Heavy's eight) writes ``thrust7_n``, ... after the six (``TimeSeries.columns``).
    """
    names = list(THRUSTER_COLUMNS[attribute])
    while (extra := names[-1].replace(str(len(names)), str(len(names) + 1))) in index:
        names.append(extra)
    return tuple(names)


def _to_timeseries(rows: list[list[Any]], index: dict[str, int], meta: dict[str, Any], t0: float) -> TimeSeries:
    def column(name: str) -> np.ndarray:
        i = index.get(name)
        if i is None:  # a column added after this recording was made
            return np.full(len(rows), math.nan)
        return np.array([float(r[i]) for r in rows], dtype=float)

    def block(attribute: str, kind: type = float) -> np.ndarray:
        cols = [index.get(name) for name in _thruster_names(attribute, index)]
        if any(c is None for c in cols):
            return np.zeros((len(rows), 6), dtype=kind)
        return np.array([[kind(float(r[c])) for c in cols] for r in rows], dtype=kind)  # type: ignore[index]

    scalars = {name: column(name) for name in SCALAR_COLUMNS}
    if t0:
        scalars["t_s"] = scalars["t_s"] - t0
    internals = _internals(rows, index)
    impacts = [ImpactRecord(float(i["t_s"]) - t0, float(i["force_n"]), float(i["duration_s"]),
                            tuple(i.get("direction", (0.0, 0.0, 1.0))))
               for i in meta.get("impacts", []) if t0 <= float(i["t_s"]) <= t0 + scalars["t_s"][-1] + 1e-9]
    ts = TimeSeries.from_scalars(list(scalars.values()), thrust_n=block("thrust_n"),
                                 thrust_cmd_n=block("thrust_cmd_n"), saturated=block("saturated", bool),
                                 internals=internals, impacts=impacts,
                                 thrust_limit_n=float(meta.get("thrust_limit_n", 1.1)))
    ts.front_columns, ts.rear_columns = _vertical_groups(meta, ts.thrust_n.shape[1])
    return ts


def _vertical_groups(meta: dict[str, Any], count: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """meta.json's ``vertical_groups`` (the front and rear vertical thrusters' columns), else 5 and 6's.

    A recording without the key (made before it, or by ``acrov run``) is the AC-ROV's; a key
    naming a column the recording does not hold is ignored the same way.
    """
    groups = meta.get("vertical_groups")
    try:
        front, rear = (tuple(int(i) for i in g) for g in groups)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        return (4,), (5,)
    if not front or not rear or not all(0 <= i < count for i in (*front, *rear)):
        return (4,), (5,)
    return front, rear


def _internals(rows: list[list[Any]], index: dict[str, int]) -> dict[str, np.ndarray]:
    i = index.get("internals")
    out: dict[str, list[float]] = {}
    if i is None:  # an ``acrov run`` CSV: the internals are plain columns after the thrusters'
        known = {*RECORDING_COLUMNS, *(n for a in THRUSTER_COLUMNS for n in _thruster_names(a, index))}
        for name, j in index.items():
            if name not in known:
                out[name] = [float(r[j]) if r[j] != "" else math.nan for r in rows]
        return {k: np.array(v) for k, v in out.items()}
    for n, r in enumerate(rows):
        values = json.loads(r[i]) if r[i] else {}
        for key, value in values.items():
            column = out.get(key)
            if column is None:  # a key first seen in row n: NaN before it (created once, not per row)
                column = out[key] = [math.nan] * n
            column.append(math.nan if value is None else float(value))
        for column in out.values():
            if len(column) < n + 1:
                column.append(math.nan)
    return {k: np.array(v, dtype=float) for k, v in out.items()}
