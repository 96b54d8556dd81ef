"""One parameter point, many replicas: what ``hcs-tracer dsmc|edmd`` and the scripts run.

The simulators provide the pieces of a point (its parameters, a picklable
replica task, the summary of the replicas); this module runs the replicas in
parallel processes with one progress bar (:func:`hcs_tracer.replicas.run_replicas`:
same seed => bit-identical results whatever the number of workers) and writes
the run file as replicas finish (:func:`hcs_tracer.store.replica_store`), so
an interrupted run keeps every finished replica.
"""

from __future__ import annotations

import time as _time

from .cmd_theory import point_record
from .replicas import run_replicas
from .store import replica_store

__all__ = ["dsmc_point", "edmd_point"]


def dsmc_point(alpha, alpha0, mass_ratio=1.0, size_ratio=1.0, *, tracer_collisions,
               replicas=10, seed=1, workers=None, quiet=True, output=None, command=None,
               **options) -> dict:
    """Run one DSMC point; returns the summary dict (the ``hcs-tracer dsmc --json`` object).

    ``tracer_collisions``: counted tracer collisions over all replicas (every
    tracer counts the same number, so the total done can be slightly less);
    ``options``: DSMCParameters fields (see :func:`dsmc.replicas.point_parameters`);
    ``output``: path of an HDF5 run file.
    """
    from dsmc.replicas import ReplicaTask, counted_collisions, point_parameters, summarize
    from dsmc.simulation import UNITS

    params = point_parameters(alpha, alpha0, mass_ratio, size_ratio,
                              tracer_collisions=tracer_collisions, replicas=replicas, **options)

    def write(store, i, replica_seed, result):
        store.add_replica(i, seed=replica_seed, accumulator=result[0], scalars=result[1])

    t0 = _time.perf_counter()
    with replica_store(output, method="dsmc", parameters=params.to_dict(), seed=seed,
                       replicas=replicas, units=UNITS, command=command,
                       write=write) as (store, on_result):
        results = run_replicas(ReplicaTask(params, tracer_collisions // replicas), replicas, seed,
                               workers=workers, desc="dsmc", quiet=quiet, on_result=on_result,
                               total=counted_collisions(params, tracer_collisions, replicas))
        out = summarize(params, [r[0] for r in results], [r[1] for r in results], seed=seed,
                        wall_seconds=_time.perf_counter() - t0,
                        tracer_collisions_requested=tracer_collisions,
                        theory_record=point_record(params.alpha, params.alpha0,
                                                   params.mass_ratio, params.size_ratio))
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
    import numpy as np

    from analysis import ReplicaEnsemble
    from edmd.replicas import EDMDTask, summarise, theory_record
    from edmd.simulation import UNITS

    def write(store, i, replica_seed, result):
        g = store.add_replica(i, seed=replica_seed, accumulator=result.accumulator,
                              scalars=result.scalars)
        sg = g.create_group("series")
        for k, v in result.series.items():
            sg.create_dataset(k, data=np.asarray(v))
        store.h5.flush()

    t0 = _time.perf_counter()
    with replica_store(output, method="edmd", parameters=params.to_dict(), seed=seed,
                       replicas=replicas, units=UNITS, command=command,
                       write=write) as (store, on_result):
        results = run_replicas(EDMDTask(params, **task_options), replicas, seed, workers=workers,
                               total=replicas * params.counted_collisions, desc="edmd",
                               quiet=quiet, on_result=on_result)
        ens = ReplicaEnsemble([r.accumulator for r in results], [r.scalars for r in results])
        rec = theory_record(params, point_record(params.alpha, params.alpha0, params.mass_ratio,
                                                 params.size_ratio))
        out = summarise(params, ens, results, seed, wall_seconds=_time.perf_counter() - t0,
                        tracer_collisions_requested=tracer_collisions_requested,
                        theory=rec)
        if store is not None:
            store.set_summary(out)
    return out
