"""Running a campaign: every (sample, controller) run not yet in the results, on local processes or Dask.

A run is a pure function of its task (:func:`run_task`): the base scenario with the sample's
parameters applied, flown with the sample's seed on the compiled engine where it covers the
plant (a batch pays numba's import once per worker). The coordinator (this process) writes
each row as it arrives, so the results file only ever holds finished runs.

- Local (default): a :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers`` processes,
  each given the scenario once (its initializer) and the runs in chunks (:func:`chunk_size`).
- Dask: ``dask.distributed.Client(address)``; the scenario is scattered once, each run is a
  task with a key of its own, and a worker that dies has its tasks rerun elsewhere by the
  scheduler (up to its ``allowed-failures``).
"""

from __future__ import annotations

import os
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, TextIO

from ..errors import UserError
from acrov_core.experiments.scenarios import Scenario
from .results import ResultsFile, columns, metric_row
from .sampling import design
from .spec import CampaignSpec, apply_values, base_scenario

__all__ = ["RunTask", "run_task", "plan", "run_campaign", "CampaignSummary", "chunk_size", "MAX_CHUNK"]


@dataclass(frozen=True)
class RunTask:
    """One run of a campaign: a sample's parameter values, a controller and a seed."""

    sample_id: int
    controller: str
    seed: int
    values: Mapping[str, float]


@dataclass(frozen=True)
class CampaignSummary:
    """What :func:`run_campaign` did: runs in the campaign, found done, run now; wall time [s]; the rows."""

    total: int
    already_done: int
    ran: int
    wall_s: float
    results: Path


def run_task(scenario: Scenario, task: RunTask, kept: tuple[str, ...]) -> dict[str, Any]:
    """Fly one run and return its row (top level: it pickles to a process or a Dask worker)."""
    from acrov_core.experiments.runner import run_scenario

    result = run_scenario(apply_values(scenario, task.values), task.controller, seed=task.seed, engine="auto")
    return {"sample_id": task.sample_id, "controller": task.controller, "seed": task.seed, **task.values,
            **metric_row(result.metrics, kept)}


def plan(spec: CampaignSpec, scenario: Scenario) -> list[RunTask]:
    """Every run of the campaign, sample-major (all controllers of sample 0 first).

    Sample i flies the sensor-noise seed scenario seed + sampling seed + i; on Saltelli's
    design every sample flies the same one (scenario seed + sampling seed), so that a run is a
    deterministic function of its parameters and the Sobol' indices apportion the parameters'
    variance, not the noise's.
    """
    base_seed = scenario.seed + spec.sampling.seed
    step = 0 if spec.sampling.method == "saltelli" else 1
    return [RunTask(i, c, base_seed + step * i, values)
            for i, values in enumerate(design(spec.parameters, spec.sampling)) for c in spec.controller_names()]


#: The most runs one local task carries (:func:`chunk_size`).
MAX_CHUNK = 8

#: A local worker's scenario and kept metrics, sent once by the pool's initializer (:func:`_init_worker`).
_WORKER: dict[str, Any] = {}


def chunk_size(runs: int, workers: int) -> int:
    """Runs per local task: up to :data:`MAX_CHUNK`, keeping at least 8 tasks per worker.

    Each task is one round trip through the process pool (its arguments pickled, its rows sent
    back); one run a task cost the pool 0.3-2.5 ms a run on this machine, by its load (1002
    no-op tasks 0.27-2.5 s against 0.10-0.12 s in chunks of 8: ``benchmarks/campaign_overhead.py``),
    up to a tenth of a compiled run. Eight tasks per worker or more keep the last ones short, so
    that a worker does not idle at the end while the other finishes a long chunk.
    """
    return max(1, min(MAX_CHUNK, runs // (8 * max(1, workers))))


def _init_worker(scenario: Scenario, kept: tuple[str, ...]) -> None:
    """Pool initializer: the scenario and the kept metrics, once per worker (not once per run)."""
    _WORKER["scenario"], _WORKER["kept"] = scenario, kept


def _run_chunk(tasks: list[RunTask]) -> list[dict[str, Any]]:
    """Worker: the rows of a chunk of runs of the initializer's scenario (top level: it pickles)."""
    return [run_task(_WORKER["scenario"], t, _WORKER["kept"]) for t in tasks]


def _local(scenario: Scenario, tasks: list[RunTask], kept: tuple[str, ...], workers: int) -> Iterator[dict[str, Any]]:
    if workers == 1:
        for t in tasks:
            yield run_task(scenario, t, kept)
        return
    size = chunk_size(len(tasks), workers)
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker, initargs=(scenario, kept))
    try:
        pending: set[Future[list[dict[str, Any]]]] = {pool.submit(_run_chunk, tasks[i:i + size])
                                                      for i in range(0, len(tasks), size)}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                yield from fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _connect(address: str) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address`` (UserError when unreachable)."""
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - installed with the package's [dask] extra
        raise UserError("--dask needs dask.distributed: pip install -e '.[dask]'") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise UserError(f"--dask {address}: cannot reach the scheduler ({exc})") from None


def _dask(scenario: Scenario, tasks: list[RunTask], kept: tuple[str, ...], client: Any,
          prefix: str) -> Iterator[dict[str, Any]]:
    from distributed import as_completed

    shared = client.scatter(scenario, broadcast=True)
    futures = [client.submit(run_task, shared, t, kept, key=f"acrov-{prefix}-{t.sample_id}-{t.controller}",
                             retries=2) for t in tasks]
    for fut in as_completed(futures):
        yield fut.result()
        fut.release()


def run_campaign(spec: CampaignSpec, out_dir: str | Path, *, workers: int | None = None, dask: str | None = None,
                 progress: bool = True, stream: TextIO | None = None) -> CampaignSummary:
    """Run every run of ``spec`` not yet in ``out_dir/results.csv``, appending a row per run.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (:func:`~acrov_core.campaigns.spec.load_spec`).
    out_dir : path
        The results folder; a rerun resumes where the last one stopped.
    workers : int, optional
        Local processes (default: the cores); ignored with ``dask``.
    dask : str, optional
        A Dask scheduler's address (``tcp://HOST:PORT``): run there instead.
    progress : bool
        Draw a progress bar (rate, time left) on ``stream`` (stderr).

    Returns
    -------
    CampaignSummary
    """
    scenario = base_scenario(spec)
    client = _connect(dask) if dask else None  # before the folder: an unreachable scheduler changes nothing
    try:
        return _run(spec, scenario, out_dir, client, workers=workers, progress=progress, stream=stream)
    finally:
        if client is not None:
            client.close()


def _run(spec: CampaignSpec, scenario: Scenario, out_dir: str | Path, client: Any, *, workers: int | None,
         progress: bool, stream: TextIO | None) -> CampaignSummary:
    from acrov_core.experiments.compare import ProgressBar

    kept = tuple(spec.metrics)
    results = ResultsFile(out_dir, spec, columns(spec, len(scenario.impacts)))
    tasks = plan(spec, scenario)
    todo = [t for t in tasks if (t.sample_id, t.controller) not in results.done]
    already = len(tasks) - len(todo)
    t0 = time.perf_counter()
    bar = ProgressBar(len(todo), stream=stream, enabled=progress and bool(todo))
    n = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    rows: Iterable[dict[str, Any]] = (_dask(scenario, todo, kept, client, spec.fingerprint()) if client is not None
                                      else _local(scenario, todo, kept, n))
    ran = 0
    try:
        for row in rows:
            results.append(row)
            ran += 1
            bar.advance(f"sample {row['sample_id']} {row['controller']}")
    finally:
        results.close()
    return CampaignSummary(total=len(tasks), already_done=already, ran=ran, wall_s=time.perf_counter() - t0,
                           results=results.path)
