"""One EDMD point as independent replicas: the replica task, the summary, the box size.

:class:`EDMDTask` runs one replica (picklable, for a process pool) and
:func:`summarise` combines the replicas into the ``hcs-tracer edmd --json``
object.  Running the replicas in parallel processes, with progress and a run
file, is the application's job: :func:`hcs_tracer.points.edmd_point` (this
package imports nothing from ``hcs_tracer``).
"""

from __future__ import annotations

import math

import numpy as np

from analysis import ReplicaEnsemble, ReplicaResult
from analysis.ensemble import msd_time_units, run_summary

from .parameters import EDMDParameters
from .simulation import expected_collisions, simulate, units as run_units

__all__ = ["EDMDTask", "summarise", "theory_record", "default_max_lag", "point_parameters",
           "particles_for_box_fraction", "STABLE_BOX_FRACTION", "DISK_STABLE_BOX_FRACTION",
           "stable_box_fraction"]

# the units of the time run's keys (msd_time_grid, msd_time), in "units"
MSD_TIME_UNITS = msd_time_units("nu of Eq. nut with the Enskog chi of Carnahan-Starling at the "
                                "gas's temperature then, edmd.simulation.origin_mean_free_time")
DISK_MSD_TIME_UNITS = msd_time_units("nu of Eq. nut (d = 2) with the Enskog chi of Henderson at "
                                     "the gas's temperature then, "
                                     "edmd.simulation.origin_mean_free_time")
#: The unit of the summary's lengths, by dimension (Eq. eleM with chi = 1).
SUMMARY_LENGTH = {3: "ell = 1/(sqrt2 pi n sigma^2) for mean_free_path(s)",
                  2: "ell = 1/(2 sqrt2 n sigma) for mean_free_path(s)"}

# Box edge as a fraction of L_c chosen by default for EDMD cross-checks: well
# below the shear instability (its growth rate vanishes at L_c, so 0.6 L_c
# leaves a margin for the a2 and finite-density uncertainty of L_c).
STABLE_BOX_FRACTION = 0.6
# The same for disks: at 0.6 L_c (alpha = 0.8, n sigma^2 = 0.01) the shear amplitude of 2 of 10
# replicas reached the clustering threshold, at 0.45 L_c none did.
DISK_STABLE_BOX_FRACTION = 0.45


def stable_box_fraction(dimension: int = 3) -> float:
    """The default box edge over L_c of EDMD cross-checks in ``dimension``."""
    return STABLE_BOX_FRACTION if dimension == 3 else DISK_STABLE_BOX_FRACTION


def default_max_lag(alpha, alpha0, mass_ratio, size_ratio, *, dimension=3) -> int:
    """K with Omega^K <= 1e-4 (theory Omega in ``dimension``), clipped to 16..64 (64 where
    Omega >= 1): fewer lags than DSMC's, as every particle may be a tracer and each one keeps
    K lag sums."""
    import theory

    omega = float(theory.perseverance(alpha, alpha0, mass_ratio, size_ratio,
                                      dimension=dimension))
    return int(min(64, max(16, theory.series_length(omega, 1e-4))))


def particles_for_box_fraction(alpha, density, box_fraction, max_particles, min_particles,
                               dimension=3):
    """N for a box L = box_fraction * L_c(alpha) (capped to [min, max] particles).

    L_c is the shear-instability length in units of the mean free path
    l (Eq. eleM: 1/(sqrt2 pi n sigma^2) for spheres, 1/(2 sqrt2 n sigma) for disks); it is
    infinite for alpha = 1, where the cap decides.  A box well below L_c keeps the gas in
    the HCS (no vortices or clusters) while holding as many particles as the cap allows.
    Returns (N, L, L/l, L/L_c); raises ValueError if even ``min_particles``
    would fill a box of at least L_c (the caller adds what to change).
    """
    import theory

    d = dimension
    ell = float(theory.mean_free_path(density, dimension=d))
    lc = float(theory.critical_length(alpha, dimension=d)) * ell
    n_target = density * (box_fraction * lc) ** d if math.isfinite(lc) else math.inf
    n = int(min(max(n_target, min_particles), max_particles))
    box = (n / density) ** (1.0 / d)
    if box >= lc:
        raise ValueError(
            f"EDMD box L = {box:.1f} sigma would exceed the shear-instability length "
            f"L_c = {lc:.1f} sigma at alpha = {alpha}, density = {density}")
    return n, box, box / ell, box / lc


def point_parameters(alpha, alpha0, mass_ratio=1.0, size_ratio=1.0, *, density,
                     tracer_collisions, replicas=1, box_fraction=None,
                     max_gas_particles=4000, min_gas_particles=500, tracers_per_gas=None,
                     **fields) -> EDMDParameters:
    """The EDMDParameters of one point and budget, as DSMC's ``dsmc.point.point_parameters``.

    ``tracer_collisions`` counts over ``replicas`` (each gets the ceiling of its share).
    Without ``gas_particles`` the box is ``box_fraction`` of L_c (default
    :func:`stable_box_fraction`: 0.6 for spheres, 0.45 for disks;
    :func:`particles_for_box_fraction`, N_gas capped to [``min_gas_particles``,
    ``max_gas_particles``]; ValueError if even the floor would reach L_c).
    ``tracers_per_gas``: N_t = round(tracers_per_gas N_gas) test particles (instead of
    ``tracers``).  ``fields``: other EDMDParameters fields (``tracer_model``, ``tracers``,
    ...); max_lag defaults to :func:`default_max_lag`, msd_max_collisions to 2 K.
    """
    fields = {k: v for k, v in fields.items() if v is not None}
    dimension = fields.get("dimension", 3)
    if box_fraction is None:
        box_fraction = stable_box_fraction(dimension)
    if "gas_particles" not in fields:
        fields["gas_particles"], *_ = particles_for_box_fraction(
            alpha, density, box_fraction, max_gas_particles, min_gas_particles, dimension)
    if tracers_per_gas is not None:
        if "tracers" in fields:
            raise ValueError("give tracers or tracers_per_gas, not both")
        fields["tracers"] = int(round(tracers_per_gas * fields["gas_particles"]))
    if "max_lag" not in fields:
        # the message names the point
        EDMDParameters(alpha, alpha0, mass_ratio, size_ratio, dimension=dimension)
        fields["max_lag"] = default_max_lag(alpha, alpha0, mass_ratio, size_ratio,
                                            dimension=dimension)
    fields.setdefault("msd_max_collisions", 2 * fields["max_lag"])
    return EDMDParameters(alpha, alpha0, mass_ratio, size_ratio, density=density,
                          tracer_collisions=-(-int(tracer_collisions) // int(replicas)), **fields)


class EDMDTask:
    """Picklable replica task for a process pool (e.g. :func:`hcs_tracer.pool.run_replicas`).

    ``task(replica, seed, progress) -> analysis.ReplicaResult``; trajectory and collision
    log (if asked) are written for replica 0 only.
    """

    def __init__(self, params: EDMDParameters, *, trajectory=None, frame_interval=None,
                 frame_clock="md", collision_log=None, log_tracers=None):
        self.params = params
        self.trajectory = trajectory
        self.frame_interval = frame_interval
        self.frame_clock = frame_clock
        self.collision_log = collision_log
        self.log_tracers = log_tracers

    def expected_work(self) -> float:
        """Progress units (collisions of any kind) one replica reports, estimated."""
        return expected_collisions(self.params)

    def __call__(self, replica: int, seed: int, progress=None) -> ReplicaResult:
        first = replica == 0
        return simulate(self.params, seed, progress,
                        trajectory=self.trajectory if first else None,
                        frame_interval=self.frame_interval, frame_clock=self.frame_clock,
                        collision_log=self.collision_log if first else None,
                        log_tracers=self.log_tracers)


# Per-replica scalars whose replica mean and SE are not meaningful in the summary.
_NOT_AVERAGED = ("wall_seconds", "collisions", "events", "cell_crossings", "stale_events",
                 "rescales", "tc_elastic_collisions", "tracer_squeezes", "collisions_per_second",
                 "events_per_second", "clustering_warning", "density", "particles", "tracers",
                 "box_length", "cell_size", "packing_fraction", "critical_length",
                 "collisions_per_tracer", "tracer_collisions_run")


def summarise(params: EDMDParameters, results, *, seed: int, wall_seconds=None,
              tracer_collisions_requested=None, theory=None) -> dict:
    """The JSON object of ``hcs-tracer edmd --json``: the keys of ``hcs-tracer dsmc`` plus
    EDMD ones.

    ``results``: the replicas' :class:`analysis.ReplicaResult` in replica order.
    Lengths are reported in units of the Maxwell mean free path of the gas
    ell (Eq. eleM: 1/(sqrt2 pi n sigma^2) for spheres, 1/(2 sqrt2 n sigma) for disks), as
    DSMC does (``mean_free_path_sigma`` keeps sigma).
    ``theory``: the closed forms of the point (default :func:`theory_record` of
    :func:`theory.point_summary`).
    """
    p = params
    results = list(results)
    d = ReplicaEnsemble.from_results(results).to_dict()
    scal = [r.scalars for r in results]
    ell = p.mean_free_path
    if tracer_collisions_requested is None:
        tracer_collisions_requested = p.tracer_collisions * len(results)
    units = dict(run_units(p.dimension), summary_length=SUMMARY_LENGTH[p.dimension])
    if p.msd_times is not None:
        units.update(MSD_TIME_UNITS if p.dimension == 3 else DISK_MSD_TIME_UNITS)
    out = run_summary("edmd", p, d, seed=seed,
                      tracer_collisions_requested=tracer_collisions_requested, units=units,
                      leave_out=_NOT_AVERAGED)
    if p.msd_times is not None:
        for k in ("msd_time", "msd_time_se"):
            out[k] = [None if v is None else v / ell ** 2 for v in out[k]]
    for key, power in (("mean_free_path", 1), ("mean_square_free_path", 2)):
        out[key + "_sigma"] = out.get(key)
        out[key + "_sigma_se"] = out.get(key + "_se")
        for k in (key, key + "_se"):
            if out.get(k) is not None:
                out[k] = out[k] / ell ** power
    coll = int(sum(s["collisions"] for s in scal))
    ev = int(sum(s["events"] for s in scal))
    core = float(sum(s["wall_seconds"] for s in scal))
    out.update({
        "density": p.density,
        "particles": int(p.particles),
        "tracers": p.tracers,
        "gas_particles": p.gas_particles,
        "tracer_model": p.tracer_model,
        # real: tracers / spheres of the box (1: every gas particle); test: tracers / N_gas
        "tracer_fraction": p.tracer_fraction,
        "box_length": p.box_length,
        "critical_length": p.critical_length,
        "cell_size": scal[0]["cell_size"],
        "packing_fraction": p.packing_fraction,
        "collisions": coll,
        "events": ev,
        # every tracer of every replica counted exactly Q collisions (sequences selected by count)
        "collisions_per_tracer": p.collisions_per_tracer,
        "wall_seconds": float(wall_seconds) if wall_seconds is not None else core,
        "core_seconds": core,
        # production-phase rate of each replica (one core each), averaged over replicas
        "collisions_per_second": float(np.mean([s["collisions_per_second"] for s in scal])),
        "events_per_second": float(np.mean([s["events_per_second"] for s in scal])),
        "clustering_warning": bool(any(s.get("clustering_warning") for s in scal)),
    })
    out["theory"] = theory_record(p) if theory is None else theory
    return out


def theory_record(p: EDMDParameters, base: dict | None = None) -> dict:
    """The closed forms of the point (``base``, default :func:`theory.point_summary`, the
    ``hcs-tracer theory --json`` object), plus the HCS numbers EDMD measures."""
    import theory

    d = dict(dimension=p.dimension)
    rec = dict(theory.point_summary(p.alpha, p.alpha0, p.mass_ratio, p.size_ratio, **d)
               if base is None else base)
    a2 = float(theory.hcs_fourth_cumulant(p.alpha, **d))
    rec["a2"] = a2
    rec["cooling_rate"] = float(theory.cooling_rate_sonine(p.alpha, **d))
    rec["cooling_rate_counted"] = rec["cooling_rate"] / (1.0 - a2 / 16.0)
    rec["critical_length_over_mean_free_path"] = float(theory.critical_length(p.alpha, **d))
    return rec
