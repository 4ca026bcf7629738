"""``acrov campaign report DIR``: an HTML page and PNGs per controller from a campaign's results.

Per controller: the distribution of every kept metric (histograms), the probability of
surfacing and of never settling in depth (no ``depth.settling_time_s``), which parameters
matter (Spearman's rank correlation of each parameter with each metric and with failure),
and the failure envelope: the samples in the plane of the two parameters most correlated
with failure (with the depth RMSE where nothing failed), failed runs marked. A run *fails*
when it surfaced or never settled in depth. Spearman's rho needs no model of the response
and suits any sampling. On Saltelli's design (``method = "saltelli"``) the report adds, per
controller, the first-order and total Sobol' indices of every parameter on every metric reached
in all runs and on failure, with bootstrap intervals (:mod:`.sensitivity`): a table beside the
Spearman ranks and a bar chart (``CONTROLLER-sobol.png``).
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
from .sensitivity import SobolIndices, sobol_indices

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
    sobol: SobolIndices | None = None
    sobol_note: str = ""


def _column(rows: list[dict[str, str]], name: str) -> np.ndarray:
    return np.array([float(r[name]) if r[name] not in ("", "nan") else math.nan for r in rows])


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    from scipy import stats

    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return math.nan
    return float(stats.spearmanr(x[ok], y[ok]).statistic)


def _sobol(rows: list[dict[str, str]], parameters: list[str], outputs: dict[str, np.ndarray],
           n: int) -> tuple[SobolIndices | None, str]:
    """Sobol' indices of the outputs that allow them, and a note on those left out (and why)."""
    expected = n * (len(parameters) + 2)
    ids = [int(r["sample_id"]) for r in rows]
    if sorted(ids) != list(range(expected)):
        return None, (f"no Sobol' indices: {len(set(ids))} of the design's {expected} points have run "
                      "(resume the campaign)")
    order = np.argsort(ids)
    kept: dict[str, np.ndarray] = {}
    left_out = []
    for name, v in outputs.items():
        v = v[order]
        missing = int((~np.isfinite(v)).sum())
        if missing:
            left_out.append(f"{name} (not reached in {missing} runs)")
        elif np.ptp(v) == 0:
            left_out.append(f"{name} (the same in every run)")
        else:
            kept[name] = v
    # An index needs the output in every run (a settling never reached has none: failure covers it) and a variance.
    note = ("no Sobol' indices for " + ", ".join(left_out)) if left_out else ""
    if not kept:
        return None, note
    return sobol_indices(kept, parameters, n), note


def analyse(rows: list[dict[str, str]], parameters: list[str], metrics: list[str], *,
            saltelli_n: int | None = None) -> ControllerReport:
    """One controller's rows (strings, as read) into its :class:`ControllerReport`.

    ``saltelli_n``: the campaign drew Saltelli's design of that many base samples; the report
    then holds Sobol' indices too (when every design point has run).
    """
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

    sobol, note = _sobol(rows, parameters, values, saltelli_n) if saltelli_n is not None else (None, "")
    return ControllerReport(controller=rows[0]["controller"], runs=len(rows), p_surfaced=float(surfaced.mean()),
                            p_never_settled=None if never is None else float(never.mean()), failed=failed,
                            spearman=spearman, ranked=sorted(parameters, key=strength, reverse=True), target=target,
                            sobol=sobol, sobol_note=note)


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
    if rep.sobol is not None:
        paths.append(_sobol_plot(rep.controller, rep.sobol, out))
    return paths


def _sobol_plot(controller: str, sob: SobolIndices, out: Path) -> Path:
    """Bars of S1 and ST per parameter, one panel per output, the bootstrap intervals as error bars."""
    import matplotlib.pyplot as plt

    cols = min(3, len(sob.outputs))
    nrows = math.ceil(len(sob.outputs) / cols)
    d = len(sob.parameters)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 0.9 + 0.32 * d * nrows + 0.8 * nrows),
                             squeeze=False)
    y = np.arange(d)
    for k, (ax, name) in enumerate(zip(axes.flat, sob.outputs)):
        for off, est, ci, label, colour in ((-0.2, sob.first_order, sob.first_ci, "first order S1", "tab:blue"),
                                             (0.2, sob.total_order, sob.total_ci, "total ST", "tab:orange")):
            err = np.abs(np.stack([est[k] - ci[0, k], ci[1, k] - est[k]]))
            ax.barh(y + off, est[k], height=0.4, xerr=err, color=colour, label=label, capsize=2)
        ax.set_yticks(y, sob.parameters if k % cols == 0 else [""] * d, fontsize=7)
        ax.invert_yaxis()
        ax.axvline(0, color="k", lw=0.5)
        ax.set_title(name, fontsize=8)
    for ax in list(axes.flat)[len(sob.outputs):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"{controller}: Sobol' indices (N = {sob.n}, {sob.confidence_level:.0%} bootstrap intervals)",
                 fontsize=9)
    fig.tight_layout()
    path = out / f"{controller}-sobol.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _sobol_table(sob: SobolIndices) -> str:
    """The indices as an HTML table: a row per parameter, S1 and ST [interval] per output."""
    head = "".join(f"<th>{html.escape(o)}</th>" for o in sob.outputs)
    body = []
    for j, p in enumerate(sob.parameters):
        cells = "".join(
            f"<td>S1 {_fmt(sob.first_order[k, j])} [{_fmt(sob.first_ci[0, k, j])}, {_fmt(sob.first_ci[1, k, j])}]"
            f"<br>ST {_fmt(sob.total_order[k, j])} [{_fmt(sob.total_ci[0, k, j])}, {_fmt(sob.total_ci[1, k, j])}]"
            "</td>" for k in range(len(sob.outputs)))
        body.append(f"<tr><td>{html.escape(p)}</td>{cells}</tr>")
    return f"<table border=1 cellpadding=3><tr><th>parameter</th>{head}</tr>{''.join(body)}</table>"


def _top_total(rep: ControllerReport) -> str:
    """The three largest total indices on the report's target (failure, or the fallback metric)."""
    sob = rep.sobol
    if sob is None or rep.target not in sob.outputs:
        return "n/a"
    k = sob.outputs.index(rep.target)
    order = np.argsort(-sob.total_order[k])[:3]
    return ", ".join(f"{html.escape(sob.parameters[j])} ({_fmt(sob.total_order[k, j])})" for j in order)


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
    sampling = spec["sampling"]
    saltelli_n = int(sampling["samples"]) if sampling["method"] == "saltelli" else None
    by_ctrl: dict[str, list[dict[str, str]]] = {}
    for r in rows:
        by_ctrl.setdefault(r["controller"], []).append(r)
    design = (f"Saltelli's design of {saltelli_n} base samples, {saltelli_n * (len(parameters) + 2)} points"
              if saltelli_n is not None else f"{sampling['samples']} samples ({sampling['method']}")
    parts = [f"<h1>Campaign {html.escape(manifest['name'])}</h1>",
             f"<p>{html.escape(spec.get('description') or '')}</p>",
             f"<p>{len(rows)} runs; scenario {html.escape(spec['scenario'])}, {design}, seed {sampling['seed']}). "
             "A run fails when it surfaced or never settled in depth.</p>",
             "<table border=1 cellpadding=3><tr><th>controller</th><th>runs</th><th>P(surfacing)</th>"
             "<th>P(never settling)</th><th>most influential (|Spearman rho| with the target)</th>"
             + ("<th>largest total Sobol' indices on the target</th>" if saltelli_n is not None else "") + "</tr>"]
    reports = [analyse(rs, parameters, metrics, saltelli_n=saltelli_n) for rs in by_ctrl.values()]
    for rep in reports:
        top = ", ".join(f"{html.escape(p)} ({_fmt(rep.spearman[p][rep.target])})" for p in rep.ranked[:3])
        sobol_cell = f"<td>{_top_total(rep)}</td>" if saltelli_n is not None else ""
        parts.append(f"<tr><td>{rep.controller}</td><td>{rep.runs}</td><td>{_fmt(rep.p_surfaced)}</td>"
                     f"<td>{_fmt(rep.p_never_settled)}</td><td>{top} vs {rep.target}</td>{sobol_cell}</tr>")
    parts.append("</table>")
    for rep in reports:
        pngs = _plots(rep, by_ctrl[rep.controller], metrics, folder)
        head = "".join(f"<th>{html.escape(m)}</th>" for m in [*metrics, "failure"])
        body = "".join(f"<tr><td>{html.escape(p)}</td>" + "".join(
            f"<td>{_fmt(rep.spearman[p][m])}</td>" for m in [*metrics, "failure"]) + "</tr>" for p in rep.ranked)
        parts += [f"<h2>{rep.controller}</h2>", *(f'<img src="{p.name}">' for p in pngs),
                  "<h3>Spearman rank correlation, parameter x metric</h3>",
                  f"<table border=1 cellpadding=3><tr><th>parameter</th>{head}</tr>{body}</table>"]
        if saltelli_n is not None:
            level = f"{rep.sobol.confidence_level:.0%} " if rep.sobol is not None else ""
            parts.append("<h3>Sobol' indices, parameter x output: first order S1 and total ST "
                         f"[{level}bootstrap interval]</h3>")
            if rep.sobol is not None:
                parts.append(_sobol_table(rep.sobol))
            if rep.sobol_note:
                parts.append(f"<p>{html.escape(rep.sobol_note)}</p>")
    page = folder / "report.html"
    page.write_text("<!doctype html><html><head><meta charset='utf-8'><title>campaign report</title></head><body>"
                    + "\n".join(parts) + "</body></html>\n")
    return page
