"""Event queue of the EDMD event loop: a calendar queue over a 4-ary bucket heap (private).

Calendar queue (Paul 2007, J. Comput. Phys. 221, 615; the scheme of DynamO)
--------------------------------------------------------------------------
Every particle holds exactly one pending event (its time ``TE[i, 0]``).  Time is
cut into buckets of width ``dt_b`` (about ``CQ_PER_BUCKET`` events each),
numbered ``B = floor((t - t0)/dt_b)``.  The events of the current bucket
``Bcur`` (and any below it) sit in a small 4-ary min-heap with the keys in the
heap array; the events of the next ``nb - 1`` buckets are in unsorted doubly
linked lists, one per ring slot ``B mod nb``; later ones in an overflow list,
moved into the ring every ``nb`` buckets.

Invariants: ``B`` is monotonic in t, so the pop order is exactly that of the
times (ties in any order); every queued particle is in exactly one place
(``QI[i, Q_LOC]``: heap, ring slot, overflow or none), and the counts
``qs[QS_HN]``, ``qs[QS_RING]``, ``qs[QS_OVER]`` are the sizes of the three.
Insertion and removal are O(1), a pop O(log(events per bucket)).  A particle
with an infinite time is not queued.  A rescale (all times t -> t_r + (t -
t_r)/lambda) rebuilds the queue from the mapped times (O(N)); so does a new
prediction of all events.

Moving a new bucket's events into the heap chases ``QI[j, Q_NEXT]`` through rows
scattered in memory (one serial miss per event): ``cq_prefetch_walk`` walks the
next bucket's list one step per event beforehand, prefetching each event's queue
links and event row (and, for a predicted collision, the partner's rows), so the
chase finds them in cache.  It is a hint: it changes nothing but its cursor.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import inline, kernel, prefetch
from ._layout import (C_Q_REBUILDS, COLLISION, E_PARTNER, E_TYPE, G_Q_INV, G_Q_T0, Q_HPOS,
                      Q_IN_HEAP, Q_LOC, Q_NEXT, Q_NONE, Q_PREV, QS_BCUR, QS_HN, QS_NB, QS_OVER,
                      QS_PF, QS_PFB, QS_RING, QS_RLAST, T_EV)

#: mean events per bucket and span of the ring in mean event horizons (measured optimum:
#: flat for 8 to 128 events per bucket)
CQ_PER_BUCKET = 32.0
CQ_SPAN = 6.0
_B_FAR = np.int64(1) << 62


def cq_ring_slots(n):
    """Ring size of the calendar queue for n particles: a power of 2 >=
    CQ_SPAN n / CQ_PER_BUCKET."""
    want = max(16, int(math.ceil(CQ_SPAN * n / CQ_PER_BUCKET)))
    return 1 << (want - 1).bit_length()


# ------------------------------------------------------------------ bucket heap
# A 4-ary min-heap of particles with the keys in the heap array (hkey[k] is the
# key of particle heap[k]; one cache line of children per level); the place of
# particle i is pos[i, col].  Size n explicit (the array may be longer).


@inline
def _heap_set(heap, hkey, pos, col, k, i, key):
    """Particle i with key at place k."""
    heap[k] = i
    hkey[k] = key
    pos[i, col] = k


@inline
def heap_sift_up(heap, hkey, pos, col, k):
    i = heap[k]
    key = hkey[k]
    while k > 0:
        parent = (k - 1) >> 2
        if key < hkey[parent]:
            _heap_set(heap, hkey, pos, col, k, heap[parent], hkey[parent])
            k = parent
        else:
            break
    _heap_set(heap, hkey, pos, col, k, i, key)


@inline
def heap_sift_down(heap, hkey, pos, col, k, n):
    i = heap[k]
    key = hkey[k]
    while True:
        c = 4 * k + 1
        if c >= n:
            break
        best = c
        bk = hkey[c]
        last = c + 3 if c + 3 < n else n - 1
        for q in range(c + 1, last + 1):
            kq = hkey[q]
            if kq < bk:
                bk = kq
                best = q
        if bk < key:
            _heap_set(heap, hkey, pos, col, k, heap[best], bk)
            k = best
        else:
            break
    _heap_set(heap, hkey, pos, col, k, i, key)


@inline
def heap_push(heap, hkey, pos, col, n, i, key):
    """Insert particle i with key into a heap of size n (returns the new size)."""
    heap[n] = i
    hkey[n] = key
    heap_sift_up(heap, hkey, pos, col, n)
    return n + 1


@inline
def heap_delete(heap, hkey, pos, col, n, k):
    """Remove the element at place k from a heap of size n (returns the new size)."""
    n -= 1
    if k < n:
        old = hkey[k]
        heap[k] = heap[n]
        hkey[k] = hkey[n]
        pos[heap[k], col] = k
        if hkey[k] < old:
            heap_sift_up(heap, hkey, pos, col, k)
        else:
            heap_sift_down(heap, hkey, pos, col, k, n)
    return n


# --------------------------------------------------------------- calendar queue
@inline
def _cq_bucket(key, g):
    x = (key - g[G_Q_T0]) * g[G_Q_INV]
    if x < 4.0e18:
        return np.int64(math.floor(x))
    return _B_FAR


@inline
def _cq_link(i, slot, QI, bhead):
    h = bhead[slot]
    QI[i, Q_NEXT] = h
    QI[i, Q_PREV] = -1
    if h >= 0:
        QI[h, Q_PREV] = i
    bhead[slot] = i
    QI[i, Q_LOC] = slot


@inline
def _cq_unlink(i, slot, QI, bhead):
    p = QI[i, Q_PREV]
    nx = QI[i, Q_NEXT]
    if p >= 0:
        QI[p, Q_NEXT] = nx
    else:
        bhead[slot] = nx
    if nx >= 0:
        QI[nx, Q_PREV] = p


@inline
def cq_insert(i, TE, QI, sh_id, sh_key, bhead, qs, g):
    """Queue particle i with its event time TE[i, 0] (not queued if infinite)."""
    key = TE[i, T_EV]
    if key != key:
        # NaN: to the top, where the event loop reports it (NONFINITE)
        qs[QS_HN] = heap_push(sh_id, sh_key, QI, Q_HPOS, qs[QS_HN], i, -np.inf)
        QI[i, Q_LOC] = Q_IN_HEAP
        return
    if key == np.inf:
        QI[i, Q_LOC] = Q_NONE
        return
    b = _cq_bucket(key, g)
    bc = qs[QS_BCUR]
    nbk = qs[QS_NB]
    if b <= bc:
        qs[QS_HN] = heap_push(sh_id, sh_key, QI, Q_HPOS, qs[QS_HN], i, key)
        QI[i, Q_LOC] = Q_IN_HEAP
    elif b < bc + nbk:
        _cq_link(i, b & (nbk - 1), QI, bhead)
        qs[QS_RING] += 1
    else:
        _cq_link(i, nbk, QI, bhead)
        qs[QS_OVER] += 1


@inline
def cq_remove(i, QI, sh_id, sh_key, bhead, qs):
    loc = QI[i, Q_LOC]
    if loc == Q_IN_HEAP:
        qs[QS_HN] = heap_delete(sh_id, sh_key, QI, Q_HPOS, qs[QS_HN], QI[i, Q_HPOS])
    elif loc >= 0:
        _cq_unlink(i, loc, QI, bhead)
        if loc == qs[QS_NB]:
            qs[QS_OVER] -= 1
        else:
            qs[QS_RING] -= 1
    QI[i, Q_LOC] = Q_NONE


@inline
def cq_update(i, TE, QI, sh_id, sh_key, bhead, qs, g):
    """Particle i has a new event time TE[i, 0]: move it in the queue."""
    if QI[i, Q_LOC] == Q_IN_HEAP and QI[i, Q_HPOS] == 0:
        key = TE[i, T_EV]
        if key == key and key < np.inf and _cq_bucket(key, g) <= qs[QS_BCUR]:
            # popped and back into the current bucket: one sift from the top
            sh_key[0] = key
            heap_sift_down(sh_id, sh_key, QI, Q_HPOS, 0, qs[QS_HN])
            return
    cq_remove(i, QI, sh_id, sh_key, bhead, qs)
    cq_insert(i, TE, QI, sh_id, sh_key, bhead, qs, g)


@kernel
def _cq_from_overflow(TE, QI, sh_id, sh_key, bhead, qs, g):
    """Move the overflow events that now fall in the ring [Bcur, Bcur + nb) there."""
    nbk = qs[QS_NB]
    bc = qs[QS_BCUR]
    j = bhead[nbk]
    while j >= 0:
        nx = QI[j, Q_NEXT]
        b = _cq_bucket(TE[j, T_EV], g)
        if b < bc + nbk:
            _cq_unlink(j, nbk, QI, bhead)
            qs[QS_OVER] -= 1
            if b <= bc:
                qs[QS_HN] = heap_push(sh_id, sh_key, QI, Q_HPOS, qs[QS_HN], j, TE[j, T_EV])
                QI[j, Q_LOC] = Q_IN_HEAP
            else:
                _cq_link(j, b & (nbk - 1), QI, bhead)
                qs[QS_RING] += 1
        j = nx
    qs[QS_RLAST] = bc


@inline
def cq_top(TE, QI, sh_id, sh_key, bhead, qs, g):
    """The particle with the earliest event (-1 if none is queued); advances the buckets."""
    nbk = qs[QS_NB]
    while qs[QS_HN] == 0:
        if qs[QS_RING] == 0:
            if qs[QS_OVER] == 0:
                return -1
            # only far events left: jump to the earliest one's bucket
            bmin = _B_FAR
            j = bhead[nbk]
            while j >= 0:
                b = _cq_bucket(TE[j, T_EV], g)
                if b < bmin:
                    bmin = b
                j = QI[j, Q_NEXT]
            qs[QS_BCUR] = bmin
            _cq_from_overflow(TE, QI, sh_id, sh_key, bhead, qs, g)
            if qs[QS_HN] > 0:
                break
            continue
        qs[QS_BCUR] += 1
        if qs[QS_BCUR] >= qs[QS_RLAST] + nbk:
            _cq_from_overflow(TE, QI, sh_id, sh_key, bhead, qs, g)
        slot = qs[QS_BCUR] & (nbk - 1)
        j = bhead[slot]
        if j >= 0:
            n = qs[QS_HN]
            while j >= 0:
                nx = QI[j, Q_NEXT]
                n = heap_push(sh_id, sh_key, QI, Q_HPOS, n, j, TE[j, T_EV])
                QI[j, Q_LOC] = Q_IN_HEAP
                qs[QS_RING] -= 1
                j = nx
            bhead[slot] = -1
            qs[QS_HN] = n
    return sh_id[0]


@inline
def cq_prefetch_walk(IE, TE, QI, bhead, qs, Pp, IEp, count, QIp):
    """One step of a walk along the list of bucket Bcur + 1, prefetching its queue links and times.

    When that bucket becomes current, ``cq_top`` moves its events into the bucket
    heap: a serial chase of ``QI[j, Q_NEXT]`` through rows scattered in memory, one
    cache miss per event.  Walking the list one step per event beforehand (the
    row of the cursor was prefetched one event earlier) takes the misses off the
    critical path.  A hint only: a cursor whose particle has been moved to
    another list just walks that one.  ``IE``, ``TE``, ``QI``, ``bhead``, ``qs``: the
    queue's particles; ``Pp``, ``IEp``, ``count``, ``QIp``: the rows of their collision
    partners that a collision reads (the gas's own for the gas queue).
    """
    c = qs[QS_PF]
    bc = qs[QS_BCUR]
    if qs[QS_PFB] <= bc:
        qs[QS_PFB] = bc + 1
        c = bhead[(bc + 1) & (qs[QS_NB] - 1)]
    elif c >= 0:
        if IE[c, E_TYPE] == COLLISION:
            # its rows came one step ago: fetch what the collision will need of the partner
            pj = IE[c, E_PARTNER]
            prefetch(Pp, pj, 0)
            prefetch(IEp, pj, 0)
            prefetch(count, pj, 0)
            prefetch(QIp, pj, 0)
        c = QI[c, Q_NEXT]
    if c >= 0:
        prefetch(QI, c, 0)
        prefetch(TE, c, 0)
    qs[QS_PF] = c


@kernel
def cq_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters):
    """(Re)build the queue from the event times TE[:, 0] >= t; bucket width from their spread."""
    n = TE.shape[0]
    nbk = qs[QS_NB]
    s = 0.0
    nf = 0
    for i in range(n):
        k = TE[i, T_EV]
        if k < np.inf:
            s += k - t
            nf += 1
    width = s / nf * CQ_PER_BUCKET / nf if nf > 0 else 1.0
    if not (width > 0.0 and width < np.inf):
        width = 1.0
    g[G_Q_T0] = t
    g[G_Q_INV] = 1.0 / width
    for b in range(nbk + 1):
        bhead[b] = -1
    qs[QS_HN] = 0
    qs[QS_BCUR] = 0
    qs[QS_RLAST] = 0
    qs[QS_RING] = 0
    qs[QS_OVER] = 0
    qs[QS_PF] = -1
    qs[QS_PFB] = 0
    for i in range(n):
        cq_insert(i, TE, QI, sh_id, sh_key, bhead, qs, g)
    counters[C_Q_REBUILDS] += 1


@kernel
def next_event_time(TE, QI, sh_id, sh_key, bhead, qs, g):
    """Time of the earliest pending event (inf if none)."""
    i = cq_top(TE, QI, sh_id, sh_key, bhead, qs, g)
    if i < 0:
        return np.inf
    return TE[i, T_EV]

