"""Event-driven MD: exact relations of hard spheres, Haff's law, failure modes, determinism.

References the code did not produce: the Carnahan-Starling contact value chi
(collision frequency 4 n sigma^2 chi sqrt(pi T/m) and pressure P/(nT) = 1 +
4 phi chi are exact given chi = g(sigma)); the first-Sonine HCS cooling rate of
theory (van Noije & Ernst a2, docs/theory.md); energy conservation; hand-built configurations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import theory
from edmd import (ClusteringWarning, EDMDParameters, EDMDSimulation, InelasticCollapseError,
                  carnahan_starling_chi, simulate)
from edmd import _cells, _predict, _queue
from edmd import _layout as S

import strict_json


def _elastic(phi, particles, collisions, seed=11):
    n = 6.0 * phi / math.pi
    p = EDMDParameters(alpha=1.0, alpha0=1.0, gas_particles=particles, density=n,
                       tracer_collisions=2 * collisions, equilibration=3.0, max_lag=2,
                       msd_max_collisions=2)
    return simulate(p, seed)


# ---------------------------------------------------------------- elastic gas
@pytest.mark.parametrize("phi", [0.01, 0.1, 0.2])
def test_elastic_collision_frequency_and_pressure_match_carnahan_starling(phi):
    # 2e5 collisions: the relative SE of both estimates is ~0.2-0.3 %, the tolerance 1 %.
    acc, s = _elastic(phi, particles=1000 if phi > 0.05 else 500, collisions=100_000)
    chi = float(carnahan_starling_chi(phi))
    assert s["gas_collision_frequency_ratio"] == pytest.approx(chi, rel=0.01)
    assert s["compressibility_factor"] == pytest.approx(1.0 + 4.0 * phi * chi, rel=0.01)


def test_elastic_energy_is_conserved_and_spheres_never_overlap():
    p = EDMDParameters(alpha=1.0, alpha0=1.0, gas_particles=800, density=0.2, tracer_collisions=10)
    sim = EDMDSimulation(p, seed=5)
    e0 = sim.kinetic_energy()
    for _ in range(10):
        sim.advance(collisions=sim.collisions + 20_000)
        assert sim.check_overlaps(tolerance=1e-9) > -1e-9
    assert sim.collisions == 200_000
    assert abs(sim.kinetic_energy() / e0 - 1.0) < 1e-11
    assert sim.state.counters[S.C_RESCALES] == 0


@pytest.mark.slow
def test_elastic_energy_conserved_over_a_million_collisions():
    p = EDMDParameters(alpha=1.0, alpha0=1.0, gas_particles=2000, density=0.1, tracer_collisions=10)
    sim = EDMDSimulation(p, seed=6)
    e0 = sim.kinetic_energy()
    sim.advance(collisions=1_000_000)
    assert abs(sim.kinetic_energy() / e0 - 1.0) < 1e-11
    sim.check_overlaps(tolerance=1e-9)


def test_momentum_stays_zero_and_positions_unwrap_continuously():
    p = EDMDParameters(alpha=0.7, alpha0=0.7, gas_particles=500, density=0.05, tracer_collisions=10)
    sim = EDMDSimulation(p, seed=2)
    r0 = sim.unwrapped_positions()
    sim.advance(collisions=30_000)  # many rescales at alpha = 0.7
    st = sim.state
    assert st.counters[S.C_RESCALES] > 3
    pmom = (st.mass[:, None] * st.vel).sum(axis=0)
    assert np.linalg.norm(pmom) < 1e-9 * math.sqrt(2 * sim.kinetic_energy() * st.mass.sum())
    pos, img = sim.positions()
    assert np.all((pos >= 0) & (pos < st.L))
    # unwrapped displacement is what the particles really travelled: far more than L for some
    disp = sim.unwrapped_positions() - r0
    assert np.max(np.abs(disp)) > st.L
    sim.check_overlaps()


# ------------------------------------------------------------------- Haff's law
@pytest.mark.parametrize("alpha", [0.9, 0.7])
def test_haff_cooling_rate_per_collision_matches_sonine_theory(alpha):
    p = EDMDParameters(alpha=alpha, alpha0=alpha, gas_particles=1000, density=0.02,
                       tracer_collisions=150_000, equilibration=5.0, max_lag=2, msd_max_collisions=2)
    acc, s = simulate(p, seed=21)
    a2 = float(theory.hcs_fourth_cumulant(alpha))
    # zeta/nu with nu the Maxwellian frequency; a counted frequency carries (1 - a2/16), the mean
    # relative speed of the first-Sonine distribution (docs/theory.md),
    # and the measured rate is per counted collision per particle.
    expected = float(theory.cooling_rate_sonine(alpha)) / (1.0 - a2 / 16.0)
    assert s["cooling_rate"] == pytest.approx(expected, rel=0.02)
    assert s["rescales"] >= 2


def test_haff_law_holds_in_physical_time_across_rescales():
    # T(t) = T(0)/(1 + t/t_zeta)^2  <=>  T^(-1/2) linear in the physical time.
    p = EDMDParameters(alpha=0.8, alpha0=0.8, gas_particles=1000, density=0.02,
                       tracer_collisions=120_000, equilibration=2.0, sample_interval=2.0,
                       max_lag=2, msd_max_collisions=2)
    res = simulate(p, seed=4)
    t = res.series["physical_time"]
    y = res.series["temperature"] ** -0.5
    assert res.scalars["rescales"] >= 3
    coef = np.polyfit(t, y, 1)
    resid = y - np.polyval(coef, t)
    assert np.max(np.abs(resid)) < 0.01 * (y[-1] - y[0])
    # slope = (zeta/nu)(nu_counted/sqrt T)/2, from the measured rate and frequency
    slope = s_slope = 0.5 * res.scalars["cooling_rate"] * res.scalars["gas_collision_frequency_ratio"] \
        * 4 * math.sqrt(math.pi) * p.density * math.sqrt(3 * (p.particles - 1) / (3 * p.particles))
    assert coef[0] == pytest.approx(slope, rel=0.03), s_slope


# ---------------------------------------------------------------- failure modes
def test_box_larger_than_critical_length_is_refused_unless_allowed():
    with pytest.raises(ValueError, match="critical size L_c"):
        EDMDParameters(alpha=0.7, alpha0=0.7, gas_particles=30_000, density=0.05)
    p = EDMDParameters(alpha=0.7, alpha0=0.7, gas_particles=30_000, density=0.05, allow_unstable=True)
    assert p.box_length > p.critical_length
    lc = float(theory.critical_length(0.7)) / (math.sqrt(2) * math.pi * 0.05)
    assert p.critical_length == pytest.approx(lc)


def test_shear_instability_of_a_box_above_critical_size_is_detected():
    # L = 1.41 L_c at alpha = 0.3: the longest transverse velocity mode grows out of the noise
    p = EDMDParameters(alpha=0.3, alpha0=0.3, gas_particles=8000, density=0.1, allow_unstable=True,
                       tracer_collisions=8000 * 30, equilibration=1, sample_interval=2, max_lag=2,
                       msd_max_collisions=2)
    assert p.box_length > 1.4 * p.critical_length
    with pytest.warns(ClusteringWarning, match="inhomogeneous"):
        res = simulate(p, seed=1)
    amp = res.series["shear_amplitude"]
    assert amp[0] < 4.0 < amp[-1] and res.scalars["clustering_warning"] == 1.0


def _three_in_a_line(tc):
    L = 10.0
    p = EDMDParameters(alpha=0.05, alpha0=0.05, gas_particles=3, density=3 / L**3,
                       tracer_collisions=10, tc=tc)
    pos = np.array([[2.0, 5, 5], [3.5, 5, 5], [5.0, 5, 5]])
    vel = np.array([[1.0, 0, 0], [0, 0, 0], [-1.0, 0, 0]])
    return EDMDSimulation(p, 0, positions=pos, velocities=vel)


def test_inelastic_collapse_is_detected_and_the_tc_model_prevents_it():
    # three spheres on a line with alpha < 7 - 4 sqrt 3 collapse (McNamara & Young)
    sim = _three_in_a_line(tc=0.0)
    with pytest.raises(InelasticCollapseError, match="--tc"):
        sim.advance(collisions=50_000, md_time=50.0)
    sim = _three_in_a_line(tc=1e-3)
    sim.advance(collisions=50_000, md_time=50.0)
    assert sim.time == 50.0
    assert sim.state.counters[S.C_ELASTIC_TC] > 0


def test_tracers_do_not_interact_with_each_other():
    L = 12.0
    p = EDMDParameters(alpha=0.8, alpha0=0.8, mass_ratio=2.0, gas_particles=2, tracers=2,
                       tracer_model="real", density=2 / L**3, tracer_collisions=10)
    assert p.tracers == 2 and p.particles == 4
    # two tracers head-on, the gas aside
    pos = np.array([[3.0, 6, 6], [6.0, 6, 6], [6.0, 1.0, 1.0], [1.0, 10.0, 10.0]])
    vel = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0.0, 0.0, 0.01], [0.0, 0.01, 0.0]])
    sim = EDMDSimulation(p, 0, positions=pos, velocities=vel)
    sim.advance(md_time=2.5)
    assert sim.collisions == 0
    np.testing.assert_allclose(sim.unwrapped_positions()[:2, 0], [5.5, 3.5], atol=1e-12)


def test_bad_parameters_name_the_parameter():
    with pytest.raises(ValueError, match="alpha"):
        EDMDParameters(alpha=1.5, alpha0=0.5)
    with pytest.raises(ValueError, match="alpha must be a single number"):
        EDMDParameters(alpha=np.array([0.8, 0.9]), alpha0=0.5)   # a sweep, not a point
    with pytest.raises(ValueError, match=r"size_ratio \(sigma0/sigma\) must be a finite number > 0"):
        EDMDParameters(alpha=0.9, alpha0=0.9, size_ratio=0.0)
    with pytest.raises(ValueError, match="density"):
        EDMDParameters(alpha=0.9, alpha0=0.9, density=-1.0)
    with pytest.raises(ValueError, match="packing fraction 0.471 > 0.3.*use a lower --density$"):
        EDMDParameters(alpha=0.9, alpha0=0.9, density=0.9)   # pi/6 * 0.9
    # 10 tracers of sigma0 = 20 among 100 particles, gas n = 0.01 (L^3 = 90 / n):
    # phi = pi/6 (90 + 10 * 20^3) / 9000
    with pytest.raises(ValueError, match="packing fraction 4.659 > 0.3.* fewer --tracers .a smaller "
                                         "--tracer-fraction. or a smaller --size-ratio .the tracers "
                                         "fill 100 %.*--tracer-model test"):
        EDMDParameters.from_fraction(0.9, 0.9, 1.0, 20.0, tracer_fraction=0.1, particles=100,
                                     tracer_model="real")
    with pytest.raises(ValueError, match="cell_size"):
        EDMDParameters(alpha=0.9, alpha0=0.9, cell_size=0.5)


# ---------------------------------------------------------- tracers, events, seeds
def test_tracer_events_follow_the_contract_and_the_tracer_limit_setup():
    p = EDMDParameters.from_fraction(0.8, 0.7, 2.0, 0.5, particles=1000, tracer_model="real",
                       density=0.02, tracer_fraction=0.05, tracer_collisions=3000, equilibration=2,
                       max_lag=4, msd_max_collisions=8)
    rows = []
    res = simulate(p, seed=8, on_events=lambda ev, tp: rows.append((ev.tracer.copy(),
                                                                    ev.time.copy(), tp.copy())))
    tracer = np.concatenate([r[0] for r in rows])
    time = np.concatenate([r[1] for r in rows])
    tphys = np.concatenate([r[2] for r in rows])
    # selected by count: every tracer emits E + Q rows (E = 10 m0/m = 20 dropped by the
    # accumulator, Q = 3000 // 50 counted), the run went on for the slowest
    assert p.tracer_discard == res.scalars["tracer_discard"] == 20
    assert tracer.size == 50 * (20 + 60) and res.accumulator.n_collisions == 3000
    assert tracer.min() >= 0 and tracer.max() < p.tracers == 50
    assert res.scalars["collisions_per_tracer"] == 60
    assert np.all(np.bincount(tracer, minlength=50) == 80)
    assert res.scalars["tracer_collisions_run"] > 4000
    assert np.all(np.diff(time) >= 0) and np.all(np.diff(tphys) >= 0)
    assert res.scalars["temperature_ratio"] == pytest.approx(
        float(theory.temperature_ratio(0.8, 0.7, 2.0, 0.5)), rel=0.1)


def test_tracer_transient_is_the_dsmc_rule_rounded_up():
    # E = 10 max(1, m0/m) collisions per tracer (a heavy tracer forgets its velocity in
    # ~m0/m collisions: each changes it by a fraction ~ m/(m + m0)); DSMC keeps it as a
    # float, EDMD drops whole rows
    import dsmc

    for m0, e_dsmc, e_edmd in ((0.25, 10.0, 10), (1.0, 10.0, 10), (2.5, 25.0, 25),
                               (1.234, 12.34, 13)):
        p = EDMDParameters(alpha=0.9, alpha0=0.8, mass_ratio=m0)
        assert p.tracer_discard == e_edmd
        d = dsmc.DSMCParameters(alpha=0.9, alpha0=0.8, mass_ratio=m0)
        assert d.tracer_equilibration_per_tracer == pytest.approx(e_dsmc, rel=1e-15)


def test_equal_particles_are_all_tracers():
    p = EDMDParameters.from_fraction(0.8, 0.8, particles=600, density=0.02, tracer_fraction=0.01)
    assert p.all_gas_tracers and p.tracers == 600 and p.gas_particles == 600 == p.particles
    assert p.tracer_model == "real" and EDMDParameters(0.8, 0.8).tracer_model == "real"


def test_same_seed_gives_identical_runs():
    p = EDMDParameters(alpha=0.7, alpha0=0.7, gas_particles=500, density=0.03,
                       tracer_collisions=20_000, equilibration=2, max_lag=4, msd_max_collisions=8)
    a = simulate(p, seed=99)
    b = simulate(p, seed=99)
    c = simulate(p, seed=100)
    ta, tb = a.accumulator.totals(), b.accumulator.totals()
    for k in ta:
        np.testing.assert_array_equal(ta[k], tb[k])
    for k in ("collisions", "events", "physical_time", "compressibility_factor", "a2"):
        assert a.scalars[k] == b.scalars[k]
    assert a.scalars["physical_time"] != c.scalars["physical_time"]


def test_trajectory_frames_at_physical_time_intervals_match_the_simulation(tmp_path):
    from edmd.io import read_frames

    p = EDMDParameters(alpha=0.7, alpha0=0.7, gas_particles=600, density=0.02,
                       tracer_collisions=20_000, equilibration=2, max_lag=4, msd_max_collisions=8)
    path = tmp_path / "t.h5md"
    last = {}

    def keep(chunk, tphys):
        last["t"] = float(chunk.time[-1])

    res = simulate(p, 3, trajectory=path, frame_interval=200.0, frame_clock="physical",
                   on_events=keep)
    tr = read_frames(path)
    assert res.scalars["rescales"] >= 3 and tr.n_frames >= 5
    np.testing.assert_allclose(np.diff(tr.physical_time), 200.0, rtol=1e-9)
    assert np.all(np.diff(tr.time) > 0) and tr.time[-1] <= last["t"]
    assert np.all((tr.positions >= 0) & (tr.positions < p.box_length))
    # consecutive frames: unwrapped displacements are consistent with the velocities' scale
    unwrapped = tr.positions + p.box_length * tr.images
    assert np.max(np.abs(np.diff(unwrapped, axis=0))) < 10 * p.box_length


def test_bucket_heap_orders_events_like_a_sort():
    # the 4-ary heap (keys in the heap array, places in column Q_HPOS) against sorting
    rng = np.random.default_rng(3)
    n = 37
    heap, hkey = np.zeros(n, np.int32), np.zeros(n)
    where = np.full((n, 4), -1, np.int32)
    key = rng.random(n)
    size = 0
    for i in range(n):
        size = _queue.heap_push(heap, hkey, where, S.Q_HPOS, size, i, key[i])
    inside = np.ones(n, bool)
    for _ in range(600):
        i = int(rng.integers(n))
        if inside[i]:
            size = _queue.heap_delete(heap, hkey, where, S.Q_HPOS, size, where[i, S.Q_HPOS])
            inside[i] = False
        else:
            key[i] = rng.random() * 2
            size = _queue.heap_push(heap, hkey, where, S.Q_HPOS, size, i, key[i])
            inside[i] = True
        assert size == inside.sum()
        if size:
            assert hkey[0] == key[inside].min() and key[heap[0]] == hkey[0]
        assert np.all(where[heap[:size], S.Q_HPOS] == np.arange(size))
        np.testing.assert_array_equal(hkey[:size], key[heap[:size]])


def _calendar_queue(n):
    TE = np.full((n, 2), np.inf)
    QI = np.full((n, 4), -1, np.int32)
    sh_id, sh_key = np.zeros(n, np.int32), np.full(n, np.inf)
    qs = np.zeros(S.N_QS, np.int64)
    qs[S.QS_NB] = _queue.cq_ring_slots(n)
    bhead = np.full(qs[S.QS_NB] + 1, -1, np.int32)
    g, counters = np.zeros(S.N_G), np.zeros(S.N_C, np.int64)
    args = (TE, QI, sh_id, sh_key, bhead, qs, g)
    return (TE, args, qs, (lambda t: _queue.cq_build(t, *args, counters)), _queue.cq_top,
            _queue.cq_update)


def test_event_queue_pops_in_time_order_through_updates_and_rescales():
    # Like the event loop: pop the earliest event, give it a later time, move other
    # particles' events (partners), now and then map every time t -> t_r + (t - t_r)/lambda
    # (a rescale) and rebuild.  Heavy-tailed horizons fill the overflow list and leave
    # empty stretches of buckets; some events are parked (inf).  The reference is the
    # minimum of all times (ties: any particle of that time).
    rng = np.random.default_rng(11)
    n = 300
    TE, args, qs, build, top, update = _calendar_queue(n)
    now = 0.0

    def horizon(size):
        return rng.exponential(1.0, size) / rng.uniform(0.02, 1.0, size) ** 2

    TE[:, 0] = now + horizon(n)
    TE[rng.integers(n, size=5), 0] = np.inf
    TE[:20, 0] = TE[20, 0]  # exact ties
    build(now)
    pops = 0
    for step in range(6000):
        i = top(*args)
        finite = TE[:, 0][np.isfinite(TE[:, 0])]
        if i < 0:
            assert finite.size == 0
            break
        assert TE[i, 0] == finite.min() >= now
        assert qs[S.QS_HN] + qs[S.QS_RING] + qs[S.QS_OVER] == finite.size
        now = TE[i, 0]
        pops += 1
        TE[i, 0] = now + (0.0 if step % 97 == 0 else horizon(1)[0])  # sometimes "now" again
        if step % 501 == 0:
            TE[i, 0] = np.inf  # parked
        update(i, *args)
        for j in rng.integers(n, size=int(rng.integers(3))):  # partners re-predicted
            if np.isfinite(TE[j, 0]) or rng.random() < 0.5:
                TE[j, 0] = now + horizon(1)[0]
                update(j, *args)
        if step % 1000 == 999:
            lam = rng.uniform(1.1, 1.5)
            fin = np.isfinite(TE[:, 0])
            TE[fin, 0] = now + (TE[fin, 0] - now) / lam
            build(now)
    assert pops == 6000


def test_calendar_queue_reports_a_nan_time_at_the_top():
    TE, args, qs, build, top, update = _calendar_queue(50)
    TE[:, 0] = np.linspace(1.0, 9.0, 50)
    build(0.0)
    assert top(*args) == 0
    TE[30, 0] = np.nan
    update(30, *args)
    i = top(*args)
    assert i == 30 and np.isnan(TE[i, 0])  # the event loop stops with NONFINITE


def test_fast_event_loop_follows_the_same_trajectory_as_a_plain_reference():
    # Exactness check of the optimised loop: an elastic run against a direct O(N^2)
    # reference integration of the same hard spheres (every pair, no cells, no queue):
    # same collision sequence, positions and velocities to round-off.
    L = 16.0
    p = EDMDParameters(alpha=1.0, alpha0=1.0, gas_particles=40, density=40 / L**3,
                       tracer_collisions=10, cell_size=3.2)
    sim = EDMDSimulation(p, seed=4)
    x, v = sim.unwrapped_positions(), sim.state.vel.copy()
    t = 0.0
    log = []
    shifts = L * np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])
    for _ in range(30):  # reference: earliest pair collision by brute force over all images
        best, bi, bj = np.inf, -1, -1
        for a in range(39):
            u = v[a + 1:] - v[a]
            for shift in shifts:  # every image: a pair may approach through a farther one
                d = x[a + 1:] - x[a]
                d -= L * np.rint(d / L) + shift
                b = np.einsum("ij,ij->i", d, u)
                q = np.einsum("ij,ij->i", d, d) - 1.0
                disc = b * b - np.einsum("ij,ij->i", u, u) * q
                ok = (b < 0) & (disc > 0)
                tau = np.where(ok, q / (-b + np.sqrt(np.where(ok, disc, 0.0))), np.inf)
                k = int(np.argmin(tau))
                if tau[k] < best:
                    best, bi, bj = tau[k], a, a + 1 + k
        x += v * best
        t += best
        d = x[bi] - x[bj]
        d -= L * np.rint(d / L)
        nn = d / np.linalg.norm(d)
        dp = np.dot(v[bi] - v[bj], nn) * nn
        v[bi] -= dp
        v[bj] += dp
        log.append((t, bi, bj))
    rows = []
    # (30 collisions of 40 spheres: round-off grows ~3x per collision, chaos; still < 1e-8 here)
    sim.advance(collisions=30, on_events=lambda ev, tp: rows.append(
        (ev.time.copy(), ev.tracer.copy())))
    times = np.concatenate([r[0] for r in rows])
    who = np.concatenate([r[1] for r in rows])
    assert sim.collisions == 30 and times.size == 60
    np.testing.assert_allclose(times[::2], [e[0] for e in log], rtol=1e-8)
    assert [tuple(sorted(p)) for p in who.reshape(-1, 2)] == [(a, b) for _, a, b in log]
    np.testing.assert_allclose(sim.unwrapped_positions(), x, atol=1e-7)
    np.testing.assert_allclose(sim.state.vel, v, atol=1e-7)


# ------------------------------------------------------------------------- CLI
def test_cli_json_keys_and_bad_input(capsys):
    from hcs_tracer.cli import main

    rc = main(["edmd", "--alpha", "0.8", "--particles", "400", "--density", "0.02",
               "--tracer-collisions", "4000", "--replicas", "2", "--workers", "1",
               "--transient", "1", "--seed", "5", "--json", "--quiet"])
    assert rc == 0
    out = strict_json.loads(capsys.readouterr().out)
    for key in ("method", "alpha", "alpha0", "mass_ratio", "size_ratio", "seed", "replicas",
                "tracer_collisions", "c", "c_se", "ratios", "ratios_se", "msd_per_collision",
                "msd_per_collision_se", "mean_free_path", "mean_square_free_path", "kappa",
                "velocity_ratio", "mean_velocity_ratio", "mean_persistence_ratio",
                "temperature_ratio", "a2", "wall_seconds", "collisions_per_second", "theory",
                "density", "particles", "box_length", "critical_length", "physical_time",
                "events_per_second"):
        assert key in out, key
    assert out["method"] == "edmd" and out["replicas"] == 2 and len(out["ratios"]) >= 4
    assert out["tracer_collisions"] >= 4000
    assert main(["edmd", "--alpha", "1.5", "--quiet"]) == 2
    assert "--alpha" in capsys.readouterr().err
    assert main(["edmd", "--alpha", "0.7", "--particles", "30000", "--density", "0.05",
                 "--quiet"]) == 2
    assert "--allow-unstable" in capsys.readouterr().err
    assert main(["edmd", "--alpha", "0.9", "--trajectory", "x.h5md", "--quiet"]) == 2



def test_cli_reports_inelastic_collapse_in_one_line_naming_the_tc_model(capsys):
    # a dense, nearly perfectly inelastic gas collapses within a fraction of a mean free time
    from hcs_tracer.cli import main

    rc = main(["edmd", "--alpha", "0.05", "--density", "0.3", "--particles", "300",
               "--allow-unstable", "--tracer-collisions", "2e4", "--replicas", "2",
               "--workers", "1", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 1
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "inelastic collapse" in err and "--tc" in err

# ------------------------------------------------- slow: complete rows of Table I
# c_{k+1}/c_k of the paper's DSMC (Table I, m0 = m, sigma0 = sigma, alpha0 = alpha), with the
# uncertainty in the last digit; "(0)" is read as 0.5e-3.
TABLE_I = {0.8: ([0.500, 0.506, 0.510, 0.513], [0, 1, 2, 3]),
           1.0: ([0.413, 0.421, 0.425, 0.428], [0, 1, 2, 5])}


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [0.8, 1.0])
def test_dilute_edmd_reproduces_complete_table_i_rows(alpha):
    from hcs_tracer.points import edmd_point

    p = EDMDParameters(alpha=alpha, alpha0=alpha, gas_particles=4000, density=0.01,
                       tracer_collisions=200_000, max_lag=16, msd_max_collisions=32)
    out = edmd_point(p, replicas=10, seed=7)
    ref, digits = TABLE_I[alpha]
    ref_se = np.maximum(np.array(digits) * 1e-3, 0.5e-3)
    got, se = np.array(out["ratios"][:4]), np.array(out["ratios_se"][:4])
    # n sigma^3 = 0.01 is not the Boltzmann limit: allow 4 combined SE (c2/c1 sits ~0.002 high)
    assert np.all(np.abs(got - ref) < 4 * np.hypot(se, ref_se)), (got, se)


# ------------------------------------------------------- unbiased stopping (by count)
def _flights(rows, n_tracers):
    """Per tracer: free times and free paths of the counted flights (between its counted collisions)."""
    tr = np.concatenate([r[0] for r in rows])
    t = np.concatenate([r[1] for r in rows])
    vp = np.concatenate([r[2] for r in rows])
    o = np.lexsort((t, tr))
    tr, t, vp = tr[o], t[o], vp[o]
    same = tr[1:] == tr[:-1]
    tau = np.diff(t)
    r = np.linalg.norm(vp[:-1], axis=1) * tau
    return tr[1:][same], tau[same], r[same]


def test_counted_flights_satisfy_the_renewal_identities():
    # Elastic equilibrium gas: the mean free time of a tracer's flights is exactly 1/nu (nu its
    # collision frequency), and the mean free path is <|v|>/nu, <|v|> = sqrt(8T/(pi m)).
    # Stopping all tracers at a common time cuts each one's running flight (long ones more
    # likely) and biases both by -1/Q: -5 % here, ~6 SE (the old behaviour gave tau nu = 0.946).
    N, Q = 2000, 20
    p = EDMDParameters(alpha=1.0, alpha0=1.0, gas_particles=N, density=0.01, tracer_collisions=N * Q,
                       equilibration=3.0, max_lag=2, msd_max_collisions=2)
    rows = []
    res = simulate(p, seed=3, on_events=lambda ev, tp: rows.append(
        (ev.tracer.copy(), ev.time.copy(), ev.v_post.copy())))
    who, tau, r = _flights(rows, N)
    s = res.scalars
    E = p.tracer_discard  # rows emitted before the Q counted ones (dropped by the accumulator)
    assert res.accumulator.n_collisions == N * Q == s["collisions_per_tracer"] * N
    assert np.all(np.bincount(who, minlength=N) == E + Q - 1)
    nu = s["tracer_collision_frequency"]
    temperature = float(np.mean(res.series["temperature"][res.series["production_start"]:]))
    mean_speed = math.sqrt(8.0 * temperature / math.pi)
    # SE: tracers as independent units (each has Q - 1 flights); nu from ~Poisson collision counts
    se_nu = 1.0 / math.sqrt(s["collisions"])
    for x, ref in ((tau, 1.0 / nu), (r, mean_speed / nu)):
        per_tracer = np.bincount(who, x, N) / (E + Q - 1)
        se = math.hypot(per_tracer.std() / math.sqrt(N) / per_tracer.mean(), se_nu)
        assert abs(x.mean() / ref - 1.0) < 3 * se, (x.mean() / ref, se)
    # the price of selecting by count: the slowest tracer's Poisson tail, ~ 4 sqrt(Q) / Q
    assert 0 < s["stopping_overhead"] < 8.0 / math.sqrt(Q)



def test_counted_sequences_start_at_a_collision_so_pre_and_post_speeds_balance():
    # Elastic equilibrium: pre- and post-collision velocities have the same distribution
    # (time reversal), so <v1>/<v2> = 1 exactly.  Counting starts at a common time, in
    # mid-flight; a tracer's first pre-collision velocity is then sampled at a random time
    # (slower on average than at a collision) and the velocity remembers it for a few
    # collisions: without dropping E collisions per tracer this gave 0.9917 +- 0.0005 at Q = 10.
    N, Q = 1000, 10
    p = EDMDParameters(alpha=1.0, alpha0=1.0, gas_particles=N, density=0.01, tracer_collisions=N * Q,
                       equilibration=3.0, max_lag=2, msd_max_collisions=2)
    ratios = [simulate(p, seed=s).accumulator.mean_velocity_ratio for s in (1, 2, 3, 4, 5, 6)]
    se = np.std(ratios, ddof=1) / math.sqrt(len(ratios))
    assert abs(np.mean(ratios) - 1.0) < 4 * se, (np.mean(ratios), se)
    assert se < 0.004  # the test can see a 1/Q bias of a few per cent

# ------------------------------------------------- slow: the tracer limit, fraction independence
@pytest.mark.slow
def test_results_do_not_depend_on_a_small_tracer_fraction():
    # Tracers do not interact with each other (tracer limit): their fraction enters only through
    # their effect on the gas, which must be invisible at small fractions.  m0/m = 2,
    # alpha = alpha0 = 0.8, n sigma^3 = 0.01, N = 1000, 4 replicas of Q = 500 counted collisions
    # per tracer.  (At x = 0.2 it is not: the tracers' inelastic collisions add to the gas cooling
    # and T0/T rises by 3 %, c2/c1 by 0.016 -- docs/edmd.md.)
    from hcs_tracer.points import edmd_point

    keys = ("ratios", "msd_per_collision", "temperature_ratio")
    got = {}
    for x in (0.01, 0.05):
        p = EDMDParameters.from_fraction(0.8, 0.8, 2.0, particles=1000, density=0.01,
                           tracer_fraction=x, tracer_model="real",
                           tracer_collisions=500 * round(x * 1000), max_lag=24,
                           msd_max_collisions=48)
        out = edmd_point(p, replicas=4, seed=17, workers=1)
        got[x] = {k: (np.atleast_1d(out[k])[:2], np.atleast_1d(out[k + "_se"])[:2]) for k in keys}
    for k in keys:
        (va, sa), (vb, sb) = got[0.01][k], got[0.05][k]
        assert np.all(np.abs(va - vb) < 3 * np.hypot(sa, sb)), (k, va, vb, sa, sb)



# ------------------------------------------- branch-free kernels: bit-exact equivalents
def _crossing_reference(x, v, cell, w):
    # the branchy exit time of the loop before (same operands, plain Python floats)
    best, code = math.inf, -1
    for a in range(3):
        if v[a] > 0.0:
            tau, face = ((int(cell[a]) + 1) * w - x[a]) / v[a], 2 * a + 1
        elif v[a] < 0.0:
            tau, face = (int(cell[a]) * w - x[a]) / v[a], 2 * a
        else:
            continue
        if tau < 0.0:
            tau = 0.0
        if tau < best:
            best, code = tau, face
    return best, code


def test_branch_free_exit_time_is_bit_identical_to_the_branchy_formula():
    rng = np.random.default_rng(5)
    n, m, w = 400, 7, 1.3
    cells = rng.integers(0, m, size=(n, 3))
    IE = np.zeros((n, S.N_IE), np.int32)
    IE[:, S.E_CELL:S.E_CELL + 3] = cells
    P = np.zeros((n, 8))
    P[:, 0:3] = (cells + rng.random((n, 3))) * w
    P[:, 4:7] = rng.normal(size=(n, 3))
    P[:, 4:7][rng.random((n, 3)) < 0.2] = 0.0      # resting components: no exit on that axis
    P[:20, 4:7] = 0.0                               # at rest: no exit at all
    P[20:40, 0] = cells[20:40, 0] * w - 1e-13       # just past a face, moving out: exit now
    P[20:40, 4] = -1.0
    P[:, S.P_T] = 1.5                               # at the particles' own time: x exact
    t = 1.5
    for i in range(n):
        ref = _crossing_reference([float(P[i, a]) for a in range(3)],
                                  [float(P[i, 4 + a]) for a in range(3)], cells[i], w)
        best, code = _cells.exit_time(i, t, P, IE, w)
        assert (best, code) == ref
    assert _cells.exit_time(0, t, P, IE, w) == (np.inf, -1)
    assert all(_cells.exit_time(i, t, P, IE, w)[0] == 0.0 for i in range(20, 40))


def _pair_reference(xi, vi, ri, xj, vj, rj, shift):
    # the branchy pair test of the loop before, same operations in the same order
    d = [xj[a] + shift[a] - xi[a] for a in range(3)]
    u = [vj[a] - vi[a] for a in range(3)]
    b = d[0] * u[0] + d[1] * u[1] + d[2] * u[2]
    if b < 0.0:
        s = ri + rj
        q = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - s * s
        u2s = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
        disc = b * b - u2s * q
        if disc > 0.0:
            tau = q / (-b + math.sqrt(disc))
            return 0.0 if tau < 0.0 else tau
    return math.inf


def test_branch_free_pair_test_finds_the_same_partner_and_time_bit_for_bit():
    # 3 x 3 x 3 cells: every other particle is in one of the 27 neighbour cells, seen
    # through the image the cell scan picks; the scan must give the reference's earliest
    # partner and time exactly (pairs at contact and slightly overlapping included).
    rng = np.random.default_rng(9)
    n, m, w = 40, 3, 1.4
    L = m * w
    t = 0.2
    x = np.zeros((n, 3))
    x[0] = [0.3, 0.2, 0.1]
    x[1] = x[0] + [1.0 + 1e-12, 0.0, 0.0]               # at contact
    x[2] = x[0] + L / 2
    x[3] = x[2] + [0.0, 0.999999, 0.0]                  # slightly overlapping
    k = 4
    while k < n:  # no other overlaps: tau = 0 ties would make the visiting order matter
        y = rng.random(3) * L
        d = x[:k] - y
        d -= L * np.rint(d / L)
        if np.all((d ** 2).sum(axis=1) > 1.0):
            x[k] = y
            k += 1
    x %= L
    v = rng.normal(size=(n, 3))
    v[1] = v[0] - [0.5, 0.0, 0.0]                        # approaching
    v[3] = v[2] - [0.0, 0.3, 0.0]
    tloc = t - rng.random(n) * 0.05
    P = np.zeros((n, 8))
    P[:, 0:3] = x
    P[:, S.P_T] = t                                      # cells from the positions at t ...
    P[:, 4:7] = v
    P[:, S.P_R] = 0.5
    IE = np.zeros((n, S.N_IE), np.int32)
    head = np.full(m ** 3, -1, np.int32)
    nxt = np.full(n, -1, np.int32)
    prv = np.full(n, -1, np.int32)
    _cells.build_cells(P, w, m, IE, head, nxt, prv)
    P[:, 0:3] = x - v * (t - tloc)[:, None]              # ... stored at the own times
    P[:, S.P_T] = tloc
    kind = np.zeros(n, np.int8)
    cell = IE[:, S.E_CELL:S.E_CELL + 3].astype(int)
    now = [[float(P[k, a]) + float(P[k, 4 + a]) * (t - float(P[k, S.P_T])) for a in range(3)]
           for k in range(n)]
    hits = 0
    for i in range(n):
        best, partner = math.inf, -1
        for j in range(n):
            if j == i:
                continue
            shift = []
            for a in range(3):   # the offset o in (-1, 0, 1) that reaches j's cell, its image
                o = next(o for o in (-1, 0, 1) if (cell[i, a] + o) % m == cell[j, a])
                c = cell[i, a] + o
                shift.append(-L if c < 0 else (L if c >= m else 0.0))
            tau = _pair_reference(now[i], [float(q) for q in v[i]], 0.5, now[j],
                                  [float(q) for q in v[j]], 0.5, shift)
            if tau < best:
                best, partner = tau, j
        tau, p = _predict.scan_block(i, t, P, kind, IE, head, nxt, m, L, -1, 1, -1, 1, -1, 1, np.inf, -1)
        assert p == partner and (tau == best or (p < 0 and math.isinf(tau)))
        hits += p >= 0
    assert hits > 10


def test_queue_prefetch_walk_changes_nothing_but_its_cursor():
    # cq_prefetch_walk is a hint: popping with a walk step before every pop gives the same
    # particles in the same order and the same queue arrays as without it.
    rng = np.random.default_rng(3)
    n = 300
    runs = []
    for walk in (False, True):
        TE, args, qs, build, top, update = _calendar_queue(n)
        r = np.random.default_rng(4)
        TE[:, 0] = r.exponential(1.0, n)
        build(0.0)
        P = np.zeros((n, 8))
        IE = np.zeros((n, S.N_IE), np.int32)
        IE[:, S.E_TYPE] = np.where(rng.random(n) < 0.3, S.COLLISION, S.CROSSING)
        IE[:, S.E_PARTNER] = rng.integers(0, n, n)
        count = np.zeros(n, np.int32)
        QI, bhead = args[1], args[4]
        order = []
        for step in range(3000):
            if walk:
                _queue.cq_prefetch_walk(IE, TE, QI, bhead, qs, P, IE, count, QI)
                assert -1 <= qs[S.QS_PF] < n and qs[S.QS_PFB] > qs[S.QS_BCUR]
            i = top(*args)
            order.append(i)
            TE[i, 0] += r.exponential(1.0)
            update(i, *args)
        runs.append((order, QI.copy(), qs[:S.QS_PF].copy(), args[2].copy(), args[3].copy()))
    (o0, q0, s0, h0, k0), (o1, q1, s1, h1, k1) = runs
    assert o0 == o1
    np.testing.assert_array_equal(q0, q1)
    np.testing.assert_array_equal(s0, s1)
    np.testing.assert_array_equal(h0, h1)
    np.testing.assert_array_equal(k0, k1)


def test_event_times_share_the_cache_line_of_the_event_row():
    p = EDMDParameters(alpha=0.9, alpha0=0.9, gas_particles=200, density=0.01, tracer_collisions=1)
    st = EDMDSimulation(p, seed=2).state
    assert np.shares_memory(st.TE, st.IE) and st.TE.strides[0] == st.IE.strides[0] == 64
    assert st.IE.ctypes.data % 64 == 0
    # the times (bytes 0-15 of a row) do not overlap the integer columns the kernels use
    used = [S.E_TYPE, S.E_PARTNER, S.E_PCOUNT, S.B_PARTNER, S.B_PCOUNT] + \
        list(range(S.E_CELL, S.E_CELL + 4))
    assert min(used) * 4 >= 8 * (max(S.T_EV, S.T_BEST) + 1) and max(used) < S.N_IE
    # after events have run, the time columns and the integer columns still hold what each
    # means: the pending time is not before the clock, the type is a valid code, and the
    # stored cell contains the particle (at its own time), as the positions say
    sim = EDMDSimulation(p, seed=2)
    sim.advance(collisions=2000)
    st = sim.state
    t = st.TE[:, S.T_EV]
    assert np.all(np.isfinite(t)) and np.all(t >= st.g[S.G_T])
    assert set(np.unique(st.IE[:, S.E_TYPE])) <= {S.COLLISION, S.CROSSING}
    centre = (st.IE[:, S.E_CELL:S.E_CELL + 3] + 0.5) * st.w
    assert np.all(np.abs(st.P[:, 0:3] - centre) <= 0.5 * st.w + 1e-9)


@pytest.mark.parametrize("mass_ratio", [1.0, 2.0])
def test_progress_counts_every_collision_and_the_estimate_is_close(mass_ratio):
    # units of the progress bar: collisions of any kind, the transient included
    from edmd import expected_collisions

    p = EDMDParameters.from_fraction(0.8, 0.8, mass_ratio, 1.0, particles=500, density=0.02,
                       tracer_fraction=0.05, tracer_model="real", tracer_collisions=5000, max_lag=4,
                       msd_max_collisions=8)
    reported = []
    sim_result = simulate(p, seed=5, progress=reported.append)
    done = sim_result.scalars["collisions"] + math.ceil(p.equilibration * p.particles / 2)
    assert sum(reported) == pytest.approx(done, abs=p.particles)
    assert min(reported) >= 0
    assert expected_collisions(p) == pytest.approx(sum(reported), rel=0.25)


# ------------------------------------------------------------ named kernel interface
def test_run_events_arguments_are_the_kernels_parameters_by_name():
    # the one place that builds the event loop's arguments: its names are the kernel's
    # parameters in their order, every state array it passes is the state's own (the
    # test-particle arrays in a named tuple, None without test particles)
    import dataclasses
    import inspect

    from edmd import EDMDState
    from edmd._loop import TRACER_ARRAYS, run_events, run_events_arguments

    fields = {f.name for f in dataclasses.fields(EDMDState)}
    assert set(TRACER_ARRAYS) <= fields
    for tracers in (30, 0):
        p = EDMDParameters(alpha=0.8, alpha0=0.7, mass_ratio=2.0, gas_particles=300,
                           tracers=tracers, density=0.02, tracer_collisions=10)
        sim = EDMDSimulation(p, seed=1)
        buf = sim._buffer
        args = run_events_arguments(sim.state, alpha_gg=0.8, alpha_tg=0.7, t_c=0.25,
                                    collapse_dt=1e-7, collapse_count=50, out=buf,
                                    out_tphys=sim._tphys, quota=3, collision_stop=7,
                                    gas_collision_stop=5, t_stop_md=11.0, t_stop_phys=13.0)
        assert list(args) == list(inspect.signature(run_events.py_func).parameters)
        shared = [name for name in args if name in fields]
        assert len(shared) >= 25
        for name in shared:
            value, own = args[name], getattr(sim.state, name)
            assert value is own if isinstance(own, np.ndarray) else value == own, name
        if tracers:
            assert args["tracers"]._fields == TRACER_ARRAYS
            for name in TRACER_ARRAYS:
                assert getattr(args["tracers"], name) is getattr(sim.state, name), name
            assert args["tracers"].TP.shape == (30, 8)
        else:
            assert args["tracers"] is None
        assert args["mass0"] == 2.0
        assert (args["alpha_gg"], args["alpha_tg"], args["t_c"], args["collapse_dt"],
                args["collapse_count"], args["quota"], args["collision_stop"],
                args["gas_collision_stop"], args["t_stop_md"],
                args["t_stop_phys"]) == (0.8, 0.7, 0.25, 1e-7, 50, 3, 7, 5, 11.0, 13.0)
        assert args["out_tracer"] is buf.tracer and args["out_vpost"] is buf.v_post
        assert args["out_tphys"] is sim._tphys and args["n_out_start"] == 0


# ------------------------------------------------------------- test-particle tracers
def _test_particle_run(gas_pos, gas_vel, tr_pos, tr_vel, L, *, alpha=1.0, alpha0=0.7,
                       mass_ratio=2.0, size_ratio=0.5, cell_size=None):
    p = EDMDParameters(alpha=alpha, alpha0=alpha0, mass_ratio=mass_ratio, size_ratio=size_ratio,
                       gas_particles=len(gas_pos), tracers=len(tr_pos), tracer_model="test",
                       density=len(gas_pos) / L**3, tracer_collisions=10, cell_size=cell_size)
    return EDMDSimulation(p, 0, positions=gas_pos, velocities=gas_vel,
                          tracer_positions=tr_pos, tracer_velocities=tr_vel)


def _rows_of(sim, **stop):
    rows = []
    sim.advance(on_events=lambda ev, tp: rows.append(
        (ev.tracer.copy(), ev.time.copy(), ev.position.copy(), ev.v_pre.copy(),
         ev.v_post.copy())), **stop)
    if not rows:
        return [np.zeros(0)] * 5
    return [np.concatenate([r[i] for r in rows]) for i in range(5)]


def test_test_particle_takes_the_binary_rule_and_the_gas_does_not_feel_it():
    # one tracer (m0 = 2, sigma0 = 1/2, alpha0 = 0.7) meets a gas sphere obliquely; the
    # expected contact time, normal and post-collision velocity are worked out here
    L = 12.0
    gas_pos = np.array([[6.0, 6.0, 6.0], [1.0, 1.0, 1.0]])
    gas_vel = np.array([[0.1, -0.2, 0.05], [0.0, 0.0, 0.01]])
    tr_pos = np.array([[3.0, 5.7, 6.2]])
    tr_vel = np.array([[1.0, 0.05, -0.02]])
    sim = _test_particle_run(gas_pos, gas_vel, tr_pos, tr_vel, L)
    tracer, time, position, v_pre, v_post = _rows_of(sim, md_time=6.0)
    s = 0.75                                   # (sigma + sigma0)/2
    d, u = tr_pos[0] - gas_pos[0], tr_vel[0] - gas_vel[0]
    b, q = d @ u, d @ d - s * s
    tc = (-b - math.sqrt(b * b - (u @ u) * q)) / (u @ u)
    n = (d + u * tc) / s
    vpost = tr_vel[0] - (1.0 / 3.0) * (1.0 + 0.7) * (u @ n) * n   # m/(m0+m) = 1/3
    assert tracer.tolist() == [0] and sim.collisions == 1 and sim.gas_collisions == 0
    assert time[0] == pytest.approx(tc, abs=1e-12)
    np.testing.assert_allclose(position[0], tr_pos[0] + tr_vel[0] * tc, atol=1e-12)
    np.testing.assert_array_equal(v_pre[0], tr_vel[0])
    np.testing.assert_allclose(v_post[0], vpost, atol=1e-14)
    np.testing.assert_allclose(sim.state.tracer_vel[0], vpost, atol=1e-14)
    # the gas: velocities untouched bit for bit, positions on their straight lines
    np.testing.assert_array_equal(sim.state.vel, gas_vel)
    np.testing.assert_allclose(sim.unwrapped_positions(), gas_pos + gas_vel * 6.0, atol=1e-12)
    np.testing.assert_allclose(sim.unwrapped_tracer_positions()[0],
                               tr_pos[0] + tr_vel[0] * tc + vpost * (6.0 - tc), atol=1e-12)
    # m/(m0+m)(1+alpha0) = 0.567 < 1: the pair still approaches and the tracer passes
    # through the sphere (overlapping, explained by the collision) without a second one
    assert (u @ n) * (1.0 - 1.7 / 3.0) < 0
    assert sim.tracer_overlaps()[:2] == (0, 0)


def test_a_test_particle_meets_the_next_image_of_the_sphere_it_passed_through():
    # Head-on along x: the tracer (m0 = 2, sigma0 = 1/2, alpha0 = 0.7, speed 1) meets the
    # resting sphere at x = 6 at t1 = 2.25, keeps 1 - 1.7/3 of its speed (the sphere does
    # not recoil), passes through it and, after L = 12 more, meets its periodic image at
    # t2 = t1 + 12/(1 - 1.7/3): the same sphere, unchanged, but another contact.
    L = 12.0
    gas_pos = np.array([[6.0, 6.0, 6.0], [1.0, 1.0, 1.0]])
    gas_vel = np.zeros((2, 3))
    sim = _test_particle_run(gas_pos, gas_vel, np.array([[3.0, 6.0, 6.0]]),
                             np.array([[1.0, 0.0, 0.0]]), L)
    tracer, time, position, v_pre, v_post = _rows_of(sim, md_time=40.0)
    keep = 1.0 - 1.7 / 3.0
    t1 = 2.25
    t2 = t1 + L / keep
    assert tracer.tolist() == [0, 0]
    np.testing.assert_allclose(time, [t1, t2], rtol=1e-12)
    np.testing.assert_allclose(v_post[:, 0], [keep, keep ** 2], rtol=1e-12)
    assert sim.tracer_overlaps()[1] == 0


def test_a_test_particle_squeezed_between_closing_spheres_passes_into_one():
    # Two gas spheres close in head-on along x (speeds +-1/2, contact at t = 4) on a light
    # elastic test particle between them (m0 = m/2, alpha0 = 1: the binary rule turns it
    # back, m/(m+m0)(1+alpha0) = 4/3).  It cannot fit once the gap is below 2 x 0.75, the
    # spheres do not feel it, so it would bounce between them ever faster (an inelastic-
    # collapse-like cascade, InelasticCollapseError); within collapse_dt of its previous
    # collision it passes into the sphere instead, and the gas is as without it.
    L = 20.0
    gas_pos = np.array([[5.0, 10.0, 10.0], [10.0, 10.0, 10.0], [15.0, 3.0, 3.0]])
    gas_vel = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0], [0.0, 0.0, 0.0]])
    sim = _test_particle_run(gas_pos, gas_vel, np.array([[7.5, 10.0, 10.0]]),
                             np.array([[0.01, 0.0, 0.0]]), L, alpha0=1.0, mass_ratio=0.5)
    tracer, time, _, _, _ = _rows_of(sim, md_time=6.0)
    assert sim.state.counters[S.C_T_SQUEEZES] >= 1
    assert np.count_nonzero(time < 4.0) >= 5 and np.all(np.diff(time) > 0)
    assert sim.gas_collisions == 1                        # A and B at t = 4, as without it
    np.testing.assert_allclose(sim.state.vel[:2, 0], [-0.5, 0.5], atol=1e-14)
    assert sim.tracer_overlaps()[1] == 0                  # the overlap it entered is explained


def test_a_gas_collision_that_turns_a_sphere_into_a_tracer_is_seen_at_once():
    # Gas sphere A hits B head-on along y at t = 3 (elastic, equal masses: B leaves at
    # speed 1 along +y); B then meets the slow tracer at y = 10 at t = 7.25/0.999.  The
    # tracer's own next event is a crossing thousands of time units away, so only the
    # re-prediction of the tracers around B after its collision can find the contact.
    L = 15.0
    gas_pos = np.array([[7.5, 1.0, 7.5], [7.5, 5.0, 7.5], [1.0, 13.0, 1.0]])
    gas_vel = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1e-3]])
    tr_pos = np.array([[7.5, 10.0, 7.5]])
    tr_vel = np.array([[0.0, 1e-3, 0.0]])
    sim = _test_particle_run(gas_pos, gas_vel, tr_pos, tr_vel, L, cell_size=4.9)
    assert sim.state.TTE[0, S.T_EV] > 1000.0
    _, time, _, v_pre, v_post = _rows_of(sim, md_time=9.0)
    assert sim.gas_collisions == 1 and time.size == 1
    assert time[0] == pytest.approx(7.25 / 0.999, abs=1e-12)
    # head-on along y: g.n = (1e-3 - 1) (n = -y, from the sphere to the tracer)
    np.testing.assert_allclose(v_post[0], [0.0, 1e-3 + (1.0 / 3.0) * 1.7 * 0.999, 0.0],
                               atol=1e-14)


def test_a_gas_sphere_crossing_into_a_tracers_neighbourhood_is_tested_against_it():
    # B flies along +y from cell 0 of 5; the tracer at rest-ish sits in cell 4, out of
    # reach of B's scans until B enters cell 3 (15 < y): the crossing's re-prediction of
    # the tracers ahead of B must find the contact at y = 22.5 - 0.75
    L = 25.0
    gas_pos = np.array([[12.5, 2.5, 12.5], [2.0, 20.0, 2.0]])
    gas_vel = np.array([[0.0, 1.0, 0.0], [1e-3, 0.0, 0.0]])
    tr_pos = np.array([[12.5, 22.5, 12.5]])
    tr_vel = np.array([[2e-4, 0.0, 0.0]])
    sim = _test_particle_run(gas_pos, gas_vel, tr_pos, tr_vel, L, cell_size=4.9)
    _, time, _, _, _ = _rows_of(sim, md_time=25.0)
    # contact: |(12.5 + 2e-4 t - 12.5, 22.5 - 2.5 - t, 0)| = 0.75
    t = 19.25 - 0.0
    for _ in range(50):   # Newton on f(t) = (2e-4 t)^2 + (20 - t)^2 - 0.75^2
        f = (2e-4 * t) ** 2 + (20.0 - t) ** 2 - 0.5625
        t -= f / (2 * 4e-8 * t - 2 * (20.0 - t))
    assert time.size == 1 and time[0] == pytest.approx(t, abs=1e-10)
    assert sim.state.counters[S.C_T_RETESTS] > 0


def _reference_test_particles(x, v, xt, vt, L, alpha0, m0, r0, n_events):
    """Brute force: every gas pair and every tracer-gas pair over all images, the earliest
    first; elastic equal gas spheres; a tracer collides only from outside (a gas pair at
    round-off overlap collides at once) and not again at the contact it has just left with
    the sphere of its last collision (a later contact with another image is a collision).
    Returns the events."""
    shifts = L * np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1)
                           for k in (-1, 0, 1)])
    ng, nt = len(x), len(xt)
    count = np.zeros(ng, int)
    excl = [(-1, -1)] * nt
    t = 0.0
    log = []

    def earliest(d, u, s, touch):
        b = np.einsum("ij,ij->i", d, u)
        q = np.einsum("ij,ij->i", d, d) - s * s
        disc = b * b - np.einsum("ij,ij->i", u, u) * q
        ok = (b < 0) & (disc > 0) & (q > -touch * s * s)   # touch 0: from outside only
        tau = np.where(ok, q / (-b + np.sqrt(np.where(ok, disc, 0.0))), np.inf)
        return np.maximum(tau, 0.0)

    for _ in range(n_events):
        best, what = np.inf, None
        for a in range(ng - 1):
            for shift in shifts:
                d = x[a + 1:] - x[a]
                d -= L * np.rint(d / L) + shift
                tau = earliest(d, v[a + 1:] - v[a], 1.0, np.inf)
                k = int(np.argmin(tau))
                if tau[k] < best:
                    best, what = tau[k], ("gas", a, a + 1 + k)
        for k in range(nt):
            for shift in shifts:
                d = x - xt[k]
                d -= L * np.rint(d / L) + shift
                tau = earliest(d, v - vt[k], 0.5 + r0, 0.0)
                j0, c0 = excl[k]
                s0 = 0.5 + r0
                if j0 >= 0 and count[j0] == c0 and d[j0] @ d[j0] - s0 * s0 < 1e-6 * s0 * s0:
                    tau[j0] = np.inf
                j = int(np.argmin(tau))
                if tau[j] < best:
                    best, what = tau[j], ("tracer", k, j)
        x += v * best
        xt += vt * best
        t += best
        kind, a, b = what
        if kind == "gas":
            d = x[a] - x[b]
            d -= L * np.rint(d / L)
            n = d / np.linalg.norm(d)
            dv = np.dot(v[a] - v[b], n) * n
            v[a] -= dv
            v[b] += dv
            count[a] += 1
            count[b] += 1
            log.append((t, "gas", a, b, None))
        else:
            d = xt[a] - x[b]
            d -= L * np.rint(d / L)
            n = d / np.linalg.norm(d)
            vt[a] = vt[a] - (1.0 / (1.0 + m0)) * (1.0 + alpha0) * np.dot(vt[a] - v[b], n) * n
            excl[a] = (b, count[b])
            log.append((t, "tracer", a, b, vt[a].copy()))
    return log, x, v, xt, vt


def test_test_particles_follow_a_brute_force_reference():
    # 30 elastic gas spheres and 25 test particles (m0 = 2 m, sigma0 = sigma/2, alpha0 = 0.6)
    # against the O(N^2) reference above: same sequence of tracer collisions (times, tracers,
    # post-collision velocities), gas-gas collisions and final state, to round-off.  Most
    # tracer collisions leave the pair approaching (the sphere does not recoil), so the
    # tracers pass through spheres and the exclusion rule is exercised.
    L = 12.0
    p = EDMDParameters(alpha=1.0, alpha0=1.0, gas_particles=30, density=30 / L**3,
                       tracer_collisions=10, cell_size=3.0)
    gas = EDMDSimulation(p, seed=8)
    x, v = gas.unwrapped_positions(), gas.state.vel.copy()
    rng = np.random.default_rng(2)
    xt = []
    while len(xt) < 25:
        y = rng.random(3) * L
        d = x - y
        d -= L * np.rint(d / L)
        if np.all(np.einsum("ij,ij->i", d, d) > 0.75 ** 2):
            xt.append(y)
    xt = np.array(xt)
    vt = rng.normal(size=(25, 3)) / math.sqrt(2.0)
    sim = _test_particle_run(x, v, xt, vt, L, alpha0=0.6, cell_size=3.0)
    assert_follows_the_reference(sim, x, v, xt, vt, L, min_tracer_collisions=15)


def assert_follows_the_reference(sim, x, v, xt, vt, L, *, min_tracer_collisions, n_events=45):
    """``sim`` (elastic gas, test particles with alpha0 = 0.6, m0 = 2, radius 1/4, started at
    x, v, xt, vt) against :func:`_reference_test_particles` over ``n_events`` collisions."""
    log, x1, v1, xt1, vt1 = _reference_test_particles(x.copy(), v.copy(), xt.copy(), vt.copy(),
                                                      L, 0.6, 2.0, 0.25, n_events)
    tracer, time, _, _, v_post = _rows_of(sim, collisions=n_events)
    ref = [e for e in log if e[1] == "tracer"]
    assert sim.collisions == n_events and len(ref) == time.size >= min_tracer_collisions
    assert sim.gas_collisions == sum(e[1] == "gas" for e in log) >= 10
    np.testing.assert_allclose(time, [e[0] for e in ref], rtol=1e-9)
    assert tracer.tolist() == [e[2] for e in ref]
    np.testing.assert_allclose(v_post, [e[4] for e in ref], atol=1e-8)
    sim.advance(md_time=log[-1][0])  # both at the time of the last collision
    np.testing.assert_allclose(sim.unwrapped_positions(), x1, atol=1e-8)
    np.testing.assert_allclose(sim.unwrapped_tracer_positions(), xt1, atol=1e-8)
    np.testing.assert_allclose(sim.state.vel, v1, atol=1e-8)
    np.testing.assert_allclose(sim.state.tracer_vel, vt1, atol=1e-8)
    overlapping, unexplained = sim.tracer_overlaps()[:2]
    assert unexplained == 0


def _gas_state(sim):
    st = sim.state
    c, g = st.counters, st.g
    return {"P": st.P, "img": st.img, "IE": st.IE, "count": st.count, "t_last": st.t_last,
            "fast": st.fast, "QI": st.QI, "sh_id": st.sh_id, "sh_key": st.sh_key,
            "counters": c[[S.C_COLL_GG, S.C_CROSS, S.C_STALE, S.C_RESCALES, S.C_FULL_SCANS]],
            "g": g[[S.G_E_GAS, S.G_LAMBDA, S.G_TM0, S.G_TP0, S.G_VIRIAL, S.G_INT_E_GAS,
                    S.G_INT_SQRT_E, S.G_Q_T0, S.G_Q_INV]]}


@pytest.mark.parametrize("gas_collisions", [60_000, pytest.param(1_000_000, marks=pytest.mark.slow)])
def test_the_gas_runs_bit_for_bit_the_same_with_and_without_test_particles(gas_collisions):
    # The gas never reads a test particle and the tracers draw from their own random stream,
    # so the gas's whole state -- positions, velocities, events, queue, counters, rescales
    # (alpha = 0.7: many) -- is identical, bit for bit, with 0 and with 3 N_gas tracers.
    n = 1000 if gas_collisions < 10**6 else 4000
    states = []
    for tracers in (0, 3 * n):
        p = EDMDParameters(alpha=0.7, alpha0=0.6, mass_ratio=2.0, size_ratio=0.5,
                           gas_particles=n, tracers=tracers, tracer_model="test", density=0.02,
                           tracer_collisions=10)
        sim = EDMDSimulation(p, seed=3)
        while sim.gas_collisions < gas_collisions:   # in pieces, as simulate() runs
            sim.advance(gas_collisions=min(gas_collisions, sim.gas_collisions + 7919))
        states.append(_gas_state(sim))
        if tracers:
            assert sim.collisions - sim.gas_collisions > gas_collisions  # they did collide
            sim.check_overlaps()
    assert states[0]["counters"][3] >= 5   # rescales
    for key in states[0]:
        np.testing.assert_array_equal(states[0][key], states[1][key], err_msg=key)


def test_elastic_test_particles_come_to_the_gas_temperature_without_changing_it():
    # Elastic gas and tracers (m0 = 2 m, sigma0 = sigma/2): the binary rule satisfies
    # detailed balance, so a test particle's velocities are Maxwellian at the gas
    # temperature, T0/T = 1 exactly, started from T0 = 3 T here; the gas energy is conserved
    # (the gas does not feel the tracers) and no tracer is inside a sphere unexplained.
    p = EDMDParameters(alpha=1.0, alpha0=1.0, mass_ratio=2.0, size_ratio=0.5,
                       gas_particles=500, tracers=2000, density=0.02, tracer_collisions=10)
    start = EDMDSimulation(p, seed=4)
    sim = EDMDSimulation(p, seed=4, tracer_positions=start.tracer_positions()[0],
                         tracer_velocities=start.state.tracer_vel * math.sqrt(3.0))
    e_gas = sim.kinetic_energy()
    assert p.tracer_model == "test" and e_gas == start.kinetic_energy()
    ratios = []
    for step in range(31):
        sim.advance(gas_collisions=sim.gas_collisions + (100 if step == 0 else 2500))
        # T0/T of the snapshot: the gas's T from its (conserved) energy, dof 3 (N - 1)
        t0 = 2.0 * sim.tracer_kinetic_energy() / (3 * p.tracers)
        t_gas = 2.0 * e_gas / (3 * (p.gas_particles - 1))
        ratios.append(t0 / t_gas)
        if step % 10 == 9:
            sim.check_overlaps()
    assert ratios[0] > 2.5                         # still hot after 0.2 collisions per tracer
    late = np.array(ratios[11:])                   # 20 snapshots, ~6 collisions per tracer apart
    se = math.sqrt(2.0 / (3 * p.tracers)) / math.sqrt(late.size)   # chi^2 of 3 N_t dof
    assert abs(late.mean() - 1.0) < 4 * se, (late.mean(), se)
    assert abs(sim.kinetic_energy() / e_gas - 1.0) < 1e-11
    assert sim.state.counters[S.C_RESCALES] == 0


def test_failure_modes_with_test_particles():
    # L > L_c is refused for either model; a collapsing gas is caught with test particles
    # present (three gas spheres in a line, alpha < 7 - 4 sqrt 3, McNamara and Young); a
    # tracer that would start inside a gas sphere is refused
    for model in ("test", "real"):
        with pytest.raises(ValueError, match="critical size L_c"):
            EDMDParameters(alpha=0.7, alpha0=0.7, mass_ratio=2.0, gas_particles=30_000,
                           density=0.05, tracer_model=model)
    L = 10.0
    p = EDMDParameters(alpha=0.05, alpha0=0.05, mass_ratio=2.0, gas_particles=3,
                       tracers=1, density=3 / L**3, tracer_collisions=10)
    gas = np.array([[2.0, 5, 5], [3.5, 5, 5], [5.0, 5, 5]])
    vel = np.array([[1.0, 0, 0], [0, 0, 0], [-1.0, 0, 0]])
    sim = EDMDSimulation(p, 0, positions=gas, velocities=vel,
                         tracer_positions=[[8.0, 8.0, 8.0]], tracer_velocities=[[0.1, 0, 0]])
    with pytest.raises(InelasticCollapseError, match="--tc"):
        sim.advance(collisions=50_000, md_time=50.0)
    with pytest.raises(ValueError, match="tracer_positions: test particle 0 starts inside"):
        EDMDSimulation(p, 0, positions=gas, velocities=vel,
                       tracer_positions=[[3.6, 5.0, 5.0]], tracer_velocities=[[0.1, 0, 0]])


def test_tracer_models_parameters_and_their_bad_input():
    distinct = dict(alpha=0.8, alpha0=0.8, mass_ratio=2.0, density=0.01)
    p = EDMDParameters(**distinct, gas_particles=1000)
    assert (p.tracer_model, p.tracers, p.particles, p.test_particles) == ("test", 1000, 1000, 1000)
    assert p.to_dict()["tracer_model"] == "test" and p.tracer_fraction == 1.0
    r = EDMDParameters(**distinct, gas_particles=990, tracer_model="real")
    assert (r.tracers, r.particles, r.box_tracers, r.test_particles) == (10, 1000, 10, 0)
    # --tracer-fraction: of the box for real tracers, per gas sphere for test particles
    assert EDMDParameters.from_fraction(0.8, 0.8, 2.0, particles=1000, tracer_fraction=0.05,
                                        tracer_model="real").tracers == 50
    t = EDMDParameters.from_fraction(0.8, 0.8, 2.0, particles=1000, tracer_fraction=2.5)
    assert (t.tracers, t.gas_particles, t.tracer_model) == (2500, 1000, "test")
    # the equal tracer: every gas particle by default, test particles on request
    e = EDMDParameters(alpha=0.8, alpha0=0.8, gas_particles=600, tracers=50, tracer_model="test")
    assert (e.tracers, e.test_particles, e.all_gas_tracers) == (50, 50, False)
    with pytest.raises(ValueError, match="tracer_model must be 'test' or 'real', got 'virtual'"):
        EDMDParameters(**distinct, tracer_model="virtual")
    with pytest.raises(ValueError, match="tracers=50: with the equal tracer and "
                                         "tracer_model='real' every gas particle is a tracer"):
        EDMDParameters(alpha=0.8, alpha0=0.8, gas_particles=600, tracers=50)
    with pytest.raises(ValueError, match="tracer_fraction must be in .0, 1., got 1.5"):
        EDMDParameters.from_fraction(0.8, 0.8, 2.0, particles=100, tracer_fraction=1.5,
                                     tracer_model="real")
    with pytest.raises(ValueError, match="tracer_fraction must be > 0"):
        EDMDParameters.from_fraction(0.8, 0.8, 2.0, particles=100, tracer_fraction=-1.0)
    # real tracers that would fill the box; test particles of that size take no volume
    big = dict(alpha=0.9, alpha0=0.9, size_ratio=8.0, gas_particles=900, tracers=100,
               density=0.01)
    # phi = pi/6 (900 + 100 * 8^3) / (900 / 0.01) = 0.3031; tracers 51200/52100 = 98 %
    with pytest.raises(ValueError, match="packing fraction 0.303 > 0.3.*the tracers fill 98 %"):
        EDMDParameters(**big, tracer_model="real")
    assert EDMDParameters(**big).packing_fraction == pytest.approx(math.pi / 6 * 0.01)
    # a tracer count beyond the machine's memory: the estimate, and what to lower
    from analysis.machine import physical_memory
    from edmd import memory_estimate

    with pytest.raises(ValueError, match=r"^tracers=1000000000: one replica needs about "
                                         r"[0-9.]+ GiB \(memory_estimate; [0-9]+ bytes per "
                                         r"tracer\), more than this machine's .*use fewer tracers"):
        EDMDParameters(**distinct, tracers=10**9)
    assert memory_estimate(p) < physical_memory()


def test_cli_tracer_model_options_and_their_bad_input(capsys, tmp_path):
    from hcs_tracer.cli import main

    common = ["edmd", "--alpha", "0.8", "--mass-ratio", "2", "--particles", "300", "--density",
              "0.02", "--tracer-collisions", "3000", "--replicas", "1", "--workers", "1",
              "--transient", "1", "--seed", "5", "--json", "--quiet", "--max-lag", "4"]
    assert main(common + ["--tracers", "150", "--output", str(tmp_path / "run.h5")]) == 0
    out = strict_json.loads(capsys.readouterr().out)
    assert out["tracer_model"] == out["parameters"]["tracer_model"] == "test"
    assert (out["tracers"], out["gas_particles"], out["particles"]) == (150, 300, 300)
    assert out["tracer_fraction"] == 0.5                       # per gas sphere
    assert out["parameters"]["equilibration"] == 1.0 and out["tracer_collisions"] == 3000
    import h5py

    with h5py.File(tmp_path / "run.h5") as f:                 # the run file records the model
        assert '"tracer_model": "test"' in f.attrs["parameters"]
    assert main(common + ["--tracer-fraction", "0.1", "--tracer-model", "real"]) == 0
    out = strict_json.loads(capsys.readouterr().out)
    assert (out["tracer_model"], out["tracers"], out["gas_particles"]) == ("real", 30, 270)
    bad = (["--tracer-model", "virtual"], "--tracer-model"),
    bad += ((["--tracers", "1000000000"], "--tracers=1000000000: one replica needs about"),
            (["--tracer-fraction", "1e6"], "--tracer-fraction=1e+06 gives tracers=300000000"),
            (["--tracers", "0"], "--tracers must be >= 1"),
            (["--tracers", "3", "--tracer-fraction", "0.1"], "--tracer-fraction"),
            (["--tracer-model", "real", "--tracer-fraction", "0.3", "--size-ratio", "6"],
             "packing fraction"),
            (["--tracer-model", "real", "--tracer-fraction", "1.5"], "--tracer-fraction must be"))
    for extra, message in bad:
        try:
            rc = main(common + extra)
        except SystemExit as exc:   # argparse's own errors (choices, exclusive options)
            rc = exc.code
        assert rc == 2, extra
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err, err


def _point_values(params, replicas, seed, keys):
    """{key: (value, SE)} of an EDMD point; ``ratios`` gives c2/c1 ... c5/c4."""
    from hcs_tracer.points import edmd_point

    out = edmd_point(params, replicas=replicas, seed=seed, workers=2)
    values = {}
    for key in keys:
        v, se = np.atleast_1d(out[key]), np.atleast_1d(out[key + "_se"])
        if key == "ratios":
            for k in range(4):
                values[f"c{k + 2}/c{k + 1}"] = (float(v[k]), float(se[k]))
        else:
            values[key] = (float(v[0]), float(se[0]))
    return values


_TRACER_KEYS = ("ratios", "msd_per_collision", "temperature_ratio", "mean_persistence_ratio")


@pytest.mark.slow
def test_test_particles_agree_with_real_tracers_extrapolated_to_no_tracers():
    # m0/m = 2, sigma0/sigma = 1/2, alpha = alpha0 = 0.8, n sigma^3 = 0.01: real tracer
    # spheres at x = 0.01 and 0.05 of 4000 spheres, extrapolated linearly to x = 0
    # (v(0) = 1.25 v(0.01) - 0.25 v(0.05): a finite x heats the tracers through the gas),
    # against 4000 test particles in 4000 gas spheres; every value within 3 combined SE.
    # About 5 CPU minutes.
    common = dict(alpha=0.8, alpha0=0.8, mass_ratio=2.0, size_ratio=0.5, density=0.01,
                  max_lag=16, msd_max_collisions=32)
    real = {}
    for x in (0.01, 0.05):
        p = EDMDParameters.from_fraction(particles=4000, tracer_fraction=x, tracer_model="real",
                                         tracer_collisions=int(round(x * 4000)) * 600, **common)
        real[x] = _point_values(p, 4, 29, _TRACER_KEYS)
    test = _point_values(EDMDParameters(gas_particles=4000, tracers=4000,
                                        tracer_collisions=4000 * 150, **common), 4, 31,
                         _TRACER_KEYS)
    z = {}
    for key, (v, se) in test.items():
        (a, sa), (b, sb) = real[0.01][key], real[0.05][key]
        v0, s0 = 1.25 * a - 0.25 * b, math.hypot(1.25 * sa, 0.25 * sb)
        z[key] = (v - v0) / math.hypot(se, s0)
        print(f"{key}: test {v:.5f}({se:.5f}) real x->0 {v0:.5f}({s0:.5f}) z = {z[key]:+.2f}")
    assert all(abs(x) < 3 for x in z.values()), z


@pytest.mark.slow
def test_equal_test_particles_agree_with_every_gas_particle_as_a_tracer():
    # m0 = m, sigma0 = sigma, alpha0 = alpha = 0.8, N_gas = 2000: 2000 test particles against
    # the gas particles themselves as tracers; within 3 combined SE, and T0/T = 1 (the same
    # particles) within 3 SE.  At n sigma^3 = 0.0025: at 0.01 the two differ by O(n) in T0/T
    # (0.9962(8), -4.6 SE) and in the collision frequency (+0.8 %), half that or less at
    # 0.0025 (0.9986(13), +0.3 %), since a test particle passes through the gas sphere it hits
    # where a real one is pushed away.  About 5 CPU minutes.
    common = dict(alpha=0.8, alpha0=0.8, gas_particles=2000, density=0.0025, max_lag=16,
                  msd_max_collisions=32)
    keys = ("ratios", "msd_per_collision", "mean_persistence_ratio")
    gas = _point_values(EDMDParameters(tracer_collisions=2000 * 60, **common), 8, 37, keys)
    test = _point_values(EDMDParameters(tracer_model="test", tracers=2000,
                                        tracer_collisions=2000 * 60, **common), 8, 41,
                         keys + ("temperature_ratio",))
    z = {key: (test[key][0] - v) / math.hypot(test[key][1], se) for key, (v, se) in gas.items()}
    z["T0/T"] = (test["temperature_ratio"][0] - 1.0) / test["temperature_ratio"][1]
    for key in gas:
        print(f"{key}: test {test[key][0]:.5f}({test[key][1]:.5f}) gas {gas[key][0]:.5f}"
              f"({gas[key][1]:.5f}) z = {z[key]:+.2f}")
    print(f"T0/T: test {test['temperature_ratio']} z = {z['T0/T']:+.2f}")
    assert all(abs(x) < 3 for x in z.values()), z


def test_memory_estimate_is_the_replicas_allocations():
    # memory_estimate is the peak of a replica: the placement's uniforms for a gas alone, the
    # state, event buffer and accumulator with many test particles (then equal to what is held,
    # within 2 %); it bounds, and is close to, the peak Python's allocator saw (tracemalloc)
    import tracemalloc

    from analysis import TracerAccumulator
    from edmd import memory_estimate

    cases = [dict(alpha=0.8, alpha0=0.8, gas_particles=2000),
             dict(alpha=0.8, alpha0=0.7, mass_ratio=2.0, gas_particles=1980, tracers=20,
                  tracer_model="real"),
             dict(alpha=0.8, alpha0=0.7, mass_ratio=2.0, gas_particles=1000, tracers=6000)]
    for kw in cases:
        p = EDMDParameters(density=0.01, tracer_collisions=10, **kw)
        EDMDSimulation(p, seed=1)   # once untraced: Numba compiles or loads its kernels here
        tracemalloc.start()
        sim = EDMDSimulation(p, seed=1)
        acc = TracerAccumulator(p.tracers, max_lag=p.max_lag,
                                msd_max_collisions=p.msd_max_collisions, discard=p.tracer_discard)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        held = (sim.state.nbytes + sum(a.nbytes for a in vars(sim._buffer).values())
                + sim._tphys.nbytes + acc.memory_bytes)
        estimate = memory_estimate(p)
        if p.test_particles > p.gas_particles:
            assert estimate == pytest.approx(held, rel=0.02), kw
        assert held <= estimate and peak <= estimate < 1.25 * peak, (kw, held, peak, estimate)


def test_point_parameters_size_a_test_particle_point():
    # the box at 0.6 L_c (N_gas = n (0.6 L_c)^3, capped), K from Omega (Omega^K <= 1e-4), the
    # budget shared by the replicas, test particles per gas sphere
    from edmd import default_max_lag, point_parameters

    lc = float(theory.critical_length(0.8)) / (math.sqrt(2) * math.pi * 0.01)
    p = point_parameters(0.8, 0.8, 2.0, 0.5, density=0.01, tracer_collisions=10**6, replicas=4,
                         tracers_per_gas=2.0, max_gas_particles=10**6)
    assert p.gas_particles == int(0.01 * (0.6 * lc) ** 3) and p.tracers == round(2.0 * p.gas_particles)
    assert p.tracer_model == "test" and p.tracer_collisions == 250_000
    assert p.max_lag == default_max_lag(0.8, 0.8, 2.0, 0.5) and p.msd_max_collisions == 2 * p.max_lag
    q = point_parameters(0.8, 0.8, 2.0, 0.5, density=0.01, tracer_collisions=10**5,
                         max_gas_particles=3000, tracer_model="real", tracers=30)
    assert (q.gas_particles, q.tracers, q.tracer_model) == (3000, 30, "real")
    with pytest.raises(ValueError, match="shear-instability length"):
        point_parameters(0.3, 0.3, density=0.2, tracer_collisions=10, min_gas_particles=10**6,
                         max_gas_particles=10**6)


def test_too_dilute_a_gas_is_refused_before_any_work():
    # n sigma^3 = 1e-300 never returned (box 1e100 sigma); the bound is 1e-4
    with pytest.raises(ValueError, match=r"density=1e-05 \(n sigma\^3\) is below 0.0001: the mean "
                                         r"free path \(2.25e\+04 sigma\)"):
        EDMDParameters(alpha=0.9, alpha0=0.9, density=1e-5)
    assert EDMDParameters(alpha=0.9, alpha0=0.9, density=1e-4).density == 1e-4
