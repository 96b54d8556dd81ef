"""The d = 3 closed forms written out with d = 3 substituted, in the operation order `theory` has
always used for spheres: the reference against which the dimension-general code at
``dimension=3`` must agree bit for bit (tests/test_theory_disks.py).

Scalar inputs only (one point at a time); each expression is the paper's equation with d = 3.
"""

import math

import numpy as np

SQRT2 = math.sqrt(2.0)


def beta(alpha, alpha0, m, s, chi=1.0, chi0=1.0):
    """Eq. (ecubeta) with d = 3, by the same bisection in ln(beta)."""
    alpha, alpha0, m, s, chi, chi0 = (np.asarray(x, dtype=float)
                                      for x in (alpha, alpha0, m, s, chi, chi0))
    mu = 1.0 / (1.0 + m)
    sigma_bar = 0.5 * (1.0 + s)
    lhs = (1.0 - alpha**2) / 3
    c = (2.0 * SQRT2 / 3) * mu * (chi0 / chi) * sigma_bar ** 2 * (1.0 + alpha0)
    a = 0.5 * mu * (1.0 + alpha0)
    b_max = (2.0 * m + (1.0 - alpha0)) / (1.0 + alpha0)

    def excess(b):
        return c * np.sqrt((1.0 + b) / b) * (1.0 - a * (1.0 + b)) - lhs

    hi = np.log(b_max)
    lo = hi - 69.0
    for _ in range(20):
        short = excess(np.exp(lo)) <= 0.0
        if not short.any():
            break
        lo = np.where(short, lo - 69.0, lo)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        above = excess(np.exp(mid)) > 0.0
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    root = np.exp(0.5 * (lo + hi))
    return float(np.where(lhs == 0.0, b_max, root))


def upsilon(b, s, chi=1.0, chi0=1.0):
    return float((0.5 * (1.0 + s)) ** 2 * (chi0 / chi) * np.sqrt((1.0 + b) / (2.0 * b)))


def omega_tilde(x):
    return float(0.5 * x * (x / np.sqrt(1.0 + x) * np.arcsinh(1.0 / np.sqrt(x)) - 1.0))


def mean_persistence_ratio(b, alpha0, m):
    return 1.0 - 0.5 * (1.0 + alpha0) / (1.0 + m) * (1.0 - omega_tilde(b))


def zeta_tau0(alpha, ups):
    return (1.0 - alpha**2) / (3 * ups)


def trapezoid(x):
    return (1.0 + x / 4.0) / (1.0 - x / 4.0)


def left_rectangle(x):
    return 1.0 / (1.0 - x / 2.0)


def right_rectangle(x):
    return 1.0 + x / 2.0


def sonine(alpha, alpha0, m, s, b, chi=1.0, chi0=1.0):
    """(zeta*, nu_a*, nu_b*, nu_c*, nu_d*) of Eqs. (c2), (c3), (c6)-(c10) with d = 3."""
    d = 3.0
    mu = 1.0 / (1.0 + m)
    mu0 = m / (1.0 + m)
    lam = mu0 * (1.0 - b / m)
    geom = (0.5 * (1.0 + s)) ** (d - 1.0) * (chi0 / chi) * mu * (1.0 + alpha0)
    zeta = (1.0 - alpha**2) / d
    nu_a = SQRT2 / d * geom * np.sqrt((1.0 + b) / b)
    nu_b = 1.0 / (SQRT2 * d) * geom / np.sqrt(b * (1.0 + b))
    a0 = alpha0
    q = 2.0 * a0**2 - 0.5 * (d + 3.0) * a0 + d + 1.0
    r = (11.0 + d) * a0 - 5.0 * d - 7.0
    a_c = ((d + 2.0) * (1.0 + 2.0 * lam) + mu * (1.0 + b) * ((d + 2.0) * (1.0 - a0) - r * lam / b)
           + 3.0 * (d + 3.0) * lam**2 / b + 2.0 * mu**2 * q * (1.0 + b) ** 2 / b
           - (d + 2.0) * (1.0 + b) / b)
    e = d + 5.0 + (d + 2.0) * b
    a_d = (2.0 * mu**2 * ((1.0 + b) / b) ** 2 * q * e
           - mu * (1.0 + b) * (lam / b**2 * e * r
                               - (20.0 + d * (15.0 - 7.0 * a0) + d**2 * (1.0 - a0) - 28.0 * a0) / b
                               - (d + 2.0) ** 2 * (1.0 - a0))
           + 3.0 * (d + 3.0) * lam**2 / b**2 * e
           + 2.0 * lam / b * (24.0 + 11.0 * d + d**2 + (d + 2.0) ** 2 * b)
           + (d + 2.0) / b * (d + 3.0 + (d + 8.0) * b)
           - (d + 2.0) * (1.0 + b) / b**2 * (d + 3.0 + (d + 2.0) * b))
    nu_c = SQRT2 / (d * (d + 2.0)) * geom * np.sqrt(b / (1.0 + b)) * a_c
    nu_d = 1.0 / (SQRT2 * d * (d + 2.0)) * geom * (b / (1.0 + b)) ** 1.5 * (
        a_d - (d + 2.0) * (1.0 + b) / b * a_c)
    return zeta, nu_a, nu_b, nu_c, nu_d


def summary(alpha, alpha0, m, s, kappa=1.0, chi=1.0, chi0=1.0):
    """Every number of theory.summary at one point, each from its d = 3 formula."""
    b = beta(alpha, alpha0, m, s, chi, chi0)
    ups = upsilon(b, s, chi, chi0)
    w = mean_persistence_ratio(b, alpha0, m)
    x = zeta_tau0(alpha, ups)
    omega = trapezoid(x) * w
    valid = bool(np.isfinite(omega) and omega < 1.0)
    t_zeta = math.inf if alpha == 1.0 else 2.0 * 3 / (1.0 - alpha**2)
    tau0 = 1.0 / ups
    n_tilde = float(-1.0 / np.log(omega)) if 0.0 <= omega < 1.0 else math.nan
    if not math.isfinite(n_tilde):
        t_n = math.nan
    elif math.isfinite(t_zeta):
        t_n = float(t_zeta * np.expm1(n_tilde * tau0 / t_zeta))
    else:
        t_n = n_tilde * tau0
    zeta, nu_a, nu_b, nu_c, nu_d = sonine(alpha, alpha0, m, s, b, chi, chi0)
    d1 = 0.5 * (math.gamma(1.5) / math.gamma(2.0)) ** 2 * (m / b) / (nu_a - 0.5 * zeta)
    lam = 1.0 / (1.0 + nu_b * (zeta - nu_c) / ((nu_a - 0.5 * zeta) * (nu_d - 1.5 * zeta)))
    d2 = lam * d1

    def num(v):
        return float(v) if math.isfinite(v) else None

    return {
        "dimension": 3, "alpha": alpha, "alpha0": alpha0, "mass_ratio": m, "size_ratio": s,
        "chi": chi, "chi0": chi0, "kappa": kappa,
        "beta": b, "temperature_ratio": m / b, "upsilon": ups,
        "mean_persistence_ratio": w, "velocity_ratio": trapezoid(x), "perseverance": omega,
        "perseverance_lrr": left_rectangle(x) * w, "perseverance_rrr": right_rectangle(x) * w,
        "persistence_collisions": num(n_tilde),
        "msd_per_collision": 1.0 / (1.0 - omega) if valid else None, "valid": valid,
        "zeta_star": (1.0 - alpha**2) / 3, "t_zeta": num(t_zeta),
        "t_zeta_tracer": num(ups * t_zeta),
        "tau0": tau0, "t_persistence": num(t_n),
        "diffusion_sonine1": num(d1), "diffusion_sonine2": num(d2),
        "ell_e_sonine1": num(np.sqrt(2.0 * 3 * d1 * ups * b / m)),
        "ell_e_sonine2": num(np.sqrt(2.0 * 3 * d2 * ups * b / m)),
        "ell_e_random_walk": num(math.sqrt(2.0 * kappa / (1.0 - omega)) if valid else math.nan),
    }


def fourth_cumulant(a):
    return 16.0 * (1.0 - a) * (1.0 - 2.0 * a**2) / (81.0 - 17.0 * a + 30.0 * a**2 * (1.0 - a))


def critical_length(a, a2):
    zeta_star = (5.0 / 12.0) * (1.0 - a**2) * (1.0 + 3.0 * a2 / 16.0)
    nu_eta = (3.0 - a) * (1.0 + a) * (1.0 - a2 / 32.0) / 4.0
    eta_star = 1.0 / (nu_eta - 0.5 * zeta_star)
    return 1.25 * math.pi**1.5 * math.sqrt(eta_star / zeta_star)
