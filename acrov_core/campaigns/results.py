"""A campaign's results folder: ``results.csv`` (one row per run, appended) and ``campaign.json``.

Each finished run is appended as one line and flushed to disk before the next, so a killed
campaign loses only the runs that were in flight; a line cut short by the kill is dropped
when the campaign resumes. ``campaign.json`` holds the spec's fingerprint and the columns: a
folder belongs to one campaign, and a different spec pointed at it is refused.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence, TextIO

from ..errors import UserError
from acrov_core.experiments.metrics import RunMetrics
from .spec import IMPACT_FIELDS, CampaignSpec

__all__ = ["RESULTS", "columns", "metric_row", "format_value", "ResultsFile", "read_results"]

RESULTS = "results.csv"
_MANIFEST = "campaign.json"
SATURATION = ("saturation_fraction_5", "saturation_fraction_6")


def columns(spec: CampaignSpec, n_impacts: int) -> list[str]:
    """The CSV header: identity, the parameters, the kept metrics, per-impact recovery, surfaced, saturation."""
    impact_cols = [f"impact{i + 1}.{f}" for i in range(n_impacts) for f in IMPACT_FIELDS]
    return ["sample_id", "controller", "seed", *spec.parameters, *spec.metrics, *impact_cols, "surfaced",
            *SATURATION]


def metric_row(metrics: RunMetrics, kept: Sequence[str]) -> dict[str, Any]:
    """A run's metrics by column name (None where a metric was not reached)."""
    data = metrics.model_dump()
    row: dict[str, Any] = {}
    for name in kept:
        node: Any = data
        for part in name.split("."):
            node = node[part]
        row[name] = node
    for i, imp in enumerate(data["impacts"]):
        for f in IMPACT_FIELDS:
            row[f"impact{i + 1}.{f}"] = imp[f]
    row["surfaced"] = data["surfaced"]
    row[SATURATION[0]], row[SATURATION[1]] = data["saturation_fraction"]
    return row


def format_value(value: Any) -> str:
    """A cell: floats as ``repr`` (they read back as the same float), None empty, booleans true/false."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def _line(values: Sequence[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


class ResultsFile:
    """The results of one campaign in ``out_dir``: which runs are done, and appending more.

    Parameters
    ----------
    out_dir : path
        Created if missing.
    spec : CampaignSpec
        The campaign; a folder holding another campaign's results raises UserError.
    header : sequence of str
        The columns (:func:`columns`).
    """

    def __init__(self, out_dir: str | Path, spec: CampaignSpec, header: Sequence[str]) -> None:
        self.dir = Path(out_dir)
        self.path = self.dir / RESULTS
        self.header = list(header)
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--out {self.dir}: cannot create ({exc.strerror})") from None
        self._check_manifest(spec)
        self.done: set[tuple[int, str]] = self._read_done()
        self._stream: TextIO | None = None

    def _check_manifest(self, spec: CampaignSpec) -> None:
        manifest = self.dir / _MANIFEST
        mine = {"name": spec.name, "fingerprint": spec.fingerprint(), "columns": self.header,
                "spec": spec.model_dump(mode="json")}
        if manifest.exists():
            try:
                theirs = json.loads(manifest.read_text())
            except (OSError, ValueError) as exc:
                raise UserError(f"{manifest}: unreadable ({exc}); remove the folder or choose another --out") from None
            if theirs.get("fingerprint") != mine["fingerprint"]:
                raise UserError(f"--out {self.dir} holds campaign {theirs.get('name')!r} with another spec: "
                                "choose another --out (or delete it to start again)")
        else:
            manifest.write_text(json.dumps(mine, indent=2) + "\n")

    def _read_done(self) -> set[tuple[int, str]]:
        if not self.path.exists() or self.path.stat().st_size == 0:
            self.path.write_text(_line(self.header))
            return set()
        raw = self.path.read_bytes()
        if not raw.endswith(b"\n"):  # a row cut by a kill: drop it (its run is redone)
            with self.path.open("rb+") as f:
                f.truncate(raw.rfind(b"\n") + 1)
        done = set()
        for row in read_results(self.path):
            done.add((int(row["sample_id"]), row["controller"]))
        return done

    def append(self, row: Mapping[str, Any]) -> None:
        """Write one run's row and flush it to disk."""
        if self._stream is None:
            self._stream = self.path.open("a", newline="")
        self._stream.write(_line([format_value(row.get(c)) for c in self.header]))
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self.done.add((int(row["sample_id"]), str(row["controller"])))

    def close(self) -> None:
        if self._stream is not None:
            self._stream.close()
            self._stream = None


def read_results(path: str | Path) -> Iterator[dict[str, str]]:
    """The rows of a ``results.csv`` as strings by column (empty: not reached)."""
    with Path(path).open(newline="") as f:
        yield from csv.DictReader(f)
