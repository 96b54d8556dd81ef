"""Event prediction of the EDMD event loop: pair tests over cell blocks (private).

Every particle ``i`` holds exactly one pending event, its earliest predicted
one: a collision with a partner ``p`` (``E_TYPE = COLLISION``) or the crossing
of a face of its cell (``CROSSING``).  ``IE[i, E_PCOUNT]`` stores the partner's
collision count at prediction time; the event is stale (and is simply
re-predicted when it is popped) if the partner has collided since.

Besides its event a particle keeps ``best``: the earliest collision found in
its last full 27-cell scan (``TE[i, T_BEST]``, ``IE[i, B_PARTNER]``,
``IE[i, B_PCOUNT]``).  A crossing then needs only the 9 new cells ahead of it,
as long as that stored collision is still valid; otherwise (partner changed
since) the particle rescans all 27 cells.

Invariant: every future collision is known to at least one of its two
particles.  The one that scanned last (with the other's current trajectory)
found it, and anything it forgot is later than its stored best.

The pair test of ``scan_block`` computes the candidate time for every candidate and
keeps it with selects (``b < 0`` is a coin flip for the branch predictor): the
same operands as the branchy test, the same results bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from ._cells import exit_time
from ._jit import inline, kernel
from ._layout import (B_PARTNER, B_PCOUNT, COLLISION, CROSSING, E_CELL, E_PARTNER, E_PCOUNT,
                      E_TYPE, NO_EVENT, P_R, P_T, T_BEST, T_EV)
from ._queue import cq_build

@inline
def scan_block(i, t, P, kind, IE, head, nxt, m, L, lo0, hi0, lo1, hi1, lo2, hi2, tmin, pmin):
    """Earliest collision of ``i`` after ``t`` with particles in a block of neighbour cells.

    The block is given as offsets ``lo_k..hi_k`` along the three axes, relative to
    ``i``'s cell.
    Returns (time from t, partner) improved over (tmin, pmin).
    """
    cx = IE[i, E_CELL]
    cy = IE[i, E_CELL + 1]
    cz = IE[i, E_CELL + 2]
    dti = t - P[i, P_T]
    vi0 = P[i, 4]
    vi1 = P[i, 5]
    vi2 = P[i, 6]
    xi0 = P[i, 0] + vi0 * dti
    xi1 = P[i, 1] + vi1 * dti
    xi2 = P[i, 2] + vi2 * dti
    ri = P[i, P_R]
    ki = kind[i]
    for dx in range(lo0, hi0 + 1):
        nx = cx + dx
        sx = 0.0
        if nx < 0:
            nx += m
            sx = -L
        elif nx >= m:
            nx -= m
            sx = L
        for dy in range(lo1, hi1 + 1):
            ny = cy + dy
            sy = 0.0
            if ny < 0:
                ny += m
                sy = -L
            elif ny >= m:
                ny -= m
                sy = L
            base = (nx * m + ny) * m
            for dz in range(lo2, hi2 + 1):
                nz = cz + dz
                sz = 0.0
                if nz < 0:
                    nz += m
                    sz = -L
                elif nz >= m:
                    nz -= m
                    sz = L
                j = head[base + nz]
                while j >= 0:
                    if j != i and not (ki == 1 and kind[j] == 1):
                        dtj = t - P[j, P_T]
                        vj0 = P[j, 4]
                        vj1 = P[j, 5]
                        vj2 = P[j, 6]
                        d0 = P[j, 0] + vj0 * dtj + sx - xi0
                        d1 = P[j, 1] + vj1 * dtj + sy - xi1
                        d2 = P[j, 2] + vj2 * dtj + sz - xi2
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
def predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w):
    tcoll, p = scan_block(i, t, P, kind, IE, head, nxt, m, L, -1, 1, -1, 1, -1, 1, np.inf, -1)
    if p >= 0:
        TE[i, T_BEST] = t + tcoll
        IE[i, B_PARTNER] = p
        IE[i, B_PCOUNT] = count[p]
    else:
        TE[i, T_BEST] = np.inf
        IE[i, B_PARTNER] = -1
        IE[i, B_PCOUNT] = 0
    tcross, face = exit_time(i, t, P, IE, w)
    _set_event(i, t, tcoll, p, tcross, face, TE, IE, count)


@inline
def predict_after_crossing(i, t, face, P, kind, count, IE, TE, head, nxt, m, L, w):
    """Re-predict ``i`` after it entered a new cell through ``face``; True if it needed a
    full scan."""
    # No stored collision means none with any old neighbour: nothing was forgotten.
    p = IE[i, B_PARTNER]
    if p >= 0 and count[p] != IE[i, B_PCOUNT]:
        predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w)
        return True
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
    tstored = TE[i, T_BEST] - t
    if tstored < 0.0:
        tstored = 0.0
    tcoll, q = scan_block(i, t, P, kind, IE, head, nxt, m, L, lo0, hi0, lo1, hi1, lo2, hi2,
                     tstored, p)
    if q != p:
        TE[i, T_BEST] = t + tcoll
        IE[i, B_PARTNER] = q
        IE[i, B_PCOUNT] = count[q]
    tcross, fc = exit_time(i, t, P, IE, w)
    _set_event(i, t, tcoll, q, tcross, fc, TE, IE, count)
    return False


@kernel
def initialise_events(P, kind, count, IE, TE, head, nxt, m, L, w, t,
                      QI, sh_id, sh_key, bhead, qs, g, counters):
    for i in range(P.shape[0]):
        predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w)
    cq_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters)

