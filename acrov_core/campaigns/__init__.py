"""Robustness campaigns: Monte Carlo over the plant's uncertainty, on local processes or a Dask cluster.

- :mod:`.spec`: the spec file (controllers, base scenario, uncertain parameters, sampling, metrics);
- :mod:`.sampling`: the seeded design (scipy.stats.qmc: Latin hypercube, Sobol, Saltelli's) and each
  distribution's inverse CDF;
- :mod:`.results`: ``results.csv``, appended one run at a time, and resuming;
- :mod:`.executor`: running the runs not yet done (local processes or ``dask.distributed``);
- :mod:`.sensitivity`: Sobol' indices of outputs on Saltelli's design (scipy.stats.sobol_indices), bootstrapped;
- :mod:`.report`: the HTML report and its figures.

``docs/campaigns.md`` describes the spec and the report.
"""

from .executor import CampaignSummary, RunTask, run_campaign, run_task
from .sampling import design
from .parameters import Parameter, Sampling
from .spec import CampaignSpec, apply_values, load_spec

__all__ = ["CampaignSpec", "Parameter", "Sampling", "load_spec", "apply_values", "design", "RunTask", "run_task",
           "run_campaign", "CampaignSummary"]
