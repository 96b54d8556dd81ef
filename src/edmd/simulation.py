"""Event-driven MD of inelastic hard spheres in the homogeneous cooling state (public layer).

Units: gas diameter sigma = 1, gas mass m = 1, the initial temperature T = 1
(Maxwellian start), so MD time is in units of sigma sqrt(m/T_ref).  Velocities
are rescaled to T ~ T_ref whenever the kinetic energy has fallen below
``rescale_fraction`` of its reference value.  Hard spheres have no energy
scale: multiplying every velocity by lambda makes the system run the same
paths lambda times faster, so the rescaled run is the physical HCS on a clock
slowed by the product Lambda of the factors so far, and the physical time
advances by Lambda * dt_md (docs/edmd.md, "Model and conventions").

System: a periodic cubic box of side L = (N_gas/n)^(1/3) (n = ``density`` is
the gas number density) holding N_gas gas spheres and, in the ``"real"`` tracer
model, N_t tracer spheres (the first N_t particle indices).  Gas-gas
collisions have restitution alpha, tracer-gas collisions alpha0; tracer-tracer
pairs do not interact (the tracer limit: at vanishing tracer concentration a
tracer meets only gas particles, paper Sec. 2).  If the tracer equals a gas
particle (m0 = m, sigma0 = sigma, alpha0 = alpha) all N particles are gas and
every one is a tracer.

Collision rule (paper Eq. (a1) for the tracer, the binary rule of inelastic
hard spheres; both partners in general): v_i' = v_i - (m_j/(m_i+m_j))
(1+alpha_ij) (g.n) n, g = v_i - v_j, n the unit vector from j to i at contact.

Hard disks (``dimension=2``): a periodic square of side L = (N_gas/n)^(1/2), n per unit
area.  Positions and velocities are the same 3-vectors with z = 0 and v_z = 0 exactly
(every contact normal lies in the plane, so no collision gives a z component), the cell
grid has one layer in z and no particle ever crosses a face along z; temperatures count
d = 2 degrees of freedom per particle.
"""

from __future__ import annotations

import math
import time as _time
import warnings
from dataclasses import dataclass

import numpy as np

from analysis import CollisionEvents, ReplicaResult, TracerAccumulator

from ._cells import build_cells
from ._diagnostics import (kinetic_energies, min_gap, occupancy_variance_ratio, positions_at,
                           tracer_overlaps)
from ._layout import (B_PARTNER, COLLAPSE, C_COLL_GG, C_COLL_TG, C_CROSS, C_ELASTIC_TC, C_EVENTS,
                      C_RESCALES, C_STALE, C_STATUS, C_STATUS_I, C_STATUS_J, C_STATUS_TRACER,
                      C_T_SQUEEZES,
                      E_CELL, E_PARTNER, E_TYPE, G_E_GAS, G_E_REF, G_E_TEST, G_E_TR, G_INT_E_GAS,
                      G_INT_E_TEST, G_INT_E_TR, G_INT_SQRT_E, G_LAMBDA, G_RESCALE_AT, G_T, G_TM0,
                      G_TP0, G_VIRIAL, NONFINITE, NO_EVENT, N_C, N_G, N_IE, N_QS, OK, OVERLAP, P_R,
                      P_T, P_V, P_X, QS_NB, Q_NONE, T_BEST, T_EV, X_PARTNER)
from ._loop import run_events, run_events_arguments
from ._placement import outside_spheres, random_sequential_insertion
from ._predict import initialise_events, initialise_tracer_events
from ._queue import cq_ring_slots, next_event_time
from .parameters import (SQRT_PI, TRACER_MODELS, EDMDParameters, _buffer_rows, _check_int,
                         time_run_collisions)

__all__ = ["EDMDState", "EDMDSimulation", "simulate", "expected_collisions", "compile_kernels",
           "ClusteringWarning", "InelasticCollapseError", "OverlapError", "UNITS", "DISK_UNITS",
           "units"]

#: Thresholds of the clustering diagnostic (recorded; a warning when exceeded).
SHEAR_THRESHOLD = 4.0       # |u_k| sqrt(N m / T): 1 on average for a homogeneous gas
OCCUPANCY_THRESHOLD = 1.5   # variance/mean of coarse-cell counts: <= 1 for a homogeneous gas,
                            # raised to 6 sampling SDs, 1 + 6 sqrt(2/(cells-1)), on coarse grids

UNITS = {"length": "sigma (gas diameter)", "mass": "m (gas mass)",
         "time": "MD time, sigma sqrt(m/T_ref), T_ref = initial temperature",
         "velocity": "sqrt(T_ref/m) (rescaled MD velocities)",
         "physical_time": "HCS time in the units of the start (sigma sqrt(m/T_ref))",
         "temperature": "T_ref"}
DISK_UNITS = dict(UNITS, length="sigma (gas disk diameter); disks in the plane z = 0",
                  density="n sigma^2 (per unit area)",
                  temperature="T_ref, T = m <v^2>/2 (two degrees of freedom)")


def units(dimension: int = 3) -> dict:
    """The units of a run of spheres (:data:`UNITS`) or disks (``dimension=2``)."""
    return dict(UNITS if dimension == 3 else DISK_UNITS)


class ClusteringWarning(UserWarning):
    """The HCS is becoming inhomogeneous (shear mode or density clusters growing)."""


class InelasticCollapseError(RuntimeError):
    """Many collisions of the same particles in vanishing time."""


class OverlapError(RuntimeError):
    """Two spheres overlap: the event-driven integration has lost a collision."""


def _finite_rows(name, values, n, dimension=3):
    """A copy of ``values`` as a finite (n, 3) float array (ValueError naming ``name``).

    Disks: an (n, 2) array gets z = 0; an (n, 3) one must have z = 0 already."""
    arr = np.array(values, dtype=np.float64, copy=True)
    if dimension == 2 and arr.shape == (n, 2):
        arr = np.concatenate([arr, np.zeros((n, 1))], axis=1)
    if arr.shape != (n, 3) or not np.all(np.isfinite(arr)):
        shape = f"({n}, 3)" if dimension == 3 else f"({n}, 2) or ({n}, 3)"
        raise ValueError(f"{name} must be a finite {shape} array, got shape {arr.shape}")
    if dimension == 2 and np.any(arr[:, 2] != 0):
        raise ValueError(f"{name}: hard disks move in the plane z = 0; column 2 (z) must be 0")
    return arr


def _planar(values: np.ndarray, dimension: int) -> np.ndarray:
    """(n, d) random components as (n, 3) rows, z = 0 for disks."""
    if dimension == 3:
        return values
    return np.concatenate([values, np.zeros((values.shape[0], 3 - dimension))], axis=1)


def _aligned(shape, dtype):
    """A zeroed C array whose rows start on 64-byte boundaries (one cache line per row)."""
    nbytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
    buf = np.zeros(nbytes + 64, np.uint8)
    off = (-buf.ctypes.data) % 64
    return buf[off:off + nbytes].view(dtype).reshape(shape)


@dataclass
class EDMDState:
    """All arrays of a running simulation (what the Numba kernels act on).

    Gas spheres (and real tracers), N rows each, in the rows the event loop reads
    (``_layout``): ``P`` (N, 8) float64, one cache line: position at the particle's own
    time (in [0, L)), that time ``tloc``, velocity, radius (views: :attr:`pos`,
    :attr:`tloc`, :attr:`vel`; the radius column is a copy of ``rad``); ``IE`` (N, 16)
    int32, one cache line, read by the particle's own events: pending event (type,
    partner or face, partner count), the stored best collision and the cell (cx, cy, cz,
    linear index; view :attr:`cell`); ``TE``: event and stored-best times, a float64
    (N, 8) view of the IE rows (columns ``T_EV``, ``T_BEST`` = IE's first 16 bytes).
    Compact per-particle arrays for what other particles' events read: ``count``
    (collisions, invalidates events predicted with a partner), the doubly linked cell
    lists ``head`` (M^3) / ``nxt`` / ``prv``, and the queue links ``QI`` (N, 4: place,
    next, previous, heap position).  Calendar queue: bucket heap ``sh_id``/``sh_key``,
    ring and overflow list heads ``bhead``, scalars ``qs``.  Also ``img`` (N, 3) int64
    box crossings (unwrapped = pos + L img); ``mass``, ``rad`` (radius = sigma_i/2);
    ``kind`` int8 (0 gas, 1 distinct real tracer); ``tracer_id`` (analysis index or -1);
    ``t_last`` (time of the last collision, TC model and collapse watch) and ``fast``
    (run length of fast collisions).

    Test-particle tracers (N_t rows; no rows in the ``"real"`` model): the same layout in
    their own arrays, ``TP`` / ``timg`` / ``TIE`` / ``TTE`` (``TIE`` also holds the gas
    sphere of the last collision, ``_layout.X_PARTNER``), cell lists ``thead`` /
    ``tnxt`` / ``tprv`` over the gas's grid, their own calendar queue ``TQI``, ``tsh_id``,
    ``tsh_key``, ``tbhead``, ``tqs`` with its bucket scale in ``tqg``, ``tt_last``,
    ``tfast``, and their mass ``mass0`` (m0/m) and radius ``rad0``.

    ``tracer_rows`` (N_t,) event rows each tracer has emitted since
    :meth:`EDMDSimulation.start_counting`.  ``g`` and ``counters`` hold the scalars
    (``_layout.G_*``, ``_layout.C_*``).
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
    TP: np.ndarray
    timg: np.ndarray
    TIE: np.ndarray
    TTE: np.ndarray
    thead: np.ndarray
    tnxt: np.ndarray
    tprv: np.ndarray
    TQI: np.ndarray
    tsh_id: np.ndarray
    tsh_key: np.ndarray
    tbhead: np.ndarray
    tqs: np.ndarray
    tqg: np.ndarray
    tt_last: np.ndarray
    tfast: np.ndarray
    mass0: float
    rad0: float
    tracer_rows: np.ndarray
    g: np.ndarray
    counters: np.ndarray

    @property
    def n(self) -> int:
        """Spheres in the box."""
        return self.P.shape[0]

    @property
    def n_test(self) -> int:
        """Test-particle tracers."""
        return self.TP.shape[0]

    @property
    def pos(self) -> np.ndarray:
        """(N, 3) view: positions at the particles' own times ``tloc``."""
        return self.P[:, P_X:P_X + 3]

    @property
    def tloc(self) -> np.ndarray:
        return self.P[:, P_T]

    @property
    def vel(self) -> np.ndarray:
        """(N, 3) view of the velocities."""
        return self.P[:, P_V:P_V + 3]

    @property
    def cell(self) -> np.ndarray:
        """(N, 4) view: cell coordinates and linear index."""
        return self.IE[:, E_CELL:E_CELL + 4]

    @property
    def ev_time(self) -> np.ndarray:
        return self.TE[:, T_EV]

    @property
    def ev_type(self) -> np.ndarray:
        return self.IE[:, E_TYPE]

    @property
    def tracer_vel(self) -> np.ndarray:
        """(N_t, 3) view of the test particles' velocities."""
        return self.TP[:, P_V:P_V + 3]

    @property
    def nbytes(self) -> int:
        """Bytes of the state's arrays (a view of memory already counted, ``TE`` in ``IE``,
        counted once)."""
        seen, total = [], 0
        for value in vars(self).values():
            if not isinstance(value, np.ndarray):
                continue
            if any(np.shares_memory(value, other) for other in seen):
                continue
            seen.append(value)
            total += value.nbytes
        return int(total)

    def next_event_time(self) -> float:
        """Time of the earliest pending event (inf: nothing can happen any more)."""
        t = float(next_event_time(self.TE, self.QI, self.sh_id, self.sh_key, self.bhead,
                                  self.qs, self.g))
        if self.n_test:
            t = min(t, float(next_event_time(self.TTE, self.TQI, self.tsh_id, self.tsh_key,
                                             self.tbhead, self.tqs, self.tqg)))
        return t


def _rows(n, columns, dtype):
    """Per-particle rows of one cache line each (empty for n = 0)."""
    return _aligned((n, columns), dtype)


def _event_rows(n):
    """(IE, TE): the integer event rows and the float64 view of their first 16 bytes."""
    IE = _rows(n, N_IE, np.int32)
    IE[:, E_TYPE] = NO_EVENT
    IE[:, E_PARTNER] = -1
    IE[:, B_PARTNER] = -1
    IE[:, X_PARTNER] = -1
    # the event and stored-best times share IE's rows (its first 16 bytes): one line
    TE = IE.view(np.float64)
    TE[:, T_EV] = np.inf
    TE[:, T_BEST] = np.inf
    return IE, TE


def _queue_arrays(n):
    """(QI, sh_id, sh_key, bhead, qs) of an empty calendar queue of n particles."""
    ix = np.int32
    nb_ring = cq_ring_slots(n)
    qs = np.zeros(N_QS, np.int64)
    qs[QS_NB] = nb_ring
    return (np.full((n, 4), Q_NONE, ix), np.zeros(n, ix), np.full(n, np.inf),
            np.full(nb_ring + 1, -1, ix), qs)


class EDMDSimulation:
    """An event-driven simulation of one replica.

    Parameters
    ----------
    params : EDMDParameters
    seed : int
        Fixes the initial configuration (numpy PCG64); the dynamics is
        deterministic after the start, so a seed fixes the run bit for bit.  The
        spheres of the box draw from ``PCG64(seed)``, test particles from their own
        stream (``SeedSequence(seed).spawn(1)[0]``), so the gas starts (and runs) the
        same with or without them.
    positions, velocities : (N, 3) arrays, optional
        Start the spheres of the box from this state instead of the random one
        (positions are wrapped into the box; they must not overlap).  Disks: (N, 2)
        arrays, or (N, 3) with z = 0.
    tracer_positions, tracer_velocities : (N_t, 3) arrays, optional
        The same for test particles (outside every gas sphere).
    """

    def __init__(self, params: EDMDParameters, seed: int = 0, *, positions=None, velocities=None,
                 tracer_positions=None, tracer_velocities=None):
        if not isinstance(params, EDMDParameters):
            raise ValueError(f"params must be EDMDParameters, got {type(params).__name__}")
        _check_int("seed", seed, 0)
        self.params = params
        self.seed = int(seed)
        p = params
        n = int(p.particles)
        nt = p.tracers
        n_test = p.test_particles
        L = p.box_length
        w = p.resolved_cell_size()
        m = int(round(L / w))
        kind = np.zeros(n, np.int8)
        mass = np.ones(n)
        rad = np.full(n, 0.5)
        tracer_id = np.full(n, -1, np.int64)
        if p.all_gas_tracers:
            tracer_id[:] = np.arange(n)
        elif p.box_tracers:
            tracer_id[:nt] = np.arange(nt)
            kind[:nt] = 1
            mass[:nt] = p.mass_ratio
            rad[:nt] = 0.5 * p.size_ratio
        rng = np.random.Generator(np.random.PCG64(self.seed))
        pos = self._box_positions(positions, rng, rad, L)
        d = p.dimension
        if velocities is None:
            vel = _planar(rng.standard_normal((n, d)), d) / np.sqrt(mass)[:, None]
            vel -= (mass[:, None] * vel).sum(axis=0) / mass.sum()
        else:
            vel = _finite_rows("velocities", velocities, n, d)
        ncell = m ** d
        # One 64-byte row of floats (P) and one of 32-bit integers (IE) per particle: an
        # event touches few cache lines (the loop is bound by memory at N = 32000; docs/edmd.md)
        ix = np.int32
        P = _rows(n, 8, np.float64)
        P[:, P_X:P_X + 3] = pos
        P[:, P_V:P_V + 3] = vel
        P[:, P_R] = rad
        IE, TE = _event_rows(n)
        QI, sh_id, sh_key, bhead, qs = _queue_arrays(n)
        rad0 = 0.5 * p.size_ratio
        TP = _rows(n_test, 8, np.float64)
        TIE, TTE = _event_rows(n_test)
        TQI, tsh_id, tsh_key, tbhead, tqs = _queue_arrays(n_test)
        st = EDMDState(
            L=L, m=m, w=L / m, P=P, img=np.zeros((n, 3), np.int64), mass=mass, rad=rad,
            kind=kind, tracer_id=tracer_id, IE=IE, TE=TE,
            count=np.zeros(n, ix), head=np.full(ncell, -1, ix), nxt=np.full(n, -1, ix),
            prv=np.full(n, -1, ix), QI=QI, sh_id=sh_id, sh_key=sh_key, bhead=bhead, qs=qs,
            t_last=np.full(n, -np.inf), fast=np.zeros(n, np.int64),
            TP=TP, timg=np.zeros((n_test, 3), np.int64), TIE=TIE, TTE=TTE,
            thead=np.full(ncell if n_test else 1, -1, ix), tnxt=np.full(n_test, -1, ix),
            tprv=np.full(n_test, -1, ix), TQI=TQI, tsh_id=tsh_id, tsh_key=tsh_key,
            tbhead=tbhead, tqs=tqs, tqg=np.zeros(N_G), tt_last=np.full(n_test, -np.inf),
            tfast=np.zeros(n_test, np.int64), mass0=float(p.mass_ratio), rad0=rad0,
            tracer_rows=np.zeros(nt, np.int64), g=np.zeros(N_G),
            counters=np.zeros(N_C, np.int64))
        build_cells(st.P, st.w, st.m, st.IE, st.head, st.nxt, st.prv)
        self.state = st
        gap, i, j = self.min_gap()
        if gap < -1e-12:
            raise OverlapError(f"initial configuration overlaps: particles {i} and {j} at "
                               f"{(1 + gap):.6f} of their contact distance")
        if n_test:
            trng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed)
                                                       .spawn(1)[0]))
            TP[:, P_X:P_X + 3] = self._test_positions(tracer_positions, trng, pos, rad, rad0, L)
            if tracer_velocities is None:
                TP[:, P_V:P_V + 3] = (_planar(trng.standard_normal((n_test, d)), d)
                                      / math.sqrt(p.mass_ratio))
            else:
                TP[:, P_V:P_V + 3] = _finite_rows("tracer_velocities", tracer_velocities, n_test,
                                                  d)
            TP[:, P_R] = rad0
            build_cells(TP, st.w, st.m, TIE, st.thead, st.tnxt, st.tprv)
        eg, et = kinetic_energies(vel, mass, kind)
        g = st.g
        g[G_E_GAS] = eg
        g[G_E_TR] = et
        g[G_E_REF] = eg + et
        g[G_E_TEST] = 0.5 * p.mass_ratio * float(np.sum(TP[:, P_V:P_V + 3] ** 2))
        g[G_LAMBDA] = 1.0
        g[G_RESCALE_AT] = p.rescale_fraction if (p.alpha < 1 or p.alpha0 < 1) else 0.0
        initialise_events(st.P, st.kind, st.count, st.IE, st.TE, st.head, st.nxt, st.m, st.L,
                          st.w, 0.0, st.QI, st.sh_id, st.sh_key, st.bhead, st.qs, st.g,
                          st.counters)
        if n_test:
            initialise_tracer_events(st.TP, st.TIE, st.TTE, st.P, st.count, st.head, st.nxt,
                                     st.m, st.L, st.w, 0.0, st.TQI, st.tsh_id, st.tsh_key,
                                     st.tbhead, st.tqs, st.tqg, st.counters)
        tau = p.mean_free_time
        self._tc = p.tc * tau
        self._collapse_dt = p.collapse_time * tau
        cap = _buffer_rows(nt)
        self._buffer = CollisionEvents.empty(cap)
        self._tphys = np.zeros(cap)
        #: rows a tracer may emit (None: no limit); see :meth:`start_counting`
        self.tracer_quota = None

    def _box_positions(self, positions, rng, rad, L):
        """Random overlap-free positions of the spheres of the box, or the given ones."""
        p = self.params
        n = rad.shape[0]
        d = p.dimension
        if positions is not None:
            pos = _finite_rows("positions", positions, n, d)
            pos = np.mod(pos, L)
            pos[pos >= L] = 0.0
            return pos
        # insert the largest spheres first: RSA then fails only near jamming
        order = np.argsort(-rad, kind="stable")
        tries = 200
        for _ in range(20):
            u = rng.random((tries * n, d))
            placed, used = random_sequential_insertion(L, rad[order], tries, u)
            if used >= 0:
                pos = np.empty_like(placed)
                pos[order] = placed
                return pos
        raise ValueError(f"could not place {n} spheres without overlap at packing fraction "
                         f"{p.packing_fraction:.3f}; lower --density")

    def _test_positions(self, positions, rng, gas_pos, gas_rad, rad0, L):
        """Uniform random positions of the test particles outside every gas sphere (drawn
        again where one falls inside), or the given ones (checked)."""
        n_test = self.params.test_particles
        d = self.params.dimension
        if positions is not None:
            pos = np.mod(_finite_rows("tracer_positions", positions, n_test, d), L)
            pos[pos >= L] = 0.0
            inside = ~outside_spheres(L, gas_pos, gas_rad, rad0, np.ascontiguousarray(
                pos[:, :d] / L))
            if np.any(inside):
                raise ValueError(f"tracer_positions: test particle {int(np.argmax(inside))} "
                                 "starts inside a gas sphere")
            return pos
        pos = np.zeros((n_test, 3))
        todo = np.arange(n_test)
        for _ in range(1000):
            u = rng.random((todo.size, d))
            ok = outside_spheres(L, gas_pos, gas_rad, rad0, u)
            pos[todo[ok], :d] = u[ok] * L
            todo = todo[~ok]
            if todo.size == 0:
                return pos
        raise ValueError(f"could not place {n_test} test particles outside the gas spheres "
                         f"(the gas at packing fraction {self.params.packing_fraction:.3f} "
                         "leaves them no room): lower --size-ratio or --density")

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
        return float(self.state.g[G_T])

    @property
    def physical_time(self) -> float:
        g = self.state.g
        return float(g[G_TP0] + g[G_LAMBDA] * (g[G_T] - g[G_TM0]))

    @property
    def collisions(self) -> int:
        """Collisions of any kind (gas-gas and tracer-gas)."""
        c = self.state.counters
        return int(c[C_COLL_GG] + c[C_COLL_TG])

    @property
    def gas_collisions(self) -> int:
        """Gas-gas collisions."""
        return int(self.state.counters[C_COLL_GG])

    @property
    def box_collisions(self) -> int:
        """The collisions of the box's clock: all of them with real tracers (they are spheres
        of the box), the gas-gas ones with test particles (the gas's own clock)."""
        return self.gas_collisions if self.params.tracer_model == "test" else self.collisions

    @property
    def events(self) -> int:
        return int(self.state.counters[C_EVENTS])

    def positions(self):
        """(wrapped positions, image flags) of the spheres of the box at the current MD time."""
        st = self.state
        pos = np.empty((st.n, 3))
        img = np.empty_like(st.img)
        positions_at(self.time, st.pos, st.vel, st.tloc, st.img, st.L, pos, img)
        return pos, img

    def unwrapped_positions(self) -> np.ndarray:
        pos, img = self.positions()
        return pos + self.state.L * img

    def tracer_positions(self):
        """(wrapped positions, image flags) of the test particles at the current MD time."""
        st = self.state
        pos = np.empty((st.n_test, 3))
        img = np.empty_like(st.timg)
        positions_at(self.time, st.TP[:, P_X:P_X + 3], st.TP[:, P_V:P_V + 3], st.TP[:, P_T],
                     st.timg, st.L, pos, img)
        return pos, img

    def unwrapped_tracer_positions(self) -> np.ndarray:
        pos, img = self.tracer_positions()
        return pos + self.state.L * img

    def tracer_unwrapped_positions(self) -> np.ndarray:
        """(N_t, 3) unwrapped positions of the tracers at the current MD time, in their
        analysis index order (the test particles, or the spheres of the box that are
        tracers)."""
        if self.state.n_test:
            return self.unwrapped_tracer_positions()
        ids = self.state.tracer_id
        box = ids >= 0
        out = np.empty((self.params.tracers, 3))
        out[ids[box]] = self.unwrapped_positions()[box]
        return out

    @property
    def tracer_collisions(self) -> int:
        """Tracer collisions so far, rows or not (two per collision when every gas particle
        is a tracer)."""
        c = self.state.counters
        return int(2 * c[C_COLL_GG] if self.params.all_gas_tracers else c[C_COLL_TG])

    def min_gap(self):
        """(min |r_ij|/sigma_ij - 1, i, j) over interacting pairs of the box at the current time."""
        st = self.state
        return min_gap(float(st.g[G_T]), st.pos, st.vel, st.tloc, st.rad, st.kind, st.cell,
                       st.head, st.nxt, st.m, st.L)

    def tracer_overlaps(self, tolerance: float = 1e-9):
        """Test particles inside gas spheres: (overlapping pairs, pairs no collision explains,
        the worst such gap |r|/s - 1, its test particle, its gas sphere); see
        ``_diagnostics.tracer_overlaps``.  No rows: (0, 0, 0.0, -1, -1)."""
        st = self.state
        if not st.n_test:
            return 0, 0, 0.0, -1, -1
        tp = st.TP
        return tracer_overlaps(float(st.g[G_T]), tp[:, P_X:P_X + 3], tp[:, P_V:P_V + 3],
                               tp[:, P_T], tp[:, P_R], st.TIE[:, E_CELL:E_CELL + 3], st.tt_last,
                               st.pos, st.vel, st.tloc, st.rad, st.t_last, st.head, st.nxt,
                               st.m, st.L, tolerance)

    def check_overlaps(self, tolerance: float = 1e-9):
        """Raise OverlapError if two spheres of the box overlap, or a test particle is inside
        a gas sphere it did not enter at a collision; returns the smallest gap of the box."""
        gap, i, j = self.min_gap()
        if gap < -tolerance:
            raise OverlapError(
                f"particles {i} and {j} overlap at t = {self.time:.6g} (distance "
                f"{1 + gap:.9f} of contact): a collision was missed. This is a bug or a "
                "collapse artefact; rerun with --tc or report it")
        _, unexplained, worst, k, j = self.tracer_overlaps(tolerance)
        if unexplained:
            raise OverlapError(
                f"test particle {k} is inside gas sphere {j} at t = {self.time:.6g} (distance "
                f"{1 + worst:.9f} of contact) without a collision that let it in "
                f"({unexplained} such pairs): a collision was missed. This is a bug; report it")
        return gap

    def kinetic_energy(self) -> float:
        """Kinetic energy of the spheres of the box (test particles not included)."""
        eg, et = kinetic_energies(self.state.vel, self.state.mass, self.state.kind)
        return eg + et

    def tracer_kinetic_energy(self) -> float:
        """Kinetic energy of the test particles."""
        v = self.state.tracer_vel
        return 0.5 * self.state.mass0 * float(np.sum(v * v))

    # -------------------------------------------------------------- running
    def advance(self, *, collisions=None, gas_collisions=None, md_time=None,
                physical_time=None, rows=None, on_events=None):
        """Run until a collision count, an MD time, a physical time or a number of rows.

        Stops at the first of: ``collisions`` collisions of any kind in total,
        ``gas_collisions`` gas-gas collisions in total, MD time ``md_time``, physical
        time ``physical_time``, ``rows`` tracer-event rows delivered by this call (one
        more at most in the equal-tracer case, where a collision gives two rows).
        ``on_events(chunk, physical_time)`` receives every filled buffer of tracer
        events (a :class:`CollisionEvents` view and the (n,) physical times of its rows;
        copy them to keep them).  Returns the number of rows delivered.
        """
        st = self.state
        big = np.iinfo(np.int64).max
        cstop = big if collisions is None else int(collisions)
        gstop = big if gas_collisions is None else int(gas_collisions)
        tmd = np.inf if md_time is None else float(md_time)
        tph = np.inf if physical_time is None else float(physical_time)
        if (cstop == big and gstop == big and tmd == np.inf and tph == np.inf
                and rows is None):
            raise ValueError("advance needs collisions=, gas_collisions=, md_time=, "
                             "physical_time= or rows=")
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
            args = run_events_arguments(
                st, alpha_gg=p.alpha, alpha_tg=p.alpha0, t_c=self._tc,
                collapse_dt=self._collapse_dt, collapse_count=p.collapse_collisions,
                out=bb, out_tphys=self._tphys[:room],
                quota=big if self.tracer_quota is None else self.tracer_quota,
                collision_stop=cstop, gas_collision_stop=gstop, t_stop_md=tmd, t_stop_phys=tph)
            nout = run_events(*args.values())
            if nout and on_events is not None:
                on_events(b.head(nout), self._tphys[:nout])
            delivered += nout
            self._raise_on_status()
            if (self.collisions >= cstop or self.gas_collisions >= gstop or self.time >= tmd
                    or self.physical_time >= tph
                    or (rows is not None and delivered >= rows)
                    or st.next_event_time() == np.inf
                    or (nout == 0 and self.events == events_before)):
                # the last test: stopped at a time limit that round-off put a hair
                # below the requested physical time
                return delivered

    def _raise_on_status(self):
        c = self.state.counters
        status = int(c[C_STATUS])
        if status == OK:
            return
        i, j = int(c[C_STATUS_I]), int(c[C_STATUS_J])
        who = (f"test particle {i} and gas sphere {j}" if c[C_STATUS_TRACER]
               else f"particles {i} and {j}")
        if status == COLLAPSE:
            raise InelasticCollapseError(
                f"inelastic collapse at t = {self.time:.6g}: {who} collided more "
                f"than {self.params.collapse_collisions} times in a row within "
                f"{self.params.collapse_time:g} mean free times of each other. Use the TC model "
                "(--tc T_C, e.g. --tc 1e-4: collisions less than T_C mean free times after the "
                "previous one are elastic), a larger alpha, or a more dilute gas")
        if status == OVERLAP:
            raise OverlapError(
                f"{who} overlap at their collision at t = {self.time:.6g}: the event "
                "prediction lost a collision (round-off in a collapse?); rerun with --tc")
        if status == NONFINITE:
            which = "test particle" if c[C_STATUS_TRACER] else "particle"
            raise InelasticCollapseError(
                f"event times stopped advancing at t = {self.time:.6g} ({which} {i}): the "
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
        d = p.dimension
        dof = d * (ng - 1) if (p.all_gas_tracers or ng == st.n) else d * ng
        t_md = 2.0 * e_gas / dof
        lam = float(st.g[G_LAMBDA])
        # a2 = <v^4>/<v^4>_Maxwell - 1, <v^4>_Maxwell = (d+2)/d <v^2>^2 (3/5 = d/(d+2) for d = 3)
        kurtosis = 0.6 if d == 3 else d / (d + 2.0)
        out = {
            "collisions_per_particle": self._collisions_per_particle(),
            "md_time": self.time,
            "physical_time": self.physical_time,
            "temperature_md": t_md,
            "temperature": t_md / lam ** 2,
            "a2": kurtosis * float(np.mean(v2 ** 2)) / float(np.mean(v2)) ** 2 - 1.0,
            "rescale_factor": lam,
        }
        if st.n_test:
            out["temperature_ratio"] = (2.0 * self.tracer_kinetic_energy()
                                        / (d * st.n_test)) / t_md
        elif not p.all_gas_tracers:
            vt = st.vel[~gas]
            e_t = 0.5 * float(np.sum(st.mass[~gas] * np.einsum("ij,ij->i", vt, vt)))
            out["temperature_ratio"] = (2.0 * e_t / (d * vt.shape[0])) / t_md
        grid = max(2, int((ng / 10.0) ** (1.0 / d)))
        layers = grid if d == 3 else 1
        out["occupancy_variance_ratio"] = float(occupancy_variance_ratio(pos[gas], st.L, grid,
                                                                         layers))
        out["occupancy_threshold"] = max(OCCUPANCY_THRESHOLD,
                                         1.0 + 6.0 * math.sqrt(2.0 / (grid ** d - 1)))
        k = 2.0 * math.pi / st.L
        amp = 0.0
        for a in range(d):
            phase = np.exp(1j * k * pos[gas, a])
            for b in range(d):
                if b != a:
                    u = np.sum(v[:, b] * phase)
                    amp = max(amp, abs(u) / math.sqrt(ng * t_md))
        out["shear_amplitude"] = amp
        return out

    def _collisions_per_particle(self) -> float:
        """Collisions per sphere of the box on the box's clock (:attr:`box_collisions`)."""
        return 2.0 * self.box_collisions / self.state.n


def _counter_snapshot(sim):
    st = sim.state
    return st.g.copy(), st.counters.copy()


def _tracer_per_gas_collision(p: EDMDParameters) -> float:
    """Tracer-gas collisions per gas-gas collision, 2 N_t Upsilon / N_gas, Upsilon = nu0/nu the
    Maxwellian collision-frequency ratio (paper Eq. (Upsilon-def))."""
    import theory

    return 2.0 * p.tracers * float(theory.upsilon(p.alpha, p.alpha0, p.mass_ratio, p.size_ratio,
                                                  dimension=p.dimension)) / p.gas_particles


def expected_collisions(params: EDMDParameters) -> float:
    """Estimated collisions of any kind (gas-gas and tracer-gas, transient included) of one
    replica: the unit in which :func:`simulate` reports progress.  Good to ~20 %: tracer
    collisions per gas-gas collision from :func:`_tracer_per_gas_collision`, and a Poisson
    model of the slowest tracer, ~ 4/sqrt(Q) extra."""
    p = params
    transient = math.ceil(p.equilibration * p.particles / 2)
    if p.msd_times is not None:
        # the time run: s(T_MAX) collisions per sphere of the box (Eq. sself), as the transient
        transient += math.ceil(time_run_collisions(p) * p.particles / 2)
    q = p.tracer_discard + p.collisions_per_tracer
    rows = p.emitted_rows * (1.0 + 4.0 / math.sqrt(q))
    if p.all_gas_tracers:
        return float(transient + rows / 2.0)  # every collision gives two tracer rows
    per_gas = _tracer_per_gas_collision(p)
    if p.tracer_model == "test":
        # the transient counts gas-gas collisions; the test particles collide meanwhile
        transient *= 1.0 + per_gas
    return float(transient + rows * (1.0 + 1.0 / per_gas))


def expected_counted_collisions(params: EDMDParameters) -> float:
    """Estimated collisions after the transient (and the time run, with ``msd_times``)
    between spheres of the box (gas-gas and, for
    real tracers, tracer-gas): the ones that cool the gas.  Test particles' collisions are
    not among them (the gas does not feel them)."""
    p = params
    total = expected_collisions(p)
    if p.tracer_model == "test":
        total /= 1.0 + _tracer_per_gas_collision(p)  # the gas-gas share
    before = p.equilibration + (0.0 if p.msd_times is None else time_run_collisions(p))
    return max(0.0, total - math.ceil(before * p.particles / 2))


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
                         f"({p.tracers} tracers): ask for at least {p.tracers} per replica")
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

    # the box's clock: collisions of any kind with real tracers, gas-gas ones with test
    # particles (so the gas alone sets the transient and the samples)
    box_clock = "gas_collisions" if p.tracer_model == "test" else "collisions"

    # ---- transient (events dropped)
    target = int(math.ceil(p.equilibration * n / 2))
    while sim.box_collisions < target:
        sim.advance(**{box_clock: min(target, sim.box_collisions + per_sample)})
        take_sample()
        report()
        if st.next_event_time() == np.inf:
            break
    # Each tracer emits E + Q rows and the accumulator drops its first E (p.tracer_discard):
    # without it, <v1>/<v2> at alpha = 0.8 came out 1.0561, 1.0572, 1.0579 for Q = 100, 200,
    # 400 (an O(1/Q) bias of the first collisions' velocities; DSMC 1.0584).
    discard = p.tracer_discard
    acc = TracerAccumulator(p.tracers, max_lag=p.max_lag, msd_max_collisions=p.msd_max_collisions,
                            discard=discard, msd_times=p.msd_times)
    timed = {}
    if p.msd_times is not None:
        timed = _time_run(sim, acc, take_sample, report, per_sample, box_clock)
    n_transient = len(series)
    g0, c0 = _counter_snapshot(sim)
    wall_prod0 = _time.perf_counter()
    sim.start_counting(quota + discard)
    total = p.emitted_rows
    counted = [0]
    writer = None
    log = None
    if trajectory is not None:
        from .io import GAS, TRACER, H5MDWriter

        # the counted tracers, also when every particle is one (tracer = gas particle); test
        # particles follow the spheres of the box, as tracers
        nt = st.n_test
        species = np.where(st.tracer_id >= 0, TRACER, GAS).astype(np.int8)
        writer = H5MDWriter(trajectory, st.L, np.concatenate([species, np.full(nt, TRACER,
                                                                               np.int8)]),
                            np.concatenate([st.mass, np.full(nt, st.mass0)]),
                            np.concatenate([st.rad, np.full(nt, st.rad0)]), p.to_dict(),
                            sim.seed, units(p.dimension), dimension=p.dimension)
    if collision_log is not None:
        from .io import CollisionLogWriter

        log = CollisionLogWriter(collision_log, p.to_dict(), sim.seed, units(p.dimension),
                                 tracers=log_tracers)

    def frame():
        pos, img = sim.positions()
        vel = st.vel
        if st.n_test:
            tpos, timg = sim.tracer_positions()
            pos, img = np.concatenate([pos, tpos]), np.concatenate([img, timg])
            vel = np.concatenate([vel, st.tracer_vel])
        writer.write_frame(sim.events, sim.time, pos, img, np.ascontiguousarray(vel),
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
        next_sample = sim.box_collisions + per_sample
        while counted[0] < total:
            kw = {}
            if next_frame is not None:
                kw["md_time" if frame_clock == "md" else "physical_time"] = next_frame
            kw[box_clock] = next_sample
            sim.advance(rows=total - counted[0], on_events=consume, **kw)
            report()
            if sim.box_collisions >= next_sample:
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
    scalars.update(timed)
    keys = sorted({k for s in series for k in s})
    ser = {k: np.array([s.get(k, np.nan) for s in series]) for k in keys}
    ser["production_start"] = n_transient
    return ReplicaResult(acc, scalars, ser)


def origin_mean_free_time(sim) -> float:
    """tau(0) = 1/nu(0) of the gas now (the time origin of ``msd_times``), in physical time
    units: nu(0) of Eq. nut (4 sqrt(pi) n sigma^2 chi sqrt(T(0)/m) for spheres, 2 sqrt(pi)
    n sigma chi sqrt(T(0)/m) for disks) with the Enskog factor chi (Carnahan-Starling or
    Henderson at the packing fraction of the box) at the gas's temperature T(0)."""
    import theory

    from .parameters import contact_value

    p = sim.params
    chi = float(contact_value(p.packing_fraction, p.dimension))
    return 1.0 / float(theory.collision_frequency(p.density, sim.sample()["temperature"],
                                                  chi=chi, dimension=p.dimension))


def _time_run(sim, acc, take_sample, report, per_sample, box_clock) -> dict:
    """The time run: t = 0 now, every tracer mid-flight; R(t) and N(t) of every tracer until
    t >= msd_times[-1] (units of tau(0), :func:`origin_mean_free_time`).

    Every tracer collision is a row (no quota) folded by ``acc.accumulate_timed`` with its
    physical time since the origin; the diagnostic samples go on as in the transient.
    Returns the run's scalars.
    """
    p = sim.params
    origin = sim.sample()
    tau = origin_mean_free_time(sim)
    t0 = sim.physical_time
    t_max = p.msd_times[-1]
    # a hair beyond T_MAX, so that round-off of the physical clock cannot stop short of it
    t_stop = t0 + t_max * tau * (1.0 + 1e-9)
    g0, tr0 = sim.gas_collisions, sim.tracer_collisions
    sim.start_counting(None)
    acc.set_time_origin(sim.tracer_unwrapped_positions(), 0.0)

    def timed(chunk, tphys):
        acc.accumulate_timed(chunk, (tphys - t0) / tau)

    next_sample = sim.box_collisions + per_sample
    while (sim.physical_time - t0) / tau < t_max:
        events = sim.events
        sim.advance(physical_time=t_stop, on_events=timed, **{box_clock: next_sample})
        report()
        if sim.box_collisions >= next_sample:
            take_sample()
            next_sample += per_sample
        if sim.state.next_event_time() == np.inf or sim.events == events:
            raise ValueError("no further events in the time run (all particles at rest?)")
    t_end = (sim.physical_time - t0) / tau
    acc.observe_positions(sim.tracer_unwrapped_positions(), t_end)
    end = sim.sample()
    return {"msd_time_mean_free_time": tau,
            "msd_time_origin_temperature_ratio": float(origin.get("temperature_ratio", 1.0)),
            "msd_time_origin_a2": float(origin["a2"]),
            "msd_time_end": float(t_end),
            "msd_time_end_temperature": float(end["temperature"] / origin["temperature"]),
            "msd_time_gas_collisions": int(sim.gas_collisions - g0),
            "msd_time_tracer_collisions": int(sim.tracer_collisions - tr0)}


def _scalars(sim, p, g0, c0, samples, wall, wall_prod):
    st = sim.state
    g, c = st.g, st.counters
    d_gg = int(c[C_COLL_GG] - c0[C_COLL_GG])
    d_tg = int(c[C_COLL_TG] - c0[C_COLL_TG])
    d_ev = int(c[C_EVENTS] - c0[C_EVENTS])
    int_e = (g[G_INT_E_GAS] - g0[G_INT_E_GAS]) + (g[G_INT_E_TR] - g0[G_INT_E_TR])
    virial = g[G_VIRIAL] - g0[G_VIRIAL]
    ng = p.gas_particles
    nt = p.tracers
    dof = (ng - 1) if p.all_gas_tracers else ng
    d = p.dimension
    int_sqrt_e = g[G_INT_SQRT_E] - g0[G_INT_SQRT_E]
    # int sqrt(T_gas) dt with T_gas = 2 E_gas/(d dof)
    int_sqrt_t = math.sqrt(2.0 / (float(d) * dof)) * int_sqrt_e
    # Eq. (nut) at T = 1, chi = 1: 4 sqrt(pi) n sigma^2 (spheres), 2 sqrt(pi) n sigma (disks)
    nu_m = (4.0 if d == 3 else 2.0) * SQRT_PI * p.density
    out = {
        "density": p.density,
        "particles": int(p.particles),
        "tracers": nt,
        "box_length": st.L,
        "cell_size": st.w,
        "packing_fraction": p.packing_fraction,
        "critical_length": p.critical_length,
        "md_time": float(g[G_T] - g0[G_T]),
        "physical_time": float(sim.physical_time - (g0[G_TP0] + g0[G_LAMBDA]
                                                     * (g0[G_T] - g0[G_TM0]))),
        "collisions": d_gg + d_tg,
        "events": d_ev,
        "cell_crossings": int(c[C_CROSS] - c0[C_CROSS]),
        "stale_events": int(c[C_STALE] - c0[C_STALE]),
        "rescales": int(c[C_RESCALES] - c0[C_RESCALES]),
        "tc_elastic_collisions": int(c[C_ELASTIC_TC] - c0[C_ELASTIC_TC]),
        "tracer_squeezes": int(c[C_T_SQUEEZES] - c0[C_T_SQUEEZES]),
        "wall_seconds": wall,
        "collisions_per_second": (d_gg + d_tg) / wall_prod if wall_prod > 0 else np.nan,
        "events_per_second": d_ev / wall_prod if wall_prod > 0 else np.nan,
        # P V = (2/d) E + W/(d t) (virial, W the sum of sigma_ij |dp| over the collisions):
        # Z = P/(n_tot T_kin) = 1 + W / (2 int E dt) in any dimension
        "compressibility_factor": 1.0 + virial / (2.0 * int_e) if int_e > 0 else np.nan,
        # counted gas-gas collisions per gas particle relative to nu of Eq. (nut) (chi = 1)
        "gas_collision_frequency_ratio": (2.0 * d_gg / ng) / (nu_m * int_sqrt_t)
        if int_sqrt_t > 0 else np.nan,
        "collision_frequency_ratio": 1.0,
    }
    # tracer collisions in the production run, counted or not (after its quota a tracer goes on)
    run_tr = 2 * d_gg if p.all_gas_tracers else d_tg
    md = out["md_time"]
    out["collisions_per_tracer"] = p.collisions_per_tracer
    out["tracer_collisions_run"] = run_tr
    # extra collisions spent waiting for the slowest tracer (Poisson tail, ~ 4 sqrt(Q) / Q),
    # relative to the E + Q rows every tracer emits (E dropped, see tracer_discard)
    out["tracer_discard"] = p.tracer_discard
    out["stopping_overhead"] = run_tr / p.emitted_rows - 1.0
    out["tracer_collision_frequency"] = run_tr / p.tracers / md if md > 0 else np.nan
    if not p.all_gas_tracers and d_gg > 0:
        # nu0/nu: counted tracer-gas collisions per tracer over gas-gas collisions per gas particle
        out["collision_frequency_ratio"] = (d_tg / nt) / (2.0 * d_gg / ng)
        if st.n_test:
            ie_t = g[G_INT_E_TEST] - g0[G_INT_E_TEST]
        else:
            ie_t = g[G_INT_E_TR] - g0[G_INT_E_TR]
        ie_g = g[G_INT_E_GAS] - g0[G_INT_E_GAS]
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
            # gas collisions per gas particle between the samples equal ds only without real
            # tracers (test particles: ds counts gas-gas collisions only)
            if ds > 0:
                out["cooling_rate"] = -math.log(s1["temperature"] / s0["temperature"]) / ds
    return out


def compile_kernels(tracer_models=TRACER_MODELS) -> float:
    """Compile (or load from Numba's on-disk cache) the kernels of runs with these tracer
    models (the event loop is compiled once per model: the gas alone, whose spheres may be
    tracers, and the gas with test particles), by a tiny run of each; returns the seconds it
    took.  Worker processes forked afterwards inherit the compiled kernels."""
    unknown = sorted(set(tracer_models) - set(TRACER_MODELS))
    if unknown:
        raise ValueError(f"tracer models {unknown}: known are {', '.join(TRACER_MODELS)}")
    t0 = _time.perf_counter()
    tiny = dict(alpha=0.9, alpha0=0.8, mass_ratio=2.0, density=0.05, tracer_collisions=64,
                equilibration=1.0, max_lag=2, msd_max_collisions=2)
    if "real" in tracer_models:
        simulate(EDMDParameters(gas_particles=58, tracers=6, tracer_model="real", **tiny), seed=0)
    if "test" in tracer_models:
        simulate(EDMDParameters(gas_particles=64, tracers=16, tracer_model="test", **tiny), seed=0)
    return _time.perf_counter() - t0
