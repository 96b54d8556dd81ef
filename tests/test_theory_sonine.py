"""theory: Sonine approximations to tracer diffusion (App. C) and the summary record."""

import math
import warnings

import numpy as np
import pytest

import theory


def test_elastic_self_diffusion_first_sonine():
    # D~[1] = 3 pi/16, i.e. D_1 = (3/(8 n sigma^2)) sqrt(T/(pi m)) (Chapman & Cowling's first
    # approximation for rigid elastic spheres)
    assert theory.diffusion_sonine1(1, 1, 1, 1) == pytest.approx(3 * math.pi / 16, rel=1e-14)
    n, T = 0.03, 1.3
    nu = float(theory.collision_frequency(n, T))
    D = 2 * (math.gamma(2) / math.gamma(1.5)) ** 2 * T / nu * float(theory.diffusion_sonine1(1, 1, 1, 1))
    assert D == pytest.approx(3 / (8 * n) * math.sqrt(T / math.pi), rel=1e-14)
    assert theory.tracer_diffusion_coefficient(1, 1, 1, 1, n, T) == pytest.approx(D, rel=1e-14)


def test_lorentz_and_rayleigh_limits():
    # Lorentz gas (m0/m -> 0, elastic): the exact D = l0 <v0>/3 with l0 = 1/(n pi sigma_bar^2) exceeds
    # the first Sonine value by 32/(9 pi); the second Sonine approximation is 13/12 of the first
    m, s, n, T = 1e-8, 1.6, 0.05, 1.0
    sigma_bar = (1 + s) / 2
    exact = 1 / (n * math.pi * sigma_bar**2) * math.sqrt(8 * T / (math.pi * m)) / 3
    assert exact / theory.tracer_diffusion_coefficient(1, 1, m, s, n, T) == pytest.approx(32 / (9 * math.pi), rel=1e-6)
    assert theory.sonine_correction(1, 1, m, s) == pytest.approx(13 / 12, rel=1e-6)
    # Rayleigh gas (m0/m -> infinity): the first Sonine approximation is exact
    assert theory.sonine_correction(1, 1, 1e8, 1) == pytest.approx(1.0, abs=1e-6)


def test_elastic_self_diffusion_second_sonine_is_59_over_58():
    assert theory.sonine_correction(1, 1, 1, 1) == pytest.approx(59 / 58, rel=1e-14)
    assert theory.diffusion_sonine2(1, 1, 1, 1) / theory.diffusion_sonine1(1, 1, 1, 1) == pytest.approx(1.017241, abs=5e-7)
    f = theory.sonine_frequencies(1, 1, 1, 1)
    # hand evaluation of Eqs. (c3), (c6)-(c10) at d = 3, beta = 1, mu = 1/2, alpha0 = 1, lambda = 0
    assert f["A_c"] == pytest.approx(1.0) and f["A_d"] == pytest.approx(69.0)
    assert f["nu_a"] == pytest.approx(2 / 3) and f["nu_b"] == pytest.approx(1 / 6)
    assert f["nu_c"] == pytest.approx(1 / 15) and f["nu_d"] == pytest.approx(59 / 60)


def test_elastic_sonine_independent_of_size_ratio_shape():
    # elastic, m0 = m: sigma0/sigma enters D~ only through the factor (sigma_bar/sigma)^2 of every frequency
    s = np.array([0.5, 1.0, 2.0])
    d1 = theory.diffusion_sonine1(1.0, 1.0, 1.0, s)
    np.testing.assert_allclose(d1 * ((1 + s) / 2) ** 2, 3 * math.pi / 16)
    np.testing.assert_allclose(theory.sonine_correction(1.0, 1.0, 1.0, s), 59 / 58)


def test_effective_free_paths():
    p = (0.7, 0.6, 2.0, 0.8)
    ups, b = theory.upsilon(*p), theory.beta(*p)
    for order, dfun in ((1, theory.diffusion_sonine1), (2, theory.diffusion_sonine2)):
        # Eq. (ell2lambdaKTb) as printed, and with the mass factor m/m0 (module docstring of theory.sonine)
        assert theory.effective_free_path_sonine(*p, order=order, as_printed=True) ** 2 == pytest.approx(
            6 * dfun(*p) * ups * b)
        assert theory.effective_free_path_sonine(*p, order=order) ** 2 == pytest.approx(6 * dfun(*p) * ups * b / 2.0)
        # independent path: l_e^2 = 2d D/nu0 (Eqs. MSDelle, DeRW) with l0 from Eq. (ele0M)
        n, T = 0.02, 0.7
        dcoef = theory.tracer_diffusion_coefficient(*p, n, T, order=order)
        nu0 = theory.tracer_collision_frequency(*p, n, T)
        l0 = theory.tracer_mean_free_path(*p, n)
        assert math.sqrt(6 * dcoef / nu0) / l0 == pytest.approx(theory.effective_free_path_sonine(*p, order=order),
                                                                rel=1e-13)
    omega = theory.perseverance(*p)
    assert theory.effective_free_path_random_walk(*p, 1.2) ** 2 == pytest.approx(2 * 1.2 / (1 - omega))
    assert np.isnan(theory.effective_free_path_random_walk(0.5, 0.5, 6, 0.5))
    with pytest.raises(ValueError, match="order"):
        theory.effective_free_path_sonine(*p, order=3)
    # Sec. VI: elastic m0 = m with kappa = 1.0506 the random walk and first Sonine agree closely
    rw = theory.effective_free_path_random_walk(1, 1, 1, 1, 1.0506)
    assert rw == pytest.approx(theory.effective_free_path_sonine(1, 1, 1, 1, order=1), rel=2e-3)


def test_summary_record():
    rec = theory.summary(0.8, 0.7, 2.0, 0.5, 1.1)
    assert set(theory.SUMMARY_KEYS) <= set(rec)
    assert rec["perseverance"] == pytest.approx(theory.perseverance(0.8, 0.7, 2.0, 0.5))
    assert rec["msd_per_collision"] == pytest.approx(1 / (1 - rec["perseverance"]))
    assert rec["valid"] is True and rec["kappa"] == 1.1
    assert all(isinstance(rec[k], float) for k in theory.SUMMARY_KEYS if k not in ("valid", "dimension"))
    assert rec["dimension"] == 3 and type(rec["dimension"]) is int
    bad = theory.summary(0.5, 0.5, 6.0, 0.5)
    assert bad["valid"] is False and bad["msd_per_collision"] is None and bad["persistence_collisions"] is None
    assert theory.summary(1, 1, 1, 1)["t_zeta"] is None
    with pytest.raises(ValueError, match="scalar"):
        theory.summary([0.5, 0.6], 0.5, 1, 1)
    with pytest.raises(ValueError, match="kappa"):
        theory.summary(0.5, 0.5, 1, 1, kappa=0)


def test_effective_free_path_is_nan_without_a_warning_where_the_sonine_d_is_not_positive():
    # alpha = alpha0 = 0.05, m0/m = 10: Eq. (c5)'s correction is negative, so D~[2] < 0 while
    # D~[1] > 0; the free path sqrt(2 d D~ Upsilon beta m/m0) exists for order 1 only
    p = (0.05, 0.05, 10.0, 1.0)
    assert theory.sonine_correction(*p) < 0 < theory.diffusion_sonine1(*p)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(theory.effective_free_path_sonine(*p, order=2))
        assert theory.effective_free_path_sonine(*p, order=1) > 0
        both = theory.effective_free_path_sonine([0.05, 0.8], [0.05, 0.8], [10.0, 1.0], 1.0, order=2)
    assert np.isnan(both[0]) and both[1] == theory.effective_free_path_sonine(0.8, 0.8, 1.0, 1.0,
                                                                               order=2)
