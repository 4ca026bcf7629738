"""The book example of thesis ch. 6.2-6.3 (Hovakimyan & Cao 2010, p. 29): plain vs extended L1.

Plant (eq. 6.1): x_dot = A x + b (u + theta^T x), y = c x, with
A = [[0, 1], [-1, -1.4]], b = [0, 1], c = [1, 0], theta = [-4, -4.5] (unknown to the controller).
A is Hurwitz, so Am = A (k_m = 0). The book's L1: predictor x_hat_dot = Am x_hat + b (u + theta_hat^T x),
theta_hat_dot = Gamma Proj(theta_hat, -x_tilde^T P b x) with Gamma = 10000, and
u_a = -C(s) (theta_hat^T x - k_g r) with C(s) = 160 / (s + 160), for r = 100 cos(0.2 t).
The extension (eq. 6.4) adds u_p = -g(e, r) outside the filter:
g = 25 |e|^0.1 sgn(e) if |e| > 0.1 |r|, 100 e / (0.1 |r|)^0.9 otherwise, with our floor on
0.1 |r| (:data:`DELTA_MIN`) where r crosses zero.

It runs on the very blocks the vehicle's L1 uses (:class:`~acrov_core.controllers.l1.L1Law`:
predictor, gradient adaptation with the projection operator, the D(s) = 1/s filter) and the
same :func:`~acrov_core.controllers.l1_extended.nonlinear_p`. Integration: dt = 1e-4 s, exact
zero-order hold for the plant and the predictor, and a semi-implicit adaptation (estimate
first, then predictor): with |x| near 100 the adaptation loop's frequency is about
sqrt(Gamma b^T P b) |x|, some 9e3 rad/s, beyond forward Euler's reach at that step.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acrov_core.controllers.l1 import L1Controller, L1Law, zoh
from acrov_core.controllers.l1_extended import L1ExtNPController, nonlinear_p, np_delta
from acrov_core.errors import UserError

__all__ = [
    "BOOK_A",
    "BOOK_B",
    "BOOK_C",
    "BOOK_THETA",
    "DELTA_MIN",
    "BOOK_CONTROLLERS",
    "BookRun",
    "simulate_book_example",
    "run_book_example",
    "book_metrics",
    "plot_book_example",
    "run_book_example_cli",
]

BOOK_A = np.array([[0.0, 1.0], [-1.0, -1.4]])
BOOK_B = np.array([[0.0], [1.0]])
BOOK_C = np.array([[1.0, 0.0]])
BOOK_THETA = np.array([-4.0, -4.5])
BOOK_GAMMA = 1e4
BOOK_FILTER_RAD_S = 160.0
#: Ball containing the estimate (ours: the book's Theta is not printed in the thesis; ||theta|| = 6.0).
BOOK_BOUND = 10.0
#: Floor of delta = 0.1 |r| (ours): 1 % of the reference amplitude.
DELTA_MIN = 1.0
#: The metrics skip the initial transient (the first 10 s).
METRICS_FROM_S = 10.0


@dataclass(frozen=True)
class _BookVariant:
    """One of the book's two designs: whether it adds eq. 6.4's u_p, and its line in Figs. 6.1 / 6.3."""

    augmented: bool
    colour: str
    label: str


#: The book's designs, under the names of the vehicle controllers they are the single-input form of.
_VARIANTS = {
    L1Controller.name: _BookVariant(augmented=False, colour="tab:blue", label="Classical L1 controller"),
    L1ExtNPController.name: _BookVariant(augmented=True, colour="black", label="Extended L1 controller"),
}
BOOK_CONTROLLERS = tuple(_VARIANTS)


class BookRun:
    """Recorded time series of one book-example run (every ``record_every`` steps)."""

    def __init__(self, controller: str, t: np.ndarray, y: np.ndarray, r: np.ndarray, u: np.ndarray,
                 u_p: np.ndarray, theta_hat: np.ndarray) -> None:
        self.controller, self.t, self.y, self.r, self.u, self.u_p, self.theta_hat = controller, t, y, r, u, u_p, theta_hat


def _reference(t: float) -> float:
    return 100.0 * math.cos(0.2 * t)


def simulate_book_example(controller: str = "l1", *, duration_s: float = 50.0, dt_s: float = 1e-4,
                          record_dt_s: float = 0.01) -> BookRun:
    """Simulate the book's plant under plain L1 (``"l1"``) or the extension (``"l1_ext_np"``).

    Parameters
    ----------
    controller : {"l1", "l1_ext_np"}
    duration_s : float
        Length of the run [s] (Figs. 6.1 and 6.3 show 50 s).
    dt_s : float
        Integration and control step [s].
    record_dt_s : float
        Recording period [s].
    """
    if controller not in BOOK_CONTROLLERS:
        raise UserError(f"book-example runs {' or '.join(BOOK_CONTROLLERS)}, not {controller!r}")
    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise UserError(f"duration must be a positive number of seconds, got {duration_s}")
    law = L1Law(am=BOOK_A, bm=BOOK_B, c=BOOK_C, dt_s=dt_s, k=np.array([BOOK_FILTER_RAD_S]), omega=np.array([1.0]),
                law="gradient", gamma=BOOK_GAMMA, bound=BOOK_BOUND, n_regressors=2, elementwise=False)
    try:  # 10^5 periods or more: the law's kernels compiled, where numba is installed (the same floats)
        law.use_compiled_kernels()
    except ModuleNotFoundError as exc:
        if exc.name not in ("numba", "llvmlite"):
            raise
    plant_a = BOOK_A + BOOK_B @ BOOK_THETA[None, :]
    ad, bd = zoh(plant_a, BOOK_B, dt_s)
    x = np.zeros(2)
    law.reset(x)
    gradient = law.gradient
    assert gradient is not None  # law="gradient" above
    n = int(round(duration_s / dt_s))
    every = max(1, int(round(record_dt_s / dt_s)))
    rows: list[tuple[float, ...]] = []
    extended = _VARIANTS[controller].augmented
    for i in range(n + 1):
        t = i * dt_s
        r = _reference(t)
        law.observe(x, x)                         # semi-implicit: estimate first ...
        u_a = float(law.command(np.array([r]))[0])
        u_p = 0.0
        if extended:
            e = float(x[0]) - r
            u_p = -nonlinear_p(e, 25.0, 100.0, 0.1, np_delta(r, 0.1, DELTA_MIN))
        u = u_a + u_p
        if i % every == 0:
            w = gradient.w[:, 0]
            rows.append((t, float(x[0]), r, u, u_p, float(w[0]), float(w[1])))
        if i == n:
            break
        law.propagate(np.array([u]))               # ... then predictor
        x = ad @ x + bd[:, 0] * u
        if not np.isfinite(x).all():
            raise FloatingPointError(f"book example diverged at t = {t:.4f} s")
    a = np.array(rows)
    return BookRun(controller, a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5:7])


def book_metrics(run: BookRun, *, from_s: float = METRICS_FROM_S, max_lag_s: float = 5.0) -> dict[str, Any]:
    """RMSE, maximum |y - r| and the lag of y behind r after ``from_s``.

    The lag is the shift tau in [-max_lag_s, max_lag_s] that maximises the correlation of
    y(t) with r(t - tau) (positive: y lags r).
    """
    m = run.t >= from_s
    t, y, r = run.t[m], run.y[m], run.r[m]
    e = y - r
    dt = float(np.median(np.diff(t)))
    k_max = int(round(max_lag_s / dt))
    best_k, best = 0, -math.inf
    for k in range(-k_max, k_max + 1):
        # y(t) against r(t - tau): Pearson's coefficient over the overlap (the window is
        # shorter than a period, so a raw product would favour the larger overlap).
        a, b = (y[k:], r[: len(r) - k]) if k >= 0 else (y[:k], r[-k:])
        if len(a) < 3:
            continue
        c = float(np.corrcoef(a, b)[0, 1])
        if c > best:
            best, best_k = c, k
    return {
        "controller": run.controller,
        "rmse": float(np.sqrt(np.mean(e * e))),
        "max_error": float(np.max(np.abs(e))),
        "lag_s": best_k * dt,
    }


def run_book_example(controller: str = "l1", **kwargs: Any) -> dict[str, Any]:
    """Simulate and return ``{"controller", "rmse", "max_error", "lag_s"}`` (after the first 10 s)."""
    return book_metrics(simulate_book_example(controller, **kwargs))


def plot_book_example(runs: list[BookRun], path: str | Path) -> Path:
    """A figure like Figs. 6.1 / 6.3: the reference dashed, each controller's output solid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(runs[0].t, runs[0].r, "--", color="tab:red", label="Reference trajectory")
    for run in runs:
        variant = _VARIANTS.get(run.controller)
        ax.plot(run.t, run.y, color=variant.colour if variant else None,
                label=variant.label if variant else run.controller)
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("y(t)")
    ax.set_ylim(-150, 150)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left")
    ax.set_title("Book example (Hovakimyan & Cao p. 29; thesis Figs. 6.1, 6.3)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_book_example_cli(controller: str, *, json_out: bool, out_dir: str | Path) -> int:
    """``acrov run book-example --controller l1|l1_ext_np [--json]``: metrics and a figure.

    Writes ``<out_dir>/book-example-<controller>/figure.png`` and ``metrics.json``; with
    ``json_out`` prints the metrics object and nothing else.
    """
    run = simulate_book_example(controller)
    metrics = book_metrics(run)
    out = Path(out_dir) / f"book-example-{controller}"
    out.mkdir(parents=True, exist_ok=True)
    plot_book_example([run], out / "figure.png")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    if json_out:
        sys.stdout.write(json.dumps(metrics, allow_nan=False) + "\n")
    else:
        print(f"book example, {controller}: RMSE {metrics['rmse']:.3f}, max |e| {metrics['max_error']:.3f}, "
              f"lag {metrics['lag_s']:.2f} s (after the first {METRICS_FROM_S:g} s)")
        print(f"wrote {out / 'figure.png'}, {out / 'metrics.json'}")
    return 0
