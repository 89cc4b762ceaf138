"""Running a campaign's runs: serially in this process, or on dask.distributed (docs/campaign.md).

:func:`run_campaign` skips the runs whose rows are in the store already (``tools.campaign.store``),
evaluates the others and records each row as it arrives, then writes ``OUT/runs.parquet``. Engines:

- serial (``serial=True``): one run after another in this process, no dask;
- a local cluster (the default): a ``distributed.LocalCluster`` of worker processes (one thread
  each, as many as the cores or ``workers``) started and closed here, no set-up;
- a cluster (``scheduler="tcp://HOST:PORT"``): a client of that scheduler; its workers must import
  this checkout (``PYTHONPATH`` or the installed package).

The runs go to the cluster in batches (a few runs a task when there are many: thousands of tiny
tasks cost more than the runs), in the campaign's order. A worker that dies takes its tasks with it
and the scheduler runs them again elsewhere (``distributed.scheduler.allowed-failures``); a run's row
depends only on the run (its inputs and seed), so the results do not depend on the engine, the
worker count, the deaths or the order. An exception inside the evaluation of one run marks that run
failed (its row is not written, so a rerun retries it) and the campaign goes on. SIGINT and SIGTERM
(``tools.interrupt``) stop the campaign: the tasks are cancelled, the rows that finished are kept,
``runs.parquet`` is written with them, and the exception goes on to ``ladder``'s exit code.
"""
from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable, Generator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from tools.campaign.runs import Campaign, Run
from tools.campaign.store import RUNS_NAME, Store

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

#: evaluates one run into its row (``tools.campaign.evaluate.evaluate`` by default)
Evaluate = Callable[[Run], Mapping[str, object]]
#: most runs a dask task evaluates
MAX_BATCH = 16
#: batches a worker is given at least (when there are runs enough), so the load stays balanced
BATCHES_PER_WORKER = 8
#: seconds to wait for a scheduler given by address
CONNECT_TIMEOUT_S = 30


@dataclass(frozen=True)
class Failure:
    """A run whose evaluation raised: its ``index``, ``key`` and the error's ``message``."""

    index: int
    key: str
    message: str


@dataclass(frozen=True)
class Summary:
    """The counts of a campaign: ``total`` runs, ``skipped`` (finished before: in the store),
    ``computed`` (finished now), ``failed`` (raised, see ``failures``); ``rows`` in runs.parquet,
    ``passed`` (of those, the rows that met every bound), ``ignored`` (rows in the store of runs that
    are not the campaign's), ``wall_s`` (wall seconds of the run) and ``out`` (the folder)."""

    total: int
    skipped: int
    computed: int
    failures: tuple[Failure, ...]
    rows: int
    passed: int
    ignored: int
    wall_s: float
    out: Path

    @property
    def failed(self) -> int:
        return len(self.failures)

    @property
    def runs_path(self) -> Path:
        return self.out / RUNS_NAME


#: one run's outcome from a worker: (index, row or None, error message or None)
Outcome = tuple[int, Mapping[str, object] | None, str | None]


def evaluate_batch(evaluate: Evaluate, runs: Sequence[Run]) -> list[Outcome]:
    """Evaluate ``runs`` one after another (a dask task, or the serial engine's step): an exception
    of a run is its outcome's message, the others still run."""
    outcomes: list[Outcome] = []
    for run in runs:
        try:
            outcomes.append((run.index, evaluate(run), None))
        except Exception as error:  # noqa: BLE001 - a run's error is its outcome; the campaign goes on
            outcomes.append((run.index, None, f"{type(error).__name__}: {error}"))
    return outcomes


def default_workers() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0))


def batches(runs: Sequence[Run], workers: int) -> list[list[Run]]:
    """``runs`` cut, in order, into batches of up to :data:`MAX_BATCH` runs, at least
    :data:`BATCHES_PER_WORKER` a worker while there are runs enough."""
    size = max(1, min(MAX_BATCH, len(runs) // (max(workers, 1) * BATCHES_PER_WORKER)))
    return [list(runs[start:start + size]) for start in range(0, len(runs), size)]


def run_campaign(campaign: Campaign, out: Path, *, scheduler: str | None = None, workers: int | None = None,
                 serial: bool = False, fresh: bool = False, evaluate: Evaluate | None = None,
                 progress: Callable[[int], object] | None = None) -> Summary:
    """Run ``campaign``'s runs that are not in the store ``out`` yet and write ``out/runs.parquet``.

    ``serial``: in this process; else on the dask ``scheduler`` (``tcp://HOST:PORT``) or, without one,
    on a local cluster of ``workers`` processes (default: the cores). ``fresh`` discards the store's
    earlier results. ``evaluate`` maps a run to its row (default ``tools.campaign.evaluate.evaluate``;
    on a cluster a module-level function, which the workers import). ``progress`` is called with the
    number of runs that just finished (rows or failures). UserError for a store of another campaign."""
    if evaluate is None:
        from tools.campaign.evaluate import evaluate as default

        evaluate = default
    start = time.perf_counter()
    runs_by_index = {run.index: run for run in campaign.runs}
    failures: list[Failure] = []
    computed = 0
    with Store(out, campaign, fresh=fresh) as store:
        done = store.done_keys()
        pending = [run for run in campaign.runs if run.key not in done]
        outcomes = (_serial(evaluate, pending) if serial or not pending
                    else _on_dask(evaluate, pending, scheduler, workers))
        try:
            for outcomes_of_task in outcomes:
                for index, row, error in outcomes_of_task:
                    run = runs_by_index[index]
                    if row is None:
                        failures.append(Failure(index, run.key, str(error)))
                    else:
                        store.add(run, row)
                        computed += 1
                if progress is not None:
                    progress(len(outcomes_of_task))
        finally:  # also when stopped: the cluster is closed, runs.parquet holds every run that finished
            outcomes.close()
            written = store.write_parquet()
    return Summary(len(campaign.runs), len(done), computed, tuple(sorted(failures, key=lambda f: f.index)),
                   written.rows, written.passed, written.ignored, time.perf_counter() - start, Path(out))


def _serial(evaluate: Evaluate, runs: Sequence[Run]) -> Generator[list[Outcome], None, None]:
    for run in runs:
        yield evaluate_batch(evaluate, [run])


def _on_dask(evaluate: Evaluate, runs: Sequence[Run], scheduler: str | None,
             workers: int | None) -> Generator[list[Outcome], None, None]:
    """The outcomes of ``runs``' batches as they complete on a local cluster or ``scheduler``."""
    from distributed import Client, as_completed

    with contextlib.ExitStack() as stack:
        if scheduler is None:
            count = workers or default_workers()
            client = stack.enter_context(Client(stack.enter_context(local_cluster(count))))
        else:
            client = stack.enter_context(_client_of(scheduler))
            count = max(1, len(client.scheduler_info()["workers"]))
        todo = batches(runs, count)
        futures = [client.submit(evaluate_batch, evaluate, batch, pure=False) for batch in todo]
        batch_of = {future.key: batch for future, batch in zip(futures, todo)}
        try:
            for future in as_completed(futures):
                try:
                    outcomes = future.result()
                except Exception as error:  # noqa: BLE001 - the batch's runs failed (evaluate's errors are outcomes)
                    message = _cluster_error(error)
                    outcomes = [(run.index, None, message) for run in batch_of[future.key]]
                future.release()
                yield outcomes
        finally:  # stopped (a signal) or done: nothing left running on the cluster
            client.cancel(futures)


def _cluster_error(error: Exception) -> str:
    """The message of a task that the cluster could not run: its workers died (KilledWorker), or
    the scheduler or a worker could not load it (another environment)."""
    from distributed import KilledWorker

    text = f"{type(error).__name__} on the cluster: {' '.join(str(error).split())}"
    if isinstance(error, KilledWorker):
        return text
    return text + " (the scheduler and the workers must import this checkout: PYTHONPATH or the installed package)"


def local_cluster(workers: int) -> LocalCluster:
    """A dask cluster on this machine of ``workers`` worker processes, one thread each, no dashboard,
    quiet logs (a context manager: closed when the block ends)."""
    from distributed import LocalCluster

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                        silence_logs=logging.ERROR)


def _client_of(scheduler: str) -> Client:
    """A client of the scheduler at ``scheduler``; UserError when it cannot be reached."""
    from distributed import Client

    from tools.errors import UserError

    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as error:
        raise UserError(f"--scheduler {scheduler}: cannot connect ({error}); start a scheduler there "
                        "(`dask scheduler`) or give its tcp://HOST:PORT", exit_code=3) from None
