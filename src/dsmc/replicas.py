"""Independent DSMC replicas of one parameter point, combined with jackknife error bars.

:func:`run_point` is what ``hcs-tracer dsmc`` and the validation scripts call:
it chooses the analysis options from the point (K from the theory's Omega),
splits the requested counted tracer collisions over the replicas, runs them in
parallel processes through :func:`hcs_tracer.replicas.run_replicas` (same seed
=> bit-identical results whatever the number of workers) and returns the
JSON-ready summary.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import replace

import numpy as np

from analysis import ReplicaEnsemble

from .simulation import UNITS, DSMCParameters, simulate

__all__ = ["run_point", "run", "default_max_lag", "plan"]

# Largest number of tracers per replica chosen automatically.  10^5 fits in
# well under 2 GB with K = 192 (the accumulator holds ~7 kB per tracer).
MAX_AUTO_TRACERS = 50_000


def default_max_lag(alpha, alpha0, mass_ratio, size_ratio) -> int:
    """K such that Omega^(K-1) < 1e-5 with a 1.5x margin (c_k ~ Omega^(k-1), Eq. rbrkok), 16..192."""
    try:
        import theory
        omega = float(theory.perseverance(alpha, alpha0, mass_ratio, size_ratio))
    except Exception:  # theory unavailable or outside its domain: the analysis default
        return 192
    if not (math.isfinite(omega) and 0.0 < omega < 1.0):
        return 192
    k = int(math.ceil(1.5 * math.log(1e-5) / math.log(omega))) + 1
    return int(min(192, max(16, k)))


def plan(params: DSMCParameters, tracer_collisions: int, replicas: int, *,
         tracers_given: bool) -> DSMCParameters:
    """Check the budget and, unless the tracer count was given, choose it.

    Each replica counts tracer_collisions // replicas collisions; each tracer
    must have more than K (and more than the largest MSD window) of them.
    Automatic tracers: ~2 max(K, N_max) counted collisions per tracer (so every
    lag and window has many samples from every tracer), at most MAX_AUTO_TRACERS.
    """
    if isinstance(replicas, bool) or not isinstance(replicas, (int, np.integer)) or replicas < 1:
        raise ValueError(f"replicas must be an integer >= 1; got {replicas!r}")
    if isinstance(tracer_collisions, bool) or not isinstance(tracer_collisions, (int, np.integer)) \
            or tracer_collisions < 1:
        raise ValueError(f"tracer_collisions must be a positive integer; got {tracer_collisions!r}")
    per = tracer_collisions // replicas
    span = max(params.max_lag, params.msd_max_collisions) + 1 + params.discard
    if not tracers_given:
        n = int(min(MAX_AUTO_TRACERS, max(1, per // (2 * span))))
        params = replace(params, tracers=n)
    need = params.tracers * span * replicas
    if tracer_collisions < need:
        raise ValueError(
            f"tracer_collisions={tracer_collisions} is too few for K={params.max_lag} "
            f"(max_lag) and msd_max_collisions={params.msd_max_collisions}: with {replicas} "
            f"replicas x {params.tracers} tracers every tracer needs > {span - 1} counted "
            f"collisions, i.e. tracer_collisions >= {need}; raise --tracer-collisions or lower "
            f"--max-lag / --tracers / --replicas")
    return params


class _Task:
    """One replica (picklable for the process pool)."""

    def __init__(self, params: DSMCParameters, per_replica: int):
        self.params = params
        self.per_replica = per_replica

    def __call__(self, replica, seed, progress):
        acc, scalars = simulate(self.params, seed, self.per_replica, progress=progress)
        return acc.finish(), scalars


def run(params: DSMCParameters, tracer_collisions: int, replicas: int, seed: int, *,
        workers=None, quiet=True, on_result=None):
    """Run the replicas; returns (accumulators, scalars, seeds) in replica order."""
    from hcs_tracer.replicas import replica_seeds, run_replicas

    per = tracer_collisions // replicas
    # every tracer counts exactly per // tracers collisions (see dsmc.simulation.simulate)
    done = (per // params.tracers) * params.tracers
    results = run_replicas(_Task(params, per), replicas, seed, workers=workers,
                           total=done * replicas, desc="dsmc", quiet=quiet, on_result=on_result)
    seeds = replica_seeds(seed, replicas)
    return [r[0] for r in results], [r[1] for r in results], seeds


def summarize(params: DSMCParameters, accs, scalars, *, seed, wall_seconds,
              tracer_collisions_requested) -> dict:
    """The JSON object of ``hcs-tracer dsmc --json``."""
    ens = ReplicaEnsemble(accs, scalars)
    d = ens.to_dict()
    total_coll = sum(s["gas_collisions"] + s["counted_tracer_collisions"]
                     + s["equilibration_gas_collisions"] + s["equilibration_tracer_collisions"]
                     for s in scalars)
    core_seconds = sum(s["replica_wall_seconds"] for s in scalars)
    out = {
        "method": "dsmc",
        "alpha": params.alpha, "alpha0": params.alpha0,
        "mass_ratio": params.mass_ratio, "size_ratio": params.size_ratio,
        "seed": int(seed),
        "replicas": d["replicas"],
        "tracer_collisions": d["tracer_collisions"],
        "tracer_collisions_requested": int(tracer_collisions_requested),
        "parameters": params.to_dict(),
        "units": UNITS,
    }
    for key, value in d.items():
        if key in ("replicas", "tracer_collisions"):
            continue
        out.setdefault(key, value)
    out["wall_seconds"] = float(wall_seconds)
    out["core_seconds"] = float(core_seconds)
    out["collisions_per_second"] = float(total_coll / core_seconds) if core_seconds > 0 else None
    out["gas_collisions_total"] = int(sum(s["gas_collisions"] + s["equilibration_gas_collisions"]
                                          for s in scalars))
    out["tracer_collisions_total"] = int(sum(s["counted_tracer_collisions"]
                                             + s["equilibration_tracer_collisions"]
                                             for s in scalars))
    out["theory"] = theory_record(params)
    return out


def theory_record(params: DSMCParameters) -> dict:
    """The ``hcs-tracer theory --json`` object of the same point (closed forms, kappa = 1)."""
    point = (params.alpha, params.alpha0, params.mass_ratio, params.size_ratio)
    try:
        from hcs_tracer.cmd_theory import point_record
    except ImportError:  # pragma: no cover - the CLI is part of the distribution
        import theory
        return theory.summary(*point)
    return point_record(*point)


def run_point(alpha, alpha0, mass_ratio=1.0, size_ratio=1.0, *, tracer_collisions, replicas=10,
              seed=1, workers=None, quiet=True, output=None, command=None, **options):
    """Run one point; returns the summary dict (the ``--json`` object).

    ``options`` are DSMCParameters fields (gas_particles, tracers, max_lag, ...);
    max_lag defaults to :func:`default_max_lag`, msd_max_collisions to 2 K
    (at most 256), tracers to an automatic choice (see :func:`plan`).
    ``output``: path of an HDF5 run file (hcs_tracer.store) written as
    replicas finish.
    """
    options = {k: v for k, v in options.items() if v is not None}
    tracers_given = "tracers" in options
    if "max_lag" not in options:
        # validate the physics parameters first so the error names them
        DSMCParameters(alpha, alpha0, mass_ratio, size_ratio)
        options["max_lag"] = default_max_lag(alpha, alpha0, mass_ratio, size_ratio)
    if "msd_max_collisions" not in options:
        options["msd_max_collisions"] = int(min(256, 2 * options["max_lag"]))
    params = DSMCParameters(alpha, alpha0, mass_ratio, size_ratio, **options)
    params = plan(params, tracer_collisions, replicas, tracers_given=tracers_given)

    from hcs_tracer.store import replica_store

    def write(store, i, replica_seed, result):
        store.add_replica(i, seed=replica_seed, accumulator=result[0], scalars=result[1])

    t0 = _time.perf_counter()
    with replica_store(output, method="dsmc", parameters=params.to_dict(), seed=seed,
                       replicas=replicas, units=UNITS, command=command,
                       write=write) as (store, on_result):
        accs, scalars, _ = run(params, tracer_collisions, replicas, seed, workers=workers,
                               quiet=quiet, on_result=on_result)
        out = summarize(params, accs, scalars, seed=seed,
                        wall_seconds=_time.perf_counter() - t0,
                        tracer_collisions_requested=tracer_collisions)
        if store is not None:
            store.set_summary(out)
    return out
