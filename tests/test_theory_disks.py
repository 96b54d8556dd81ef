"""theory in d = 2 (hard disks) and d = 3: every dimension-dependent closed form.

Three kinds of check: (i) at d = 3 the dimension-general code equals, bit for bit, the d = 3
formulas written out in tests/theory_d3_reference.py; (ii) at d = 2 the closed forms agree with
quantities computed here independently (Gamma-function forms, quadratures over impact
parameters, a Galerkin solution of the Lorentz gas); (iii) a direct Monte Carlo of binary
collisions of Maxwellian disks and spheres (tests/binary_collisions.py, fixed seeds) agrees
with them within 4 standard errors.
"""

import json
import math

import numpy as np
import pytest
from binary_collisions import Pairs, dot, ratio, sonine2, sphere_area
from scipy.integrate import quad
from test_theory import PARAM_FUNCTIONS as SCALAR_PARAM_FUNCTIONS

import theory
import theory_d3_reference as ref
from hcs_tracer.cli import main
from theory import hcs
from theory.table1 import TABLE1_PARAMETERS

POINTS = [(0.8, 0.7, 2.0, 0.5), (0.5, 0.9, 6.0, 0.5), (0.3, 0.3, 0.1, 3.0), (1.0, 1.0, 1.0, 1.0),
          (1.0, 0.6, 0.5, 2.0), (0.9, 1.0, 40.0, 0.2), (0.6, 0.6, 1e-3, 1.0)]

# the 17 parameter functions of tests/test_theory.py, and two whose results are dicts
PARAM_FUNCTIONS = SCALAR_PARAM_FUNCTIONS + [theory.msd_time_scales, theory.sonine_frequencies]
ALPHA_FUNCTIONS = [
    theory.reduced_cooling_rate, theory.cooling_time, theory.hcs_fourth_cumulant,
    theory.cooling_rate_sonine, theory.collision_frequency_sonine, theory.reduced_shear_viscosity,
    theory.critical_length,
]


def alpha_grid():
    return np.concatenate([np.linspace(0.05, 1.0, 96), [1 / math.sqrt(2)]])


# --- the dimension keyword ------------------------------------------------------------------

@pytest.mark.parametrize("bad", [1, 4, 0, -3, 2.0, 3.0, 2.5, True, "2", None, [2]])
def test_dimension_other_than_2_or_3_raises_naming_it(bad):
    calls = [lambda d: f(0.8, 0.7, 2.0, 0.5, dimension=d) for f in PARAM_FUNCTIONS]
    calls += [lambda d: f(0.8, dimension=d) for f in ALPHA_FUNCTIONS]
    calls += [
        lambda d: theory.collision_frequency(0.1, dimension=d),
        lambda d: theory.mean_free_path(0.1, dimension=d),
        lambda d: theory.tracer_collision_frequency(0.8, 0.7, 2.0, 0.5, 0.1, dimension=d),
        lambda d: theory.haff_temperature(1.0, 0.8, dimension=d),
        lambda d: theory.gas_collisions(1.0, 0.8, dimension=d),
        lambda d: theory.tracer_collisions(1.0, 0.8, 0.7, 2.0, 0.5, dimension=d),
        lambda d: theory.msd_all_time(1.0, 0.8, 0.7, 2.0, 0.5, dimension=d),
        lambda d: theory.msd_regime(1.0, 0.8, 0.7, 2.0, 0.5, dimension=d),
        lambda d: theory.tracer_diffusion_coefficient(0.8, 0.7, 2.0, 0.5, 0.1, dimension=d),
        lambda d: theory.omega_tilde(1.0, dimension=d),
        lambda d: theory.omega_tilde_quadrature(1.0, dimension=d),
        lambda d: theory.mean_persistence_ratio_elastic(1.0, dimension=d),
        lambda d: theory.mean_persistence_ratio_quadrature(0.8, 0.7, 2.0, 0.5, dimension=d),
        lambda d: theory.summary(0.8, 0.7, 2.0, 0.5, dimension=d),
        lambda d: theory.point_summary(0.8, 0.7, 2.0, 0.5, dimension=d),
        lambda d: theory.check_point(0.8, 0.7, 2.0, 0.5, dimension=d),
        lambda d: theory.check_dimension(d),
    ]
    for call in calls:
        with pytest.raises(ValueError, match=r"^dimension must be 2 \(hard disks\) or 3"):
            call(bad)


def test_check_dimension_and_check_point():
    assert theory.check_dimension(2) == 2 and theory.check_dimension(np.int64(3)) == 3
    assert type(theory.check_dimension(np.int64(3))) is int
    assert theory.check_point(0.8, 0.7, 2, 0.5, dimension=2) == (0.8, 0.7, 2.0, 0.5)
    assert theory.check_point(0.8, 0.7, 2, 0.5) == (0.8, 0.7, 2.0, 0.5)
    with pytest.raises(ValueError, match="^alpha0"):
        theory.check_point(0.8, 1.7, 2, 0.5, dimension=2)


# --- d = 3: the dimension-general code is the d = 3 code, bit for bit -------------------------

def test_table1_omega_at_d3_equals_the_d3_formulas_exactly():
    for a, a0, m, s in TABLE1_PARAMETERS:
        b = ref.beta(a, a0, m, s)
        x = ref.zeta_tau0(a, ref.upsilon(b, s))
        omega = ref.trapezoid(x) * ref.mean_persistence_ratio(b, a0, m)
        assert theory.beta(a, a0, m, s, dimension=3) == b
        assert theory.perseverance(a, a0, m, s, dimension=3) == omega
        assert theory.perseverance(a, a0, m, s) == omega
    # and as one vectorised call
    a, a0, m, s = TABLE1_PARAMETERS.T
    expected = [ref.summary(*p)["perseverance"] for p in TABLE1_PARAMETERS]
    assert theory.perseverance(a, a0, m, s, dimension=3).tolist() == expected


@pytest.mark.filterwarnings("ignore:invalid value encountered in sqrt")  # D~[2] < 0: None
@pytest.mark.parametrize("point", [tuple(p) for p in TABLE1_PARAMETERS] + POINTS
                         + [(0.7, 0.5, 3.0, 0.8, 1.3, 1.6)])
def test_every_summary_key_at_d3_equals_the_d3_formulas_exactly(point):
    a, a0, m, s, *chis = point
    kw = dict(zip(("chi", "chi0"), chis))
    rec = theory.summary(a, a0, m, s, 1.05, dimension=3, **kw)
    expected = ref.summary(a, a0, m, s, 1.05, *chis)
    assert rec == expected  # every key, exactly (None where undefined)
    assert theory.summary(a, a0, m, s, 1.05, **kw) == rec


def test_hcs_forms_at_d3_equal_the_d3_formulas_exactly():
    al = alpha_grid()
    a2 = np.array([ref.fourth_cumulant(a) for a in al])
    assert theory.hcs_fourth_cumulant(al, dimension=3).tolist() == a2.tolist()
    assert theory.critical_length(al[:-4], dimension=3).tolist() == [
        ref.critical_length(a, x) for a, x in zip(al[:-4], a2[:-4])]
    assert theory.critical_length(0.5, a2=0.0) == ref.critical_length(0.5, 0.0)
    assert np.isinf(theory.critical_length(1.0, dimension=3))
    # today's spheres: 25.30, 16.18, 14.05 at two decimals
    lc = theory.critical_length([0.9, 0.7, 0.5], dimension=3)
    assert [round(float(x), 2) for x in lc] == [25.30, 16.18, 14.05]
    assert theory.cooling_rate_sonine(al, dimension=3).tolist() == (
        (1.0 - al**2) / 3 * (1.0 + 3.0 * a2 / 16.0)).tolist()
    n, t = np.array([0.1, 0.013, 2.0]), np.array([1.0, 2.5, 0.3])
    assert theory.collision_frequency(n, t, dimension=3).tolist() == (
        4.0 * math.sqrt(math.pi) * n * 1.0**2 * 1.0 * np.sqrt(t / 1.0)).tolist()
    assert theory.mean_free_path(n, dimension=3).tolist() == (
        1.0 / (math.sqrt(2.0) * math.pi * n * 1.0**2 * 1.0)).tolist()


# --- d-dependent prefactors -------------------------------------------------------------------

@pytest.mark.parametrize("d", [2, 3])
def test_prefactors_are_their_gamma_function_forms(d):
    g = math.gamma
    # Eq. (nut): nu = sqrt2 pi^((d-1)/2)/Gamma(d/2) n sigma^(d-1) chi sqrt(2T/m)
    assert hcs._NU_PREFACTOR[d] == pytest.approx(math.sqrt(2) * math.pi ** ((d - 1) / 2) / g(d / 2)
                                                 * math.sqrt(2), rel=1e-15)
    # Eq. (eleM): l = Gamma((d+1)/2)/(sqrt2 pi^((d-1)/2) n sigma^(d-1) chi)
    assert 1 / hcs._MFP_DENOMINATOR[d] == pytest.approx(
        g((d + 1) / 2) / (math.sqrt(2) * math.pi ** ((d - 1) / 2)), rel=1e-15)
    assert hcs._CRITICAL_LENGTH_PREFACTOR[d] == pytest.approx(
        math.pi * (d + 2) * g(d / 2) / (2 * g((d + 1) / 2)), rel=1e-15)


def test_disk_collision_frequency_and_mean_free_path():
    n, T, sigma = 0.03, 1.7, 1.3
    vth = math.sqrt(2 * T)
    nut = math.sqrt(2) * math.pi**0.5 / math.gamma(1.0) * n * sigma * vth  # Eq. (nut), d = 2
    assert theory.collision_frequency(n, T, sigma=sigma, dimension=2) == pytest.approx(nut,
                                                                                      rel=1e-15)
    assert theory.collision_frequency(n, T, dimension=2) == pytest.approx(
        2 * math.sqrt(math.pi) * n * math.sqrt(T), rel=1e-15)
    # the Maxwell mean free path of disks of diameter sigma: 1/(2 sqrt2 n sigma)
    assert theory.mean_free_path(n, sigma=sigma, dimension=2) == pytest.approx(
        1 / (2 * math.sqrt(2) * n * sigma), rel=1e-15)
    # = mean speed / nu, the 2-D mean speed sqrt(pi T/(2m)) integrated here
    mean_speed = quad(lambda v: v * v / T * math.exp(-v * v / (2 * T)), 0, np.inf)[0]
    assert mean_speed == pytest.approx(math.sqrt(math.pi * T / 2), rel=1e-12)
    assert mean_speed / theory.collision_frequency(n, T, sigma=sigma, dimension=2) == pytest.approx(
        theory.mean_free_path(n, sigma=sigma, dimension=2), rel=1e-12)
    assert theory.tracer_collision_frequency(0.6, 0.8, 2, 0.5, n, T, dimension=2) == pytest.approx(
        theory.upsilon(0.6, 0.8, 2, 0.5, dimension=2) * nut / sigma, rel=1e-14)


def test_disk_hcs_times_and_cooling():
    alpha = np.array([0.3, 0.8, 1.0])
    np.testing.assert_array_equal(theory.reduced_cooling_rate(alpha, dimension=2),
                                  (1 - alpha**2) / 2)
    tz = theory.cooling_time(alpha, dimension=2)
    np.testing.assert_allclose(tz[:2], 4 / (1 - alpha[:2] ** 2), rtol=1e-15)
    assert np.isinf(tz[2])
    t = np.array([0.0, 1.0, 50.0])
    np.testing.assert_allclose(theory.haff_temperature(t, 0.8, dimension=2),
                               1 / (1 + t / (4 / 0.36)) ** 2, rtol=1e-14)
    np.testing.assert_allclose(theory.gas_collisions(t, 0.8, dimension=2),
                               4 / 0.36 * np.log1p(t / (4 / 0.36)), rtol=1e-14)
    ups = theory.upsilon(0.8, 0.9, 3.0, 0.5, dimension=2)
    b = theory.beta(0.8, 0.9, 3.0, 0.5, dimension=2)
    assert ups == pytest.approx(0.75 * math.sqrt((1 + b) / (2 * b)), rel=1e-14)
    np.testing.assert_allclose(theory.tracer_collisions(t, 0.8, 0.9, 3.0, 0.5, dimension=2),
                               ups * theory.gas_collisions(t, 0.8, dimension=2), rtol=1e-14)
    assert theory.tracer_cooling_time(0.8, 0.9, 3.0, 0.5, dimension=2) == pytest.approx(
        4 * ups / 0.36, rel=1e-14)


def ecubeta_excess_d2(b, alpha, alpha0, m, s):
    """Right side minus left side of Eq. (ecubeta) with d = 2, written out afresh."""
    mu = 1.0 / (1.0 + m)
    sb = (1.0 + s) / 2.0
    rhs = math.sqrt(2) * mu * sb * math.sqrt((1 + b) / b) * (1 + alpha0) * (
        1 - 0.5 * mu * (1 + b) * (1 + alpha0))
    return rhs - (1 - alpha**2) / 2


@pytest.mark.parametrize("alpha,alpha0,m,s", [
    (0.4, 0.4, 1, 1), (0.5, 0.9, 6, 0.5), (0.9, 0.3, 0.1, 3), (0.05, 0.05, 30, 0.2),
    (0.7, 0.7, 1e-3, 1), (0.7, 0.7, 1e3, 1)])
def test_disk_beta_solves_ecubeta(alpha, alpha0, m, s):
    from scipy.optimize import brentq

    b = float(theory.beta(alpha, alpha0, m, s, dimension=2))
    b_max = (2 * m + 1 - alpha0) / (1 + alpha0)
    root = brentq(ecubeta_excess_d2, b_max * 1e-14, b_max, args=(alpha, alpha0, m, s),
                  xtol=1e-300, rtol=1e-15)
    assert b == pytest.approx(root, rel=1e-12)
    if s == 1:  # sigma0 = sigma: d cancels from Eq. (ecubeta)
        assert b == pytest.approx(float(theory.beta(alpha, alpha0, m, s)), rel=1e-13)
    else:
        assert abs(b / float(theory.beta(alpha, alpha0, m, s)) - 1) > 1e-3


@pytest.mark.parametrize("d", [2, 3])
def test_vectorised_equals_scalar(d):
    rng = np.random.default_rng(3)
    a, a0 = rng.uniform(0.05, 1.0, 8), rng.uniform(0.05, 1.0, 8)
    m, s = 10 ** rng.uniform(-1.5, 1.5, 8), 10 ** rng.uniform(-1, 1, 8)
    for func in SCALAR_PARAM_FUNCTIONS:
        vec = np.asarray(func(a, a0, m, s, dimension=d))
        for i in range(8):
            one = func(float(a[i]), float(a0[i]), float(m[i]), float(s[i]), dimension=d)
            np.testing.assert_allclose(vec[i], one, rtol=1e-14, equal_nan=True)


# --- <omega> for disks (App. A in d dimensions) -----------------------------------------------

def test_omega_tilde_closed_forms_equal_the_d_dimensional_integral():
    # <omega> needs 1 - omega~: compared absolutely (the integral cancels for small x)
    x = np.geomspace(1e-4, 1e4, 41)
    for d in (2, 3):
        np.testing.assert_allclose(theory.omega_tilde_quadrature(x, dimension=d),
                                   theory.omega_tilde(x, dimension=d), rtol=1e-11, atol=1e-12)
    assert theory.omega_tilde(1.0, dimension=2) == pytest.approx(1 / math.sqrt(2) - 1, rel=1e-15)
    # the d = 3 integral is the paper's omega~ (below Eq. omegral), a different calculation
    np.testing.assert_allclose(theory.omega_tilde_quadrature(x, dimension=3),
                               [ref.omega_tilde(v) for v in x], rtol=1e-11, atol=1e-12)


def test_d_general_integral_gives_chapman_cowling_at_d3():
    # elastic, m0 = m: beta = 1, mu (1 + alpha0) = 1: <omega> = 1 - (1/2)(1 - omega~_3(1))
    w = 1 - 0.5 * (1 - float(theory.omega_tilde_quadrature(1.0, dimension=3)))
    mu = mu0 = 0.5
    a23 = 0.5 * mu0 + 0.5 * mu0**2 / math.sqrt(mu) * math.log((1 + math.sqrt(mu)) / math.sqrt(mu0))
    assert w == pytest.approx(a23, abs=1e-9)
    assert w == pytest.approx(0.405806, abs=5e-7)  # Chapman & Cowling, Eq. (5.51,1)


def test_disk_mean_persistence_ratio_closed_form():
    rng = np.random.default_rng(5)
    a, a0 = rng.uniform(0.05, 1, 30), rng.uniform(0.05, 1, 30)
    m, s = 10 ** rng.uniform(-2, 2, 30), 10 ** rng.uniform(-1, 1, 30)
    b = theory.beta(a, a0, m, s, dimension=2)
    mu = 1 / (1 + m)
    closed = 1 - 2 / 3 * mu * (1 + a0) * (1 + b - b**1.5 / np.sqrt(1 + b))
    np.testing.assert_allclose(theory.mean_persistence_ratio(a, a0, m, s, dimension=2), closed,
                               rtol=1e-12)
    via_integral = 1 - 2 / 3 * mu * (1 + a0) * (1 - theory.omega_tilde_quadrature(b, dimension=2))
    np.testing.assert_allclose(theory.mean_persistence_ratio(a, a0, m, s, dimension=2),
                               via_integral, rtol=1e-11)


def mean_cosine_of_scattering(d):
    """<cos theta> of a point particle scattered elastically by a fixed sphere (disk) of radius 1,
    averaged over the impact parameter b (uniform on the disk of radius 1 in d - 1 dimensions)."""
    def cos_theta(b):
        return math.cos(math.pi - 2 * math.asin(b))
    if d == 2:
        return quad(cos_theta, 0, 1)[0]
    return quad(lambda b: 2 * b * cos_theta(b), 0, 1)[0]


def test_disk_elastic_limit():
    m = np.geomspace(1e-4, 1e4, 33)
    mu0 = m / (1 + m)
    np.testing.assert_allclose(theory.mean_persistence_ratio_elastic(m, dimension=2),
                               (4 * mu0**1.5 - 1) / 3, rtol=1e-14)
    np.testing.assert_allclose(theory.mean_persistence_ratio(1.0, 1.0, m, 0.7, dimension=2),
                               theory.mean_persistence_ratio_elastic(m, dimension=2),
                               rtol=1e-12, atol=1e-15)
    assert theory.mean_persistence_ratio_elastic(1.0, dimension=2) == pytest.approx(
        (math.sqrt(2) - 1) / 3, rel=1e-15)
    # Lorentz limit: the mean cosine of the scattering angle off a fixed disk (sphere)
    for d in (2, 3):
        assert theory.mean_persistence_ratio(1, 1, 1e-12, 1, dimension=d) == pytest.approx(
            mean_cosine_of_scattering(d), abs=1e-9)
    assert mean_cosine_of_scattering(2) == pytest.approx(-1 / 3, abs=1e-12)
    # Rayleigh limit: the heavy tracer keeps its velocity
    assert theory.mean_persistence_ratio(1, 1, 1e12, 1, dimension=2) == pytest.approx(1, abs=1e-9)
    # elastic: Omega = Omega_LRR = Omega_RRR = <omega>
    for f in (theory.perseverance, theory.perseverance_lrr, theory.perseverance_rrr):
        np.testing.assert_allclose(f(1.0, 1.0, m, 0.5, dimension=2),
                                   theory.mean_persistence_ratio_elastic(m, dimension=2),
                                   rtol=1e-12, atol=1e-15)


def test_disk_equal_particles_analog_of_eq_a24():
    alpha = np.linspace(0.05, 1.0, 30)
    w = 1 - (4 - math.sqrt(2)) / 6 * (1 + alpha)
    np.testing.assert_allclose(theory.mean_persistence_ratio(alpha, alpha, 1, 1, dimension=2), w,
                               rtol=1e-13)
    vr = (9 - alpha**2) / (7 + alpha**2)  # Eq. (vpvA) with d = 2, Upsilon = 1
    np.testing.assert_allclose(theory.velocity_ratio(alpha, alpha, 1, 1, dimension=2), vr,
                               rtol=1e-13)
    np.testing.assert_allclose(theory.perseverance(alpha, alpha, 1, 1, dimension=2), vr * w,
                               rtol=1e-13)
    # the four complete rows of Table I, for disks
    np.testing.assert_allclose(theory.perseverance([0.4, 0.6, 0.8, 1.0], [0.4, 0.6, 0.8, 1.0], 1, 1,
                                                   dimension=2),
                               [0.489719, 0.364449, 0.245399, 0.138071], atol=5e-7)


def test_velocity_ratio_rules_for_disks():
    p = (0.6, 0.8, 3.0, 0.5)
    ups = theory.upsilon(*p, dimension=2)
    x = (1 - 0.36) / (2 * ups)  # Eq. (zetanu0), d = 2
    assert theory.velocity_ratio(*p, dimension=2) == pytest.approx(
        (8 * ups + 1 - 0.36) / (8 * ups - 1 + 0.36), rel=1e-14)
    assert theory.velocity_ratio_lrr(*p, dimension=2) == pytest.approx(1 / (1 - x / 2), rel=1e-14)
    assert theory.velocity_ratio_rrr(*p, dimension=2) == pytest.approx(1 + x / 2, rel=1e-14)


def test_nested_quadrature_of_a15_has_no_2d_form():
    with pytest.raises(theory.NoTwoDimensionalForm, match="^no 2-D form: ") as exc:
        theory.mean_persistence_ratio_quadrature(0.8, 0.8, 1, 1, dimension=2)
    assert isinstance(exc.value, ValueError) and "omega_tilde_quadrature" in str(exc.value)


@pytest.mark.parametrize("d,point,n", [
    (2, (1.0, 1.0, 1.0, 1.0), 1_000_000), (2, (0.5, 0.7, 3.0, 0.5), 400_000),
    (2, (0.8, 0.4, 0.3, 2.0), 400_000), (3, (0.5, 0.7, 3.0, 0.5), 400_000)])
def test_mean_persistence_ratio_against_monte_carlo(d, point, n):
    """<(v2/v1) cos theta12> over Maxwellian tracer-gas pairs weighted by the collision rate."""
    a, a0, m, s = point
    b = float(theory.beta(*point, dimension=d))
    pairs = Pairs(np.random.default_rng(20250 + d), n, d, var1=1 / b, speed_weighted=True)
    v2, _ = pairs.after(1 / (1 + m), a0)  # the tracer's post-collisional velocity (Eq. a1)
    weight = pairs.rate * pairs.importance
    est, se = ratio(weight * dot(v2, pairs.v1) / dot(pairs.v1, pairs.v1), weight)
    assert abs(est - theory.mean_persistence_ratio(*point, dimension=d)) < 4 * se
    other = 5 - d  # the other dimension's form is far off: the check discriminates
    assert abs(est - theory.mean_persistence_ratio(*point, dimension=other)) > 10 * se


# --- Maxwellian collision statistics in d = 2 by Monte Carlo ----------------------------------

@pytest.fixture(scope="module")
def gas_pairs():
    return {d: Pairs(np.random.default_rng(7 + d), 400_000, d) for d in (2, 3)}


@pytest.mark.parametrize("d", [2, 3])
def test_collision_frequency_and_cooling_rate_against_monte_carlo(gas_pairs, d):
    p = gas_pairs[d]
    # nu/(n sigma^(d-1)) = Int dsigma Theta(s.g)(s.g): half the sphere carries the rate
    nu = 0.5 * sphere_area(d) * p.rate
    se = nu.std() / math.sqrt(len(nu))
    assert abs(nu.mean() - theory.collision_frequency(1.0, dimension=d)) < 4 * se
    for alpha in (0.3, 0.7):
        v1, v2 = p.after(0.5, alpha)
        # energy lost per particle, averaged over the two partners (exchange symmetry)
        de = 0.25 * (dot(v1, v1) - dot(p.v1, p.v1) + dot(v2, v2) - dot(p.v2, p.v2))
        est, se = ratio(-(2 / d) * p.rate * de, p.rate)  # zeta/nu = -(2/(d T)) <rate dE>/<rate>
        assert abs(est - theory.reduced_cooling_rate(alpha, dimension=d)) < 4 * se
    # first Sonine correction of the counted collision frequency, 1 - a2/16
    h = sonine2(dot(p.v1, p.v1) / 2, d) + sonine2(dot(p.v2, p.v2) / 2, d)
    slope, se = ratio(p.rate * h, p.rate)
    assert abs(slope - (theory.collision_frequency_sonine(0.5, a2=1.0, dimension=d) - 1)) < 4 * se


@pytest.mark.parametrize("d,point", [(2, (0.5, 0.7, 3.0, 0.5)), (2, (0.3, 0.5, 0.5, 2.0)),
                                     (3, (0.5, 0.7, 3.0, 0.5))])
def test_temperature_ratio_balances_the_cooling_rates(d, point):
    """At beta of Eq. (ecubeta) the tracer cools as fast as the gas, zeta0 = zeta (Sec. II), and
    its collision frequency is Upsilon nu (Eq. Upsilon-def): both by Monte Carlo."""
    a, a0, m, s = point
    b = float(theory.beta(*point, dimension=d))
    rng = np.random.default_rng(99 + d)
    tr, gas = Pairs(rng, 400_000, d, var1=1 / b), Pairs(rng, 400_000, d)
    v0, _ = tr.after(1 / (1 + m), a0)
    g1, g2 = gas.after(0.5, a)
    sigma_bar = (1 + s) / 2
    # zeta0 = -(2/(d T0)) n sigma_bar^(d-1) <rate dE0>, T0 = m0/beta; zeta the same for the gas
    z0 = -sigma_bar ** (d - 1) * tr.rate * 0.5 * m * (dot(v0, v0) - dot(tr.v1, tr.v1)) / (m / b)
    z = -gas.rate * 0.25 * (dot(g1, g1) - dot(gas.v1, gas.v1) + dot(g2, g2) - dot(gas.v2, gas.v2))

    def mean_se(x):
        return x.mean(), x.std() / math.sqrt(len(x))

    (z0m, z0s), (zm, zs) = mean_se(z0), mean_se(z)
    assert abs(z0m / zm - 1) < 4 * math.hypot(z0s / z0m, zs / zm)
    (r0, r0s), (r, rs) = mean_se(sigma_bar ** (d - 1) * tr.rate), mean_se(gas.rate)
    ups = float(theory.upsilon(*point, dimension=d))
    assert abs(r0 / r - ups) < 4 * ups * math.hypot(r0s / r0, rs / r)


@pytest.mark.parametrize("d", [2, 3])
def test_shear_viscosity_collision_frequency_against_monte_carlo(gas_pairs, d):
    """nu_eta = Int D L[f_M D] / Int D D f_M, D_ij = v_i v_j - v^2 delta_ij/d, by Monte Carlo of
    the collision integral (a2 = 0), in units of nu0 = (4/(d+2)) nu."""
    p = gas_pairs[d]

    def traceless(v):
        return v[:, :, None] * v[:, None, :] - (dot(v, v) / d)[:, None, None] * np.eye(d)

    total = traceless(p.v1) + traceless(p.v2)
    for alpha in (0.4, 1.0):
        v1, v2 = p.after(0.5, alpha)
        change = traceless(v1) + traceless(v2) - total
        est, se = ratio(-0.5 * p.rate * np.einsum("nij,nij->n", change, total), p.rate)
        scale = (d + 2) / 4 / ((d - 1) * (d + 2))  # nu/nu0 over <D:D> = (d-1)(d+2)
        nu_eta = 1 / theory.reduced_shear_viscosity(alpha, a2=0.0, dimension=d) + 0.5 * (
            (d + 2) / 4 * theory.reduced_cooling_rate(alpha, dimension=d))
        assert abs(est * scale - nu_eta) < 4 * se * scale
        if alpha < 1:  # the other dimension's nu_eta* is far off: the check discriminates
            other = 5 - d
            nu_eta_other = (3 / (4 * other)) * (1 - alpha + 2 * other / 3) * (1 + alpha)
            assert abs(est * scale - nu_eta_other) > 10 * se * scale


# --- a2, cooling rate, shear mode in d = 2 ----------------------------------------------------

def test_disk_fourth_cumulant_and_cooling_rate():
    al = alpha_grid()
    a2 = theory.hcs_fourth_cumulant(al, dimension=2)
    np.testing.assert_allclose(
        a2, 16 * (1 - al) * (1 - 2 * al**2) / (57 - 25 * al + 30 * al**2 * (1 - al)), rtol=1e-14)
    assert a2[-1] == pytest.approx(0.0, abs=1e-16)
    assert theory.hcs_fourth_cumulant(1.0, dimension=2) == 0
    np.testing.assert_allclose(theory.hcs_fourth_cumulant(al, form="ratio", dimension=2),
                               a2 / (1 + a2), rtol=1e-14)
    np.testing.assert_allclose(theory.cooling_rate_sonine(al, dimension=2),
                               (1 - al**2) / 2 * (1 + 3 * a2 / 16), rtol=1e-14)
    np.testing.assert_allclose(theory.collision_frequency_sonine(al, dimension=2), 1 - a2 / 16,
                               rtol=1e-15)
    assert theory.collision_frequency_sonine(al, a2=0.1).shape == al.shape
    np.testing.assert_array_equal(theory.reduced_shear_viscosity(1.0, dimension=2), 1.0)


def critical_length_in_physical_units(alpha, d, density=0.013, temperature=1.7):
    """L_c/l from eta, zeta, rho and l in physical units, with the d-dimensional elastic viscosity
    eta0 = ((d+2)/8) Gamma(d/2) pi^(-(d-1)/2) sqrt(m T)/sigma^(d-1) and nu0 = n T/eta0."""
    a2 = float(theory.hcs_fourth_cumulant(alpha, dimension=d))
    n, T, m = density, temperature, 1.0
    eta0 = (d + 2) / 8 * math.gamma(d / 2) * math.pi ** (-(d - 1) / 2) * math.sqrt(m * T)
    nu0 = n * T / eta0
    zeta = float(theory.cooling_rate_sonine(alpha, dimension=d)) * float(
        theory.collision_frequency(n, T, dimension=d))
    eta = float(theory.reduced_shear_viscosity(alpha, dimension=d)) * eta0
    # the two conventions for zeta agree: zeta* nu0 = (zeta/nu) nu
    zeta_star = (d + 2) / (4 * d) * (1 - alpha**2) * (1 + 3 * a2 / 16)
    assert zeta == pytest.approx(zeta_star * nu0, rel=1e-13)
    k_c = math.sqrt(m * n * zeta / (2 * eta))
    return 2 * math.pi / k_c / float(theory.mean_free_path(n, dimension=d))


@pytest.mark.parametrize("d", [2, 3])
def test_critical_length_from_physical_units(d):
    for alpha in (0.3, 0.5, 0.7, 0.9, 0.99):
        assert theory.critical_length(alpha, dimension=d) == pytest.approx(
            critical_length_in_physical_units(alpha, d), rel=1e-12)


def test_disk_critical_length_values():
    lc = theory.critical_length([0.9, 0.7, 0.5], dimension=2)
    assert [round(float(x), 2) for x in lc] == [23.36, 14.69, 12.55]
    assert np.isinf(theory.critical_length(1.0, dimension=2))


# --- App. C in d = 2 --------------------------------------------------------------------------

def test_disk_elastic_self_diffusion_first_sonine():
    # D = d T/(2 m nu): for disks (1/(2 n sigma)) sqrt(T/(pi m)); D~[1] = 2/pi
    assert theory.diffusion_sonine1(1, 1, 1, 1, dimension=2) == pytest.approx(2 / math.pi,
                                                                              rel=1e-14)
    n, T = 0.03, 1.3
    assert theory.tracer_diffusion_coefficient(1, 1, 1, 1, n, T, dimension=2) == pytest.approx(
        1 / (2 * n) * math.sqrt(T / math.pi), rel=1e-14)


def transport_cross_section(d, sigma_bar):
    """Int (1 - cos theta) over impact parameters: a point scattered by a fixed disk (sphere)."""
    def one_minus_cos(b):
        return 1 - math.cos(math.pi - 2 * math.asin(b / sigma_bar))
    if d == 2:
        return 2 * quad(one_minus_cos, 0, sigma_bar)[0]
    return quad(lambda b: 2 * math.pi * b * one_minus_cos(b), 0, sigma_bar)[0]


def lorentz_sonine_ratio(d):
    """D[2]/D[1] of the Lorentz gas (nu_tr proportional to the speed), from the Galerkin matrix of
    the trial functions c S_j(c^2), S_0 = 1, S_1 = d/2 + 1 - c^2, over the Maxwellian."""
    def moment(f):
        return quad(lambda x: x * math.sqrt(x) * f(x) * x ** (d / 2 - 1) * math.exp(-x), 0, np.inf,
                    epsabs=0.0, epsrel=1e-13)[0]

    s1 = lambda x: d / 2 + 1 - x  # noqa: E731
    m00, m01, m11 = moment(lambda x: 1.0), moment(s1), moment(lambda x: s1(x) ** 2)
    return 1 / (1 - m01**2 / (m00 * m11))


@pytest.mark.parametrize("d", [2, 3])
def test_lorentz_and_rayleigh_limits(d):
    m, s, n, T = 1e-8, 1.6, 0.05, 1.0
    sigma_bar = (1 + s) / 2
    mean_speed = math.sqrt(8 * T / (math.pi * m)) if d == 3 else math.sqrt(math.pi * T / (2 * m))
    exact = mean_speed / (d * n * transport_cross_section(d, sigma_bar))
    ratio_first = exact / theory.tracer_diffusion_coefficient(1, 1, m, s, n, T, dimension=d)
    assert ratio_first == pytest.approx(32 / (9 * math.pi) if d == 3 else 3 * math.pi / 8, rel=1e-6)
    assert theory.sonine_correction(1, 1, m, s, dimension=d) == pytest.approx(
        lorentz_sonine_ratio(d), rel=1e-6)
    assert lorentz_sonine_ratio(d) == pytest.approx(13 / 12 if d == 3 else 11 / 10, rel=1e-12)
    assert theory.sonine_correction(1, 1, 1e8, 1, dimension=d) == pytest.approx(1.0, abs=1e-6)


def test_disk_elastic_second_sonine_against_a_monte_carlo_galerkin():
    """D[2]/D[1] for elastic self-diffusion: the paper's Eq. (c5) in d = 2 gives 43/42; the same
    ratio from Monte Carlo matrix elements <phi_j . (phi_k(v1) - phi_k(v1'))> of the collisions."""
    d, n = 2, 600_000
    assert theory.sonine_correction(1, 1, 1, 1, dimension=d) == pytest.approx(43 / 42, rel=1e-14)
    p = Pairs(np.random.default_rng(4242), n, d)
    v1p, _ = p.after(0.5, 1.0)

    def phi(v, j):
        return v if j == 0 else v * (d / 2 + 1 - dot(v, v) / 2)[:, None]

    t = {(j, k): p.rate * dot(phi(p.v1, j), phi(p.v1, k) - phi(v1p, k))
         for j in (0, 1) for k in (0, 1)}
    sums = {key: np.array([x.sum() for x in np.array_split(v, 40)]) for key, v in t.items()}

    def lam(s):
        return 1 / (1 - s[0, 1] * s[1, 0] / (s[0, 0] * s[1, 1]))

    est = lam({key: v.sum() for key, v in sums.items()})
    loo = np.array([lam({key: v.sum() - v[i] for key, v in sums.items()}) for i in range(40)])
    se = math.sqrt(39 / 40 * np.sum((loo - loo.mean()) ** 2))
    assert abs(est - 43 / 42) < 4 * se
    assert abs(est - 1) > 10 * se


@pytest.mark.parametrize("d", [2, 3])
def test_effective_free_paths(d):
    p = (0.7, 0.6, 2.0, 0.8)
    kw = dict(dimension=d)
    for order in (1, 2):
        n, T = 0.02, 0.7
        dcoef = theory.tracer_diffusion_coefficient(*p, n, T, order=order, **kw)
        nu0 = theory.tracer_collision_frequency(*p, n, T, **kw)
        l0 = theory.tracer_mean_free_path(*p, n, **kw)
        assert math.sqrt(2 * d * dcoef / nu0) / l0 == pytest.approx(
            theory.effective_free_path_sonine(*p, order=order, **kw), rel=1e-13)
    omega = theory.perseverance(*p, **kw)
    assert theory.effective_free_path_random_walk(*p, 1.2, **kw) ** 2 == pytest.approx(
        2 * 1.2 / (1 - omega))


# --- records and the command line ------------------------------------------------------------

def test_summary_in_two_dimensions():
    rec = theory.summary(0.8, 0.7, 2.0, 0.5, dimension=2)
    assert rec["dimension"] == 2 and set(theory.SUMMARY_KEYS) <= set(rec)
    for key, func in (("perseverance", theory.perseverance), ("beta", theory.beta),
                      ("mean_persistence_ratio", theory.mean_persistence_ratio),
                      ("diffusion_sonine2", theory.diffusion_sonine2)):
        assert rec[key] == func(0.8, 0.7, 2.0, 0.5, dimension=2)
    assert rec["zeta_star"] == theory.reduced_cooling_rate(0.8, dimension=2)
    assert rec["t_zeta"] == theory.cooling_time(0.8, dimension=2)
    assert rec["perseverance"] != theory.summary(0.8, 0.7, 2.0, 0.5)["perseverance"]
    point = theory.point_summary(0.8, 0.7, 2.0, 0.5, terms=3, dimension=2)
    assert point["dimension"] == 2
    assert point["collisional_series"] == [1.0, rec["perseverance"], rec["perseverance"] ** 2]


def run_json(capsys, *argv):
    assert main(["theory", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_dimension(capsys):
    rec = run_json(capsys, "--alpha", "0.8", "--alpha0", "0.7", "--mass-ratio", "2",
                   "--size-ratio", "0.5", "--dimension", "2")
    assert rec["dimension"] == 2
    assert rec["perseverance"] == theory.perseverance(0.8, 0.7, 2, 0.5, dimension=2)
    assert rec["ell_e_sonine2"] == theory.effective_free_path_sonine(0.8, 0.7, 2, 0.5, order=2,
                                                                      dimension=2)
    assert run_json(capsys, "--alpha", "0.8")["dimension"] == 3
    recs = run_json(capsys, "--alpha", "0.4,0.8", "--mass-ratio", "1,2", "--dimension", "2")
    assert len(recs) == 4 and all(r["dimension"] == 2 for r in recs)
    assert main(["theory", "--alpha", "0.8", "--dimension", "2"]) == 0
    out = capsys.readouterr().out
    omega = theory.perseverance(0.8, 0.8, 1, 1, dimension=2)
    assert "2 (hard disks)" in out and f"{omega:.6g}" in out
    assert main(["theory", "--alpha", "0.8,0.6", "--dimension", "2"]) == 0
    assert capsys.readouterr().out.startswith("dimension 2 (hard disks)\n")


def test_cli_anti_persistent_light_tracer_among_disks(capsys):
    rec = run_json(capsys, "--alpha", "1", "--mass-ratio", "0.5", "--dimension", "2")
    assert rec["perseverance"] < 0 and rec["valid"] is True
    assert rec["persistence_collisions"] is None and rec["t_persistence"] is None
    assert rec["msd_per_collision"] == pytest.approx(1 / (1 - rec["perseverance"]))
    assert main(["theory", "--alpha", "1", "--mass-ratio", "0.5", "--dimension", "2"]) == 0
    assert "Omega < 0: successive free paths are anti-correlated" in capsys.readouterr().out


@pytest.mark.parametrize("value", ["4", "1", "2.0", "3.5", "two", ""])
def test_cli_bad_dimension_exits_2_with_one_line(capsys, value):
    assert main(["theory", "--alpha", "0.8", "--dimension", value]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert captured.out == "" and len(lines) == 1 and "--dimension" in lines[0]
    assert "2 (hard disks) or 3 (hard spheres)" in lines[0] and "Traceback" not in captured.err


def test_cli_three_dimensional_only_quantity_in_words(capsys):
    rec = run_json(capsys, "--alpha", "0.8", "--quadrature")
    assert rec["mean_persistence_ratio_quadrature"] == pytest.approx(rec["mean_persistence_ratio"],
                                                                     abs=1e-9)
    rec = run_json(capsys, "--alpha", "0.8", "--quadrature", "--dimension", "2")
    words = rec["mean_persistence_ratio_quadrature"]
    assert isinstance(words, str) and words.startswith("no 2-D form: ") and "(a15)" in words
    assert main(["theory", "--alpha", "0.8", "--quadrature", "--dimension", "2"]) == 0
    out = capsys.readouterr().out
    assert "<omega> by quadrature" in out and "no 2-D form: " in out
    assert main(["theory", "--alpha", "0.8,0.6", "--quadrature", "--dimension", "2"]) == 0
    out = capsys.readouterr().out
    assert "n/a" in out and "no 2-D form: " in out
