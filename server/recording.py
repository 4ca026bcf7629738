"""Every session is recorded as it runs, flushed at least every second.

A recording is a folder ``<recordings>/<run id>/`` with

- ``telemetry.csv``: one row per control period, the columns of ``acrov run``'s
  ``timeseries.csv`` (floats written with ``repr``, so they read back bit-exact) plus
  ``mode``, ``controller`` and ``internals`` (the controller's internal state as JSON);
- ``events.jsonl``: commands, mode changes, gain edits, events and alerts, one JSON per line;
- ``meta.json``: scenario, seed, controller, period, thruster limit and the impacts.

:func:`load_timeseries` turns a recording back into a :class:`~acrov_core.timeseries.TimeSeries`
and :func:`recording_metrics` computes its Table 8.3 metrics, exactly as ``acrov run`` does.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from acrov_core.errors import UserError
from acrov_core.simulation import Frame
from acrov_core.timeseries import ImpactRecord, TimeSeries

__all__ = ["Recorder", "COLUMNS", "load_timeseries", "recording_metrics", "list_runs", "read_meta", "RUN_ID"]

_SCALARS = TimeSeries._SCALARS
COLUMNS = (*_SCALARS, *(f"thrust{i}_n" for i in range(1, 7)), *(f"thrust{i}_cmd_n" for i in range(1, 7)),
           *(f"saturated{i}" for i in range(1, 7)), "mode", "controller", "internals")
RUN_ID = re.compile(r"^[A-Za-z0-9_.-]{1,100}$")


def _json_safe(value: Any) -> Any:
    """NaN and infinities become None (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


class Recorder:
    """Writes one run; ``row`` per period, ``event`` for anything else; ``maybe_flush`` each period."""

    def __init__(self, root: Path, meta: dict[str, Any], *, flush_interval_s: float = 1.0) -> None:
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
                     "rows": 0, **meta}
        self._csv_file: TextIO = (self.path / "telemetry.csv").open("w", newline="")
        self._events: TextIO = (self.path / "events.jsonl").open("w")
        self._writer = csv.writer(self._csv_file, lineterminator="\n")
        self._writer.writerow(COLUMNS)
        self._flush_interval = flush_interval_s
        self._last_flush = time.monotonic()
        self.closed = False
        self.flushed_bytes = 0
        self._write_meta()

    def row(self, f: Frame, mode: str, controller: str) -> None:
        t = f.truth
        internals = json.dumps(_json_safe(f.internals), allow_nan=False) if f.internals else ""
        self._writer.writerow((
            f.t_s, t.depth_m, t.eta[4], t.eta[3], t.eta[5], t.eta[0], t.eta[1], f.sample.depth_m, f.sample.pitch_rad,
            f.sample.depth_rate_mps, f.reference.depth_m, f.reference.pitch_rad, f.wrench.tau_z_n,
            f.wrench.tau_theta_nm, *f.thrust_n, *(float(x) for x in f.allocation.thrust_n),
            *(int(bool(x)) for x in f.allocation.saturated), mode, controller, internals))
        self.meta["rows"] += 1

    def event(self, kind: str, t_s: float, /, **data: Any) -> None:
        record = {**data, "wall": time.time(), "t_s": t_s, "kind": kind}
        self._events.write(json.dumps(_json_safe(record), allow_nan=False, default=str) + "\n")

    def update_meta(self, **changes: Any) -> None:
        self.meta.update(changes)
        self._write_meta()

    def maybe_flush(self, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        if now - self._last_flush >= self._flush_interval:
            self.flush(now)

    def flush(self, now: float | None = None) -> None:
        if self.closed:
            return
        self._csv_file.flush()
        self._events.flush()
        self.flushed_bytes = self._csv_file.tell()  # readers stop here: the rest may be half a row
        self._last_flush = time.monotonic() if now is None else now

    def close(self) -> None:
        if self.closed:
            return
        self.flush()
        self.meta["finished"] = datetime.now(timezone.utc).isoformat()
        self._write_meta()
        self._csv_file.close()
        self._events.close()
        self.closed = True

    def _write_meta(self) -> None:
        tmp = self.path / "meta.json.tmp"
        tmp.write_text(json.dumps(_json_safe(self.meta), indent=2, allow_nan=False, default=str) + "\n")
        tmp.replace(self.path / "meta.json")


def read_meta(path: Path) -> dict[str, Any]:
    try:
        return json.loads((path / "meta.json").read_text())
    except (OSError, ValueError):
        return {"id": path.name}


def list_runs(root: Path) -> list[dict[str, Any]]:
    if not root.is_dir():
        return []
    return [read_meta(p) for p in sorted(root.iterdir(), reverse=True) if (p / "telemetry.csv").exists()]


def _resolve(path: Path) -> tuple[Path, dict[str, Any]]:
    """A recording folder, its telemetry.csv, or an ``acrov run`` timeseries.csv -> (csv, meta)."""
    if path.is_dir():
        csv_path = path / "telemetry.csv"
        if not csv_path.exists():
            csv_path = path / "timeseries.csv"
        return csv_path, read_meta(path)
    meta = read_meta(path.parent) if (path.parent / "meta.json").exists() else {}
    return path, meta


def load_timeseries(path: Path, *, since_s: float | None = None, until_s: float | None = None,
                    max_bytes: int | None = None) -> TimeSeries:
    """A recording (or ``acrov run``'s timeseries.csv) as a TimeSeries, optionally a window of it.

    A window [since_s, until_s) is re-based to start at t = 0 (metrics count from the start).
    ``max_bytes`` reads only the flushed part of a recording still being written.
    """
    csv_path, meta = _resolve(Path(path))
    try:
        with csv_path.open("rb") as fh:
            text = fh.read(-1 if max_bytes is None else max_bytes).decode()
    except OSError as exc:
        raise UserError(f"{csv_path}: cannot read ({exc.strerror})") from None
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise UserError(f"{csv_path}: empty file") from None
    missing = [c for c in (*_SCALARS, "thrust1_n") if c not in header]
    if missing:
        raise UserError(f"{csv_path}: not a recording (missing columns {', '.join(missing)})")
    index = {name: i for i, name in enumerate(header)}
    rows = [r for r in reader if r]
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


def _to_timeseries(rows: list[list[str]], index: dict[str, int], meta: dict[str, Any], t0: float) -> TimeSeries:
    def column(name: str) -> np.ndarray:
        i = index[name]
        return np.array([float(r[i]) for r in rows], dtype=float)

    def block(fmt: str, kind: type = float) -> np.ndarray:
        cols = [index.get(fmt.format(k)) for k in range(1, 7)]
        if any(c is None for c in cols):
            return np.zeros((len(rows), 6), dtype=kind)
        return np.array([[kind(float(r[c])) for c in cols] for r in rows], dtype=kind)  # type: ignore[index]

    scalars = [column(name) for name in _SCALARS]
    if t0:
        scalars[0] = scalars[0] - t0
    internals = _internals(rows, index)
    impacts = [ImpactRecord(float(i["t_s"]) - t0, float(i["force_n"]), float(i["duration_s"]),
                            tuple(i.get("direction", (0.0, 0.0, 1.0))))  # type: ignore[arg-type]
               for i in meta.get("impacts", []) if t0 <= float(i["t_s"]) <= t0 + scalars[0][-1] + 1e-9]
    return TimeSeries(*scalars, thrust_n=block("thrust{}_n"), thrust_cmd_n=block("thrust{}_cmd_n"),
                      saturated=block("saturated{}", bool), internals=internals, impacts=impacts,
                      thrust_limit_n=float(meta.get("thrust_limit_n", 1.1)))


def _internals(rows: list[list[str]], index: dict[str, int]) -> dict[str, np.ndarray]:
    i = index.get("internals")
    out: dict[str, list[float]] = {}
    if i is None:  # an ``acrov run`` CSV: the internals are plain columns after saturated6
        known = set(COLUMNS)
        for name, j in index.items():
            if name not in known:
                out[name] = [float(r[j]) if r[j] != "" else math.nan for r in rows]
        return {k: np.array(v) for k, v in out.items()}
    for n, r in enumerate(rows):
        values = json.loads(r[i]) if r[i] else {}
        for key, value in values.items():
            out.setdefault(key, [math.nan] * n).append(math.nan if value is None else float(value))
        for column in out.values():
            if len(column) < n + 1:
                column.append(math.nan)
    return {k: np.array(v, dtype=float) for k, v in out.items()}


def recording_metrics(path: Path, *, since_s: float | None = None, until_s: float | None = None,
                      max_bytes: int | None = None) -> dict[str, Any]:
    """The Table 8.3 metrics of a recording (the JSON of ``acrov run --json``'s metrics part)."""
    from acrov_core.metrics import compute_metrics

    ts = load_timeseries(path, since_s=since_s, until_s=until_s, max_bytes=max_bytes)
    return compute_metrics(ts).model_dump(mode="json")
