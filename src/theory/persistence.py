"""Mean persistence ratio, velocity ratio and perseverance (Sec. V, Apps. A and B), d = 3.

Signature of every function: (alpha, alpha0, mass_ratio, size_ratio, *, chi=1, chi0=1),
broadcasting over numpy arrays.  All results are dimensionless.
"""

from __future__ import annotations

import math

import numpy as np

from ._domain import scalar_or_array, validate_parameters
from .hcs import D, _beta_root, _upsilon, beta

__all__ = [
    "omega_tilde",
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


def omega_tilde(x):
    """omega~(x) = (x/2) [ x/sqrt(1+x) ln((1+sqrt(1+x))/sqrt(x)) - 1 ] (below Eq. omegral), x > 0.

    ln((1+sqrt(1+x))/sqrt(x)) = arcsinh(1/sqrt(x)), the form of Eq. (a22).
    """
    x = np.asarray(x, dtype=float)
    if not (x > 0).all():
        raise ValueError("omega_tilde: x (= beta) must be > 0")
    return scalar_or_array(0.5 * x * (x / np.sqrt(1.0 + x) * np.arcsinh(1.0 / np.sqrt(x)) - 1.0))


def mean_persistence_ratio(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0):
    """<omega> = 1 - (1/2) (1+alpha0)/(1+m0/m) [1 - omega~(beta)] (Eq. omegral; equivalently Eq. a22).

    The mean persistence ratio <(v2/v1) cos theta12> of tracer-gas collisions
    with Maxwellian gas and tracer at their HCS temperatures (App. A).  It
    depends on alpha, sigma0/sigma and chi's only through beta.
    Elastic limits: Eq. (a23) (0.405806 for m0 = m), Eq. (a24) for equal particles.
    """
    params = validate_parameters(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0)
    return scalar_or_array(_persistence_and_velocity(*params)[0])


def _mean_persistence(b, alpha0, mass_ratio):
    return 1.0 - 0.5 * (1.0 + alpha0) / (1.0 + mass_ratio) * (1.0 - np.asarray(omega_tilde(b)))


def _persistence_and_velocity(alpha, alpha0, mass_ratio, size_ratio, chi, chi0):
    """(<omega>, zeta tau0) on validated arrays, beta solved once."""
    b = _beta_root(alpha, alpha0, mass_ratio, size_ratio, chi, chi0)
    zeta_tau0 = (1.0 - alpha**2) / (D * _upsilon(b, size_ratio, chi, chi0))  # Eq. (zetanu0)
    return _mean_persistence(b, alpha0, mass_ratio), zeta_tau0


def mean_persistence_ratio_elastic(mass_ratio):
    """<omega> for elastic collisions (alpha = alpha0 = 1, beta = m0/m), Eq. (a23) (Chapman-Cowling 5.51,1).

    <omega> = mu0/2 + (mu0^2/(2 sqrt(mu))) ln((1 + sqrt(mu))/sqrt(mu0)),
    mu = m/(m+m0), mu0 = m0/(m+m0).  Independent of sigma0/sigma.
    """
    from ._domain import check_positive

    m = check_positive("mass_ratio", mass_ratio, "m0/m")
    mu = 1.0 / (1.0 + m)
    mu0 = m / (1.0 + m)
    return scalar_or_array(0.5 * mu0 + 0.5 * mu0**2 / np.sqrt(mu) * np.log((1.0 + np.sqrt(mu)) / np.sqrt(mu0)))


def _a15_one_point(alpha0, mass_ratio, size_ratio, chi0, b, epsabs, epsrel):
    """Eq. (a15) and Eq. (a14) by nested scipy quadrature, Maxwellians (a16, a17) inserted.

    Units m = 1, T = 1, n = n0 = 1, sigma = 1: f(v) = (2 pi)^(-3/2) exp(-v^2/2),
    f0(v1) = (beta/(2 pi))^(3/2) exp(-beta v1^2/2) (since m0/T0 = beta m/T).
    N0 (Eq. a14) is integrated too rather than taken from Eq. (a18):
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
                                      epsabs=1e-12, epsrel=1e-11):
    """<omega> by numerical quadrature of Eq. (a15) with Maxwellians (Eqs. a14, a16, a17).

    An independent check of the closed form :func:`mean_persistence_ratio`
    (Eqs. omegral/a22): the integrals over v and v1 are done by
    ``scipy.integrate.quad`` (and N0 of Eq. a14 as well), not by Eqs. (a20)-(a22).
    beta comes from :func:`theory.beta`.  Slow (tens of ms per point): for tests.
    """
    alpha, alpha0, mass_ratio, size_ratio, chi, chi0 = validate_parameters(
        alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0
    )
    b = np.asarray(beta(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0))
    out = np.empty(alpha.shape)
    for idx in np.ndindex(alpha.shape):
        out[idx] = _a15_one_point(alpha0[idx], mass_ratio[idx], size_ratio[idx], chi0[idx], b[idx],
                                  epsabs, epsrel)
    return scalar_or_array(out)


def _zeta_tau0(alpha, alpha0, mass_ratio, size_ratio, chi, chi0):
    """zeta tau0 = (1 - alpha^2)/(d Upsilon) (Eq. zetanu0)."""
    params = validate_parameters(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0)
    return _persistence_and_velocity(*params)[1]


def velocity_ratio(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0):
    """<v1/v2> ~ (4d Upsilon + 1 - alpha^2)/(4d Upsilon - 1 + alpha^2) (Eq. vpvA; trapezoidal rule, Eq. v0e2).

    Estimated by v0(t)/v0(t + tau0) of the mean tracer speed (Eq. v1v2aprox).
    """
    return scalar_or_array(_trapezoid(_zeta_tau0(alpha, alpha0, mass_ratio, size_ratio, chi, chi0)))


def velocity_ratio_lrr(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0):
    """<v1/v2> ~ [1 - zeta tau0/2]^-1, left rectangle rule (Eq. v0e2LRR, App. B)."""
    return scalar_or_array(_left_rectangle(_zeta_tau0(alpha, alpha0, mass_ratio, size_ratio, chi, chi0)))


def velocity_ratio_rrr(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0):
    """<v1/v2> ~ 1 + zeta tau0/2, right rectangle rule (Eq. v0e2RRR, App. B)."""
    return scalar_or_array(_right_rectangle(_zeta_tau0(alpha, alpha0, mass_ratio, size_ratio, chi, chi0)))


def _trapezoid(x):
    return (1.0 + x / 4.0) / (1.0 - x / 4.0)  # Eq. (v0e2)


def _left_rectangle(x):
    return 1.0 / (1.0 - x / 2.0)  # Eq. (v0e2LRR)


def _right_rectangle(x):
    return 1.0 + x / 2.0  # Eq. (v0e2RRR)


def _perseverance(rule, alpha, alpha0, mass_ratio, size_ratio, chi, chi0):
    params = validate_parameters(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0)
    w, x = _persistence_and_velocity(*params)
    return scalar_or_array(rule(x) * w)


def perseverance(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0):
    """Perseverance Omega = <v1/v2> <omega> (Eqs. OmegaDef, Omegafinal).

    The ratio of the geometric collisional series, c_k ~ Omega^(k-1)
    (Eq. rbrkok).  Omega >= 1 (heavy, small tracers at strong inelasticity,
    e.g. m0/m = 6, sigma0/sigma = 1/2, alpha = alpha0 <~ 0.55) is unphysical:
    the series does not converge.
    """
    return _perseverance(_trapezoid, alpha, alpha0, mass_ratio, size_ratio, chi, chi0)


def perseverance_lrr(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0):
    """Omega_LRR = <omega>/(1 - (1-alpha^2)/(2d Upsilon)) (Eq. xgralEB, left rectangle rule)."""
    return _perseverance(_left_rectangle, alpha, alpha0, mass_ratio, size_ratio, chi, chi0)


def perseverance_rrr(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0):
    """Omega_RRR = (1 + (1-alpha^2)/(2d Upsilon)) <omega> (Eq. xgralEC, right rectangle rule)."""
    return _perseverance(_right_rectangle, alpha, alpha0, mass_ratio, size_ratio, chi, chi0)
