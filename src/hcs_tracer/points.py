"""One parameter point, many replicas: what ``hcs-tracer dsmc|edmd`` and the scripts run.

The simulators provide the pieces of a point (its parameters, a picklable
replica task, the summary of the replicas); this module compiles the kernels
(:func:`compile_kernels`, before the workers fork), runs the replicas in
parallel processes with one progress bar (:func:`hcs_tracer.pool.run_replicas`:
same seed => bit-identical results whatever the number of workers) and writes
the run file as replicas finish (:func:`hcs_tracer.store.replica_store`), so
an interrupted run keeps every finished replica.  Every file is written under
a temporary name and renamed when complete (:mod:`hcs_tracer.outputs`); EDMD's
trajectory and collision log of replica 0 get their names when replica 0 ends.

The pieces are also what ``hcs-tracer sweep`` runs replica by replica: the
task of a point (:func:`dsmc_task`, :func:`edmd_task`), how a finished replica
is written (:func:`write_replica`) and read back (:func:`read_replica`), and
the summary of its replicas (:func:`summarise_point`), so a sweep point gives exactly
the numbers of ``hcs-tracer dsmc|edmd`` with the same options and seed.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import sys
import threading
import time as _time

from .outputs import temporary_path
from .pool import run_replicas
from .store import replica_store

__all__ = ["dsmc_point", "edmd_point", "dsmc_task", "edmd_task", "summarise_point",
           "run_units", "write_replica", "read_replica", "compile_kernels", "COMPILE_TIME"]

# How long compiling a method's kernels takes with an empty Numba cache (measured on the
# project's 2-core host: DSMC 14 s; EDMD 137 s of CPU for the loop of a run with test particles
# alone and 170 s for both loops, the gas with real tracers and the gas with test particles (a
# run compiles the one it uses), 2026-12-22; each including the analysis kernels; loading them
# from the cache takes 0.3-0.5 s).
COMPILE_TIME = {"dsmc": "about 15 s", "edmd": "2-3 min"}
COMPILE_NOTICE_SECONDS = 3.0


def compile_kernels(method: str, *, quiet: bool = False, **which) -> float:
    """Compile (or load from Numba's on-disk cache) the kernels of ``method`` ("dsmc" or
    "edmd") in this process, so that workers forked afterwards inherit them and the progress
    bar starts with the simulation; ``which``: the method's own choice of kernels (EDMD:
    ``tracer_models``, only the event loops those runs use).  Unless ``quiet``, a line on stderr says so when it takes
    more than :data:`COMPILE_NOTICE_SECONDS` (a compilation, not a cache load: 0.3-0.5 s on a
    quiet host, up to 2 s on a busy one).  Returns the seconds taken."""
    module = importlib.import_module(method)
    said = threading.Event()

    def say():
        said.set()
        print(f"{method}: compiling the {method.upper()} kernels, once per machine "
              f"({COMPILE_TIME[method]}) ...", file=sys.stderr, flush=True)

    timer = None if quiet else threading.Timer(COMPILE_NOTICE_SECONDS, say)
    if timer is not None:
        timer.start()
    try:
        seconds = module.compile_kernels(**which)
    finally:
        if timer is not None:
            timer.cancel()
            timer.join()  # no thread left when the workers fork
    if said.is_set():
        print(f"{method}: kernels compiled in {seconds:.0f} s", file=sys.stderr, flush=True)
    return seconds


def dsmc_task(params, tracer_collisions: int, replicas: int):
    """(replica task, progress total in collisions of any kind) of a DSMC point: every replica
    counts tracer_collisions // R tracer collisions."""
    from dsmc import ReplicaTask

    task = ReplicaTask(params, tracer_collisions // replicas)
    return task, replicas * task.expected_work()


def edmd_task(params, replicas: int, **task_options):
    """(replica task, progress total) of an EDMD point (``task_options``: see :func:`edmd_point`)."""
    from edmd import EDMDTask

    task = EDMDTask(params, **task_options)
    return task, replicas * task.expected_work()


def run_units(method, params) -> dict:
    """The units a run file of this point records (they depend on the dimension)."""
    return importlib.import_module(method).units(params.dimension)


def write_replica(store, i, replica_seed, result):
    """One finished replica (an :class:`analysis.ReplicaResult`) into a run file: its
    accumulator and scalars, and its diagnostic time series under ``series`` if it has any."""
    import numpy as np

    g = store.add_replica(i, seed=replica_seed, accumulator=result.accumulator,
                          scalars=result.scalars)
    if result.series:
        sg = g.create_group("series")
        for k, v in result.series.items():
            sg.create_dataset(k, data=np.asarray(v))
        store.h5.flush()


def read_replica(group):
    """A replica group written by :func:`write_replica`, as the task returned it."""
    from analysis import ReplicaResult, TracerAccumulator

    acc = TracerAccumulator.load(group["analysis"])
    scalars = json.loads(group.attrs["scalars"])
    series = {k: group["series"][k][()] for k in group["series"]} if "series" in group else {}
    return ReplicaResult(acc, scalars, series)


def summarise_point(method, params, results, seed, tracer_collisions_requested,
                    wall_seconds=None) -> dict:
    """The ``hcs-tracer dsmc|edmd --json`` object of a point from its replica results
    (``wall_seconds`` None: the replicas' summed run time stands for it)."""
    summarise = importlib.import_module(method).summarise
    return summarise(params, results, seed=seed, wall_seconds=wall_seconds,
                     tracer_collisions_requested=tracer_collisions_requested)


def dsmc_point(alpha, alpha0, mass_ratio=1.0, size_ratio=1.0, *, tracer_collisions,
               replicas=10, seed=1, workers=None, quiet=True, output=None, command=None,
               **options) -> dict:
    """Run one DSMC point; returns the summary dict (the ``hcs-tracer dsmc --json`` object).

    ``tracer_collisions``: counted tracer collisions over all replicas (every
    tracer counts the same number, so the total done can be slightly less);
    ``options``: DSMCParameters fields (see :func:`dsmc.point_parameters`), e.g.
    ``dimension=2`` for hard disks;
    ``output``: path of an HDF5 run file.
    """
    from dsmc import point_parameters

    params = point_parameters(alpha, alpha0, mass_ratio, size_ratio,
                              tracer_collisions=tracer_collisions, replicas=replicas, **options)
    task, total = dsmc_task(params, tracer_collisions, replicas)
    compile_kernels("dsmc", quiet=quiet)
    t0 = _time.perf_counter()
    with replica_store(output, method="dsmc", parameters=params.to_dict(), seed=seed,
                       replicas=replicas, units=run_units("dsmc", params), command=command,
                       write=write_replica) as (store, on_result):
        results = run_replicas(task, replicas, seed, workers=workers, desc="dsmc", quiet=quiet,
                               on_result=on_result, total=total, unit=UNIT)
        out = summarise_point("dsmc", params, results, seed, tracer_collisions,
                              _time.perf_counter() - t0)
        if store is not None:
            store.set_summary(out)
    return out


# The progress bar's unit: both simulators report collisions of any kind.
UNIT = " collisions"

# EDMD task options that name a file the task writes (for replica 0)
EDMD_FILES = ("trajectory", "collision_log")


def edmd_point(params, replicas: int = 10, seed: int = 1, *, workers=None, quiet=True,
               output=None, command=None, tracer_collisions_requested=None,
               **task_options) -> dict:
    """Run R EDMD replicas of one point; returns the summary dict (``hcs-tracer edmd --json``).

    ``params``: an :class:`edmd.EDMDParameters`; ``task_options``: trajectory,
    frame_interval, frame_clock, collision_log, log_tracers (replica 0 only; the
    trajectory and the log get their names when replica 0 has finished);
    ``output``: HDF5 run file, one group per replica written as it finishes
    (accumulator, scalars and the diagnostic time series under ``series``).
    """
    files = {key: task_options[key] for key in EDMD_FILES if task_options.get(key)}
    temps = {key: temporary_path(path) for key, path in files.items()}
    task, total = edmd_task(params, replicas, **(task_options | temps))
    compile_kernels("edmd", quiet=quiet, tracer_models=(params.tracer_model,))
    t0 = _time.perf_counter()
    try:
        with replica_store(output, method="edmd", parameters=params.to_dict(), seed=seed,
                           replicas=replicas, units=run_units("edmd", params), command=command,
                           write=write_replica) as (store, write):
            def on_result(i, result):
                if write is not None:
                    write(i, result)
                if i == 0:
                    for key, path in files.items():
                        os.replace(temps[key], path)

            results = run_replicas(task, replicas, seed, workers=workers, total=total,
                                   desc="edmd", quiet=quiet, on_result=on_result, unit=UNIT)
            out = summarise_point("edmd", params, results, seed, tracer_collisions_requested,
                                  _time.perf_counter() - t0)
            if store is not None:
                store.set_summary(out)
    finally:
        for tmp in temps.values():  # replica 0 did not finish: no half-written file stays
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
    return out
