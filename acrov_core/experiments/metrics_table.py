"""The metrics table that ``acrov run``, ``acrov compare`` and ``acrov recording metrics`` print.

:func:`format_metrics` lays out one or more runs' :class:`~acrov_core.experiments.metrics.RunMetrics`,
optionally beside the thesis' Table 8.3 entries (:mod:`acrov_core.experiments.thesis_data`).
"""

from __future__ import annotations

import math
from typing import Mapping

from acrov_core.experiments.metrics import RunMetrics
from acrov_core.experiments.thesis_data import ThesisEntry

__all__ = ["format_metrics"]


def _num(value: float | None, scale: float, unit: str, digits: int) -> str:
    return "-" if value is None else f"{value * scale:.{digits}f} {unit}"


def _times(values: list[float | None] | tuple[float, ...]) -> str:
    if not values:
        return ""
    return "/".join("never" if v is None else f"{v:.0f}" if float(v).is_integer() else f"{v:.1f}"
                    for v in values) + " s"


def _rows_run(m: RunMetrics) -> dict[str, tuple[str, str]]:
    cm, deg = 100.0, 180.0 / math.pi
    overshoots = [i.max_overshoot_m for i in m.impacts if i.max_overshoot_m is not None]
    p_overshoots = [i.pitch_max_overshoot_rad for i in m.impacts if i.pitch_max_overshoot_rad is not None]
    overshoot = _num(max(overshoots), cm, "cm", 1) if overshoots else ("-" if m.impacts else "")
    if m.surfaced and m.impacts:
        overshoot = f"surfaces ({overshoot})"
    return {
        "settling": (_num(m.depth.settling_time_s, 1, "s", 1), _num(m.pitch.settling_time_s, 1, "s", 1)),
        "ss max err": (_num(m.depth.ss_max_error_m, cm, "cm", 2), _num(m.pitch.ss_max_error_rad, deg, "deg", 2)),
        "ss RMSE": (_num(m.depth.ss_rmse_m, cm, "cm", 2), _num(m.pitch.ss_rmse_rad, deg, "deg", 2)),
        "error at 15 s": (_num(m.depth.error_at_15s_m, cm, "cm", 1), ""),
        "RMS force": (_num(m.rms_force_n, 1, "N", 2), ""),
        "input noise": (_num(m.input_noise_n, 1, "N", 2), ""),
        "saturation 5/6": (f"{100 * m.saturation_fraction[0]:.0f} % / {100 * m.saturation_fraction[1]:.0f} %", ""),
        "surfaced": ("yes" if m.surfaced else "no", ""),
        "recovery": (_times([i.recovery_time_s for i in m.impacts]),
                     _times([i.pitch_recovery_time_s for i in m.impacts])),
        "max overshoot": (overshoot, _num(max(p_overshoots), deg, "deg", 1) if p_overshoots else ""),
    }


def _rows_thesis(e: ThesisEntry) -> dict[str, tuple[str, str]]:
    cm, deg = 100.0, 180.0 / math.pi

    def opt(v: float | None, scale: float, unit: str, digits: int) -> str:
        return "" if v is None else _num(v, scale, unit, digits)

    return {
        "settling": (opt(e.depth_settling_time_s, 1, "s", 0), opt(e.pitch_settling_time_s, 1, "s", 0)),
        "ss max err": (opt(e.depth_ss_max_error_m, cm, "cm", 2), opt(e.pitch_ss_max_error_rad, deg, "deg", 2)),
        "ss RMSE": (opt(e.depth_ss_rmse_m, cm, "cm", 2), opt(e.pitch_ss_rmse_rad, deg, "deg", 2)),
        "RMS force": (opt(e.rms_force_n, 1, "N", 2), ""),
        "input noise": (opt(e.input_noise_n, 1, "N", 2), ""),
        "recovery": (_times(e.depth_recovery_s), _times(e.pitch_recovery_s)),
        "max overshoot": ("surfaces" if e.surfaced else opt(e.depth_max_overshoot_m, cm, "cm", 0),
                          opt(e.pitch_max_overshoot_rad, deg, "deg", 0)),
    }


_ROW_ORDER = ("settling", "ss max err", "ss RMSE", "error at 15 s", "RMS force", "input noise", "saturation 5/6",
              "surfaced", "recovery", "max overshoot")


def format_metrics(metrics: RunMetrics | Mapping[str, RunMetrics], *,
                   thesis: ThesisEntry | Mapping[str, ThesisEntry] | None = None) -> str:
    """A plain-text table of one or more runs, optionally beside Table 8.3 entries.

    Depths are shown in cm and angles in degrees (the UI's units). Each run or thesis entry
    gives two columns, z and th. Impact rows appear only when some column has impacts.

    Parameters
    ----------
    metrics : RunMetrics or mapping of label -> RunMetrics
        A single run is labelled "sim".
    thesis : ThesisEntry or mapping of label -> ThesisEntry, optional
        e.g. ``THESIS_TABLE_8_3["nominal"]["pid"]`` (labelled "thesis").
    """
    runs = {"sim": metrics} if isinstance(metrics, RunMetrics) else dict(metrics)
    theses = {} if thesis is None else ({"thesis": thesis} if isinstance(thesis, ThesisEntry) else dict(thesis))
    columns: list[tuple[str, dict[str, tuple[str, str]]]] = [(k, _rows_run(v)) for k, v in runs.items()]
    columns += [(k, _rows_thesis(v)) for k, v in theses.items()]
    with_impacts = any(m.impacts for m in runs.values()) or any(e.depth_recovery_s for e in theses.values())
    order = [r for r in _ROW_ORDER if with_impacts or r not in ("recovery", "max overshoot")]
    header = [""] + [f"{label} {axis}" for label, _ in columns for axis in ("z", "th")]
    table = [header]
    for row in order:
        cells = [row]
        for _, rows in columns:
            cells += list(rows.get(row, ("", "")))
        table.append(cells)
    widths = [max(len(r[i]) for r in table) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))).rstrip()
             for r in table]
    return "\n".join(lines)
