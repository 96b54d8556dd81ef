"""How long a run will take, said before it starts; a run no machine could finish is refused.

The estimate is the run's progress units (``task.expected_work()`` of each
replica: collisions of any kind, transients included) over a nominal rate per
method and core (:data:`NOMINAL_RATE`).  A run expected to take longer than
:data:`ANNOUNCE_SECONDS` says so on stderr before it starts ("about 3 h on 2
workers; Ctrl-C stops it cleanly"), and the progress bar then gives the
measured ETA.  A replica expected to need more than :data:`CEILING_SECONDS` of
CPU is refused: no number of workers shortens one replica, and such a budget
is a typo or a unit error far more often than a plan (split it into more
replicas, or a sweep).  Memory: each simulator refuses a replica larger than the
machine's memory; :func:`check_memory` refuses as many replicas at once (one per
worker) as do not fit together.  The same ceiling applies to the wall time of one
``dsmc``, ``edmd`` or ``compare`` run on the local workers; a sweep, which is
resumable, is only told its estimate.
"""

from __future__ import annotations

import importlib
import math
import sys

from .cli import UsageError

__all__ = ["NOMINAL_RATE", "ANNOUNCE_SECONDS", "CEILING_SECONDS", "estimate_seconds",
           "check_run_time", "check_memory", "duration"]

# Collisions (of any kind) per second and core, as the benchmarks measured them on the
# project's 2-core host (x86_64), rounded down to allow for a busier machine:
# DSMC: bench_dsmc.py's full replica at the defaults (alpha = 0.8, N_gas = 20000), 3.0-4.6 M
#   collisions/s on a quiet host (benchmarks/results/dsmc.json, "replica_collisions_per_s");
# EDMD: bench_edmd.py at N = 32000, n sigma^3 = 0.01, 0.9-1.5e5 collisions/s
#   (benchmarks/results/edmd.json; a denser gas is faster, 2-3.5e5 at n sigma^3 = 0.05).
NOMINAL_RATE = {"dsmc": 3.0e6, "edmd": 1.0e5}
ANNOUNCE_SECONDS = 10 * 60.0
CEILING_SECONDS = 30 * 86400.0


def duration(seconds: float) -> str:
    """'about 3 h', 'about 12 min', 'about 2e+05 years'."""
    if not math.isfinite(seconds):
        return "forever"
    for unit, size in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= 1.5 * size:
            n = seconds / size
            return f"about {n:.0f} {unit}" if n < 1e4 else f"about {n:.0e} {unit}"
    return f"about {max(1.0, seconds):.0f} s"


def estimate_seconds(method: str, units: float) -> float:
    """CPU seconds of ``units`` progress units (collisions of any kind) of ``method``."""
    return float(units) / NOMINAL_RATE[method]


# What to lower when a method's replica is too long: every option its cost grows with.
FIX = {"dsmc": "ask for fewer --tracer-collisions per replica (more --replicas), or lower "
               "--gas-particles, --equilibration or --tracer-equilibration",
       "edmd": "ask for fewer --tracer-collisions per replica (more --replicas), or lower "
               "--particles or --equilibration"}


def check_run_time(parts, *, workers: int | None, quiet: bool, what: str,
                   resumable: bool = False, kept_in=None) -> float:
    """Refuse or announce a run before it starts; returns its estimated wall seconds.

    ``parts``: [(method, units of one task, number of such tasks), ...] run one after the
    other (``compare``: DSMC then EDMD) or side by side (a sweep's points);
    ``workers``: local worker processes (None: all cores); ``resumable``: a sweep (no
    wall-time ceiling); ``kept_in``: the run file that keeps finished replicas, if any.
    """
    from .pool import default_workers

    workers = default_workers() if workers is None else int(workers)
    days = f"{CEILING_SECONDS / 86400:.0f}-day"
    wall = longest = cpu = 0.0
    for method, units, tasks in parts:
        task_seconds = estimate_seconds(method, units)
        if task_seconds > CEILING_SECONDS:
            raise UsageError(
                f"one {method} replica would take {duration(task_seconds)} of CPU (at the "
                f"benchmarks' {NOMINAL_RATE[method]:.0e} collisions/s per core), beyond the "
                f"{days} limit: {FIX[method]}")
        # the parts of one run go one after the other, each in rounds of `workers` replicas
        wall += math.ceil(tasks / max(1, min(workers, tasks))) * task_seconds
        longest = max(longest, task_seconds)
        cpu += tasks * task_seconds
    if resumable:  # a sweep's tasks, of any size, keep every worker busy
        wall = max(longest, cpu / workers)
    on = f"on {workers} worker{'s' if workers != 1 else ''}"
    if not resumable and wall > CEILING_SECONDS:
        raise UsageError(f"this run would take {duration(wall)} {on}, beyond the {days} limit of "
                         "one run: ask for fewer --tracer-collisions, or run the points as a "
                         "resumable hcs-tracer sweep")
    if wall > ANNOUNCE_SECONDS and not quiet:
        kept = (f" and keeps the finished replicas in {kept_in}" if kept_in else
                "; a rerun resumes it" if resumable else "")
        print(f"{what}: {duration(wall)} {on} (estimated from the benchmarks' rates); Ctrl-C "
              f"stops it cleanly{kept}", file=sys.stderr, flush=True)
    return wall


def check_memory(parts, *, workers: int | None) -> None:
    """Refuse more replicas at once than fit in the machine's memory together.

    ``parts``: [(method, parameters of one replica, number of replicas), ...]; a method's
    ``memory_estimate(parameters)`` (bytes of one replica, where the simulator provides one)
    times the replicas that run at once, one per worker, against the physical memory."""
    from dsmc.parameters import physical_memory

    from .pool import default_workers

    limit = physical_memory()
    if limit is None:
        return
    workers = default_workers() if workers is None else int(workers)
    for method, params, tasks in parts:
        estimate = getattr(importlib.import_module(method), "memory_estimate", None)
        if estimate is None:
            continue
        each = estimate(params)
        at_once = max(1, min(workers, tasks))
        if at_once > 1 and at_once * each > limit:
            raise UsageError(
                f"--workers: {at_once} {method} replicas at once would need about "
                f"{at_once * each / 1e9:.3g} GB ({each / 1e9:.3g} GB each), more than the "
                f"{limit / 1e9:.3g} GB of memory of this machine: use --workers "
                f"{max(1, limit // each)} or fewer, or a smaller system")
