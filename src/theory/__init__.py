"""theory: the closed forms of Yuste, Gomez Gonzalez & Garzo for a tracer in a cooling granular gas.

Small pure functions of numpy arrays in the style of ``scipy.special``; each
docstring names the paper's equation it implements.  Hard spheres (d = 3) unless
``dimension=2`` (hard disks) is given; dilute gas (chi = chi0 = 1) unless chi, chi0
are given.  Units: gas particle diameter sigma = 1 and mass m = 1; times in units
of the gas's initial mean free time tau(0) = 1/nu(0).  Signature order of the
parameter functions: ``(alpha, alpha0, mass_ratio, size_ratio, *, chi=1, chi0=1,
dimension=3)`` with alpha, alpha0 in (0, 1], mass_ratio = m0/m, size_ratio =
sigma0/sigma > 0 and dimension 2 or 3; anything else raises ``ValueError`` naming
the parameter.  A closed form that the published sources give only for d = 3
raises :class:`NoTwoDimensionalForm` (a ``ValueError``) for ``dimension=2``.

Where the perseverance Omega >= 1 the collisional series diverges and every
quantity that needs 1/(1 - Omega) is NaN; ``series_converges`` is the mask.

>>> import theory
>>> round(float(theory.perseverance(0.8, 0.8, 1.0, 1.0)), 4)
0.494
"""

from ._domain import NoTwoDimensionalForm, check_dimension, check_point, validate_parameters
from .hcs import (
    beta,
    collision_frequency,
    collision_frequency_ratio,
    collision_frequency_sonine,
    cooling_rate_sonine,
    cooling_time,
    critical_length,
    gas_collisions,
    haff_temperature,
    hcs_fourth_cumulant,
    mean_free_path,
    reduced_cooling_rate,
    reduced_shear_viscosity,
    temperature_ratio,
    tracer_collision_frequency,
    tracer_collisions,
    tracer_collisions_time,
    tracer_cooling_time,
    tracer_mean_free_path,
    upsilon,
)
from .persistence import (
    mean_persistence_ratio,
    mean_persistence_ratio_elastic,
    mean_persistence_ratio_quadrature,
    omega_tilde,
    omega_tilde_quadrature,
    perseverance,
    perseverance_lrr,
    perseverance_rrr,
    velocity_ratio,
    velocity_ratio_lrr,
    velocity_ratio_rrr,
)
from .random_walk import (
    MSD_REGIMES,
    collisional_series,
    msd_after_collisions,
    msd_all_time,
    msd_per_collision,
    msd_per_collision_finite,
    msd_regime,
    msd_time_scales,
    persistence_collisions,
    series_converges,
    series_length,
)
from .sonine import (
    diffusion_sonine1,
    diffusion_sonine2,
    effective_free_path_random_walk,
    effective_free_path_sonine,
    sonine_correction,
    sonine_frequencies,
    tracer_diffusion_coefficient,
)
from .summary import SUMMARY_KEYS, point_summary, summary
from .table1 import TABLE1_COMPLETE_ROWS, TABLE1_OMEGA, TABLE1_PARAMETERS, TABLE1_SE_RESOLUTION

__all__ = [
    "validate_parameters", "check_point", "check_dimension", "NoTwoDimensionalForm",
    # HCS (Sec. II)
    "beta", "temperature_ratio", "upsilon", "collision_frequency_ratio", "collision_frequency",
    "tracer_collision_frequency", "reduced_cooling_rate", "cooling_time", "tracer_cooling_time",
    "haff_temperature", "gas_collisions", "tracer_collisions", "tracer_collisions_time",
    "mean_free_path",
    "tracer_mean_free_path", "hcs_fourth_cumulant", "cooling_rate_sonine",
    "collision_frequency_sonine", "reduced_shear_viscosity", "critical_length",
    # persistence (Sec. V, Apps. A, B)
    "omega_tilde", "omega_tilde_quadrature", "mean_persistence_ratio",
    "mean_persistence_ratio_quadrature",
    "mean_persistence_ratio_elastic", "velocity_ratio", "velocity_ratio_lrr", "velocity_ratio_rrr",
    "perseverance", "perseverance_lrr", "perseverance_rrr",
    # random walk (Secs. III, IV)
    "series_converges", "persistence_collisions", "series_length", "collisional_series",
    "msd_per_collision", "msd_after_collisions", "msd_per_collision_finite", "msd_all_time",
    "msd_time_scales", "msd_regime", "MSD_REGIMES",
    # kinetic theory (Sec. VI, App. C)
    "sonine_frequencies", "diffusion_sonine1", "diffusion_sonine2", "sonine_correction",
    "tracer_diffusion_coefficient", "effective_free_path_sonine", "effective_free_path_random_walk",
    # records and data
    "summary", "point_summary", "SUMMARY_KEYS",
    "TABLE1_PARAMETERS", "TABLE1_OMEGA", "TABLE1_COMPLETE_ROWS", "TABLE1_SE_RESOLUTION",
]
