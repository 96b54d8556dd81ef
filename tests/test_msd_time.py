"""analysis: <R^2(t)> and <N(t)> in physical time from a mid-flight origin, against exact walks."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from analysis import CollisionEvents, ReplicaEnsemble, TracerAccumulator, log_time_grid
from analysis.synthetic import timed_persistent_walk

GRID = log_time_grid(1e-3, 30.0, 6)


def interleave(rng, ev, clock):
    """The rows in a random order that keeps every tracer's rows in time order."""
    key = rng.uniform(size=len(ev))
    for t in np.unique(ev.tracer):
        idx = np.flatnonzero(ev.tracer == t)
        key[idx] = np.sort(key[idx])
    o = np.argsort(key, kind="stable")
    return (CollisionEvents(ev.tracer[o], ev.time[o], ev.position[o], ev.v_pre[o], ev.v_post[o]),
            clock[o])


def chunks(ev, clock, cuts):
    edges = [0, *cuts, len(ev)]
    for a, b in zip(edges[:-1], edges[1:]):
        yield (CollisionEvents(ev.tracer[a:b], ev.time[a:b], ev.position[a:b], ev.v_pre[a:b],
                               ev.v_post[a:b]), clock[a:b])


def run(walk, n_tracers, grid=GRID, t0=0.0, cuts=(), **opts):
    origin, ev, clock, end, t_end = walk
    acc = TracerAccumulator(n_tracers, max_lag=2, msd_max_collisions=2, msd_times=grid, **opts)
    acc.set_time_origin(origin, t0)
    for chunk, c in chunks(ev, clock + t0, cuts):
        acc.accumulate_timed(chunk, c)
    return acc.observe_positions(end, t_end + t0)


def walk(seed, nt, t_end, rate=1.0, mu=0.5, speed=1.0, shuffle=True):
    rng = np.random.default_rng(seed)
    origin, ev, clock, end = timed_persistent_walk(rng, nt, t_end, rate, mu, speed)
    if shuffle:
        ev, clock = interleave(rng, ev, clock)
    return origin, ev, clock, end, t_end


def brute_force(w, nt, grid):
    """Per tracer: R(t) by np.interp over its waypoints (origin, collisions, end)."""
    origin, ev, clock, end, t_end = w
    r2 = np.zeros(grid.size)
    n = np.zeros(grid.size)
    for k in range(nt):
        m = ev.tracer == k
        t = np.concatenate(([0.0], clock[m], [t_end]))
        p = np.concatenate((origin[k:k + 1], ev.position[m], end[k:k + 1]))
        q = np.stack([np.interp(grid, t, p[:, c]) for c in range(3)], axis=1) - origin[k]
        r2 += np.sum(q * q, axis=1)
        n += np.searchsorted(clock[m], grid, side="right")
    return r2 / nt, n / nt


def test_streaming_equals_brute_force_at_any_origin():
    nt = 40
    w = walk(1, nt, 30.0)
    r2, n = brute_force(w, nt, GRID)
    for t0 in (0.0, 123.25):
        acc = run(w, nt, t0=t0, cuts=(1, 2, 50, 51, 700))
        grid, r2t, nt_, counts = acc.msd_time
        np.testing.assert_allclose(r2t, r2, rtol=1e-9)
        np.testing.assert_array_equal(nt_, n)
        assert counts.tolist() == [nt] * GRID.size


def test_bit_identical_whatever_the_chunking_and_interleaving():
    nt = 30
    w = walk(2, nt, 30.0, shuffle=False)
    ref = run(w, nt).totals()
    rng = np.random.default_rng(3)
    for cuts in ((), (1,), tuple(range(1, len(w[1]), 7)), tuple(range(1, len(w[1]), 301))):
        ev, clock = interleave(rng, w[1], w[2])
        T = run((w[0], ev, clock, w[3], w[4]), nt, cuts=cuts).totals()
        for key in ("time_r2", "time_n", "time_n2", "time_counts"):
            np.testing.assert_array_equal(T[key], ref[key], err_msg=key)


def test_merge_and_pickle_add_the_time_sums():
    a = run(walk(4, 20, 30.0), 20)
    b = run(walk(5, 35, 30.0), 35)
    merged = TracerAccumulator(1, max_lag=2, msd_max_collisions=2, msd_times=GRID)
    merged.merge(pickle.loads(pickle.dumps(a))).merge(b.finish())
    Ta, Tb, T = a.totals(), b.totals(), merged.totals()
    for key in ("time_r2", "time_n", "time_n2", "time_counts"):
        np.testing.assert_array_equal(T[key], Ta[key] + Tb[key], err_msg=key)
    with pytest.raises(ValueError, match="msd_times"):
        merged.merge(TracerAccumulator(1, max_lag=2, msd_max_collisions=2, msd_times=GRID[1:]))


def test_ballistic_walker_gives_v2_t2():
    """No turns (mu = 1) and a constant speed per tracer: R(t)^2 = v^2 t^2 for every tracer,
    collisions or not, so <R^2(t)> = <v^2> t^2 exactly (the pre-collisional regime)."""
    rng = np.random.default_rng(6)
    nt = 25
    speeds = rng.uniform(0.5, 2.0, nt)
    grid = log_time_grid(1e-4, 50.0, 5)
    acc = TracerAccumulator(nt, max_lag=2, msd_max_collisions=2, msd_times=grid)
    u = rng.normal(size=(nt, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    v = speeds[:, None] * u
    origin = rng.uniform(-5, 5, (nt, 3))
    acc.set_time_origin(origin, 7.0)
    t = np.sort(rng.uniform(0, 50, (nt, 30)), axis=1)       # collisions that keep v
    tracer = np.repeat(np.arange(nt), 30)
    pos = (origin[:, None, :] + t[:, :, None] * v[:, None, :]).reshape(-1, 3)
    vv = np.repeat(v, 30, axis=0)
    order = np.argsort(t.ravel())
    ev = CollisionEvents(tracer[order], t.ravel()[order], pos[order], vv[order], vv[order])
    acc.accumulate_timed(ev, 7.0 + t.ravel()[order])
    acc.observe_positions(origin + 50.0 * v, 57.0)
    _, r2, n, counts = acc.msd_time
    np.testing.assert_allclose(r2, np.mean(speeds ** 2) * grid ** 2, rtol=1e-10)
    np.testing.assert_array_equal(n, [np.mean(np.sum(t <= g, axis=1)) for g in grid])


def test_poisson_persistent_walk_gives_its_msd_in_time():
    """Poisson collisions at rate nu, constant speed v, mean turning cosine mu:
    <v(0).v(t)> = v^2 E[mu^N(t)] = v^2 exp(-g t), g = nu (1 - mu), so
    <R^2(t)> = 2 int_0^t (t - s) v^2 exp(-g s) ds = 2 v^2 (g t - 1 + exp(-g t))/g^2;
    N(t) ~ Poisson(nu t): mean and variance nu t.  Ten replicas, within 4 SE."""
    nu, mu, v, nt = 2.0, 0.6, 1.5, 200
    grid = log_time_grid(1e-3, 20.0, 4)
    accs = [run(walk(100 + r, nt, 20.0, nu, mu, v, shuffle=False), nt, grid=grid).finish()
            for r in range(10)]
    ens = ReplicaEnsemble(accs)
    g = nu * (1 - mu)
    exact = 2 * v * v * (g * grid - 1 + np.exp(-g * grid)) / g ** 2
    for name, want in (("msd_time", exact), ("collisions_time", nu * grid),
                       ("collisions_time_variance", nu * grid)):
        val, se = ens.estimate(name)
        assert np.all(np.abs(val - want) < 4 * se + 1e-12 * want), (name, val, want, se)
    # both limits are reached: ballistic v^2 t^2 at the first point, diffusive at the last
    val, _ = ens.estimate("msd_time")
    assert abs(val[0] / (v * grid[0]) ** 2 - 1) < 1e-2
    d = ens.to_dict()
    for key in ("msd_time_grid", "msd_time", "msd_time_se", "collisions_time",
                "collisions_time_se", "collisions_time_variance", "msd_time_counts"):
        assert len(d[key]) == grid.size, key


def test_grid_times_not_reached_are_not_sampled():
    nt = 5
    origin, ev, clock, end, _ = walk(7, nt, 30.0)
    acc = TracerAccumulator(nt, max_lag=2, msd_max_collisions=2, msd_times=GRID)
    acc.set_time_origin(origin, 0.0)
    acc.accumulate_timed(ev, clock)
    counts = acc.msd_time[3]
    last = max(clock[ev.tracer == k].max() for k in range(nt))
    assert counts[GRID > last].sum() == 0 and counts[0] == nt
    acc.observe_positions(end, 30.0)
    assert acc.msd_time[3].tolist() == [nt] * GRID.size


def test_bad_timed_input_raises_and_changes_nothing():
    nt = 3
    origin, ev, clock, end, _ = walk(8, nt, 5.0)
    acc = TracerAccumulator(nt, max_lag=2, msd_max_collisions=2, msd_times=GRID)
    with pytest.raises(ValueError, match="time origin first"):
        acc.accumulate_timed(ev, clock)
    with pytest.raises(ValueError, match="time origin first"):
        acc.observe_positions(end, 5.0)
    with pytest.raises(ValueError, match="shape"):
        acc.set_time_origin(origin[:2], 0.0)
    acc.set_time_origin(origin, 1.0)
    with pytest.raises(ValueError, match="once per accumulator|called already"):
        acc.set_time_origin(origin, 1.0)
    with pytest.raises(ValueError, match="before the origin"):
        acc.accumulate_timed(ev, clock)       # the clock starts at 1.0: rows before it
    with pytest.raises(ValueError, match="physical_time must have shape"):
        acc.accumulate_timed(ev, clock[:-1] + 1.0)
    bad = clock + 1.0
    bad[len(bad) // 2] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        acc.accumulate_timed(ev, bad)
    before = acc.totals()
    acc.accumulate_timed(ev, clock + 1.0)
    with pytest.raises(ValueError, match="before the origin or the previous row"):
        acc.accumulate_timed(ev, clock + 1.0)   # the same rows again: back in time
    with pytest.raises(ValueError, match="no time grid"):
        TracerAccumulator(nt).set_time_origin(origin)
    assert before["time_counts"].sum() == 0
