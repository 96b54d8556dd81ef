"""theory: collisional series, MSD per collision, all-time MSD and regimes (Secs. III, IV)."""

import math

import numpy as np
import pytest

import theory


def direct_sum(n, omega):
    """sum_{k=0}^{N-1} (N-k) Omega^k, term by term (Eq. MSDRWNfinita, left side)."""
    return math.fsum((n - k) * omega**k for k in range(n))


@pytest.mark.parametrize("omega", [0.0, 0.1, 0.4058, 0.8331, 0.99, 1 - 1e-6, 1 - 1e-12])
@pytest.mark.parametrize("n", [1, 2, 3, 7, 50, 1000])
def test_finite_n_msd_equals_the_direct_sum(n, omega):
    assert theory.msd_after_collisions(n, omega) == pytest.approx(direct_sum(n, omega), rel=1e-13)
    assert theory.msd_per_collision_finite(n, omega) == pytest.approx(direct_sum(n, omega) / n, rel=1e-13)


def test_finite_n_msd_limits():
    omega = np.array([0.2, 0.5, 0.9])
    np.testing.assert_allclose(theory.msd_per_collision_finite(1, omega), 1.0)
    np.testing.assert_allclose(theory.msd_per_collision_finite(1e9, omega), 1 / (1 - omega), rtol=1e-8)
    assert theory.msd_after_collisions(0, 0.5) == 0.0
    # Eq. (Nsmall): (N + N^2)/2 + (N - N^3)(1 - Omega)/6 + O((1-Omega)^2)
    n, x = 20.0, 1e-7
    assert theory.msd_after_collisions(n, 1 - x) == pytest.approx((n + n * n) / 2 + (n - n**3) * x / 6, rel=1e-12)
    # real N is the analytic continuation [Omega^(N+1) - 1 + (N+1)(1-Omega)]/(1-Omega)^2
    n, w = 7.3, 0.6
    assert theory.msd_after_collisions(n, w) == pytest.approx((w ** (n + 1) - 1 + (n + 1) * (1 - w)) / (1 - w) ** 2)
    # continuous across the series/closed-form switch at (N+1)(1-Omega) = 0.1
    n = 999.0
    lo, hi = theory.msd_after_collisions(n, [1 - 0.1 / 1000 * (1 - 1e-9), 1 - 0.1 / 1000 * (1 + 1e-9)])
    assert lo == pytest.approx(hi, rel=1e-9)


def test_msd_per_collision_and_validity():
    omega = np.array([0.0, 0.4058, 0.99, 1.0, 1.003])
    out = theory.msd_per_collision(omega)
    np.testing.assert_allclose(out[:3], 1 / (1 - omega[:3]))
    assert np.isnan(out[3:]).all()
    np.testing.assert_array_equal(theory.series_converges(omega), [True, True, True, False, False])
    assert np.isnan(theory.msd_per_collision_finite(10, 1.2))


def test_collisional_series_and_persistence_collisions():
    np.testing.assert_allclose(theory.collisional_series(np.arange(1, 6), 0.5), [1, 0.5, 0.25, 0.125, 0.0625])
    assert theory.collisional_series(1, 0.9) == 1.0
    # partial sums of c_k approach 1/(1-Omega) (Eq. ell2redSer with Eq. rbrkok)
    assert theory.collisional_series(np.arange(1, 400), 0.8).sum() == pytest.approx(theory.msd_per_collision(0.8))
    with pytest.raises(ValueError, match="k"):
        theory.collisional_series(0, 0.5)
    with pytest.raises(ValueError, match="integer"):
        theory.collisional_series(1.5, 0.5)
    omega = np.array([math.exp(-1), math.exp(-0.1), 0.0, 1.0, 1.2])
    n = theory.persistence_collisions(omega)
    np.testing.assert_allclose(n[:3], [1.0, 10.0, 0.0])
    assert np.isnan(n[3:]).all()
    # near Omega = 1: n~ ~ 1/(1 - Omega) (Sec. IV C 1)
    assert theory.persistence_collisions(1 - 1e-6) == pytest.approx(1e6, rel=1e-6)


def test_all_time_msd():
    p = (0.8, 0.8, 2.0, 1.0)
    t = np.array([0.0, 0.5, 10.0, 1e4])
    s0 = theory.tracer_collisions(t, *p)
    omega = theory.perseverance(*p)
    np.testing.assert_allclose(theory.msd_all_time(t, *p), theory.msd_after_collisions(s0, omega))
    # long times: <R^2(t)>/<r^2> ~ s0(t)/(1 - Omega) (Eq. MSDRW)
    assert theory.msd_all_time(1e12, *p) / theory.tracer_collisions(1e12, *p) == pytest.approx(
        theory.msd_per_collision(omega), rel=1e-2)
    assert theory.msd_all_time(3.0, *p, omega=0.0) == pytest.approx(theory.tracer_collisions(3.0, *p))


def test_msd_time_scales_and_regimes():
    # elastic: t_zeta infinite, no subdiffusive regime; t_n = n~ tau0
    sc = theory.msd_time_scales(1.0, 1.0, 1.0, 1.0)
    assert np.isinf(sc["t_zeta"]) and sc["tau0"] == pytest.approx(1.0)
    assert sc["t_n"] == pytest.approx(theory.persistence_collisions(theory.perseverance(1, 1, 1, 1)))
    assert list(theory.msd_regime([0.5, 1e6], 1, 1, 1, 1)) == ["pre-collisional", "diffusive"]
    # s0(t_n) = n~ by definition
    p = (0.7, 0.7, 6.0, 0.5)
    sc = theory.msd_time_scales(*p)
    assert theory.tracer_collisions(sc["t_n"], *p) == pytest.approx(sc["n_tilde"], rel=1e-12)
    assert sc["t_zeta"] < sc["t_n"]  # heavy, small, inelastic: the ln^2 t regime exists
    t = [0.5 * sc["tau0"], 2 * sc["tau0"], 2 * sc["t_zeta"], 2 * sc["t_n"]]
    assert list(theory.msd_regime(t, *p)) == ["pre-collisional", "ballistic", "log-ballistic", "subdiffusive"]
    # nearly elastic and light: t_n < t_zeta, a normal diffusive window
    p = (0.99, 0.99, 0.5, 1.0)
    sc = theory.msd_time_scales(*p)
    assert sc["t_n"] < sc["t_zeta"]
    assert theory.msd_regime(2 * sc["t_n"] + 2 * sc["tau0"], *p) == "diffusive"
    assert theory.msd_regime(2 * sc["t_zeta"], *p) == "subdiffusive"
    assert theory.msd_regime(10.0, 0.5, 0.5, 6.0, 0.5) == "undefined"
    assert set(theory.msd_regime(np.geomspace(1e-2, 1e6, 50), 0.8, 0.8, 1, 1)) <= set(theory.MSD_REGIMES)


def test_series_length_is_the_first_term_below_tolerance():
    # exact powers: 0.5^10 = 1/1024 <= 1e-3 < 0.5^9 = 1/512
    assert theory.series_length(0.5, 1e-3) == 10
    assert theory.series_length(0.9, 0.5) == 7        # 0.9^7 = 0.478 <= 0.5 < 0.9^6 = 0.531
    # the defining inequalities, Omega^n <= tol < Omega^(n-1), on random points
    rng = np.random.default_rng(7)
    omega = rng.uniform(0.01, 0.999, 2000)
    tol = 10.0 ** rng.uniform(-9, -1, 2000)
    n = theory.series_length(omega, tol)
    assert (omega ** n <= tol * (1 + 1e-12)).all() and (omega ** (n - 1) > tol * (1 - 1e-12)).all()
    # Omega >= 1: the series does not decay; Omega = 0: nothing beyond c_1
    np.testing.assert_array_equal(theory.series_length([1.0, 1.3, 0.0], 1e-4), [np.inf, np.inf, 0.0])
    for bad in (0.0, 1.0, -1e-3):
        with pytest.raises(ValueError, match="tolerance"):
            theory.series_length(0.5, bad)
    # Omega < 0 (anti-persistent, light tracers among disks): |c_k| = |Omega|^(k-1) decays
    assert theory.series_length(-0.5, 1e-3) == 10
    np.testing.assert_array_equal(theory.series_length(-omega, tol), n)
    assert theory.series_length(-1.0, 1e-3) == np.inf
    omega_disk = float(theory.perseverance(1.0, 1.0, 0.5, 1.0, dimension=2))
    assert omega_disk < 0 and theory.series_length(omega_disk, 1e-4) == 4  # |Omega| = 0.077
    with pytest.raises(ValueError, match="NaN"):
        theory.series_length(np.nan, 1e-3)


def test_default_max_lags_follow_their_tolerances():
    import dsmc
    import edmd

    # (alpha, alpha0, m0/m, sigma0/sigma) = (0.8, 0.8, 1, 1): Omega = 0.494 (module doctest)
    omega = float(theory.perseverance(0.8, 0.8, 1.0, 1.0))
    k = dsmc.default_max_lag(0.8, 0.8, 1.0, 1.0)
    assert omega ** (k - 1) <= 10 ** -7.5 < omega ** (k - 2)
    k = edmd.default_max_lag(0.8, 0.8, 1.0, 1.0)
    # 0.494^14 = 5.2e-5 <= 1e-4 < 0.494^13 = 1.05e-4: 14 terms would do, clipped up to 16
    assert theory.series_length(omega, 1e-4) == 14 and k == 16
    # a point where Omega > 1 (the series diverges): the largest K of each
    assert theory.perseverance(0.5, 0.5, 6.0, 0.5) > 1
    assert dsmc.default_max_lag(0.5, 0.5, 6.0, 0.5) == 192
    assert edmd.default_max_lag(0.5, 0.5, 6.0, 0.5) == 64
    with pytest.raises(ValueError, match="alpha"):
        dsmc.default_max_lag(1.5, 0.8, 1.0, 1.0)
