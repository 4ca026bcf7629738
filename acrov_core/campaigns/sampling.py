"""The campaign's design: points of the unit hypercube (scipy.stats.qmc) mapped to each distribution.

A Latin hypercube (``lhs``) stratifies every parameter's marginal; a scrambled Sobol
sequence (``sobol``) fills the cube more evenly for a power of two of samples (any other
count takes the sequence's first ``n`` points). ``saltelli`` is Saltelli's design for Sobol'
indices (:func:`saltelli_unit_design`): the matrices A, B and the d matrices AB_i stacked, N (d + 2)
points for N base samples, the same points ``scipy.stats.sobol_indices`` would draw for the same
seed. All are seeded: the same spec gives the same samples on any machine, which is what lets a
campaign resume.
"""

from __future__ import annotations

import math
import warnings

from typing import Mapping

import numpy as np
from scipy import stats
from scipy.stats import qmc

from .parameters import Parameter, Sampling

__all__ = ["unit_design", "saltelli_unit_design", "transform", "design", "extremes"]


def saltelli_unit_design(n: int, d: int, seed: int) -> np.ndarray:
    """Saltelli's design in [0, 1)^d: ``(n (d + 2), d)`` points, blocks of ``n`` rows A, B, AB_1 .. AB_d.

    A and B are the two halves of one scrambled Sobol sequence in 2d dimensions (Saltelli et al.
    2010, sec. 5); AB_i is A with its column i taken from B. This is scipy.stats.sobol_indices'
    own draw (``qmc.Sobol(2 d, bits=64)`` seeded alike), so for the same seed the two designs are
    the same points.

    Parameters
    ----------
    n : int
        Base samples, a power of two.
    d : int
        Parameters.
    seed : int
        Seeds the scrambling.
    """
    ab = np.asarray(qmc.Sobol(d=2 * d, rng=np.random.default_rng(seed), bits=64).random(n))
    a, b = ab[:, :d], ab[:, d:]
    blocks = [a, b]
    for i in range(d):
        mixed = a.copy()
        mixed[:, i] = b[:, i]
        blocks.append(mixed)
    return np.vstack(blocks)


def unit_design(method: str, n: int, d: int, seed: int) -> np.ndarray:
    """Points in [0, 1)^d: ``n`` of a Latin hypercube or scrambled Sobol, or Saltelli's ``n (d + 2)``; seeded."""
    if method == "saltelli":
        return saltelli_unit_design(n, d, seed)
    if method == "lhs":
        return np.asarray(qmc.LatinHypercube(d=d, seed=seed).random(n))
    sobol = qmc.Sobol(d=d, scramble=True, seed=seed)
    with warnings.catch_warnings():  # the balance warning for n not a power of two: documented above
        warnings.simplefilter("ignore", UserWarning)
        return np.asarray(sobol.random_base2(max(0, math.ceil(math.log2(n)))))[:n]


def _truncated_normal(u: np.ndarray, mean: float, std: float, low: float | None, high: float | None) -> np.ndarray:
    a = -np.inf if low is None else (low - mean) / std
    b = np.inf if high is None else (high - mean) / std
    return np.asarray(stats.truncnorm.ppf(u, a, b, loc=mean, scale=std))


def transform(param: Parameter, u: np.ndarray) -> np.ndarray:
    """Unit points ``u`` to the parameter's distribution by its inverse CDF (truncated to its bounds)."""
    u = np.clip(u, 0.0, np.nextafter(1.0, 0.0))
    if param.distribution == "uniform":
        assert param.low is not None and param.high is not None
        return param.low + u * (param.high - param.low)
    if param.distribution == "normal":
        assert param.mean is not None and param.std is not None
        return _truncated_normal(u, param.mean, param.std, param.low, param.high)
    if param.distribution == "log-normal":
        assert param.median is not None and param.sigma is not None
        low = None if param.low is None or param.low == 0 else math.log(param.low)
        high = None if param.high is None else math.log(param.high)
        spread: np.ndarray = np.exp(_truncated_normal(u, math.log(param.median), param.sigma, low, high))
        return spread
    assert param.values is not None
    idx = np.minimum((u * len(param.values)).astype(int), len(param.values) - 1)
    result: np.ndarray = np.asarray(param.values, dtype=float)[idx]
    return result


def design(parameters: Mapping[str, Parameter], sampling: Sampling) -> list[dict[str, float]]:
    """Every sample's parameter values, in sample-id order (deterministic for the spec's tables).

    ``samples`` of them, or ``samples (d + 2)`` for Saltelli's design (A, then B, then each AB_i).
    """
    keys = list(parameters)
    s = sampling
    u = unit_design(s.method, s.samples, len(keys), s.seed)
    columns = [transform(parameters[k], u[:, j]) for j, k in enumerate(keys)]
    return [{k: float(columns[j][i]) for j, k in enumerate(keys)} for i in range(len(u))]


def extremes(param: Parameter) -> list[float]:
    """The values a design reaches at its ends: the bounds, or the 1e-9 quantiles (6 std) where unbounded."""
    if param.distribution == "choice":
        assert param.values is not None
        return list(param.values)
    return [float(v) for v in transform(param, np.array([1e-9, 1.0 - 1e-9]))]
