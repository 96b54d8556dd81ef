"""One parameter point, many replicas: what ``hcs-tracer dsmc|edmd`` and the scripts run.

The simulators provide the pieces of a point (its parameters, a picklable
replica task, the summary of the replicas); this module runs the replicas in
parallel processes with one progress bar (:func:`hcs_tracer.replicas.run_replicas`:
same seed => bit-identical results whatever the number of workers) and writes
the run file as replicas finish (:func:`hcs_tracer.store.replica_store`), so
an interrupted run keeps every finished replica.

The pieces are also what ``hcs-tracer sweep`` runs replica by replica: the
task of a point (:func:`dsmc_task`, :func:`edmd_task`), how a finished replica
is written (:func:`write_dsmc_replica`, :func:`write_edmd_replica`) and read
back (:func:`read_replica`), and the summary of its replicas
(:func:`dsmc_summary`, :func:`edmd_summary`), so a sweep point gives exactly
the numbers of ``hcs-tracer dsmc|edmd`` with the same options and seed.
"""

from __future__ import annotations

import json
import time as _time

from .cmd_theory import point_record
from .replicas import run_replicas
from .store import replica_store

__all__ = ["dsmc_point", "edmd_point", "dsmc_task", "edmd_task", "dsmc_summary", "edmd_summary",
           "write_dsmc_replica", "write_edmd_replica", "read_replica"]


def dsmc_task(params, tracer_collisions: int, replicas: int):
    """(replica task, progress total) of a DSMC point: every replica counts tracer_collisions // R."""
    from dsmc.replicas import ReplicaTask, counted_collisions

    return (ReplicaTask(params, tracer_collisions // replicas),
            counted_collisions(params, tracer_collisions, replicas))


def edmd_task(params, replicas: int, **task_options):
    """(replica task, progress total) of an EDMD point (``task_options``: see :func:`edmd_point`)."""
    from edmd.replicas import EDMDTask

    return EDMDTask(params, **task_options), replicas * params.counted_collisions


def write_dsmc_replica(store, i, replica_seed, result):
    """One finished DSMC replica (accumulator, scalars) into a run file."""
    store.add_replica(i, seed=replica_seed, accumulator=result[0], scalars=result[1])


def write_edmd_replica(store, i, replica_seed, result):
    """One finished EDMD replica: accumulator, scalars and the diagnostic time series (``series``)."""
    import numpy as np

    g = store.add_replica(i, seed=replica_seed, accumulator=result.accumulator,
                          scalars=result.scalars)
    sg = g.create_group("series")
    for k, v in result.series.items():
        sg.create_dataset(k, data=np.asarray(v))
    store.h5.flush()


def read_replica(group, method: str):
    """A replica group written by :func:`write_dsmc_replica` / :func:`write_edmd_replica`,
    as the task returned it: ``(accumulator, scalars)`` for DSMC, an ``EDMDResult`` for EDMD."""
    from analysis import TracerAccumulator

    acc = TracerAccumulator.load(group["analysis"])
    scalars = json.loads(group.attrs["scalars"])
    if method == "dsmc":
        return acc, scalars
    from edmd.simulation import EDMDResult

    series = {k: group["series"][k][()] for k in group["series"]} if "series" in group else {}
    return EDMDResult(acc, scalars, series)


def dsmc_summary(params, results, seed, tracer_collisions, wall_seconds) -> dict:
    """The ``hcs-tracer dsmc --json`` object of a point from its replica results."""
    from dsmc.replicas import summarise

    return summarise(params, [r[0] for r in results], [r[1] for r in results], seed=seed,
                     wall_seconds=wall_seconds, tracer_collisions_requested=tracer_collisions,
                     theory_record=point_record(params.alpha, params.alpha0,
                                                params.mass_ratio, params.size_ratio))


def edmd_summary(params, results, seed, tracer_collisions_requested, wall_seconds) -> dict:
    """The ``hcs-tracer edmd --json`` object of a point from its replica results."""
    from analysis import ReplicaEnsemble
    from edmd.replicas import summarise, theory_record

    ens = ReplicaEnsemble([r.accumulator for r in results], [r.scalars for r in results])
    rec = theory_record(params, point_record(params.alpha, params.alpha0, params.mass_ratio,
                                             params.size_ratio))
    return summarise(params, ens, results, seed, wall_seconds=wall_seconds,
                     tracer_collisions_requested=tracer_collisions_requested, theory=rec)


def dsmc_point(alpha, alpha0, mass_ratio=1.0, size_ratio=1.0, *, tracer_collisions,
               replicas=10, seed=1, workers=None, quiet=True, output=None, command=None,
               **options) -> dict:
    """Run one DSMC point; returns the summary dict (the ``hcs-tracer dsmc --json`` object).

    ``tracer_collisions``: counted tracer collisions over all replicas (every
    tracer counts the same number, so the total done can be slightly less);
    ``options``: DSMCParameters fields (see :func:`dsmc.replicas.point_parameters`);
    ``output``: path of an HDF5 run file.
    """
    from dsmc.replicas import point_parameters
    from dsmc.simulation import UNITS

    params = point_parameters(alpha, alpha0, mass_ratio, size_ratio,
                              tracer_collisions=tracer_collisions, replicas=replicas, **options)
    task, total = dsmc_task(params, tracer_collisions, replicas)
    t0 = _time.perf_counter()
    with replica_store(output, method="dsmc", parameters=params.to_dict(), seed=seed,
                       replicas=replicas, units=UNITS, command=command,
                       write=write_dsmc_replica) as (store, on_result):
        results = run_replicas(task, replicas, seed, workers=workers, desc="dsmc", quiet=quiet,
                               on_result=on_result, total=total)
        out = dsmc_summary(params, results, seed, tracer_collisions, _time.perf_counter() - t0)
        if store is not None:
            store.set_summary(out)
    return out


def edmd_point(params, replicas: int = 10, seed: int = 1, *, workers=None, quiet=True,
               output=None, command=None, tracer_collisions_requested=None,
               **task_options) -> dict:
    """Run R EDMD replicas of one point; returns the summary dict (``hcs-tracer edmd --json``).

    ``params``: an :class:`edmd.EDMDParameters`; ``task_options``: trajectory,
    frame_interval, frame_clock, collision_log, log_tracers (replica 0 only);
    ``output``: HDF5 run file, one group per replica written as it finishes
    (accumulator, scalars and the diagnostic time series under ``series``).
    """
    from edmd.simulation import UNITS

    task, total = edmd_task(params, replicas, **task_options)
    t0 = _time.perf_counter()
    with replica_store(output, method="edmd", parameters=params.to_dict(), seed=seed,
                       replicas=replicas, units=UNITS, command=command,
                       write=write_edmd_replica) as (store, on_result):
        results = run_replicas(task, replicas, seed, workers=workers, total=total, desc="edmd",
                               quiet=quiet, on_result=on_result)
        out = edmd_summary(params, results, seed, tracer_collisions_requested,
                           _time.perf_counter() - t0)
        if store is not None:
            store.set_summary(out)
    return out
