"""Event-driven MD of inelastic hard spheres in the homogeneous cooling state (public layer).

Units: gas diameter sigma = 1, gas mass m = 1, the initial temperature T = 1
(Maxwellian start), so MD time is in units of sigma sqrt(m/T_ref).  Velocities
are rescaled to T ~ T_ref whenever the kinetic energy has fallen below
``rescale_fraction`` of its reference value; the physical HCS time advances
by Lambda * dt_md, Lambda the product of the rescaling factors (NOTES.md).

System: a periodic cubic box of side L = (N_gas/n)^(1/3) (n = ``density`` is
the gas number density) holding N_gas gas spheres and n_t tracers (the first
n_t particle indices).  Gas-gas collisions have restitution alpha,
tracer-gas collisions alpha0, tracer-tracer pairs do not interact (tracer
limit, NOTES.md).  If the tracer equals a gas particle (m0 = m, sigma0 =
sigma, alpha0 = alpha) all N particles are gas and every one is a tracer.

Collision rule (paper Eq. a1 for the tracer; both partners in general):
v_i' = v_i - (m_j/(m_i+m_j)) (1+alpha_ij) (g.n) n,  g = v_i - v_j, n the unit
vector from j to i at contact.
"""

from __future__ import annotations

import math
import time as _time
import warnings
from dataclasses import asdict, dataclass

import numpy as np

from analysis import CollisionEvents, ReplicaResult, TracerAccumulator, equilibration_collisions

from . import _kernels as K

__all__ = [
    "EDMDParameters", "EDMDState", "EDMDSimulation", "simulate", "expected_collisions",
    "compile_kernels",
    "default_cell_size", "box_length", "carnahan_starling_chi", "ClusteringWarning",
    "InelasticCollapseError", "OverlapError",
]

SQRT_PI = math.sqrt(math.pi)

#: Target mean number of particles per cell of the default cell-size rule
#: (measured optimum, see docs/edmd.md and benchmarks/bench_edmd.py).
CELL_OCCUPANCY = 0.25

#: Thresholds of the clustering diagnostic (recorded; a warning when exceeded).
SHEAR_THRESHOLD = 4.0       # |u_k| sqrt(N m / T): 1 on average for a homogeneous gas
OCCUPANCY_THRESHOLD = 1.5   # variance/mean of coarse-cell counts: <= 1 for a homogeneous gas,
                            # raised to 6 sampling SDs, 1 + 6 sqrt(2/(cells-1)), on coarse grids

UNITS = {"length": "sigma (gas diameter)", "mass": "m (gas mass)",
         "time": "MD time, sigma sqrt(m/T_ref), T_ref = initial temperature",
         "velocity": "sqrt(T_ref/m) (rescaled MD velocities)",
         "physical_time": "HCS time in the units of the start (sigma sqrt(m/T_ref))",
         "temperature": "T_ref"}


class ClusteringWarning(UserWarning):
    """The HCS is becoming inhomogeneous (shear mode or density clusters growing)."""


class InelasticCollapseError(RuntimeError):
    """Many collisions of the same particles in vanishing time."""


class OverlapError(RuntimeError):
    """Two spheres overlap: the event-driven integration has lost a collision."""


def carnahan_starling_chi(packing_fraction):
    """Pair correlation at contact chi = (1 - phi/2)/(1 - phi)^3 (Carnahan-Starling)."""
    phi = np.asarray(packing_fraction, dtype=float)
    return (1.0 - 0.5 * phi) / (1.0 - phi) ** 3


def box_length(gas_particles: int, density: float) -> float:
    """L = (N_gas / n)^(1/3)."""
    return (gas_particles / density) ** (1.0 / 3.0)


def default_cell_size(total_density: float, contact: float, length: float,
                      occupancy: float = CELL_OCCUPANCY) -> float:
    """Cell edge w: about ``occupancy`` particles per cell, never below the contact distance.

    In a dilute gas cells of size sigma are nearly empty and a free path of
    ~1/(sqrt2 pi n) crosses dozens of them, so the event count is dominated by
    crossings; cells holding ~1/4 particle balance crossings against pair tests
    at every density (cost model and measurement, docs/edmd.md).
    w = L/M with M >= 3 an integer.
    """
    w = max(contact, (occupancy / total_density) ** (1.0 / 3.0))
    m = max(3, int(length / w))
    return length / m


@dataclass(frozen=True)
class EDMDParameters:
    """Validated parameters of one EDMD run (a replica).

    alpha, alpha0 : restitution gas-gas and tracer-gas, in (0, 1]
    mass_ratio, size_ratio : m0/m and sigma0/sigma (> 0)
    particles : total number of spheres N (gas + tracers)
    density : gas number density n sigma^3
    tracer_fraction : x; n_t = round(x N) >= 1 tracers (ignored when the tracer
        equals a gas particle: then every particle is a tracer)
    tracer_collisions : requested tracer-gas collisions per replica; each tracer
        records exactly Q = tracer_collisions // n_tracers of them
        (:attr:`collisions_per_tracer`), Q n_t in all (:attr:`counted_collisions`),
        after dropping its first E (:attr:`tracer_discard`)
    transient : collisions per particle run (and discarded) before counting
    sample_interval : collisions per particle between diagnostic samples
    cell_size : cell edge in sigma (None: :func:`default_cell_size`, ~1/4 particle per cell)
    rescale_fraction : rescale velocities when the kinetic energy falls below
        this fraction of the reference (0 < f < 1)
    tc : TC-model duration t_c in units of the mean free time at T_ref (0: off)
    allow_unstable : run even if L exceeds the shear-instability size L_c
    max_lag, msd_max_collisions : analysis options (TracerAccumulator)
    collapse_collisions : a particle with more consecutive collisions than
        this, each less than ``collapse_time`` (mean free times at T_ref) after
        the previous one, signals inelastic collapse
    overlap_check_interval : samples between full overlap checks
    """

    alpha: float
    alpha0: float
    mass_ratio: float = 1.0
    size_ratio: float = 1.0
    particles: int = 4000
    density: float = 0.01
    tracer_fraction: float = 0.01
    tracer_collisions: int = 100_000
    transient: float = 10.0
    sample_interval: float = 1.0
    cell_size: float | None = None
    rescale_fraction: float = 0.5
    tc: float = 0.0
    allow_unstable: bool = False
    max_lag: int = 16
    msd_max_collisions: int = 64
    collapse_collisions: int = 1000
    collapse_time: float = 1e-6
    overlap_check_interval: int = 10

    def __post_init__(self):
        import theory

        theory.check_point(self.alpha, self.alpha0, self.mass_ratio, self.size_ratio)
        _check_int("particles", self.particles, 2)
        if not (isinstance(self.density, (int, float)) and 0 < self.density):
            raise ValueError(f"density must be > 0 (gas number density n sigma^3), got {self.density!r}")
        phi = self.packing_fraction
        if phi > 0.3:
            gas, tracers = self._sphere_volumes()
            share = tracers / (gas + tracers)
            fix = ("a lower --density" if share < 0.5 else
                   f"a smaller --tracer-fraction or --size-ratio (the tracers fill {100 * share:.0f} % "
                   "of that volume), or a lower --density")
            raise ValueError(f"density={self.density} gives a packing fraction {phi:.3f} > 0.3: random "
                             f"sequential insertion cannot start such a dense gas; use {fix}")
        if not (0 < self.tracer_fraction <= 1):
            raise ValueError(f"tracer_fraction must be in (0, 1], got {self.tracer_fraction!r}")
        if not self.equal_tracer and self.n_tracers >= self.particles:
            raise ValueError(f"tracer_fraction={self.tracer_fraction} leaves no gas particles; "
                             "use a small fraction (tracer limit)")
        _check_int("tracer_collisions", self.tracer_collisions, 1)
        for name in ("transient", "tc"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (self.sample_interval > 0):
            raise ValueError(f"sample_interval must be > 0 collisions per particle, got {self.sample_interval!r}")
        if not (0 < self.rescale_fraction < 1):
            raise ValueError(f"rescale_fraction must be in (0, 1), got {self.rescale_fraction!r}")
        _check_int("max_lag", self.max_lag, 1)
        _check_int("msd_max_collisions", self.msd_max_collisions, 1)
        _check_int("collapse_collisions", self.collapse_collisions, 2)
        _check_int("overlap_check_interval", self.overlap_check_interval, 1)
        if not self.collapse_time > 0:
            raise ValueError(f"collapse_time must be > 0, got {self.collapse_time!r}")
        if self.cell_size is not None and not self.cell_size >= self.contact_distance:
            raise ValueError(f"cell_size={self.cell_size} must be >= the largest contact distance "
                             f"{self.contact_distance} (sigma units)")
        if self.cell_size is not None and self.box_length / self.cell_size < 3:
            raise ValueError(f"cell_size={self.cell_size} leaves fewer than 3 cells across the box "
                             f"(L = {self.box_length:.3f}); use more particles or smaller cells")
        if self.box_length < 3 * self.contact_distance:
            raise ValueError(f"the box (L = {self.box_length:.3f} sigma) must hold at least 3 cells "
                             f"of the contact distance {self.contact_distance}: use more --particles")
        lc = self.critical_length
        if self.box_length > lc and not self.allow_unstable:
            nmax = self.gas_particles * (lc / self.box_length) ** 3
            raise ValueError(
                f"box length L = {self.box_length:.1f} sigma exceeds the critical size "
                f"L_c = {lc:.1f} sigma of the shear instability at alpha={self.alpha} "
                f"(L_c/l = {lc / self.mean_free_path:.2f}); the HCS would develop vortices and "
                f"clusters. Use fewer particles (N_gas < {int(nmax)} at this density), a lower "
                f"density, or --allow-unstable")

    # ------------------------------------------------------------ derived
    @property
    def equal_tracer(self) -> bool:
        """The tracer is a gas particle: every particle serves as a tracer."""
        return self.mass_ratio == 1 and self.size_ratio == 1 and self.alpha0 == self.alpha

    @property
    def n_tracers(self) -> int:
        if self.equal_tracer:
            return int(self.particles)
        return max(1, int(round(self.tracer_fraction * self.particles)))

    @property
    def collisions_per_tracer(self) -> int:
        """Q: counted collisions of every tracer (sequences selected by count, unbiased)."""
        return int(self.tracer_collisions) // self.n_tracers

    @property
    def counted_collisions(self) -> int:
        """Q n_t, the counted tracer collisions of a replica."""
        return self.collisions_per_tracer * self.n_tracers

    @property
    def tracer_discard(self) -> int:
        """E: collisions of every tracer dropped before its Q counted ones, 10 max(1, m0/m).

        Counting starts at a common time, with every tracer in mid-flight: its first
        pre-collision velocity is sampled at a random time, not at a collision, and the
        velocity's memory carries that bias over the next few collisions (longer for a
        heavy tracer).  Dropping E collisions makes every counted sequence start after a
        collision, equilibrated by count as in DSMC (its tracer transient, the same rule:
        :func:`analysis.equilibration_collisions`).
        """
        return int(math.ceil(equilibration_collisions(self.mass_ratio)))

    @property
    def emitted_rows(self) -> int:
        """(E + Q) n_t: the tracer-event rows of a replica, E per tracer dropped, Q counted."""
        return (self.tracer_discard + self.collisions_per_tracer) * self.n_tracers

    @property
    def gas_particles(self) -> int:
        return int(self.particles) if self.equal_tracer else int(self.particles) - self.n_tracers

    @property
    def box_length(self) -> float:
        return box_length(self.gas_particles, self.density)

    @property
    def contact_distance(self) -> float:
        """Largest contact distance of interacting pairs (tracer-tracer pairs do not interact)."""
        return max(1.0, 0.5 * (1.0 + self.size_ratio))

    @property
    def packing_fraction(self) -> float:
        gas, tracers = self._sphere_volumes()
        return math.pi / 6.0 * (gas + tracers) / self.box_length ** 3 if self.box_length > 0 else 0.0

    def _sphere_volumes(self):
        """(gas, distinct tracers): the sum of sigma^3 over each kind of sphere."""
        n_t = 0 if self.equal_tracer else self.n_tracers
        return float(self.particles - n_t), n_t * self.size_ratio ** 3

    @property
    def mean_free_path(self) -> float:
        """Maxwell mean free path of the gas, l = 1/(sqrt2 pi n sigma^2) (Eq. eleM, chi = 1)."""
        return 1.0 / (math.sqrt(2.0) * math.pi * self.density)

    @property
    def critical_length(self) -> float:
        """L_c of the shear instability in sigma (theory.critical_length times l)."""
        import theory

        return float(theory.critical_length(self.alpha)) * self.mean_free_path

    @property
    def mean_free_time(self) -> float:
        """Maxwellian mean free time of the gas at T_ref: 1/(4 sqrt(pi) n sigma^2 sqrt(T/m))."""
        return 1.0 / (4.0 * SQRT_PI * self.density)

    def resolved_cell_size(self) -> float:
        L = self.box_length
        if self.cell_size is not None:
            return L / int(L / self.cell_size)
        return default_cell_size(self.particles / L ** 3, self.contact_distance, L)

    def to_dict(self) -> dict:
        return asdict(self)


def _check_int(name, value, lo):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")


def _aligned(shape, dtype):
    """A zeroed C array whose rows start on 64-byte boundaries (one cache line per row)."""
    nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
    buf = np.zeros(nbytes + 64, np.uint8)
    off = (-buf.ctypes.data) % 64
    return buf[off:off + nbytes].view(dtype).reshape(shape)


@dataclass
class EDMDState:
    """All arrays of a running simulation (what the Numba kernels act on).

    Per particle, in the rows the event loop reads (``_kernels``): ``P`` (N, 8)
    float64, one cache line: position at the particle's own time (in [0, L)),
    that time ``tloc``, velocity, radius (views: :attr:`pos`, :attr:`tloc`,
    :attr:`vel`; the radius column is a copy of ``rad``); ``IE`` (N, 16) int32, one
    cache line, read by the particle's own events: pending event (type, partner or
    face, partner count), the stored best collision and the cell (cx, cy, cz,
    linear index; view :attr:`cell`); ``TE``: event and stored-best times, a float64
    (N, 8) view of the IE rows (columns ``T_EV``, ``T_BEST`` = IE's first 16 bytes).  Compact per-particle arrays for what other particles' events read:
    ``count`` (collisions, invalidates events predicted with a partner), the doubly
    linked cell lists ``head`` (M^3) / ``nxt`` / ``prv``, and the queue links ``QI``
    (N, 4: place, next, previous, heap position).  Calendar
    queue: bucket heap ``sh_id``/``sh_key``, ring and overflow list heads
    ``bhead``, scalars ``qs``.  Also ``img`` (N,3) int64 box crossings (unwrapped =
    pos + L img); ``mass``, ``rad`` (radius = sigma_i/2); ``kind`` int8 (0 gas,
    1 distinct tracer); ``tracer_id`` (analysis index or -1); ``t_last`` (time
    of the last collision, TC model and collapse watch) and ``fast`` (run length
    of fast collisions); ``tracer_rows`` (n_tracers,) event rows each tracer has
    emitted since :meth:`EDMDSimulation.start_counting`.  ``g`` and
    ``counters`` hold the scalars (``_kernels.G_*``, ``_kernels.C_*``).
    """

    L: float
    m: int
    w: float
    P: np.ndarray
    img: np.ndarray
    mass: np.ndarray
    rad: np.ndarray
    kind: np.ndarray
    tracer_id: np.ndarray
    IE: np.ndarray
    TE: np.ndarray
    count: np.ndarray
    head: np.ndarray
    nxt: np.ndarray
    prv: np.ndarray
    QI: np.ndarray
    sh_id: np.ndarray
    sh_key: np.ndarray
    bhead: np.ndarray
    qs: np.ndarray
    t_last: np.ndarray
    fast: np.ndarray
    tracer_rows: np.ndarray
    g: np.ndarray
    counters: np.ndarray

    @property
    def n(self) -> int:
        return self.P.shape[0]

    @property
    def pos(self) -> np.ndarray:
        """(N, 3) view: positions at the particles' own times ``tloc``."""
        return self.P[:, K.P_X:K.P_X + 3]

    @property
    def tloc(self) -> np.ndarray:
        return self.P[:, K.P_T]

    @property
    def vel(self) -> np.ndarray:
        """(N, 3) view of the velocities."""
        return self.P[:, K.P_V:K.P_V + 3]

    @property
    def cell(self) -> np.ndarray:
        """(N, 4) view: cell coordinates and linear index."""
        return self.IE[:, K.E_CELL:K.E_CELL + 4]

    @property
    def ev_time(self) -> np.ndarray:
        return self.TE[:, K.T_EV]

    @property
    def ev_type(self) -> np.ndarray:
        return self.IE[:, K.E_TYPE]

    def next_event_time(self) -> float:
        """Time of the earliest pending event (inf: nothing can happen any more)."""
        return float(K.next_event_time(self.TE, self.QI, self.sh_id, self.sh_key, self.bhead,
                                       self.qs, self.g))


class EDMDSimulation:
    """An event-driven simulation of one replica.

    Parameters
    ----------
    params : EDMDParameters
    seed : int
        Fixes the initial configuration (numpy PCG64); the dynamics is
        deterministic after the start, so a seed fixes the run bit for bit.
    positions, velocities : (N, 3) arrays, optional
        Start from this state instead of the random one (positions are
        wrapped into the box; they must not overlap).
    """

    def __init__(self, params: EDMDParameters, seed: int = 0, *, positions=None, velocities=None):
        if not isinstance(params, EDMDParameters):
            raise ValueError(f"params must be EDMDParameters, got {type(params).__name__}")
        _check_int("seed", seed, 0)
        self.params = params
        self.seed = int(seed)
        p = params
        n = int(p.particles)
        nt = p.n_tracers
        L = p.box_length
        w = p.resolved_cell_size()
        m = int(round(L / w))
        kind = np.zeros(n, np.int8)
        mass = np.ones(n)
        rad = np.full(n, 0.5)
        tracer_id = np.full(n, -1, np.int64)
        tracer_id[:nt] = np.arange(nt)
        if not p.equal_tracer:
            kind[:nt] = 1
            mass[:nt] = p.mass_ratio
            rad[:nt] = 0.5 * p.size_ratio
        rng = np.random.Generator(np.random.PCG64(self.seed))
        if positions is None:
            # insert the largest spheres first: RSA then fails only near jamming
            order = np.argsort(-rad, kind="stable")
            tries = 200
            pos = None
            for _ in range(20):
                u = rng.random((tries * n, 3))
                placed, used = K.random_sequential_insertion(L, rad[order], tries, u)
                if used >= 0:
                    pos = np.empty_like(placed)
                    pos[order] = placed
                    break
            if pos is None:
                raise ValueError(f"could not place {n} spheres without overlap at packing fraction "
                                 f"{p.packing_fraction:.3f}; lower --density")
        else:
            pos = np.array(positions, dtype=np.float64, copy=True)
            if pos.shape != (n, 3) or not np.all(np.isfinite(pos)):
                raise ValueError(f"positions must be a finite ({n}, 3) array, got shape {pos.shape}")
            pos = np.mod(pos, L)
            pos[pos >= L] = 0.0
        if velocities is None:
            vel = rng.standard_normal((n, 3)) / np.sqrt(mass)[:, None]
            vel -= (mass[:, None] * vel).sum(axis=0) / mass.sum()
        else:
            vel = np.array(velocities, dtype=np.float64, copy=True)
            if vel.shape != (n, 3) or not np.all(np.isfinite(vel)):
                raise ValueError(f"velocities must be a finite ({n}, 3) array, got shape {vel.shape}")
        ncell = m ** 3
        # One 64-byte row of floats (P) and one of 32-bit integers (IE) per particle: an
        # event touches few cache lines (the loop is bound by memory at N = 32000; docs/edmd.md)
        ix = np.int32
        P = _aligned((n, 8), np.float64)
        P[:, K.P_X:K.P_X + 3] = pos
        P[:, K.P_V:K.P_V + 3] = vel
        P[:, K.P_R] = rad
        IE = _aligned((n, K.N_IE), ix)
        IE[:, K.E_TYPE] = K.NO_EVENT
        IE[:, K.E_PARTNER] = -1
        IE[:, K.B_PARTNER] = -1
        # the event and stored-best times share IE's rows (its first 16 bytes): one line
        TE = IE.view(np.float64)
        TE[:, K.T_EV] = np.inf
        TE[:, K.T_BEST] = np.inf
        nb_ring = K.cq_ring_slots(n)
        qs = np.zeros(K.N_QS, np.int64)
        qs[K.QS_NB] = nb_ring
        st = EDMDState(
            L=L, m=m, w=L / m, P=P, img=np.zeros((n, 3), np.int64), mass=mass, rad=rad,
            kind=kind, tracer_id=tracer_id, IE=IE, TE=TE,
            count=np.zeros(n, ix), head=np.full(ncell, -1, ix), nxt=np.full(n, -1, ix),
            prv=np.full(n, -1, ix), QI=np.full((n, 4), K.Q_NONE, ix),
            sh_id=np.zeros(n, ix), sh_key=np.full(n, np.inf),
            bhead=np.full(nb_ring + 1, -1, ix), qs=qs,
            t_last=np.full(n, -np.inf), fast=np.zeros(n, np.int64),
            tracer_rows=np.zeros(nt, np.int64), g=np.zeros(K.N_G), counters=np.zeros(K.N_C, np.int64))
        K.build_cells(st.P, st.w, st.m, st.IE, st.head, st.nxt, st.prv)
        self.state = st
        gap, i, j = self.min_gap()
        if gap < -1e-12:
            raise OverlapError(f"initial configuration overlaps: particles {i} and {j} at "
                               f"{(1 + gap):.6f} of their contact distance")
        eg, et = K.kinetic_energies(vel, mass, kind)
        g = st.g
        g[K.G_E_GAS] = eg
        g[K.G_E_TR] = et
        g[K.G_E_REF] = eg + et
        g[K.G_LAMBDA] = 1.0
        g[K.G_RESCALE_AT] = p.rescale_fraction if (p.alpha < 1 or p.alpha0 < 1) else 0.0
        K.initialise_events(st.P, st.kind, st.count, st.IE, st.TE, st.head, st.nxt, st.m, st.L,
                            st.w, 0.0, st.QI, st.sh_id, st.sh_key, st.bhead, st.qs, st.g,
                            st.counters)
        tau = p.mean_free_time
        self._tc = p.tc * tau
        self._collapse_dt = p.collapse_time * tau
        cap = int(min(max(4 * p.n_tracers, 4096), 1 << 20))
        self._buffer = CollisionEvents.empty(cap)
        self._tphys = np.zeros(cap)
        #: rows a tracer may emit (None: no limit); see :meth:`start_counting`
        self.tracer_quota = None

    def start_counting(self, quota=None):
        """From now on each tracer emits rows for its next ``quota`` collisions only.

        Selecting every tracer's sequence by count (rather than stopping all
        at a common time) keeps the completed free flights unbiased.  Tracers
        keep colliding after their quota, without rows.  ``None``: no limit.
        """
        if quota is not None:
            _check_int("quota", quota, 0)
        self.tracer_quota = None if quota is None else int(quota)
        self.state.tracer_rows[:] = 0

    @property
    def tracers_done(self) -> int:
        """Tracers that have emitted their quota (0 without a quota)."""
        if self.tracer_quota is None:
            return 0
        return int(np.count_nonzero(self.state.tracer_rows >= self.tracer_quota))

    # ---------------------------------------------------------------- state
    @property
    def time(self) -> float:
        """MD time."""
        return float(self.state.g[K.G_T])

    @property
    def physical_time(self) -> float:
        g = self.state.g
        return float(g[K.G_TP0] + g[K.G_LAMBDA] * (g[K.G_T] - g[K.G_TM0]))

    @property
    def collisions(self) -> int:
        c = self.state.counters
        return int(c[K.C_COLL_GG] + c[K.C_COLL_TG])

    @property
    def events(self) -> int:
        return int(self.state.counters[K.C_EVENTS])

    def positions(self):
        """(wrapped positions, image flags) of all particles at the current MD time."""
        st = self.state
        pos = np.empty((st.n, 3))
        img = np.empty_like(st.img)
        K.positions_at(self.time, st.pos, st.vel, st.tloc, st.img, st.L, pos, img)
        return pos, img

    def unwrapped_positions(self) -> np.ndarray:
        pos, img = self.positions()
        return pos + self.state.L * img

    def min_gap(self):
        """(min |r_ij|/sigma_ij - 1, i, j) over interacting pairs at the current time."""
        st = self.state
        return K.min_gap(float(st.g[K.G_T]), st.pos, st.vel, st.tloc, st.rad, st.kind, st.cell,
                         st.head, st.nxt, st.m, st.L)

    def check_overlaps(self, tolerance: float = 1e-9):
        gap, i, j = self.min_gap()
        if gap < -tolerance:
            raise OverlapError(
                f"particles {i} and {j} overlap at t = {self.time:.6g} (distance "
                f"{1 + gap:.9f} of contact): a collision was missed. This is a bug or a "
                "collapse artefact; rerun with --tc or report it")
        return gap

    def kinetic_energy(self) -> float:
        eg, et = K.kinetic_energies(self.state.vel, self.state.mass, self.state.kind)
        return eg + et

    # -------------------------------------------------------------- running
    def advance(self, *, collisions=None, md_time=None, physical_time=None, rows=None,
                on_events=None):
        """Run until a total collision count, an MD time, a physical time or a number of rows.

        Stops at the first of: ``collisions`` collisions in total, MD time
        ``md_time``, physical time ``physical_time``, ``rows`` tracer-event rows
        delivered by this call (one more at most in the equal-tracer case, where
        a collision gives two rows).  ``on_events(chunk, physical_time)``
        receives every filled buffer of tracer events (a :class:`CollisionEvents`
        view and the (n,) physical times of its rows; copy them to keep them).
        Returns the number of rows delivered.
        """
        st = self.state
        big = np.iinfo(np.int64).max
        cstop = big if collisions is None else int(collisions)
        tmd = np.inf if md_time is None else float(md_time)
        tph = np.inf if physical_time is None else float(physical_time)
        if cstop == big and tmd == np.inf and tph == np.inf and rows is None:
            raise ValueError("advance needs collisions=, md_time=, physical_time= or rows=")
        b = self._buffer
        cap = len(b)
        delivered = 0
        p = self.params
        while True:
            room = cap if rows is None else min(cap, int(rows) - delivered + 1)
            if room < 2:
                return delivered
            bb = b if room == cap else b.head(room)
            events_before = self.events
            nout = K.run_events(
                st.P, st.img, st.mass, st.kind, st.tracer_id, st.count, st.IE, st.TE, st.head,
                st.nxt, st.prv, st.m, st.L, st.w, st.QI, st.sh_id, st.sh_key, st.bhead, st.qs,
                st.t_last, st.fast,
                float(p.alpha), float(p.alpha0), self._tc, self._collapse_dt,
                int(p.collapse_collisions), st.g, st.counters,
                bb.tracer, bb.time, bb.position, bb.v_pre, bb.v_post, self._tphys[:room], 0,
                st.tracer_rows, big if self.tracer_quota is None else self.tracer_quota,
                cstop, tmd, tph)
            if nout and on_events is not None:
                on_events(b.head(nout), self._tphys[:nout])
            delivered += nout
            self._raise_on_status()
            if (self.collisions >= cstop or self.time >= tmd or self.physical_time >= tph
                    or (rows is not None and delivered >= rows)
                    or st.next_event_time() == np.inf
                    or (nout == 0 and self.events == events_before)):
                # the last test: stopped at a time limit that round-off put a hair
                # below the requested physical time
                return delivered

    def _raise_on_status(self):
        c = self.state.counters
        status = int(c[K.C_STATUS])
        if status == K.OK:
            return
        i, j = int(c[K.C_STATUS_I]), int(c[K.C_STATUS_J])
        if status == K.COLLAPSE:
            raise InelasticCollapseError(
                f"inelastic collapse at t = {self.time:.6g}: particles {i} and {j} collided more "
                f"than {self.params.collapse_collisions} times in a row within "
                f"{self.params.collapse_time:g} mean free times of each other. Use the TC model "
                "(--tc T_C, e.g. --tc 1e-4: collisions less than T_C mean free times after the "
                "previous one are elastic), a larger alpha, or a more dilute gas")
        if status == K.OVERLAP:
            raise OverlapError(
                f"particles {i} and {j} overlap at their collision at t = {self.time:.6g}: the event "
                "prediction lost a collision (round-off in a collapse?); rerun with --tc")
        if status == K.NONFINITE:
            raise InelasticCollapseError(
                f"event times stopped advancing at t = {self.time:.6g} (particle {i}): the "
                "collision sequence has collapsed below double precision. Use the TC model "
                "(--tc T_C), a larger alpha, or a more dilute gas")
        raise RuntimeError(f"EDMD kernel returned unknown status {status}")

    # ---------------------------------------------------------- diagnostics
    def sample(self) -> dict:
        """Instantaneous diagnostics at the current time (does not change the state)."""
        st = self.state
        p = self.params
        pos, _ = self.positions()
        gas = st.kind == 0
        v = st.vel[gas]
        ng = v.shape[0]
        v2 = np.einsum("ij,ij->i", v, v)
        e_gas = 0.5 * float(np.sum(st.mass[gas] * v2))
        dof = 3 * (ng - 1) if (p.equal_tracer or ng == st.n) else 3 * ng
        t_md = 2.0 * e_gas / dof
        lam = float(st.g[K.G_LAMBDA])
        out = {
            "collisions_per_particle": self._collisions_per_particle(),
            "md_time": self.time,
            "physical_time": self.physical_time,
            "temperature_md": t_md,
            "temperature": t_md / lam ** 2,
            "a2": 0.6 * float(np.mean(v2 ** 2)) / float(np.mean(v2)) ** 2 - 1.0,
            "rescale_factor": lam,
        }
        if not p.equal_tracer:
            vt = st.vel[~gas]
            e_t = 0.5 * float(np.sum(st.mass[~gas] * np.einsum("ij,ij->i", vt, vt)))
            out["temperature_ratio"] = (2.0 * e_t / (3 * vt.shape[0])) / t_md
        grid = max(2, int((ng / 10.0) ** (1.0 / 3.0)))
        out["occupancy_variance_ratio"] = float(K.occupancy_variance_ratio(pos[gas], st.L, grid))
        out["occupancy_threshold"] = max(OCCUPANCY_THRESHOLD,
                                         1.0 + 6.0 * math.sqrt(2.0 / (grid ** 3 - 1)))
        k = 2.0 * math.pi / st.L
        amp = 0.0
        for a in range(3):
            phase = np.exp(1j * k * pos[gas, a])
            for b in range(3):
                if b != a:
                    u = np.sum(v[:, b] * phase)
                    amp = max(amp, abs(u) / math.sqrt(ng * t_md))
        out["shear_amplitude"] = amp
        return out

    def _collisions_per_particle(self) -> float:
        return 2.0 * self.collisions / self.state.n


def _counter_snapshot(sim):
    st = sim.state
    return st.g.copy(), st.counters.copy()


def expected_collisions(params: EDMDParameters) -> float:
    """Estimated collisions of any kind (gas-gas and tracer-gas, transient included) of one
    replica: the unit in which :func:`simulate` reports progress.  Good to ~20 % (the
    Maxwellian frequency ratio nu0/nu, Eq. Upsilon-def, and a Poisson model of the slowest
    tracer, ~ 4/sqrt(Q) extra)."""
    import theory

    p = params
    transient = math.ceil(p.transient * p.particles / 2)
    q = p.tracer_discard + p.collisions_per_tracer
    rows = p.emitted_rows * (1.0 + 4.0 / math.sqrt(q))
    if p.equal_tracer:
        return float(transient + rows / 2.0)  # every collision gives two tracer rows
    ratio = p.gas_particles / (2.0 * p.n_tracers * float(
        theory.upsilon(p.alpha, p.alpha0, p.mass_ratio, p.size_ratio)))
    return float(transient + rows * (1.0 + ratio))


def simulate(params: EDMDParameters, seed: int = 0, progress=None, trajectory=None, *,
             frame_interval: float | None = None, frame_clock: str = "md",
             collision_log=None, log_tracers=None, positions=None, velocities=None,
             on_events=None) -> ReplicaResult:
    """Run one replica: transient, then Q = ``params.collisions_per_tracer`` collisions per tracer.

    Every tracer records exactly Q collisions (its sequence is selected by
    count); the run goes on until the last tracer has its Q, tracers already
    done keep moving and colliding without rows.  Stopping all tracers at a
    common time instead would cut every tracer's running flight and bias the
    completed ones short (mean free time tau (1 - 1/Q)).

    progress : callable(n), optional
        Called as the run goes with the collisions of any kind done since the
        last call, transient included (:func:`expected_collisions` estimates
        their total).
    trajectory : path, optional
        Write an H5MD trajectory (production phase) with frames every
        ``frame_interval`` of ``frame_clock`` time ("md" or "physical").
    collision_log : path, optional
        HDF5 log of the counted tracer events (``log_tracers``: subset of tracer
        indices, default all), with their physical times.
    on_events : callable(chunk, physical_time), optional
        Also receives every counted chunk (e.g. for an all-time MSD in physical time).

    Returns an :class:`analysis.ReplicaResult` (unpacks as ``accumulator, scalars``).
    """
    p = params
    quota = p.collisions_per_tracer
    if quota < 1:
        raise ValueError(f"tracer_collisions={p.tracer_collisions} gives no collision per tracer "
                         f"({p.n_tracers} tracers): ask for at least {p.n_tracers} per replica")
    if frame_clock not in ("md", "physical"):
        raise ValueError(f"frame_clock must be 'md' or 'physical', got {frame_clock!r}")
    if trajectory is not None and not (frame_interval is not None and frame_interval > 0):
        raise ValueError(f"a trajectory needs frame_interval > 0, got {frame_interval!r}")
    wall0 = _time.perf_counter()
    sim = EDMDSimulation(p, seed, positions=positions, velocities=velocities)
    st = sim.state
    n = st.n
    per_sample = max(1, int(round(p.sample_interval * n / 2)))
    series = []
    warned = []

    def take_sample():
        s = sim.sample()
        series.append(s)
        if (s["shear_amplitude"] > SHEAR_THRESHOLD
                or s["occupancy_variance_ratio"] > s["occupancy_threshold"]) and not warned:
            warned.append(s["collisions_per_particle"])
            warnings.warn(
                f"EDMD: the HCS is becoming inhomogeneous after {s['collisions_per_particle']:.1f} "
                f"collisions per particle (shear amplitude {s['shear_amplitude']:.1f}, threshold "
                f"{SHEAR_THRESHOLD}; occupancy variance ratio {s['occupancy_variance_ratio']:.2f}, "
                f"threshold {s['occupancy_threshold']:.2f}): use a smaller box (fewer particles) or a "
                f"larger alpha", ClusteringWarning, stacklevel=3)
        if len(series) % p.overlap_check_interval == 0:
            sim.check_overlaps()

    reported = [0]

    def report():
        if progress is not None:
            done = sim.collisions
            progress(done - reported[0])
            reported[0] = done

    # ---- transient (events dropped)
    target = int(math.ceil(p.transient * n / 2))
    while sim.collisions < target:
        sim.advance(collisions=min(target, sim.collisions + per_sample))
        take_sample()
        report()
        if st.next_event_time() == np.inf:
            break
    n_transient = len(series)
    g0, c0 = _counter_snapshot(sim)
    wall_prod0 = _time.perf_counter()
    # Each tracer emits E + Q rows and the accumulator drops its first E (p.tracer_discard):
    # without it, <v1>/<v2> at alpha = 0.8 came out 1.0561, 1.0572, 1.0579 for Q = 100, 200,
    # 400 (an O(1/Q) bias of the first collisions' velocities; DSMC 1.0584).
    discard = p.tracer_discard
    sim.start_counting(quota + discard)
    total = p.emitted_rows

    acc = TracerAccumulator(p.n_tracers, max_lag=p.max_lag, msd_max_collisions=p.msd_max_collisions,
                            discard=discard)
    counted = [0]
    writer = None
    log = None
    if trajectory is not None:
        from .io import GAS, TRACER, H5MDWriter

        # the counted tracers, also when every particle is one (tracer = gas particle)
        species = np.where(st.tracer_id >= 0, TRACER, GAS).astype(np.int8)
        writer = H5MDWriter(trajectory, st.L, species, st.mass, st.rad, p.to_dict(), sim.seed, UNITS)
    if collision_log is not None:
        from .io import CollisionLogWriter

        log = CollisionLogWriter(collision_log, p.to_dict(), sim.seed, UNITS, tracers=log_tracers)

    def frame():
        pos, img = sim.positions()
        writer.write_frame(sim.events, sim.time, pos, img, np.ascontiguousarray(st.vel),
                           sim.physical_time)

    def consume(chunk, tphys):
        acc.accumulate(chunk)
        if log is not None:
            log.append(chunk, tphys)
        if on_events is not None:
            on_events(chunk, tphys)
        counted[0] += len(chunk)

    try:
        next_frame = None
        if writer is not None:
            frame()
            clock0 = sim.time if frame_clock == "md" else sim.physical_time
            next_frame = clock0 + frame_interval
        next_sample = sim.collisions + per_sample
        while counted[0] < total:
            kw = {}
            if next_frame is not None:
                kw["md_time" if frame_clock == "md" else "physical_time"] = next_frame
            sim.advance(collisions=next_sample, rows=total - counted[0],
                        on_events=consume, **kw)
            report()
            if sim.collisions >= next_sample:
                take_sample()
                next_sample += per_sample
            if next_frame is not None:
                clock = sim.time if frame_clock == "md" else sim.physical_time
                if clock >= next_frame - 1e-9 * abs(next_frame):
                    frame()
                    next_frame += frame_interval
            if st.next_event_time() == np.inf:
                raise ValueError("no further events (all particles at rest?)")
        take_sample()
        sim.check_overlaps()
    finally:
        if writer is not None:
            writer.close()
        if log is not None:
            log.close()
    wall = _time.perf_counter() - wall0
    wall_prod = _time.perf_counter() - wall_prod0
    scalars = _scalars(sim, p, g0, c0, series[n_transient:], wall, wall_prod)
    scalars["clustering_warning"] = 1.0 if warned else 0.0
    keys = sorted({k for s in series for k in s})
    ser = {k: np.array([s.get(k, np.nan) for s in series]) for k in keys}
    ser["production_start"] = n_transient
    return ReplicaResult(acc, scalars, ser)


def _scalars(sim, p, g0, c0, samples, wall, wall_prod):
    st = sim.state
    g, c = st.g, st.counters
    d_gg = int(c[K.C_COLL_GG] - c0[K.C_COLL_GG])
    d_tg = int(c[K.C_COLL_TG] - c0[K.C_COLL_TG])
    d_ev = int(c[K.C_EVENTS] - c0[K.C_EVENTS])
    int_e = (g[K.G_INT_E_GAS] - g0[K.G_INT_E_GAS]) + (g[K.G_INT_E_TR] - g0[K.G_INT_E_TR])
    virial = g[K.G_VIRIAL] - g0[K.G_VIRIAL]
    ng = p.gas_particles
    nt = p.n_tracers
    dof = (ng - 1) if (p.equal_tracer) else ng
    int_sqrt_e = g[K.G_INT_SQRT_E] - g0[K.G_INT_SQRT_E]
    # int sqrt(T_gas) dt with T_gas = 2 E_gas/(3 dof)
    int_sqrt_t = math.sqrt(2.0 / (3.0 * dof)) * int_sqrt_e
    nu_m = 4.0 * SQRT_PI * p.density
    out = {
        "density": p.density,
        "particles": int(p.particles),
        "tracers": nt,
        "box_length": st.L,
        "cell_size": st.w,
        "packing_fraction": p.packing_fraction,
        "critical_length": p.critical_length,
        "md_time": float(g[K.G_T] - g0[K.G_T]),
        "physical_time": float(sim.physical_time - (g0[K.G_TP0] + g0[K.G_LAMBDA]
                                                     * (g0[K.G_T] - g0[K.G_TM0]))),
        "collisions": d_gg + d_tg,
        "events": d_ev,
        "cell_crossings": int(c[K.C_CROSS] - c0[K.C_CROSS]),
        "stale_events": int(c[K.C_STALE] - c0[K.C_STALE]),
        "rescales": int(c[K.C_RESCALES] - c0[K.C_RESCALES]),
        "tc_elastic_collisions": int(c[K.C_ELASTIC_TC] - c0[K.C_ELASTIC_TC]),
        "wall_seconds": wall,
        "collisions_per_second": (d_gg + d_tg) / wall_prod if wall_prod > 0 else np.nan,
        "events_per_second": d_ev / wall_prod if wall_prod > 0 else np.nan,
        # P V = (2/3) E + W/(3 t): Z = P/(n_tot T_kin) = 1 + W / (2 int E dt)
        "compressibility_factor": 1.0 + virial / (2.0 * int_e) if int_e > 0 else np.nan,
        # counted gas-gas collisions per gas particle relative to 4 sqrt(pi) n sigma^2 sqrt(T/m)
        "gas_collision_frequency_ratio": (2.0 * d_gg / ng) / (nu_m * int_sqrt_t)
        if int_sqrt_t > 0 else np.nan,
        "collision_frequency_ratio": 1.0,
    }
    # tracer collisions in the production run, counted or not (after its quota a tracer goes on)
    run_tr = 2 * d_gg if p.equal_tracer else d_tg
    md = out["md_time"]
    out["collisions_per_tracer"] = p.collisions_per_tracer
    out["tracer_collisions_run"] = run_tr
    # extra collisions spent waiting for the slowest tracer (Poisson tail, ~ 4 sqrt(Q) / Q),
    # relative to the E + Q rows every tracer emits (E dropped, see tracer_discard)
    out["tracer_discard"] = p.tracer_discard
    out["stopping_overhead"] = run_tr / p.emitted_rows - 1.0
    out["tracer_collision_frequency"] = run_tr / p.n_tracers / md if md > 0 else np.nan
    if not p.equal_tracer and d_gg > 0:
        # nu0/nu: counted tracer-gas collisions per tracer over gas-gas collisions per gas particle
        out["collision_frequency_ratio"] = (d_tg / nt) / (2.0 * d_gg / ng)
        ie_t = g[K.G_INT_E_TR] - g0[K.G_INT_E_TR]
        ie_g = g[K.G_INT_E_GAS] - g0[K.G_INT_E_GAS]
        out["temperature_ratio"] = (ie_t / nt) / (ie_g / ng)
    else:
        out["temperature_ratio"] = 1.0
    if samples:
        a2 = np.array([s["a2"] for s in samples])
        out["a2"] = float(np.mean(a2))
        out["max_shear_amplitude"] = float(max(s["shear_amplitude"] for s in samples))
        out["max_occupancy_variance_ratio"] = float(max(s["occupancy_variance_ratio"]
                                                        for s in samples))
        if len(samples) >= 2 and (p.alpha < 1):
            s0, s1 = samples[0], samples[-1]
            ds = (s1["collisions_per_particle"] - s0["collisions_per_particle"])
            # gas collisions per gas particle between the samples equal ds only without tracers
            if ds > 0:
                out["cooling_rate"] = -math.log(s1["temperature"] / s0["temperature"]) / ds
    return out


def compile_kernels() -> float:
    """Compile (or load from Numba's on-disk cache) the kernels of a run, by a tiny run of
    distinct tracers; returns the seconds it took.  Worker processes forked afterwards
    inherit the compiled kernels."""
    t0 = _time.perf_counter()
    p = EDMDParameters(alpha=0.9, alpha0=0.8, mass_ratio=2.0, particles=64, density=0.05,
                       tracer_fraction=0.1, tracer_collisions=64, transient=1.0, max_lag=2,
                       msd_max_collisions=2)
    simulate(p, seed=0)
    return _time.perf_counter() - t0
