"""Thermostatted homogeneous DSMC of the HCS with tracer test particles (paper, App. B).

Model
-----
A spatially homogeneous gas of ``gas_particles`` inelastic hard spheres
(mass m, diameter sigma, restitution alpha) is simulated as the N-particle
Markov-jump (Kac) process of the homogeneous Boltzmann equation: no positions,
no cells, no time step.  ``tracers`` test particles (mass m0, diameter sigma0,
restitution alpha0 with the gas) collide only with gas particles, at rate
n pi sigma_bar^2 |g| per gas partner, never with each other, and leave the gas
unchanged (tracer limit).  Collision candidates of the gas and of the tracers
form one merged Poisson stream, so every collision has an exact time, and the
majorants are rigorous bounds (see :mod:`dsmc._kernels`): the only
approximation left is the finite gas (Kac correlations, O(1/N_gas)).

Steady state: global velocity rescaling of the gas (every ``gas_particles``
gas collisions).  For hard spheres a common factor on all velocities only
changes the clock, so the sequence of collisions and every path is exactly
that of the freely cooling HCS; between rescalings the tracers move with
their physical, constant velocities (tracked lazily in "epoch" units), so a
free path is exactly the straight flight of the HCS and depends on no time
step.  This is the anti-drag Gaussian thermostat of App. B without its
integration: that thermostat's force (zeta/2) m v makes every velocity grow
between collisions by the factor by which the cooling shrinks it, i.e. it
rescales the HCS to a constant temperature; here the rescaling is applied to the
gas directly, exactly, with no drift error.
Velocities reported in the events are the thermostat-frame (scaled)
velocities v sqrt(T_ref/T(t)), T(t) the gas's instantaneous temperature, so
their statistics are stationary.

Physical time.  The kernels integrate the Poisson stream in the clock of the current
(rescaled) velocities; every rescale multiplies all gas velocities by a factor lambda, and
the product Lambda of all factors so far relates them to the physical ones, v_phys =
v_current / Lambda, so a step dt of that clock is a physical time Lambda dt (rates are
proportional to speeds).  The tracers move with their physical velocities on that physical
clock (``F_W``, "epoch units"), and every event carries its physical time in it.
:meth:`DSMCSimulation.start_physical_clock` sets t = 0 at the current state and measures t
in units of the gas's mean free time tau(0) = 1/nu(0) at t = 0: t = nu_M f0 W (nu_M of the
dimension, below), f0 = sqrt(T_current/T_ref) at t = 0; the physical temperature is T(t)/T(0) =
(f(t)/(Lambda(t) f0))^2 with Lambda = 1 at t = 0 (docs/dsmc.md, "Physical time"; Haff's law
in this clock is tested).

Hard disks (``dimension=2``): the same process in the plane.  The collision rate per
partner is n sigma_bar |g| B1 with B1 = 2 (the rate of spheres has n pi sigma_bar^2),
the contact direction is drawn on the circle with the weight (sigma.g) Theta(sigma.g),
and positions and velocities stay 3-vectors with z = 0, so the events and their
analysis are those of spheres.

Units (also written to every output file, :func:`units`)
---------------------------------------------------------
m = sigma = 1; gas temperature held at T_ref = 1/2 (T = m<v^2>/d), so
v_th = sqrt(2T/m) = 1; the gas Maxwell mean free path ell = 1 is the unit of length
(positions): number density n = 1/(sqrt(2) pi) for spheres (ell = 1/(sqrt2 pi n sigma^2)),
n = 1/(2 sqrt(2)) per unit area for disks (ell = 1/(2 sqrt2 n sigma)); event times in units
of the Maxwellian mean free time 1/nu_M of the gas at T_ref (nu_M = 4 sqrt(pi) n sigma^2
sqrt(T/m) = 2/sqrt(pi) for spheres, nu_M = 2 sqrt(pi) n sigma sqrt(T/m) = sqrt(pi)/2 for
disks, in ell/v_th units: the mean speed over ell in both).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

import theory
from analysis import CollisionEvents, ReplicaResult, TracerAccumulator

from . import _kernels as K
from .parameters import MIN_CHUNK_EVENTS, DSMCParameters, check_int

__all__ = ["DSMCState", "DSMCSimulation", "simulate", "expected_collisions", "compile_kernels",
           "UNITS", "units", "maxwell_frequency", "initial_state"]

T_REF = 0.5
DENSITY = 1.0 / (math.sqrt(2.0) * math.pi)   # spheres: n sigma^3
NU_MAXWELL = 2.0 / math.sqrt(math.pi)      # spheres: nu_M at T_ref, in v_th / ell
TAU_MAXWELL = 1.0 / NU_MAXWELL             # mean free time 1/nu_M, in ell / v_th
DISK_DENSITY = 1.0 / (2.0 * math.sqrt(2.0))   # disks: n sigma^2
DISK_NU_MAXWELL = math.sqrt(math.pi) / 2.0    # disks: nu_M at T_ref, in v_th / ell

UNITS = {
    "mass": "gas particle mass m = 1",
    "length": "Maxwell mean free path of the gas, ell = 1/(sqrt(2) pi n sigma^2) = 1 (sigma = 1)",
    "velocity": "thermal velocity v_th = sqrt(2 T/m) = 1 of the gas (T held at 1/2)",
    "time": "Maxwellian mean free time 1/nu of the gas, nu = 4 sqrt(pi) n sigma^2 sqrt(T/m)",
    "temperature": "gas temperature T = 1/2 (thermostat frame)",
    "density": "n sigma^3 = 1/(sqrt(2) pi) (irrelevant: homogeneous dilute gas, chi = 1)",
}
DISK_UNITS = dict(
    UNITS,
    length="Maxwell mean free path of the gas, ell = 1/(2 sqrt(2) n sigma) = 1 (sigma = 1, the "
           "disk diameter)",
    time="Maxwellian mean free time 1/nu of the gas, nu = 2 sqrt(pi) n sigma sqrt(T/m)",
    temperature="gas temperature T = m<v^2>/2 = 1/2 (thermostat frame)",
    density="n sigma^2 = 1/(2 sqrt(2)) per unit area (irrelevant: homogeneous dilute gas, "
            "chi = 1)",
)


def units(dimension: int = 3) -> dict:
    """The units of a run in ``dimension`` 3 (spheres, :data:`UNITS`) or 2 (disks)."""
    return dict(UNITS if theory.check_dimension(dimension) == 3 else DISK_UNITS)


def maxwell_frequency(dimension: int = 3) -> float:
    """nu_M of the gas at T_ref in units of v_th/ell (the time unit of the events is 1/nu_M)."""
    return NU_MAXWELL if theory.check_dimension(dimension) == 3 else DISK_NU_MAXWELL


@dataclass
class DSMCState:
    """Everything a DSMC run is: arrays the kernels update in place.

    gas_velocity (N_gas, 3), gas_speed (N_gas,): gas velocities in *current*
    units (rescaled to T_ref every ``gas_particles`` gas collisions);
    tracer_velocity (N_tr, 3), tracer_speed (N_tr,): tracer velocities in
    *epoch* units (current = LAMBDA x epoch); tracer_position (N_tr, 3):
    unwrapped positions (ell), valid at tracer_clock; tracer_clock (N_tr,):
    epoch-unit physical time of each tracer's last position update;
    fs, ic: scalar state and counters (slots ``F_*``, ``I_*`` of dsmc._kernels);
    rng: the generator state; params: the kernel's physical constants (slots ``P_*``);
    tracer_active (N_tr,): permutation of the tracers whose first
    ``ic[I_ACTIVE]`` entries are the ones still colliding; tracer_count (N_tr,):
    collisions of each tracer since the quota ``ic[I_QUOTA]`` was set (a
    tracer is frozen when it reaches the quota; 0 = no quota).
    """

    gas_velocity: np.ndarray
    gas_speed: np.ndarray
    tracer_velocity: np.ndarray
    tracer_speed: np.ndarray
    tracer_position: np.ndarray
    tracer_clock: np.ndarray
    fs: np.ndarray
    ic: np.ndarray
    rng: np.ndarray
    params: np.ndarray = field(repr=False)
    tracer_active: np.ndarray = field(repr=False, default=None)
    tracer_count: np.ndarray = field(repr=False, default=None)
    tracer_frozen_velocity: np.ndarray = field(repr=False, default=None)

    def __post_init__(self):
        nt = self.tracer_speed.shape[0]
        if self.tracer_active is None:
            self.tracer_active = np.arange(nt, dtype=np.int64)
        if self.tracer_count is None:
            self.tracer_count = np.zeros(nt, dtype=np.int64)
        if self.tracer_frozen_velocity is None:
            self.tracer_frozen_velocity = np.zeros((nt, 3))

    def set_quota(self, quota: int) -> None:
        """Reactivate every tracer, each to collect exactly ``quota`` more collisions (0: no limit).

        Each tracer frozen by the previous quota resumes from its last collision
        with the thermostat-frame velocity it had there, converted to the gas's current
        temperature: the gas is stationary in those units, so the resumed sequence
        continues the frozen one exactly
        in distribution, and every tracer's next flight starts at a collision
        (not at a common time, which would select a length-biased flight).
        Tracers still active keep their running flight: call this when every
        tracer has reached the previous quota (``active_tracers == 0``) for
        sequences that all start at a collision.
        """
        n_act = int(self.ic[K.I_ACTIVE])
        if self.ic[K.I_QUOTA] > 0 and n_act < self.tracer_active.shape[0]:
            frozen = self.tracer_active[n_act:]
            lam = self.fs[K.F_LAMBDA]
            time_factor = math.sqrt(self.fs[K.F_E2] / self.fs[K.F_E2REF])
            v = self.tracer_frozen_velocity[frozen] * (time_factor / lam)
            self.tracer_velocity[frozen] = v
            self.tracer_speed[frozen] = np.sqrt((v ** 2).sum(axis=1))
            # (a tracer-unit renormalisation during the freeze may have moved the
            # frozen positions along their old flights; no path uses them: the
            # next collision is the first counted one, the origin of the paths)
            self.tracer_clock[frozen] = self.fs[K.F_W]
            self.fs[K.F_UMAX] = self.tracer_speed.max()
        self.tracer_active[:] = np.arange(self.tracer_active.shape[0])
        self.tracer_count[:] = 0
        self.ic[K.I_ACTIVE] = self.tracer_active.shape[0]
        self.ic[K.I_QUOTA] = int(quota)
        self.fs[K.F_ACTIVE_TIME] = 0.0
        self.fs[K.F_ACTIVE_SINCE] = self.fs[K.F_TIME]

    @property
    def active_tracers(self) -> int:
        return int(self.ic[K.I_ACTIVE])

    @property
    def dimension(self) -> int:
        """3 (hard spheres) or 2 (hard disks: every z component is 0)."""
        return int(self.params[K.P_DIMENSION])

    @property
    def tracer_exposure(self) -> float:
        """Integral of the active tracer count over time (units 1/nu_M) since set_quota."""
        return float(self.fs[K.F_ACTIVE_TIME]) * maxwell_frequency(self.dimension)

    @property
    def gas_collisions(self) -> int:
        return int(self.ic[K.I_GAS])

    @property
    def tracer_collisions(self) -> int:
        return int(self.ic[K.I_TR])

    @property
    def time(self) -> float:
        """Thermostat-frame time in units of 1/nu_M."""
        return float(self.fs[K.F_TIME]) * maxwell_frequency(self.dimension)

    def moments(self, mass_ratio: float):
        """(gas a2, T0/T, active tracers) now: a2 = (d/(d+2))<c^4>/<c^2>^2 - 1 (the fourth
        cumulant in d dimensions: 3/5 for spheres, 1/2 for disks), T0/T = m0<V^2>/(m<v^2>)
        with m = 1 over the active tracers (NaN if none)."""
        n_act = self.active_tracers
        s2, s4, t2 = K.moments(self.gas_velocity, self.tracer_velocity, self.fs[K.F_LAMBDA],
                               self.tracer_active, n_act)
        n = self.gas_speed.shape[0]
        d = self.dimension
        a2 = d / (d + 2.0) * (s4 / n) / (s2 / n) ** 2 - 1.0
        ratio = mass_ratio * (t2 / n_act) / (s2 / n) if n_act else float("nan")
        return a2, ratio, float(n_act)


def initial_state(params: DSMCParameters, seed: int) -> DSMCState:
    """Maxwellian gas at T_ref (zero total momentum) and Maxwellian tracers at T_ref, at the
    origin."""
    rng = K.seed_rng(np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF))
    ng, nt, d = params.gas_particles, params.tracers, params.dimension
    gv = K.maxwellian(rng, ng, T_REF, d)
    gv -= gv.mean(axis=0)
    tv = K.maxwellian(rng, nt, T_REF / params.mass_ratio, d)
    fs = np.zeros(K.N_F)
    ic = np.zeros(K.N_I, dtype=np.int64)
    fs[K.F_LAMBDA] = 1.0
    fs[K.F_E2REF] = float(d) * ng * T_REF
    sigma_bar = 0.5 * (1.0 + params.size_ratio)
    mu = 1.0 / (1.0 + params.mass_ratio)
    # rescale period: 2 collisions per particle (exact, so only cost matters); the
    # blocked variant measures its step in mean free times at T_ref, so keep T close.
    every = ng if params.dt == 0 else max(1, ng // 20)
    kparams = np.zeros(K.N_P)
    if d == 3:   # n B1 sigma^(d-1), B1 = pi
        kparams[K.P_GAS_RATE] = DENSITY * math.pi
        kparams[K.P_TRACER_RATE] = DENSITY * math.pi * sigma_bar ** 2
    else:        # B1 = 2
        kparams[K.P_GAS_RATE] = DISK_DENSITY * 2.0
        kparams[K.P_TRACER_RATE] = DISK_DENSITY * 2.0 * sigma_bar
    kparams[K.P_HALF_1PA] = 0.5 * (1.0 + params.alpha)
    kparams[K.P_MU_1PA0] = mu * (1.0 + params.alpha0)
    kparams[K.P_RESCALE_EVERY] = float(every)
    kparams[K.P_DIMENSION] = float(d)
    # One row per particle: a candidate touches one cache line per particle instead of
    # one per array.  The state's arrays are views into these rows.
    gas_rows = np.zeros((ng, K.GAS_COLUMNS))
    gas_rows[:, K.GAS_VELOCITY] = gv
    tracer_rows = np.zeros((nt, K.TRACER_COLUMNS))
    tracer_rows[:, K.TRACER_VELOCITY] = tv
    st = DSMCState(gas_rows[:, K.GAS_VELOCITY], gas_rows[:, K.GAS_SPEED],
                   tracer_rows[:, K.TRACER_VELOCITY], tracer_rows[:, K.TRACER_SPEED],
                   tracer_rows[:, K.TRACER_POSITION], tracer_rows[:, K.TRACER_CLOCK],
                   fs, ic, rng, kparams)
    st.set_quota(0)  # every tracer active (the bound below covers the active ones)
    st.fs[K.F_E2] = 1.0  # rescale() recomputes it; sets speeds, bounds and the next rescale
    K.rescale(*K.rescale_arguments(st).values())
    st.ic[K.I_RESCALES] = 0
    st.ic[K.I_NEXT_RESCALE] = every
    return st


class DSMCSimulation:
    """One DSMC replica: its state and the merged collision stream that advances it.

    Parameters
    ----------
    params : DSMCParameters
    seed : int
        Fixes the run bit for bit (the generator's state is part of ``state``).
    buffer_events : int, optional
        Tracer events per kernel call at most, i.e. per chunk handed to ``on_events``
        (default ``params.chunk``).

    ``state`` is the :class:`DSMCState` (Maxwellian start, every tracer active, no
    quota).  :meth:`advance` runs the stream; a quota (:meth:`set_quota`) makes every
    tracer stop at a number of collisions of its own, so that sequences are selected
    by count, not by a common time.  :func:`simulate` is one replica made of these.
    """

    def __init__(self, params: DSMCParameters, seed: int, *, buffer_events: int | None = None):
        if not isinstance(params, DSMCParameters):
            raise ValueError(f"params must be a DSMCParameters, got {type(params).__name__}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ValueError(f"seed must be an integer; got {seed!r}")
        if buffer_events is not None:
            check_int("buffer_events", buffer_events, 1)
        self.params = params
        self.seed = int(seed)
        self.state = initial_state(params, seed)
        self._chunk = int(buffer_events or params.chunk)
        self._buffer = CollisionEvents.empty(self._chunk + params.buffer_headroom)
        self._clock = np.zeros(len(self._buffer))
        self._clock_scale = None    # nu_M f0: epoch-unit physical time -> units of tau(0)
        self._renormalisations = 0

    tracer_collisions = property(lambda self: self.state.tracer_collisions,
                                 doc="Tracer-gas collisions since the start (transients included).")
    gas_collisions = property(lambda self: self.state.gas_collisions,
                              doc="Gas-gas collisions since the start.")
    time = property(lambda self: self.state.time,
                    doc="Thermostat-frame time since the start, in units of 1/nu_M.")
    active_tracers = property(lambda self: self.state.active_tracers,
                              doc="Tracers that have not reached the quota (all without one).")

    def start_physical_clock(self) -> None:
        """Physical time t = 0 now: :attr:`physical_time` counts from here in units of the gas's
        mean free time tau(0) = 1/nu(0) at this moment (nu the Maxwellian collision frequency
        of Eq. nut at the gas's temperature T(0) now).

        Brings every tracer's position up to now and the tracer units to Lambda = 1 (no path
        changes), so that the epoch clock starts at 0 and no tracer-unit renormalisation
        (Lambda > 1e100) can happen before t ~ 1e100 t_zeta.
        """
        st = self.state
        lam = st.fs[K.F_LAMBDA]
        st.tracer_position[:] = self.tracer_positions()
        st.tracer_velocity[:] *= lam
        st.tracer_speed[:] *= lam
        st.tracer_clock[:] = 0.0
        st.fs[K.F_UMAX] *= lam
        st.fs[K.F_W] = 0.0
        st.fs[K.F_LAMBDA] = 1.0
        self._f0 = math.sqrt(st.fs[K.F_E2] / st.fs[K.F_E2REF])
        self._clock_scale = maxwell_frequency(self.params.dimension) * self._f0
        self._renormalisations = int(st.ic[K.I_RENORM])

    def tracer_positions(self) -> np.ndarray:
        """Every tracer's unwrapped position now (ell), mid-flight: its position at its last
        update plus its physical velocity times the physical time since (for active tracers;
        a frozen one resumes from its last collision, see :meth:`DSMCState.set_quota`)."""
        st = self.state
        return st.tracer_position + st.tracer_velocity * (st.fs[K.F_W] - st.tracer_clock)[:, None]

    @property
    def physical_time(self) -> float:
        """Physical HCS time since :meth:`start_physical_clock`, in units of tau(0)."""
        self._check_clock()
        return float(self.state.fs[K.F_W] * self._clock_scale)

    @property
    def physical_temperature(self) -> float:
        """T(t)/T(0) of the gas at :attr:`physical_time` (Haff's law: 1/(1 + t/t_zeta)^2)."""
        self._check_clock()
        st = self.state
        f = math.sqrt(st.fs[K.F_E2] / st.fs[K.F_E2REF])
        return float((f / (st.fs[K.F_LAMBDA] * self._f0)) ** 2)

    def _check_clock(self):
        if self._clock_scale is None:
            raise ValueError("the physical clock is not started (start_physical_clock)")
        if int(self.state.ic[K.I_RENORM]) != self._renormalisations:  # pragma: no cover
            # Lambda would have to grow by 1e100 after the start
            raise RuntimeError("the tracer units were renormalised after the physical clock "
                               "started: its times are no longer valid")

    def set_quota(self, quota: int) -> None:
        """Every tracer collects exactly ``quota`` more collisions, then stops (0: no limit);
        see :meth:`DSMCState.set_quota`."""
        check_int("quota", quota, 0)
        self.state.set_quota(quota)

    def thermalize_tracers(self) -> None:
        """Fresh Maxwellian tracer velocities at the gas's current temperature, positions at 0.

        Needed after a gas-only stretch: tracers that do not collide keep their
        physical velocities while the gas cools (and is rescaled), so relative to
        the gas they heat up by the rescale factor.
        """
        st, p = self.state, self.params
        lam = st.fs[K.F_LAMBDA]
        t_now = st.fs[K.F_E2] / (float(p.dimension) * p.gas_particles)
        v = K.maxwellian(st.rng, p.tracers, t_now / p.mass_ratio, p.dimension)
        st.tracer_velocity[:] = v / lam
        st.tracer_speed[:] = np.sqrt((st.tracer_velocity ** 2).sum(axis=1))
        st.tracer_position[:] = 0.0
        st.tracer_clock[:] = st.fs[K.F_W]
        st.fs[K.F_UMAX] = st.tracer_speed.max()

    def advance(self, *, tracer_collisions: int | None = None, gas_collisions: int | None = None,
                gas_only: bool = False, on_events=None, on_timed_events=None) -> int:
        """Run the stream until a total tracer or gas collision count, or until no tracer is active.

        Stops at the first of: ``tracer_collisions`` tracer collisions in total,
        ``gas_collisions`` gas collisions in total (both counted from the start, as
        the properties of the same names), every tracer at its quota.  A stop falls
        on a collision (the time-stepped variant, ``params.dt > 0``, stops at the
        end of a step and may pass the counts).  ``gas_only``: the tracers do not
        collide meanwhile (they do not move either: call :meth:`thermalize_tracers`
        after a gas-only stretch).  ``on_events(chunk)`` receives every chunk of
        tracer collision events (a :class:`CollisionEvents` view of at most
        ``buffer_events`` rows, times in units of 1/nu_M; copy it to keep it); without
        it no event is written.  ``on_timed_events(chunk, physical_time)`` receives the same
        chunks with every row's :attr:`physical_time` (units of tau(0); needs
        :meth:`start_physical_clock`).  Returns the tracer collisions done by this call.
        """
        st = self.state
        big = 1 << 62
        tstop = big if tracer_collisions is None else int(tracer_collisions)
        gstop = big if gas_collisions is None else int(gas_collisions)
        if gas_only and gas_collisions is None:
            raise ValueError("advance(gas_only=True) needs gas_collisions=")
        if tracer_collisions is None and gas_collisions is None and st.ic[K.I_QUOTA] == 0:
            raise ValueError("advance needs tracer_collisions=, gas_collisions= or a tracer "
                             "quota (set_quota)")
        emit = on_events is not None or on_timed_events is not None
        if on_timed_events is not None:
            self._check_clock()
        buf = self._buffer
        nu_m = maxwell_frequency(self.params.dimension)
        step = self.params.dt * (1.0 / nu_m) if self.params.dt > 0 else None
        kernel = K.advance if step is None else K.advance_blocked
        tracer_rate = st.params[K.P_TRACER_RATE]
        if gas_only:
            st.params[K.P_TRACER_RATE] = 0.0
        done = 0
        try:
            while (st.tracer_collisions < tstop and st.gas_collisions < gstop
                   and st.active_tracers > 0):
                max_gas = big if gas_collisions is None else gstop - st.gas_collisions
                args = K.advance_arguments(st, buf, min(self._chunk, tstop - st.tracer_collisions),
                                           max_gas, emit, step, self._clock)
                k = kernel(*args.values())
                if k > len(buf):  # pragma: no cover - guarded by the headroom
                    raise RuntimeError("event buffer overflow in the blocked DSMC variant")
                done += k
                if emit and k:
                    ev = buf.head(k)
                    ev.time[:] *= nu_m
                    if on_events is not None:
                        on_events(ev)
                    if on_timed_events is not None:
                        self._check_clock()
                        on_timed_events(ev, self._clock[:k] * self._clock_scale)
        finally:
            st.params[K.P_TRACER_RATE] = tracer_rate
        return done


def _stopping_overhead(collisions_per_tracer: float) -> float:
    """Expected extra fraction of run time spent waiting for the slowest tracer to reach its
    quota Q of collisions (the Poisson tail of the last of many tracers, ~ 4/sqrt(Q))."""
    return 4.0 / math.sqrt(max(1.0, collisions_per_tracer))


#: Progress weight of a collision of the gas-alone transient: it has no tracer candidates and
#: no events to analyse, and costs about a third of a collision of the later phases (measured
#: per collision in one process at alpha = 0.8, 20000 gas particles).
GAS_ONLY_WORK = 1.0 / 3.0


def expected_collisions(params: DSMCParameters, tracer_collisions: int) -> float:
    """Estimated work of one replica counting ``tracer_collisions`` tracer collisions, in the
    unit in which :func:`simulate` reports progress: collisions of any kind (gas-gas and
    tracer-gas, both transients included), those of the gas-alone transient weighted by
    :data:`GAS_ONLY_WORK`.  Good to ~20 % (the Maxwellian frequency ratio nu0/nu, Eq.
    Upsilon-def, and a Poisson model of the slowest tracer)."""
    p = params
    gas_eq = GAS_ONLY_WORK * math.ceil(p.equilibration * p.gas_particles / 2)
    # gas collisions per tracer collision: (N_gas nu / 2) / (N_tr nu0)
    per = p.gas_particles / (2.0 * p.tracers * float(
        theory.upsilon(p.alpha, p.alpha0, p.mass_ratio, p.size_ratio, dimension=p.dimension)))
    quota_eq = max(1, math.ceil(p.tracer_equilibration_per_tracer))
    quota = tracer_collisions // p.tracers
    total = gas_eq
    if p.msd_times is not None:
        # the time run and its transient: no quota, all tracers collide until the end
        timed = p.tracer_equilibration_per_tracer + float(theory.tracer_collisions(
            p.msd_times[-1], p.alpha, p.alpha0, p.mass_ratio, p.size_ratio))
        total += p.tracers * timed * (1.0 + per)
        quota_eq = 1
    for q in (quota_eq, quota):
        # a tracer that has its quota is frozen: only the gas goes on while the last finish
        total += p.tracers * q * (1.0 + per * (1.0 + _stopping_overhead(q)))
    return float(total)


def simulate(params: DSMCParameters, seed: int, tracer_collisions: int, progress=None,
             accumulator_options: dict | None = None):
    """One replica: equilibrate, then count Q = ``tracer_collisions // tracers`` collisions
    of every tracer (Q x tracers in all; a tracer that has its Q is frozen, so
    no tracer's sequence is cut at a common time, see :func:`dsmc._kernels.advance`).

    Returns an :class:`analysis.ReplicaResult` (unpacks as ``accumulator, scalars``): the
    analysis TracerAccumulator fed with every counted event, and a dict of run scalars
    (temperature_ratio and a2 with first/second-half values, the counted collision
    frequencies, counts, acceptance, timings).  ``progress(n)`` is called as the run goes
    with the work done since the last call: collisions of any kind, transients included,
    those of the gas-alone transient weighted by :data:`GAS_ONLY_WORK`
    (:func:`expected_collisions` estimates the total).
    """
    if not isinstance(params, DSMCParameters):
        raise ValueError(f"params must be a DSMCParameters, got {type(params).__name__}")
    check_int("tracer_collisions", tracer_collisions, 1)
    need = params.min_tracer_collisions()
    if tracer_collisions < need:
        raise ValueError(
            f"tracer_collisions={tracer_collisions} per replica is too few for max_lag K="
            f"{params.max_lag} with {params.tracers} tracers: each tracer needs more than K "
            f"counted collisions (>= {need}); raise tracer_collisions, or lower tracers or max_lag")
    t_start = _time.perf_counter()
    # a chunk of at most 1/32 of the counted events, so that the T0/T and a2 samples
    # taken after every chunk are many
    chunk = max(MIN_CHUNK_EVENTS, min(params.chunk, tracer_collisions // 32 + 1))
    sim = DSMCSimulation(params, seed, buffer_events=chunk)
    state = sim.state
    opts = dict(max_lag=params.max_lag, msd_max_collisions=params.msd_max_collisions,
                discard=params.discard, msd_times=params.msd_times)
    opts.update(accumulator_options or {})
    acc = TracerAccumulator(params.tracers, **opts)
    reported = [0.0]
    # transient 1: the gas alone (no tracer candidates), collisions per gas particle
    n_eq_gas = int(math.ceil(params.equilibration * params.gas_particles / 2))

    def report():
        if progress is not None:
            gas_only = min(sim.gas_collisions, n_eq_gas)
            done = (GAS_ONLY_WORK * gas_only + sim.gas_collisions - gas_only
                    + sim.tracer_collisions)
            progress(done - reported[0])
            reported[0] = done

    block = max(1, n_eq_gas // 8)
    gas_samples = []
    while sim.gas_collisions < n_eq_gas:
        sim.advance(gas_collisions=min(sim.gas_collisions + block, n_eq_gas), gas_only=True)
        gas_samples.append(state.moments(params.mass_ratio))
        report()
    sim.thermalize_tracers()
    timed = {}
    if params.msd_times is not None:
        timed = _time_run(sim, acc, params, chunk, report)
    # transient 2: gas and tracers, the same number of collisions for every tracer
    # (>= 1, so that every counted sequence starts at a collision, see set_quota; after
    # the time run the tracers are at their HCS distributions already: 1)
    sim.set_quota(1 if timed else max(1, int(math.ceil(params.tracer_equilibration_per_tracer))))
    while sim.active_tracers > 0:
        sim.advance(tracer_collisions=sim.tracer_collisions + chunk)
        report()
    quota = tracer_collisions // params.tracers
    sim.set_quota(quota)
    eq_samples = [state.moments(params.mass_ratio)]
    t_eq = _time.perf_counter()
    gas0, tr0, time0 = sim.gas_collisions, sim.tracer_collisions, sim.time
    cand0 = state.ic.copy()
    samples = []
    counted = 0
    while sim.active_tracers > 0:
        counted += sim.advance(tracer_collisions=sim.tracer_collisions + chunk,
                               on_events=acc.accumulate)
        samples.append(state.moments(params.mass_ratio) + (counted / params.tracers,))
        report()
    t_end = _time.perf_counter()

    samples = np.array(samples)
    half = len(samples) // 2
    # T0/T is a time average: from the samples taken while every tracer was still
    # active (the ones left at the end are those that collided least, the slow
    # ones) and after the first E collisions per tracer (every tracer starts the
    # counted run just after a collision, with a post-collision, i.e. fast-biased,
    # velocity; E = the tracer transient, 10 max(1, m0/m)).
    skip = min(params.tracer_equilibration_per_tracer, 0.25 * quota)
    active = samples[:, 2] == params.tracers
    full = samples[active & (samples[:, 3] >= skip)]
    if len(full) < 2:
        full = samples[active] if active.sum() >= 2 else samples[:1]
    fhalf = len(full) // 2

    def t_ratio(rows):
        return float(rows[:, 1].mean()) if len(rows) else float("nan")

    elapsed = sim.time - time0
    d_gas = sim.gas_collisions - gas0
    d_tr = sim.tracer_collisions - tr0
    dc = state.ic - cand0
    nu = 2.0 * d_gas / (params.gas_particles * elapsed)    # per gas particle, units nu_M
    nu0 = d_tr / state.tracer_exposure    # per active tracer
    wall = t_end - t_start
    scalars = {
        "temperature_ratio": t_ratio(full),
        "temperature_ratio_first_half": t_ratio(full[:fhalf]),
        "temperature_ratio_second_half": t_ratio(full[fhalf:]),
        "a2": float(samples[:, 0].mean()),
        "a2_first_half": float(samples[:half, 0].mean()) if half else float("nan"),
        "a2_second_half": float(samples[half:, 0].mean()),
        "a2_end_of_gas_equilibration": float(gas_samples[-1][0]) if gas_samples else float("nan"),
        "a2_end_of_equilibration": float(eq_samples[-1][0]),
        "temperature_ratio_end_of_equilibration": float(eq_samples[-1][1]),
        "collision_frequency": nu,
        "tracer_collision_frequency": nu0,
        "collision_frequency_ratio": nu0 / nu,
        "gas_collisions": int(d_gas),
        "counted_tracer_collisions": int(d_tr),
        "collisions_per_tracer": int(quota),
        "equilibration_gas_collisions": int(gas0 - timed.get("msd_time_gas_collisions", 0)),
        "equilibration_tracer_collisions": int(tr0
                                               - timed.get("msd_time_tracer_collisions", 0)),
        "elapsed_time": elapsed,
        "gas_acceptance": float(dc[K.I_GAS] / max(1, dc[K.I_CAND_GAS])),
        "tracer_acceptance": float(dc[K.I_TR] / max(1, dc[K.I_CAND_TR])),
        "majorant_violations": int(state.ic[K.I_VIOLATIONS]),
        "rescales": int(state.ic[K.I_RESCALES]),
        "replica_wall_seconds": wall,
        "equilibration_seconds": t_eq - t_start,
        "replica_collisions_per_second": float((sim.gas_collisions + sim.tracer_collisions)
                                               / wall),
    }
    series = {}
    if timed:
        series = {k: timed.pop(k) for k in ("haff_time", "haff_temperature")}
        scalars.update(timed)
    return ReplicaResult(acc, scalars, series)


def _time_run(sim, acc, params, chunk, report) -> dict:
    """The time run: tracers and gas at their HCS distributions, every tracer mid-flight at
    t = 0; R(t) and N(t) of every tracer until t >= msd_times[-1] (units of tau(0)).

    The transient before it runs by total count without a quota (E collisions per tracer
    on average, E = the tracer transient), so that at t = 0 the flights in progress are
    those of the stationary state (not all starting at a collision).  Returns the run's
    scalars and the (t, T(t)/T(0)) samples of the gas taken after every chunk.
    """
    sim.set_quota(0)
    n_eq = int(math.ceil(params.tracer_equilibration_per_tracer * params.tracers))
    stop = sim.tracer_collisions + n_eq
    while sim.tracer_collisions < stop:
        sim.advance(tracer_collisions=min(stop, sim.tracer_collisions + chunk))
        report()
    a2, ratio, _ = sim.state.moments(params.mass_ratio)
    g0, t0 = sim.gas_collisions, sim.tracer_collisions
    sim.start_physical_clock()
    acc.set_time_origin(sim.tracer_positions(), 0.0)
    t_end = params.msd_times[-1]
    times, temps = [0.0], [1.0]
    while sim.physical_time < t_end:
        sim.advance(tracer_collisions=sim.tracer_collisions + chunk,
                    on_timed_events=acc.accumulate_timed)
        times.append(sim.physical_time)
        temps.append(sim.physical_temperature)
        report()
    acc.observe_positions(sim.tracer_positions(), sim.physical_time)
    return {"msd_time_origin_temperature_ratio": float(ratio),
            "msd_time_origin_a2": float(a2),
            "msd_time_end": float(sim.physical_time),
            "msd_time_end_temperature": float(sim.physical_temperature),
            "msd_time_gas_collisions": int(sim.gas_collisions - g0),
            "msd_time_tracer_collisions": int(sim.tracer_collisions - t0),
            "haff_time": np.array(times), "haff_temperature": np.array(temps)}


def compile_kernels() -> float:
    """Compile (or load from Numba's on-disk cache) the kernels of a run, by a tiny run of
    distinct tracers; returns the seconds it took.  Worker processes forked afterwards
    inherit the compiled kernels."""
    t0 = _time.perf_counter()
    p = DSMCParameters(alpha=0.9, alpha0=0.8, mass_ratio=2.0, gas_particles=100, tracers=2,
                       max_lag=2, msd_max_collisions=2, equilibration=1.0,
                       tracer_equilibration=1.0)
    simulate(p, seed=0, tracer_collisions=64)
    return _time.perf_counter() - t0
