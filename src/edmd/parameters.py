"""Parameters of one EDMD replica: the gas, the tracers and how they are modelled.

The gas: N_gas hard spheres (diameter sigma = 1, mass m = 1, restitution
alpha) at number density n (n sigma^3) in a periodic cube of side L = (N_gas/n)^(1/3),
or (``dimension=2``) N_gas hard disks at n sigma^2 in a periodic square of side
L = (N_gas/n)^(1/2).
The tracers (diameter sigma0, mass m0, restitution alpha0 with the gas) come
in two models (``tracer_model``):

``"test"``
    Test particles: they move ballistically, collide with gas spheres at the
    contact distance (sigma + sigma0)/2 and take the post-collision velocity of
    the binary rule, and change nothing else: the gas does not feel them and
    they do not collide with one another.  Any number of them; the tracer limit
    (x -> 0) exactly.  The default whenever the tracer differs from a gas
    particle.
``"real"``
    Tracer spheres in the box (a mixture at tracer fraction x = N_t/(N_gas +
    N_t)): gas and tracers both recoil; tracer-tracer pairs do not interact.
    When the tracer equals a gas particle (m0 = m, sigma0 = sigma, alpha0 =
    alpha) every gas particle is a tracer (the default for that case).

Memory: :func:`memory_estimate` gives the bytes of one replica; a point that
would not fit in the machine's memory is refused.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from analysis import (CollisionEvents, TracerAccumulator, check_msd_times,
                      equilibration_collisions, msd_times_record)
from analysis.machine import physical_memory

__all__ = ["EDMDParameters", "TRACER_MODELS", "memory_estimate",
           "default_cell_size", "box_length", "carnahan_starling_chi", "henderson_chi",
           "contact_value", "CELL_OCCUPANCY", "DISK_CELL_OCCUPANCY", "LOG_FLOAT_MAX", "time_run_collisions"]

SQRT_PI = math.sqrt(math.pi)

TRACER_MODELS = ("test", "real")

#: Target mean number of particles per cell of the default cell-size rule
#: (measured optimum, see docs/edmd.md and benchmarks/bench_edmd.py).
CELL_OCCUPANCY = 0.25
#: The same for disks: 9-cell scans make a fuller cell cheaper (elastic disks, N = 4000 and
#: 32000 at n sigma^2 = 0.01 and 0.001: 1 to 2 disks per cell within 2 % of the fastest, 1/4 a
#: fifth to a third slower; docs/edmd.md).
DISK_CELL_OCCUPANCY = 2.0

#: Largest packing fraction random sequential insertion is asked to start from.
MAX_PACKING_FRACTION = 0.3

#: exp(709.78) is the largest float64: the HCS's physical time scale grows like exp(zeta s / 2)
#: after s collisions per particle (the rescaled run keeps it as the factor Lambda).
LOG_FLOAT_MAX = 709.0

#: Lowest gas density n sigma^d.  Spheres: there the mean free path 1/(sqrt2 pi n sigma^2) is
#: 2250 sigma, longer than the box of any gas below 10^6 spheres, so every free path wraps the
#: periodic box, and the cell crossings per collision grow as n falls (500 spheres: 53 k
#: collisions per CPU-s at 10^-2, 4.2 k at 10^-4).  Disks: a free path 1/(2 sqrt2 n sigma) =
#: 3540 sigma crosses ~70 cells of the default size.  The dilute limit n -> 0 is DSMC's
#: (exactly) or an extrapolation from a few densities.
MIN_DENSITY = 1e-4


def carnahan_starling_chi(packing_fraction):
    """Pair correlation of hard spheres at contact chi = (1 - phi/2)/(1 - phi)^3
    (Carnahan-Starling), phi = pi n sigma^3/6."""
    phi = np.asarray(packing_fraction, dtype=float)
    return (1.0 - 0.5 * phi) / (1.0 - phi) ** 3


def henderson_chi(packing_fraction):
    """Pair correlation of hard disks at contact chi = (1 - 7 phi/16)/(1 - phi)^2 (D. Henderson,
    Mol. Phys. 30, 971 (1975)), phi = pi n sigma^2/4."""
    phi = np.asarray(packing_fraction, dtype=float)
    return (1.0 - 7.0 * phi / 16.0) / (1.0 - phi) ** 2


def contact_value(packing_fraction, dimension: int = 3):
    """chi at the packing fraction: Carnahan-Starling for spheres, Henderson for disks."""
    return (carnahan_starling_chi if dimension == 3 else henderson_chi)(packing_fraction)


def box_length(gas_particles: int, density: float, dimension: int = 3) -> float:
    """L = (N_gas / n)^(1/d)."""
    return (gas_particles / density) ** (1.0 / dimension)


def default_cell_size(total_density: float, contact: float, length: float,
                      occupancy: float | None = None, dimension: int = 3) -> float:
    """Cell edge w: about ``occupancy`` particles per cell (default :data:`CELL_OCCUPANCY`,
    :data:`DISK_CELL_OCCUPANCY` for disks), never below the contact distance.

    In a dilute gas cells of size sigma are nearly empty and a free path of
    ~1/(sqrt2 pi n) crosses dozens of them, so the event count is dominated by
    crossings; cells holding ~1/4 particle balance crossings against pair tests
    at every density (cost model and measurement, docs/edmd.md).
    w = L/M with M >= 3 an integer; ``total_density`` per volume (d = 3) or area (d = 2).
    """
    if occupancy is None:
        occupancy = CELL_OCCUPANCY if dimension == 3 else DISK_CELL_OCCUPANCY
    w = max(contact, (occupancy / total_density) ** (1.0 / dimension))
    m = max(3, int(length / w))
    return length / m


@dataclass(frozen=True)
class EDMDParameters:
    """Validated parameters of one EDMD run (a replica); ValueError names the parameter.

    alpha, alpha0 : restitution gas-gas and tracer-gas, in (0, 1]
    mass_ratio, size_ratio : m0/m and sigma0/sigma (> 0)
    gas_particles : N_gas, gas spheres in the box (>= 2)
    tracers : number of tracers N_t.  ``"test"``: test particles (0 = the gas
        alone, for benchmarks and checks; :func:`simulate` needs >= 1); default
        N_t = N_gas.  ``"real"``: tracer spheres in the box, default about 1 % of
        the spheres, round(N_gas/99); for the equal tracer every gas particle is
        a tracer (leave it None).
    tracer_model : ``"test"`` or ``"real"`` (module docstring); None: ``"test"``
        when the tracer differs from a gas particle, else ``"real"``.  The
        resolved value is what the instance (and :meth:`to_dict`) holds.
    density : gas number density n sigma^d (n sigma^3 for spheres, n sigma^2 for disks)
    tracer_collisions : requested tracer-gas collisions per replica; each tracer
        records exactly Q = tracer_collisions // tracers of them
        (:attr:`collisions_per_tracer`), Q N_t in all (:attr:`counted_collisions`),
        after dropping its first E (:attr:`tracer_discard`)
    equilibration : collisions per sphere of the box (N_gas + real tracers) run
        and discarded before counting; with test particles, gas-gas collisions
        per gas particle (the gas's own clock)
    sample_interval : collisions per sphere of the box (same clock) between
        diagnostic samples
    cell_size : cell edge in sigma (None: :func:`default_cell_size`, ~1/4 sphere
        of the box per cell, ~2 disks; test particles do not change it)
    rescale_fraction : rescale velocities when the kinetic energy of the box
        falls below this fraction of the reference (0 < f < 1)
    tc : TC-model duration t_c in units of the mean free time at T_ref (0: off)
    allow_unstable : run even if L exceeds the shear-instability size L_c
    max_lag, msd_max_collisions : analysis options (TracerAccumulator)
    collapse_collisions : a particle with more consecutive collisions than
        this, each less than ``collapse_time`` (mean free times at T_ref) after
        the previous one, signals inelastic collapse
    overlap_check_interval : samples between full overlap checks
    dimension : 3 (hard spheres in a periodic cube, the default) or 2 (hard disks in a
        periodic square: every position and velocity a 3-vector with z = 0)
    msd_times : physical HCS times t since the time origin t = 0 (the end of the transient),
        in units of the gas's Enskog mean free time tau(0) = 1/nu(0) there (nu(0) of
        Eq. (nut), 4 sqrt(pi) n sigma^2 chi sqrt(T(0)/m) for spheres and 2 sqrt(pi) n sigma
        chi sqrt(T(0)/m) for disks, chi of :func:`contact_value` at the packing fraction,
        T(0) the gas's temperature at t = 0), at which <R^2(t)> and <N(t)>
        are measured (strictly increasing, > 0; see :func:`analysis.log_time_grid`).  None
        (default): no time run.  The last one, T_MAX, must be reachable before the physical
        time's scale overflows a float (:func:`time_run_collisions`, :data:`LOG_FLOAT_MAX`).
    """

    alpha: float
    alpha0: float
    mass_ratio: float = 1.0
    size_ratio: float = 1.0
    gas_particles: int = 4000
    tracers: int | None = None
    tracer_model: str | None = None
    density: float = 0.01
    tracer_collisions: int = 100_000
    equilibration: float = 10.0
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
    msd_times: tuple | None = None
    dimension: int = 3

    def __post_init__(self):
        import theory

        theory.check_point(self.alpha, self.alpha0, self.mass_ratio, self.size_ratio,
                           dimension=self.dimension)
        object.__setattr__(self, "dimension", theory.check_dimension(self.dimension))
        model = self.tracer_model
        if model is None:
            model = "real" if self.equal_tracer else "test"
        if model not in TRACER_MODELS:
            raise ValueError(f"tracer_model must be 'test' or 'real', got {model!r}")
        object.__setattr__(self, "tracer_model", model)
        _check_int("gas_particles", self.gas_particles, 2)
        if self.tracers is not None:
            _check_int("tracers", self.tracers, 0 if model == "test" else 1)
        if self.all_gas_tracers:
            if self.tracers is not None and self.tracers != self.gas_particles:
                raise ValueError(
                    f"tracers={self.tracers}: with the equal tracer and tracer_model='real' "
                    f"every gas particle is a tracer ({self.gas_particles}); leave tracers unset "
                    "or use tracer_model='test'")
            object.__setattr__(self, "tracers", int(self.gas_particles))
        elif self.tracers is None:
            n_t = self.gas_particles if model == "test" else max(1, round(self.gas_particles / 99))
            object.__setattr__(self, "tracers", int(n_t))
        else:
            object.__setattr__(self, "tracers", int(self.tracers))
        if not (isinstance(self.density, (int, float)) and 0 < self.density < math.inf):
            raise ValueError(f"density must be a finite number > 0 (gas number density "
                             f"n sigma^{self.dimension}), got {self.density!r}")
        if self.density < MIN_DENSITY:
            raise ValueError(
                f"density={self.density:g} (n sigma^{self.dimension}) is below {MIN_DENSITY:g}: "
                f"the mean free path ({self.mean_free_path:.3g} sigma) would cross dozens of "
                "cells per collision and the run would spend its time crossing cells (spheres "
                "at 1e-4: already a twelfth of the rate at 1e-2); use a density >= "
                f"{MIN_DENSITY:g} (extrapolate to n -> 0 from a few densities) or hcs-tracer dsmc, "
                "which is the n -> 0 limit")
        phi = self.packing_fraction
        if phi > MAX_PACKING_FRACTION:
            gas, tracers = self._sphere_volumes()
            share = tracers / (gas + tracers)
            fix = ("a lower --density" if share < 0.5 else
                   f"fewer --tracers (a smaller --tracer-fraction) or a smaller --size-ratio (the "
                   f"tracers fill {100 * share:.0f} % of that volume), --tracer-model test (they "
                   "take no volume), or a lower --density")
            raise ValueError(f"density={self.density} gives a packing fraction {phi:.3f} > "
                             f"{MAX_PACKING_FRACTION}: random sequential insertion cannot start "
                             f"such a dense gas; use {fix}")
        _check_int("tracer_collisions", self.tracer_collisions, 1)
        for name in ("equilibration", "tc"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (self.sample_interval > 0):
            raise ValueError(f"sample_interval must be > 0 collisions per particle, "
                             f"got {self.sample_interval!r}")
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
            raise ValueError(f"the box (L = {self.box_length:.3f} sigma) must hold at least 3 "
                             f"cells of the contact distance {self.contact_distance}: use more "
                             "--particles")
        lc = self.critical_length
        if self.box_length > lc and not self.allow_unstable:
            nmax = self.gas_particles * (lc / self.box_length) ** self.dimension
            raise ValueError(
                f"box length L = {self.box_length:.1f} sigma exceeds the critical size "
                f"L_c = {lc:.1f} sigma of the shear instability at alpha={self.alpha} "
                f"(L_c/l = {lc / self.mean_free_path:.2f}); the HCS would develop vortices and "
                f"clusters. Use fewer particles (N_gas < {int(nmax)} at this density), a lower "
                f"density, or --allow-unstable")
        if self.msd_times is not None:
            object.__setattr__(self, "msd_times", check_msd_times(self.msd_times,
                                                                  "units of tau(0)"))
            _check_time_run(self)
        need, have = memory_estimate(self), physical_memory()
        if have and need > have:
            per_tracer = _tracer_bytes(self)
            name = "tracers" if per_tracer * self.tracers > need / 2 else "gas_particles"
            raise ValueError(
                f"{name}={getattr(self, name)}: one replica needs about {need / 2**30:.1f} GiB "
                f"(memory_estimate; {per_tracer} bytes per tracer), more than this machine's "
                f"{have / 2**30:.1f} GiB; use fewer {name}"
                + (" (or a smaller max_lag / msd_max_collisions)" if name == "tracers" else ""))

    @classmethod
    def from_fraction(cls, alpha, alpha0, mass_ratio=1.0, size_ratio=1.0, *, particles: int,
                      tracer_fraction: float | None = None, tracer_model: str | None = None,
                      **fields) -> "EDMDParameters":
        """Parameters from the spheres of the box and a tracer fraction (``hcs-tracer edmd
        --particles N --tracer-fraction x``).

        ``"real"``: N spheres in all, N_t = max(1, round(x N)) of them tracers (x in
        (0, 1), default 0.01), N_gas = N - N_t; for the equal tracer N_gas = N, all
        tracers (x not used).  ``"test"``: N_gas = N and N_t = round(x N_gas) test
        particles, x > 0 counted relative to the gas (default 1).
        """
        _check_int("particles", particles, 2)
        equal = mass_ratio == 1 and size_ratio == 1 and alpha0 == alpha
        model = tracer_model if tracer_model is not None else ("real" if equal else "test")
        if model not in TRACER_MODELS:
            raise ValueError(f"tracer_model must be 'test' or 'real', got {model!r}")
        x = tracer_fraction
        if x is not None and not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0
                                  and (model == "test" or x < 1)):
            bound = "> 0 (test particles per gas sphere)" if model == "test" else "in (0, 1)"
            raise ValueError(f"tracer_fraction must be {bound}, got {x!r}")
        if equal and model == "real":
            gas, n_t = int(particles), None
        elif model == "real":
            n_t = max(1, int(round((0.01 if x is None else x) * particles)))
            if n_t >= particles - 1:
                raise ValueError(f"tracer_fraction={x} leaves fewer than 2 gas particles; "
                                 "use a small fraction (tracer limit)")
            gas = int(particles) - n_t
        else:
            gas = int(particles)
            n_t = int(round((1.0 if x is None else x) * gas))
        return cls(alpha, alpha0, mass_ratio, size_ratio, gas_particles=gas, tracers=n_t,
                   tracer_model=model, **fields)

    # ------------------------------------------------------------ derived
    @property
    def equal_tracer(self) -> bool:
        """The tracer is mechanically a gas particle (m0 = m, sigma0 = sigma, alpha0 = alpha)."""
        return self.mass_ratio == 1 and self.size_ratio == 1 and self.alpha0 == self.alpha

    @property
    def all_gas_tracers(self) -> bool:
        """Every gas particle serves as a tracer (the equal tracer, ``"real"`` model)."""
        return self.equal_tracer and self.tracer_model == "real"

    @property
    def test_particles(self) -> int:
        """Test-particle tracers (0 in the ``"real"`` model)."""
        return int(self.tracers) if self.tracer_model == "test" else 0

    @property
    def box_tracers(self) -> int:
        """Distinct tracer spheres in the box (``"real"`` model, tracer unlike the gas)."""
        return 0 if (self.tracer_model == "test" or self.equal_tracer) else int(self.tracers)

    @property
    def particles(self) -> int:
        """Spheres in the box: N_gas plus the distinct real tracers."""
        return int(self.gas_particles) + self.box_tracers

    @property
    def tracer_fraction(self) -> float:
        """N_t / (spheres of the box) for real tracers (1 if all gas particles are tracers),
        N_t / N_gas for test particles."""
        if self.tracer_model == "test":
            return self.tracers / self.gas_particles
        return 1.0 if self.equal_tracer else self.tracers / self.particles

    @property
    def collisions_per_tracer(self) -> int:
        """Q: counted collisions of every tracer (sequences selected by count, unbiased)."""
        return int(self.tracer_collisions) // self.tracers if self.tracers else 0

    @property
    def counted_collisions(self) -> int:
        """Q N_t, the counted tracer collisions of a replica."""
        return self.collisions_per_tracer * self.tracers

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
        """(E + Q) N_t: the tracer-event rows of a replica, E per tracer dropped, Q counted."""
        return (self.tracer_discard + self.collisions_per_tracer) * self.tracers

    @property
    def box_length(self) -> float:
        return box_length(self.gas_particles, self.density, self.dimension)

    @property
    def contact_distance(self) -> float:
        """Largest contact distance of colliding pairs (tracer-tracer pairs do not collide)."""
        return max(1.0, 0.5 * (1.0 + self.size_ratio))

    @property
    def packing_fraction(self) -> float:
        """Volume (area) fraction of the spheres (disks) of the box, pi/6 sum sigma^3 / L^3
        (pi/4 sum sigma^2 / L^2); test particles take no volume."""
        gas, tracers = self._sphere_volumes()
        shape = math.pi / 6.0 if self.dimension == 3 else math.pi / 4.0
        return shape * (gas + tracers) / self.box_length ** self.dimension

    def _sphere_volumes(self):
        """(gas, distinct real tracers): the sum of sigma^d over each kind of sphere."""
        return float(self.gas_particles), self.box_tracers * self.size_ratio ** self.dimension

    @property
    def chi(self) -> float:
        """Pair correlation at contact at the packing fraction (:func:`contact_value`)."""
        return float(contact_value(self.packing_fraction, self.dimension))

    @property
    def mean_free_path(self) -> float:
        """Maxwell mean free path of the gas (paper Eq. (eleM) with chi = 1):
        l = 1/(sqrt2 pi n sigma^2) for spheres, 1/(2 sqrt2 n sigma) for disks."""
        import theory

        return float(theory.mean_free_path(self.density, dimension=self.dimension))

    @property
    def critical_length(self) -> float:
        """L_c of the shear instability in sigma (theory.critical_length times l)."""
        import theory

        return float(theory.critical_length(self.alpha, dimension=self.dimension)) \
            * self.mean_free_path

    @property
    def mean_free_time(self) -> float:
        """Maxwellian mean free time of the gas at T_ref, 1/nu (Eq. nut, chi = 1):
        1/(4 sqrt(pi) n sigma^2 sqrt(T/m)) for spheres, 1/(2 sqrt(pi) n sigma sqrt(T/m))
        for disks."""
        import theory

        return 1.0 / float(theory.collision_frequency(self.density, dimension=self.dimension))

    def resolved_cell_size(self) -> float:
        L = self.box_length
        if self.cell_size is not None:
            return L / int(L / self.cell_size)
        return default_cell_size(self.particles / L ** self.dimension, self.contact_distance, L,
                                 dimension=self.dimension)

    def to_dict(self) -> dict:
        return msd_times_record(asdict(self))


def time_run_collisions(params: EDMDParameters) -> float:
    """Mean collisions per gas particle of the time run to T_MAX = msd_times[-1]: the gas's
    s(T_MAX) = (t_zeta/tau(0)) ln(1 + T_MAX/t_zeta) (Eq. sself; T_MAX for alpha = 1)."""
    import theory

    return float(theory.gas_collisions(params.msd_times[-1], params.alpha,
                                       dimension=params.dimension))


def _check_time_run(p: EDMDParameters) -> None:
    """The time run to T_MAX must fit the budget and the float range.

    Budget (DSMC's rule): its s0(T_MAX) collisions per tracer (Eq. s0t) must not exceed the
    counted run's Q per tracer, so that a run costs at most about twice what it counts.
    Float range: T_MAX must be reached before the physical time's scale Lambda overflows: the
    transient and the time run cool the gas by exp(-zeta s) over s collisions per particle,
    and Lambda^2 ~ exp(zeta s) (zeta per collision, theory.cooling_rate_sonine)."""
    import theory

    point = (p.alpha, p.alpha0, p.mass_ratio, p.size_ratio)
    d = dict(dimension=p.dimension)
    per_tracer = float(theory.tracer_collisions(p.msd_times[-1], *point, **d))
    quota = p.collisions_per_tracer
    if per_tracer > quota:
        reach = float(theory.tracer_collisions_time(quota, *point, **d))
        raise ValueError(
            f"msd_times: T_MAX = {p.msd_times[-1]:.4g} tau(0) takes about s0(T_MAX) = "
            f"{per_tracer:.4g} collisions per tracer (Eq. s0t), more than the {quota} per "
            f"tracer that tracer_collisions={p.tracer_collisions} per replica counts with "
            f"{p.tracers} tracers; this budget reaches t ~ {reach:.3g} tau(0): raise "
            f"tracer_collisions or lower T_MAX")
    zeta = float(theory.cooling_rate_sonine(p.alpha, **d))
    s = p.equilibration + time_run_collisions(p)
    if zeta * s > LOG_FLOAT_MAX:
        room = max(0.0, LOG_FLOAT_MAX / zeta - p.equilibration)
        reach = float(theory.tracer_collisions_time(room, p.alpha, p.alpha, 1.0, 1.0, **d))
        raise ValueError(
            f"msd_times: T_MAX = {p.msd_times[-1]:.4g} tau(0) takes about {s:.4g} collisions "
            f"per particle with the transient, and the gas cools by exp(-{zeta * s:.4g}) over "
            f"them, beyond what the physical time's scale factor holds in a float (at alpha = "
            f"{p.alpha:g} the run reaches at most t ~ {reach:.3g} tau(0)): lower T_MAX")


def _is_int(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, np.integer))


def _check_int(name, value, lo):
    if not _is_int(value) or value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")


# ------------------------------------------------------------------- memory
#: Bytes per sphere of the box in the state arrays (EDMDState): the P and IE rows (64 each),
#: img 24, mass 8, radius 8, kind 1, tracer id 8, count 4, cell links 8, queue links 16,
#: bucket heap 12, t_last 8, fast 8.
_SPHERE_BYTES = 64 + 64 + 24 + 8 + 8 + 1 + 8 + 4 + 8 + 16 + 12 + 8 + 8
#: Bytes per test particle: the TP and TIE rows (64 each), images 24, cell links 8, queue
#: links 16, bucket heap 12, t_last 8, fast 8, rows emitted 8 (212).
_TEST_PARTICLE_BYTES = 64 + 64 + 24 + 8 + 16 + 12 + 8 + 8 + 8
#: Random sequential insertion draws 200 tries of 3 uniforms per sphere at once.
_PLACEMENT_BYTES = 200 * 3 * 8
#: A row of the event buffer (analysis.CollisionEvents) and its physical time.
_ROW_BYTES = sum(a.nbytes for a in vars(CollisionEvents.empty(1)).values()) + 8


def _buffer_rows(tracers: int) -> int:
    """Rows of the event buffer of a replica (EDMDSimulation)."""
    return int(min(max(4 * tracers, 4096), 1 << 20))


def _accumulator_bytes(p, tracers: int) -> int:
    """Bytes of a TracerAccumulator of ``tracers`` tracers, from two tiny ones (it is linear)."""
    def size(n):
        return TracerAccumulator(n, max_lag=p.max_lag, msd_max_collisions=p.msd_max_collisions,
                                 discard=p.tracer_discard, msd_times=p.msd_times).memory_bytes
    one, two = size(1), size(2)
    return one + (two - one) * (max(tracers, 1) - 1)


def _tracer_bytes(p) -> int:
    """Bytes each further tracer adds (state, event buffer, accumulator)."""
    state = _TEST_PARTICLE_BYTES if p.tracer_model == "test" else 8
    return state + 4 * _ROW_BYTES + (_accumulator_bytes(p, 2) - _accumulator_bytes(p, 1))


def memory_estimate(params: EDMDParameters) -> int:
    """Bytes of one replica of ``params`` at its peak: every per-particle array, the cells,
    the event queues, the event buffer and the TracerAccumulator state, or, if more, the
    uniforms the placement of the box's spheres draws at once (freed before the rest is
    allocated).

    Per test particle: 212 bytes of state, 4 rows of 96 bytes of event buffer (the buffer
    holds 4096 to 2^20 rows) and the accumulator's ~24 (max(K, N_max) + 128) bytes (its
    position ring) plus its lag and window sums.
    """
    from ._queue import cq_ring_slots

    p = params
    n = p.particles
    cells = int(round(p.box_length / p.resolved_cell_size())) ** p.dimension
    state = n * _SPHERE_BYTES + 4 * cells + 4 * cq_ring_slots(n) + 1024
    if p.test_particles:
        state += (p.test_particles * (_TEST_PARTICLE_BYTES + 3 * 8) + 4 * cells
                  + 4 * cq_ring_slots(p.test_particles))
    else:
        state += 8 * p.tracers                   # rows emitted per real tracer
    temporaries = 64 * (n + p.test_particles)    # positions and velocities as they are made
    steady = (state + temporaries + _buffer_rows(p.tracers) * _ROW_BYTES
              + _accumulator_bytes(p, p.tracers))
    # the uniforms, the placement's cells (about one per sphere) and the arrays made before
    placement = n * (_PLACEMENT_BYTES + 120)
    return int(max(steady, placement))
