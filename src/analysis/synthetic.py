"""Synthetic tracer histories with exactly known statistics (tests, benchmarks, demos).

A walk of ``n_steps`` free flights per tracer: step i has length l_i, direction
u_i and speed s_i; the turning angle between u_{i-1} and u_i has cosine
cos_i with uniform azimuth.  Collision i (i = 0..n_steps) is at
P_i = P_0 + sum_{j<=i} l_j u_j with v_pre = s_i u_i and v_post = s_{i+1} u_{i+1}
(step 0 is the flight that brings the tracer to its first collision).
Times: t_i = t_{i-1} + l_i / s_i.  Rows of all tracers are merged in time order.
"""

from __future__ import annotations

import numpy as np

from .events import CollisionEvents

__all__ = ["walk_events", "smoluchowski_walk", "persistent_walk", "timed_persistent_walk"]


def _turn(u, cos_t, phi):
    a = np.zeros_like(u)
    use_y = np.abs(u[:, 0]) > 0.9
    a[~use_y, 0] = 1.0
    a[use_y, 1] = 1.0
    e1 = np.cross(u, a)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(u, e1)
    sin_t = np.sqrt(np.clip(1.0 - cos_t ** 2, 0.0, None))
    out = (cos_t[:, None] * u
           + sin_t[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))
    return out / np.linalg.norm(out, axis=1)[:, None]


def walk_events(rng, n_tracers, n_steps, lengths, cosines, speeds, start_time=None):
    """CollisionEvents of the walk; lengths (nt, n+2), cosines (nt, n+1), speeds (nt, n+2)."""
    nt, n = n_tracers, n_steps
    u = np.empty((nt, n + 2, 3))
    v = rng.normal(size=(nt, 3))
    u[:, 0] = v / np.linalg.norm(v, axis=1)[:, None]
    for i in range(1, n + 2):
        u[:, i] = _turn(u[:, i - 1], cosines[:, i - 1], rng.uniform(0, 2 * np.pi, nt))
    pos = np.empty((nt, n + 1, 3))
    pos[:, 0] = rng.uniform(-10, 10, size=(nt, 3))
    steps = lengths[:, 1:n + 1, None] * u[:, 1:n + 1]
    pos[:, 1:] = pos[:, :1] + np.cumsum(steps, axis=1)
    t = np.empty((nt, n + 1))
    t[:, 0] = rng.uniform(0, 1, nt) if start_time is None else start_time
    t[:, 1:] = t[:, :1] + np.cumsum(lengths[:, 1:n + 1] / speeds[:, 1:n + 1], axis=1)
    v_pre = speeds[:, :n + 1, None] * u[:, :n + 1]
    v_post = speeds[:, 1:n + 2, None] * u[:, 1:n + 2]
    tracer = np.repeat(np.arange(nt), n + 1)
    order = np.argsort(t.ravel(), kind="stable")
    return CollisionEvents(tracer[order], t.ravel()[order], pos.reshape(-1, 3)[order],
                           v_pre.reshape(-1, 3)[order], v_post.reshape(-1, 3)[order])


def smoluchowski_walk(rng, n_tracers, n_steps, step, cos_eps):
    """Fixed step length, fixed turning angle, speeds uniform on [1, 2]."""
    shape = (n_tracers, n_steps + 2)
    return walk_events(rng, n_tracers, n_steps, np.full(shape, step),
                       np.full((n_tracers, n_steps + 1), cos_eps), rng.uniform(1, 2, shape))


def persistent_walk(rng, n_tracers, n_steps, mean_path, mu):
    """Exponential free paths; cos(turn) uniform on [2 mu - 1, 1] (mean mu); unit speed."""
    shape = (n_tracers, n_steps + 2)
    cosines = rng.uniform(2 * mu - 1, 1.0, (n_tracers, n_steps + 1))
    return walk_events(rng, n_tracers, n_steps, rng.exponential(mean_path, shape), cosines,
                       np.ones(shape))


def timed_persistent_walk(rng, n_tracers, t_end, rate, mu, speed=1.0):
    """A walk in physical time from an origin t = 0 to ``t_end``: Poisson collisions at a
    constant ``rate``, constant ``speed``, cos(turn) uniform on [2 mu - 1, 1] (mean mu).

    Returns (origin_positions (nt, 3), events, physical_time (n,), end_positions (nt, 3)):
    what :meth:`TracerAccumulator.set_time_origin`, ``accumulate_timed`` and
    ``observe_positions`` take.  The events' ``time`` is the physical time too.  Exact:
    N(t) is Poisson(rate t) and <v(0).v(t)> = speed^2 exp(-g t), g = rate (1 - mu), so
    <R^2(t)> = 2 speed^2 (g t - 1 + exp(-g t)) / g^2.
    """
    nt = n_tracers
    origin = rng.uniform(-10, 10, size=(nt, 3))
    v = rng.normal(size=(nt, 3))
    u = v / np.linalg.norm(v, axis=1)[:, None]
    pos = origin.copy()
    clock = np.zeros(nt)
    rows = []
    alive = np.ones(nt, dtype=bool)
    while alive.any():
        k = np.flatnonzero(alive)
        t_next = clock[k] + rng.exponential(1.0 / rate, k.size)
        hit = t_next <= t_end
        k, t_next = k[hit], t_next[hit]
        alive[:] = False
        alive[k] = True
        if not k.size:
            break
        p = pos[k] + speed * (t_next - clock[k])[:, None] * u[k]
        cos_t = rng.uniform(2 * mu - 1, 1.0, k.size)
        new = _turn(u[k], cos_t, rng.uniform(0, 2 * np.pi, k.size))
        rows.append((k, t_next, p, speed * u[k], speed * new))
        pos[k], clock[k], u[k] = p, t_next, new
    end = pos + speed * (t_end - clock)[:, None] * u
    if not rows:
        return origin, CollisionEvents.empty(0), np.zeros(0), end
    tracer, time, p, v_pre, v_post = (np.concatenate([r[i] for r in rows]) for i in range(5))
    order = np.argsort(time, kind="stable")
    ev = CollisionEvents(tracer[order].astype(np.int64), time[order], p[order], v_pre[order],
                         v_post[order])
    return origin, ev, ev.time.copy(), end
