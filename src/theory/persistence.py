"""Mean persistence ratio, velocity ratio and perseverance (Sec. V, Apps. A and B).

Signature of every function: (alpha, alpha0, mass_ratio, size_ratio, *, chi=1, chi0=1,
dimension=3), broadcasting over numpy arrays.  All results are dimensionless.

The paper works App. A out for spheres (d = 3).  For disks (d = 2) the same Maxwellian
calculation gives, in any d (derivation in docs/theory.md, "Hard disks"),

    <omega> = 1 - (2/(d+1)) mu (1+alpha0) [1 - omega~_d(beta)],
    omega~_d(x) = 1 - ((d+1)/2) ((1+x)/x) Int_0^1 dy (1-y)^(d/2-1) (x/(x+y))^((d+3)/2),

whose integral is the paper's omega~ (below Eq. omegral) for d = 3 and elementary for d = 2:
omega~_2(x) = x [sqrt(x/(1+x)) - 1].
"""

from __future__ import annotations

import math

import numpy as np

from ._domain import (
    NoTwoDimensionalForm,
    check_dimension,
    check_positive,
    scalar_or_array,
    validate_parameters,
)
from .hcs import _beta_root, _upsilon, beta

__all__ = [
    "omega_tilde",
    "omega_tilde_quadrature",
    "mean_persistence_ratio",
    "mean_persistence_ratio_quadrature",
    "mean_persistence_ratio_elastic",
    "velocity_ratio",
    "velocity_ratio_lrr",
    "velocity_ratio_rrr",
    "perseverance",
    "perseverance_lrr",
    "perseverance_rrr",
]


def _check_beta(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if not (x > 0).all():
        raise ValueError("omega_tilde: x (= beta) must be > 0")
    return x


def omega_tilde(x, *, dimension=3):
    """omega~_d(x), x = beta > 0: the part of <omega> that the gas partner's velocity carries
    (Eq. omegral).

    d = 3: omega~(x) = (x/2) [x/sqrt(1+x) ln((1+sqrt(1+x))/sqrt(x)) - 1] (below Eq. omegral;
           ln((1+sqrt(1+x))/sqrt(x)) = arcsinh(1/sqrt(x)), the form of Eq. a22);
    d = 2: omega~_2(x) = x [sqrt(x/(1+x)) - 1] = -x/((1+x)(1 + sqrt(x/(1+x))))
           (App. A redone for disks, docs/theory.md).

    Both lie in (-1/2, 0): omega~_d -> 0 as x -> 0 and -> -1/2 as x -> infinity.
    """
    d = check_dimension(dimension)
    x = _check_beta(x)
    if d == 3:
        return scalar_or_array(
            0.5 * x * (x / np.sqrt(1.0 + x) * np.arcsinh(1.0 / np.sqrt(x)) - 1.0))
    return scalar_or_array(-x / ((1.0 + x) * (1.0 + np.sqrt(x / (1.0 + x)))))


def omega_tilde_quadrature(x, *, dimension=3, epsabs=1e-14, epsrel=1e-12):
    """omega~_d(x) by scipy.integrate.quad of its one-dimensional integral in any d:

        omega~_d(x) = 1 - ((d+1)/2) ((1+x)/x) Int_0^1 dy (1-y)^(d/2-1) (x/(x+y))^((d+3)/2).

    The d-dimensional form of App. A (Maxwellian gas and tracer at temperature ratio beta,
    collisions weighted by their rate; derivation in docs/theory.md).  An independent
    check of :func:`omega_tilde` in both dimensions.  Slow (a quad per point): for tests.
    """
    from scipy.integrate import quad

    d = check_dimension(dimension)
    x = _check_beta(x)
    out = np.empty(x.shape)
    for idx in np.ndindex(x.shape):
        b = float(x[idx])
        integral = quad(lambda y: (1.0 - y) ** (0.5 * d - 1.0) * (b / (b + y)) ** (0.5 * (d + 3)),
                        0.0, 1.0, points=(b,) if b < 1.0 else None, epsabs=epsabs,
                        epsrel=epsrel, limit=200)[0]
        out[idx] = 1.0 - 0.5 * (d + 1) * (1.0 + b) / b * integral
    return scalar_or_array(out)


def mean_persistence_ratio(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0,
                           dimension=3):
    """<omega> = 1 - (2/(d+1)) (1+alpha0)/(1+m0/m) [1 - omega~_d(beta)] (Eq. omegral for d = 3,
    equivalently Eq. a22; its d = 2 form in docs/theory.md).

    The mean persistence ratio <(v2/v1) cos theta12> of tracer-gas collisions
    with Maxwellian gas and tracer at their HCS temperatures (App. A).  It
    depends on alpha, sigma0/sigma and chi's only through beta.
    Elastic limits: Eq. (a23) (0.405806 for m0 = m), Eq. (a24) for equal particles;
    disks: :func:`mean_persistence_ratio_elastic` with ``dimension=2``.
    """
    d = check_dimension(dimension)
    params = validate_parameters(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0)
    return scalar_or_array(_persistence_and_velocity(*params, d)[0])


def _mean_persistence(b, alpha0, mass_ratio, d):
    # 2/(d+1) is exactly the 1/2 of Eq. (omegral) for d = 3
    w = np.asarray(omega_tilde(b, dimension=d))
    return 1.0 - (2.0 / (d + 1)) * (1.0 + alpha0) / (1.0 + mass_ratio) * (1.0 - w)


def _persistence_and_velocity(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, d):
    """(<omega>, zeta tau0) on validated arrays, beta solved once."""
    b = _beta_root(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, d)
    zeta_tau0 = (1.0 - alpha**2) / (d * _upsilon(b, size_ratio, chi, chi0, d))  # Eq. (zetanu0)
    return _mean_persistence(b, alpha0, mass_ratio, d), zeta_tau0


def mean_persistence_ratio_elastic(mass_ratio, *, dimension=3):
    """<omega> for elastic collisions (alpha = alpha0 = 1, beta = m0/m); independent of
    sigma0/sigma.  With mu = m/(m+m0), mu0 = m0/(m+m0):

    d = 3: Eq. (a23) (Chapman & Cowling, Eq. 5.51,1),
           <omega> = mu0/2 + (mu0^2/(2 sqrt(mu))) ln((1 + sqrt(mu))/sqrt(mu0)), 0.405806 at m0 = m;
    d = 2: <omega> = (4 mu0^(3/2) - 1)/3 (App. A for disks, docs/theory.md), (sqrt2 - 1)/3 =
           0.138071 at m0 = m, -1/3 in the Lorentz limit m0/m -> 0 (the mean cosine of the
           hard-disk scattering angle).
    """
    d = check_dimension(dimension)
    m = check_positive("mass_ratio", mass_ratio, "m0/m")
    mu = 1.0 / (1.0 + m)
    mu0 = m / (1.0 + m)
    if d == 2:
        return scalar_or_array((4.0 * mu0**1.5 - 1.0) / 3.0)
    return scalar_or_array(
        0.5 * mu0 + 0.5 * mu0**2 / np.sqrt(mu) * np.log((1.0 + np.sqrt(mu)) / np.sqrt(mu0)))


def _a15_one_point(alpha0, mass_ratio, size_ratio, chi0, b, epsabs, epsrel):
    """Eq. (a15) and Eq. (a14) by nested scipy quadrature, Maxwellians (a16, a17) inserted.

    Units m = 1, T = 1, n = n0 = 1, sigma = 1: f(v) = (2 pi)^(-3/2) exp(-v^2/2),
    f0(v1) = (beta/(2 pi))^(3/2) exp(-beta v1^2/2) (since m0/T0 = beta m/T).
    N0 (Eq. a14) is integrated too rather than taken from Eq. (a18) (N0 = n0 nu0):
    P0(v1) = B1 sigma_bar^2 chi0 Int d^3v g f(v), B1 = pi (Eq. a4), and the
    angular mean of g = |v1 - v| is v1 + v^2/(3 v1) for v < v1, v + v1^2/(3 v)
    for v > v1.
    """
    from scipy.integrate import quad

    mu = 1.0 / (1.0 + mass_ratio)
    sigma_bar = 0.5 * (1.0 + size_ratio)

    def f(v):
        return (2.0 * math.pi) ** -1.5 * math.exp(-0.5 * v * v)

    def f0(v1):
        return (b / (2.0 * math.pi)) ** 1.5 * math.exp(-0.5 * b * v1 * v1)

    opts = dict(epsabs=epsabs, epsrel=epsrel, limit=200)

    def bracket_a15(v1):  # the square bracket of Eq. (a15)
        inner = quad(lambda v: v**4 / v1**3 * (v * v - 5.0 * v1 * v1) * f(v), 0.0, v1, **opts)[0]
        outer = quad(lambda v: v * (v1 * v1 - 5.0 * v * v) * f(v), v1, np.inf, **opts)[0]
        return inner + outer

    def mean_relative_speed(v1):  # Int d^3v g f(v)
        inner = quad(lambda v: v * v * (v1 + v * v / (3.0 * v1)) * f(v), 0.0, v1, **opts)[0]
        outer = quad(lambda v: v * v * (v + v1 * v1 / (3.0 * v)) * f(v), v1, np.inf, **opts)[0]
        return 4.0 * math.pi * (inner + outer)

    # Integrate over u = sqrt(beta) v1 so that f0 has unit width whatever beta is (heavy tracers).
    scale = 1.0 / math.sqrt(b)
    n0 = scale * quad(
        lambda u: 4.0 * math.pi * (u * scale) ** 2 * f0(u * scale) * math.pi * sigma_bar**2 * chi0
        * mean_relative_speed(u * scale),
        0.0, np.inf, **opts,
    )[0]
    integral = scale * quad(lambda u: (u * scale) ** 2 * f0(u * scale) * bracket_a15(u * scale),
                            0.0, np.inf, **opts)[0]
    pref = mu * (1.0 + alpha0)
    return 1.0 - 0.5 * pref + (8.0 / 15.0) * math.pi**3 * sigma_bar**2 * chi0 * pref / n0 * integral


def mean_persistence_ratio_quadrature(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0,
                                      epsabs=1e-12, epsrel=1e-11, dimension=3):
    """<omega> by numerical quadrature of Eq. (a15) with Maxwellians (Eqs. a14, a16, a17).

    An independent check of the closed form :func:`mean_persistence_ratio`
    (Eqs. omegral/a22): the integrals over v and v1 are done by
    ``scipy.integrate.quad`` (and N0 of Eq. a14 as well), not by the paper's closed-form
    evaluation, Eqs. (a20)-(a22).
    beta comes from :func:`theory.beta`.  Slow (tens of ms per point): for tests.

    Eq. (a15) is App. A's three-dimensional form (spherical coordinates about v1):
    ``dimension=2`` raises :class:`NoTwoDimensionalForm`; for disks the check is
    :func:`omega_tilde_quadrature`.
    """
    if check_dimension(dimension) == 2:
        raise NoTwoDimensionalForm(
            "no 2-D form: the nested quadrature of Eq. (a15) is App. A's three-dimensional "
            "(spherical-coordinate) calculation; for disks use omega_tilde_quadrature(beta, "
            "dimension=2), the d-dimensional integral of docs/theory.md")
    alpha, alpha0, mass_ratio, size_ratio, chi, chi0 = validate_parameters(
        alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0
    )
    b = np.asarray(beta(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0))
    out = np.empty(alpha.shape)
    for idx in np.ndindex(alpha.shape):
        out[idx] = _a15_one_point(alpha0[idx], mass_ratio[idx], size_ratio[idx], chi0[idx], b[idx],
                                  epsabs, epsrel)
    return scalar_or_array(out)


def _zeta_tau0(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, dimension):
    """zeta tau0 = (1 - alpha^2)/(d Upsilon) (Eq. zetanu0)."""
    d = check_dimension(dimension)
    params = validate_parameters(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0)
    return _persistence_and_velocity(*params, d)[1]


def velocity_ratio(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """<v1/v2> ~ (4d Upsilon + 1 - alpha^2)/(4d Upsilon - 1 + alpha^2) (Eq. vpvA; trapezoidal
    rule, Eq. v0e2).

    Estimated by v0(t)/v0(t + tau0) of the mean tracer speed (Eq. v1v2aprox).
    """
    x = _zeta_tau0(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, dimension)
    return scalar_or_array(_trapezoid(x))


def velocity_ratio_lrr(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """<v1/v2> ~ [1 - zeta tau0/2]^-1, left rectangle rule (Eq. v0e2LRR, App. B)."""
    x = _zeta_tau0(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, dimension)
    return scalar_or_array(_left_rectangle(x))


def velocity_ratio_rrr(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """<v1/v2> ~ 1 + zeta tau0/2, right rectangle rule (Eq. v0e2RRR, App. B)."""
    x = _zeta_tau0(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, dimension)
    return scalar_or_array(_right_rectangle(x))


def _trapezoid(x):
    return (1.0 + x / 4.0) / (1.0 - x / 4.0)  # Eq. (v0e2)


def _left_rectangle(x):
    return 1.0 / (1.0 - x / 2.0)  # Eq. (v0e2LRR)


def _right_rectangle(x):
    return 1.0 + x / 2.0  # Eq. (v0e2RRR)


def _perseverance(rule, alpha, alpha0, mass_ratio, size_ratio, chi, chi0, dimension):
    d = check_dimension(dimension)
    params = validate_parameters(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0)
    w, x = _persistence_and_velocity(*params, d)
    return scalar_or_array(rule(x) * w)


def perseverance(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """Perseverance Omega = <v1/v2> <omega> (Eqs. OmegaDef, Omegafinal).

    The ratio of the geometric collisional series, c_k ~ Omega^(k-1)
    (Eq. rbrkok).  Omega >= 1 (heavy, small tracers at strong inelasticity,
    e.g. m0/m = 6, sigma0/sigma = 1/2, alpha = alpha0 <~ 0.55) is unphysical:
    the series does not converge.
    """
    return _perseverance(_trapezoid, alpha, alpha0, mass_ratio, size_ratio, chi, chi0, dimension)


def perseverance_lrr(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """Omega_LRR = <omega>/(1 - (1-alpha^2)/(2d Upsilon)) (Eq. xgralEB, left rectangle rule)."""
    return _perseverance(_left_rectangle, alpha, alpha0, mass_ratio, size_ratio, chi, chi0,
                         dimension)


def perseverance_rrr(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """Omega_RRR = (1 + (1-alpha^2)/(2d Upsilon)) <omega> (Eq. xgralEC, right rectangle rule)."""
    return _perseverance(_right_rectangle, alpha, alpha0, mass_ratio, size_ratio, chi, chi0,
                         dimension)
