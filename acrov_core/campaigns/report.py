"""``acrov campaign report DIR``: an HTML page and PNGs per controller from a campaign's results.

Per controller: the distribution of every kept metric (histograms), the probability of
surfacing and of never settling in depth (no ``depth.settling_time_s``), which parameters
matter (Spearman's rank correlation of each parameter with each metric and with failure),
and the failure envelope: the samples in the plane of the two parameters most correlated
with failure (with the depth RMSE where nothing failed), failed runs marked. A run *fails*
when it surfaced or never settled in depth. Spearman's rho needs no model of the response
and suits any sampling; Sobol indices would need Saltelli's design, which the spec does not
draw.
"""

from __future__ import annotations

import html
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError
from .results import RESULTS, read_results

__all__ = ["ControllerReport", "analyse", "write_report"]

_SETTLING = "depth.settling_time_s"
_FALLBACK = "depth.ss_rmse_m"


@dataclass
class ControllerReport:
    """One controller's figures: counts, probabilities, correlations [-1, 1], the envelope's axes."""

    controller: str
    runs: int
    p_surfaced: float
    p_never_settled: float | None
    failed: np.ndarray
    spearman: dict[str, dict[str, float]]
    ranked: list[str]
    target: str


def _column(rows: list[dict[str, str]], name: str) -> np.ndarray:
    return np.array([float(r[name]) if r[name] not in ("", "nan") else math.nan for r in rows])


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    from scipy import stats

    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return math.nan
    return float(stats.spearmanr(x[ok], y[ok]).statistic)


def analyse(rows: list[dict[str, str]], parameters: list[str], metrics: list[str]) -> ControllerReport:
    """One controller's rows (strings, as read) into its :class:`ControllerReport`."""
    surfaced = np.array([r["surfaced"] == "true" for r in rows])
    never = np.array([r[_SETTLING] == "" for r in rows]) if _SETTLING in metrics else None
    failed = surfaced | never if never is not None else surfaced
    targets = [*metrics, "failure"]
    values = {m: _column(rows, m) for m in metrics}
    values["failure"] = failed.astype(float)
    spearman = {p: {m: _spearman(_column(rows, p), values[m]) for m in targets} for p in parameters}
    target = "failure" if 0 < failed.sum() < len(rows) else (_FALLBACK if _FALLBACK in metrics else metrics[0])

    def strength(p: str) -> float:
        rho = spearman[p][target]
        return -1.0 if math.isnan(rho) else abs(rho)

    return ControllerReport(controller=rows[0]["controller"], runs=len(rows), p_surfaced=float(surfaced.mean()),
                            p_never_settled=None if never is None else float(never.mean()), failed=failed,
                            spearman=spearman, ranked=sorted(parameters, key=strength, reverse=True), target=target)


def _plots(rep: ControllerReport, rows: list[dict[str, str]], metrics: list[str], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    cols = 3
    nrows = max(1, math.ceil(len(metrics) / cols))
    fig, axes = plt.subplots(nrows, cols, figsize=(11, 2.6 * nrows), squeeze=False)
    for ax, m in zip(axes.flat, metrics):
        v = _column(rows, m)
        v = v[np.isfinite(v)]
        ax.hist(v, bins=20, color="tab:blue") if v.size else ax.text(0.5, 0.5, "never reached", ha="center")
        ax.set_title(f"{m} ({v.size}/{len(rows)} runs)", fontsize=8)
    for ax in list(axes.flat)[len(metrics):]:
        ax.axis("off")
    fig.suptitle(f"{rep.controller}: metric distributions")
    fig.tight_layout()
    paths.append(out / f"{rep.controller}-metrics.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)
    if len(rep.ranked) >= 2:
        px, py = rep.ranked[:2]
        x, y = _column(rows, px), _column(rows, py)
        fig, ax = plt.subplots(figsize=(6, 4.5))
        if rep.target == "failure":
            ok = ~rep.failed
            ax.scatter(x[ok], y[ok], s=14, c="tab:blue", label="held depth")
            ax.scatter(x[~ok], y[~ok], s=18, c="tab:red", marker="x", label="surfaced or never settled")
            ax.legend(fontsize=8)
        else:
            sc = ax.scatter(x, y, s=14, c=_column(rows, rep.target), cmap="viridis")
            fig.colorbar(sc, ax=ax, label=rep.target)
        ax.set_xlabel(px)
        ax.set_ylabel(py)
        ax.set_title(f"{rep.controller}: failure envelope ({rep.target} ~ the two strongest parameters)", fontsize=9)
        fig.tight_layout()
        paths.append(out / f"{rep.controller}-envelope.png")
        fig.savefig(paths[-1], dpi=90)
        plt.close(fig)
    return paths


def _fmt(x: float | None) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2f}"


def write_report(out_dir: str | Path) -> Path:
    """Write ``report.html`` and the PNGs into a campaign's results folder.

    Raises
    ------
    UserError
        Not a campaign folder, or no rows yet.
    """
    folder = Path(out_dir)
    try:
        manifest: dict[str, Any] = json.loads((folder / "campaign.json").read_text())
        rows = list(read_results(folder / RESULTS))
    except (OSError, ValueError) as exc:
        raise UserError(f"{folder}: not a campaign's results folder ({exc})") from None
    if not rows:
        raise UserError(f"{folder / RESULTS}: no runs yet")
    spec = manifest["spec"]
    parameters, metrics = list(spec["parameters"]), list(spec["metrics"])
    by_ctrl: dict[str, list[dict[str, str]]] = {}
    for r in rows:
        by_ctrl.setdefault(r["controller"], []).append(r)
    parts = [f"<h1>Campaign {html.escape(manifest['name'])}</h1>",
             f"<p>{html.escape(spec.get('description') or '')}</p>",
             f"<p>{len(rows)} runs; scenario {html.escape(spec['scenario'])}, {spec['sampling']['samples']} samples "
             f"({spec['sampling']['method']}, seed {spec['sampling']['seed']}). A run fails when it surfaced or "
             "never settled in depth.</p>",
             "<table border=1 cellpadding=3><tr><th>controller</th><th>runs</th><th>P(surfacing)</th>"
             "<th>P(never settling)</th><th>most influential (|Spearman rho| with the target)</th></tr>"]
    reports = [analyse(rs, parameters, metrics) for rs in by_ctrl.values()]
    for rep in reports:
        top = ", ".join(f"{html.escape(p)} ({_fmt(rep.spearman[p][rep.target])})" for p in rep.ranked[:3])
        parts.append(f"<tr><td>{rep.controller}</td><td>{rep.runs}</td><td>{_fmt(rep.p_surfaced)}</td>"
                     f"<td>{_fmt(rep.p_never_settled)}</td><td>{top} vs {rep.target}</td></tr>")
    parts.append("</table>")
    for rep in reports:
        pngs = _plots(rep, by_ctrl[rep.controller], metrics, folder)
        head = "".join(f"<th>{html.escape(m)}</th>" for m in [*metrics, "failure"])
        body = "".join(f"<tr><td>{html.escape(p)}</td>" + "".join(
            f"<td>{_fmt(rep.spearman[p][m])}</td>" for m in [*metrics, "failure"]) + "</tr>" for p in rep.ranked)
        parts += [f"<h2>{rep.controller}</h2>", *(f'<img src="{p.name}">' for p in pngs),
                  "<h3>Spearman rank correlation, parameter x metric</h3>",
                  f"<table border=1 cellpadding=3><tr><th>parameter</th>{head}</tr>{body}</table>"]
    page = folder / "report.html"
    page.write_text("<!doctype html><html><head><meta charset='utf-8'><title>campaign report</title></head><body>"
                    + "\n".join(parts) + "</body></html>\n")
    return page
