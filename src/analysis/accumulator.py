"""Streaming accumulator of tracer collision statistics.

Feed it chunks of :class:`~analysis.events.CollisionEvents` in the order the
simulator produces them; it keeps only a buffer of the last
``max(max_lag, msd_max_collisions) + 128`` collision positions per tracer plus
a few per-tracer sums, so memory is O(n_tracers x (K + N_max)), never O(events)
(11 kB per tracer at the defaults).

Conventions (docs/analysis.md, "What it computes"): the first ``discard`` collisions of every
tracer are dropped (equilibration); the next one is the tracer's first
*counted* collision, which starts its sequence (time and position origin) and
gives no displacement; every later counted collision i gives the free path
r_i = P_i - P_{i-1} and the free time tau_i = t_i - t_{i-1}.  Velocity
statistics use every counted collision, the first one included.

The MSD in physical time, <R^2(t)> and <N(t)> on the grid ``msd_times``, has its own origin
and clock: :meth:`TracerAccumulator.set_time_origin` takes every tracer's position at
physical time t = 0 (mid-flight), :meth:`~TracerAccumulator.accumulate_timed` the collision
rows with their physical times, :meth:`~TracerAccumulator.observe_positions` every tracer's
position at a later time (the end of the run); see :mod:`analysis._kernels_time`.

All sums are kept per tracer in the tracer's own time order and reduced over
tracers in index order, so any chunking or interleaving of the events gives
bit-identical results.
"""

from __future__ import annotations

import json

import numpy as np

from . import _kernels_checks as checks
from . import _kernels_fold as fold
from . import _kernels_histograms as histograms
from . import _kernels_pairs as pairs
from . import _kernels_time as clock
from . import _record as R
from . import estimators as est
from .events import CollisionEvents
from .json_values import jsonable

__all__ = ["TracerAccumulator", "log_collision_grid", "log_time_grid", "default_bins",
           "check_msd_times", "msd_times_record"]

FORMAT = "hcs-tracer-analysis"
FORMAT_VERSION = 1

_ERRORS = {
    checks.E_TRACER_RANGE: "tracer index {value} out of range [0, n_tracers={n_tracers})",
    checks.E_TIME_NAN: "time is not finite ({value})",
    checks.E_POSITION_NAN: "position is not finite ({value})",
    checks.E_VPRE_NAN: "v_pre is not finite ({value})",
    checks.E_VPOST_NAN: "v_post is not finite ({value})",
    checks.E_VPRE_ZERO: "v_pre is zero ({value}): v2/v1 undefined",
    checks.E_VPOST_ZERO: "v_post is zero ({value}): v1/v2 undefined",
    checks.E_TIME_ORDER: ("time {value} goes backwards for tracer {tracer} (its previous collision "
                     "was at {previous}); rows of one tracer must be in time order, also "
                     "across chunks"),
}


def log_collision_grid(n_max: int, per_octave: int = 2) -> np.ndarray:
    """Integers 1..n_max, log-spaced with ``per_octave`` points per factor 2 (unique),
    always containing 1 and n_max: for n_max = 256, 1 2 3 4 6 8 11 16 23 32 45 64 91 128 181 256."""
    if int(n_max) < 1:
        raise ValueError(f"msd_max_collisions must be >= 1, got {n_max}")
    if int(per_octave) < 1:
        raise ValueError(f"per_octave must be >= 1, got {per_octave}")
    points = int(np.ceil(per_octave * np.log2(n_max))) + 1 if n_max > 1 else 1
    return np.unique(np.round(np.geomspace(1, int(n_max), points)).astype(np.int64))


def log_time_grid(t_min: float, t_max: float, per_decade: int = 10) -> np.ndarray:
    """Log-spaced times from t_min to t_max, ``per_decade`` points per factor 10 (at least
    2 points, both ends included), for ``msd_times``."""
    if not (np.isfinite(t_min) and t_min > 0):
        raise ValueError(f"t_min must be a positive finite time, got {t_min}")
    if not (np.isfinite(t_max) and t_max > t_min):
        raise ValueError(f"t_max must be a finite time > t_min={t_min}, got {t_max}")
    if isinstance(per_decade, bool) or int(per_decade) != per_decade or per_decade < 1:
        raise ValueError(f"per_decade must be an integer >= 1, got {per_decade!r}")
    return np.geomspace(t_min, t_max, log_time_points(t_min, t_max, per_decade))


def log_time_points(t_min: float, t_max: float, per_decade: int) -> int:
    """Number of points of :func:`log_time_grid` (without making the grid)."""
    return max(2, int(np.ceil(per_decade * np.log10(t_max / t_min) - 1e-9)) + 1)


def check_msd_times(times, unit: str) -> tuple:
    """``times`` as a tuple of floats if they are strictly increasing, positive and finite (a
    grid of ``msd_times``); otherwise ValueError naming msd_times and their ``unit``."""
    t = np.asarray(times, dtype=float)
    if (t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or t[0] <= 0
            or np.any(np.diff(t) <= 0)):
        raise ValueError(f"msd_times must be strictly increasing positive finite times "
                         f"({unit}); got {times!r}")
    return tuple(float(v) for v in t)


def msd_times_record(parameters: dict) -> dict:
    """A simulator's parameters as recorded (``to_dict``): ``msd_times`` as a list, or left
    out when None, so that a run without the time run records what it did before."""
    if parameters["msd_times"] is None:
        del parameters["msd_times"]
    else:
        parameters["msd_times"] = list(parameters["msd_times"])
    return parameters


def equilibration_collisions(mass_ratio: float) -> float:
    """Default tracer transient, in collisions per tracer: 10 max(1, m0/m).

    A heavy tracer's velocity decorrelates in ~m0/m collisions (and T0/T follows), so
    its first collisions after a start still remember it; both simulators drop (DSMC) or
    discard (EDMD, rounded up) this many before counting.
    """
    return float(10.0 * max(1.0, float(mass_ratio)))


def default_bins() -> np.ndarray:
    """Default histogram edges for free paths and free times: 1e-6..1e6, 20 per decade.

    Wide enough to be unit-free in practice; pass your own edges for plots.
    """
    return np.logspace(-6.0, 6.0, 12 * 20 + 1)


def _check_edges(name, edges):
    e = np.ascontiguousarray(edges, dtype=np.float64)
    if e.ndim != 1 or e.size < 2 or not np.all(np.isfinite(e)) or np.any(np.diff(e) <= 0):
        raise ValueError(f"{name} must be a 1-d array of >= 2 finite, strictly increasing "
                         f"edges, got {edges!r}")
    return e


class TracerAccumulator:
    """Streaming ⟨r1·rk⟩, c_k, free paths, MSD and velocity statistics of tracers.

    Parameters
    ----------
    n_tracers : int
        Tracer indices in the events are 0 .. n_tracers-1.
    max_lag : int, default 192
        K: lags k = 1..K of ⟨r1·rk⟩ (0.95**192 < 1e-4).
    msd_max_collisions : int, default 256
        Largest window N for the direct MSD ⟨R_N²⟩ measurement.
    msd_grid : array of int, optional
        Window sizes N (default :func:`log_collision_grid`: 2 per octave, 1..msd_max_collisions).
    discard : int, default 0
        E: the first E collisions of every tracer are not counted (equilibration).
    msd_times : array of float, optional
        Physical times since the time origin (:meth:`set_time_origin`), in the clock of
        the rows given to :meth:`accumulate_timed`, at which ⟨R²(t)⟩ and ⟨N(t)⟩ are
        measured (see :func:`log_time_grid`).  Default None: off.
    free_path_bins, free_time_bins : array of float, optional
        Histogram edges (default :func:`default_bins`).

    Results are properties computed from the summed counts; ``to_dict()``
    gives all of them JSON-ready.
    """

    def __init__(self, n_tracers: int, max_lag: int = 192, msd_max_collisions: int = 256, *,
                 msd_grid=None, discard: int = 0, msd_times=None,
                 free_path_bins=None, free_time_bins=None):
        n_tracers = _as_int("n_tracers", n_tracers, 1)
        max_lag = _as_int("max_lag", max_lag, 1)
        msd_max_collisions = _as_int("msd_max_collisions", msd_max_collisions, 1)
        discard = _as_int("discard", discard, 0)
        if msd_grid is None:
            grid = log_collision_grid(msd_max_collisions)
        else:
            grid = np.asarray(msd_grid)
            if (grid.ndim != 1 or grid.size == 0 or not np.issubdtype(grid.dtype, np.integer)
                    or np.any(grid < 1) or np.any(np.diff(grid) <= 0)
                    or grid[-1] > msd_max_collisions):
                raise ValueError(f"msd_grid must be strictly increasing integers in "
                                 f"[1, msd_max_collisions={msd_max_collisions}], got {msd_grid!r}")
            grid = np.ascontiguousarray(grid, dtype=np.int64)
        if msd_times is None:
            times = np.zeros(0, dtype=np.float64)
        else:
            times = np.array(check_msd_times(msd_times, "physical time since the origin"))
        self._opts = dict(
            n_tracers=n_tracers, max_lag=max_lag, msd_max_collisions=msd_max_collisions,
            discard=discard,
        )
        self._grids = dict(
            msd_grid=grid,
            time_grid=times,
            path_edges=_check_edges("free_path_bins",
                                    default_bins() if free_path_bins is None else free_path_bins),
            time_edges=_check_edges("free_time_bins",
                                    default_bins() if free_time_bins is None else free_time_bins),
        )
        self._base = None      # totals merged in from other accumulators / files
        self._live = True
        self._cache = None
        self._allocate()

    # ------------------------------------------------------------------ state
    def _allocate(self):
        g = self._grids
        self._layouts = [histograms.bins_layout(g[key]) for key in ("path_edges", "time_edges")]
        for name, (shape, dtype) in _state_shapes(self._opts["n_tracers"], self._opts["max_lag"],
                                                  self._opts["msd_max_collisions"],
                                                  g["msd_grid"].size, g["time_grid"].size,
                                                  g["path_edges"].size,
                                                  g["time_edges"].size).items():
            # the records (one 128-byte record per tracer with everything a row touches, see
            # _record) and the position buffers are aligned to 128 bytes
            aligned = name in ("_hot", "_ring")
            setattr(self, name, _aligned_zeros(shape, dtype) if aligned else np.zeros(shape, dtype))
        self._hot[:, R.H_LAST] = -np.inf
        self._hoti = self._hot.view(np.int64)
        self._latest[:] = -np.inf                # last time per tracer (the chunk check's copy)
        self._clock_last[:] = np.inf             # no timed row before the origin is set
        self._origin_set = False

    def _state_arrays(self):
        return [getattr(self, name) for name in _STATE_ARRAYS]

    @property
    def memory_bytes(self) -> int:
        """Bytes held by the per-tracer state: O(n_tracers x (K + N_max)), never O(events)."""
        if not self._live:
            return 0
        return int(sum(a.nbytes for a in self._state_arrays()))

    @staticmethod
    def memory_estimate(n_tracers: int, max_lag: int = 192, msd_max_collisions: int = 256, *,
                        msd_grid=None, msd_times=None, free_path_bins=None,
                        free_time_bins=None) -> int:
        """:attr:`memory_bytes` of a live accumulator with these options, without making one."""
        grid = log_collision_grid(msd_max_collisions) if msd_grid is None else msd_grid
        times = () if msd_times is None else msd_times
        path = default_bins() if free_path_bins is None else free_path_bins
        tbins = default_bins() if free_time_bins is None else free_time_bins
        shapes = _state_shapes(int(n_tracers), int(max_lag), int(msd_max_collisions),
                               len(grid), len(times), len(path), len(tbins))
        return int(sum(int(np.prod(shape)) * np.dtype(dtype).itemsize
                       for shape, dtype in shapes.values()))

    def reset(self):
        """Forget every event and merged sum; returns self."""
        self._base = None
        self._live = True
        self._cache = None
        self._allocate()
        return self

    # ------------------------------------------------------------- streaming
    def accumulate(self, events):
        """Fold one chunk of events into the sums; returns self.

        Rows of one tracer must come in time order (also across chunks); a
        malformed chunk raises ValueError and leaves the accumulator unchanged.
        """
        if not self._live:
            raise ValueError("this accumulator holds finished sums only (loaded, unpickled or "
                             "finish()ed): it cannot continue tracer sequences; merge it into "
                             "a live TracerAccumulator instead")
        ev = _as_events(events)
        n = len(ev)
        if n == 0:
            return self
        # the whole chunk is checked before any state changes (check_rows only advances the
        # per-tracer last times of _latest, undone here if a row is refused)
        bad = checks.check_rows(ev.tracer, ev.time, ev.position, ev.v_pre, ev.v_post, self._latest)
        if bad >= 0:
            seen = ev.tracer[:bad]
            self._latest[seen] = self._hot[seen, R.H_LAST]
            self._validate(ev)
            raise AssertionError("check_rows refused a chunk that validate_chunk accepts")
        g = self._grids
        fold.fold_rows(ev.tracer, ev.time, ev.position, ev.v_pre, ev.v_post, self._opts["discard"],
                    self._hot, self._hoti, self._ring, self._lag_sums,
                    g["msd_grid"], self._window_sums,
                    g["path_edges"], *self._layouts[0], self._path_hist,
                    g["time_edges"], *self._layouts[1], self._time_hist)
        self._cache = None
        return self

    # ------------------------------------------------------ MSD in time
    def set_time_origin(self, position, time=0.0):
        """Start ⟨R²(t)⟩ and ⟨N(t)⟩: every tracer's position (n_tracers, 3) at physical time
        ``time`` (a float, or one per tracer), between collisions; returns self.

        R(t) = r(time + t) - r(time) for the grid times t of ``msd_times``; N(t) counts the
        rows given to :meth:`accumulate_timed` in (time, time + t].  Once per accumulator.
        """
        self._check_timed("set_time_origin")
        if self._origin_set:
            raise ValueError("set_time_origin was called already: one origin per accumulator")
        pos, t = self._tracer_snapshot("set_time_origin", position, time)
        self._clock_origin[:] = t
        self._clock_origin_pos[:] = pos
        self._clock_last_pos[:] = pos
        self._clock_last[:] = 0.0
        self._origin_set = True
        self._cache = None
        return self

    def accumulate_timed(self, events, physical_time):
        """Fold collision rows into ⟨R²(t)⟩ and ⟨N(t)⟩ only; returns self.

        ``physical_time`` (n,): the physical time of every row, in the clock of the
        origin (the rows' own ``time`` may be another clock, e.g. DSMC's thermostat frame).
        Of the rows only tracer, position and this time are used; the collisional
        estimators do not see them (:meth:`accumulate` feeds those).  Rows of one tracer in
        time order, none before the origin; a malformed chunk raises ValueError and leaves
        the accumulator unchanged.
        """
        self._check_timed("accumulate_timed")
        if not self._origin_set:
            raise ValueError("accumulate_timed needs the time origin first (set_time_origin)")
        ev = _as_events(events)
        tphys = np.ascontiguousarray(physical_time, dtype=np.float64)
        if tphys.shape != (len(ev),):
            raise ValueError(f"physical_time must have shape ({len(ev)},), got {tphys.shape}")
        self._fold_waypoints(ev.tracer, tphys, ev.position, True)
        return self

    def observe_positions(self, position, time):
        """Every tracer's position (n_tracers, 3) at physical time ``time`` (between
        collisions, after every row given so far): samples the grid times up to ``time``
        (the end of a run: no grid time it reached is left out); returns self."""
        self._check_timed("observe_positions")
        if not self._origin_set:
            raise ValueError("observe_positions needs the time origin first (set_time_origin)")
        pos, t = self._tracer_snapshot("observe_positions", position, time)
        self._fold_waypoints(np.arange(self._opts["n_tracers"], dtype=np.int64),
                             np.ascontiguousarray(np.broadcast_to(t, (pos.shape[0],))), pos,
                             False)
        return self

    def _check_timed(self, what):
        if not self._live:
            raise ValueError(f"{what}: this accumulator holds finished sums only")
        if self._grids["time_grid"].size == 0:
            raise ValueError(f"{what}: no time grid (make the accumulator with msd_times=)")

    def _tracer_snapshot(self, what, position, time):
        nt = self._opts["n_tracers"]
        pos = np.ascontiguousarray(position, dtype=np.float64)
        if pos.shape != (nt, 3) or not np.all(np.isfinite(pos)):
            raise ValueError(f"{what}: position must be finite, of shape ({nt}, 3); got shape "
                             f"{pos.shape}")
        t = np.asarray(time, dtype=np.float64)
        if t.shape not in ((), (nt,)) or not np.all(np.isfinite(t)):
            raise ValueError(f"{what}: time must be a finite float or {nt} of them")
        return pos, t

    def _fold_waypoints(self, tracer, tphys, position, collision):
        row, code = clock.check_waypoints(tracer, tphys, position, self._opts["n_tracers"],
                                          self._clock_origin, self._clock_last)
        if row != clock.OK:
            k = int(tracer[row])
            why = {1: f"tracer index {k} out of range [0, {self._opts['n_tracers']})",
                   2: f"physical time is not finite ({tphys[row]})",
                   3: f"position is not finite ({position[row]})",
                   4: (f"physical time {tphys[row]} is before the origin or the previous row "
                       f"of tracer {k}")}[code]
            raise ValueError(f"invalid timed rows, row {row}: {why}")
        clock.fold_waypoints(tracer, tphys, position, collision, self._clock_origin,
                             self._clock_origin_pos, self._clock_last, self._clock_last_pos,
                             self._clock_n, self._clock_next, self._grids["time_grid"],
                             self._time_r2, self._time_n)
        self._cache = None

    def _validate(self, ev):
        code, row = checks.validate_chunk(ev.tracer, ev.time, ev.position, ev.v_pre, ev.v_post,
                                     self._opts["n_tracers"], self._latest)
        if code != checks.OK:
            raise ValueError(self._describe_error(code, int(row), ev))

    def compute(self, events):
        """reset() then accumulate(events); ``events`` may be one chunk or an iterable of chunks."""
        self.reset()
        if isinstance(events, CollisionEvents) or hasattr(events, "tracer"):
            return self.accumulate(events)
        for chunk in events:
            self.accumulate(chunk)
        return self

    def _describe_error(self, code, row, ev):
        t = int(ev.tracer[row])
        field = {checks.E_TRACER_RANGE: ev.tracer, checks.E_TIME_NAN: ev.time,
                 checks.E_TIME_ORDER: ev.time, checks.E_POSITION_NAN: ev.position,
                 checks.E_VPRE_NAN: ev.v_pre, checks.E_VPRE_ZERO: ev.v_pre,
                 checks.E_VPOST_NAN: ev.v_post, checks.E_VPOST_ZERO: ev.v_post}[code]
        previous = None
        if code == checks.E_TIME_ORDER:
            earlier = np.flatnonzero(ev.tracer[:row] == t)
            previous = ev.time[earlier[-1]] if earlier.size else self._latest[t]
        msg = _ERRORS[code].format(value=field[row], tracer=t, previous=previous,
                                   n_tracers=self._opts["n_tracers"])
        return f"invalid collision events, chunk row {row} (tracer {t}): {msg}"

    # ------------------------------------------------------------ combining
    def _compatible(self, other):
        a, b = self._opts, other._opts
        for key in ("max_lag", "discard"):
            if a[key] != b[key]:
                raise ValueError(f"cannot merge accumulators with different {key}: "
                                 f"{a[key]} and {b[key]}")
        for key, name in (("msd_grid", "msd_grid"), ("time_grid", "msd_times"),
                          ("path_edges", "free_path_bins"), ("time_edges", "free_time_bins")):
            if not np.array_equal(self._grids[key], other._grids[key]):
                raise ValueError(f"cannot merge accumulators with different {name}")

    def merge(self, other: "TracerAccumulator"):
        """Add the finished sums of an independent accumulator (same options); returns self.

        Exact: every result is a function of sums and counts, and sums add.
        ``other`` may have a different n_tracers (its tracers are other tracers).
        """
        if not isinstance(other, TracerAccumulator):
            raise ValueError(f"can only merge a TracerAccumulator, got {type(other).__name__}")
        self._compatible(other)
        t = other.totals()
        self._base = t if self._base is None else est.add_totals(self._base, t)
        self._cache = None
        return self

    def finish(self):
        """Drop the per-tracer ring buffers, keep the sums (small, picklable); returns self."""
        if self._live:
            self._base = self.totals()
            self._live = False
            for name in list(vars(self)):
                if isinstance(getattr(self, name), np.ndarray):
                    setattr(self, name, None)
                self._cache = None
        return self

    def __getstate__(self):
        # Only the sums travel between processes (replica results), not O(tracers x K) rings.
        return {"opts": self._opts, "grids": self._grids, "totals": self.totals()}

    def __setstate__(self, state):
        self._opts = state["opts"]
        self._grids = state["grids"]
        self._base = state["totals"]
        self._live = False
        self._cache = None

    # ---------------------------------------------------------------- sums
    def _reduce(self, sel=None):
        """Totals of the live per-tracer state over the tracers ``sel`` (index array)."""
        if sel is None:
            sel = np.arange(self._opts["n_tracers"])
        sel = np.ascontiguousarray(sel, dtype=np.int64)
        discard = self._opts["discard"]
        lag_sums, window_sums = pairs.reduce_pair_sums(sel, self._hoti, discard, self._ring,
                                                   self._lag_sums, self._grids["msd_grid"],
                                                   self._window_sums)
        seen = self._hoti[sel, R.H_SEEN]
        counted = np.maximum(seen - discard, 0)
        nd = np.maximum(counted - 1, 0)
        kmax = self._opts["max_lag"]
        grid = self._grids["msd_grid"]
        gt = self._grids["time_grid"].size
        if gt:
            passed = self._clock_next[sel][:, None] > np.arange(gt)[None, :]
            n_t = self._time_n[sel]
        else:
            passed = np.zeros((sel.size, 0), dtype=bool)
            n_t = np.zeros((sel.size, 0), dtype=np.int64)
        return dict(
            tracers=np.int64(np.count_nonzero(counted)),
            n_collisions=np.int64(counted.sum()),
            n_free_paths=np.int64(nd.sum()),
            n_discarded=np.int64(np.minimum(seen, discard).sum()),
            lag_sums=lag_sums,
            pair_counts=_tail_counts(nd, np.arange(1, kmax + 1) - 1),
            window_sums=window_sums,
            window_counts=_tail_counts(counted, grid),
            sums=np.ascontiguousarray(self._hot[sel, R.H_SUMS:R.H_SUMS + R.N_SUMS]).sum(axis=0),
            path_hist=self._path_hist.copy(),
            time_hist=self._time_hist.copy(),
            time_r2=self._time_r2[sel].sum(axis=0) if gt else np.zeros(0),
            time_n=n_t.sum(axis=0),
            time_n2=(n_t * n_t).sum(axis=0),
            time_counts=passed.sum(axis=0).astype(np.int64),
            **self._grids,
        )

    def totals(self) -> dict:
        """All sums and sample counts (plus the grids they live on): what merges add."""
        if self._cache is None:
            if self._live:
                t = self._reduce()
                self._cache = t if self._base is None else est.add_totals(t, self._base)
            else:
                self._cache = self._base
        return self._cache

    def estimate(self, name: str):
        """One estimate by name (see analysis.estimators.ESTIMATORS)."""
        return est.evaluate(name, self.totals())

    def batch_estimate(self, name: str, n_batches: int = 10):
        """QUICK LOOK ONLY: (value, SE) with the SE from a jackknife over groups of tracers.

        "Batch means" inside one run: tracers are split into ``n_batches`` groups
        (index mod n_batches) treated as independent.  Ignores correlations between
        tracers through the shared gas; independent replicas (ReplicaEnsemble) are
        the honest error bar.  Needs the live per-tracer state (no merged sums).
        """
        n_batches = _as_int("n_batches", n_batches, 2)
        if not self._live or self._base is not None:
            raise ValueError("batch_estimate needs a live accumulator without merged sums")
        idx = np.arange(self._opts["n_tracers"])
        parts = [self._reduce(idx[idx % n_batches == b]) for b in range(n_batches)]
        # the histograms are global, not per tracer: give them to one part only
        for p in parts[1:]:
            p["path_hist"] = np.zeros_like(p["path_hist"])
            p["time_hist"] = np.zeros_like(p["time_hist"])
        return est.jackknife(name, parts)

    # ------------------------------------------------------------ results
    @property
    def options(self) -> dict:
        return dict(self._opts, msd_grid=self._grids["msd_grid"].tolist(),
                    msd_times=self._grids["time_grid"].tolist() or None)

    n_tracers = property(lambda self: self._opts["n_tracers"], doc="tracer slots")
    max_lag = property(lambda self: self._opts["max_lag"], doc="K")
    discard = property(lambda self: self._opts["discard"], doc="E")
    msd_grid = property(lambda self: self._grids["msd_grid"].copy(), doc="window sizes N")
    msd_times = property(lambda self: self._grids["time_grid"].copy(), doc="time grid")
    free_path_bins = property(lambda self: self._grids["path_edges"].copy())
    free_time_bins = property(lambda self: self._grids["time_edges"].copy())

    @property
    def n_collisions(self) -> int:
        """Counted collisions (sample size of the velocity statistics)."""
        return int(self.totals()["n_collisions"])

    @property
    def n_free_paths(self) -> int:
        """Counted displacements r_i."""
        return int(self.totals()["n_free_paths"])

    @property
    def n_discarded(self) -> int:
        return int(self.totals()["n_discarded"])

    @property
    def tracers_with_collisions(self) -> int:
        return int(self.totals()["tracers"])

    @property
    def pair_counts(self) -> np.ndarray:
        """Number of pairs (r_i, r_{i+k-1}) behind each lag k."""
        return self.totals()["pair_counts"].copy()

    dot_products = property(lambda self: self.estimate("dot_products"), doc="<r1.rk>, k=1..K")
    c = property(lambda self: self.estimate("c"), doc="c_k, k=1..K (Eq. ckDef); c[0] = 1")
    ratios = property(lambda self: self.estimate("ratios"), doc="c_{k+1}/c_k, k=1..K-1")
    mean_free_path = property(lambda self: self.estimate("mean_free_path"), doc="<r>")
    mean_square_free_path = property(lambda self: self.estimate("mean_square_free_path"),
                                     doc="<r^2>")
    kappa = property(lambda self: self.estimate("kappa"), doc="<r^2>/(2<r>^2)")
    msd_per_collision = property(lambda self: self.estimate("msd_per_collision"),
                                 doc="sum_{k=1}^K c_k (Eq. ell2redSer); see series_converged")
    series_tail = property(lambda self: self.estimate("series_tail"), doc="c_K, the last term")
    series_remainder = property(lambda self: self.estimate("series_remainder"),
                                doc="sum_{k>K} c_k left out of msd_per_collision (estimate)")

    @property
    def series_converged(self) -> bool:
        """False if msd_per_collision misses a significant remainder (raise max_lag); quick
        look without error bars (ReplicaEnsemble's ``msd_per_collision_converged`` has them)."""
        return est.series_converged(self.series_tail, None, self.series_remainder,
                                    self.msd_per_collision, None)
    msd_series = property(lambda self: self.estimate("msd_series"),
                          doc="finite-N MSD per collision from the c_k on msd_grid")
    mean_free_time = property(lambda self: self.estimate("mean_free_time"))
    mean_cos_theta = property(lambda self: self.estimate("mean_cos_theta"), doc="<cos theta12>")
    mean_persistence_ratio = property(lambda self: self.estimate("mean_persistence_ratio"),
                                      doc="<(v2/v1) cos theta12> (Eq. omega)")
    velocity_ratio = property(lambda self: self.estimate("velocity_ratio"), doc="<v1/v2>")
    mean_velocity_ratio = property(lambda self: self.estimate("mean_velocity_ratio"),
                                   doc="<v1>/<v2>")
    perseverance = property(lambda self: self.estimate("perseverance"),
                            doc="measured <v1/v2><omega> (Eq. OmegaDef)")

    @property
    def msd_window(self):
        """(N_grid, <R_N^2>/(N<r^2>)) measured directly on windows of N collisions."""
        return self.msd_grid, self.estimate("msd_window")

    @property
    def msd_window_counts(self) -> np.ndarray:
        return self.totals()["window_counts"].copy()

    @property
    def msd_time(self):
        """(t_grid, <R^2(t)>, <N(t)>, samples): R(t) = r(t) - r(0) from the time origin.

        The position at grid time t is interpolated linearly in physical time between the
        tracer's waypoints around t (origin, collisions, observed positions): exact, since
        a flight is straight at constant velocity in physical time.  ``samples``: tracers
        whose waypoints have passed t (all of them after an :meth:`observe_positions` at
        or beyond t).
        """
        T = self.totals()
        return (self.msd_times, self.estimate("msd_time"), self.estimate("collisions_time"),
                T["time_counts"].copy())

    @property
    def free_path_distribution(self):
        """(bin edges, pdf estimate) of the free path |r_i|."""
        return self.free_path_bins, self.estimate("free_path_density")

    @property
    def free_time_distribution(self):
        """(bin edges, pdf estimate) of the free time tau_i."""
        return self.free_time_bins, self.estimate("free_time_density")

    def to_dict(self) -> dict:
        """Every result, JSON-ready (lists, NaN -> None)."""
        T = self.totals()
        t_grid, r2t, nt, ct = self.msd_time
        out = dict(
            options=self.options,
            n_collisions=self.n_collisions, n_free_paths=self.n_free_paths,
            n_discarded=self.n_discarded, tracers_with_collisions=self.tracers_with_collisions,
            dot_products=self.dot_products, pair_counts=T["pair_counts"],
            c=self.c, ratios=self.ratios,
            mean_free_path=self.mean_free_path, mean_square_free_path=self.mean_square_free_path,
            kappa=self.kappa, msd_per_collision=self.msd_per_collision,
            series_tail=self.series_tail, series_remainder=self.series_remainder,
            series_converged=self.series_converged,
            msd_grid=self.msd_grid, msd_window=self.estimate("msd_window"),
            msd_window_counts=T["window_counts"], msd_series=self.msd_series,
            mean_free_time=self.mean_free_time,
            mean_square_free_time=self.estimate("mean_square_free_time"),
            mean_cos_theta=self.mean_cos_theta,
            mean_persistence_ratio=self.mean_persistence_ratio,
            velocity_ratio=self.velocity_ratio, mean_velocity_ratio=self.mean_velocity_ratio,
            perseverance=self.perseverance,
            mean_square_speed_pre=self.estimate("mean_square_speed_pre"),
            mean_square_speed_post=self.estimate("mean_square_speed_post"),
            msd_time_grid=t_grid, msd_time=r2t, collisions_time=nt,
            collisions_time_variance=self.estimate("collisions_time_variance"),
            msd_time_counts=ct,
            free_path_bins=self.free_path_bins, free_path_hist=T["path_hist"],
            free_time_bins=self.free_time_bins, free_time_hist=T["time_hist"],
        )
        return jsonable(out)

    # ---------------------------------------------------------------- HDF5
    def save(self, group):
        """Write options and sums into an h5py group (loadable with :meth:`load`)."""
        group.attrs["format"] = FORMAT
        group.attrs["format_version"] = FORMAT_VERSION
        group.attrs["options"] = json.dumps(self._opts)
        for key, value in self.totals().items():
            if key in group:
                del group[key]
            group.create_dataset(key, data=np.asarray(value))
        return group

    @classmethod
    def load(cls, group) -> "TracerAccumulator":
        """A finished accumulator (sums only) from a group written by :meth:`save`."""
        if group.attrs.get("format") != FORMAT:
            raise ValueError(f"HDF5 group {getattr(group, 'name', group)!r} holds no "
                             f"{FORMAT} data (format attribute missing)")
        opts = json.loads(group.attrs["options"])
        totals = {}
        for key in group:
            v = group[key][()]
            totals[key] = v if isinstance(v, np.ndarray) and v.ndim else np.asarray(v)[()]
        self = cls.__new__(cls)
        self.__setstate__({"opts": opts,
                           "grids": {k: np.asarray(totals[k]) for k in est.GRID_KEYS},
                           "totals": totals})
        return self

    def __repr__(self):
        state = "live" if self._live else "finished"
        return (f"TracerAccumulator(n_tracers={self.n_tracers}, max_lag={self.max_lag}, "
                f"discard={self.discard}, {state}, n_collisions={self.n_collisions})")


def _state_shapes(nt, k, n_max, g, gt, n_path_edges, n_time_edges) -> dict:
    """(shape, dtype) of every array of a live accumulator's state, by attribute name."""
    cap = max(k, n_max) + pairs.SUPERBLOCK
    nc = nt if gt else 0
    f8, i8 = np.float64, np.int64
    return {"_hot": ((nt, R.H_COLUMNS), f8), "_latest": ((nt,), f8),
            "_ring": ((nt, cap, 3), f8),
            "_lag_sums": ((nt, k), f8), "_window_sums": ((nt, g), f8),
            "_path_hist": ((n_path_edges + 1,), i8), "_time_hist": ((n_time_edges + 1,), i8),
            # the MSD in time (no per-tracer state when the grid is empty)
            "_clock_origin": ((nc,), f8), "_clock_origin_pos": ((nc, 3), f8),
            "_clock_last": ((nc,), f8), "_clock_last_pos": ((nc, 3), f8),
            "_clock_n": ((nc,), i8), "_clock_next": ((nc,), i8),
            "_time_r2": ((nc, gt), f8), "_time_n": ((nc, gt), i8)}


_STATE_ARRAYS = tuple(_state_shapes(1, 1, 1, 1, 1, 2, 2))


def _aligned_zeros(shape, dtype=np.float64, align=128):
    """Zeros whose first element (and, for rows of 128 bytes, every row) is 128-byte aligned."""
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    raw = np.zeros(size + align, np.uint8)
    skip = -raw.ctypes.data % align
    return raw[skip:skip + size].view(dtype).reshape(shape)


def _tail_counts(n, m):
    """sum over tracers of max(0, n_t - m) for each m (vectorised, exact integers)."""
    n = np.asarray(n, dtype=np.int64)
    m = np.asarray(m, dtype=np.int64)
    ns = np.sort(n)
    csum = np.concatenate(([0], np.cumsum(ns)))
    first = np.searchsorted(ns, m, side="right")  # tracers with n_t > m
    return (csum[-1] - csum[first]) - m * (ns.size - first)


def _as_int(name, value, lo):
    if isinstance(value, (bool, np.bool_)) or int(value) != value:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    value = int(value)
    if value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value}")
    return value


def _as_events(events) -> CollisionEvents:
    if not isinstance(events, CollisionEvents):
        try:
            events = CollisionEvents(events.tracer, events.time, events.position,
                                     events.v_pre, events.v_post)
        except AttributeError:
            raise ValueError(f"expected CollisionEvents (tracer, time, position, v_pre, v_post), "
                             f"got {type(events).__name__}") from None
    if not np.issubdtype(np.asarray(events.tracer).dtype, np.integer):
        raise ValueError(f"tracer must be an integer array, got dtype "
                         f"{np.asarray(events.tracer).dtype}")
    for name in ("time", "position", "v_pre", "v_post"):
        dt = np.asarray(getattr(events, name)).dtype
        if not (np.issubdtype(dt, np.floating) or np.issubdtype(dt, np.integer)):
            raise ValueError(f"{name} must be a real numeric array, got dtype {dt}")
    return events.as_contiguous()
