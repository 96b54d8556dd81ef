"""analysis: streaming accumulator against brute force, exact walks and malformed input."""

from __future__ import annotations

import json
import pickle

import h5py
import numpy as np
import pytest

from analysis import CollisionEvents, ReplicaEnsemble, TracerAccumulator, default_bins
from analysis.synthetic import persistent_walk, smoluchowski_walk


# --------------------------------------------------------------------------- helpers
def random_events(rng, n_tracers, n_per_tracer):
    """Irregular histories (Gaussian steps, random times), rows of tracers interleaved."""
    rows = []
    for t in range(n_tracers):
        n = int(n_per_tracer[t])
        pos = rng.uniform(-5, 5, 3) + np.cumsum(rng.normal(size=(n, 3)), axis=0)
        time = rng.uniform(0, 1) + np.cumsum(rng.exponential(1.0, n))
        rows.append((np.full(n, t), time, pos, rng.normal(size=(n, 3)), rng.normal(size=(n, 3))))
    ev = CollisionEvents(*(np.concatenate([r[i] for r in rows]) for i in range(5)))
    # random interleaving that keeps each tracer's rows in time order: give every row a
    # random key, sorted within the tracer, and merge all rows by key
    key = rng.uniform(size=len(ev))
    for t in range(n_tracers):
        idx = np.flatnonzero(ev.tracer == t)
        key[idx] = np.sort(key[idx])
    order = np.argsort(key, kind="stable")
    return CollisionEvents(ev.tracer[order], ev.time[order], ev.position[order],
                           ev.v_pre[order], ev.v_post[order])


def split(ev, cuts):
    edges = [0, *cuts, len(ev)]
    return [CollisionEvents(ev.tracer[a:b], ev.time[a:b], ev.position[a:b], ev.v_pre[a:b],
                            ev.v_post[a:b]) for a, b in zip(edges[:-1], edges[1:])]


def brute_force(ev, n_tracers, K, grid, E, path_edges):
    """Plain numpy, per tracer, straight from the definitions (docs/analysis.md, conventions)."""
    lag = np.zeros(K)
    pairs = np.zeros(K)
    win = np.zeros(len(grid))
    wcount = np.zeros(len(grid))
    r_sum = r2_sum = tau_sum = 0.0
    n_paths = n_coll = 0
    cos_s = om_s = v12_s = v1_s = v2_s = 0.0
    all_r = []
    for t in range(n_tracers):
        m = ev.tracer == t
        P, T = ev.position[m][E:], ev.time[m][E:]
        a, b = ev.v_pre[m][E:], ev.v_post[m][E:]
        n_coll += len(P)
        v1, v2 = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
        cos = np.sum(a * b, axis=1) / (v1 * v2)
        cos_s += cos.sum()
        om_s += np.sum(v2 / v1 * cos)
        v12_s += np.sum(v1 / v2)
        v1_s += v1.sum()
        v2_s += v2.sum()
        if len(P) < 2:
            continue
        r = np.diff(P, axis=0)
        n_paths += len(r)
        rn = np.linalg.norm(r, axis=1)
        all_r.append(rn)
        r_sum += rn.sum()
        r2_sum += np.sum(rn ** 2)
        tau_sum += np.sum(np.diff(T))
        for k in range(1, min(K, len(r)) + 1):
            lag[k - 1] += np.sum(r[:len(r) - k + 1] * r[k - 1:])
            pairs[k - 1] += len(r) - k + 1
        for g, N in enumerate(grid):
            if N < len(P):
                win[g] += np.sum((P[N:] - P[:-N]) ** 2)
                wcount[g] += len(P) - N
    dots = lag / pairs
    c = 2 * dots / dots[0]
    c[0] = 1.0
    hist, _ = np.histogram(np.concatenate(all_r), bins=path_edges)
    return dict(dots=dots, pairs=pairs, c=c, msd_window=win / wcount / (grid * dots[0]),
                r=r_sum / n_paths, r2=r2_sum / n_paths, tau=tau_sum / n_paths,
                n_paths=n_paths, n_coll=n_coll, cos=cos_s / n_coll, omega=om_s / n_coll,
                v12=v12_s / n_coll, v1v2=v1_s / v2_s, hist=hist)


OPTS = dict(max_lag=12, msd_max_collisions=20, msd_grid=np.array([1, 2, 3, 5, 8, 13, 20]),
            discard=3, free_path_bins=np.linspace(0, 6, 25))


@pytest.fixture(scope="module")
def small():
    rng = np.random.default_rng(20261214)
    nt = 9
    counts = rng.integers(40, 90, nt)
    counts[2] = 2   # fewer rows than the discard: contributes nothing
    counts[5] = 4   # one counted collision: velocity statistics only, no free path
    counts[7] = 5   # one free path
    return nt, random_events(rng, nt, counts)


# --------------------------------------------------------------------------- exactness
def test_streaming_equals_brute_force(small):
    nt, ev = small
    acc = TracerAccumulator(nt, **OPTS)
    for chunk in split(ev, [17, 18, 200, 333]):
        acc.accumulate(chunk)
    ref = brute_force(ev, nt, OPTS["max_lag"], OPTS["msd_grid"], OPTS["discard"],
                      OPTS["free_path_bins"])
    close = dict(rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(acc.dot_products, ref["dots"], **close)
    np.testing.assert_array_equal(acc.pair_counts, ref["pairs"])
    np.testing.assert_allclose(acc.c, ref["c"], **close)
    np.testing.assert_allclose(acc.ratios, ref["c"][1:] / ref["c"][:-1], **close)
    np.testing.assert_allclose(acc.msd_window[1], ref["msd_window"], **close)
    np.testing.assert_allclose(acc.msd_per_collision, ref["c"].sum(), **close)
    np.testing.assert_allclose(acc.mean_free_path, ref["r"], **close)
    np.testing.assert_allclose(acc.mean_square_free_path, ref["r2"], **close)
    np.testing.assert_allclose(acc.kappa, ref["r2"] / (2 * ref["r"] ** 2), **close)
    np.testing.assert_allclose(acc.mean_free_time, ref["tau"], **close)
    assert acc.n_free_paths == ref["n_paths"] and acc.n_collisions == ref["n_coll"]
    for name, key in (("mean_cos_theta", "cos"), ("mean_persistence_ratio", "omega"),
                      ("velocity_ratio", "v12"), ("mean_velocity_ratio", "v1v2")):
        np.testing.assert_allclose(getattr(acc, name), ref[key], **close)
    np.testing.assert_allclose(acc.perseverance, ref["v12"] * ref["omega"], **close)
    edges, dens = acc.free_path_distribution
    np.testing.assert_allclose(dens * np.diff(edges) * acc.n_free_paths, ref["hist"], **close)


# Long histories: several super-blocks (B = 128 collisions) per tracer, K and N_max above B,
# a discard above B, and tracers just below, at and just above the super-block boundaries.
LONG_OPTS = [
    dict(max_lag=64, msd_max_collisions=64),
    dict(max_lag=130, msd_max_collisions=256, discard=129,
         free_path_bins=np.linspace(0, 6, 25), free_time_bins=np.linspace(0, 5, 11)),
    dict(max_lag=192, msd_max_collisions=200, msd_grid=np.array([1, 7, 50, 127, 128, 129, 200]),
         discard=3, free_path_bins=np.sort(np.random.default_rng(5).uniform(0.01, 10, 40))),
]


@pytest.fixture(scope="module")
def long_events():
    rng = np.random.default_rng(20261215)
    counts = np.array([0, 3, 64, 127, 128, 129, 130, 256, 257, 258, 400, 700, 1100])
    nt = counts.size
    return nt, random_events(rng, nt, counts), counts


@pytest.mark.parametrize("opts", LONG_OPTS)
def test_superblocks_equal_brute_force(long_events, opts):
    """The super-block pair and window sums (doubled history, wrap at the block boundary,
    tracers with fewer than K or E collisions) against the brute force."""
    nt, ev, counts = long_events
    acc = TracerAccumulator(nt, **opts)
    for chunk in split(ev, [1, 2, 500, 501, 3000]):
        acc.accumulate(chunk)
    K = opts["max_lag"]
    grid = opts.get("msd_grid", acc.msd_grid)
    ref = brute_force(ev, nt, K, grid, opts.get("discard", 0), acc.free_path_bins)
    close = dict(rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(acc.pair_counts, ref["pairs"])
    np.testing.assert_allclose(acc.dot_products, ref["dots"], **close)
    np.testing.assert_allclose(acc.msd_window[1], ref["msd_window"], **close)
    np.testing.assert_array_equal(acc.msd_window_counts,
                                  [sum(max(0, c - opts.get("discard", 0) - N) for c in counts)
                                   for N in grid])
    for name, key in (("mean_free_path", "r"), ("mean_square_free_path", "r2"),
                      ("mean_free_time", "tau"), ("mean_cos_theta", "cos"),
                      ("mean_persistence_ratio", "omega"), ("velocity_ratio", "v12"),
                      ("mean_velocity_ratio", "v1v2")):
        np.testing.assert_allclose(getattr(acc, name), ref[key], err_msg=name, **close)
    assert acc.n_free_paths == ref["n_paths"] and acc.n_collisions == ref["n_coll"]
    edges, dens = acc.free_path_distribution
    np.testing.assert_allclose(dens * np.diff(edges) * acc.n_free_paths, ref["hist"], **close)


@pytest.mark.parametrize("opts", LONG_OPTS)
def test_superblocks_are_independent_of_chunking_and_reads(long_events, opts):
    nt, ev, _ = long_events
    whole = TracerAccumulator(nt, **opts).accumulate(ev).totals()
    for cuts in ([1], list(range(1, len(ev), 37)), list(range(1, len(ev), 977))):
        acc = TracerAccumulator(nt, **opts)
        for chunk in split(ev, cuts):
            acc.accumulate(chunk)
            acc.totals()   # reading sums the unfinished super-blocks: must change nothing
        for key, value in acc.totals().items():
            np.testing.assert_array_equal(value, whole[key], err_msg=key)


def test_fast_check_finds_the_first_bad_row_of_the_reference_check():
    from analysis import _kernels_checks as checks
    rng = np.random.default_rng(9)
    ev = random_events(rng, 5, np.array([30, 40, 1, 25, 60]))
    last = np.full(5, -np.inf)
    for trial in range(60):
        f = {k: getattr(ev, k).copy() for k in ("tracer", "time", "position", "v_pre", "v_post")}
        for _ in range(rng.integers(1, 4)):
            row = rng.integers(len(ev))
            kind = rng.integers(7)
            if kind == 0:
                f["tracer"][row] = rng.choice([-1, 5, 99])
            elif kind == 1:
                f["time"][row] = rng.choice([np.nan, np.inf, -np.inf, -5.0])
            elif kind == 2:
                f["position"][row, rng.integers(3)] = rng.choice([np.nan, np.inf])
            elif kind == 3:
                f["v_pre"][row, rng.integers(3)] = np.nan
            elif kind == 4:
                f["v_post"][row] = 0.0
            elif kind == 5:
                f["v_pre"][row] = 1e-200   # underflows to |v|^2 = 0
            else:
                f["time"][row] -= 3.0
        latest = last.copy()
        bad = checks.check_rows(*f.values(), latest)
        code, row = checks.validate_chunk(*f.values(), 5, last)
        assert bad == row, (trial, bad, row, code)



def test_fast_check_across_blocks_and_with_zero_components():
    """check_rows checks blocks of CHECK_BLOCK rows in vectorised passes and re-checks a block
    row by row when a velocity component squares to zero: a valid row with zero components
    must pass, and the first bad row of a later block must still be the one reported."""
    from analysis import _kernels_checks as checks
    rng = np.random.default_rng(11)
    ev = random_events(rng, 7, np.full(7, (5 * checks.CHECK_BLOCK) // 14))
    last = np.full(7, -np.inf)
    for trial in range(30):
        f = {k: getattr(ev, k).copy() for k in ("tracer", "time", "position", "v_pre", "v_post")}
        rows = rng.integers(len(ev), size=5)
        f["v_pre"][rows[0], rng.integers(3)] = 0.0          # valid: one component zero
        f["v_post"][rows[1], :2] = 1e-200                    # valid: |v|^2 > 0 from z
        if trial % 3:
            f["v_pre"][rows[2]] = [0.0, -0.0, 1e-170]          # zero speed (underflow)
        if trial % 2:
            f["time"][rows[3]] -= 50.0
        if trial % 5 == 0:
            f["position"][rows[4], 2] = np.inf
        latest = last.copy()
        bad = checks.check_rows(*f.values(), latest)
        code, row = checks.validate_chunk(*f.values(), 7, last)
        assert bad == row, (trial, bad, row, code)
        if row < 0:
            np.testing.assert_array_equal(latest, [f["time"][f["tracer"] == t].max()
                                                   for t in range(7)])

def test_chunking_gives_identical_sums(small):
    nt, ev = small
    whole = TracerAccumulator(nt, **OPTS).accumulate(ev).totals()
    for cuts in ([1], [5, 6, 7, 300], list(range(1, len(ev), 13))):
        acc = TracerAccumulator(nt, **OPTS)
        for chunk in split(ev, cuts):
            acc.accumulate(chunk)
        for key, value in acc.totals().items():
            np.testing.assert_array_equal(value, whole[key], err_msg=key)


def test_interleaving_gives_identical_sums(small):
    # every per-tracer sum is updated in the tracer's own order: neither the interleaving of
    # the tracers nor runs of one tracer's rows may change a bit
    nt, ev = small
    whole = TracerAccumulator(nt, **OPTS).accumulate(ev).totals()
    by_tracer = np.argsort(ev.tracer, kind="stable")
    reverse = np.argsort(-ev.tracer, kind="stable")
    for order, cuts in ((by_tracer, [1]), (reverse, [5, 200]), (by_tracer, list(range(1, len(ev), 7)))):
        e = CollisionEvents(ev.tracer[order], ev.time[order], ev.position[order], ev.v_pre[order],
                            ev.v_post[order])
        acc = TracerAccumulator(nt, **OPTS)
        for chunk in split(e, cuts):
            acc.accumulate(chunk)
        for key, value in acc.totals().items():
            np.testing.assert_array_equal(value, whole[key], err_msg=key)


def test_bad_row_late_in_a_chunk_changes_nothing(small):
    nt, ev = small
    acc = TracerAccumulator(nt, **OPTS)
    acc.accumulate(split(ev, [100])[0])
    before = {k: np.copy(v) for k, v in acc.totals().items()}
    rest = split(ev, [100])[1]
    for bad_row, field in ((len(rest) - 1, "position"), (len(rest) // 2, "time")):
        bad = {f: getattr(rest, f).copy() for f in ("tracer", "time", "position", "v_pre", "v_post")}
        if field == "position":
            bad["position"][bad_row, 1] = np.nan
            match = f"chunk row {bad_row} .*position is not finite"
        else:
            # goes back before this tracer's previous row (in this chunk or the last one)
            bad["time"][bad_row] = -1.0
            match = f"chunk row {bad_row} .*goes backwards"
        with pytest.raises(ValueError, match=match):
            acc.accumulate(CollisionEvents(**bad))
        for key, value in acc.totals().items():
            np.testing.assert_array_equal(value, before[key], err_msg=key)
    # the refused chunks left no trace (the per-tracer last times included)
    whole = TracerAccumulator(nt, **OPTS).accumulate(ev).totals()
    for key, value in acc.accumulate(rest).totals().items():
        np.testing.assert_array_equal(value, whole[key], err_msg=key)


def test_merging_two_halves_equals_the_whole(small):
    nt, ev = small
    whole = TracerAccumulator(nt, **OPTS).accumulate(ev)
    low = ev.tracer < 4
    halves = [TracerAccumulator(nt, **OPTS).accumulate(CollisionEvents(
        ev.tracer[m], ev.time[m], ev.position[m], ev.v_pre[m], ev.v_post[m])) for m in (low, ~low)]
    merged = halves[0].merge(halves[1])
    for key, value in merged.totals().items():
        np.testing.assert_allclose(value, whole.totals()[key], rtol=1e-12, atol=1e-12, err_msg=key)
    np.testing.assert_allclose(merged.c, whole.c, rtol=1e-12)


def test_discard_is_per_tracer():
    # tracer 0 has 3 rows, tracer 1 has 6: with discard=2 they keep 1 and 4 collisions
    rng = np.random.default_rng(3)
    ev = random_events(rng, 2, np.array([3, 6]))
    acc = TracerAccumulator(2, max_lag=3, msd_max_collisions=3, discard=2).accumulate(ev)
    assert acc.n_discarded == 4
    assert acc.n_collisions == 1 + 4
    assert acc.n_free_paths == 0 + 3
    np.testing.assert_array_equal(acc.pair_counts, [3, 2, 1])
    p = ev.position[ev.tracer == 1][2:]
    r = np.diff(p, axis=0)
    np.testing.assert_allclose(acc.dot_products[2], r[0] @ r[2], rtol=1e-14)
    np.testing.assert_allclose(acc.mean_square_free_path, np.mean(np.sum(r * r, axis=1)),
                               rtol=1e-14)


@pytest.mark.parametrize("edges", [
    default_bins(), np.linspace(0, 6, 25), np.logspace(-2, 1, 7),
    np.array([0.5, 0.7, 3.0, 3.1, 9.0]),
    np.sort(np.random.default_rng(5).uniform(0.01, 10, 40)), np.array([-1.0, 0.0, 2.0]),
])
def test_histogram_lookup_equals_searchsorted(edges):
    from analysis import _kernels_histograms as histograms
    rng = np.random.default_rng(6)
    x = np.concatenate([rng.exponential(1.0, 5000), rng.uniform(-2, 12, 5000), edges,
                        np.nextafter(edges, np.inf), np.nextafter(edges, -np.inf), [0.0]])
    got = histograms.bin_indices(np.asarray(edges, float), *histograms.bins_layout(edges), x)
    np.testing.assert_array_equal(got, np.searchsorted(edges, x, side="right"))


# --------------------------------------------------------------------------- exact walks
def _replicas(make, m, **opts):
    return [TracerAccumulator(**opts).accumulate(make(np.random.default_rng(100 + i)))
            for i in range(m)]


def test_smoluchowski_walk():
    """Fixed step l, fixed turning angle eps, uniform azimuth (freely rotating chain).

    Exact: <r1.rk> = l^2 cos^(k-1) eps and <r^2> = l^2 (not the paper's 2 l0^2, which is
    for exponential paths), hence c_k = 2 cos^(k-1) eps for k >= 2, and
    <R_N^2>/(N<r^2>) = 1 + 2 sum_{k=1}^{N-1} (1 - k/N) x^k -> (1 + x)/(1 - x), x = cos eps.
    Every collision turns by eps: <cos theta12> = x exactly.  Speeds iid U(1, 2):
    <v1/v2> = E[s] E[1/s] = 1.5 ln 2, <omega> = 1.5 ln 2 x, <v1>/<v2> -> 1.
    """
    x, nt, n, K = 0.6, 100, 400, 24
    accs = _replicas(lambda rng: smoluchowski_walk(rng, nt, n, 1.3, x), 10,
                     n_tracers=nt, max_lag=K, msd_max_collisions=64, discard=5)
    ens = ReplicaEnsemble(accs)
    k = np.arange(1, K + 1)
    exact_c = np.where(k == 1, 1.0, 2 * x ** (k - 1))
    c, c_se = ens.estimate("c")
    # c_2 is exact here (fixed angle): allow round-off on top of 4 SE
    assert np.all(np.abs(c - exact_c)[1:8] < 4 * c_se[1:8] + 1e-12)
    np.testing.assert_allclose(accs[0].mean_square_free_path, 1.3 ** 2, rtol=1e-12)
    msd, msd_se = ens.estimate("msd_per_collision")
    assert abs(msd - (1 + x) / (1 - x)) < 4 * msd_se
    grid = accs[0].msd_grid
    exact_n = np.array([1 + 2 * sum((1 - j / N) * x ** j for j in range(1, N)) for N in grid])
    w, w_se = ens.estimate("msd_window")
    assert np.all(np.abs(w - exact_n) < 4 * w_se + 1e-12)
    np.testing.assert_allclose(w[0], 1.0, rtol=1e-12)
    # the finite-N series from the c_k and the window measurement agree within error
    s, s_se = ens.estimate("msd_series")
    assert np.all(np.abs(s - w) < 4 * np.hypot(s_se, w_se) + 1e-12)
    np.testing.assert_allclose(ens.estimate("mean_cos_theta")[0], x, rtol=1e-12)
    for name, exact in (("velocity_ratio", 1.5 * np.log(2)), ("mean_velocity_ratio", 1.0),
                        ("mean_persistence_ratio", 1.5 * np.log(2) * x)):
        v, se = ens.estimate(name)
        assert abs(v - exact) < 4 * se, (name, v, exact, se)


def test_persistent_walk():
    """Exponential free paths (mean lambda), cos(turn) ~ U(2mu-1, 1), lengths independent of angles.

    Exact: <r^2> = 2 lambda^2, <r1.rk> = lambda^2 mu^(k-1), so c_k = mu^(k-1) (k >= 1),
    kappa = 1, <R_N^2>/(N<r^2>) -> 1/(1 - mu).
    """
    mu, nt, n, K = 0.5, 100, 400, 24
    edges = np.linspace(0.0, 3.5, 15)
    accs = _replicas(lambda rng: persistent_walk(rng, nt, n, 0.7, mu), 10,
                     n_tracers=nt, max_lag=K, msd_max_collisions=64, free_path_bins=edges,
                     free_time_bins=edges)
    ens = ReplicaEnsemble(accs)
    c, c_se = ens.estimate("c")
    assert np.all(np.abs(c - mu ** np.arange(K))[1:8] < 4 * c_se[1:8])
    r, r_se = ens.estimate("ratios")
    assert np.all(np.abs(r - mu)[:3] < 4 * r_se[:3])
    kap, kap_se = ens.estimate("kappa")
    assert abs(kap - 1.0) < 4 * kap_se
    msd, msd_se = ens.estimate("msd_per_collision")
    assert abs(msd - 1 / (1 - mu)) < 4 * msd_se
    lam, lam_se = ens.estimate("mean_free_path")
    assert abs(lam - 0.7) < 4 * lam_se
    mct, mct_se = ens.estimate("mean_cos_theta")
    assert abs(mct - mu) < 4 * mct_se
    # free paths (and free times: unit speed) are exponential with mean 0.7
    exact = (np.exp(-edges[:-1] / 0.7) - np.exp(-edges[1:] / 0.7)) / np.diff(edges)
    for name in ("free_path_density", "free_time_density"):
        dens, dens_se = ens.estimate(name)
        assert np.all(np.abs(dens - exact) < 4 * dens_se), name
    # quick-look batch means inside one run bracket the truth too
    v, se = accs[0].batch_estimate("kappa", n_batches=10)
    assert abs(v - 1.0) < 5 * se


def test_a_series_cut_short_by_max_lag_is_flagged_with_its_remainder():
    """Persistent walk, c_k = mu^(k-1) exactly: what K = 12 leaves out is mu^K / (1 - mu)."""
    mu, K = 0.9, 12
    accs = _replicas(lambda rng: persistent_walk(rng, 100, 400, 0.7, mu), 10,
                     n_tracers=100, max_lag=K, msd_max_collisions=16)
    ens = ReplicaEnsemble(accs)
    rem, rem_se = ens.estimate("series_remainder")
    assert abs(rem - mu ** K / (1 - mu)) < 4 * rem_se, (rem, rem_se, mu ** K / (1 - mu))
    msd, msd_se = ens.estimate("msd_per_collision")
    assert abs(msd - (1 - mu ** K) / (1 - mu)) < 4 * msd_se      # the truncated sum, exactly
    out = ens.to_dict()
    assert out["msd_per_collision_converged"] is False
    assert accs[0].series_converged is False and accs[0].to_dict()["series_converged"] is False
    # a fast-decaying series: c_K is noise, nothing is left out
    accs = _replicas(lambda rng: persistent_walk(rng, 100, 400, 0.7, 0.3), 10,
                     n_tracers=100, max_lag=24, msd_max_collisions=16)
    assert ReplicaEnsemble(accs).to_dict()["msd_per_collision_converged"] is True
    assert accs[0].series_converged is True


@pytest.mark.parametrize("tail, tail_se, remainder, msd, msd_se, replicas, converged", [
    (0.22, 0.02, np.inf, 100.0, 1.4, 10, False),      # terms that do not decay
    (0.22, 0.02, 14.5, 100.0, 1.4, 10, False),        # a remainder 10x the error bar
    (0.0056, 0.0010, 0.0055, 1.95, 0.01, 10, True),   # left out: less than the error bar
    (0.0056, 0.0010, 0.0055, 1.95, 0.001, 10, False),  # ... but more than a tight one
    (0.0056, 0.0015, 0.0055, 1.95, 0.001, 10, True),  # 3.7 SE: not significant at 10 replicas
    (0.0056, 0.0010, 0.0055, 1.95, 0.001, 2, True),   # 2 replicas: an SE that says little
    (0.004, 0.002, 0.5, 1.95, 0.01, 10, True),        # a last term within noise
    (1e-4, np.nan, 1e-4, 1.95, np.nan, None, True),   # no error bar: 10x the tolerance
    (0.03, np.nan, 0.03, 1.95, np.nan, None, False),
    (0.03, 0.02, 0.03, 1.95, 0.01, 2, False),         # large whatever the SE
    (0.2, 0.1, 14.0, 100.0, 5.0, 2, False),           # c_K = 0.2: no noise, even for 2 replicas
])
def test_series_convergence_rule(tail, tail_se, remainder, msd, msd_se, replicas, converged):
    from analysis.estimators import series_converged

    assert series_converged(tail, tail_se, remainder, msd, msd_se, replicas) is converged


# --------------------------------------------------------------------------- errors
def test_jackknife_se_equals_plain_se_for_equal_size_replicas():
    accs = _replicas(lambda rng: persistent_walk(rng, 20, 50, 1.0, 0.3), 7,
                     n_tracers=20, max_lag=4, msd_max_collisions=4)
    assert len({a.n_collisions for a in accs}) == 1
    means = np.array([a.mean_cos_theta for a in accs])
    v, se = ReplicaEnsemble(accs).estimate("mean_cos_theta")
    np.testing.assert_allclose(v, means.mean(), rtol=1e-12)
    np.testing.assert_allclose(se, means.std(ddof=1) / np.sqrt(len(means)), rtol=1e-10)


def test_ensemble_scalars_and_json():
    accs = _replicas(lambda rng: persistent_walk(rng, 10, 30, 1.0, 0.3), 3,
                     n_tracers=10, max_lag=8, msd_max_collisions=8)
    ens = ReplicaEnsemble(accs, scalars=[{"temperature_ratio": 1.0, "a2": 0.1},
                                         {"temperature_ratio": 2.0, "a2": None}, None])
    d = ens.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["replicas"] == 3 and d["tracer_collisions"] == sum(a.n_collisions for a in accs)
    assert d["temperature_ratio"] == 1.5 and d["temperature_ratio_se"] == pytest.approx(0.5)
    assert d["a2"] == 0.1 and d["a2_se"] is None
    for key in ("c", "c_se", "ratios", "ratios_se", "msd_per_collision", "msd_per_collision_se",
                "mean_free_path", "mean_free_path_se", "mean_square_free_path",
                "mean_square_free_path_se", "kappa", "kappa_se", "velocity_ratio",
                "velocity_ratio_se", "mean_velocity_ratio", "mean_velocity_ratio_se",
                "mean_persistence_ratio", "mean_persistence_ratio_se", "mean_cos_theta",
                "mean_cos_theta_se"):
        assert key in d, key
    assert isinstance(d["c"], list) and len(d["c"]) == 8


def test_to_dict_save_load_and_pickle(tmp_path, small):
    nt, ev = small
    acc = TracerAccumulator(nt, **OPTS).accumulate(ev)
    d = acc.to_dict()
    json.dumps(d, allow_nan=False)
    with h5py.File(tmp_path / "a.h5", "w") as f:
        acc.save(f.create_group("analysis"))
    with h5py.File(tmp_path / "a.h5", "r") as f:
        back = TracerAccumulator.load(f["analysis"])
    assert back.to_dict() == d
    clone = pickle.loads(pickle.dumps(acc))
    assert clone.to_dict() == d
    assert len(pickle.dumps(acc)) < 0.5 * acc.memory_bytes + 20000
    with pytest.raises(ValueError, match="finished sums"):
        clone.accumulate(ev)
    np.testing.assert_array_equal(clone.reset().accumulate(ev).dot_products, acc.dot_products)
    clone = pickle.loads(pickle.dumps(acc))
    # finished accumulators still merge exactly
    both = TracerAccumulator(nt, **OPTS).merge(back).merge(clone)
    np.testing.assert_allclose(both.dot_products, acc.dot_products, rtol=1e-14)
    assert both.n_collisions == 2 * acc.n_collisions


def test_empty_accumulator_gives_nan_not_errors():
    acc = TracerAccumulator(3, max_lag=4, msd_max_collisions=4)
    assert np.all(np.isnan(acc.c)) and np.isnan(acc.kappa) and acc.n_collisions == 0
    json.dumps(acc.to_dict(), allow_nan=False)


def _one(**override):
    base = dict(tracer=np.array([0, 0]), time=np.array([0.0, 1.0]), position=np.zeros((2, 3)),
                v_pre=np.ones((2, 3)), v_post=np.ones((2, 3)))
    base.update(override)
    return base


@pytest.mark.parametrize("override, match", [
    (dict(time=np.array([1.0, 0.5])), "backwards"),
    (dict(time=np.array([0.0, np.nan])), "time is not finite"),
    (dict(position=np.array([[0, 0, 0], [np.inf, 0, 0]], float)), "position is not finite"),
    (dict(v_pre=np.array([[1, 1, 1], [np.nan, 0, 0]], float)), "v_pre is not finite"),
    (dict(v_post=np.zeros((2, 3))), "v_post is zero"),
    (dict(tracer=np.array([0, 5])), "out of range"),
    (dict(tracer=np.array([0.0, 1.0])), "integer"),
])
def test_malformed_chunks_raise_and_change_nothing(override, match):
    acc = TracerAccumulator(2, max_lag=2, msd_max_collisions=2)
    before = {k: np.copy(v) for k, v in acc.totals().items()}
    with pytest.raises(ValueError, match=match):
        acc.accumulate(CollisionEvents(**_one(**override)))
    for key, value in acc.totals().items():
        np.testing.assert_array_equal(value, before[key])
    acc.accumulate(CollisionEvents(**_one()))  # still usable


def test_time_order_is_checked_across_chunks():
    acc = TracerAccumulator(1, max_lag=2, msd_max_collisions=2)
    acc.accumulate(CollisionEvents(**_one()))
    with pytest.raises(ValueError, match="previous collision was at 1.0"):
        acc.accumulate(CollisionEvents(**_one(time=np.array([0.5, 2.0]))))


def test_wrong_shapes_and_parameters_raise():
    with pytest.raises(ValueError, match="position must have shape"):
        CollisionEvents(np.zeros(2, np.int64), np.zeros(2), np.zeros((2, 2)), np.ones((2, 3)),
                        np.ones((2, 3)))
    with pytest.raises(ValueError, match="expected CollisionEvents"):
        TracerAccumulator(2).accumulate(np.zeros((3, 13)))
    for kw, match in ((dict(n_tracers=0), "n_tracers"), (dict(n_tracers=2, max_lag=0), "max_lag"),
                      (dict(n_tracers=2, discard=-1), "discard"),
                      (dict(n_tracers=2, msd_times=[1.0, 0.5]), "msd_times"),
                      (dict(n_tracers=2, msd_grid=[1, 300]), "msd_grid"),
                      (dict(n_tracers=2, free_path_bins=[1.0]), "free_path_bins")):
        with pytest.raises(ValueError, match=match):
            TracerAccumulator(**kw)
    a = TracerAccumulator(2, max_lag=4)
    with pytest.raises(ValueError, match="max_lag"):
        a.merge(TracerAccumulator(2, max_lag=5))


def test_memory_is_per_tracer_not_per_event():
    acc = TracerAccumulator(1000)  # defaults: K = 192, N_max = 256
    per_tracer = acc.memory_bytes / 1000
    assert per_tracer < 12_000  # => 1e5 tracers < 1.2 GB of state
    before = acc.memory_bytes
    acc.accumulate(smoluchowski_walk(np.random.default_rng(0), 1000, 50, 1.0, 0.5))
    assert acc.memory_bytes == before


@pytest.mark.parametrize("n, kw", [
    (1, {}), (300, dict(max_lag=17, msd_max_collisions=90, discard=4)),
    (50, dict(max_lag=64, msd_max_collisions=8, msd_grid=[1, 3, 8],
              msd_times=np.geomspace(0.1, 10, 9), free_path_bins=np.linspace(0, 5, 11),
              free_time_bins=np.logspace(-2, 2, 5))),
])
def test_memory_estimate_is_the_memory_of_a_live_accumulator(n, kw):
    est_kw = {k: v for k, v in kw.items() if k != "discard"}
    acc = TracerAccumulator(n, **kw)
    assert TracerAccumulator.memory_estimate(n, **est_kw) == acc.memory_bytes > 0
