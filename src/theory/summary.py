"""One point of parameter space, every closed form at once: the record behind
`hcs-tracer theory --json`."""

from __future__ import annotations

import math

import numpy as np

from ._domain import check_dimension, check_positive, validate_parameters
from .hcs import (
    beta,
    cooling_time,
    reduced_cooling_rate,
    temperature_ratio,
    tracer_cooling_time,
    upsilon,
)
from .persistence import (
    mean_persistence_ratio,
    perseverance,
    perseverance_lrr,
    perseverance_rrr,
    velocity_ratio,
)
from .random_walk import collisional_series, msd_time_scales, persistence_collisions
from .sonine import diffusion_sonine1, diffusion_sonine2, effective_free_path_sonine

__all__ = ["summary", "point_summary", "SUMMARY_KEYS"]

# The keys every consumer may rely on (the JSON contract of `hcs-tracer theory --json`).
SUMMARY_KEYS = (
    "dimension", "alpha", "alpha0", "mass_ratio", "size_ratio", "beta", "temperature_ratio",
    "upsilon", "mean_persistence_ratio", "velocity_ratio", "perseverance", "perseverance_lrr",
    "perseverance_rrr", "persistence_collisions", "msd_per_collision", "valid",
)


def _num(x):
    """A JSON-ready float: None for NaN/inf."""
    x = float(x)
    return x if math.isfinite(x) else None


def summary(alpha, alpha0, mass_ratio, size_ratio, kappa=1.0, *, chi=1.0, chi0=1.0, dimension=3):
    """All closed forms at one point (scalars), as a JSON-ready dict.

    Keys of SUMMARY_KEYS (``dimension`` the int 2 or 3; ``msd_per_collision`` = 1/(1-Omega)
    and ``persistence_collisions`` are None where Omega >= 1, ``valid`` = Omega < 1),
    plus: ``chi``, ``chi0``, ``kappa``, ``zeta_star`` (Eq. c2), ``t_zeta`` and
    ``t_zeta_tracer`` (t_zeta/tau(0), t_zeta/tau0(0), Eq. tzetatau0), ``tau0``,
    ``t_persistence`` (t_n~, Sec. IV C, None where undefined),
    ``diffusion_sonine1``/``2`` (D~[1], D~[2], App. C), ``ell_e_sonine1``/``2``
    (l_e/l0, Eq. ell2lambdaKTb with the mass factor m/m0 of theory.sonine) and
    ``ell_e_random_walk`` (l_e/l0 = sqrt(2 kappa/(1-Omega)), Eq. ele2pb).  Infinite times
    (alpha = 1) are None.  Every value has a form in both dimensions.
    """
    d = check_dimension(dimension)
    params = validate_parameters(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0)
    if any(p.ndim != 0 for p in params):
        raise ValueError("summary takes scalar parameters; "
                         "loop over a grid (see hcs-tracer theory)")
    k = float(check_positive("kappa", kappa, "<r^2>/(2 l0^2)"))
    args = (alpha, alpha0, mass_ratio, size_ratio)
    kw = dict(chi=chi, chi0=chi0, dimension=d)
    omega = float(perseverance(*args, **kw))
    valid = bool(np.isfinite(omega) and omega < 1.0)
    scales = msd_time_scales(*args, **kw, omega=omega)
    rw = math.sqrt(2.0 * k / (1.0 - omega)) if valid else float("nan")
    return {
        "dimension": d,
        "alpha": float(alpha), "alpha0": float(alpha0),
        "mass_ratio": float(mass_ratio), "size_ratio": float(size_ratio),
        "chi": float(chi), "chi0": float(chi0), "kappa": k,
        "beta": float(beta(*args, **kw)),
        "temperature_ratio": float(temperature_ratio(*args, **kw)),
        "upsilon": float(upsilon(*args, **kw)),
        "mean_persistence_ratio": float(mean_persistence_ratio(*args, **kw)),
        "velocity_ratio": float(velocity_ratio(*args, **kw)),
        "perseverance": omega,
        "perseverance_lrr": float(perseverance_lrr(*args, **kw)),
        "perseverance_rrr": float(perseverance_rrr(*args, **kw)),
        "persistence_collisions": _num(persistence_collisions(omega)),
        "msd_per_collision": (1.0 / (1.0 - omega)) if valid else None,
        "valid": valid,
        "zeta_star": float(reduced_cooling_rate(alpha, dimension=d)),
        "t_zeta": _num(cooling_time(alpha, dimension=d)),
        "t_zeta_tracer": _num(tracer_cooling_time(*args, **kw)),
        "tau0": float(scales["tau0"]),
        "t_persistence": _num(scales["t_n"]),
        "diffusion_sonine1": _num(diffusion_sonine1(*args, **kw)),
        "diffusion_sonine2": _num(diffusion_sonine2(*args, **kw)),
        "ell_e_sonine1": _num(effective_free_path_sonine(*args, order=1, **kw)),
        "ell_e_sonine2": _num(effective_free_path_sonine(*args, order=2, **kw)),
        "ell_e_random_walk": _num(rw),
    }


def point_summary(alpha, alpha0, mass_ratio, size_ratio, kappa=1.0, *, chi=1.0, chi0=1.0,
                  terms=5, dimension=3):
    """:func:`summary` plus ``collisional_series``, the first ``terms`` c_k = Omega^(k-1)
    (Eq. rbrkok, the geometric series): the record of ``hcs-tracer theory --json`` and the
    ``theory`` object of every simulator summary."""
    rec = summary(alpha, alpha0, mass_ratio, size_ratio, kappa, chi=chi, chi0=chi0,
                  dimension=dimension)
    if terms:
        c = collisional_series(np.arange(1, terms + 1), rec["perseverance"])
        rec["collisional_series"] = [float(x) for x in c]
    return rec
