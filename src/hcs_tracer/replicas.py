"""Independent replicas in parallel processes, with one progress bar.

A *task* is a picklable callable ``task(replica, seed, progress)`` that runs one
independent replica and returns a picklable result; ``progress(n)`` advances
the shared progress bar by ``n`` units (e.g. counted tracer collisions).

Reproducibility: replica ``i`` always receives the same integer seed, derived
from the run seed by :class:`numpy.random.SeedSequence`, and results are
returned in replica order.  Hence the same run seed gives bit-identical
results whatever the number of worker processes.  The same tasks run on a
Dask cluster through :func:`run_tasks_dask` (``hcs-tracer sweep --scheduler``).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_module
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

import numpy as np

__all__ = ["replica_seeds", "run_replicas", "run_tasks", "run_tasks_dask", "default_workers"]


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def replica_seeds(seed: int, replicas: int) -> list[int]:
    """One 63-bit integer seed per replica, independent streams (SeedSequence.spawn)."""
    if replicas < 1:
        raise ValueError(f"replicas must be >= 1, got {replicas}")
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed}")
    children = np.random.SeedSequence(seed).spawn(replicas)
    return [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)) for c in children]


class _QueueProgress:
    """Picklable progress callback that forwards counts to the parent."""

    def __init__(self, q):
        self._q = q

    def __call__(self, n: int) -> None:
        self._q.put(int(n))


def _progress_bar(total, desc, quiet):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, disable=quiet, file=sys.stderr, unit_scale=True,
                dynamic_ncols=True, mininterval=0.5)


def run_replicas(task, replicas: int, seed: int, *, workers: int | None = None,
                 total: float | None = None, desc: str = "", quiet: bool = False,
                 on_result=None) -> list:
    """Run ``replicas`` independent replicas of ``task``; results in replica order.

    ``total`` is the progress bar's total (units the task reports); ``on_result``
    is called in the parent as ``on_result(replica, result)`` as soon as a
    replica finishes, so an interrupted run keeps every finished replica.
    """
    seeds = replica_seeds(seed, replicas)
    results: list = [None] * replicas

    def collect(i, result):
        results[i] = result
        if on_result is not None:
            on_result(i, result)

    run_tasks([(task, i, s) for i, s in enumerate(seeds)], workers=workers, total=total,
              desc=desc, quiet=quiet, on_result=collect)
    return results


def run_tasks(jobs, *, workers: int | None = None, total: float | None = None, desc: str = "",
              quiet: bool = False, on_result) -> None:
    """Run independent ``jobs`` = [(task, replica, seed), ...] with one progress bar.

    The replicas of one point (:func:`run_replicas`) or of many (``hcs-tracer
    sweep``).  ``on_result(j, result)`` is called in the parent as soon as job
    ``j`` finishes (in completion order); results are not kept here, so a long
    sweep holds at most one result per worker in memory.
    """
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    workers = min(workers, len(jobs))
    if not jobs:
        return
    bar = _progress_bar(total, desc, quiet)
    try:
        if workers == 1:
            for j, (task, replica, seed) in enumerate(jobs):
                on_result(j, task(replica, seed, bar.update))
            return
        ctx = mp.get_context("fork")
        with ctx.Manager() as manager:
            q = manager.Queue()
            progress = _QueueProgress(q)
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                pending = {pool.submit(task, replica, seed, progress): j
                           for j, (task, replica, seed) in enumerate(jobs)}
                while pending:
                    done, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                    _drain(q, bar)
                    for fut in done:
                        on_result(pending.pop(fut), fut.result())
                _drain(q, bar)
    finally:
        bar.close()


def _no_progress(n: int) -> None:
    """Progress callback of a task on a remote worker: the client counts finished tasks."""


def run_tasks_dask(client, jobs, *, desc: str = "", quiet: bool = False, on_result) -> None:
    """:func:`run_tasks` on a Dask cluster (``client``: a ``distributed.Client``).

    Each job is one Dask task; ``on_result(j, result)`` runs on the client as
    tasks complete (so results are written where the store is).  The bar
    counts finished tasks, since remote workers cannot advance it.
    """
    from distributed import as_completed

    if not jobs:
        return
    futures = {client.submit(task, replica, seed, _no_progress, pure=False): j
               for j, (task, replica, seed) in enumerate(jobs)}
    bar = _progress_bar(len(jobs), desc, quiet)
    try:
        for fut in as_completed(list(futures)):
            j = futures.pop(fut)
            result = fut.result()
            fut.release()  # the cluster need not keep a result the client has written
            on_result(j, result)
            bar.update(1)
    finally:
        for fut in futures:  # interrupted: do not leave the cluster computing for nobody
            fut.cancel()
        bar.close()


def _drain(q, bar) -> None:
    while True:
        try:
            bar.update(q.get_nowait())
        except queue_module.Empty:
            return
