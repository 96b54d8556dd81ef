"""Physics checks of the DSMC kernels and of dsmc.simulate against exact or independent values.

Statistical assertions are within stated multiples of the standard error, with fixed seeds.
"""

import inspect
import math

import numba
import numpy as np
import pytest

import theory
from analysis import CollisionEvents, ReplicaEnsemble, TracerAccumulator
from dsmc import DSMCParameters, DSMCSimulation, memory_estimate, simulate
from dsmc import _kernels as K
from dsmc.simulation import NU_MAXWELL, T_REF


# ---------------------------------------------------------------- primitives
@numba.njit(cache=True)
def _draw_unit_vectors(rng, n):
    st = rng[0]
    out = np.empty((n, 3))
    for i in range(n):
        x, y, z, st = K._unit_vector(st)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z
    rng[0] = st
    return out


@numba.njit(cache=True)
def _gas_collision(gv, i, j, half_1pa, rng, disks=False):
    """One gas collision with the kernel's rule; also returns what it drew: the unit vector e
    of spheres and the uniform u of disks (the rule's next draws from this state)."""
    st = rng[0]
    gs = np.sqrt((gv ** 2).sum(axis=1))
    gx = gv[i, 0] - gv[j, 0]
    gy = gv[i, 1] - gv[j, 1]
    gz = gv[i, 2] - gv[j, 2]
    gn = math.sqrt(gx * gx + gy * gy + gz * gz)
    ex, ey, ez, _ = K._unit_vector(st)
    u, _ = K._uniform(st)
    de2, smax, st = K._gas_collide(gv, gs, i, j, gx, gy, gz, gn, half_1pa, st, disks)
    rng[0] = st
    return np.array([ex, ey, ez]), u, de2


def test_rng_is_seeded_and_uniform():
    a = _draw_unit_vectors(K.seed_rng(7), 20000)
    b = _draw_unit_vectors(K.seed_rng(7), 20000)
    c = _draw_unit_vectors(K.seed_rng(8), 20000)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-12)
    # isotropy: <e> = 0, <e e^T> = I/3 (SE of a mean of x^2: sqrt(4/45/n))
    assert np.all(np.abs(a.mean(axis=0)) < 4 * math.sqrt(1 / 3 / a.shape[0]))
    assert np.all(np.abs((a ** 2).mean(axis=0) - 1 / 3) < 4 * math.sqrt(4 / 45 / a.shape[0]))


def test_contact_direction_has_the_hard_sphere_weight():
    # sigma = (g_hat - e)/|g_hat - e| with e isotropic must have density
    # (sigma.g_hat) Theta(sigma.g_hat) on the sphere: x = sigma.g_hat has pdf 2x on
    # [0, 1], so <x> = 2/3 and <x^2> = 1/2.
    e = _draw_unit_vectors(K.seed_rng(3), 40000)
    ghat = np.array([0.3, -0.4, 0.866])
    ghat /= np.linalg.norm(ghat)
    s = ghat - e
    s /= np.linalg.norm(s, axis=1)[:, None]
    x = s @ ghat
    n = x.size
    assert x.min() >= 0
    assert abs(x.mean() - 2 / 3) < 4 * math.sqrt(1 / 18 / n)
    assert abs((x ** 2).mean() - 0.5) < 4 * math.sqrt(1 / 12 / n)


@pytest.mark.parametrize("alpha", [1.0, 0.7, 0.3])
def test_gas_collision_is_the_app_b_rule(alpha):
    rng = K.seed_rng(11)
    v = np.array([[0.3, -1.2, 0.5], [-0.7, 0.4, 1.1], [0.0, 0.0, 0.0]])
    gv = v.copy()
    e, _, de2 = _gas_collision(gv, 0, 1, 0.5 * (1 + alpha), rng)
    g = v[0] - v[1]
    sigma = (g / np.linalg.norm(g) - e) / np.linalg.norm(g / np.linalg.norm(g) - e)
    assert sigma @ g > 0
    jump = 0.5 * (1 + alpha) * (g @ sigma) * sigma  # mu_ij = 1/2 for equal masses
    assert np.allclose(gv[0], v[0] - jump, atol=1e-13)
    assert np.allclose(gv[1], v[1] + jump, atol=1e-13)
    assert np.allclose(gv[0] + gv[1], v[0] + v[1], atol=1e-13)  # momentum
    # kinetic energy lost: (1 - alpha^2)/4 (g.sigma)^2 for m = 1
    assert de2 == pytest.approx(-(1 - alpha ** 2) / 2 * (g @ sigma) ** 2, abs=1e-12)


@numba.njit(cache=True)
def _tracer_collision(v_tracer, v_gas, mu_1pa0, lam, w, rng, disks=False):
    """One tracer collision with the kernel's rule, its event, and what it drew (as
    _gas_collision)."""
    st = rng[0]
    tu = v_tracer.reshape(1, 3) / lam
    ts = np.array([math.sqrt((tu ** 2).sum())])
    tpos = np.array([[1.0, 2.0, 3.0]])
    tw = np.array([0.25])
    ev_t = np.zeros(1, np.int64)
    ev_time = np.zeros(1)
    ev_pos = np.zeros((1, 3))
    ev_pre = np.zeros((1, 3))
    ev_post = np.zeros((1, 3))
    ev_clock = np.zeros(1)
    g = v_tracer - v_gas
    gn = math.sqrt((g ** 2).sum())
    ex, ey, ez, _ = K._unit_vector(st)
    u, _ = K._uniform(st)
    s, st = K._tracer_collide(0, g[0], g[1], g[2], gn, tu, ts, tpos, tw, lam, w, 7.0, mu_1pa0, st,
                              True, 0, ev_t, ev_time, ev_pos, ev_pre, ev_post, 1.0, ev_clock,
                              disks)
    return (np.array([ex, ey, ez]), u, ev_pos[0], ev_pre[0], ev_post[0], tu[0] * lam, s * lam,
            ev_clock[0])


@pytest.mark.parametrize("alpha0, mass_ratio, lam", [(1.0, 1.0, 1.0), (0.6, 2.5, 3.0), (0.3, 0.2, 1e-3)])
def test_tracer_collision_is_eq_a1(alpha0, mass_ratio, lam):
    v1 = np.array([0.8, -0.1, 0.4])
    v = np.array([-0.3, 0.9, -0.6])
    mu = 1 / (1 + mass_ratio)
    e, _, pos, pre, post, stored, speed, clock = _tracer_collision(v1, v, mu * (1 + alpha0),
                                                                   lam, 2.25, K.seed_rng(5))
    g = v1 - v
    ghat = g / np.linalg.norm(g)
    sigma = (ghat - e) / np.linalg.norm(ghat - e)
    v2 = v1 - mu * (1 + alpha0) * (sigma @ g) * sigma  # Eq. (a1)
    assert np.allclose(pre, v1, rtol=1e-13)
    assert np.allclose(post, v2, rtol=1e-12, atol=1e-14)
    assert np.allclose(stored, v2, rtol=1e-12, atol=1e-14)
    assert speed == pytest.approx(np.linalg.norm(v2), rel=1e-12)
    # the tracer moved with its stored (epoch-unit) velocity v1/lam over dW = 2.25 - 0.25
    assert np.allclose(pos, np.array([1.0, 2.0, 3.0]) + v1 / lam * 2.0, rtol=1e-13)
    assert clock == 2.25   # the event's physical (epoch-unit) time


# ------------------------------------------------------------ the process
def _copy(ev):
    return CollisionEvents(*(a.copy() for a in (ev.tracer, ev.time, ev.position, ev.v_pre,
                                                  ev.v_post)))


def _short_run(alpha, alpha0=None, mass_ratio=1.0, size_ratio=1.0, n_gas=2000, n_tr=500,
               n_events=200_000, seed=1, **kw):
    alpha0 = alpha if alpha0 is None else alpha0
    p = DSMCParameters(alpha=alpha, alpha0=alpha0, mass_ratio=mass_ratio, size_ratio=size_ratio,
                       gas_particles=n_gas, tracers=n_tr, max_lag=8, msd_max_collisions=16, **kw)
    return p, simulate(p, seed, n_events)


def test_majorants_are_rigorous_and_thermostat_holds_temperature():
    p = DSMCParameters(alpha=0.5, alpha0=0.5, mass_ratio=0.3, gas_particles=1000, tracers=300)
    sim = DSMCSimulation(p, 2, buffer_events=1 << 14)
    st = sim.state
    for _ in range(20):
        sim.advance(tracer_collisions=sim.tracer_collisions + (1 << 14))
        lam = st.fs[K.F_LAMBDA]
        # the bounds hold for the stored speeds the tests use, which are the speeds
        assert st.fs[K.F_VMAX] >= st.gas_speed.max()
        assert st.fs[K.F_UMAX] >= st.tracer_speed.max()
        assert np.allclose(st.gas_speed, np.sqrt((st.gas_velocity ** 2).sum(axis=1)),
                           rtol=1e-13, atol=0)
        assert np.allclose(st.tracer_speed, np.sqrt((st.tracer_velocity ** 2).sum(1)),
                           rtol=1e-13, atol=0)
        assert 0 < lam < 1e101
        # temperature: between T_ref/2 and T_ref (rescaled every N_gas collisions)
        t = (st.gas_velocity ** 2).sum() / (3 * p.gas_particles)
        assert 0.3 * T_REF < t <= T_REF * (1 + 1e-9)
        assert st.fs[K.F_E2] == pytest.approx((st.gas_velocity ** 2).sum(), rel=1e-9)
    assert st.ic[K.I_VIOLATIONS] == 0
    # total gas momentum stays zero (collisions conserve it; rescaling multiplies it)
    assert np.abs(st.gas_velocity.sum(axis=0)).max() < 1e-9


def test_free_paths_are_exact_straight_flights_elastic():
    # elastic: r_i = v_post(i-1) * (t_i - t_{i-1}) exactly (v in v_th, r in ell, and the
    # events' times in units of 1/nu_M, i.e. of (ell / v_th) / NU_MAXWELL)
    p = DSMCParameters(alpha=1.0, alpha0=1.0, mass_ratio=1.7, size_ratio=0.6,
                       gas_particles=1000, tracers=50)
    sim = DSMCSimulation(p, 4, buffer_events=20000)
    chunks = []
    done = sim.advance(tracer_collisions=20000, on_events=lambda e: chunks.append(_copy(e)))
    ev = chunks[0]
    assert done == len(ev) == sim.tracer_collisions == 20000 and len(chunks) == 1
    for t in range(5):
        rows = np.flatnonzero(ev.tracer == t)
        r = np.diff(ev.position[rows], axis=0)
        dt = np.diff(ev.time[rows]) / NU_MAXWELL
        pred = ev.v_post[rows[:-1]] * dt[:, None]
        assert np.allclose(r, pred, rtol=1e-9, atol=1e-10)


def test_free_paths_follow_the_velocity_through_rescaling_and_renormalisation():
    # strong inelasticity, long run: LAMBDA passes 1e100 and tracer units are
    # renormalised; paths must still be straight flights along v_post.
    p = DSMCParameters(alpha=0.2, alpha0=0.5, gas_particles=300, tracers=20)
    sim = DSMCSimulation(p, 9, buffer_events=1 << 16)
    st = sim.state
    sim.advance(gas_collisions=400_000)
    assert st.ic[K.I_RENORM] >= 1
    renorm0 = st.ic[K.I_RENORM]
    chunks = []
    while st.ic[K.I_RENORM] == renorm0:
        sim.advance(tracer_collisions=sim.tracer_collisions + (1 << 16),
                    on_events=lambda e: chunks.append(_copy(e)))
    ev = CollisionEvents.concatenate(chunks)
    pos, vp, tr = ev.position, ev.v_post, ev.tracer
    for t in range(3):
        rows = np.flatnonzero(tr == t)
        r = np.diff(pos[rows], axis=0)
        v = vp[rows[:-1]]
        cos = (r * v).sum(1) / (np.linalg.norm(r, axis=1) * np.linalg.norm(v, axis=1))
        assert np.all(cos > 1 - 1e-9)


def test_same_seed_same_run_bit_for_bit():
    _, (a1, s1) = _short_run(0.7, n_events=50_000, seed=3)
    _, (a2, s2) = _short_run(0.7, n_events=50_000, seed=3)
    _, (a3, _) = _short_run(0.7, n_events=50_000, seed=4)
    assert np.array_equal(a1.dot_products, a2.dot_products)
    assert s1["a2"] == s2["a2"] and s1["gas_collisions"] == s2["gas_collisions"]
    assert not np.array_equal(a1.dot_products, a3.dot_products)


def test_elastic_gas_is_maxwellian_and_matches_elastic_numbers():
    p, (acc, s) = _short_run(1.0, n_gas=4000, n_tr=2000, n_events=1_500_000, seed=5)
    # a2 of a Maxwellian sample: ~0 (sample-ratio bias O(1/N), spread ~ sqrt(8/(3N)))
    assert abs(s["a2"]) < 0.01
    # <omega> = 0.405806 (Eq. (a23); Chapman & Cowling, Sec. 5.5); per-collision SD of
    # (v2/v1) cos theta is ~0.6, collisions correlated weakly -> SE ~ 0.6/sqrt(n)
    se = 0.6 / math.sqrt(acc.n_collisions)
    assert abs(acc.mean_persistence_ratio - 0.405806) < 5 * se
    assert abs(float(theory.mean_persistence_ratio(1, 1, 1, 1)) - 0.405806) < 1e-5
    # kappa = <r^2>/(2<r>^2) = 1.0506 (Sec. VI): SD of r^2/(2<r>^2) ~ 1.6
    assert abs(acc.kappa - 1.0506) < 5 * 1.6 / math.sqrt(acc.n_free_paths) + 0.002
    # <r> = the Maxwell mean free path ell = 1 (tracer = gas particle)
    assert abs(acc.mean_free_path - 1.0) < 0.01
    # counted collision frequency = Maxwellian (1 - a2/16) = 1 in units of nu_M
    n_coll = s["gas_collisions"]
    assert abs(s["collision_frequency"] - (1 - s["a2"] / 16)) < 5 / math.sqrt(n_coll) + 0.002
    assert abs(s["collision_frequency_ratio"] - 1.0) < 0.01
    assert abs(s["temperature_ratio"] - 1.0) < 0.01


def test_hcs_gas_a2_and_collision_frequency():
    alpha = 0.7
    p, (acc, s) = _short_run(alpha, n_gas=10000, n_tr=2000, n_events=400_000, seed=6)
    a2_vne = float(theory.hcs_fourth_cumulant(alpha))
    # van Noije-Ernst first Sonine a2 = -0.0121 at alpha = 0.7, good to ~10% there;
    # finite N shifts a2 by O(10/N)
    assert abs(s["a2"] - a2_vne) < 0.004, (s["a2"], a2_vne)
    # counted frequency carries (1 - a2/16) relative to the Maxwellian nu_M
    assert abs(s["collision_frequency"] - (1 - s["a2"] / 16)) < 0.003
    # stationarity: first and second halves agree (16 samples per half; SD of one
    # sample of T0/T with 2000 tracers ~ sqrt(2/3/2000) = 0.018 -> SE of the difference
    # ~0.0065; of a2 with 10^4 gas particles ~ sqrt(8/3/1e4)/4 ~ 0.004 per half)
    assert abs(s["a2_first_half"] - s["a2_second_half"]) < 0.02
    assert abs(s["temperature_ratio_first_half"] - s["temperature_ratio_second_half"]) < 0.026
    assert abs(s["temperature_ratio"] - float(theory.temperature_ratio(alpha, alpha, 1, 1))) < 0.02


def test_table1_elastic_row_fast():
    """Visible row alpha = alpha0 = 1 of Table I: c2/c1, c3/c2 within 3 combined SE + 0.001."""
    from hcs_tracer.points import dsmc_point
    from theory import TABLE1_COMPLETE_ROWS, TABLE1_SE_RESOLUTION

    row = [r for r in TABLE1_COMPLETE_ROWS if r["alpha"] == 1.0][0]
    out = dsmc_point(1.0, 1.0, 1.0, 1.0, tracer_collisions=2_400_000, replicas=4, seed=2024,
                    workers=1, gas_particles=4000, tracers=4000, max_lag=16,
                    msd_max_collisions=32)
    for k in range(2):
        ours, se = out["ratios"][k], out["ratios_se"][k]
        paper = row["ratios"][k]
        paper_se = max(row["ratios_se"][k], TABLE1_SE_RESOLUTION)
        assert abs(ours - paper) <= 3 * math.hypot(se, paper_se) + 0.001, (k, ours, se, paper)


def test_blocked_variant_runs_and_agrees():
    # the time-stepped variant with a small step gives the same c2/c1 within errors
    _, (a_exact, _) = _short_run(0.8, n_gas=2000, n_tr=1000, n_events=300_000, seed=8)
    _, (a_dt, s_dt) = _short_run(0.8, n_gas=2000, n_tr=1000, n_events=300_000, seed=8, dt=0.05)
    assert s_dt["counted_tracer_collisions"] >= 300_000
    r1 = a_exact.batch_estimate("ratios")
    r2 = a_dt.batch_estimate("ratios")
    assert abs(r1[0][0] - r2[0][0]) < 4 * math.hypot(r1[1][0], r2[1][0]) + 0.002


@pytest.mark.parametrize("bad, name", [
    (dict(alpha=0.0), "alpha"), (dict(alpha=1.5), "alpha"), (dict(alpha0=-0.1), "alpha0"),
    (dict(mass_ratio=0.0), "mass_ratio"), (dict(size_ratio=-2.0), "size_ratio"),
    (dict(gas_particles=10), "gas_particles"), (dict(dt=-1.0), "dt"),
    (dict(alpha=np.array([0.7, 0.8])), "alpha must be a single number"),
    (dict(mass_ratio=float("nan")), "mass_ratio must not be NaN"),
    # beyond the simulated range: a division by zero (no gas collision in a whole run) or a
    # kernel call that never returns (a step of 1e-300 mean free times) before these checks
    (dict(size_ratio=1e18), r"size_ratio \(sigma0/sigma\) must lie in \[0.001, 1000\]"),
    (dict(mass_ratio=1e-300), r"mass_ratio \(m0/m\) must lie in"), (dict(dt=1e-300), "dt"),
])
def test_bad_parameters_name_the_parameter(bad, name):
    kw = dict(alpha=0.8, alpha0=0.8)
    kw.update(bad)
    with pytest.raises(ValueError, match=name):
        DSMCParameters(**kw)


def test_too_few_collisions_for_k():
    p = DSMCParameters(alpha=0.8, alpha0=0.8, gas_particles=200, tracers=100, max_lag=50)
    with pytest.raises(ValueError, match="max_lag"):
        simulate(p, 1, 1000)


def test_time_unit_is_the_mean_free_time():
    # events' time in units of 1/nu_M: a gas-like tracer's mean free time is 1/(1 - a2/16) ~ 1
    p, (acc, s) = _short_run(1.0, n_gas=2000, n_tr=1000, n_events=200_000, seed=12)
    assert abs(acc.mean_free_time - 1.0) < 0.02
    assert NU_MAXWELL == pytest.approx(2 / math.sqrt(math.pi))


def test_elastic_light_tracer_equipartition_and_exact_elastic_values():
    # alpha = alpha0 = 1: Maxwellian gas and tracer at the same temperature (T0/T = 1 exactly),
    # Eq. (omegral) is exact, and nu0/nu = Upsilon = sqrt((1 + m0/m)/(2 m0/m)) exactly
    m0 = 0.5
    p, (acc, s) = _short_run(1.0, mass_ratio=m0, n_gas=2000, n_tr=2000, n_events=600_000, seed=13)
    assert abs(s["temperature_ratio"] - 1.0) < 0.01
    omega = float(theory.mean_persistence_ratio(1.0, 1.0, m0, 1.0))
    assert abs(acc.mean_persistence_ratio - omega) < 5 * 0.6 / math.sqrt(acc.n_collisions)
    ups = math.sqrt((1 + m0) / (2 * m0))
    assert abs(float(theory.upsilon(1.0, 1.0, m0, 1.0)) - ups) < 1e-9
    assert abs(s["collision_frequency_ratio"] - ups) < 0.01


def test_every_tracer_counts_exactly_q_so_free_flights_are_unbiased():
    # Stopping all tracers at a common time would leave each one's running (length-biased)
    # flight out, giving <r> = ell (1 - 1/Q) and <tau> = (1 - 1/Q)/nu: 3 % low at Q = 30.
    # Selecting each sequence by count (a tracer is frozen at its Q-th collision) is exact:
    # elastic, <r> = vbar/nu = ell = 1 and <tau> = 1/nu_M = 1 (units of the module).
    q, n_tr = 30, 2000
    accs, scalars = [], []
    for seed in range(21, 25):
        p, (acc, s) = _short_run(1.0, n_gas=2000, n_tr=n_tr, n_events=q * n_tr + 17, seed=seed)
        assert acc.n_collisions == q * n_tr and acc.n_free_paths == (q - 1) * n_tr
        assert s["counted_tracer_collisions"] == q * n_tr and s["collisions_per_tracer"] == q
        assert s["majorant_violations"] == 0
        accs.append(acc)
        scalars.append(s)
    ens = ReplicaEnsemble(accs, scalars)
    r, r_se = ens.estimate("mean_free_path")
    tau, tau_se = ens.estimate("mean_free_time")
    assert 0 < r_se < 0.004 and 0 < tau_se < 0.004
    assert abs(r - 1.0) < 3 * r_se, (r, r_se)
    assert abs(tau - 1.0) < 3 * tau_se, (tau, tau_se)
    # the exposure-based nu0 (collisions / active tracer time) agrees with 1/<tau>
    nu0, nu0_se = ens.estimate("tracer_collision_frequency")
    assert abs(nu0 * tau - 1.0) < 0.01
    # every counted sequence starts at a collision (equilibration is by count too, frozen
    # tracers resume in thermostat units): elastic detailed balance, <v1> = <v2> exactly;
    # a common-time start puts one time-stationary (slow-biased) v1 per tracer, -0.1 % at Q = 86
    vr, vr_se = ens.estimate("mean_velocity_ratio")
    assert 0 < vr_se < 5e-4 and abs(vr - 1.0) < 3 * vr_se, (vr, vr_se)


def test_frozen_tracers_leave_the_speed_bound_so_the_active_ones_keep_colliding():
    # A frozen tracer keeps its physical velocity while the gas cools, so relative to the
    # rescaled gas it heats up by the rescale factor without end.  If its speed entered the
    # tracer majorant, the acceptance of every tracer candidate would decay exponentially
    # and the last active tracers would (practically) never reach their quota: a stall,
    # first seen at alpha = 0.4.  Here the run gets a bounded gas budget, so a regression
    # fails instead of hanging: 200 tracers x 400 collisions need ~8e5 gas collisions
    # (nu0 = nu), plus the slowest tracer's tail; 3e6 is ample when the bound is right.
    p = DSMCParameters(alpha=0.4, alpha0=0.4, gas_particles=2000, tracers=200, max_lag=8,
                       msd_max_collisions=16)
    sim = DSMCSimulation(p, 3, buffer_events=1 << 12)
    st = sim.state
    sim.advance(gas_collisions=20 * p.gas_particles)
    sim.set_quota(400)
    cand0, pair0 = st.ic[K.I_CAND_TR], st.ic[K.I_TR]
    gas0 = st.gas_collisions
    sim.advance(gas_collisions=gas0 + 3_000_000)
    assert st.active_tracers == 0, (st.active_tracers, st.gas_collisions - gas0)
    assert np.all(st.tracer_count == 400)
    assert st.ic[K.I_RESCALES] > 100  # the gas was rescaled (cooled) many times meanwhile
    # every accepted tracer collision cost a bounded number of candidates (~5 for a
    # Maxwellian-like gas; it grows without limit when frozen tracers inflate the bound)
    per_collision = (st.ic[K.I_CAND_TR] - cand0) / (st.ic[K.I_TR] - pair0)
    assert per_collision < 10, per_collision
    # resuming: every tracer active again, velocities back at the gas temperature scale
    st.set_quota(10)
    assert st.active_tracers == 200
    a2, t_ratio, _ = st.moments(1.0)
    assert 0.5 < t_ratio < 2.0, t_ratio


@pytest.mark.parametrize("alpha, mass_ratio, size_ratio", [(0.8, 1.0, 1.0), (0.5, 6.0, 0.5),
                                                           (0.9, 0.1, 2.0)])
def test_progress_counts_every_collision_and_the_estimate_is_close(alpha, mass_ratio, size_ratio):
    # the bar's units are collisions of any kind, both transients included, those of the
    # gas-alone transient at the weight GAS_ONLY_WORK: the reported sum must equal the run's
    # own counters so weighted, and the up-front estimate must be close enough (25 %) for an
    # ETA that is sane from the start
    from dsmc import expected_collisions
    from dsmc.simulation import GAS_ONLY_WORK

    p = DSMCParameters(alpha, alpha, mass_ratio, size_ratio, gas_particles=2000, tracers=500,
                       max_lag=8, msd_max_collisions=16)
    reported = []
    res = simulate(p, seed=3, tracer_collisions=40_000, progress=reported.append)
    s = res.scalars
    gas_only = math.ceil(p.equilibration * p.gas_particles / 2)
    assert s["equilibration_gas_collisions"] >= gas_only
    done = (s["gas_collisions"] + s["counted_tracer_collisions"]
            + s["equilibration_gas_collisions"] + s["equilibration_tracer_collisions"]
            - (1 - GAS_ONLY_WORK) * gas_only)
    assert sum(reported) == pytest.approx(done, rel=1e-12)
    assert len(reported) > 3 and min(reported) >= 0
    assert expected_collisions(p, 40_000) == pytest.approx(done, rel=0.25)


def test_kernel_arguments_follow_the_kernel_signatures():
    # the builders name every argument; the kernels take them by position: both orders must
    # be the kernels' own, and each name must get its state field
    p = DSMCParameters(alpha=0.8, alpha0=0.7, gas_particles=200, tracers=10)
    st = DSMCSimulation(p, 1).state
    ev = CollisionEvents.empty(8)
    clock = np.zeros(8)
    want = dict(gv=st.gas_velocity, gs=st.gas_speed, tu=st.tracer_velocity, ts=st.tracer_speed,
                tpos=st.tracer_position, tw=st.tracer_clock, fs=st.fs, ic=st.ic, rng=st.rng,
                params=st.params, tact=st.tracer_active, tcnt=st.tracer_count,
                tfrz=st.tracer_frozen_velocity, step=0.25, max_events=5, max_gas=6, emit=True,
                ev_tracer=ev.tracer, ev_time=ev.time, ev_pos=ev.position, ev_vpre=ev.v_pre,
                ev_vpost=ev.v_post, ev_clock=clock)
    for kernel, args in ((K.advance, K.advance_arguments(st, ev, 5, 6, True, clock=clock)),
                         (K.advance_blocked, K.advance_arguments(st, ev, 5, 6, True, 0.25, clock)),
                         (K.rescale, K.rescale_arguments(st))):
        assert list(args) == list(inspect.signature(kernel.py_func).parameters)
        for name, value in args.items():
            assert value is want[name] if isinstance(value, np.ndarray) else value == want[name]
    # the named slots cover their arrays exactly once
    for prefix, n in (("F_", K.N_F), ("I_", K.N_I), ("P_", K.N_P)):
        slots = sorted(v for k, v in vars(K).items() if k.startswith(prefix) and k[2:].isupper())
        assert slots == list(range(n)), prefix


def test_advance_stops_at_the_first_of_its_limits():
    p = DSMCParameters(alpha=0.8, alpha0=0.8, gas_particles=500, tracers=40)
    sim = DSMCSimulation(p, 2, buffer_events=1000)
    n = sim.advance(gas_collisions=3000, gas_only=True)
    assert n == 0 and sim.gas_collisions == 3000 and sim.tracer_collisions == 0
    chunks = []
    n = sim.advance(tracer_collisions=2500, on_events=lambda e: chunks.append(len(e)))
    assert n == 2500 == sim.tracer_collisions and chunks == [1000, 1000, 500]
    g = sim.gas_collisions
    sim.advance(gas_collisions=g + 700)
    assert sim.gas_collisions == g + 700
    sim.set_quota(30)                      # every tracer stops at its 30th collision
    n = sim.advance()
    assert n == 30 * 40 and sim.active_tracers == 0 and np.all(sim.state.tracer_count == 30)
    assert sim.advance() == 0              # nothing left to do
    with pytest.raises(ValueError, match="gas_collisions="):
        sim.advance(gas_only=True, tracer_collisions=10)
    sim.set_quota(0)
    with pytest.raises(ValueError, match="tracer_collisions=, gas_collisions= or a tracer quota"):
        sim.advance()


def test_memory_estimate_is_the_bytes_of_a_replicas_arrays():
    for kw in (dict(), dict(tracers=300, max_lag=30, msd_max_collisions=70, dt=0.2),
               dict(chunk_events=2048, gas_particles=5000, msd_times=(0.1, 1.0, 10.0))):
        p = DSMCParameters(alpha=0.8, alpha0=0.8, **dict(dict(gas_particles=1000, tracers=100),
                                                           **kw))
        sim = DSMCSimulation(p, 1)
        st, buf = sim.state, sim._buffer
        arrays = {}
        for a in (st.gas_velocity, st.gas_speed, st.tracer_velocity, st.tracer_speed,
                  st.tracer_position, st.tracer_clock, st.fs, st.ic, st.rng, st.params,
                  st.tracer_active, st.tracer_count, st.tracer_frozen_velocity, buf.tracer,
                  buf.time, buf.position, buf.v_pre, buf.v_post, sim._clock):
            whole = a.base if isinstance(a.base, np.ndarray) else a   # rows hold views
            arrays[id(whole)] = whole.nbytes
        acc = TracerAccumulator(p.tracers, p.max_lag, p.msd_max_collisions,
                                msd_times=p.msd_times)
        assert memory_estimate(p) == sum(arrays.values()) + acc.memory_bytes, kw


def test_a_point_larger_than_memory_is_refused_naming_what_to_lower(monkeypatch):
    import dsmc.parameters

    monkeypatch.setattr(dsmc.parameters, "physical_memory", lambda: 2 * 10 ** 9)
    with pytest.raises(ValueError, match=r"^gas_particles=100000000 needs an estimated 3\.2 GB "
                                         r"per replica .* 2 GB of memory .*; lower gas_particles$"):
        DSMCParameters(alpha=0.8, alpha0=0.8, gas_particles=10 ** 8, tracers=10)
    with pytest.raises(ValueError, match=r"^tracers=300000 needs an estimated .*; lower tracers, "
                                         r"max_lag or msd_max_collisions$"):
        DSMCParameters(alpha=0.8, alpha0=0.8, tracers=300_000)
    assert memory_estimate(DSMCParameters(alpha=0.8, alpha0=0.8)) < 2 * 10 ** 8   # accepted
