"""One parameter point as independent DSMC replicas: the options, the replica task, the summary.

:func:`point_parameters` chooses the analysis options from the point (K from
the theory's Omega) and the tracer count from the budget, :class:`ReplicaTask`
runs one replica (picklable, for a process pool), and :func:`summarise`
combines the replicas with jackknife error bars into the JSON-ready summary.
Running the replicas in parallel processes, with progress and a run file, is
the application's job: :func:`hcs_tracer.points.dsmc_point` (this package
imports nothing from ``hcs_tracer``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

import theory
from theory import point_summary
from analysis import ReplicaEnsemble, ReplicaResult
from analysis.ensemble import msd_time_units, run_summary

from .parameters import DSMCParameters
from .simulation import expected_collisions, simulate, units

__all__ = ["point_parameters", "plan", "ReplicaTask", "counted_collisions", "summarise",
           "default_max_lag"]

# Largest number of tracers per replica chosen automatically: with K = 192 and N_max = 256
# a replica then needs ~0.6 GB (memory_estimate; the accumulator holds ~11 kB per tracer).
MAX_AUTO_TRACERS = 50_000
# With msd_times the MSD window reaches MSD_TIME_WINDOW_PERSISTENCE n~ (n~ = -1/ln Omega, the
# persistence collisions, Eq. tilden) by default, up to MSD_TIME_MAX_WINDOW collisions.
MSD_TIME_WINDOW_PERSISTENCE = 4
MSD_TIME_MAX_WINDOW = 1024
# the units of the time run's keys (msd_time_grid, msd_time), in "units"
MSD_TIME_UNITS = msd_time_units("nu of Eq. nut at the gas's temperature then")
DSMC_LAG_TOLERANCE = 10.0 ** -7.5   # (1e-5)^1.5: Omega^(K-1) < 1e-5 with K - 1 made 1.5x longer


def default_max_lag(alpha, alpha0, mass_ratio, size_ratio, *, dimension=3) -> int:
    """K such that |Omega|^(K-1) < 1e-5 with a 1.5x margin in K - 1, i.e. |Omega|^(K-1) <= 1e-7.5
    (c_k ~ Omega^(k-1), Eq. rbrkok; theory Omega in ``dimension``), clipped to 16..192 (192
    where Omega >= 1)."""
    omega = float(theory.perseverance(alpha, alpha0, mass_ratio, size_ratio,
                                      dimension=dimension))
    return int(min(192, max(16, theory.series_length(omega, DSMC_LAG_TOLERANCE) + 1)))


def plan(params: DSMCParameters, tracer_collisions: int, replicas: int, *,
         tracers_given: bool) -> DSMCParameters:
    """Check the budget and, unless the tracer count was given, choose it.

    Each replica counts tracer_collisions // replicas collisions; each tracer
    must have more than K (and more than the largest MSD window) of them.
    Automatic tracers: ~2 max(K, N_max) counted collisions per tracer (so every
    lag and window has many samples from every tracer), at most MAX_AUTO_TRACERS.
    With ``msd_times`` the time run takes ~s0(T_MAX) more collisions per tracer (Eq. s0t):
    automatic tracers leave ~2 s0(T_MAX) per tracer to the budget too, and a budget of
    fewer than s0(T_MAX) per tracer is refused (the time run would cost more than it).
    """
    if isinstance(replicas, bool) or not isinstance(replicas, (int, np.integer)) or replicas < 1:
        raise ValueError(f"replicas must be an integer >= 1; got {replicas!r}")
    if isinstance(tracer_collisions, bool) or not isinstance(tracer_collisions, (int, np.integer)) \
            or tracer_collisions < 1:
        raise ValueError(f"tracer_collisions must be a positive integer; got {tracer_collisions!r}")
    per = tracer_collisions // replicas
    span = max(params.max_lag, params.msd_max_collisions) + 1 + params.discard
    timed = 0.0 if params.msd_times is None else time_run_collisions(params)
    if not tracers_given:
        n = int(min(MAX_AUTO_TRACERS, max(1, per // (2 * max(span, timed)))))
        params = replace(params, tracers=n)
    need = params.tracers * span * replicas
    if tracer_collisions < need:
        raise ValueError(
            f"tracer_collisions={tracer_collisions} is too few for K={params.max_lag} "
            f"(max_lag) and msd_max_collisions={params.msd_max_collisions}: with {replicas} "
            f"replicas x {params.tracers} tracer{'s' if params.tracers != 1 else ''} every "
            f"tracer needs > {span - 1} counted "
            f"collisions, i.e. tracer_collisions >= {need}; raise --tracer-collisions or lower "
            f"--max-lag / --tracers / --replicas")
    quota = per // params.tracers
    if timed > quota:
        raise ValueError(
            f"msd_times: T_MAX = {params.msd_times[-1]:.4g} tau(0) takes about "
            f"s0(T_MAX) = {timed:.4g} collisions per tracer (Eq. s0t), more than the "
            f"{quota} per tracer that tracer_collisions={tracer_collisions} gives with "
            f"{replicas} replicas x {params.tracers} tracers; this budget reaches "
            f"t ~ {reachable_time(params, quota):.3g} tau(0): raise --tracer-collisions, "
            f"lower --tracers or T_MAX")
    return params


def time_run_collisions(params: DSMCParameters) -> float:
    """Mean collisions per tracer of the time run to msd_times[-1]: s0(t) = (t_zeta/tau0(0))
    ln(1 + t/t_zeta) (Eq. s0t; t/tau0(0) for alpha = 1)."""
    p = params
    return float(theory.tracer_collisions(p.msd_times[-1], p.alpha, p.alpha0, p.mass_ratio,
                                          p.size_ratio, dimension=p.dimension))


def reachable_time(params: DSMCParameters, collisions: float) -> float:
    """The time t (units of tau(0)) with s0(t) = ``collisions`` (Eq. s0t inverted,
    :func:`theory.tracer_collisions_time`)."""
    p = params
    return float(theory.tracer_collisions_time(collisions, p.alpha, p.alpha0, p.mass_ratio,
                                               p.size_ratio, dimension=p.dimension))


class ReplicaTask:
    """One replica (picklable for a process pool): ``task(replica, seed, progress)``;
    ``progress(n)`` receives collisions of any kind (:meth:`expected_work` in all)."""

    def __init__(self, params: DSMCParameters, per_replica: int):
        self.params = params
        self.per_replica = per_replica

    def expected_work(self) -> float:
        """Progress units (collisions of any kind) one replica reports, estimated."""
        return expected_collisions(self.params, self.per_replica)

    def __call__(self, replica, seed, progress) -> ReplicaResult:
        result = simulate(self.params, seed, self.per_replica, progress=progress)
        result.accumulator.finish()
        return result


def counted_collisions(params: DSMCParameters, tracer_collisions: int, replicas: int) -> int:
    """Counted tracer collisions a run will do: every tracer counts per_replica // tracers."""
    per = tracer_collisions // replicas
    return (per // params.tracers) * params.tracers * replicas


def summarise(params: DSMCParameters, results, *, seed, wall_seconds=None,
              tracer_collisions_requested=None, theory=None) -> dict:
    """The JSON object of ``hcs-tracer dsmc --json``.

    ``results``: the replicas' :class:`analysis.ReplicaResult` in replica order;
    ``tracer_collisions_requested``: the budget asked for (default: the counted
    collisions); ``theory``: the closed forms of the same point (default
    :func:`theory.point_summary`, the ``hcs-tracer theory --json`` object).
    """
    results = list(results)
    scalars = [r.scalars for r in results]
    d = ReplicaEnsemble.from_results(results).to_dict()
    if tracer_collisions_requested is None:
        tracer_collisions_requested = d["tracer_collisions"]
    total_coll = sum(s["gas_collisions"] + s["counted_tracer_collisions"]
                     + s["equilibration_gas_collisions"] + s["equilibration_tracer_collisions"]
                     + s.get("msd_time_gas_collisions", 0) + s.get("msd_time_tracer_collisions", 0)
                     for s in scalars)
    core_seconds = sum(s["replica_wall_seconds"] for s in scalars)
    run_units = units(params.dimension)
    if params.msd_times is not None:
        run_units = dict(run_units, **MSD_TIME_UNITS)
    out = run_summary("dsmc", params, d, seed=seed,
                      tracer_collisions_requested=tracer_collisions_requested, units=run_units)
    out["wall_seconds"] = float(core_seconds if wall_seconds is None else wall_seconds)
    out["core_seconds"] = float(core_seconds)
    out["collisions_per_second"] = float(total_coll / core_seconds) if core_seconds > 0 else None
    out["gas_collisions_total"] = int(sum(s["gas_collisions"] + s["equilibration_gas_collisions"]
                                          + s.get("msd_time_gas_collisions", 0)
                                          for s in scalars))
    out["tracer_collisions_total"] = int(sum(s["counted_tracer_collisions"]
                                             + s["equilibration_tracer_collisions"]
                                             + s.get("msd_time_tracer_collisions", 0)
                                             for s in scalars))
    if theory is None:
        theory = point_summary(params.alpha, params.alpha0, params.mass_ratio, params.size_ratio,
                               dimension=params.dimension)
    out["theory"] = theory
    return out


def point_parameters(alpha, alpha0, mass_ratio=1.0, size_ratio=1.0, *, tracer_collisions,
                     replicas, **options) -> DSMCParameters:
    """The DSMCParameters of one point and budget.

    ``options`` are DSMCParameters fields (gas_particles, tracers, max_lag, ...;
    None = default); max_lag defaults to :func:`default_max_lag`,
    msd_max_collisions to 2 K (at most 256; with ``msd_times`` at least 4 n~, at most 1024,
    so that <R_N^2> reaches several persistence collisions), tracers to an automatic choice
    (see :func:`plan`).  Raises ValueError naming the parameter.
    """
    options = {k: v for k, v in options.items() if v is not None}
    tracers_given = "tracers" in options
    dimension = options.get("dimension", 3)
    if "max_lag" not in options:
        # validate the physics parameters first so the error names them
        DSMCParameters(alpha, alpha0, mass_ratio, size_ratio, dimension=dimension)
        options["max_lag"] = default_max_lag(alpha, alpha0, mass_ratio, size_ratio,
                                             dimension=dimension)
    if "msd_max_collisions" not in options:
        options["msd_max_collisions"] = int(min(256, 2 * options["max_lag"]))
        if options.get("msd_times") is not None:
            n_tilde = float(theory.persistence_collisions(
                theory.perseverance(alpha, alpha0, mass_ratio, size_ratio, dimension=dimension)))
            if math.isfinite(n_tilde):
                options["msd_max_collisions"] = int(max(options["msd_max_collisions"], min(
                    MSD_TIME_MAX_WINDOW, math.ceil(MSD_TIME_WINDOW_PERSISTENCE * n_tilde))))
    params = DSMCParameters(alpha, alpha0, mass_ratio, size_ratio, **options)
    return plan(params, tracer_collisions, replicas, tracers_given=tracers_given)
