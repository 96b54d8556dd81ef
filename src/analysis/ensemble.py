"""Estimates with error bars from M independent replicas (paper App. B).

Values come from the pooled sums of all replicas; standard errors from the
delete-one jackknife over replicas, for every estimate alike (plain means,
ratios, kappa, MSD/N).  For the mean of a simple sum with equal-size replicas
the jackknife SE is exactly the usual standard error of the mean of the
replica means.  Per-replica scalars (e.g. ``temperature_ratio`` or ``a2``
reported by a simulator) get the mean and the standard error of the mean over
the replicas that report them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import estimators as est
from .accumulator import TracerAccumulator
from .json_values import jsonable

__all__ = ["ReplicaResult", "ReplicaEnsemble", "run_summary", "msd_time_units"]

# Keys of to_dict() that carry an estimate and its "_se" (docs/contracts.md), in order.
_REPORTED = ("c", "ratios", "msd_per_collision", "mean_free_path", "mean_square_free_path",
             "kappa", "velocity_ratio", "mean_velocity_ratio", "mean_persistence_ratio",
             "mean_cos_theta", "perseverance", "dot_products", "msd_window", "msd_series",
             "mean_free_time", "series_tail", "series_remainder")


@dataclass
class ReplicaResult:
    """One finished replica of either simulator: what combining replicas needs.

    ``accumulator``: the finished :class:`TracerAccumulator` of its counted events;
    ``scalars``: per-replica run scalars (``temperature_ratio``, ``a2``, counts,
    timings, ...); ``series``: diagnostic time series (name -> array; empty where a
    simulator keeps none).  Unpacks as ``accumulator, scalars = result``.
    """

    accumulator: TracerAccumulator
    scalars: dict
    series: dict = field(default_factory=dict)

    def __iter__(self):
        return iter((self.accumulator, self.scalars))


class ReplicaEnsemble:
    """Independent replicas of one measurement, combined with jackknife error bars.

    Parameters
    ----------
    accumulators : sequence of TracerAccumulator
        One per independent replica (live or finished; same options).
    scalars : sequence of dict or None, optional
        Per-replica scalar results (e.g. ``{"temperature_ratio": ..., "a2": ...}``).
    """

    def __init__(self, accumulators, scalars=None):
        accs = list(accumulators)
        if not accs:
            raise ValueError("ReplicaEnsemble needs at least one accumulator, got none")
        for a in accs:
            if not isinstance(a, TracerAccumulator):
                raise ValueError(f"accumulators must be TracerAccumulator, got {type(a).__name__}")
            accs[0]._compatible(a)
        if scalars is None:
            scalars = [None] * len(accs)
        scalars = [dict(s) if s else {} for s in scalars]
        if len(scalars) != len(accs):
            raise ValueError(f"scalars must have one entry per accumulator ({len(accs)}), "
                             f"got {len(scalars)}")
        self._accs = accs
        self._parts = [a.totals() for a in accs]
        self._scalars = scalars

    @classmethod
    def from_results(cls, results) -> "ReplicaEnsemble":
        """The ensemble of finished replicas (a sequence of :class:`ReplicaResult`)."""
        results = list(results)
        return cls([r.accumulator for r in results], [r.scalars for r in results])

    @property
    def replicas(self) -> int:
        return len(self._accs)

    @property
    def scalar_names(self) -> list:
        names = []
        for s in self._scalars:
            names += [k for k in s if k not in names]
        return names

    def pooled(self) -> TracerAccumulator:
        """One finished accumulator holding the pooled sums of all replicas."""
        out = TracerAccumulator.__new__(TracerAccumulator)
        out.__setstate__({"opts": dict(self._accs[0]._opts), "grids": self._accs[0]._grids,
                          "totals": est.sum_totals(self._parts)})
        return out

    def estimate(self, name: str):
        """(value, standard_error) of an estimate or of a per-replica scalar."""
        if name in est.ESTIMATORS:
            return est.jackknife(name, self._parts)
        if name in self.scalar_names:
            vals = np.array([np.nan if s.get(name) is None else float(s[name])
                             for s in self._scalars])
            vals = vals[np.isfinite(vals)]
            if vals.size == 0:
                return np.nan, np.nan
            se = float(np.std(vals, ddof=1) / np.sqrt(vals.size)) if vals.size > 1 else np.nan
            return float(np.mean(vals)), se
        raise ValueError(f"unknown estimate {name!r}; choose one of "
                         f"{sorted(est.ESTIMATORS) + self.scalar_names}")

    def to_dict(self) -> dict:
        """JSON-ready summary: every reported estimate k with k_se, plus the scalars."""
        T = est.sum_totals(self._parts)
        out = {"replicas": self.replicas, "tracer_collisions": int(T["n_collisions"]),
               "free_paths": int(T["n_free_paths"]), "max_lag": self._accs[0].max_lag,
               "discard": self._accs[0].discard, "msd_grid": T["msd_grid"]}
        for name in _REPORTED:
            v, e = self.estimate(name)
            out[name] = v
            out[name + "_se"] = e
        out["msd_per_collision_converged"] = est.series_converged(
            out["series_tail"], out["series_tail_se"], out["series_remainder"],
            out["msd_per_collision"], out["msd_per_collision_se"], self.replicas)
        if T["time_grid"].size:
            out["msd_time_grid"] = T["time_grid"]
            for name in ("msd_time", "collisions_time", "collisions_time_variance"):
                v, e = self.estimate(name)
                out[name], out[name + "_se"] = v, e
            out["msd_time_counts"] = T["time_counts"]
        for name in self.scalar_names:
            v, e = self.estimate(name)
            out[name], out[name + "_se"] = v, e
        return jsonable(out)

    def __repr__(self):
        return f"ReplicaEnsemble(replicas={self.replicas}, scalars={self.scalar_names})"


def msd_time_units(frequency: str) -> dict:
    """The "units" entries of the MSD in physical time (``msd_time_grid``, ``msd_time``): times
    in the gas's mean free time tau(0) = 1/nu(0) at t = 0, ``frequency`` saying which nu."""
    return {
        "msd_time_grid": "physical HCS time since t = 0, in units of the gas's mean free time "
                         f"tau(0) = 1/nu(0) at t = 0 ({frequency})",
        "msd_time": "ell^2 (<R^2(t)>, R(t) = r(t) - r(0))",
    }


def run_summary(method: str, params, ensemble_dict: dict, *, seed: int,
                tracer_collisions_requested: int, units: dict, leave_out=()) -> dict:
    """The keys that open every simulator's ``--json`` object (docs/contracts.md), then the
    estimates of ``ensemble_dict`` (:meth:`ReplicaEnsemble.to_dict`), in its order.

    ``params`` is the simulator's parameter dataclass (``alpha``, ``alpha0``, ``mass_ratio``,
    ``size_ratio``, ``to_dict()``, and ``dimension`` if the simulator has disks: 3, hard
    spheres, otherwise).  Keys named in ``leave_out`` (and their ``_se``) are
    per-replica scalars that are not averaged; the simulator reports them its own way.
    """
    out = {"method": method, "dimension": int(getattr(params, "dimension", 3)),
           "alpha": params.alpha, "alpha0": params.alpha0,
           "mass_ratio": params.mass_ratio, "size_ratio": params.size_ratio,
           "seed": int(seed), "replicas": ensemble_dict["replicas"],
           "tracer_collisions": ensemble_dict["tracer_collisions"],
           "tracer_collisions_requested": int(tracer_collisions_requested),
           "parameters": params.to_dict(), "units": units}
    for key, value in ensemble_dict.items():
        if key in leave_out or (key.endswith("_se") and key[:-3] in leave_out):
            continue
        out.setdefault(key, value)
    return out
