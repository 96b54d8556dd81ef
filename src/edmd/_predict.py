"""Event prediction of the EDMD event loop: pair tests over cell blocks (private).

Gas spheres
-----------
Every sphere ``i`` holds exactly one pending event, its earliest predicted
one: a collision with a partner ``p`` (``E_TYPE = COLLISION``) or the crossing
of a face of its cell (``CROSSING``).  ``IE[i, E_PCOUNT]`` stores the partner's
collision count at prediction time; the event is stale (and is simply
re-predicted when it is popped) if the partner has collided since.

Besides its event a sphere keeps ``best``: the earliest collision found in
its last full 27-cell scan (``TE[i, T_BEST]``, ``IE[i, B_PARTNER]``,
``IE[i, B_PCOUNT]``).  A crossing then needs only the 9 new cells ahead of it,
as long as that stored collision is still valid; otherwise (partner changed
since) the sphere rescans all 27 cells.

Hard disks use the same scans on a grid of one layer in z (``_cells.layers``):
9 cells instead of 27, and 3 new ones after a crossing instead of 9.

Invariant: every future collision is known to at least one of its two
spheres.  The one that scanned last (with the other's current trajectory)
found it, and anything it forgot is later than its stored best.

The pair test of ``scan_block`` computes the candidate time for every candidate and
keeps it with selects (``b < 0`` is a coin flip for the branch predictor): the
same operands as the branchy test, the same results bit for bit.

Test-particle tracers
---------------------
A test particle ``k`` (rows ``TP``, ``TIE``/``TTE``, cell lists ``thead`` /
``tnxt`` over the gas's grid, its own calendar queue) has the same kinds of
event, with gas spheres as partners; the gas never reads a test particle, so
the gas's events and trajectories are those of the gas alone.  A test particle
is told of every gas path it could meet by three rules:

1. ``predict_tracer_full`` / ``predict_tracer_after_crossing``: after its own
   collision (or a stale event) ``k`` scans the gas of its 27 cells, after a
   crossing the 9 new ones ahead, keeping its stored best as the gas spheres do.
2. ``retest_tracers`` after a gas collision: each of the two spheres, on its new
   path, is tested against the test particles of its 27 cells.
3. ``retest_tracers`` after a gas crossing: the sphere is tested against the test
   particles of the 9 new cells ahead of it (the pairs that have just become
   neighbours; the relation "cells adjacent" is symmetric).

A test against gas sphere j lowers ``k``'s stored best and its event to the
contact with j when that is earlier (and moves ``k`` in its queue).

Invariants, for every test particle k, with the paths as they are now:

- (best) every gas sphere j in the 27 cells around k's cell meets k no earlier
  than ``TTE[k, T_BEST]``, except a j whose count no longer matches a stored
  best with j (that best is stale and k rescans all 27 cells at its next
  crossing).  Rules 1-3 keep this: a neighbour's path is known from k's scan or
  from j's test after its last change, and a new neighbour is tested by whichever
  of the two crossed.
- (event) ``TTE[k, T_EV]`` is no later than k's earliest real event: its next
  crossing, or its first contact with a gas sphere.  An event with a sphere that
  has collided since is stale; it is popped, and k rescans, no later than any
  real event of k, so a stale event is never too late.
- (contact from outside) a test particle collides with a gas sphere only from
  outside: a pair at or inside contact (|d|^2 <= s^2) is no hit, and the sphere
  of the last collision (``TIE[k, X_PARTNER]`` with its count ``X_PCOUNT``) is no
  hit while the pair is within ``LAST_CONTACT`` of contact (it sits at contact, up
  to round-off, just after their collision).  Only that contact is skipped: the
  relative line of the pair leaves it and, in the periodic box, may meet another
  image of the same sphere before either collides again (at n sigma^3 = 0.003 the
  box of 4000 spheres is 110 sigma, the relative free path about as long), which
  is a collision like any other.  After a collision with m/(m+m0)(1+alpha0) < 1 the pair
  still approaches (the gas sphere does not recoil): the test particle passes
  through that sphere on a straight relative line, which cannot bring them into
  contact again.  A test particle squeezed between two gas spheres so passes
  into both instead of bouncing between them ever faster, as a tolerance for
  overlaps would let it.
"""

from __future__ import annotations

import math

import numpy as np

# |d|^2 - s^2 below which a test particle and the sphere of its last collision (unchanged
# since) are still at that collision's contact: 2e-6 s^2, |d| within 1e-6 s of contact, the
# round-off margin of the overlap check of the collision itself (``_loop``)
LAST_CONTACT = 2e-6

from ._cells import exit_time, layers
from ._jit import inline, kernel
from ._layout import (B_PARTNER, B_PCOUNT, COLLISION, CROSSING, E_CELL, E_PARTNER, E_PCOUNT,
                      E_TYPE, NO_EVENT, P_R, P_T, T_BEST, T_EV, X_PARTNER, X_PCOUNT)
from ._queue import cq_build, cq_update

@inline
def _image(c, m, L):
    """A neighbour cell's coordinate c (at most one cell beyond the grid) wrapped into it,
    and the shift that brings the positions there next to the scanning particle."""
    if c < 0:
        return c + m, -L
    if c >= m:
        return c - m, L
    return c, 0.0


@inline
def _moved(R, i, t):
    """(x0, x1, x2, v0, v1, v2): row i of R (a P-like array) at time t, from its own time."""
    dt = t - R[i, P_T]
    v0 = R[i, 4]
    v1 = R[i, 5]
    v2 = R[i, 6]
    return R[i, 0] + v0 * dt, R[i, 1] + v1 * dt, R[i, 2] + v2 * dt, v0, v1, v2


@inline
def scan_block(i, t, P, kind, IE, head, nxt, m, L, lo0, hi0, lo1, hi1, lo2, hi2, tmin, pmin):
    """Earliest collision of ``i`` after ``t`` with particles in a block of neighbour cells.

    The block is given as offsets ``lo_k..hi_k`` along the three axes, relative to
    ``i``'s cell; on a grid of one layer in z (disks) only the offset 0 along z.
    Returns (time from t, partner) improved over (tmin, pmin).
    """
    cx = IE[i, E_CELL]
    cy = IE[i, E_CELL + 1]
    cz = IE[i, E_CELL + 2]
    mz = layers(head, m)
    if mz == 1:  # disks: one layer, visited once
        lo2 = 0
        hi2 = 0
    xi0, xi1, xi2, vi0, vi1, vi2 = _moved(P, i, t)
    ri = P[i, P_R]
    ki = kind[i]
    for dx in range(lo0, hi0 + 1):
        nx, sx = _image(cx + dx, m, L)
        for dy in range(lo1, hi1 + 1):
            ny, sy = _image(cy + dy, m, L)
            base = (nx * m + ny) * mz
            for dz in range(lo2, hi2 + 1):
                nz, sz = _image(cz + dz, mz, L)
                j = head[base + nz]
                while j >= 0:
                    if j != i and not (ki == 1 and kind[j] == 1):
                        xj0, xj1, xj2, vj0, vj1, vj2 = _moved(P, j, t)
                        d0 = xj0 + sx - xi0
                        d1 = xj1 + sy - xi1
                        d2 = xj2 + sz - xi2
                        u0 = vj0 - vi0
                        u1 = vj1 - vi1
                        u2 = vj2 - vi2
                        b = d0 * u0 + d1 * u1 + d2 * u2
                        # without branches (b < 0 is a coin flip): the same operands,
                        # the result taken only if approaching (b < 0) and hitting (disc > 0)
                        s = ri + P[j, P_R]
                        q = d0 * d0 + d1 * d1 + d2 * d2 - s * s
                        u2s = u0 * u0 + u1 * u1 + u2 * u2
                        disc = b * b - u2s * q
                        hit = (b < 0.0) & (disc > 0.0)
                        tau = q / (-b + math.sqrt(disc if disc > 0.0 else 0.0))
                        tau = 0.0 if tau < 0.0 else tau  # round-off overlap while approaching: now
                        better = hit & (tau < tmin)
                        tmin = tau if better else tmin
                        pmin = j if better else pmin
                    j = nxt[j]
    return tmin, pmin


@inline
def slab_ahead(face):
    """The 9 cells a particle has just come next to by crossing ``face``: offsets
    (lo0, hi0, lo1, hi1, lo2, hi2) from its new cell, the layer beyond that face."""
    a = face >> 1
    s = 1 if (face & 1) else -1
    lo0, hi0, lo1, hi1, lo2, hi2 = -1, 1, -1, 1, -1, 1
    if a == 0:
        lo0 = s
        hi0 = s
    elif a == 1:
        lo1 = s
        hi1 = s
    else:
        lo2 = s
        hi2 = s
    return lo0, hi0, lo1, hi1, lo2, hi2


@inline
def _set_event(i, t, tcoll, partner, tcross, face, TE, IE, count):
    if partner >= 0 and tcoll <= tcross:
        TE[i, T_EV] = t + tcoll
        IE[i, E_TYPE] = COLLISION
        IE[i, E_PARTNER] = partner
        IE[i, E_PCOUNT] = count[partner]
    elif face >= 0:
        TE[i, T_EV] = t + tcross
        IE[i, E_TYPE] = CROSSING
        IE[i, E_PARTNER] = face
        IE[i, E_PCOUNT] = 0
    else:
        TE[i, T_EV] = np.inf
        IE[i, E_TYPE] = NO_EVENT
        IE[i, E_PARTNER] = -1
        IE[i, E_PCOUNT] = 0


@inline
def _store_best(i, t, tcoll, p, TE, IE, count):
    """The earliest collision a scan found (partner p, time t + tcoll) as i's stored best."""
    if p >= 0:
        TE[i, T_BEST] = t + tcoll
        IE[i, B_PARTNER] = p
        IE[i, B_PCOUNT] = count[p]
    else:
        TE[i, T_BEST] = np.inf
        IE[i, B_PARTNER] = -1
        IE[i, B_PCOUNT] = 0


@inline
def _stored_time(i, t, TE):
    """Time from t to i's stored best (0 if past: a scan then keeps nothing later)."""
    tstored = TE[i, T_BEST] - t
    return 0.0 if tstored < 0.0 else tstored


@inline
def _next_event(i, t, tcoll, p, R, IE, TE, count, w):
    """i's event: the collision with p at t + tcoll or, if earlier, the exit from its cell."""
    tcross, face = exit_time(i, t, R, IE, w)
    _set_event(i, t, tcoll, p, tcross, face, TE, IE, count)


@inline
def predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w):
    tcoll, p = scan_block(i, t, P, kind, IE, head, nxt, m, L, -1, 1, -1, 1, -1, 1, np.inf, -1)
    _store_best(i, t, tcoll, p, TE, IE, count)
    _next_event(i, t, tcoll, p, P, IE, TE, count, w)


@inline
def predict_after_crossing(i, t, face, P, kind, count, IE, TE, head, nxt, m, L, w):
    """Re-predict ``i`` after it entered a new cell through ``face``; True if it needed a
    full scan."""
    # No stored collision means none with any old neighbour: nothing was forgotten.
    p = IE[i, B_PARTNER]
    if p >= 0 and count[p] != IE[i, B_PCOUNT]:
        predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w)
        return True
    lo0, hi0, lo1, hi1, lo2, hi2 = slab_ahead(face)
    tcoll, q = scan_block(i, t, P, kind, IE, head, nxt, m, L, lo0, hi0, lo1, hi1, lo2, hi2,
                          _stored_time(i, t, TE), p)
    if q != p:
        _store_best(i, t, tcoll, q, TE, IE, count)
    _next_event(i, t, tcoll, q, P, IE, TE, count, w)
    return False


@kernel
def initialise_events(P, kind, count, IE, TE, head, nxt, m, L, w, t,
                      QI, sh_id, sh_key, bhead, qs, g, counters):
    for i in range(P.shape[0]):
        predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w)
    cq_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters)



# ------------------------------------------------------------ test particles
@inline
def tracer_pair_time(d0, d1, d2, u0, u1, u2, s, last):
    """Time to contact of a test particle and a gas sphere from outside (inf if none).

    d: separation (other minus self), u: relative velocity (other minus self), s: the
    contact distance; ``last``: the sphere is the one of the particle's last collision,
    unchanged since.  Branch-free like ``scan_block``; a pair at or inside contact (the
    particle in the sphere, or leaving it) is no hit, and for ``last`` a pair within
    :data:`LAST_CONTACT` of contact is none either: the contact just resolved, at round-off
    distance (a later contact of the pair, with another periodic image, is a hit).
    """
    b = d0 * u0 + d1 * u1 + d2 * u2
    q = d0 * d0 + d1 * d1 + d2 * d2 - s * s
    u2s = u0 * u0 + u1 * u1 + u2 * u2
    disc = b * b - u2s * q
    hit = (b < 0.0) & (disc > 0.0) & (q > (LAST_CONTACT * s * s if last else 0.0))
    tau = q / (-b + math.sqrt(disc if disc > 0.0 else 0.0))
    return tau if hit else np.inf


@inline
def scan_gas_block(k, t, TP, TIE, P, count, head, nxt, m, L, lo0, hi0, lo1, hi1, lo2, hi2,
                   tmin, pmin):
    """Earliest contact of test particle ``k`` after ``t`` with the gas of a block of cells
    (offsets from k's cell, as ``scan_block``); returns (time from t, partner) improved over
    (tmin, pmin).  Skips the sphere of k's last collision while its count is unchanged."""
    cx = TIE[k, E_CELL]
    cy = TIE[k, E_CELL + 1]
    cz = TIE[k, E_CELL + 2]
    mz = layers(head, m)
    if mz == 1:
        lo2 = 0
        hi2 = 0
    xp = TIE[k, X_PARTNER]
    xc = TIE[k, X_PCOUNT]
    xk0, xk1, xk2, vk0, vk1, vk2 = _moved(TP, k, t)
    rk = TP[k, P_R]
    for dx in range(lo0, hi0 + 1):
        nx, sx = _image(cx + dx, m, L)
        for dy in range(lo1, hi1 + 1):
            ny, sy = _image(cy + dy, m, L)
            base = (nx * m + ny) * mz
            for dz in range(lo2, hi2 + 1):
                nz, sz = _image(cz + dz, mz, L)
                j = head[base + nz]
                while j >= 0:
                    xj0, xj1, xj2, vj0, vj1, vj2 = _moved(P, j, t)
                    tau = tracer_pair_time(xj0 + sx - xk0, xj1 + sy - xk1, xj2 + sz - xk2,
                                           vj0 - vk0, vj1 - vk1, vj2 - vk2, rk + P[j, P_R],
                                           j == xp and count[j] == xc)
                    better = tau < tmin
                    tmin = tau if better else tmin
                    pmin = j if better else pmin
                    j = nxt[j]
    return tmin, pmin


@inline
def predict_tracer_full(k, t, TP, TIE, TTE, P, count, head, nxt, m, L, w):
    """Test particle ``k``'s event from a scan of the gas in its 27 cells."""
    tcoll, p = scan_gas_block(k, t, TP, TIE, P, count, head, nxt, m, L, -1, 1, -1, 1, -1, 1,
                              np.inf, -1)
    _store_best(k, t, tcoll, p, TTE, TIE, count)
    _next_event(k, t, tcoll, p, TP, TIE, TTE, count, w)


@inline
def predict_tracer_after_crossing(k, t, face, TP, TIE, TTE, P, count, head, nxt, m, L, w):
    """Re-predict test particle ``k`` after it entered a new cell through ``face``: the 9 new
    cells and its stored best, or all 27 cells if that best is stale (then True)."""
    p = TIE[k, B_PARTNER]
    if p >= 0 and count[p] != TIE[k, B_PCOUNT]:
        predict_tracer_full(k, t, TP, TIE, TTE, P, count, head, nxt, m, L, w)
        return True
    lo0, hi0, lo1, hi1, lo2, hi2 = slab_ahead(face)
    tcoll, q = scan_gas_block(k, t, TP, TIE, P, count, head, nxt, m, L, lo0, hi0, lo1, hi1,
                              lo2, hi2, _stored_time(k, t, TTE), p)
    if q != p:
        _store_best(k, t, tcoll, q, TTE, TIE, count)
    _next_event(k, t, tcoll, q, TP, TIE, TTE, count, w)
    return False


@inline
def retest_tracers(j, t, P, IE, count, lo0, hi0, lo1, hi1, lo2, hi2, TP, TIE, TTE, thead,
                   tnxt, m, L, TQI, tsh_id, tsh_key, tbhead, tqs, tqg):
    """Test gas sphere ``j`` on its present path against the test particles of a block of
    cells around it (offsets from j's cell); a contact earlier than a particle's stored best
    or event replaces it.  Returns the number of particles tested."""
    cx = IE[j, E_CELL]
    cy = IE[j, E_CELL + 1]
    cz = IE[j, E_CELL + 2]
    mz = layers(thead, m)
    if mz == 1:
        lo2 = 0
        hi2 = 0
    cj = count[j]
    xj0, xj1, xj2, vj0, vj1, vj2 = _moved(P, j, t)
    rj = P[j, P_R]
    tested = 0
    for dx in range(lo0, hi0 + 1):
        nx, sx = _image(cx + dx, m, L)
        for dy in range(lo1, hi1 + 1):
            ny, sy = _image(cy + dy, m, L)
            base = (nx * m + ny) * mz
            for dz in range(lo2, hi2 + 1):
                nz, sz = _image(cz + dz, mz, L)
                k = thead[base + nz]
                while k >= 0:
                    tested += 1
                    xk0, xk1, xk2, vk0, vk1, vk2 = _moved(TP, k, t)
                    tau = tracer_pair_time(xk0 + sx - xj0, xk1 + sy - xj1, xk2 + sz - xj2,
                                           vk0 - vj0, vk1 - vj1, vk2 - vj2, rj + TP[k, P_R],
                                           TIE[k, X_PARTNER] == j and TIE[k, X_PCOUNT] == cj)
                    # k's event row only for a hit (a few per cent of the candidates)
                    if tau < np.inf:
                        tc = t + tau
                        if tc < TTE[k, T_BEST]:
                            TTE[k, T_BEST] = tc
                            TIE[k, B_PARTNER] = j
                            TIE[k, B_PCOUNT] = cj
                        if tc < TTE[k, T_EV]:
                            TTE[k, T_EV] = tc
                            TIE[k, E_TYPE] = COLLISION
                            TIE[k, E_PARTNER] = j
                            TIE[k, E_PCOUNT] = cj
                            cq_update(k, TTE, TQI, tsh_id, tsh_key, tbhead, tqs, tqg)
                    k = tnxt[k]
    return tested


@kernel
def initialise_tracer_events(TP, TIE, TTE, P, count, head, nxt, m, L, w, t,
                             TQI, tsh_id, tsh_key, tbhead, tqs, tqg, counters):
    """Predict every test particle's event from scratch and build their queue."""
    for k in range(TP.shape[0]):
        predict_tracer_full(k, t, TP, TIE, TTE, P, count, head, nxt, m, L, w)
    cq_build(t, TTE, TQI, tsh_id, tsh_key, tbhead, tqs, tqg, counters)
