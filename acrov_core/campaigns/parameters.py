"""A campaign's uncertain parameters and its design: what is sampled, and how (the spec's tables)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["Parameter", "Sampling"]


class Parameter(BaseModel):
    """One uncertain parameter: its distribution, bounds and the source of its range.

    ``uniform``: ``low``, ``high``. ``normal``: ``mean``, ``std`` (truncated to ``low``/``high``
    when given). ``log-normal``: ``median`` and ``sigma`` (the standard deviation of the
    logarithm), truncated likewise. ``choice``: ``values``, equally likely.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    distribution: Literal["uniform", "normal", "log-normal", "choice"]
    low: float | None = Field(None, allow_inf_nan=False, description="Lower bound (the parameter's unit)")
    high: float | None = Field(None, allow_inf_nan=False, description="Upper bound (the parameter's unit)")
    mean: float | None = Field(None, allow_inf_nan=False)
    std: float | None = Field(None, gt=0, allow_inf_nan=False)
    median: float | None = Field(None, gt=0, allow_inf_nan=False)
    sigma: float | None = Field(None, gt=0, allow_inf_nan=False, description="Std of ln(value)")
    values: list[float] | None = Field(None, min_length=1)
    source: str = Field(min_length=1, max_length=500, description="Where the range comes from")

    @model_validator(mode="after")
    def _fields_of_distribution(self) -> "Parameter":
        needs = {"uniform": ("low", "high"), "normal": ("mean", "std"), "log-normal": ("median", "sigma"),
                 "choice": ("values",)}[self.distribution]
        missing = [n for n in needs if getattr(self, n) is None]
        if missing:
            raise ValueError(f"a {self.distribution} distribution needs {' and '.join(missing)}")
        allowed = set(needs) | ({"low", "high"} if self.distribution in ("normal", "log-normal") else set())
        extra = [n for n in ("low", "high", "mean", "std", "median", "sigma", "values")
                 if getattr(self, n) is not None and n not in allowed]
        if extra:
            raise ValueError(f"{', '.join(extra)} not used by a {self.distribution} distribution "
                             f"(it takes {', '.join(sorted(allowed))})")
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ValueError(f"low ({self.low:g}) must be below high ({self.high:g})")
        if self.distribution == "log-normal" and self.low is not None and self.low < 0:
            raise ValueError("a log-normal parameter's low must be >= 0")
        return self


class Sampling(BaseModel):
    """The design: scipy.stats.qmc's Latin hypercube or scrambled Sobol, or Saltelli's, seeded.

    ``saltelli`` draws Saltelli's design for Sobol' indices (:func:`~.sampling.saltelli_unit_design`):
    ``samples`` is its number N of base samples, a power of two (scipy.stats.sobol_indices needs
    one), and the campaign flies N (d + 2) design points per controller for d parameters.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    method: Literal["lhs", "sobol", "saltelli"] = "lhs"
    samples: int = Field(ge=1, le=1_000_000)
    seed: int = Field(0, ge=0, description="Seeds the design; sample i's sensor noise has seed + i")

    @model_validator(mode="after")
    def _saltelli_power_of_two(self) -> "Sampling":
        n = self.samples
        if self.method == "saltelli" and (n < 2 or n & (n - 1)):
            below = 1 << max(1, n.bit_length() - 1)
            raise ValueError(f"saltelli needs a power of two of base samples (at least 2), got {n}: "
                             f"try {below} or {2 * below if below < n else 4}")
        return self
