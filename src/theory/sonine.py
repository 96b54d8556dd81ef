"""Kinetic theory: tracer diffusion in the first and second Sonine approximations (Sec. VI, App. C).

D~ is the dimensionless tracer diffusion coefficient of App. C (Eqs. c1, c4).
The paper writes App. C for any dimension d, after Garzo & Vega Reyes, PRE 79,
041303 (2009) (d-dimensional granular mixtures); every function takes
``dimension`` (3: spheres, 2: disks).  D~ fixes the effective free path
l_e^2 = <R^2>/<N>, compared with the random-walk result 2 kappa l0^2/(1 - Omega)
(Eq. ele2pb).

A mass factor the paper's equations leave inconsistent.  With D~[1] as printed
in Eq. (c1), the physical diffusion coefficient is

    D = 2 [Gamma((d+1)/2)/Gamma(d/2)]^2 T/(m0 nu) D~,     (tracer mass m0)

i.e. D[1] = T0/(m0 nu (nu_a* - zeta*/2)), which is the first Sonine
approximation (it gives D = d T/(2 m nu) for elastic self-diffusion, i.e.
(3/(8 n sigma^2)) sqrt(T/(pi m)) for spheres and (1/(2 n sigma)) sqrt(T/(pi m))
for disks, and exact/first = 32/(9 pi) (spheres), 3 pi/8 (disks) in the Lorentz
limit m0/m -> 0, all tested).  Eq. (DtildeDef) prints the gas mass m instead of m0; Eq.
(ell2lambdaKTb), l_e^2/l0^2 = 2d D~ Upsilon beta, follows from that reading.
The two agree only for m0 = m: in general l_e^2 = 2d D/nu0 gives

    l_e^2/l0^2 = 2d D~ Upsilon beta (m/m0) = 2d D~ Upsilon T/T0.

:func:`effective_free_path_sonine` uses this corrected relation by default
(``as_printed=True`` gives the literal Eq. (ell2lambdaKTb), larger by
sqrt(m0/m)).  Only the corrected relation makes the Sonine and random-walk
l_e/l0 agree for m0 != m, as the paper states they do (Fig. 10).
"""

from __future__ import annotations

import math

import numpy as np

from ._domain import check_dimension, check_positive, scalar_or_array, validate_parameters
from .hcs import beta, collision_frequency, upsilon
from .persistence import perseverance
from .random_walk import msd_per_collision

__all__ = [
    "sonine_frequencies",
    "diffusion_sonine1",
    "diffusion_sonine2",
    "sonine_correction",
    "tracer_diffusion_coefficient",
    "effective_free_path_sonine",
    "effective_free_path_random_walk",
]


def sonine_frequencies(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """The reduced collision frequencies of App. C: dict with zeta*, nu_a*..nu_d*, A_c, A_d, lambda.

    Eqs. (c2), (c3), (c6)-(c10) in d dimensions, with the typo of Eq. (c9) corrected:
    its "alpha_12" is alpha0 (Eq. c10 has the same polynomial
    2 alpha0^2 - (d+3) alpha0/2 + d + 1 with alpha0; for alpha0 = alpha the two agree).
    lambda = mu0 (1 - T/T0), mu0 = m0/(m+m0), mu = m/(m+m0).
    """
    d = float(check_dimension(dimension))
    alpha, alpha0, mass_ratio, size_ratio, chi, chi0 = validate_parameters(
        alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0
    )
    b = np.asarray(beta(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0,
                        dimension=dimension))
    mu = 1.0 / (1.0 + mass_ratio)
    mu0 = mass_ratio / (1.0 + mass_ratio)
    t_over_t0 = b / mass_ratio
    lam = mu0 * (1.0 - t_over_t0)
    geom = (0.5 * (1.0 + size_ratio)) ** (d - 1.0) * (chi0 / chi) * mu * (1.0 + alpha0)
    zeta = (1.0 - alpha**2) / d
    nu_a = math.sqrt(2.0) / d * geom * np.sqrt((1.0 + b) / b)
    nu_b = 1.0 / (math.sqrt(2.0) * d) * geom / np.sqrt(b * (1.0 + b))
    a0 = alpha0
    q = 2.0 * a0**2 - 0.5 * (d + 3.0) * a0 + d + 1.0  # the alpha0-polynomial of (c9) and (c10)
    r = (11.0 + d) * a0 - 5.0 * d - 7.0
    a_c = (
        (d + 2.0) * (1.0 + 2.0 * lam)
        + mu * (1.0 + b) * ((d + 2.0) * (1.0 - a0) - r * lam / b)
        + 3.0 * (d + 3.0) * lam**2 / b
        + 2.0 * mu**2 * q * (1.0 + b) ** 2 / b
        - (d + 2.0) * (1.0 + b) / b
    )
    e = d + 5.0 + (d + 2.0) * b
    a_d = (
        2.0 * mu**2 * ((1.0 + b) / b) ** 2 * q * e
        - mu * (1.0 + b) * (
            lam / b**2 * e * r
            - (20.0 + d * (15.0 - 7.0 * a0) + d**2 * (1.0 - a0) - 28.0 * a0) / b
            - (d + 2.0) ** 2 * (1.0 - a0)
        )
        + 3.0 * (d + 3.0) * lam**2 / b**2 * e
        + 2.0 * lam / b * (24.0 + 11.0 * d + d**2 + (d + 2.0) ** 2 * b)
        + (d + 2.0) / b * (d + 3.0 + (d + 8.0) * b)
        - (d + 2.0) * (1.0 + b) / b**2 * (d + 3.0 + (d + 2.0) * b)
    )
    nu_c = math.sqrt(2.0) / (d * (d + 2.0)) * geom * np.sqrt(b / (1.0 + b)) * a_c
    nu_d = 1.0 / (math.sqrt(2.0) * d * (d + 2.0)) * geom * (b / (1.0 + b)) ** 1.5 * (
        a_d - (d + 2.0) * (1.0 + b) / b * a_c
    )
    return {
        "zeta_star": scalar_or_array(zeta), "nu_a": scalar_or_array(nu_a),
        "nu_b": scalar_or_array(nu_b), "nu_c": scalar_or_array(nu_c),
        "nu_d": scalar_or_array(nu_d), "A_c": scalar_or_array(a_c),
        "A_d": scalar_or_array(a_d), "lambda": scalar_or_array(lam),
    }


def diffusion_sonine1(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """D~[1] = (1/2)[Gamma(d/2)/Gamma((d+1)/2)]^2 (T0/T)/(nu_a* - zeta*/2) (Eq. c1).

    The prefactor is pi/8 for spheres, 2/pi for disks.  Elastic self-diffusion:
    D~ = 3 pi/16 (spheres), 2/pi (disks), i.e. D = d T/(2 m nu).
    Where nu_a* <= zeta*/2 (heavy tracers at strong inelasticity) the tracer's MSD grows
    faster than t in the HCS and no diffusion coefficient exists: D~ is then negative or
    infinite, which this function returns as computed.
    """
    kw = dict(chi=chi, chi0=chi0, dimension=dimension)
    f = sonine_frequencies(alpha, alpha0, mass_ratio, size_ratio, **kw)
    b = np.asarray(beta(alpha, alpha0, mass_ratio, size_ratio, **kw))
    t0_over_t = np.asarray(mass_ratio, dtype=float) / b
    d = check_dimension(dimension)
    pref = 0.5 * (math.gamma(d / 2) / math.gamma((d + 1) / 2)) ** 2
    nu_a, zeta = np.asarray(f["nu_a"]), np.asarray(f["zeta_star"])
    return scalar_or_array(pref * t0_over_t / (nu_a - 0.5 * zeta))


def sonine_correction(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """Lambda = D~[2]/D~[1] = [1 + nu_b*(zeta* - nu_c*)/((nu_a* - zeta*/2)(nu_d* - 3 zeta*/2))]^-1
    (Eq. c5).

    Elastic self-diffusion: 59/58 = 1.017241 (spheres), 43/42 = 1.023810 (disks); Lorentz
    limit m0/m -> 0: 13/12 (spheres), 11/10 (disks); Rayleigh limit m0/m -> infinity: 1.
    """
    f = {k: np.asarray(v) for k, v in
         sonine_frequencies(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0,
                            dimension=dimension).items()}
    z = f["zeta_star"]
    denom = (f["nu_a"] - 0.5 * z) * (f["nu_d"] - 1.5 * z)
    return scalar_or_array(1.0 / (1.0 + f["nu_b"] * (z - f["nu_c"]) / denom))


def diffusion_sonine2(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """D~[2] = Lambda D~[1], the second-Sonine approximation (Eqs. c4, c5)."""
    args = (alpha, alpha0, mass_ratio, size_ratio)
    kw = dict(chi=chi, chi0=chi0, dimension=dimension)
    lam = np.asarray(sonine_correction(*args, **kw))
    return scalar_or_array(lam * diffusion_sonine1(*args, **kw))


def tracer_diffusion_coefficient(alpha, alpha0, mass_ratio, size_ratio, density, temperature=1.0, *,
                                 order=1, chi=1.0, chi0=1.0, dimension=3):
    """Tracer diffusion coefficient D = 2 [Gamma((d+1)/2)/Gamma(d/2)]^2 T/(m0 nu) D~ (Eq. DtildeDef
    with the tracer mass m0): (8/pi) T D~/(m0 nu) for spheres, (pi/2) T D~/(m0 nu) for disks.

    Gas units m = sigma = 1; ``density`` is n sigma^d, ``temperature`` the gas
    temperature T; nu is :func:`theory.collision_frequency`.  D~ from
    :func:`diffusion_sonine1` (order 1) or :func:`diffusion_sonine2` (order 2).
    The tracer mass m0 (not the gas mass of Eq. DtildeDef as printed) is what
    makes Eq. (c1) the first Sonine approximation; see the module docstring.
    In the HCS this is D(t) at the temperature T(t).
    """
    d = check_dimension(dimension)
    args = (alpha, alpha0, mass_ratio, size_ratio)
    kw = dict(chi=chi, chi0=chi0, dimension=d)
    dt = np.asarray(_sonine(order, *args, **kw))
    nu = np.asarray(collision_frequency(density, temperature, chi=chi, dimension=d))
    pref = 2.0 * (math.gamma((d + 1) / 2) / math.gamma(d / 2)) ** 2
    t = np.asarray(temperature, dtype=float)
    return scalar_or_array(pref * t * dt / (np.asarray(mass_ratio, dtype=float) * nu))


def _sonine(order, *args, **kw):
    if order == 1:
        return diffusion_sonine1(*args, **kw)
    if order == 2:
        return diffusion_sonine2(*args, **kw)
    raise ValueError(f"order (Sonine approximation) must be 1 or 2; got {order!r}")


def effective_free_path_sonine(alpha, alpha0, mass_ratio, size_ratio, *, order=1, chi=1.0, chi0=1.0,
                               as_printed=False, dimension=3):
    """l_e/l0 from kinetic theory: l_e^2/l0^2 = 2d D~ Upsilon beta (m/m0) (Eq. ell2lambdaKTb,
    mass-corrected).

    l_e^2 = 2d D/nu0 with D from :func:`tracer_diffusion_coefficient` and
    l0 = l/(Upsilon sqrt(beta)) (Eq. ele0M) gives the factor m/m0 that the
    printed Eq. (ell2lambdaKTb) lacks (see the module docstring); equal for
    m0 = m.  ``as_printed=True`` returns the literal 2d D~ Upsilon beta.
    order : 1 or 2, the Sonine approximation of D~ (Eqs. c1, c4).
    Returns the ratio l_e/l0 (not squared), as plotted in Figs. 10-11; nan where the D~ of
    that order is <= 0: the first Sonine D~ where nu_a* <= zeta*/2 (see
    :func:`diffusion_sonine1`), the second also where its correction (Eq. c5) is negative
    (heavy tracers at alpha near 0, e.g. alpha = alpha0 = 0.05, m0/m = 10).
    """
    d = check_dimension(dimension)
    args = (alpha, alpha0, mass_ratio, size_ratio)
    kw = dict(chi=chi, chi0=chi0, dimension=d)
    dt = np.asarray(_sonine(order, *args, **kw))
    ups = np.asarray(upsilon(*args, **kw))
    b = np.asarray(beta(*args, **kw))
    mass = 1.0 if as_printed else np.asarray(mass_ratio, dtype=float)
    square = 2.0 * d * dt * ups * b / mass
    with np.errstate(invalid="ignore"):
        return scalar_or_array(np.where(square > 0, np.sqrt(square), np.nan))


def effective_free_path_random_walk(alpha, alpha0, mass_ratio, size_ratio, kappa=1.0, *,
                                    chi=1.0, chi0=1.0, omega=None, dimension=3):
    """l_e/l0 from the random walk: l_e^2/l0^2 = 2 kappa/(1 - Omega) (Eq. ele2pb).

    kappa = <r^2>/(2 l0^2) (Eq. kappaDef) is not given by the theory: 1 by
    default, ~1.0506 for elastic hard spheres with m0 = m (Sec. VI; no published value
    for disks), or a measured value.  ``omega`` defaults to :func:`theory.perseverance`.
    NaN where Omega >= 1.
    """
    k = check_positive("kappa", kappa, "<r^2>/(2 l0^2)")
    check_dimension(dimension)
    if omega is None:
        omega = perseverance(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0,
                             dimension=dimension)
    return scalar_or_array(np.sqrt(2.0 * k * np.asarray(msd_per_collision(omega))))
