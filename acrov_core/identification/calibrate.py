"""Calibration of the ``pool`` plant on the thesis' own measurements (Table 8.3, ch. 8.7).

What is fitted
--------------
The pool plant's physical parameters (:data:`FIT_PARAMETERS`), each inside its documented
range (the plant file's ``[ranges]``), so that the four thesis controllers at their thesis
gains (:data:`CALIBRATION_CONTROLLERS`) reproduce Table 8.3's **nominal and buoyancy**
cells: per controller settling time, steady-state maximum error and RMSE per axis, RMS
force, and the input noise in nominal (60 cells, :func:`table_cells`). The impacts row of
Table 8.3 is never used here: it is the validation set.

The residual of a cell is the log-ratio r = ln(ours / thesis); a cell is *within 2x* when
|r| <= ln 2. A metric that is ``never`` reached (a settling time of None) gets the finite
residual ln :data:`NEVER_RATIO` (= ln 4: outside 2x, but bounded, so one unsettled axis
cannot dominate the fit). The cost is the soft-L1 loss of the residuals scaled by ln 2,
sum 2 (sqrt(1 + (r / ln 2)^2) - 1): quadratic for cells inside 2x, linear beyond, so cells
the plant cannot reach do not pull the others out of their band.

The optimiser (:func:`minimise_in_box`) works in the unit box of transformed parameters
(log for a parameter whose range is positive and spans more than a factor of 3, linear
otherwise): a scrambled Sobol design (fixed seed) explores, then a bounded Nelder-Mead
polishes the best point. Settling times jump (an axis leaves its band once, or not), so
the cost is piecewise constant in places: no derivatives are used. The runs are
deterministic (each scenario's sensor-noise seed), so the same command gives the same fit.

The impacts (force, lever arm) are then sized, not fitted to Table 8.3
(:func:`size_impacts`): the thesis' PID displaced the vehicle by 5-15 cm (ch. 8.2) and its
steady-state push of 5 cm came with a pitch variation of 6 deg (ch. 8.3.2).
"""

from __future__ import annotations

import math
import re
import os
import tempfile
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from acrov_core.errors import UserError
from acrov_core.experiments.metrics import RunMetrics
from acrov_core.experiments.plant_files import PlantSpec, load_plant
from acrov_core.experiments.thesis_data import THESIS_TABLE_8_3, ThesisEntry

__all__ = [
    "CALIBRATION_CONTROLLERS",
    "FIT_SCENARIOS",
    "NEVER_RATIO",
    "WITHIN_FACTOR",
    "FIT_PARAMETERS",
    "CellSpec",
    "CELL_SPECS",
    "Cell",
    "table_cells",
    "count_within",
    "soft_l1_cost",
    "ParameterMap",
    "BoxFit",
    "minimise_in_box",
    "compass_search",
    "METHODS",
    "population_size",
    "global_search",
    "PlantObjective",
    "CalibrationResult",
    "calibrate",
    "ImpactSizing",
    "measure_pushes",
    "size_impacts",
    "default_workers",
    "update_plant_text",
]

#: The thesis' four controllers of Table 8.3, at their thesis (default) gains.
CALIBRATION_CONTROLLERS: tuple[str, ...] = ("pid", "nasf", "l1", "l1_ext_pid")
#: Table 8.3's fitted scenarios -> the pool scenarios that fly them.
FIT_SCENARIOS: Mapping[str, str] = {"nominal": "pool-nominal", "buoyancy": "pool-buoyancy"}
#: The ratio a ``never`` counts as (outside 2x; finite, so the loss stays bounded).
NEVER_RATIO = 4.0
#: A cell agrees when ours is within this factor of the thesis'.
WITHIN_FACTOR = 2.0

#: The fitted parameters (dotted plant names); the rest of the pool plant stays as estimated. Eight, so
#: that the budget (about 60 evaluations in 30 min on two shared cores) can explore them: the pitch's
#: quadratic damping and added inertia (ranges 0.5-1.5x) are left at their estimates, the pitch loop
#: being set by its linear damping and righting moment; the floatability is measured (ch. 7.3.2) and
#: pool-buoyancy's -1.4 N is tied to it.
FIT_PARAMETERS: tuple[str, ...] = (
    "vehicle.damping_heave_nspm",
    "vehicle.quadratic_damping_heave_ns2pm2",
    "vehicle.added_mass_heave_kg",
    "vehicle.damping_pitch_nmsprad",
    "vehicle.righting_moment_nm",
    "thrusters.dead_zone_n",
    "thrusters.hysteresis_n",
    "thrusters.time_constant_s",
)


# --- the cells of Table 8.3 --------------------------------------------------------------------

@dataclass(frozen=True)
class CellSpec:
    """One metric of Table 8.3: how to read it from our run and from the thesis' entry."""

    metric: str
    unit: str
    scale: float
    ours: Callable[[RunMetrics], float | None]
    thesis: Callable[[ThesisEntry], float | None]


_DEG = 180.0 / math.pi

#: The cells per controller, in Table 8.3's order (a spec whose thesis value is blank is skipped).
CELL_SPECS: tuple[CellSpec, ...] = (
    CellSpec("depth settling", "s", 1.0, lambda m: m.depth.settling_time_s, lambda e: e.depth_settling_time_s),
    CellSpec("pitch settling", "s", 1.0, lambda m: m.pitch.settling_time_s, lambda e: e.pitch_settling_time_s),
    CellSpec("depth ss max err", "cm", 100.0, lambda m: m.depth.ss_max_error_m, lambda e: e.depth_ss_max_error_m),
    CellSpec("pitch ss max err", "deg", _DEG, lambda m: m.pitch.ss_max_error_rad,
             lambda e: e.pitch_ss_max_error_rad),
    CellSpec("depth ss RMSE", "cm", 100.0, lambda m: m.depth.ss_rmse_m, lambda e: e.depth_ss_rmse_m),
    CellSpec("pitch ss RMSE", "deg", _DEG, lambda m: m.pitch.ss_rmse_rad, lambda e: e.pitch_ss_rmse_rad),
    CellSpec("RMS force", "N", 1.0, lambda m: m.rms_force_n, lambda e: e.rms_force_n),
    CellSpec("input noise", "N", 1.0, lambda m: m.input_noise_n, lambda e: e.input_noise_n),
)


@dataclass(frozen=True)
class Cell:
    """One scalar cell of Table 8.3 beside ours (SI values; ``ours`` None means never)."""

    scenario: str
    controller: str
    metric: str
    unit: str
    scale: float
    ours: float | None
    thesis: float

    @property
    def log_ratio(self) -> float:
        """ln(ours / thesis); a ``never`` (or a non-positive value) counts as ln NEVER_RATIO."""
        if self.ours is None or not self.ours > 0 or not math.isfinite(self.ours):
            return math.log(NEVER_RATIO)
        return math.log(self.ours / self.thesis)

    @property
    def within_2x(self) -> bool:
        """Whether ours is within a factor of :data:`WITHIN_FACTOR` of the thesis' value."""
        return abs(self.log_ratio) <= math.log(WITHIN_FACTOR) + 1e-12

    def as_dict(self) -> dict[str, Any]:
        """Plain data (SI values and the display unit) for ``--json``."""
        return {"scenario": self.scenario, "controller": self.controller, "metric": self.metric,
                "unit": self.unit, "ours": None if self.ours is None else self.ours * self.scale,
                "thesis": self.thesis * self.scale, "log_ratio": self.log_ratio, "within_2x": self.within_2x}


def table_cells(metrics: Mapping[tuple[str, str], RunMetrics], *,
                scenarios: Sequence[str] = tuple(FIT_SCENARIOS),
                controllers: Sequence[str] = CALIBRATION_CONTROLLERS) -> list[Cell]:
    """Table 8.3's scalar cells beside ours (60 for nominal and buoyancy).

    Parameters
    ----------
    metrics : mapping of (Table 8.3 scenario, controller) -> RunMetrics
        Our runs, keyed by the thesis' scenario name (``nominal``, not ``pool-nominal``).
    scenarios, controllers : sequence of str
        Which of Table 8.3's scenarios and controllers.
    """
    cells = []
    for scenario in scenarios:
        for controller in controllers:
            entry = THESIS_TABLE_8_3[scenario][controller]
            run = metrics[scenario, controller]
            for spec in CELL_SPECS:
                thesis = spec.thesis(entry)
                if thesis is None:
                    continue
                cells.append(Cell(scenario, controller, spec.metric, spec.unit, spec.scale, spec.ours(run), thesis))
    return cells


def count_within(cells: Sequence[Cell]) -> int:
    """How many cells are within 2x of the thesis."""
    return sum(c.within_2x for c in cells)


def soft_l1_cost(log_ratios: Sequence[float] | np.ndarray) -> float:
    """sum 2 (sqrt(1 + (r / ln 2)^2) - 1): the robust cost of the log-ratio residuals."""
    z = np.asarray(log_ratios, dtype=float) / math.log(WITHIN_FACTOR)
    return float(np.sum(2.0 * (np.sqrt(1.0 + z * z) - 1.0)))


# --- parameters in the unit box ----------------------------------------------------------------

@dataclass(frozen=True)
class ParameterMap:
    """Fitted parameters <-> the unit box: u in [0, 1] per parameter, log or linear in its range."""

    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    log: tuple[bool, ...]

    @classmethod
    def from_plant(cls, plant: PlantSpec, names: Sequence[str] = FIT_PARAMETERS) -> "ParameterMap":
        """The map of ``names`` over the plant's documented ranges.

        Raises
        ------
        UserError
            A name without a range in the plant file.
        """
        missing = [n for n in names if n not in plant.ranges]
        if missing:
            raise UserError(f"plant {plant.name!r}: no [ranges] entry for {', '.join(missing)} (the fit needs one)")
        lows = tuple(plant.ranges[n].low for n in names)
        highs = tuple(plant.ranges[n].high for n in names)
        logs = tuple(lo > 0 and hi / lo > 3.0 for lo, hi in zip(lows, highs))
        return cls(tuple(names), lows, highs, logs)

    def to_values(self, u: np.ndarray) -> dict[str, float]:
        """Parameter values of a point of the unit box (clipped into it)."""
        out = {}
        for name, lo, hi, lg, x in zip(self.names, self.low, self.high, self.log, np.clip(u, 0.0, 1.0)):
            v = math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo))) if lg else lo + x * (hi - lo)
            # exact bounds at the box's faces and never outside, despite the rounding of exp/log
            out[name] = lo if x <= 0.0 else hi if x >= 1.0 else float(min(max(v, lo), hi))
        return out

    def to_unit(self, values: Mapping[str, float]) -> np.ndarray:
        """The unit-box point of parameter values."""
        u = []
        for name, lo, hi, lg in zip(self.names, self.low, self.high, self.log):
            v = float(values[name])
            u.append((math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if lg else
                     (v - lo) / (hi - lo) if hi > lo else 0.0)
        result: np.ndarray = np.clip(np.array(u), 0.0, 1.0)
        return result


# --- the optimiser -----------------------------------------------------------------------------

@dataclass
class BoxFit:
    """The result of :func:`minimise_in_box`: the best point, its cost and every evaluation."""

    u: np.ndarray
    cost: float
    evaluations: int
    history: list[tuple[np.ndarray, float]] = field(default_factory=list)


def minimise_in_box(cost: Callable[[np.ndarray], float], x0: np.ndarray, *, max_evals: int,
                    n_design: int | None = None, seed: int = 0, simplex_step: float = 0.15) -> BoxFit:
    """Minimise ``cost`` over the unit box [0, 1]^d without derivatives, in ``max_evals`` calls.

    A scrambled Sobol design of ``n_design`` points (the largest power of 2 up to a third of
    the budget by default)
    plus ``x0`` explores; a bounded Nelder-Mead (scipy) from the best point polishes with the
    rest of the budget. The best point seen is returned, whichever stage found it.

    Parameters
    ----------
    cost : callable
        The cost of a point of the unit box (its entries in [0, 1]).
    x0 : ndarray
        The starting point (the pre-calibration estimates), evaluated first.
    max_evals : int
        The total number of calls of ``cost`` (at least 1).
    n_design : int, optional
        Points of the exploration design (default: ``max_evals // 3``).
    seed : int
        The design's scrambling seed (the fit is deterministic for a given seed).
    simplex_step : float
        The initial simplex's edge in the unit box.
    """
    from scipy.optimize import minimize
    from scipy.stats import qmc

    max_evals = max(1, int(max_evals))
    d = len(x0)
    history: list[tuple[np.ndarray, float]] = []

    def f(u: np.ndarray) -> float:
        if len(history) >= max_evals:
            raise _BudgetSpent
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        c = float(cost(u))
        history.append((u.copy(), c if math.isfinite(c) else math.inf))
        return history[-1][1]

    def best() -> tuple[np.ndarray, float]:
        return min(history, key=lambda h: h[1])

    try:
        f(np.asarray(x0, dtype=float))
        n = (2 ** int(math.log2(max(1, max_evals // 3))) if max_evals >= 3 else 0) if n_design is None else n_design
        if n > 0 and d > 0:
            for u in qmc.Sobol(d, scramble=True, seed=seed).random(n):
                f(u)
        start, _ = best()
        simplex = [start] + [np.clip(start + simplex_step * np.eye(d)[i] * (1 if start[i] < 0.5 else -1), 0, 1)
                             for i in range(d)]
        minimize(f, start, method="Nelder-Mead", bounds=[(0.0, 1.0)] * d,
                 options={"initial_simplex": np.array(simplex), "maxfev": max_evals, "xatol": 1e-3,
                          "fatol": 1e-3})
    except _BudgetSpent:
        pass
    u, c = best()
    return BoxFit(u=u, cost=c, evaluations=len(history), history=history)


def compass_search(cost: Callable[[np.ndarray], float], x0: np.ndarray, *, max_evals: int, step: float = 0.5,
                   shrink: float = 0.5, min_step: float = 0.02) -> BoxFit:
    """Minimise ``cost`` over the unit box by compass (coordinate pattern) search, in ``max_evals`` calls.

    From ``x0``, each coordinate in turn is tried at +-``step`` (clipped to the box); a better
    point is taken at once (opportunistic polling); after a sweep with no gain the step is
    multiplied by ``shrink``, until ``min_step`` or the budget. Derivative-free and monotone:
    it suits a cost dominated by a few parameters with strong, nearly monotone effects, whose
    best values may lie on the box's faces (thruster imperfections, damping), and tolerates
    jumps (a settling time that appears or vanishes) that defeat finite differences.

    Parameters
    ----------
    cost : callable
        The cost of a point of the unit box.
    x0 : ndarray
        The start (evaluated first).
    max_evals : int
        The total number of calls of ``cost``.
    step, shrink, min_step : float
        The first step, its reduction after a sweep without gain, and the smallest step.
    """
    max_evals = max(1, int(max_evals))
    history: list[tuple[np.ndarray, float]] = []
    seen: dict[bytes, float] = {}

    def f(u: np.ndarray) -> float:
        u = np.round(np.clip(u, 0.0, 1.0), 6)
        key = u.tobytes()
        if key in seen:
            return seen[key]
        if len(history) >= max_evals:
            raise _BudgetSpent
        c = float(cost(u))
        c = c if math.isfinite(c) else math.inf
        history.append((u.copy(), c))
        seen[key] = c
        return c

    x = np.clip(np.asarray(x0, dtype=float), 0.0, 1.0)
    try:
        fx = f(x)
        while step >= min_step:
            improved = False
            for i in range(len(x)):
                for sign in (1.0, -1.0):
                    y = x.copy()
                    y[i] = y[i] + sign * step
                    fy = f(y)
                    if fy < fx:
                        x, fx, improved = np.round(np.clip(y, 0.0, 1.0), 6), fy, True
                        break
            if not improved:
                step *= shrink
    except _BudgetSpent:
        pass
    u, c = min(history, key=lambda h: h[1])
    return BoxFit(u=u, cost=c, evaluations=len(history), history=history)


class _BudgetSpent(Exception):
    """Raised inside the optimiser's cost when ``max_evals`` calls have been made."""


#: The optimisers ``calibrate`` can use, by name.
METHODS: Mapping[str, Callable[..., BoxFit]] = {"compass": compass_search, "sobol-nm": minimise_in_box}


def population_size(max_evals: int, dimensions: int) -> int:
    """Differential evolution's population for a budget of ``max_evals`` evaluations.

    About twelve generations' worth of the budget per member, between 5 and 10 members per
    parameter (the usual 5-10 d): a population too small for the box collapses onto one
    basin, one too large spends the budget on the first generations.
    """
    return int(min(10 * dimensions, max(5, max_evals // 12)))


def global_search(costs: Callable[[np.ndarray], Sequence[float]], x0: np.ndarray, *, max_evals: int,
                  seed: int = 0, population: int | None = None) -> BoxFit:
    """Minimise over the unit box by differential evolution (scipy), in at most ``max_evals`` evaluations.

    The initial population is ``x0`` (the plant's values) and a scrambled Sobol design (seeded);
    each generation is evaluated as one batch (``costs`` of an (n, d) array of points gives
    their n costs), so the caller can spread a generation over its workers. scipy's polish
    (L-BFGS-B, finite differences) is off: the cost jumps where a settling time appears or
    vanishes; the caller polishes with :func:`compass_search`. The best point seen is
    returned; the same seed gives the same search.

    Parameters
    ----------
    costs : callable
        The costs of a batch of points of the unit box, one row a point.
    x0 : ndarray
        The start, the population's first member.
    max_evals : int
        The most evaluations (the initial population plus whole generations within it).
    seed : int
        Seeds the design and the mutation and crossover draws.
    population : int, optional
        Members (default :func:`population_size`).
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    d = len(x0)
    n = population_size(max_evals, d) if population is None else max(5, int(population))
    n = min(n, max(1, int(max_evals)))
    history: list[tuple[np.ndarray, float]] = []

    def batch(u: np.ndarray) -> np.ndarray:
        points = np.clip(np.atleast_2d(np.asarray(u, dtype=float).T), 0.0, 1.0)  # scipy passes (d, n)
        values = [float(c) for c in costs(points)]
        values = [c if math.isfinite(c) else math.inf for c in values]
        history.extend((p.copy(), c) for p, c in zip(points, values))
        return np.array(values)

    start = np.clip(np.asarray(x0, dtype=float), 0.0, 1.0)
    design = qmc.Sobol(d, scramble=True, seed=seed).random_base2(max(0, math.ceil(math.log2(max(1, n - 1)))))
    init = np.vstack([start, design[: n - 1]])
    generations = int(max_evals) // n - 1
    if n < 5 or generations < 1:  # no room for a generation (scipy needs 5 members): the design alone
        batch(init.T)
    else:
        differential_evolution(batch, [(0.0, 1.0)] * d, init=init, maxiter=generations, polish=False,
                               rng=np.random.default_rng(seed), vectorized=True, updating="deferred")
    u, c = min(history, key=lambda h: h[1])
    return BoxFit(u=u, cost=c, evaluations=len(history), history=history)


# --- the plant objective -----------------------------------------------------------------------

def _run_metrics(plant_toml: str, scenario: str, controller: str) -> RunMetrics:
    """Worker: one scenario x controller on the plant given as TOML text (top level, so it pickles).

    On the compiled engine where it covers the plant (the same floats as the reference
    engine, about 6x faster here; numba is imported once per worker process).
    """
    from acrov_core.experiments.runner import run_scenario
    from acrov_core.experiments.scenarios import load_scenario

    with tempfile.TemporaryDirectory(prefix="acrov-calib-") as tmp:
        path = Path(tmp) / "plant.toml"
        path.write_text(plant_toml)
        sc = load_scenario(scenario, plant=path)
    return run_scenario(sc, controller, engine="auto").metrics


class PlantObjective:
    """The calibration cost of a plant: the four controllers on nominal and buoyancy, vs Table 8.3.

    Parameters
    ----------
    base : PlantSpec
        The plant whose :data:`FIT_PARAMETERS` are varied (the others stay).
    workers : int
        Processes (1 runs in this process; at most 2 on a shared machine).
    """

    def __init__(self, base: PlantSpec, *, workers: int = 1, names: Sequence[str] = FIT_PARAMETERS) -> None:
        self.base = base
        self.params = ParameterMap.from_plant(base, names)
        self.workers = max(1, int(workers))
        self._pool: Executor | None = None
        self._cache: dict[str, dict[tuple[str, str], RunMetrics]] = {}
        self.evaluations = 0
        #: The most cells within 2x at any point evaluated, and that point (the cost, not the count, is minimised).
        self.most_within = -1
        self.most_within_u: np.ndarray | None = None

    def __enter__(self) -> "PlantObjective":
        if self.workers > 1:
            self._pool = ProcessPoolExecutor(max_workers=self.workers)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def plant(self, u: np.ndarray) -> PlantSpec:
        """The base plant with the parameters of unit-box point ``u``."""
        return self.base.with_values(self.params.to_values(u))

    def metrics(self, plant: PlantSpec) -> dict[tuple[str, str], RunMetrics]:
        """(Table 8.3 scenario, controller) -> our metrics on ``plant``."""
        return self.metrics_of([plant])[0]

    def metrics_of(self, plants: Sequence[PlantSpec]) -> list[dict[tuple[str, str], RunMetrics]]:
        """:meth:`metrics` of several plants, every run of every new plant submitted at once.

        One batch keeps both workers busy to its end (a plant's 8 runs alone leave one idle
        while the other finishes a slow L1 run); plants already run come from the cache.
        """
        texts = [p.to_toml() for p in plants]
        new = list(dict.fromkeys(t for t in texts if t not in self._cache))
        jobs = [(text, key, scn, c) for text in new for key, scn in FIT_SCENARIOS.items()
                for c in CALIBRATION_CONTROLLERS]
        if self._pool is None:
            results: list[RunMetrics] = [_run_metrics(text, scn, c) for text, _, scn, c in jobs]
        else:
            futures = [self._pool.submit(_run_metrics, text, scn, c) for text, _, scn, c in jobs]
            results = [f.result() for f in futures]
        for (text, key, _, c), m in zip(jobs, results):
            self._cache.setdefault(text, {})[key, c] = m
        return [self._cache[t] for t in texts]

    def cells(self, plant: PlantSpec) -> list[Cell]:
        """The 60 cells of ``plant``."""
        return table_cells(self.metrics(plant))

    def __call__(self, u: np.ndarray) -> float:
        """The soft-L1 cost of unit-box point ``u``."""
        return self.costs(np.atleast_2d(u))[0]

    def costs(self, points: np.ndarray) -> list[float]:
        """The soft-L1 costs of a batch of unit-box points (one row a point), run together."""
        self.evaluations += len(points)
        runs = self.metrics_of([self.plant(u) for u in points])
        out = []
        for u, m in zip(points, runs):
            cells = table_cells(m)
            if count_within(cells) > self.most_within:
                self.most_within, self.most_within_u = count_within(cells), np.array(u, dtype=float)
            out.append(soft_l1_cost([c.log_ratio for c in cells]))
        return out


@dataclass
class CalibrationResult:
    """A finished calibration: the fitted plant, its cells, and how it was found."""

    plant: PlantSpec
    values: dict[str, float]
    start_values: dict[str, float]
    cells: list[Cell]
    start_cells: list[Cell]
    cost: float
    start_cost: float
    evaluations: int
    wall_s: float
    impacts: "ImpactSizing | None" = None
    global_evaluations: int = 0
    global_cost: float | None = None
    most_within_2x: int | None = None
    most_within_2x_values: dict[str, float] | None = None

    @property
    def within_2x(self) -> int:
        return count_within(self.cells)

    def as_dict(self) -> dict[str, Any]:
        """Plain data for ``acrov calibrate --json``."""
        ranges = self.plant.ranges
        return {
            "plant": self.plant.name,
            "parameters": {n: {"value": v, "start": self.start_values[n], "low": ranges[n].low, "high": ranges[n].high}
                           for n, v in self.values.items()},
            "cost": self.cost, "start_cost": self.start_cost,
            "within_2x": self.within_2x, "start_within_2x": count_within(self.start_cells), "cells_total": len(self.cells),
            "evaluations": self.evaluations, "global_evaluations": self.global_evaluations,
            "global_cost": self.global_cost, "most_within_2x": self.most_within_2x,
            "most_within_2x_values": self.most_within_2x_values, "wall_s": self.wall_s,
            "cells": [c.as_dict() for c in self.cells],
            "impacts": None if self.impacts is None else self.impacts.as_dict(),
        }


def calibrate(plant: str | Path | PlantSpec = "pool", *, max_evals: int = 60, workers: int = 1, seed: int = 0,
              method: str = "compass", names: Sequence[str] = FIT_PARAMETERS, global_evals: int = 0,
              progress: Callable[[int, float, float], None] | None = None) -> CalibrationResult:
    """Fit ``plant``'s :data:`FIT_PARAMETERS` to Table 8.3's nominal and buoyancy cells.

    Parameters
    ----------
    plant : str, Path or PlantSpec
        The plant to start from (its values are the start point, its ranges the bounds).
    max_evals : int
        Cost evaluations of the local stage (each runs 4 controllers x 2 scenarios of 180 s).
    workers : int
        Processes (1 or 2 here).
    seed : int
        The seed of the exploration designs (``sobol-nm``'s and the global stage's) and of the
        global stage's mutations.
    method : str
        The local stage: ``compass`` (:func:`compass_search`) or ``sobol-nm`` (:func:`minimise_in_box`).
    global_evals : int
        Evaluations of the global stage (:func:`global_search`, differential evolution over the
        whole box from the plant's values) before the local stage, which then starts from its
        best point; 0 (the default) skips it.
    progress : callable, optional
        Called after each evaluation with (evaluations, this cost, best cost).
    """
    if method not in METHODS:
        raise UserError(f"unknown method {method!r}: choose one of {', '.join(METHODS)}")
    base = plant if isinstance(plant, PlantSpec) else load_plant(plant)
    t0 = time.perf_counter()
    with PlantObjective(base, workers=workers, names=names) as objective:
        best = [math.inf]

        def report(values: Sequence[float]) -> None:
            for k, c in enumerate(values):
                best[0] = min(best[0], c)
                if progress is not None:
                    progress(objective.evaluations - len(values) + k + 1, c, best[0])

        def cost(u: np.ndarray) -> float:
            c = objective(u)
            report([c])
            return c

        def costs(points: np.ndarray) -> list[float]:
            values = objective.costs(points)
            report(values)
            return values

        x0 = objective.params.to_unit({n: float(base.value(n)) for n in objective.params.names})
        explored: BoxFit | None = None
        if global_evals > 0:  # the local stage starts from its best point (a cached evaluation)
            explored = global_search(costs, x0, max_evals=global_evals, seed=seed)
        start = x0 if explored is None else explored.u
        fit = (compass_search(cost, start, max_evals=max_evals) if method == "compass"
               else minimise_in_box(cost, start, max_evals=max_evals, seed=seed))
        start_cost = (fit if explored is None else explored).history[0][1]  # both evaluate their start first
        evaluations = fit.evaluations + (0 if explored is None else explored.evaluations)
        if explored is not None and explored.cost < fit.cost:  # the local stage keeps its start's cost or better
            fit = explored
        values = _rounded_inside(objective.params, objective.params.to_values(fit.u))
        fitted = base.with_values(values)
        start_cells = objective.cells(base)
        cells = objective.cells(fitted)
    return CalibrationResult(
        plant=fitted, values=values,
        start_values={n: float(base.value(n)) for n in objective.params.names},
        cells=cells, start_cells=start_cells, cost=soft_l1_cost([c.log_ratio for c in cells]),
        start_cost=start_cost, evaluations=evaluations, wall_s=time.perf_counter() - t0,
        global_evaluations=0 if explored is None else explored.evaluations,
        global_cost=None if explored is None else explored.cost,
        most_within_2x=objective.most_within if objective.most_within >= 0 else None,
        most_within_2x_values=None if objective.most_within_u is None else
        _rounded_inside(objective.params, objective.params.to_values(objective.most_within_u)))


def _rounded_inside(params: ParameterMap, values: Mapping[str, float]) -> dict[str, float]:
    """Six significant digits, as the file shows them (far below any metric's resolution), kept in each range.

    Rounding can step past a bound that has more digits than six; the bound is then written.
    """
    out = {}
    for name, lo, hi in zip(params.names, params.low, params.high):
        out[name] = min(max(float(f"{values[name]:.6g}"), lo), hi)
    return out


# --- sizing the impacts ------------------------------------------------------------------------

@dataclass
class ImpactSizing:
    """The pushes sized to ch. 8.2-8.3.2: forces for the target displacements, the arm for 6 deg."""

    forces_n: list[float]
    duration_s: float
    lever_arm_m: tuple[float, float, float]
    displacements_m: list[float]
    target_displacements_m: list[float]
    pitch_variation_rad: float
    target_pitch_variation_rad: float

    def as_dict(self) -> dict[str, Any]:
        return {"forces_n": self.forces_n, "duration_s": self.duration_s, "lever_arm_m": list(self.lever_arm_m),
                "displacements_m": self.displacements_m, "target_displacements_m": self.target_displacements_m,
                "pitch_variation_rad": self.pitch_variation_rad,
                "target_pitch_variation_rad": self.target_pitch_variation_rad}


def _first_peak(t: np.ndarray, x: np.ndarray, t0: float, window_s: float, sign: float) -> float:
    """The first extremum of ``sign * x`` after ``t0`` (relative to x at t0), within ``window_s``."""
    i0 = int(np.searchsorted(t, t0))
    i1 = int(np.searchsorted(t, t0 + window_s))
    seg = sign * (x[i0:i1] - x[i0])
    if seg.size < 3:
        return 0.0
    falling = np.flatnonzero((np.diff(seg) < 0) & (seg[:-1] > 0))
    k = int(falling[0]) if falling.size else int(np.argmax(seg))
    return float(max(seg[k], 0.0))


def measure_pushes(plant: PlantSpec, forces_n: Sequence[float], duration_s: float,
                   lever_arm_m: tuple[float, float, float], *, scenario: str = "pool-impacts",
                   controller: str = "pid") -> tuple[list[float], list[float]]:
    """Each push's first downward depth excursion [m] and first pitch excursion [rad] under ``controller``."""
    from acrov_core.plant.environment import Impact
    from acrov_core.experiments.runner import run_scenario
    from acrov_core.experiments.scenarios import load_scenario

    with tempfile.TemporaryDirectory(prefix="acrov-calib-") as tmp:
        path = Path(tmp) / "plant.toml"
        path.write_text(plant.to_toml())
        sc = load_scenario(scenario, plant=path)
    impacts = [Impact(t_s=i.t_s, force_n=f, duration_s=duration_s, direction=i.direction, lever_arm_m=lever_arm_m)
               for i, f in zip(sc.impacts, forces_n)]
    ts = run_scenario(sc.model_copy(update={"impacts": impacts}), controller, engine="auto").timeseries
    t = np.asarray(ts.t_s)
    e_z = np.asarray(ts.depth_m) - np.asarray(ts.ref_depth_m)
    e_th = np.asarray(ts.pitch_rad) - np.asarray(ts.ref_pitch_rad)
    # A push on the bow (x > 0) pitches the nose down: negative pitch.
    pitch_sign = -1.0 if lever_arm_m[0] >= 0 else 1.0
    disp = [_first_peak(t, e_z, i.t_s, 6.0, 1.0) for i in impacts]
    pitch = [_first_peak(t, e_th, i.t_s, 3.0, pitch_sign) for i in impacts]
    return disp, pitch


def size_impacts(plant: PlantSpec, *, targets_m: Sequence[float] = (0.05, 0.10, 0.075, 0.15),
                 pitch_target_rad: float = math.radians(6.0), duration_s: float = 0.3,
                 arm_z_m: float = -0.076, start_forces_n: Sequence[float] = (2.0, 6.0, 4.0, 8.0),
                 start_arm_x_m: float = 0.03, iterations: int = 5, max_arm_x_m: float = 0.077) -> ImpactSizing:
    """Size the pushes of ``pool-impacts`` on ``plant`` by fixed-point iteration.

    Each push's force is scaled by target / measured displacement (first downward excursion
    under the thesis' PID, ch. 8.3.2's "disturbance variation"); the arm's x by 6 deg / the
    small push's pitch excursion, within the hull (|x| <= l/2 = 0.077 m). The pushes stay
    downward, on the top of the hull (z = -h/2), of ``duration_s``.
    """
    forces = [float(f) for f in start_forces_n]
    arm_x = float(start_arm_x_m)
    disp: list[float] = []
    pitch: list[float] = []
    for _ in range(max(1, iterations)):
        disp, pitch = measure_pushes(plant, forces, duration_s, (arm_x, 0.0, arm_z_m))
        forces = [min(100.0, max(0.05, f * tgt / max(d, 1e-4))) for f, tgt, d in zip(forces, targets_m, disp)]
        arm_x = min(max_arm_x_m, max(0.0, arm_x * pitch_target_rad / max(pitch[0], 1e-4)))
    disp, pitch = measure_pushes(plant, forces, duration_s, (arm_x, 0.0, arm_z_m))
    return ImpactSizing(forces_n=[round(f, 3) for f in forces], duration_s=duration_s,
                        lever_arm_m=(round(arm_x, 4), 0.0, arm_z_m), displacements_m=disp,
                        target_displacements_m=list(targets_m), pitch_variation_rad=pitch[0],
                        target_pitch_variation_rad=pitch_target_rad)


def default_workers() -> int:
    """One worker, two where the machine has at least two cores (the brief's cap on a shared machine)."""
    return min(2, os.cpu_count() or 1)


# --- writing the fitted values back ------------------------------------------------------------

_ASSIGNMENT = re.compile(r"^(?P<key>[A-Za-z0-9_]+)(?P<eq>\s*=\s*)(?P<value>[^#]*?)(?P<rest>\s*(#.*)?)$")


def update_plant_text(text: str, values: Mapping[str, float]) -> str:
    """A plant file's text with ``values`` (dotted names) written in place, comments and layout kept.

    Raises
    ------
    KeyError
        A name whose ``key = value`` line is not in its table (write :meth:`PlantSpec.to_toml` instead).
    """
    todo = dict(values)
    table = ""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        stripped = line.strip()
        if stripped.startswith("[") and not stripped.startswith("[["):
            table = stripped.strip("[]").strip()
            continue
        m = _ASSIGNMENT.match(stripped)
        if m is None or not table:
            continue
        name = f"{table}.{m.group('key')}"
        if name in todo:
            lines[i] = f"{m.group('key')}{m.group('eq')}{float(todo.pop(name))!r}{m.group('rest')}"
    if todo:
        raise KeyError(f"no line for {', '.join(todo)} in the plant file")
    return "\n".join(lines) + ("\n" if text.endswith("\n") else "")
