"""DSMC of hard disks (dimension=2) against exact or independent values.

The references: the collision rule of App. B / Eq. (a1) with sigma_hat built here from the
drawn angle; the weight of sigma_hat on the circle; Maxwellian-disk values (collision
frequency, mean free path, kappa by quadrature, the elastic <omega> of App. A for disks,
nu0/nu); the first-Sonine a2 of van Noije & Ernst for d = 2 and, in a slow test, an
independent simulation (tests/kac_reference.py).  Fixed seeds; statistical assertions within
stated multiples of the standard error.
"""

import hashlib
import math

import numba
import numpy as np
import pytest
from scipy import integrate, special

import theory
from analysis import CollisionEvents, ReplicaEnsemble
from dsmc import DSMCParameters, DSMCSimulation, simulate
from dsmc import _kernels as K
from dsmc.simulation import T_REF, maxwell_frequency, units

from binary_collisions import elastic_c2
from kac_reference import hcs_fourth_cumulant
from test_dsmc import _gas_collision, _tracer_collision


# ---------------------------------------------------------------- the collision rule
@numba.njit(cache=True)
def _normal_parts(gx, gy, n, rng):
    """n draws of a = 2 (g.sigma) sigma for disks, and the uniform u behind each."""
    st = rng[0]
    out = np.empty((n, 3))
    us = np.empty(n)
    gn = math.sqrt(gx * gx + gy * gy)
    for i in range(n):
        us[i], _ = K._uniform(st)
        ax, ay, az, st = K._normal_part(gx, gy, 0.0, gn, True, st)
        out[i, 0] = ax
        out[i, 1] = ay
        out[i, 2] = az
    rng[0] = st
    return out, us


def _sigma_from_uniform(u, g):
    """The contact direction of a draw u: sin(phi) = 2u - 1, phi from g_hat towards g_perp."""
    phi = np.arcsin(2.0 * u - 1.0)
    ghat = g / np.linalg.norm(g)
    gperp = np.array([-ghat[1], ghat[0]])
    return np.cos(phi)[..., None] * ghat + np.sin(phi)[..., None] * gperp


def test_contact_direction_has_the_hard_disk_weight():
    # the weight (sigma.g_hat) Theta(sigma.g_hat) on the circle: phi has density cos(phi)/2
    # on |phi| < pi/2, so x = sigma.g_hat has <x> = pi/4 and <x^2> = 2/3; the elastic
    # scattering angle chi = pi - 2 phi has <cos chi> = 1 - 2<x^2> = -1/3 (docs/theory.md: the
    # Lorentz-limit mean cosine of disks; an isotropic reflected direction, right for spheres,
    # would give 0 here)
    g = np.array([0.7, -1.9])
    a, u = _normal_parts(g[0], g[1], 200_000, K.seed_rng(3))
    assert np.all(a[:, 2] == 0.0)
    sigma = a[:, :2] / np.linalg.norm(a[:, :2], axis=1)[:, None]
    ghat = g / np.linalg.norm(g)
    x = sigma @ ghat
    n = x.size
    assert x.min() >= 0
    # |a| = 2 (g.sigma): the kick is along sigma with the normal component of g
    assert np.allclose(np.linalg.norm(a[:, :2], axis=1), 2 * np.linalg.norm(g) * x, rtol=1e-12)
    var_x = 2 / 3 - (math.pi / 4) ** 2
    assert abs(x.mean() - math.pi / 4) < 4 * math.sqrt(var_x / n)
    assert abs((x ** 2).mean() - 2 / 3) < 4 * math.sqrt((8 / 15 - 4 / 9) / n)
    tangential = sigma @ np.array([-ghat[1], ghat[0]])
    assert abs(tangential.mean()) < 4 * math.sqrt(1 / 3 / n)
    e = ghat - 2 * x[:, None] * sigma          # elastic: g' = |g| e
    assert abs((e @ ghat).mean() + 1 / 3) < 4 * math.sqrt(16 / 45 / n)
    # and it is the direction of the drawn angle
    assert np.allclose(sigma, _sigma_from_uniform(u, g), atol=1e-12)


@pytest.mark.parametrize("alpha", [1.0, 0.7, 0.3])
def test_gas_collision_of_disks_is_the_app_b_rule(alpha):
    v = np.array([[0.3, -1.2, 0.0], [-0.7, 0.4, 0.0], [0.0, 0.0, 0.0]])
    gv = v.copy()
    _, u, de2 = _gas_collision(gv, 0, 1, 0.5 * (1 + alpha), K.seed_rng(11), True)
    g = (v[0] - v[1])[:2]
    sigma = _sigma_from_uniform(u, g)
    jump = 0.5 * (1 + alpha) * (g @ sigma) * sigma
    assert np.allclose(gv[0, :2], v[0, :2] - jump, atol=1e-13)
    assert np.allclose(gv[1, :2], v[1, :2] + jump, atol=1e-13)
    assert gv[0, 2] == gv[1, 2] == 0.0
    assert np.allclose(gv[0] + gv[1], v[0] + v[1], atol=1e-13)
    g_after = (gv[0] - gv[1])[:2]
    assert g_after @ sigma == pytest.approx(-alpha * (g @ sigma), abs=1e-13)
    tangent = np.array([-sigma[1], sigma[0]])
    assert g_after @ tangent == pytest.approx(g @ tangent, abs=1e-13)
    assert de2 == pytest.approx(-(1 - alpha ** 2) / 2 * (g @ sigma) ** 2, abs=1e-12)


@pytest.mark.parametrize("alpha0, mass_ratio, lam", [(1.0, 1.0, 1.0), (0.6, 2.5, 3.0),
                                                     (0.3, 0.2, 1e-3)])
def test_tracer_collision_of_disks_is_eq_a1(alpha0, mass_ratio, lam):
    v1 = np.array([0.8, -0.1, 0.0])
    v = np.array([-0.3, 0.9, 0.0])
    mu = 1 / (1 + mass_ratio)            # m/(m + m0)
    _, u, pos, pre, post, _, speed, _ = _tracer_collision(v1, v, mu * (1 + alpha0), lam, 2.25,
                                                          K.seed_rng(5), True)
    g = (v1 - v)[:2]
    sigma = _sigma_from_uniform(u, g)
    v2 = v1[:2] - mu * (1 + alpha0) * (sigma @ g) * sigma   # Eq. (a1)
    assert np.allclose(pre, v1, rtol=1e-13)
    assert np.allclose(post[:2], v2, rtol=1e-12, atol=1e-14) and post[2] == 0.0
    assert speed == pytest.approx(np.linalg.norm(v2), rel=1e-12)
    # the flight from its clock 0.25 to 2.25, in the plane (the start's z = 3 is kept)
    assert np.allclose(pos, [1.0 + v1[0] / lam * 2.0, 2.0 + v1[1] / lam * 2.0, 3.0], rtol=1e-13)
    # the partner the rule implies, v' = v + (m0/(m + m0))(1 + alpha0)(sigma.g) sigma:
    # momentum m0 v1 + m v is conserved, the normal relative velocity is reversed times alpha0
    partner = v[:2] + (1 - mu) * (1 + alpha0) * (sigma @ g) * sigma
    assert np.allclose(mass_ratio * post[:2] + partner, mass_ratio * v1[:2] + v[:2], atol=1e-13)
    assert (post[:2] - partner) @ sigma == pytest.approx(-alpha0 * (g @ sigma), abs=1e-13)


# ------------------------------------------------------------ the process
def _copy(ev):
    return CollisionEvents(*(a.copy() for a in (ev.tracer, ev.time, ev.position, ev.v_pre,
                                                  ev.v_post)))


def _params(alpha, alpha0=None, mass_ratio=1.0, size_ratio=1.0, n_gas=2000, n_tr=2000, **kw):
    return DSMCParameters(alpha, alpha if alpha0 is None else alpha0, mass_ratio, size_ratio,
                          gas_particles=n_gas, tracers=n_tr, max_lag=8, msd_max_collisions=16,
                          **{"dimension": 2, **kw})


def _ensemble(params, seeds, tracer_collisions):
    accs, scalars = [], []
    for seed in seeds:
        acc, s = simulate(params, seed, tracer_collisions)
        assert s["majorant_violations"] == 0
        accs.append(acc)
        scalars.append(s)
    return ReplicaEnsemble(accs, scalars)


def _event_hash(params, seed, n):
    sim = DSMCSimulation(params, seed, buffer_events=4096)
    h = hashlib.sha256()

    def keep(ev):
        for a in (ev.tracer, ev.time, ev.position, ev.v_pre, ev.v_post):
            h.update(np.ascontiguousarray(a).tobytes())

    sim.advance(tracer_collisions=n, on_events=keep)
    h.update(sim.state.gas_velocity.tobytes())
    return h.hexdigest()


def test_dimension_3_is_the_default_bit_for_bit_and_disks_are_reproducible():
    point = dict(alpha=0.7, alpha0=0.6, mass_ratio=1.5, size_ratio=0.8, gas_particles=500,
                 tracers=50)
    for extra in ({}, {"dt": 0.3}):
        default = _event_hash(DSMCParameters(**point, **extra), 3, 20000)
        assert _event_hash(DSMCParameters(**point, **extra, dimension=3), 3, 20000) == default
        disks = _event_hash(DSMCParameters(**point, **extra, dimension=2), 3, 20000)
        assert disks != default
        assert _event_hash(DSMCParameters(**point, **extra, dimension=2), 3, 20000) == disks
    assert DSMCParameters(0.8, 0.8).to_dict()["dimension"] == 3


def test_disks_stay_in_the_plane_and_their_free_paths_are_exact_flights():
    # elastic: r_i = v_post(i-1) (t_i - t_{i-1}) exactly, with the disks' time unit 1/nu_M
    p = _params(1.0, mass_ratio=1.7, size_ratio=0.6, n_gas=1000, n_tr=50)
    sim = DSMCSimulation(p, 4, buffer_events=20000)
    chunks = []
    sim.advance(tracer_collisions=20000, on_events=lambda e: chunks.append(_copy(e)))
    ev = chunks[0]
    for a in (ev.position, ev.v_pre, ev.v_post, sim.state.gas_velocity,
              sim.state.tracer_velocity):
        assert np.all(a[:, 2] == 0.0)
    assert np.all(ev.v_pre[:, :2] != 0.0)
    for t in range(5):
        rows = np.flatnonzero(ev.tracer == t)
        r = np.diff(ev.position[rows], axis=0)
        dt = np.diff(ev.time[rows]) / maxwell_frequency(2)
        assert np.allclose(r, ev.v_post[rows[:-1]] * dt[:, None], rtol=1e-9, atol=1e-10)


def test_majorants_are_rigorous_and_the_thermostat_holds_t_for_disks():
    p = DSMCParameters(alpha=0.5, alpha0=0.5, mass_ratio=0.3, gas_particles=1000, tracers=300,
                       dimension=2)
    sim = DSMCSimulation(p, 2, buffer_events=1 << 14)
    st = sim.state
    for _ in range(10):
        sim.advance(tracer_collisions=sim.tracer_collisions + (1 << 14))
        assert st.fs[K.F_VMAX] >= st.gas_speed.max()
        assert st.fs[K.F_UMAX] >= st.tracer_speed.max()
        t = (st.gas_velocity ** 2).sum() / (2 * p.gas_particles)   # T = m<v^2>/d
        assert 0.3 * T_REF < t <= T_REF * (1 + 1e-9)
    assert st.ic[K.I_VIOLATIONS] == 0
    assert np.abs(st.gas_velocity.sum(axis=0)).max() < 1e-9


def _maxwell_disk_kappa():
    """kappa = <r^2>/(2<r>^2) of elastic Maxwellian disks (tracer = gas particle), by
    quadrature: a flight of speed v (weight f(v) nu(v), the collision rate) is exponential with
    mean v/nu(v), nu(v) proportional to <|v - w|> over the Maxwellian w, the mean of a
    non-central chi distribution with 2 degrees of freedom.  (The same integral gives the
    spheres' 1.0506 of Sec. VI of the paper with 3 degrees of freedom; checked below.)"""
    def kappa(d):
        rel = lambda v: special.hyp1f1(-0.5, d / 2, -v * v / 2)   # <|v - w|> up to a constant
        moment = lambda k: integrate.quad(
            lambda v: v ** (d - 1) * np.exp(-v * v / 2) * v ** k / rel(v) ** (k - 1),
            0, np.inf)[0]
        return moment(0) * 2 * moment(2) / (2 * moment(1) ** 2)
    assert kappa(3) == pytest.approx(1.0506, abs=5e-5)
    return kappa(2)


def test_elastic_disks_are_maxwellian_with_the_disk_collision_frequency_and_free_path():
    ens = _ensemble(_params(1.0), range(4), 400_000)
    # a2 of a Maxwellian: 0 within the SE (sampling and O(1/N))
    a2, a2_se = ens.estimate("a2")
    assert abs(a2) < 4 * a2_se + 0.002
    # the counted gas collision frequency in the kernel's units (v_th/ell) is the Maxwellian
    # nu = 2 sqrt(pi) n sigma sqrt(T/m) of disks (Eq. nut at d = 2), with the density that
    # makes ell = 1/(2 sqrt2 n sigma) = 1 (Eq. eleM at d = 2) and T = 1/2
    n = 1 / (2 * math.sqrt(2))
    nu = 2 * math.sqrt(math.pi) * n * math.sqrt(T_REF)
    freq, freq_se = ens.estimate("collision_frequency")
    assert abs(freq * maxwell_frequency(2) / nu - 1.0) < 4 * freq_se + 0.002
    # <r> = ell = 1 and <tau> = 1/nu_M exactly (every tracer counts the same number)
    for key in ("mean_free_path", "mean_free_time"):
        value, se = ens.estimate(key)
        assert 0 < se < 0.002 and abs(value - 1.0) < 4 * se, key
    kappa, kappa_se = ens.estimate("kappa")
    assert abs(kappa - _maxwell_disk_kappa()) < 4 * kappa_se, (kappa, kappa_se)
    # the elastic <omega> of disks, (sqrt2 - 1)/3 (App. A for d = 2, docs/theory.md); the SE
    # of (v2/v1) cos theta is slow to converge in d = 2 (1/v1 has a tail ~ y^-2)
    omega, omega_se = ens.estimate("mean_persistence_ratio")
    assert abs(omega - (math.sqrt(2) - 1) / 3) < 4 * omega_se + 0.001, (omega, omega_se)
    assert abs(omega - 0.405806) > 100 * omega_se          # the spheres' value is far away
    t_ratio, t_se = ens.estimate("temperature_ratio")
    assert abs(t_ratio - 1.0) < 4 * t_se + 0.002
    # c2 = 0.1668 exactly, far above Omega = <omega> = 0.1381 (the paper's approximation misses
    # by more for disks than for spheres, where c2 = 0.4133 against 0.4058)
    c2, c2_se = _assert_elastic_c2(ens, 2, 1.0)
    assert c2 - (math.sqrt(2) - 1) / 3 > 10 * c2_se


def _assert_elastic_c2(ens, d, mass_ratio):
    """c2/c1 = c2 of an elastic gas against its exact value (tests/binary_collisions.py), and
    away from the theory's Omega = <omega> there, the paper's approximation."""
    (c2, *_), (c2_se, *_) = ens.estimate("ratios")
    exact, exact_se = elastic_c2(d, mass_ratio, seed=17)
    assert abs(c2 - exact) < 4 * math.hypot(c2_se, exact_se), (c2, c2_se, exact, exact_se)
    return c2, c2_se


def test_elastic_spheres_c2_is_the_exact_value():
    p = DSMCParameters(1.0, 1.0, gas_particles=2000, tracers=2000, max_lag=8,
                       msd_max_collisions=16)
    c2, c2_se = _assert_elastic_c2(_ensemble(p, range(4), 400_000), 3, 1.0)
    assert c2 - float(theory.perseverance(1, 1, 1, 1)) > 4 * c2_se   # 0.4133 against 0.4058


def test_elastic_light_large_tracer_among_disks():
    # m0/m = 1/2, sigma0/sigma = 2, elastic: Maxwellian at one temperature, so nu0/nu =
    # Upsilon = (sigma_bar/sigma) sqrt((1 + m0/m)/(2 m0/m)) (Eq. Upsilon-def at d = 2: the rate
    # grows with sigma_bar, not sigma_bar^2), ell0 = ell/(Upsilon sqrt(m0/m)) and
    # <omega> = (4 mu0^(3/2) - 1)/3 < 0, mu0 = m0/(m + m0): a light tracer bounces back
    m0, s0 = 0.5, 2.0
    ens = _ensemble(_params(1.0, mass_ratio=m0, size_ratio=s0), range(4), 400_000)
    ups = (1 + s0) / 2 * math.sqrt((1 + m0) / (2 * m0))
    mu0 = m0 / (1 + m0)
    for key, want in (("collision_frequency_ratio", ups),
                      ("mean_free_path", 1 / (ups * math.sqrt(m0))),
                      ("mean_persistence_ratio", (4 * mu0 ** 1.5 - 1) / 3),
                      ("temperature_ratio", 1.0)):
        value, se = ens.estimate(key)
        assert abs(value - want) < 4 * se + 0.001, (key, value, se, want)
    assert float(theory.upsilon(1, 1, m0, s0, dimension=2)) == pytest.approx(ups, rel=1e-12)
    c2, c2_se = _assert_elastic_c2(ens, 2, m0)     # c2 < 0: the walk is anti-persistent
    assert c2 < -5 * c2_se


@pytest.mark.parametrize("alpha", [0.9, 0.5])
def test_hcs_disks_a2_and_counted_collision_frequency(alpha):
    p = _params(alpha, n_gas=20000)
    ens = _ensemble(p, (6, 7), 400_000)
    a2, a2_se = ens.estimate("a2")
    # van Noije & Ernst, first Sonine, d = 2: a2 = 16(1-a)(1-2a^2)/(57 - 25a + 30a^2(1-a));
    # for disks it is good to ~15 % of a2 at alpha >= 0.5 (against an independent simulation,
    # test_a2_of_disks_against_an_independent_simulation), plus 0.003 for the finite gas and
    # the sampling
    vne = (16 * (1 - alpha) * (1 - 2 * alpha ** 2)
           / (57 - 25 * alpha + 30 * alpha ** 2 * (1 - alpha)))
    assert vne == pytest.approx(float(theory.hcs_fourth_cumulant(alpha, dimension=2)),
                                rel=1e-12)
    tol = 0.15 * abs(vne) + 0.003
    assert abs(a2 - vne) < tol, (a2, vne)
    spheres = float(theory.hcs_fourth_cumulant(alpha))
    if alpha == 0.5:
        assert abs(a2 - spheres) > tol            # the d = 3 value fails the same tolerance
    # the counted collision frequency is nu (1 - a2/16) (first Sonine, any d): the mean
    # relative speed of the HCS distribution
    freq, freq_se = ens.estimate("collision_frequency")
    assert abs(freq - (1 - a2 / 16)) < 4 * freq_se + 0.001, (freq, freq_se, a2)
    for key in ("a2_first_half", "temperature_ratio_first_half"):
        first, first_se = ens.estimate(key)
        second, second_se = ens.estimate(key.replace("first", "second"))
        assert abs(first - second) < 4 * math.hypot(first_se, second_se) + 0.003, key


@pytest.mark.slow
@pytest.mark.parametrize("dimension, alpha", [(2, 0.5), (2, 0.9), (3, 0.5)])
def test_a2_of_disks_against_an_independent_simulation(dimension, alpha):
    """The HCS a2 of `dsmc` and of tests/kac_reference.py (numpy, another sampling of pairs and
    contact directions) at the same N = 2000 (the same O(1/N) bias), within 4 combined SE."""
    ref, ref_se = hcs_fourth_cumulant(alpha, dimension, particles=2000,
                                      collisions_per_particle=800, seed=11)
    p = DSMCParameters(alpha, alpha, gas_particles=2000, tracers=100, max_lag=8,
                       msd_max_collisions=16, equilibration=30, dimension=dimension)
    ens = _ensemble(p, range(8), 800 * 100)
    a2, a2_se = ens.estimate("a2")
    assert abs(a2 - ref) < 4 * math.hypot(a2_se, ref_se), (a2, a2_se, ref, ref_se)


def test_units_of_disks_say_so():
    u = units(2)
    assert "2 sqrt(2) n sigma" in u["length"] and "2 sqrt(pi) n sigma sqrt(T/m)" in u["time"]
    assert units(3) == units() and "sqrt(2) pi n sigma^2" in units(3)["length"]
    assert maxwell_frequency(2) == pytest.approx(math.sqrt(math.pi) / 2)


@pytest.mark.parametrize("bad", [1, 4, 2.0, "2", True, None])
def test_bad_dimension_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match="dimension must be 2 .hard disks. or 3"):
        DSMCParameters(0.8, 0.8, dimension=bad)
