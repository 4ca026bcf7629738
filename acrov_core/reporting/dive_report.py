"""The dive report of a recording: a self-contained HTML file (images embedded) and a PDF.

From a recording folder (``telemetry.csv``, ``events.jsonl``, ``meta.json``, ``marks.json`` and
``marks/*.jpg``): the vehicle, plant, controller and gains, the date and duration; depth and
pitch against the plan with the marks on them; the time spent per depth band; the modes'
timeline; every alert, failsafe and e-stop; the Table 8.3 metrics of each held segment (the
reference at rest for at least ``min_hold_s``); for a dam scan, each row (depth level of the
plan) flown with its depth error and time on row, and the rows missed; then every mark in time
order with its snapshot, telemetry and note. The HTML needs nothing but itself (PNG figures and
JPEG snapshots as ``data:`` URIs); the PDF is matplotlib's (``PdfPages``), one page per figure
and per mark, its images embedded.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acrov_core.errors import UserError
from acrov_core.experiments.metrics import compute_metrics
from acrov_core.recording.marks_file import read_marks
from acrov_core.recording.recordings import load_timeseries, read_meta

__all__ = ["DiveReport", "build_report", "write_report", "report_job", "held_segments", "DEPTH_BAND_M"]

#: Width of the depth bands of "time per depth band" [m].
DEPTH_BAND_M = 0.5
_ROW_TOLERANCE_M = 0.01


@dataclass
class DiveReport:
    """What the report says, before it is written."""

    folder: Path
    meta: dict[str, Any]
    t_s: np.ndarray
    depth_m: np.ndarray
    ref_depth_m: np.ndarray
    pitch_rad: np.ndarray
    ref_pitch_rad: np.ndarray
    modes: list[tuple[float, float, str]]
    events: list[dict[str, Any]]
    segments: list[dict[str, Any]]
    bands: list[tuple[float, float, float]]
    rows: list[dict[str, Any]] | None
    marks: list[dict[str, Any]]


def _events(folder: Path) -> list[dict[str, Any]]:
    out = []
    path = folder / "events.jsonl"
    if path.is_file():
        for line in path.read_text(errors="replace").splitlines():
            try:
                event = json.loads(line)
            except ValueError:
                continue
            if isinstance(event, dict):
                out.append(event)
    return out


def _modes(folder: Path) -> list[tuple[float, float, str]]:
    """The modes' timeline from the CSV's ``mode`` column: (start, end, mode) [s]."""
    path = folder / "telemetry.csv"
    spans: list[tuple[float, float, str]] = []
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, [])
        if "mode" not in header:
            return []
        it, im = header.index("t_s"), header.index("mode")
        start = last = None
        current = ""
        for row in reader:
            try:
                t = float(row[it])
            except (ValueError, IndexError):
                continue
            mode = row[im]
            if start is None:
                start, current = t, mode
            elif mode != current:
                spans.append((start, t, current))
                start, current = t, mode
            last = t
        if start is not None and last is not None:
            spans.append((start, last, current))
    return spans


def held_segments(t: np.ndarray, ref_depth: np.ndarray, ref_pitch: np.ndarray, *, min_hold_s: float = 5.0
                  ) -> list[tuple[float, float]]:
    """Spans where the reference is at rest (depth within 1 mm and pitch within 0.01 deg) for ``min_hold_s``."""
    if len(t) < 2:
        return []
    still = np.r_[False, (np.abs(np.diff(ref_depth)) < 1e-3) & (np.abs(np.diff(ref_pitch)) < 1.75e-4)]
    spans = []
    i, n = 0, len(t)
    while i < n:
        if not still[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and still[j + 1]:
            j += 1
        a, b = t[i - 1], t[j]
        if b - a >= min_hold_s:
            spans.append((float(a), float(b)))
        i = j + 1
    return spans


def _plan_rows(meta: dict[str, Any]) -> list[tuple[float, float]] | None:
    """A dam scan's rows: (depth, planned time on row) of each dwell level of the scenario's plan; None otherwise."""
    name = str(meta.get("scenario") or "")
    if "dam" not in name:
        return None
    from acrov_core.experiments.scenarios import load_scenario

    try:
        trajectory = load_scenario(name).build_trajectory()
    except Exception:  # noqa: BLE001 - a scenario no longer there: the rows come from the recording only
        return None
    points = trajectory.points
    rows = []
    for a, b in zip(points, points[1:]):
        if abs(a.depth_m - b.depth_m) < 1e-6 and a.depth_m > 0.05 and b.t_s - a.t_s >= 1.0:
            rows.append((float(a.depth_m), float(b.t_s - a.t_s)))
    return rows


def build_report(folder: Path, *, min_hold_s: float = 5.0) -> DiveReport:
    """Read a recording folder into a :class:`DiveReport` (raises UserError if it is not one)."""
    folder = Path(folder)
    if not (folder / "telemetry.csv").is_file() and not (folder / "timeseries.csv").is_file():
        raise UserError(f"{folder}: not a recording folder (no telemetry.csv)")
    meta = read_meta(folder) if (folder / "meta.json").is_file() else {"id": folder.name}
    ts = load_timeseries(folder)
    t = np.asarray(ts.t_s, dtype=float)
    if len(t) < 2:
        raise UserError(f"{folder}: fewer than two rows: nothing to report")
    depth, ref_d = np.asarray(ts.depth_meas_m, dtype=float), np.asarray(ts.ref_depth_m, dtype=float)
    pitch, ref_p = np.asarray(ts.pitch_meas_rad, dtype=float), np.asarray(ts.ref_pitch_rad, dtype=float)
    events = _events(folder)
    segments = []
    for a, b in held_segments(t, ref_d, ref_p, min_hold_s=min_hold_s)[:30]:
        seg = load_timeseries(folder, since_s=a, until_s=b)
        metrics = compute_metrics(seg).model_dump(mode="json") if len(seg) > 2 else {}
        segments.append({"start_s": a, "end_s": b, "ref_depth_m": float(ref_d[np.searchsorted(t, b) - 1]),
                         "metrics": metrics})
    period = float(np.median(np.diff(t)))
    edges = np.arange(math.floor(max(0.0, np.nanmin(depth)) / DEPTH_BAND_M) * DEPTH_BAND_M,
                      np.nanmax(depth) + DEPTH_BAND_M, DEPTH_BAND_M)
    counts, _ = np.histogram(depth[np.isfinite(depth)], bins=edges) if len(edges) > 1 else (np.array([]), None)
    bands = [(float(edges[i]), float(edges[i + 1]), float(c) * period) for i, c in enumerate(counts) if c]
    rows = None
    plan_rows = _plan_rows(meta)
    if plan_rows is not None:
        rows = []
        at_rest = np.r_[False, np.abs(np.diff(ref_d)) < 1e-3]
        for level, planned in plan_rows:
            on = at_rest & (np.abs(ref_d - level) < _ROW_TOLERANCE_M)
            flown = float(on.sum()) * period
            err = (depth - ref_d)[on]
            rows.append({"depth_m": level, "planned_s": planned, "time_on_row_s": flown,
                         "rmse_m": float(np.sqrt(np.mean(err ** 2))) if err.size else None,
                         "max_error_m": float(np.max(np.abs(err))) if err.size else None,
                         "missed": flown < 0.5 * planned})
    return DiveReport(folder=folder, meta=meta, t_s=t, depth_m=depth, ref_depth_m=ref_d, pitch_rad=pitch,
                      ref_pitch_rad=ref_p, modes=_modes(folder) if (folder / "telemetry.csv").is_file() else [],
                      events=[e for e in events if _listed(e)], segments=segments, bands=bands, rows=rows,
                      marks=read_marks(folder, events))


def _listed(event: dict[str, Any]) -> bool:
    """Alerts (raised and cleared), failsafes and e-stops."""
    kind = str(event.get("kind"))
    return kind in ("alert", "failsafe", "estop") or (kind == "mode" and event.get("active") == "estop")


# --- figures --------------------------------------------------------------------------------------
def _figures(r: DiveReport) -> list[tuple[str, Any]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    ax1.plot(r.t_s, r.depth_m, label="depth (measured)")
    ax1.plot(r.t_s, r.ref_depth_m, "--", label="plan / reference")
    ax1.invert_yaxis()
    ax1.set_ylabel("depth [m]")
    ax2.plot(r.t_s, np.degrees(r.pitch_rad), label="pitch (measured)")
    ax2.plot(r.t_s, np.degrees(r.ref_pitch_rad), "--", label="plan / reference")
    ax2.set_ylabel("pitch [deg]")
    ax2.set_xlabel("vehicle time [s]")
    for m in r.marks:
        for ax in (ax1, ax2):
            ax.axvline(float(m["t_s"]), color="tab:red", lw=0.8, alpha=0.7)
        ax1.annotate(str(m.get("id")), (float(m["t_s"]), ax1.get_ylim()[1]), color="tab:red", fontsize=7,
                     rotation=90, va="top")
    ax1.legend(loc="best", fontsize=8)
    ax2.legend(loc="best", fontsize=8)
    fig.tight_layout()
    figs.append(("Depth and pitch against the plan (red: marks)", fig))

    fig, ax = plt.subplots(figsize=(9, 1.8 + 0.15 * len({m for _, _, m in r.modes})))
    names = sorted({m for _, _, m in r.modes})
    for a, b, mode in r.modes:
        ax.broken_barh([(a, max(b - a, 1e-3))], (names.index(mode) - 0.4, 0.8))
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("vehicle time [s]")
    fig.tight_layout()
    figs.append(("Modes", fig))

    fig, ax = plt.subplots(figsize=(6, 2.5))
    if r.bands:
        ax.barh([f"{a:.1f}-{b:.1f} m" for a, b, _ in r.bands], [s for _, _, s in r.bands])
        ax.invert_yaxis()
    ax.set_xlabel("time [s]")
    fig.tight_layout()
    figs.append(("Time per depth band", fig))
    return figs


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


# --- text -------------------------------------------------------------------------------------------
def _fmt(v: Any, unit: str = "", digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}g}{unit}"
    return f"{v}{unit}"


def _summary(r: DiveReport) -> list[tuple[str, str]]:
    m = r.meta
    gains = m.get("gains")
    return [("Run", str(m.get("id", r.folder.name))), ("Date", str(m.get("started") or "–")),
            ("Duration", f"{r.t_s[-1] - r.t_s[0]:.1f} s of vehicle time ({len(r.t_s)} periods)"),
            ("Vehicle / backend", f"AC-ROV · {m.get('backend', '–')}"),
            ("Scenario / plant", f"{m.get('scenario', '–')} · {m.get('plant') or 'its own plant'}"),
            ("Controller", str(m.get("controller", "–"))),
            ("Gains", ", ".join(f"{k}={_fmt(v)}" for k, v in gains.items()) if isinstance(gains, dict) else "–"),
            ("Finished", "interrupted (the server stopped)" if m.get("interrupted") else str(m.get("finished") or "–"))]


def _segment_line(s: dict[str, Any]) -> list[str]:
    d, p = s["metrics"].get("depth", {}), s["metrics"].get("pitch", {})
    return [f"{s['start_s']:.1f}-{s['end_s']:.1f} s", f"{s['ref_depth_m']:.2f} m",
            _fmt(d.get("settling_time_s"), " s"), _fmt(d.get("ss_max_error_m") and d["ss_max_error_m"] * 100, " cm"),
            _fmt(d.get("ss_rmse_m") and d["ss_rmse_m"] * 100, " cm"),
            _fmt(p.get("ss_rmse_rad") and math.degrees(p["ss_rmse_rad"]), "°"),
            _fmt(s["metrics"].get("rms_force_n"), " N")]


_SEG_HEAD = ["segment", "depth", "settling", "max err", "RMSE depth", "RMSE pitch", "RMS force"]
_ROW_HEAD = ["row depth", "planned", "time on row", "RMSE", "max error", ""]


def _row_line(row: dict[str, Any]) -> list[str]:
    return [f"{row['depth_m']:.2f} m", f"{row['planned_s']:.1f} s", f"{row['time_on_row_s']:.1f} s",
            _fmt(row["rmse_m"] and row["rmse_m"] * 100, " cm"), _fmt(row["max_error_m"] and row["max_error_m"] * 100,
                                                                      " cm"),
            "MISSED" if row["missed"] else "flown"]


def _event_line(e: dict[str, Any]) -> str:
    kind = str(e.get("kind"))
    if kind == "alert":
        return f"{float(e.get('t_s') or 0):.1f} s  alert {e.get('event')} {e.get('code')} ({e.get('severity')}): " \
               f"{e.get('message', '')}"
    data = {k: v for k, v in e.items() if k not in ("kind", "t_s", "wall")}
    return f"{float(e.get('t_s') or 0):.1f} s  {kind}: {json.dumps(data, default=str)[:200]}"


def _mark_lines(m: dict[str, Any]) -> list[str]:
    tel = m.get("telemetry") or {}
    plan = m.get("plan") or {}
    lines = [f"{m.get('id')} at {float(m.get('t_s') or 0):.2f} s · {m.get('severity')} · by {m.get('source')}",
             f"note: {m.get('note') or '(none)'}",
             f"depth {_fmt(tel.get('depth_m'), ' m')} · pitch "
             f"{_fmt(tel.get('pitch_rad') is not None and math.degrees(tel['pitch_rad']), '°')} · heading "
             f"{_fmt(tel.get('yaw_rad') is not None and math.degrees(tel['yaw_rad']) % 360, '°')} · mode "
             f"{tel.get('mode', '–')}"]
    if plan:
        lines.append(f"plan {plan.get('name')} row {plan.get('row')} (elapsed {_fmt(plan.get('elapsed_s'), ' s')})")
    if not m.get("snapshot"):
        lines.append(f"no snapshot: {m.get('without_camera') or 'no camera'}")
    return lines


def _table(head: list[str], rows: list[list[str]]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _html(r: DiveReport, figures: list[tuple[str, bytes]]) -> tuple[str, int]:
    images = 0
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>Dive report "
             f"{html.escape(str(r.meta.get('id', r.folder.name)))}</title><style>"
             "body{font-family:sans-serif;max-width:60em;margin:2em auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:2px 6px;font-size:90%}img{max-width:100%}"
             ".mark{border-top:1px solid #888;margin-top:1em}</style></head><body>",
             f"<h1>Dive report — {html.escape(str(r.meta.get('id', r.folder.name)))}</h1>",
             _table(["", ""], [[k, v] for k, v in _summary(r)])]
    for title, png in figures:
        parts.append(f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' "
                     f"src='data:image/png;base64,{base64.b64encode(png).decode()}'>")
        images += 1
    parts.append("<h2>Time per depth band</h2>" + _table(["band", "time"], [[f"{a:.1f}-{b:.1f} m", f"{s:.1f} s"]
                                                                          for a, b, s in r.bands]))
    parts.append("<h2>Modes</h2>" + _table(["from", "to", "mode"], [[f"{a:.1f} s", f"{b:.1f} s", m]
                                                                    for a, b, m in r.modes]))
    parts.append("<h2>Alerts, failsafes and e-stops</h2>" + ("<ul>" + "".join(
        f"<li>{html.escape(_event_line(e))}</li>" for e in r.events) + "</ul>" if r.events else "<p>None.</p>"))
    parts.append("<h2>Held segments (Table 8.3 metrics)</h2>" + (
        _table(_SEG_HEAD, [_segment_line(s) for s in r.segments]) if r.segments else "<p>No held segment.</p>"))
    if r.rows is not None:
        missed = [f"{row['depth_m']:.2f} m" for row in r.rows if row["missed"]]
        parts.append("<h2>Dam scan rows</h2>" + _table(_ROW_HEAD, [_row_line(row) for row in r.rows])
                     + f"<p>Rows missed: {html.escape(', '.join(missed) or 'none')}</p>")
    parts.append(f"<h2>Marks ({len(r.marks)})</h2>")
    for m in r.marks:
        parts.append("<div class='mark' data-mark='" + html.escape(str(m.get("id"))) + "'>"
                     + "".join(f"<p>{html.escape(line)}</p>" for line in _mark_lines(m)))
        jpeg = _snapshot(r.folder, m)
        if jpeg is not None:
            parts.append(f"<img alt='snapshot {html.escape(str(m.get('id')))}' "
                         f"src='data:image/jpeg;base64,{base64.b64encode(jpeg).decode()}'>")
            images += 1
        parts.append("</div>")
    parts.append("</body></html>")
    return "".join(parts), images


def _snapshot(folder: Path, mark: dict[str, Any]) -> bytes | None:
    rel = mark.get("snapshot")
    if not rel:
        return None
    path = (folder / str(rel)).resolve()
    if folder.resolve() not in path.parents or not path.is_file():
        return None
    return path.read_bytes()


def _pdf(r: DiveReport, figures: list[tuple[str, Any]], out: Path) -> int:
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages
    from PIL import Image

    images = 0
    with PdfPages(out) as pdf:
        page = plt.figure(figsize=(8.27, 11.69))
        lines = [f"Dive report — {r.meta.get('id', r.folder.name)}", ""] + [f"{k}: {v}" for k, v in _summary(r)]
        lines += ["", "Alerts, failsafes and e-stops:"] + [_event_line(e)[:110] for e in r.events[:40]]
        lines += ["", "Held segments (Table 8.3): " + " | ".join(_SEG_HEAD)]
        lines += ["  " + " | ".join(_segment_line(s)) for s in r.segments[:20]]
        if r.rows is not None:
            lines += ["", "Dam scan rows: " + " | ".join(_ROW_HEAD)] + ["  " + " | ".join(_row_line(x)) for x in r.rows]
        page.text(0.05, 0.97, "\n".join(lines), va="top", family="monospace", fontsize=7, wrap=True)
        pdf.savefig(page)
        plt.close(page)
        for title, fig in figures:
            fig.suptitle(title, fontsize=10)
            pdf.savefig(fig)
        for m in r.marks:
            page = plt.figure(figsize=(8.27, 11.69))
            page.text(0.05, 0.97, "\n".join(_mark_lines(m)), va="top", fontsize=9)
            jpeg = _snapshot(r.folder, m)
            if jpeg is not None:
                ax = page.add_axes((0.05, 0.3, 0.9, 0.55))
                ax.imshow(np.asarray(Image.open(io.BytesIO(jpeg)).convert("RGB")))
                ax.set_axis_off()
                images += 1
            pdf.savefig(page)
            plt.close(page)
    return images


def write_report(folder: Path, out: Path | None = None, *, pdf: bool = True) -> dict[str, Any]:
    """Write ``report.html`` (and ``report.pdf``) for a recording folder into ``out`` (default FOLDER/report).

    Returns
    -------
    dict
        ``html`` and ``pdf``: the files written (relative to ``folder`` when inside it); ``images``:
        images embedded in the HTML; ``pdf_images``: snapshots placed in the PDF.
    """
    import matplotlib.pyplot as plt

    report = build_report(folder)
    out = Path(out) if out is not None else Path(folder) / "report"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{out}: cannot write the report there ({exc.strerror})") from None
    figures = _figures(report)
    text, images = _html(report, [(title, _png(fig)) for title, fig in figures])
    (out / "report.html").write_text(text)
    pdf_images = None
    if pdf:
        pdf_images = _pdf(report, figures, out / "report.pdf")
    for _, fig in figures:
        plt.close(fig)

    def rel(p: Path) -> str:
        try:
            return str(p.relative_to(folder))
        except ValueError:
            return str(p)

    return {"html": rel(out / "report.html"), "pdf": rel(out / "report.pdf") if pdf else None, "images": images,
            "pdf_images": pdf_images, "marks": len(report.marks)}


def report_job(folder: Path, out: Path, pdf: bool) -> dict[str, Any]:
    """:func:`write_report` for a worker process: a user mistake comes back as ``{"error": ...}``."""
    try:
        return write_report(folder, out, pdf=pdf)
    except UserError as exc:
        return {"error": str(exc)}
