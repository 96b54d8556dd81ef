"""Numba kernels of the accumulator: R(t) = r(t) - r(0) and N(t) on a grid of physical times.

Each tracer keeps its last *waypoint*: the physical time and position of its last collision
(or of the origin, or of an observation of every tracer's position between collisions).
Between two waypoints a tracer flies straight at constant velocity in physical time, so its
position at a grid time t between them is the linear interpolation of the two positions in
that time, exact up to rounding; R(t)^2 and the collisions since the origin N(t) are stored
per tracer and grid time, in the tracer's own row order, so any chunking or interleaving of
the rows gives bit-identical sums.
"""

from __future__ import annotations

import numpy as np

from toolchain import jit

OK = -1


@jit()
def check_waypoints(tracer, clock, position, n_tracers, origin, last):
    """First invalid row of timed rows (tracer out of range, clock or position not finite,
    clock before the tracer's origin or its previous waypoint), -1 if none; touches no state.

    Returns (row, code): code 1 range, 2 clock not finite, 3 position not finite,
    4 before the origin or the previous waypoint.
    """
    latest = last.copy()
    for i in range(tracer.shape[0]):
        k = tracer[i]
        if k < 0 or k >= n_tracers:
            return i, 1
        c = clock[i]
        if not np.isfinite(c):
            return i, 2
        for d in range(3):
            if not np.isfinite(position[i, d]):
                return i, 3
        rel = c - origin[k]
        if rel < latest[k]:
            return i, 4
        latest[k] = rel
    return OK, 0


@jit(error_model="numpy")
def fold_waypoints(tracer, clock, position, collision, origin, origin_pos, last, last_pos,
                   n_since, next_g, grid, time_r2, time_n):
    """Take checked waypoints in row order: sample every grid time passed since the tracer's
    previous waypoint, then make the row its last waypoint (a collision adds one to N)."""
    G = grid.shape[0]
    for i in range(tracer.shape[0]):
        k = tracer[i]
        rel = clock[i] - origin[k]
        t_a = last[k]
        g = next_g[k]
        n = n_since[k]
        while g < G and grid[g] <= rel:
            # on the flight from waypoint a (time t_a) to this one: straight, constant velocity
            span = rel - t_a
            f = (grid[g] - t_a) / span if span > 0.0 else 1.0
            r2 = 0.0
            for d in range(3):
                a = last_pos[k, d]
                e = a + f * (position[i, d] - a) - origin_pos[k, d]
                r2 += e * e
            time_r2[k, g] = r2
            # N(t) counts the collisions in (0, t]: one at exactly t counts
            time_n[k, g] = n + 1 if (collision and grid[g] == rel) else n
            g += 1
        next_g[k] = g
        if collision:
            n_since[k] = n + 1
        last[k] = rel
        for d in range(3):
            last_pos[k, d] = position[i, d]
