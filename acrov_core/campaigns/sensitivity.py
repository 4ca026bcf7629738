"""Sobol' indices of a campaign's outputs on Saltelli's design, with bootstrap confidence intervals.

The estimator is scipy's (:func:`scipy.stats.sobol_indices`, Saltelli et al. 2010's first-order
and Jansen's total-order estimators), given the outputs already computed at the design points
(``func`` as a dict of ``f_A``, ``f_B``, ``f_AB``): nothing here knows the simulator, so the same
code is checked exactly on an analytic function (Ishigami) in the tests.

Confidence intervals: percentile bootstrap over the N base samples (each resample keeps the
rows A_j, B_j, AB_ij of a base sample together), seeded, through :func:`scipy.stats.bootstrap`.
``SobolResult.bootstrap`` would give BCa intervals but draws unseeded, and a report must be the
same twice; BCa's jackknife needs N - 1 samples, which sobol_indices' power-of-two check refuses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

__all__ = ["SobolIndices", "split_saltelli", "sobol_indices"]


@dataclass(frozen=True)
class SobolIndices:
    """First-order and total Sobol' indices, ``(outputs, parameters)`` arrays, with their intervals.

    ``first_ci`` and ``total_ci`` are ``(2, outputs, parameters)``: the low and high ends of the
    ``confidence_level`` bootstrap interval.
    """

    outputs: list[str]
    parameters: list[str]
    first_order: np.ndarray
    total_order: np.ndarray
    first_ci: np.ndarray
    total_ci: np.ndarray
    confidence_level: float
    n: int


def split_saltelli(values: np.ndarray, n: int, d: int) -> dict[str, np.ndarray]:
    """Outputs in design order (A, B, AB_1 .. AB_d; :func:`~.sampling.saltelli_unit_design`) as scipy's dict.

    Parameters
    ----------
    values : ndarray (s, n (d + 2))
        ``s`` outputs at every design point, in sample-id order.
    n, d : int
        Base samples; parameters.

    Returns
    -------
    dict
        ``f_A``, ``f_B`` ``(s, n)`` and ``f_AB`` ``(d, s, n)``.
    """
    values = np.atleast_2d(np.asarray(values, dtype=float))
    if values.shape[1] != n * (d + 2):
        raise ValueError(f"Saltelli's design of {n} base samples and {d} parameters has {n * (d + 2)} points, "
                         f"got {values.shape[1]}")
    f_ab = values[:, 2 * n:].reshape(values.shape[0], d, n).transpose(1, 0, 2)
    return {"f_A": values[:, :n], "f_B": values[:, n:2 * n], "f_AB": f_ab}


def _indices(func: Mapping[str, np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray]:
    from scipy import stats

    res = stats.sobol_indices(func=dict(func), n=n)
    s = func["f_A"].shape[0]
    d = func["f_AB"].shape[0]
    # scipy squeezes a single output or parameter away: back to (s, d).
    return np.reshape(res.first_order, (s, d)), np.reshape(res.total_order, (s, d))


def sobol_indices(outputs: Mapping[str, Sequence[float] | np.ndarray], parameters: Sequence[str], n: int, *,
                  confidence_level: float = 0.95, n_resamples: int = 999, seed: int = 0) -> SobolIndices:
    """First-order and total Sobol' indices of each output, with seeded bootstrap intervals.

    Parameters
    ----------
    outputs : mapping of name to array (n (d + 2),)
        Each output (a metric, or failure as 0/1) at every point of Saltelli's design, in
        sample-id order; finite.
    parameters : sequence of str
        The d parameters, in the design's column order.
    n : int
        Base samples (a power of two).
    confidence_level : float
        Of the bootstrap intervals.
    n_resamples : int
        Bootstrap resamples.
    seed : int
        Seeds the bootstrap (the same outputs give the same intervals).

    Returns
    -------
    SobolIndices
    """
    from scipy import stats

    names = list(outputs)
    d = len(parameters)
    values = np.array([np.asarray(outputs[k], dtype=float) for k in names])
    if not np.isfinite(values).all():
        raise ValueError("Sobol' indices need a finite output at every design point")
    func = split_saltelli(values, n, d)
    first, total = _indices(func, n)

    def statistic(idx: np.ndarray) -> np.ndarray:
        f1, ft = _indices({"f_A": func["f_A"][:, idx], "f_B": func["f_B"][:, idx],
                           "f_AB": func["f_AB"][..., idx]}, n)
        return np.concatenate([f1.ravel(), ft.ravel()])

    boot = stats.bootstrap((np.arange(n),), statistic, n_resamples=n_resamples, confidence_level=confidence_level,
                           method="percentile", vectorized=False, rng=np.random.default_rng(seed))
    ci = np.array([boot.confidence_interval.low, boot.confidence_interval.high]).reshape(2, 2, len(names), d)
    return SobolIndices(outputs=names, parameters=list(parameters), first_order=first, total_order=total,
                        first_ci=ci[:, 0], total_ci=ci[:, 1], confidence_level=confidence_level, n=n)
