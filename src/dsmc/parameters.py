"""The parameters of one DSMC replica, validated, and the memory a replica needs."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

import theory
from analysis import (CollisionEvents, TracerAccumulator, check_msd_times,
                      equilibration_collisions, msd_times_record)
from analysis.machine import physical_memory

from . import _kernels as K

__all__ = ["DSMCParameters", "memory_estimate", "physical_memory", "DEFAULT_CHUNK_EVENTS",
           "MIN_CHUNK_EVENTS"]

#: m0/m and sigma0/sigma a simulation accepts.  The closed forms take any positive ratio, but
#: beyond these the tracer's collision rate or speed differs from the gas's by a factor 10^3 or
#: more, and a replica would spend its time on one kind of collision only.
SIMULATED_RATIO_RANGE = (1e-3, 1e3)
#: Smallest step of the time-stepped variant, in mean free times: a smaller one costs more than
#: 10^3 kernel calls per mean free time and approaches the exact scheme, dt = 0.
MIN_TIME_STEP = 1e-3

DEFAULT_CHUNK_EVENTS = 1 << 15   # events per kernel call: a buffer that stays in cache
MIN_CHUNK_EVENTS = 1024          # the smallest chunk simulate() uses (whatever chunk_events)


@dataclass(frozen=True)
class DSMCParameters:
    """One DSMC point; validated on construction (ValueError names the parameter).

    Parameters
    ----------
    alpha, alpha0 : float in (0, 1]
        Gas-gas and tracer-gas coefficients of normal restitution.
    mass_ratio, size_ratio : float > 0
        m0/m and sigma0/sigma.
    gas_particles : int >= 100
        N_gas.  The only bias of the scheme is O(1/N_gas) (see validation/dsmc_convergence.py).
    tracers : int >= 1
        Test particles per replica.
    max_lag, msd_max_collisions : int
        Options of the analysis accumulator (K and the largest MSD window).
    equilibration : float
        Transient of the gas alone, in collisions per gas particle (default 30:
        a2 relaxes in ~10-20).
    tracer_equilibration : float or None
        Then a transient of gas and tracers, in collisions per tracer; None =
        auto, 10 max(1, m0/m) (a heavy tracer forgets its velocity in ~m0/m
        collisions).  Nothing of either transient is counted.
    discard : int
        Further per-tracer discard E handed to the accumulator (default 0).
    dt : float >= 0
        0 (default): the exact merged stream.  > 0: the time-stepped "blocked"
        variant (gas updated in blocks of dt mean free times, tracers against
        the frozen gas), only for the convergence study.
    chunk_events : int or None
        Events per kernel call (the buffer handed to the accumulator); None =
        DEFAULT_CHUNK_EVENTS (2^15): a buffer that stays in cache while the kernel
        fills it, against the accumulator's work per chunk.
    dimension : 2 or 3
        3 (default): hard spheres.  2: hard disks (diameter sigma, positions and velocities
        3-vectors with z = 0); the units change with it (:func:`dsmc.simulation.units`).
    msd_times : tuple of float or None
        Physical HCS times t, in units of the gas's mean free time tau(0) = 1/nu(0) at the
        time origin t = 0, at which <R^2(t)> and <N(t)> are measured (strictly increasing,
        > 0; see :func:`analysis.log_time_grid`).  None (default): no time run.

    A point whose :func:`memory_estimate` exceeds the machine's memory
    (:func:`physical_memory`) is refused.
    """

    alpha: float
    alpha0: float
    mass_ratio: float = 1.0
    size_ratio: float = 1.0
    gas_particles: int = 20000
    tracers: int = 10000
    max_lag: int = 192
    msd_max_collisions: int = 256
    equilibration: float = 30.0
    tracer_equilibration: float | None = None
    discard: int = 0
    dt: float = 0.0
    chunk_events: int | None = None
    dimension: int = 3
    msd_times: tuple | None = None

    def __post_init__(self):
        theory.check_point(self.alpha, self.alpha0, self.mass_ratio, self.size_ratio,
                           dimension=self.dimension)
        object.__setattr__(self, "dimension", theory.check_dimension(self.dimension))
        _check_simulated_ranges(self)
        check_int("gas_particles", self.gas_particles, 100)
        check_int("tracers", self.tracers, 1)
        check_int("max_lag", self.max_lag, 1)
        check_int("msd_max_collisions", self.msd_max_collisions, 1)
        check_int("discard", self.discard, 0)
        if self.chunk_events is not None:
            check_int("chunk_events", self.chunk_events, 16)
        if not (math.isfinite(self.equilibration) and self.equilibration >= 0):
            raise ValueError(f"equilibration (collisions per gas particle) must be >= 0; "
                             f"got {self.equilibration!r}")
        if self.tracer_equilibration is not None and not (
                math.isfinite(self.tracer_equilibration) and self.tracer_equilibration >= 0):
            raise ValueError(f"tracer_equilibration (collisions per tracer) must be >= 0 or None; "
                             f"got {self.tracer_equilibration!r}")
        if not (math.isfinite(self.dt) and self.dt >= 0):
            raise ValueError(f"dt (time step in mean free times; 0 = exact) must be >= 0; "
                             f"got {self.dt!r}")
        if self.msd_times is not None:
            object.__setattr__(self, "msd_times", check_msd_times(self.msd_times,
                                                                  "units of tau(0)"))
        _check_memory(self)

    @property
    def tracer_equilibration_per_tracer(self) -> float:
        return equilibration_collisions(self.mass_ratio) if self.tracer_equilibration is None \
            else float(self.tracer_equilibration)

    def min_tracer_collisions(self, replicas: int = 1) -> int:
        """Smallest tracer_collisions with at least max_lag + 1 counted collisions per tracer."""
        return int(replicas) * self.tracers * (self.max_lag + 1 + self.discard)

    @property
    def chunk(self) -> int:
        """Events per kernel call at most (``chunk_events`` or DEFAULT_CHUNK_EVENTS)."""
        return self.chunk_events or DEFAULT_CHUNK_EVENTS

    @property
    def buffer_headroom(self) -> int:
        """Event rows beyond the chunk that the time-stepped variant may write (0 if exact)."""
        if self.dt == 0:
            return 0
        # tracer events of one step (Poisson, mean ~ N_tr Upsilon dt) with a wide margin
        return int(8 * self.tracers * max(1.0, self.size_ratio) ** 2 * self.dt * 2 + 1000)

    def to_dict(self) -> dict:
        return msd_times_record(asdict(self))


def check_int(name, v, lo):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise ValueError(f"{name} must be an integer >= {lo}; got {v!r}")


def _gas_bytes(p) -> int:
    return p.gas_particles * K.GAS_COLUMNS * 8


def _tracer_bytes(p) -> int:
    """The tracer rows, the active list, the counts and the frozen velocities."""
    return p.tracers * (K.TRACER_COLUMNS * 8 + 8 + 8 + 3 * 8)


def memory_estimate(params: DSMCParameters) -> int:
    """Bytes of one replica's arrays: the gas and tracer arrays of its state, the event
    buffer (at most ``max(MIN_CHUNK_EVENTS, chunk) + buffer_headroom`` rows) and the analysis
    accumulator's state (:meth:`analysis.TracerAccumulator.memory_estimate`).  Temporaries
    of the set-up (a few arrays of N x 3 floats) come on top."""
    p = params
    ev = CollisionEvents.empty(1)
    row = sum(a.nbytes for a in (ev.tracer, ev.time, ev.position, ev.v_pre, ev.v_post))
    scalars = 8 * (K.N_F + K.N_I + K.N_P + 1)
    accumulator = TracerAccumulator.memory_estimate(p.tracers, p.max_lag, p.msd_max_collisions,
                                                    msd_times=p.msd_times)
    rows = max(MIN_CHUNK_EVENTS, p.chunk) + p.buffer_headroom
    row += 8   # the physical clock of every row
    return int(_gas_bytes(p) + _tracer_bytes(p) + scalars + rows * row + accumulator)


def _check_simulated_ranges(p: DSMCParameters) -> None:
    lo, hi = SIMULATED_RATIO_RANGE
    for name, what in (("mass_ratio", "m0/m"), ("size_ratio", "sigma0/sigma")):
        v = getattr(p, name)
        if not lo <= v <= hi:
            raise ValueError(f"{name} ({what}) must lie in [{lo:g}, {hi:g}] for a simulation "
                             f"(the closed forms of hcs-tracer theory take any value); got {v!r}")
    if 0 < p.dt < MIN_TIME_STEP:
        raise ValueError(f"dt (time step in mean free times) must be 0 (the exact scheme) or "
                         f">= {MIN_TIME_STEP:g}; got {p.dt!r}")


def _check_memory(p: DSMCParameters) -> None:
    limit = physical_memory()
    need = memory_estimate(p)
    if limit is None or need <= limit:
        return
    gas = _gas_bytes(p)
    times = 0 if p.msd_times is None else (TracerAccumulator.memory_estimate(
        p.tracers, p.max_lag, p.msd_max_collisions, msd_times=p.msd_times)
        - TracerAccumulator.memory_estimate(p.tracers, p.max_lag, p.msd_max_collisions))
    if gas >= need - gas:
        what = f"gas_particles={p.gas_particles}"
        fix = "lower gas_particles"
    elif times >= need - times:
        what = f"msd_times ({len(p.msd_times)} times x {p.tracers} tracers)"
        fix = "use fewer msd_times (points per decade) or fewer tracers"
    else:
        what = f"tracers={p.tracers}"
        fix = "lower tracers, max_lag or msd_max_collisions"
    raise ValueError(f"{what} needs an estimated {_gigabytes(need)} per replica (gas "
                     f"{_gigabytes(gas)}, tracers and their analysis {_gigabytes(need - gas)}), "
                     f"more than the {_gigabytes(limit)} of memory of this machine; {fix}")


def _gigabytes(n: int) -> str:
    return f"{n / 1e9:.3g} GB"
