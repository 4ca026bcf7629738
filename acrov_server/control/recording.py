"""Every session is recorded as it runs, flushed at least every second.

A recording is a folder ``<recordings>/<run id>/`` with

- ``telemetry.csv``: one row per control period, the columns of ``acrov run``'s
  ``timeseries.csv`` (floats written with ``repr``, so they read back bit-exact) plus the
  server's :data:`SERVER_COLUMNS`: ``mode``, ``controller``, which axes the controller
  drove (``driven_depth``, ``driven_pitch``), the sensor packet behind the period
  (``packet_fresh``: a new packet arrived; ``packet_seq``, ``packet_time_s``: its sequence
  number and the vehicle's timestamp, hardware backend only), the link's counts
  (``link_*``, hardware backend only; empty on the simulator) and ``internals`` (the
  controller's internal state as JSON);
- ``events.jsonl``: commands, mode changes, gain edits, events and alerts, one JSON per line;
  a ``gap`` (periods without a new sensor packet: ``start_t_s``, ``end_t_s``, ``periods``,
  ``lost``) when packets come again;
- ``run.mcap``: the same rows and events as MCAP topics for Foxglove and PlotJuggler
  (docs/recordings.md), written by a thread of its own from the very tuples the CSV gets,
  a chunk finished at least every ``flush_interval_s``;
- ``meta.json``: scenario, seed, controller, period, thruster limit and the impacts, and
  ``rows`` and ``last_t_s`` (the vehicle time of the last row), rewritten (atomically) at
  least every ``meta_interval_s`` (10 s) of wall clock while the run goes on, so they count
  rows that are in ``telemetry.csv``; ``finished`` is set by :meth:`Recorder.close`.

A run that did not close (the server was killed) keeps ``finished: null``;
:func:`mark_unfinished`, called when the server starts, marks such runs ``interrupted``
with ``rows`` and ``last_t_s`` recounted from the whole rows of their ``telemetry.csv``. A
recorder holds an exclusive ``flock`` on its ``telemetry.csv`` while it writes, which is how
a run still being written (by this process or another) is told apart from a dead one.

:func:`load_timeseries` and :func:`read_meta` (:mod:`acrov_core.recording.recordings`, re-exported here)
turn a recording back into a :class:`~acrov_core.recording.timeseries.TimeSeries`, and
:func:`recording_metrics` computes its Table 8.3 metrics, exactly as ``acrov run`` does.
A last line without its newline (a row cut by a kill) is left out, as :func:`mark_unfinished`
leaves it out of ``rows``.
"""

from __future__ import annotations

import csv
import json
import logging
import re
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, TextIO

try:  # POSIX: the live-writer lock of a recording
    import fcntl
except ImportError:  # pragma: no cover (not POSIX: runs being written are told by ``exclude`` only)
    fcntl = None  # type: ignore[assignment]

from acrov_core.jsonable import jsonable
from acrov_core.recording.recorded_row import row_from
from acrov_core.recording.mcap_file import MCAP_NAME
from acrov_core.recording.recordings import (
    LINK_COLUMNS,
    RECORDING_COLUMNS,
    extra_thruster_columns,
    SERVER_COLUMNS,
    load_timeseries,
    read_meta,
)
from acrov_core.recording.topics import SceneGeometry

from .topic_feed import McapSink

if TYPE_CHECKING:
    from .telemetry_frame import TelemetryFrame

__all__ = ["Recorder", "COLUMNS", "SERVER_COLUMNS", "LINK_COLUMNS", "load_timeseries", "recording_metrics",
           "list_runs", "read_meta", "RUN_ID", "mark_unfinished", "recording_row", "event_record", "being_written"]

log = logging.getLogger("acrov.server")

#: telemetry.csv's header: the core's recorded row, the thrusters' columns, then the server's own.
COLUMNS = RECORDING_COLUMNS
RUN_ID = re.compile(r"^[A-Za-z0-9_.-]{1,100}$")


class Recorder:
    """Writes one run; ``row`` per period, ``event`` for anything else; ``maybe_flush`` each period.

    Parameters
    ----------
    root : Path
        The recordings folder; the run gets a new folder in it.
    meta : dict
        What ``meta.json`` records besides ``id``, ``started``, ``finished``, ``rows`` and
        ``last_t_s``.
    flush_interval_s : float
        Wall-clock period of the CSV and events flush [s].
    meta_interval_s : float
        Wall-clock period of the ``meta.json`` update (rows, last t) [s].
    clock : callable
        The wall clock of ``maybe_flush`` and ``flush`` without ``now`` (monotonic seconds).

    Once running, nothing here raises into the control loop on a failing disk: an
    ``OSError`` of a flush or of a ``meta.json`` write is logged once (per kind), counted in
    :attr:`write_errors`, and recording goes on (retried at the next interval). Creating the
    recorder does raise: a recording that cannot start must say so.
    """

    def __init__(self, root: Path, meta: dict[str, Any], *, flush_interval_s: float = 1.0,
                 meta_interval_s: float = 10.0, clock: Callable[[], float] = time.monotonic,
                 geometry: SceneGeometry | None = None, mcap: bool = True) -> None:
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        root.mkdir(parents=True, exist_ok=True)
        base = f"{stamp}-{meta.get('scenario', 'run')}"
        self.run_id = base
        n = 1
        while (root / self.run_id).exists():
            n += 1
            self.run_id = f"{base}-{n}"
        self.path = root / self.run_id
        self.path.mkdir()
        self.meta = {"id": self.run_id, "started": datetime.now(timezone.utc).isoformat(), "finished": None,
                     "rows": 0, "last_t_s": None, **meta}
        self._csv_file: TextIO = (self.path / "telemetry.csv").open("w", newline="")
        _hold_writer_lock(self._csv_file)
        self._events: TextIO = (self.path / "events.jsonl").open("w")
        self._writer = csv.writer(self._csv_file, lineterminator="\n")
        count = len(geometry.thrusters) if geometry is not None and geometry.thrusters else 6
        self._writer.writerow((*COLUMNS, *extra_thruster_columns(count)))
        self._flush_interval = flush_interval_s
        self._meta_interval = meta_interval_s
        self._clock = clock
        self._meta_lock = threading.Lock()  # the loop and a request handler may both flush
        self._logged: set[str] = set()
        self.write_errors = 0
        self.closed = False
        self.flushed_bytes = 0
        self._gap: dict[str, Any] | None = None  # the periods without a new packet so far, while they last
        self._lost: int | None = None  # the link's lost count after the last row
        self._write_meta()
        self._last_flush = self._last_meta = clock()
        #: ``run.mcap``'s writer (its own thread), None without it.
        self.mcap: McapSink | None = None
        if mcap:
            self.mcap = McapSink(self.path / MCAP_NAME, meta=self.meta, geometry=geometry or SceneGeometry.default(),
                                 flush_interval_s=flush_interval_s)

    def row(self, frame: "TelemetryFrame", *, driven: tuple[bool, bool] | None = None,
            fresh: bool | None = None) -> tuple[Any, ...]:
        """One period's row, from the telemetry frame (the truth columns are the sensors' on real hardware).

        Parameters
        ----------
        frame : TelemetryFrame
            The period.
        driven : (bool, bool) or None
            Whether the controller's output drove depth and pitch this period (None: as the
            frame's mode says, when armed).
        fresh : bool or None
            A new sensor packet arrived for this period (None: the link's ``fresh``, else True).

        Returns
        -------
        tuple
            The row written, in :data:`COLUMNS` order (the MCAP writer gets the same tuple).
        """
        values = recording_row(frame, driven=driven, fresh=fresh)
        if self.closed:  # stopped (the free-space guard): the row is still the live view's
            return values
        self._writer.writerow(values)
        if self.mcap is not None:
            self.mcap.row(values)
        link = frame.link
        self._track_gap(frame.t, bool(values[_FRESH]), None if link is None else link.lost)
        self.meta["rows"] += 1
        self.meta["last_t_s"] = frame.t
        return values

    def _track_gap(self, t_s: float, fresh: bool, lost: int | None) -> None:
        """A run of periods without a new packet becomes one ``gap`` event when packets come again."""
        if not fresh:
            if self._gap is None:
                self._gap = {"start_t_s": t_s, "periods": 0, "lost_before": self._lost}
            self._gap["periods"] += 1
        elif self._gap is not None:
            self._end_gap(t_s, lost)
        self._lost = lost

    def _end_gap(self, end_t_s: float | None, lost: int | None) -> None:
        gap, self._gap = self._gap, None
        if gap is None:
            return
        before = gap.pop("lost_before")
        # The sequence numbers skipped across the gap (hardware link); None on the simulator.
        gap["lost"] = None if lost is None else lost - (before or 0)
        self.event("gap", self.meta["last_t_s"] if end_t_s is None else end_t_s, end_t_s=end_t_s, **gap)

    def event(self, kind: str, t_s: float, /, **data: Any) -> None:
        if self.closed:
            return
        record = event_record(kind, t_s, data)
        self._events.write(json.dumps(jsonable(record), allow_nan=False, default=str) + "\n")
        if self.mcap is not None:
            self.mcap.event(record)

    def update_meta(self, **changes: Any) -> None:
        """Change ``meta.json`` now (its rows are flushed first, so they are in the CSV)."""
        self.meta.update(changes)
        if not self.closed:
            self._flush_files()
            if self.mcap is not None:
                self.mcap.meta(self.meta)
        self._refresh_meta(self._clock(), wait=True)

    def maybe_flush(self, now: float | None = None) -> None:
        """Flush if ``flush_interval_s`` has passed, and update ``meta.json`` if ``meta_interval_s`` has.

        ``now`` is the caller's wall clock (the recorder's ``clock`` by default). A ``now`` earlier than
        the last flush (another clock, or one that stepped back) restarts the intervals from
        it rather than stalling them.
        """
        now = self._clock() if now is None else now
        self._last_flush = min(self._last_flush, now)
        self._last_meta = min(self._last_meta, now)
        if now - self._last_flush >= self._flush_interval or now - self._last_meta >= self._meta_interval:
            self.flush(now)

    def flush(self, now: float | None = None) -> None:
        """Flush the CSV and the events; then ``meta.json`` too if ``meta_interval_s`` has passed."""
        if self.closed:
            return
        now = self._clock() if now is None else now
        self._last_flush = now
        if self._flush_files() and now - self._last_meta >= self._meta_interval:
            self._refresh_meta(now, wait=False)

    def close(self, *, wait: bool = True) -> None:
        """Flush, set ``finished`` in ``meta.json`` and close the files (never raises OSError).

        ``run.mcap`` is finished by its writer's thread after what it has queued; ``wait=False``
        (the loop's reset) does not wait for it.
        """
        if self.closed:
            return
        if self._gap is not None:  # still without packets: the gap is open (end_t_s null)
            self._end_gap(None, self._lost)
        self._flush_files()
        self.meta["finished"] = datetime.now(timezone.utc).isoformat()
        self._refresh_meta(self._clock(), wait=True)
        for fh in (self._csv_file, self._events):
            try:
                fh.close()  # closing telemetry.csv releases the writer lock
            except OSError as exc:
                self._failed(f"close {Path(fh.name).name}", exc)
        if self.mcap is not None:
            self.mcap.meta(self.meta)
            self.mcap.close(wait=wait)
        self.closed = True

    # --- writing, never raising into the loop ---------------------------------------------
    def _failed(self, what: str, exc: OSError) -> None:
        self.write_errors += 1
        if what not in self._logged:
            self._logged.add(what)
            log.warning("recording %s: cannot %s (%s); recording goes on (logged once)", self.run_id, what, exc)

    def _flush_files(self) -> bool:
        """Flush the CSV and the events; False (logged) if the disk refused."""
        try:
            self._csv_file.flush()
            self._events.flush()
            self.flushed_bytes = self._csv_file.tell()  # readers stop here: the rest may be half a row
        except OSError as exc:
            self._failed("flush telemetry.csv or events.jsonl", exc)
            return False
        return True

    def _refresh_meta(self, now: float, *, wait: bool) -> None:
        """Rewrite ``meta.json``; with ``wait=False`` skip it if another thread is writing it."""
        if not self._meta_lock.acquire(blocking=wait):
            return
        try:
            self._last_meta = now  # a failed write is retried at the next interval, not every period
            self._write_meta()
        except OSError as exc:
            self._failed("write meta.json", exc)
        finally:
            self._meta_lock.release()

    def _write_meta(self) -> None:
        _write_json_atomically(self.path / "meta.json", self.meta)


_FRESH = COLUMNS.index("packet_fresh")


def event_record(kind: str, t_s: float, data: dict[str, Any]) -> dict[str, Any]:
    """One line of ``events.jsonl``: the event's data, the wall clock, the vehicle time and its kind."""
    return {**data, "wall": time.time(), "t_s": t_s, "kind": kind}


def recording_row(frame: "TelemetryFrame", *, driven: tuple[bool, bool] | None = None,
                  fresh: bool | None = None) -> tuple[Any, ...]:
    """One period's recorded row in :data:`COLUMNS` order (see :meth:`Recorder.row`)."""
    s = frame.state
    scalars = row_from(frame.t, truth=frame.truth or s, measured=s, reference=frame.reference,
                       commanded=frame.commanded)
    actual = frame.truth.thrust_n if frame.truth is not None else frame.thrust_n
    internals = json.dumps(jsonable(frame.estimates), allow_nan=False) if frame.estimates else ""
    link = frame.link
    if driven is None:
        driven = _driven_by_mode(frame)
    if fresh is None:
        fresh = link.fresh if link is not None else True
    packet = (None, None) if link is None else (link.sample_seq, link.sample_time_s)
    counts = (None,) * len(LINK_COLUMNS) if link is None else tuple(getattr(link, f) for f in LINK_COLUMNS.values())
    saturated = [int(x) for x in frame.saturated]
    # Thrusters 7, ... go after the server's columns (extra_thruster_columns): the six-thruster layout stays.
    return (*scalars, *actual[:6], *frame.thrust_n[:6], *saturated[:6], frame.mode.active.value,
            frame.controller, int(driven[0]), int(driven[1]), int(fresh), *packet, *counts, internals,
            *actual[6:], *frame.thrust_n[6:], *saturated[6:])


def _driven_by_mode(frame: "TelemetryFrame") -> tuple[bool, bool]:
    """The axes the frame's mode gives the controller (the supervisor passes the exact ones)."""
    from .modes import Active, Mode, axes_driven

    m = frame.mode
    if not frame.armed or m.active is Active.estop:
        return False, False
    return axes_driven(Mode(m.active, m.auto_depth, m.auto_pitch))


def _write_json_atomically(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(jsonable(data), indent=2, allow_nan=False, default=str) + "\n")
    tmp.replace(path)


def _hold_writer_lock(fh: TextIO) -> None:
    """Take the exclusive lock a live recording holds on its telemetry.csv (released on close or kill)."""
    if fcntl is None:
        return
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # a file system without flock: runs being written are told by ``exclude`` only
        pass


def _being_written(fh: Any) -> bool:
    """Whether a live recorder holds the writer lock of this telemetry.csv (open for reading)."""
    if fcntl is None:
        return False
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    return False


_TAIL_BYTES = 1 << 16  # far more than a row (about 1 kB with the internals)


def _whole_rows(csv_path: Path) -> tuple[int, float | None] | None:
    """(rows, t of the last row) counting whole rows only; None if a recorder is writing it.

    A row is whole when its newline was written: a last line without one (cut by a kill)
    is left out. Reads the file in 1 MB chunks, so a long run costs no more memory than that.
    """
    newlines = 0
    head = tail = b""
    with csv_path.open("rb") as fh:
        if _being_written(fh):
            return None
        while chunk := fh.read(1 << 20):
            newlines += chunk.count(b"\n")
            if len(head) < _TAIL_BYTES:
                head += chunk[:_TAIL_BYTES]
            tail = (tail + chunk)[-_TAIL_BYTES:]
    rows = max(newlines - 1, 0)  # the header is the first whole line
    if rows == 0:
        return 0, None
    header = next(csv.reader([head.split(b"\n", 1)[0].decode(errors="replace")]), [])
    whole = tail[: tail.rfind(b"\n")]
    last = whole[whole.rfind(b"\n") + 1:].decode(errors="replace")
    try:
        row = next(csv.reader([last]))
        return rows, float(row[header.index("t_s") if "t_s" in header else 0])
    except (StopIteration, ValueError, IndexError):
        return rows, None


def mark_unfinished(root: Path, *, exclude: Iterable[str] = ()) -> list[str]:
    """Mark the recordings under ``root`` that never finished as interrupted; their ids.

    A recording whose ``meta.json`` has ``finished: null`` (or has no ``meta.json``) and that
    no recorder is writing (none holds its ``telemetry.csv`` lock, and its id is not in
    ``exclude``) keeps ``finished: null`` and gets ``"interrupted": true``, with ``rows`` and
    ``last_t_s`` recounted from the whole rows of its ``telemetry.csv``. Runs already marked,
    and folders whose ``meta.json`` cannot be read, are left as they are. Call it when the
    server starts (before its first recorder, or with that recorder's id in ``exclude`` where
    ``flock`` is unavailable).

    Parameters
    ----------
    root : Path
        The recordings folder.
    exclude : iterable of str
        Run ids to leave alone.

    Returns
    -------
    list of str
        The ids marked now, sorted.
    """
    if not root.is_dir():
        return []
    skip = set(exclude)
    marked = []
    for path in sorted(root.iterdir()):
        csv_path = path / "telemetry.csv"
        if path.name in skip or not csv_path.is_file():
            continue
        meta_path = path / "meta.json"
        try:
            meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"id": path.name, "finished": None}
            if not isinstance(meta, dict) or meta.get("finished") is not None or meta.get("interrupted"):
                continue
            counted = _whole_rows(csv_path)
            if counted is None:
                continue
            meta.setdefault("id", path.name)
            meta.update(finished=None, interrupted=True, rows=counted[0], last_t_s=counted[1])
            _write_json_atomically(meta_path, meta)
        except (OSError, ValueError) as exc:
            log.warning("recording %s: cannot mark it interrupted (%s)", path.name, exc)
            continue
        marked.append(path.name)
    return marked


def being_written(path: Path) -> bool:
    """Whether a recorder (of this process or another) holds the lock of the recording at ``path``."""
    try:
        with (path / "telemetry.csv").open("r") as fh:
            return _being_written(fh)
    except OSError:
        return False


def list_runs(root: Path) -> list[dict[str, Any]]:
    """The metadata of every recording under ``root``, newest first (folders with a telemetry.csv)."""
    if not root.is_dir():
        return []
    return [read_meta(p) for p in sorted(root.iterdir(), reverse=True) if (p / "telemetry.csv").is_file()]


def recording_metrics(path: Path, *, since_s: float | None = None, until_s: float | None = None,
                      max_bytes: int | None = None) -> dict[str, Any]:
    """The Table 8.3 metrics of a recording (the JSON of ``acrov run --json``'s metrics part)."""
    from acrov_core.experiments.metrics import compute_metrics

    ts = load_timeseries(path, since_s=since_s, until_s=until_s, max_bytes=max_bytes)
    return compute_metrics(ts).model_dump(mode="json")
