"""The homogeneous cooling state (HCS) of the gas and the tracer in it (Sec. II).

Units, fixed once for the whole package: gas particle diameter sigma = 1, gas
particle mass m = 1.  Times are in units of the initial mean free time
of the gas, tau(0) = 1/nu(0); temperatures relative to T(0).  The tracer
("intruder") has mass ratio m0/m and size ratio sigma0/sigma; alpha is the
gas-gas and alpha0 the tracer-gas coefficient of normal restitution.  chi and
chi0 are the pair correlations at contact (dilute gas: chi = chi0 = 1).
``dimension`` is d = 3 (hard spheres, the default) or d = 2 (hard disks); a
number density is then n sigma^d.

Everything broadcasts over numpy arrays; scalar input gives a numpy scalar.
"""

from __future__ import annotations

import math

import numpy as np

from ._domain import (
    check_dimension,
    check_nonnegative,
    check_positive,
    check_restitution,
    scalar_or_array,
    validate_parameters,
)

# The d-dependent prefactors, each written so that d = 3 evaluates exactly as the d = 3
# expressions always have (tests check every entry against its Gamma-function form).
# Eq. (nut): nu = [sqrt2 pi^((d-1)/2)/Gamma(d/2)] n sigma^(d-1) chi sqrt(2T/m) = C_nu n ...
_NU_PREFACTOR = {3: 4.0 * math.sqrt(math.pi), 2: 2.0 * math.sqrt(math.pi)}
# Eq. (eleM): l = Gamma((d+1)/2)/(sqrt2 pi^((d-1)/2) n sigma^(d-1) chi) = 1/(C_l n ...)
_MFP_DENOMINATOR = {3: math.sqrt(2.0) * math.pi, 2: 2.0 * math.sqrt(2.0)}
# L_c/l = [pi (d+2) Gamma(d/2)/(2 Gamma((d+1)/2))] sqrt(eta*/zeta*) (docs/theory.md)
_CRITICAL_LENGTH_PREFACTOR = {3: 1.25 * math.pi**1.5, 2: 4.0 * math.sqrt(math.pi)}

__all__ = [
    "beta",
    "temperature_ratio",
    "upsilon",
    "collision_frequency_ratio",
    "collision_frequency",
    "tracer_collision_frequency",
    "reduced_cooling_rate",
    "cooling_time",
    "tracer_cooling_time",
    "haff_temperature",
    "gas_collisions",
    "tracer_collisions",
    "tracer_collisions_time",
    "mean_free_path",
    "tracer_mean_free_path",
    "hcs_fourth_cumulant",
    "cooling_rate_sonine",
    "critical_length",
    "collision_frequency_sonine",
    "reduced_shear_viscosity",
]


# ---------------------------------------------------------------------------
# Temperature ratio (Eq. ecubeta)
# ---------------------------------------------------------------------------

def _beta_coefficients(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, d):
    """Write Eq. (ecubeta) as  L = C * sqrt((1+b)/b) * (1 - a (1+b))."""
    mu = 1.0 / (1.0 + mass_ratio)
    sigma_bar = 0.5 * (1.0 + size_ratio)
    lhs = (1.0 - alpha**2) / d
    c = (2.0 * math.sqrt(2.0) / d) * mu * (chi0 / chi) * sigma_bar ** (d - 1) * (1.0 + alpha0)
    a = 0.5 * mu * (1.0 + alpha0)
    return lhs, c, a


def beta(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    r"""beta = m0 T / (m T0), the unique positive root of Eq. (ecubeta) (Eq. 2.2).

    Eq. (ecubeta), with mu = m/(m+m0) and sigma_bar = (sigma+sigma0)/2,

        (1-alpha^2)/d = (2 sqrt2/d) mu (chi0/chi) (sigma_bar/sigma)^(d-1)
                        sqrt((1+beta)/beta) (1+alpha0) [1 - mu (1+beta)(1+alpha0)/2],

    is Maxwellian kinetic theory's condition zeta = zeta0 (equal cooling rates
    of gas and tracer).  Writing its right side as
    C sqrt((1+b)/b) (1 - a(1+b)) with a = mu(1+alpha0)/2 < 1: the left side is
    >= 0, so a root needs b <= b_max = 1/a - 1 (> 0); on (0, b_max] both
    factors are positive and strictly decreasing, so the right side falls
    strictly from +infinity to 0 and the root is unique; for b > b_max the
    right side is negative.  For alpha = 1 the root is b_max exactly, which for
    alpha0 = 1 is m0/m (equipartition).

    Solved by vectorised bisection in ln(beta) on (b_max 1e-30, b_max]
    (the right side is monotone there, so bisection cannot fail), to machine
    precision.  For sigma0 = sigma the dimension cancels from Eq. (ecubeta):
    beta is then the same for disks and spheres.
    """
    d = check_dimension(dimension)
    params = validate_parameters(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0)
    return scalar_or_array(_beta_root(*params, d))


def _beta_root(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, d):
    """The bisection of :func:`beta` on validated, broadcast arrays."""
    lhs, c, a = _beta_coefficients(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, d)
    # b_max = 1/a - 1, written so that alpha0 = 1 gives m0/m to the last bit even for m0 << m
    b_max = (2.0 * mass_ratio + (1.0 - alpha0)) / (1.0 + alpha0)

    def excess(b):  # decreasing in b on (0, b_max]
        return c * np.sqrt((1.0 + b) / b) * (1.0 - a * (1.0 + b)) - lhs

    hi = np.log(b_max)
    lo = hi - 69.0  # b_max * 1e-30
    # The right side ~ C/sqrt(b) near 0; widen the bracket if (absurdly) needed.
    for _ in range(20):
        short = excess(np.exp(lo)) <= 0.0
        if not short.any():
            break
        lo = np.where(short, lo - 69.0, lo)
    for _ in range(64):  # bracket width in ln(beta) 69 * 2^-64 ~ 4e-18: below double precision
        mid = 0.5 * (lo + hi)
        above = excess(np.exp(mid)) > 0.0
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    root = np.exp(0.5 * (lo + hi))
    # lhs = 0 (alpha = 1): the root is b_max exactly, not its bisection estimate.
    return np.where(lhs == 0.0, b_max, root)


def temperature_ratio(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """T0/T = (m0/m)/beta, the tracer-to-gas temperature ratio (Eqs. 2.2, ecubeta).

    Time independent in the HCS.  The Maxwellian estimate of Eq. (ecubeta) fails for
    heavy tracers at strong inelasticity (Santos & Dufty, PRL 86, 4823 (2001)).
    """
    b = beta(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0, dimension=dimension)
    return scalar_or_array(np.asarray(mass_ratio, dtype=float) / b)


def upsilon(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """Upsilon = nu0/nu = (sigma_bar/sigma)^(d-1) (chi0/chi) sqrt((1+beta)/(2 beta))
    (Eq. Upsilon-def).

    Ratio of the tracer-gas collision frequency nu0 to the gas-gas collision
    frequency nu (Eq. nu0nu).
    """
    d = check_dimension(dimension)
    alpha, alpha0, mass_ratio, size_ratio, chi, chi0 = validate_parameters(
        alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0
    )
    b = _beta_root(alpha, alpha0, mass_ratio, size_ratio, chi, chi0, d)
    return scalar_or_array(_upsilon(b, size_ratio, chi, chi0, d))


def _upsilon(b, size_ratio, chi, chi0, d):
    sigma_bar = 0.5 * (1.0 + size_ratio)
    return sigma_bar ** (d - 1) * (chi0 / chi) * np.sqrt((1.0 + b) / (2.0 * b))


collision_frequency_ratio = upsilon  # nu0/nu, Eq. (nu0nu): the same number under its physical name


def collision_frequency(density, temperature=1.0, *, mass=1.0, sigma=1.0, chi=1.0, dimension=3):
    """Maxwellian gas-gas collision frequency nu of Eq. (nut): the mean collision rate of a gas
    particle when gas velocities are Maxwellian.

    Eq. (nut) reads nu = sqrt2 pi^((d-1)/2)/Gamma(d/2) n sigma^(d-1) chi v_th with
    v_th = sqrt(2T/m) (Eq. vth), i.e.

        d = 3:  nu = 4 sqrt(pi) n sigma^2 chi sqrt(T/m),
        d = 2:  nu = 2 sqrt(pi) n sigma chi sqrt(T/m);

    ``density`` is n in units of sigma^-d.  A collision frequency counted in a simulation
    of the true HCS differs by :func:`collision_frequency_sonine` = 1 - a2/16.
    """
    d = check_dimension(dimension)
    n = check_positive("density", density, "number density n")
    t = check_positive("temperature", temperature)
    m = check_positive("mass", mass)
    s = check_positive("sigma", sigma)
    c = check_positive("chi", chi)
    return scalar_or_array(_NU_PREFACTOR[d] * n * s ** (d - 1) * c * np.sqrt(t / m))


def tracer_collision_frequency(alpha, alpha0, mass_ratio, size_ratio, density, temperature=1.0,
                               *, chi=1.0, chi0=1.0, dimension=3):
    """Tracer-gas collision frequency nu0 = Upsilon nu (Eq. nu0nu), gas units m = sigma = 1.

    ``temperature`` is the gas temperature T (the tracer's is T0 = T * T0/T).
    """
    ups = np.asarray(upsilon(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0,
                             dimension=dimension))
    return scalar_or_array(ups * collision_frequency(density, temperature, chi=chi,
                                                     dimension=dimension))


def reduced_cooling_rate(alpha, *, dimension=3):
    """zeta* = zeta/nu = (1 - alpha^2)/d (Maxwellian, Eq. c2; also zeta tau = (1-alpha^2)/d in
    Sec. V B).

    See :func:`cooling_rate_sonine` for the first correction in the fourth
    cumulant a2.
    """
    d = check_dimension(dimension)
    a = check_restitution("alpha", alpha)
    return scalar_or_array((1.0 - a**2) / d)


def cooling_time(alpha, *, dimension=3):
    """t_zeta/tau(0) = 2d/(1 - alpha^2) (Sec. II, before Eq. tzetatau0); +inf for alpha = 1.

    t_zeta = 2/zeta(0) is Haff's cooling time (Eq. HaffLaw).
    """
    d = check_dimension(dimension)
    a = check_restitution("alpha", alpha)
    with np.errstate(divide="ignore"):
        return scalar_or_array(np.where(a == 1.0, np.inf, 2.0 * d / (1.0 - a**2)))


def tracer_cooling_time(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """t_zeta/tau0(0) = 2d Upsilon/(1 - alpha^2) (Eq. tzetatau0); +inf for alpha = 1.

    tau0(0) = 1/nu0(0) is the initial mean time between tracer collisions.
    """
    ups = np.asarray(upsilon(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0,
                             dimension=dimension))
    return scalar_or_array(ups * np.asarray(cooling_time(alpha, dimension=dimension)))


def haff_temperature(t, alpha, *, dimension=3):
    """T(t)/T(0) = 1/(1 + t/t_zeta)^2, Haff's law (Eq. HaffLaw), t in units of tau(0).

    The tracer follows the same law, T0(t)/T0(0) (Eq. HaffLaw0).
    """
    t = check_nonnegative("t", t, "time in units of tau(0)")
    tz = np.asarray(cooling_time(alpha, dimension=dimension))
    with np.errstate(invalid="ignore"):
        return scalar_or_array(1.0 / (1.0 + np.where(np.isinf(tz), 0.0, t / tz)) ** 2)


def _collisions_up_to(t, t_zeta_over_tau):
    """(t_zeta/tau) ln(1 + t/t_zeta) in units of tau, with the elastic limit t/tau."""
    tz = np.asarray(t_zeta_over_tau, dtype=float)
    finite = np.isfinite(tz)
    tz_safe = np.where(finite, tz, 1.0)
    with np.errstate(invalid="ignore", over="ignore"):
        s = np.where(finite, tz_safe * np.log1p(t / tz_safe), t)
    return s


def gas_collisions(t, alpha, *, dimension=3):
    """s(t) = (t_zeta/tau(0)) ln(1 + t/t_zeta), mean collisions of a gas particle by t (Eq. sself).

    t in units of tau(0); s(t) = t for alpha = 1.
    """
    t = check_nonnegative("t", t, "time in units of tau(0)")
    tz = np.asarray(cooling_time(alpha, dimension=dimension))
    return scalar_or_array(_collisions_up_to(t, tz))


def tracer_collisions(t, alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, dimension=3):
    """s0(t) = (t_zeta/tau0(0)) ln(1 + t/t_zeta) = Upsilon s(t), mean tracer collisions by t
    (Eqs. 2.3, s0t).

    t in units of tau(0) (the gas's initial mean free time).
    """
    t = check_nonnegative("t", t, "time in units of tau(0)")
    ups = np.asarray(upsilon(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0,
                             dimension=dimension))
    tz = np.asarray(cooling_time(alpha, dimension=dimension))
    return scalar_or_array(ups * _collisions_up_to(t, tz))


def tracer_collisions_time(n, alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0,
                           dimension=3):
    """The time t (units of tau(0)) by which the tracer has collided n times on average:
    Eq. s0t inverted, t = t_zeta expm1(n tau0(0)/t_zeta) (n tau0(0) for alpha = 1; +inf where
    it overflows).  The gas's own s(t) inverted is the equal tracer (alpha0 = alpha, m0/m =
    sigma0/sigma = 1).  The time grows exponentially with n in the HCS: the collisions grow
    only like ln t."""
    n = check_nonnegative("n", n, "number of collisions")
    ups = np.asarray(upsilon(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0,
                             dimension=dimension))
    tz = np.asarray(cooling_time(alpha, dimension=dimension)) * np.ones_like(ups)
    finite = np.isfinite(tz)
    tz_safe = np.where(finite, tz, 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        x = n / (ups * tz_safe)
        t = np.where(finite, np.where(x < 700, tz_safe * np.expm1(np.minimum(x, 700)), np.inf),
                     n / ups)
    return scalar_or_array(t)


def mean_free_path(density, *, sigma=1.0, chi=1.0, dimension=3):
    """Maxwell mean free path of the gas l = <v>/nu (Eq. eleM, the mean speed over Eq. nut).

    l = Gamma((d+1)/2)/(sqrt2 pi^((d-1)/2) n sigma^(d-1) chi):

        d = 3:  l = 1/(sqrt2 pi n sigma^2 chi),
        d = 2:  l = 1/(2 sqrt2 n sigma chi)     (sigma the disk diameter).

    ``density`` is the number density n in units of sigma^-d.  Time independent in the HCS.
    """
    d = check_dimension(dimension)
    n = check_positive("density", density, "number density n")
    s = check_positive("sigma", sigma)
    c = check_positive("chi", chi)
    return scalar_or_array(1.0 / (_MFP_DENOMINATOR[d] * n * s ** (d - 1) * c))


def tracer_mean_free_path(alpha, alpha0, mass_ratio, size_ratio, density=None, *, chi=1.0, chi0=1.0,
                          dimension=3):
    """Maxwell mean free path of the tracer, l0 = l/(Upsilon sqrt(beta)) (Eq. ele0M).

    With ``density`` (n sigma^d) it returns l0 in units of sigma; without it,
    the ratio l0/l.  The paper identifies the Maxwell mean free paths with the
    measured mean free paths <r> (Sec. VI).
    """
    kw = dict(chi=chi, chi0=chi0, dimension=dimension)
    ups = np.asarray(upsilon(alpha, alpha0, mass_ratio, size_ratio, **kw))
    b = np.asarray(beta(alpha, alpha0, mass_ratio, size_ratio, **kw))
    ratio = 1.0 / (ups * np.sqrt(b))
    if density is None:
        return scalar_or_array(ratio)
    ell = np.asarray(mean_free_path(density, chi=chi, dimension=dimension))
    return scalar_or_array(ratio * ell)


# ---------------------------------------------------------------------------
# Beyond the Maxwellian: the fourth cumulant, the cooling rate, the shear mode
# ---------------------------------------------------------------------------


def hcs_fourth_cumulant(alpha, *, form="standard", dimension=3):
    """Fourth cumulant a2 of the HCS velocity distribution, first Sonine approximation
    (van Noije & Ernst, Granular Matter 1, 57 (1998)):

        a2 = 16 (1-alpha)(1-2 alpha^2) / [9 + 24d - alpha(41 - 8d) + 30 alpha^2 (1-alpha)],

    denominator 81 - 17 alpha + 30 alpha^2 (1-alpha) for spheres, 57 - 25 alpha +
    30 alpha^2 (1-alpha) for disks.  a2 = <c^4>/<c^4>_Maxwell - 1.

    form : {"standard", "ratio"}
        "ratio" returns a2/(1 + a2), which equals the standard form to first order in a2.
    """
    d = check_dimension(dimension)
    a = check_restitution("alpha", alpha)
    denominator = (9.0 + 24.0 * d) - (41.0 - 8.0 * d) * a + 30.0 * a**2 * (1.0 - a)
    a2 = 16.0 * (1.0 - a) * (1.0 - 2.0 * a**2) / denominator
    if form == "standard":
        return scalar_or_array(a2)
    if form == "ratio":
        return scalar_or_array(a2 / (1.0 + a2))
    raise ValueError(f"form must be 'standard' or 'ratio'; got {form!r}")


def _fourth_cumulant(a, a2, d):
    """a2 as given, or the van Noije-Ernst value (standard form)."""
    return np.asarray(hcs_fourth_cumulant(a, dimension=d)) if a2 is None else np.asarray(a2, float)


def cooling_rate_sonine(alpha, *, a2=None, dimension=3):
    """zeta/nu = ((1-alpha^2)/d)(1 + 3 a2/16), the cooling rate with the first Sonine
    correction (van Noije & Ernst 1998), nu the Maxwellian collision frequency of Eq. (nut).

    a2 defaults to :func:`hcs_fourth_cumulant` (standard form).  With a2 = 0
    this is :func:`reduced_cooling_rate` (Eq. c2).
    """
    d = check_dimension(dimension)
    a = check_restitution("alpha", alpha)
    a2 = _fourth_cumulant(a, a2, d)
    return scalar_or_array((1.0 - a**2) / d * (1.0 + 3.0 * a2 / 16.0))


def collision_frequency_sonine(alpha, *, a2=None, dimension=3):
    """nu_HCS/nu = 1 - a2/16: the collision frequency a simulation of the true HCS counts,
    relative to the Maxwellian nu of Eq. (nut).

    The mean relative speed <g> of two particles whose velocity distributions carry the
    first Sonine correction a2 S2(c^2) is <g>_Maxwell (1 - a2/16) in any dimension
    (derivation in docs/theory.md).  So the cooling rate per counted collision is
    :func:`cooling_rate_sonine` divided by this.  a2 defaults to :func:`hcs_fourth_cumulant`.
    """
    d = check_dimension(dimension)
    a = check_restitution("alpha", alpha)
    a2 = np.broadcast_arrays(a, _fourth_cumulant(a, a2, d))[1]
    return scalar_or_array(1.0 - a2 / 16.0)


def _shear_viscosity_and_cooling(a, a2, d):
    """(eta*, zeta*) of the dilute HCS, first Sonine, in the units of eta0 and nu0 = p/eta0."""
    zeta_star = ((d + 2) / (4 * d)) * (1.0 - a**2) * (1.0 + 3.0 * a2 / 16.0)
    # nu_eta* = (3/(4d)) (1 - alpha + 2d/3)(1 + alpha)(1 - a2/32), grouped so that d = 3
    # is exactly (3 - alpha)(1 + alpha)(1 - a2/32)/4
    nu_eta = ((2 * d + 3) / 3 - a) * (1.0 + a) * (1.0 - a2 / 32.0) * (3 / (4 * d))
    return 1.0 / (nu_eta - 0.5 * zeta_star), zeta_star


def reduced_shear_viscosity(alpha, *, a2=None, dimension=3):
    r"""eta* = eta/eta0 = 1/(nu_eta* - zeta*/2), the shear viscosity of the dilute HCS in the
    first Sonine approximation (Brey, Dufty, Kim & Santos, PRE 58, 4638 (1998)), with

        nu_eta* = (3/(4d)) (1 - alpha + 2d/3)(1 + alpha)(1 - a2/32),
        zeta*   = ((d+2)/(4d)) (1 - alpha^2)(1 + 3 a2/16)        (= zeta/nu0),

    in units of the elastic dilute first-Sonine viscosity
    eta0 = ((d+2)/8) Gamma(d/2) pi^(-(d-1)/2) sqrt(m T) / sigma^(d-1) (5/(16 sigma^2)
    sqrt(m T/pi) for spheres, (1/(2 sigma)) sqrt(m T/pi) for disks) and of nu0 = n T/eta0
    = (4/(d+2)) nu.  eta* = 1 for alpha = 1.  a2 defaults to :func:`hcs_fourth_cumulant`.
    """
    d = check_dimension(dimension)
    a = check_restitution("alpha", alpha)
    return scalar_or_array(_shear_viscosity_and_cooling(a, _fourth_cumulant(a, a2, d), d)[0])


def critical_length(alpha, *, a2=None, dimension=3):
    r"""L_c/l, the box size above which the HCS is unstable to the shear mode (dilute gas).

    l is the Maxwell mean free path of Eq. (eleM).  A transverse velocity perturbation
    u_perp ~ exp(ik.r) obeys d_t u_perp = -(eta/rho) k^2 u_perp while the thermal speed
    decays as d_t ln v_th = -zeta/2; in units of v_th it grows as
    exp[(zeta/2 - eta k^2/rho) t].  It is unstable for k < k_c with

        k_c^2 = rho zeta / (2 eta),        rho = m n.

    With eta = eta* eta0, zeta = zeta* nu0 (:func:`reduced_shear_viscosity`) and the
    mean free path of Eq. (eleM) (derivation in docs/theory.md),

        L_c/l = 2 pi/(k_c l) = [pi (d+2) Gamma(d/2)/(2 Gamma((d+1)/2))] sqrt(eta*/zeta*)
              = (5 pi^(3/2)/4) sqrt(eta*/zeta*)   (spheres),  4 sqrt(pi) sqrt(eta*/zeta*)  (disks).

    Spheres: 25.30 (alpha = 0.9), 16.18 (0.7), 14.05 (0.5); disks: 23.36, 14.69, 12.55;
    +inf for alpha = 1.  a2 defaults to :func:`hcs_fourth_cumulant` (standard form).
    """
    d = check_dimension(dimension)
    a = check_restitution("alpha", alpha)
    eta_star, zeta_star = _shear_viscosity_and_cooling(a, _fourth_cumulant(a, a2, d), d)
    with np.errstate(divide="ignore"):
        ratio = np.where(zeta_star > 0.0, eta_star / np.where(zeta_star > 0, zeta_star, 1.0),
                         np.inf)
    return scalar_or_array(_CRITICAL_LENGTH_PREFACTOR[d] * np.sqrt(ratio))
