"""theory: HCS, persistence and perseverance against the paper's numbers and independent computations."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import theory
from theory.table1 import TABLE1_COMPLETE_ROWS, TABLE1_OMEGA, TABLE1_PARAMETERS

PARAM_FUNCTIONS = [
    theory.beta, theory.temperature_ratio, theory.upsilon, theory.mean_persistence_ratio,
    theory.velocity_ratio, theory.velocity_ratio_lrr, theory.velocity_ratio_rrr,
    theory.perseverance, theory.perseverance_lrr, theory.perseverance_rrr,
    theory.tracer_cooling_time, theory.tracer_mean_free_path,
    theory.diffusion_sonine1, theory.diffusion_sonine2, theory.sonine_correction,
    theory.effective_free_path_sonine, theory.effective_free_path_random_walk,
]


def random_grid(n=40, seed=7):
    rng = np.random.default_rng(seed)
    return (rng.uniform(0.05, 1.0, n), rng.uniform(0.05, 1.0, n),
            10 ** rng.uniform(-1.5, 1.5, n), 10 ** rng.uniform(-1, 1, n))


# --- Table I -----------------------------------------------------------------

def test_perseverance_reproduces_every_row_of_table1():
    a, a0, m, s = TABLE1_PARAMETERS.T
    omega = theory.perseverance(a, a0, m, s)
    assert omega.shape == (24,)
    # the paper prints 4 decimals: agreement within its rounding (and the brief's 1e-4)
    np.testing.assert_allclose(omega, TABLE1_OMEGA, atol=5e-5 + 1e-12, rtol=0)


def test_table1_data_module_holds_only_what_is_printed():
    assert TABLE1_PARAMETERS.shape == (24, 4) and TABLE1_OMEGA.shape == (24,)
    assert len(TABLE1_COMPLETE_ROWS) == 4
    for row in TABLE1_COMPLETE_ROWS:
        assert row["mass_ratio"] == row["size_ratio"] == 1.0 and row["alpha"] == row["alpha0"]
        assert len(row["ratios"]) == len(row["ratios_se"]) == 4
        assert TABLE1_OMEGA[row["row"]] == row["omega"]
        assert tuple(TABLE1_PARAMETERS[row["row"]]) == (row["alpha"], row["alpha0"], 1.0, 1.0)
    assert TABLE1_COMPLETE_ROWS[0]["ratios"] == (0.683, 0.683, 0.683, 0.684)
    assert TABLE1_COMPLETE_ROWS[3]["ratios_se"] == (0.0, 0.001, 0.002, 0.005)


# --- beta / temperature ratio (Eq. ecubeta) ------------------------------------

def ecubeta_excess(b, alpha, alpha0, m, s, chi=1.0, chi0=1.0):
    """Right side minus left side of Eq. (ecubeta), written out afresh from the paper."""
    mu = 1.0 / (1.0 + m)
    sb = (1.0 + s) / 2.0
    rhs = (2 * math.sqrt(2) / 3) * mu * (chi0 / chi) * sb**2 * math.sqrt((1 + b) / b) * (1 + alpha0) * (
        1 - 0.5 * mu * (1 + b) * (1 + alpha0))
    return rhs - (1 - alpha**2) / 3


@pytest.mark.parametrize("alpha,alpha0,m,s", [
    (0.4, 0.4, 1, 1), (0.5, 0.9, 6, 0.5), (0.9, 0.3, 0.1, 3), (0.05, 0.05, 30, 0.2),
    (0.99, 1.0, 0.02, 10), (1.0, 0.7, 1, 1), (0.2, 1.0, 5, 1), (0.7, 0.7, 1e-3, 1), (0.7, 0.7, 1e3, 1),
])
def test_beta_is_the_unique_positive_root(alpha, alpha0, m, s):
    b = float(theory.beta(alpha, alpha0, m, s))
    # independent root finder on the physical bracket
    b_max = (2 * m + 1 - alpha0) / (1 + alpha0)
    ref = brentq(ecubeta_excess, b_max * 1e-14, b_max, args=(alpha, alpha0, m, s), xtol=1e-300, rtol=1e-15) \
        if alpha < 1 else b_max
    assert b == pytest.approx(ref, rel=1e-12)
    # uniqueness: exactly one sign change of the equation over a dense grid of beta > 0
    grid = np.geomspace(1e-8 * b, 1e4 * max(b_max, 1.0), 20001)
    vals = np.array([ecubeta_excess(x, alpha, alpha0, m, s) for x in grid])
    changes = np.flatnonzero(np.sign(vals[1:]) != np.sign(vals[:-1]))
    if alpha < 1:
        assert len(changes) == 1
        assert grid[changes[0]] <= b <= grid[changes[0] + 1]
    else:  # root on the boundary b_max: the function touches zero there and is negative beyond
        assert (vals[grid < 0.999 * b] > 0).all() and (vals[grid > 1.001 * b] < 0).all()


def test_beta_solves_the_equation_to_rounding():
    a, a0, m, s = random_grid()
    b = theory.beta(a, a0, m, s)
    res = np.array([ecubeta_excess(*args) for args in zip(b, a, a0, m, s)])
    assert np.abs(res).max() < 1e-13


def test_beta_is_a_root_of_the_cubic_form():
    # squaring Eq. (ecubeta): L^2 b = C^2 (1+b)(1 - a - a b)^2, a cubic in b (Sec. II)
    alpha, alpha0, m, s = 0.6, 0.8, 3.0, 0.7
    mu, sb = 1 / (1 + m), (1 + s) / 2
    L = (1 - alpha**2) / 3
    C = (2 * math.sqrt(2) / 3) * mu * sb**2 * (1 + alpha0)
    a = 0.5 * mu * (1 + alpha0)
    # coefficients of C^2 (1+b)(1-a-ab)^2 - L^2 b in powers b^3..b^0
    p = np.polysub(C**2 * np.polymul([1, 1], np.polymul([-a, 1 - a], [-a, 1 - a])), [0, 0, L**2, 0])
    roots = np.roots(p)
    b = float(theory.beta(alpha, alpha0, m, s))
    assert np.min(np.abs(roots - b)) < 1e-9 * b


@pytest.mark.parametrize("m,s", [(1, 1), (0.5, 1), (2, 1), (6, 0.5), (1e-2, 3), (40, 1)])
def test_elastic_limit_gives_equipartition(m, s):
    assert theory.beta(1.0, 1.0, m, s) == pytest.approx(m, rel=1e-15)
    assert theory.temperature_ratio(1.0, 1.0, m, s) == pytest.approx(1.0, rel=1e-15)


def test_equal_particles_have_equal_temperatures():
    alpha = np.linspace(0.05, 1, 20)
    np.testing.assert_allclose(theory.temperature_ratio(alpha, alpha, 1.0, 1.0), 1.0, rtol=1e-13)
    np.testing.assert_allclose(theory.upsilon(alpha, alpha, 1.0, 1.0), 1.0, rtol=1e-13)


def test_upsilon_and_mean_free_paths():
    a, a0, m, s = 0.7, 0.5, 2.0, 1.5
    b = theory.beta(a, a0, m, s)
    assert theory.upsilon(a, a0, m, s) == pytest.approx(((1 + s) / 2) ** 2 * math.sqrt((1 + b) / (2 * b)))
    assert theory.upsilon(a, a0, m, s, chi=2.0, chi0=3.0) == pytest.approx(
        1.5 * ((1 + s) / 2) ** 2 * math.sqrt((1 + theory.beta(a, a0, m, s, chi=2.0, chi0=3.0))
                                            / (2 * theory.beta(a, a0, m, s, chi=2.0, chi0=3.0))))
    assert theory.mean_free_path(0.01) == pytest.approx(1 / (math.sqrt(2) * math.pi * 0.01))
    ups = theory.upsilon(a, a0, m, s)
    assert theory.tracer_mean_free_path(a, a0, m, s, 0.01) == pytest.approx(
        theory.mean_free_path(0.01) / (ups * math.sqrt(b)))
    assert theory.tracer_mean_free_path(1, 1, 1, 1) == pytest.approx(1.0)


def test_collision_frequency_is_eq_nut():
    n, T = 0.02, 2.5
    vth = math.sqrt(2 * T)
    nut = math.sqrt(2) * math.pi / math.gamma(1.5) * n * vth  # Eq. (nut), d = 3, sigma = chi = 1
    assert theory.collision_frequency(n, T) == pytest.approx(nut, rel=1e-14)
    assert theory.collision_frequency(n, T) == pytest.approx(4 * math.sqrt(math.pi) * n * math.sqrt(T))
    assert theory.tracer_collision_frequency(0.6, 0.6, 2, 1, n, T) == pytest.approx(
        theory.upsilon(0.6, 0.6, 2, 1) * nut)
    # Maxwell mean free path = mean speed / collision frequency (Eq. eleM)
    mean_speed = math.sqrt(8 * T / math.pi)
    assert mean_speed / theory.collision_frequency(n, T) == pytest.approx(theory.mean_free_path(n))


# --- cooling and time (Sec. II) -------------------------------------------------

def test_cooling_rate_and_haff_law():
    alpha = np.array([0.3, 0.8, 1.0])
    np.testing.assert_allclose(theory.reduced_cooling_rate(alpha), (1 - alpha**2) / 3)
    tz = theory.cooling_time(alpha)
    np.testing.assert_allclose(tz[:2], 6 / (1 - alpha[:2] ** 2))
    assert np.isinf(tz[2])
    t = np.array([0.0, 1.0, 50.0])
    np.testing.assert_allclose(theory.haff_temperature(t, 0.8), 1 / (1 + t / (6 / 0.36)) ** 2)
    np.testing.assert_allclose(theory.haff_temperature(t, 1.0), 1.0)


def test_collision_counts_integrate_the_collision_frequency():
    # ds/dt = nu(t)/nu(0) = sqrt(T(t)/T(0)) (Eqs. 2.4, nut, HaffLaw): check by finite differences
    alpha, t, h = 0.6, np.array([0.5, 3.0, 40.0]), 1e-5
    ds = (theory.gas_collisions(t + h, alpha) - theory.gas_collisions(t - h, alpha)) / (2 * h)
    np.testing.assert_allclose(ds, np.sqrt(theory.haff_temperature(t, alpha)), rtol=1e-8)
    np.testing.assert_allclose(theory.gas_collisions(t, 1.0), t)
    ups = theory.upsilon(alpha, 0.9, 3.0, 0.5)
    np.testing.assert_allclose(theory.tracer_collisions(t, alpha, 0.9, 3.0, 0.5),
                               ups * theory.gas_collisions(t, alpha))
    assert theory.tracer_cooling_time(alpha, 0.9, 3.0, 0.5) == pytest.approx(6 * ups / (1 - alpha**2))


# --- mean persistence ratio (Eq. omegral / a22) ------------------------------------

def test_omegral_equals_a22():
    a, a0, m, s = random_grid()
    b = theory.beta(a, a0, m, s)
    mu = 1 / (1 + m)
    a22 = (1 - 0.5 * mu * (1 + a0) + 0.25 * mu * (1 + a0) * b**1.5 * np.sqrt(b / (1 + b))
           * (b * np.sqrt(1 + b) * np.arcsinh(b**-0.5) - 1 - b) / (b * np.sqrt(1 + b)))
    np.testing.assert_allclose(theory.mean_persistence_ratio(a, a0, m, s), a22, rtol=1e-13)


def test_elastic_mean_persistence_ratio_eq_a23():
    m = np.geomspace(1e-3, 1e3, 25)
    mu, mu0 = 1 / (1 + m), m / (1 + m)
    a23 = 0.5 * mu0 + 0.5 * mu0**2 / np.sqrt(mu) * np.log((1 + np.sqrt(mu)) / np.sqrt(mu0))
    # omegral cancels for light tracers (<omega> ~ m0/m): compare absolutely there
    np.testing.assert_allclose(theory.mean_persistence_ratio(1.0, 1.0, m, 1.7), a23, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(theory.mean_persistence_ratio_elastic(m), a23, rtol=1e-15)
    assert theory.mean_persistence_ratio(1, 1, 1, 1) == pytest.approx(0.405806, abs=5e-7)


def test_equal_particles_eq_a24_and_the_simple_omega():
    alpha = np.linspace(0.05, 1.0, 30)
    a24 = (3 - alpha) / 4 + (1 + alpha) / 16 * (math.sqrt(2) * math.asinh(1.0) - 2)
    np.testing.assert_allclose(theory.mean_persistence_ratio(alpha, alpha, 1, 1), a24, rtol=1e-13)
    np.testing.assert_allclose(a24, 1 - 0.2971 * (1 + alpha), atol=2e-4)
    # velocity ratio for equal particles: Upsilon = 1, Eq. (vpvA) -> (13 - alpha^2)/(11 + alpha^2)
    np.testing.assert_allclose(theory.velocity_ratio(alpha, alpha, 1, 1), (13 - alpha**2) / (11 + alpha**2),
                               rtol=1e-13)
    simple = (13 - alpha**2) / (11 + alpha**2) * (1 - 0.2971 * (1 + alpha))  # below Eq. (a24)
    # 0.2971 is rounded to 4 decimals: |error| <= 5e-5 (1+alpha) (13-alpha^2)/(11+alpha^2)
    np.testing.assert_allclose(theory.perseverance(alpha, alpha, 1, 1), simple, atol=1.3e-4)
    np.testing.assert_allclose(theory.perseverance(alpha, alpha, 1, 1),
                               (13 - alpha**2) / (11 + alpha**2) * a24, rtol=1e-13)


def test_angular_integral_eq_a11():
    from scipy.integrate import quad

    for A in (0.1, 0.5, 0.99, 1.01, 2.0, 7.0):
        num = quad(lambda th: math.sin(th) * math.cos(th) * math.sqrt(math.sin(th) ** 2 + (A - math.cos(th)) ** 2),
                   0, math.pi, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
        ref = 2 / 15 * A * (A**2 - 5) if A < 1 else 2 / 15 * (1 - 5 * A**2) / A**2
        assert num == pytest.approx(ref, abs=1e-11)


def test_mean_persistence_by_quadrature_of_a15():
    # Eq. (a15) with Maxwellians integrated by scipy.integrate, over a grid of 36 points (~3 s)
    grid = np.array(np.meshgrid([0.2, 0.6, 1.0], [0.3, 1.0], [0.1, 1.0, 8.0], [0.5, 2.0], indexing="ij"))
    a, a0, m, s = (g.ravel() for g in grid)
    q = theory.mean_persistence_ratio_quadrature(a, a0, m, s)
    np.testing.assert_allclose(q, theory.mean_persistence_ratio(a, a0, m, s), atol=1e-9, rtol=0)
    assert theory.mean_persistence_ratio_quadrature(1, 1, 1, 1) == pytest.approx(0.405806, abs=5e-7)


@pytest.mark.slow
def test_mean_persistence_by_quadrature_wide_grid():
    rng = np.random.default_rng(11)
    n = 200
    a, a0 = rng.uniform(0.02, 1, n), rng.uniform(0.02, 1, n)
    m, s = 10 ** rng.uniform(-2, 2.5, n), 10 ** rng.uniform(-1, 1, n)
    chi, chi0 = rng.uniform(1, 3, n), rng.uniform(1, 3, n)
    q = theory.mean_persistence_ratio_quadrature(a, a0, m, s, chi=chi, chi0=chi0)
    np.testing.assert_allclose(q, theory.mean_persistence_ratio(a, a0, m, s, chi=chi, chi0=chi0),
                               atol=1e-9, rtol=0)


# --- velocity ratio and perseverance (Eqs. vpvA, Omegafinal, App. B) ----------------

def test_velocity_ratio_rules():
    a, a0, m, s = random_grid()
    ups = theory.upsilon(a, a0, m, s)
    x = (1 - a**2) / (3 * ups)  # zeta tau0, Eq. (zetanu0)
    np.testing.assert_allclose(theory.velocity_ratio(a, a0, m, s),
                               (12 * ups + 1 - a**2) / (12 * ups - 1 + a**2), rtol=1e-13)
    np.testing.assert_allclose(theory.velocity_ratio_lrr(a, a0, m, s), 1 / (1 - x / 2), rtol=1e-13)
    np.testing.assert_allclose(theory.velocity_ratio_rrr(a, a0, m, s), 1 + x / 2, rtol=1e-13)
    # the trapezoid lies between the two rectangle rules; all agree to first order in zeta tau0
    assert (theory.velocity_ratio_rrr(a, a0, m, s) <= theory.velocity_ratio(a, a0, m, s) + 1e-15).all()
    assert (theory.velocity_ratio(a, a0, m, s) <= theory.velocity_ratio_lrr(a, a0, m, s) + 1e-15).all()
    w = theory.mean_persistence_ratio(a, a0, m, s)
    np.testing.assert_allclose(theory.perseverance_lrr(a, a0, m, s), w / (1 - (1 - a**2) / (6 * ups)))
    np.testing.assert_allclose(theory.perseverance_rrr(a, a0, m, s), (1 + (1 - a**2) / (6 * ups)) * w)
    np.testing.assert_allclose(theory.perseverance(a, a0, m, s), theory.velocity_ratio(a, a0, m, s) * w)


def test_elastic_perseverance_is_the_mean_persistence_ratio():
    m = np.geomspace(0.01, 100, 9)
    for f in (theory.perseverance, theory.perseverance_lrr, theory.perseverance_rrr):
        np.testing.assert_allclose(f(1.0, 1.0, m, 0.5), theory.mean_persistence_ratio_elastic(m), rtol=1e-13,
                                   atol=1e-15)


def test_omega_exceeds_one_where_the_paper_says():
    # m0/m = 6, sigma0/sigma = 1/2: Omega >= 1 for alpha = alpha0 <~ 0.55 (Sec. V B)
    alpha = np.array([0.3, 0.5, 0.54, 0.6, 0.8])
    omega = theory.perseverance(alpha, alpha, 6, 0.5)
    assert (omega[:3] >= 1).all() and (omega[3:] < 1).all()
    assert not theory.series_converges(omega[1])


# --- vectorisation, domain -------------------------------------------------------------

@pytest.mark.parametrize("func", PARAM_FUNCTIONS, ids=lambda f: f.__name__)
def test_vectorised_equals_scalar(func):
    a, a0, m, s = random_grid(12, seed=3)
    vec = np.asarray(func(a, a0, m, s))
    assert vec.shape == (12,)
    for i in range(12):
        one = func(float(a[i]), float(a0[i]), float(m[i]), float(s[i]))
        assert np.ndim(one) == 0
        np.testing.assert_allclose(vec[i], one, rtol=1e-14, equal_nan=True)


def test_broadcasting_over_a_grid():
    a = np.linspace(0.3, 1, 4)[:, None, None]
    m = np.array([0.5, 1, 2])[None, :, None]
    s = np.array([0.5, 2])[None, None, :]
    omega = theory.perseverance(a, 0.8, m, s)
    assert omega.shape == (4, 3, 2)
    assert omega[2, 1, 0] == pytest.approx(theory.perseverance(float(a[2, 0, 0]), 0.8, 1.0, 0.5), rel=1e-14)


@pytest.mark.parametrize("kwargs,name", [
    (dict(alpha=1.5), "alpha"), (dict(alpha=0.0), "alpha"), (dict(alpha=float("nan")), "alpha"),
    (dict(alpha0=-0.1), "alpha0"), (dict(alpha0=1.0001), "alpha0"),
    (dict(mass_ratio=0.0), "mass_ratio"), (dict(mass_ratio=-1.0), "mass_ratio"),
    (dict(mass_ratio=np.inf), "mass_ratio"), (dict(size_ratio=0.0), "size_ratio"),
    (dict(size_ratio=[1.0, -2.0]), "size_ratio"), (dict(chi=0.0), "chi"), (dict(chi0=-1.0), "chi0"),
])
def test_invalid_parameters_raise_naming_the_parameter(kwargs, name):
    params = dict(alpha=0.8, alpha0=0.8, mass_ratio=1.0, size_ratio=1.0)
    extra = {k: kwargs.pop(k) for k in ("chi", "chi0") if k in kwargs}
    params.update(kwargs)
    for func in (theory.validate_parameters, theory.perseverance, theory.beta, theory.mean_persistence_ratio):
        with pytest.raises(ValueError) as exc:
            func(params["alpha"], params["alpha0"], params["mass_ratio"], params["size_ratio"], **extra)
        msg = str(exc.value)
        assert msg.startswith(name + " ") or msg.startswith(name + ":")
        assert "(0, 1]" in msg or "> 0" in msg or "NaN" in msg


def test_shapes_that_do_not_broadcast_raise():
    with pytest.raises(ValueError, match="broadcast"):
        theory.perseverance([0.5, 0.6], [0.5, 0.6, 0.7], 1, 1)


# --- beyond the Maxwellian: a2 (van Noije & Ernst 1998), the shear mode --------------------

def test_fourth_cumulant_and_cooling_rate():
    alpha = np.array([0.3, 0.5, 0.9, 1.0])
    a2 = 16 * (1 - alpha) * (1 - 2 * alpha**2) / (9 + 24 * 3 - alpha * (41 - 8 * 3) + 30 * alpha**2 * (1 - alpha))
    np.testing.assert_allclose(theory.hcs_fourth_cumulant(alpha), a2, rtol=1e-14)
    np.testing.assert_allclose(theory.hcs_fourth_cumulant(alpha, form="ratio"), a2 / (1 + a2), rtol=1e-14)
    assert theory.hcs_fourth_cumulant(1.0) == 0.0
    assert theory.hcs_fourth_cumulant(1 / math.sqrt(2)) == pytest.approx(0.0, abs=1e-16)
    assert theory.hcs_fourth_cumulant(0.5) > 0 > theory.hcs_fourth_cumulant(0.9)
    np.testing.assert_allclose(theory.cooling_rate_sonine(alpha), (1 - alpha**2) / 3 * (1 + 3 * a2 / 16))
    np.testing.assert_allclose(theory.cooling_rate_sonine(alpha, a2=0.0), theory.reduced_cooling_rate(alpha))
    with pytest.raises(ValueError, match="form"):
        theory.hcs_fourth_cumulant(0.5, form="pade")


def critical_length_from_physical_units(alpha, density=0.013, temperature=1.7, a2=None):
    """L_c/l computed in physical units: eta, zeta, rho from their definitions (docs/theory.md)."""
    a2 = float(theory.hcs_fourth_cumulant(alpha)) if a2 is None else a2
    n, T, m, sigma = density, temperature, 1.0, 1.0
    eta0 = 5 / (16 * sigma**2) * math.sqrt(m * T / math.pi)
    nu0 = n * T / eta0
    zeta_star = 5 / 12 * (1 - alpha**2) * (1 + 3 * a2 / 16)
    eta_star = 1 / ((3 - alpha) * (1 + alpha) * (1 - a2 / 32) / 4 - zeta_star / 2)
    zeta = zeta_star * nu0
    # the same cooling rate from the Maxwellian collision frequency (consistency of the two conventions)
    assert zeta == pytest.approx(float(theory.cooling_rate_sonine(alpha, a2=a2))
                                 * float(theory.collision_frequency(n, T)), rel=1e-13)
    k_c = math.sqrt(m * n * zeta / (2 * eta_star * eta0))
    return 2 * math.pi / k_c / float(theory.mean_free_path(n))


def test_critical_length():
    for alpha in (0.3, 0.5, 0.7, 0.9, 0.99):
        assert theory.critical_length(alpha) == pytest.approx(critical_length_from_physical_units(alpha), rel=1e-12)
        assert theory.critical_length(alpha, a2=0.0) == pytest.approx(
            critical_length_from_physical_units(alpha, a2=0.0), rel=1e-12)
    # to one decimal: 25.3, 16.2 with the van Noije-Ernst a2; at alpha = 0.5 it gives 14.05,
    # and a2 = 0 gives 14.09: the a2 correction moves L_c/l by 0.3% there
    assert theory.critical_length(0.9) == pytest.approx(25.3, abs=0.05)
    assert theory.critical_length(0.7) == pytest.approx(16.2, abs=0.05)
    assert theory.critical_length(0.5) == pytest.approx(14.1, rel=5e-3)
    for alpha, one_decimal in ((0.9, 25.3), (0.7, 16.2), (0.5, 14.1)):
        assert theory.critical_length(alpha, a2=0.0) == pytest.approx(one_decimal, abs=0.05)
    assert np.isinf(theory.critical_length(1.0))
    lc = theory.critical_length(np.linspace(0.5, 0.99, 20))
    assert (np.diff(lc) > 0).all()  # weaker dissipation: larger stable boxes (the minimum is near alpha = 0.35)


def test_tracer_collisions_time_inverts_s0():
    """Eq. s0t inverted: s0(t(n)) = n (HCS and elastic, where t = n/Upsilon), +inf beyond the
    float range."""
    n = np.array([0.5, 10.0, 300.0])
    for alpha in (0.3, 0.9, 1.0):
        t = theory.tracer_collisions_time(n, alpha, 0.7, 2.0, 0.5)
        np.testing.assert_allclose(theory.tracer_collisions(t, alpha, 0.7, 2.0, 0.5), n,
                                   rtol=1e-12)
    ups = float(theory.upsilon(1.0, 0.7, 2.0, 0.5))
    assert theory.tracer_collisions_time(10.0, 1.0, 0.7, 2.0, 0.5) == pytest.approx(10.0 / ups)
    assert theory.tracer_collisions_time(1e6, 0.5, 0.5, 1.0, 1.0) == np.inf
