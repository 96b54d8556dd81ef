"""Numba kernels of the event-driven hard-sphere MD (private; see ``edmd.simulation``).

Event scheme (one event per particle, calendar queue)
-----------------------------------------------------
Every particle ``i`` holds exactly one pending event, its earliest predicted
one: a collision with a partner ``p`` (``ev_type = COLLISION``) or the
crossing of a face of its cell (``CROSSING``).  ``ev_pcount[i]`` stores the
partner's event counter at prediction time; the event is stale (and is simply
re-predicted when it is popped) if the partner has collided since.

Particles are advanced lazily ("particle time"): the position of ``i`` is the
one at the particle's own time ``tloc[i]`` and is moved only when ``i`` takes
part in an event.  Positions stay in [0, L) up to round-off; ``img`` counts box
crossings, so the unwrapped position is ``pos + L*img``.

Besides its event a particle keeps ``best_*``: the earliest collision found in
its last full 27-cell scan.  A crossing then needs only the 9 new cells ahead
of it, as long as that stored collision is still valid; otherwise (partner
changed since) the particle rescans all 27 cells.  This keeps every future
collision known to at least one of its two particles: the one that scanned
last (with the other's current trajectory) found it, and anything it forgot
is later than its stored best.

Memory layout (what an event touches, in 64-byte cache lines)
-------------------------------------------------------------
``P`` (N, 8) float64, one 64-byte row per particle: x, y, z, tloc, vx, vy, vz,
radius; a pair test reads one row of the partner (it read four lines of four
arrays before).  ``IE`` (N, 16) int32, one row, read only by the particle's own
events: its event (type, partner/face, partner count), the stored best collision
(partner, count) and its cell (cx, cy, cz, linear index).  ``TE``: event and
stored-best time, a float64 (N, 8) view of the same rows (their first 16 bytes,
columns ``T_EV``, ``T_BEST``; the integer columns start at 4), so a particle's
own event data is one line, not two (4 % faster at N = 32000, both densities;
the queue functions take any float array with the times in column 0, as the
tests' (n, 2) arrays).  What the events of *other* particles read stays in
compact arrays that mostly sit in L2: ``count``, the doubly linked cell lists
(``head``, ``nxt``, ``prv``) and the queue links ``QI``.  At N = 32000 this is
28 % faster per event than separate arrays (A/B in one process); a per-cell
array of members instead of linked lists was slower (its 2 MB of blocks do not
stay in cache).  The hot helpers are inlined into the event loop
(``inline="always"``): an out-of-line call passes every array as an exploded
struct on the stack, and inlining made the loop 1.4x faster.

Event queue: a calendar queue (Paul 2007, J. Comput. Phys. 221, 615; the
scheme of DynamO)
-------------------------------------------------------------------------
Time is cut into buckets of width ``dt_b`` (about ``CQ_PER_BUCKET`` events
each) numbered ``B = floor((t - t0)/dt_b)``.  The events of the current bucket
``Bcur`` (and any below it) sit in a small 4-ary min-heap with the keys in the
heap array; the events of the next ``nb - 1`` buckets are in unsorted doubly
linked lists, one per ring slot ``B mod nb``; later ones in an overflow list,
moved into the ring every ``nb`` buckets.  ``B`` is monotonic in t, so the
pop order is exactly that of the times (ties in any order).  Insertion and
removal are O(1), a pop O(log(events per bucket)).  A rescale (all times
t -> t_r + (t - t_r)/lambda) rebuilds the queue from the mapped times (O(N),
every ~10 collisions per particle); so does a new prediction of all events.
At N = 32000 it is 9 % faster than one 4-ary heap of all particles (same
at N = 2000; ``CALENDAR_QUEUE = False`` selects the heap), flat for 8 to 128
events per bucket.  Moving a new bucket's ~32 events into the heap chases
``QI[j, Q_NEXT]`` through rows scattered in memory (one serial miss per
event, 10 % of the run time at N = 32000): ``cq_prefetch_walk`` walks the
next bucket's list one step per event beforehand, prefetching each event's
queue links and event row (and, for a predicted collision, the partner's
rows), so the chase finds them in cache (9-10 % faster at nσ³ = 0.01, 0-9 %
at 0.05, plus 2-3.5 % for the partner rows; docs/edmd.md).

Branches (an in-cache gas, N = 2000, runs only 1.2-1.4x faster than N = 32000:
much of an event is instructions and mispredicted branches, not cache misses)
-------------------------------------------------------------------------------
The pair test of ``_scan`` computes the candidate time for every candidate and
keeps it with selects (``b < 0`` is a coin flip), ``_crossing`` takes the face
of each axis from the sign of v without a branch, and the crossing moves the
cell index by a signed step instead of branching on the direction.  Same
operands, same results bit for bit (tests compare with the branchy formulas).
Gains, in-cache (N = 2000) and at N = 32000: pair test +6-9 % / 0.95-1.00
(noisy), exit time +4.5 % / +3 %, crossing step +2 % / up to +7 %.  Not kept (no gain or slower,
bit-identical all): a fixed 3 x 3 slab loop with the axis offsets as selects
(-1 to -3 %), a branch-free 4-ary tournament in the heap sift-down (-3 %), one
joint 27-cell walk for the two particles of a collision (same cell: 18 % less
time per pair in isolation, but no gain in the loop; the general union of the
two neighbourhoods 17 % more), two-stage prefetching of the slabs of the next
events (-7 % at 0.05) or of the walked bucket's crossings (-9 to -11 %), of the
cells of the scans after a collision (-2 %), 16 or 64 events per bucket (-1 to
-3 %), the cell-list links side by side in one (N, 2) array (-5 %).

Time is MD time.  Rescaling all velocities by lambda at time t maps every
predicted time to t + (t_event - t)/lambda (no event is recomputed).  Physical
HCS time: dt_phys = Lambda dt_md (Lambda = product of the factors so far,
NOTES.md).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from analysis.cache_hints import prefetch

# The event loop allocates nothing: compiled without the reference-counting
# runtime, so passing the state arrays down the call chain costs no atomic
# increments (with NRT they took a quarter of the run time).  error_model
# "numpy": a float division by zero gives inf/nan instead of a Python exception,
# so the divisions carry no test-and-branch.
_kernel = nb.njit(cache=True, _nrt=False, error_model="numpy")
# Hot helpers inlined into the event loop at the Numba IR level: an out-of-line
# call passes every array as an exploded struct (~10 words each) on the stack.
_inline = nb.njit(cache=True, _nrt=False, error_model="numpy", inline="always")


COLLISION = 0
CROSSING = 1
NO_EVENT = 2

# Status codes returned in ``counters[C_STATUS]``.
OK = 0
COLLAPSE = 1
OVERLAP = 2
NONFINITE = 3      # an event time is NaN or earlier than the clock (lost precision)

# Indices into the float globals array ``g``.
G_T = 0            # MD time of the last processed event (or of the stop)
G_E_GAS = 1        # kinetic energy of gas particles (MD units)
G_E_TR = 2         # kinetic energy of distinct tracers
G_LAMBDA = 3       # product of rescaling factors
G_TM0 = 4          # MD time of the last rescale
G_TP0 = 5          # physical time of the last rescale
G_VIRIAL = 6       # sum over collisions of sigma_ij |Delta p|
G_INT_E_GAS = 7    # int E_gas dt (MD)
G_INT_E_TR = 8     # int E_tr dt (MD)
G_INT_SQRT_E = 9   # int sqrt(E_gas) dt (MD)
G_T_E = 10         # time up to which the integrals are done
G_E_REF = 11       # kinetic energy restored by a rescale
G_RESCALE_AT = 12  # rescale when E_gas + E_tr < G_RESCALE_AT * G_E_REF
G_VIRIAL_TR = 13   # virial of tracer-gas collisions only
G_Q_T0 = 14        # calendar queue: time of bucket 0
G_Q_INV = 15       # calendar queue: 1 / bucket width
N_G = 16

# Indices into the integer counters array.
C_EVENTS = 0       # events popped (all kinds, stale included)
C_COLL_GG = 1      # gas-gas collisions
C_COLL_TG = 2      # tracer-gas collisions (distinct tracers)
C_CROSS = 3        # cell crossings
C_STALE = 4        # stale events popped
C_RESCALES = 5
C_STATUS = 6
C_STATUS_I = 7     # particle involved in a failure
C_STATUS_J = 8
C_ELASTIC_TC = 9   # collisions made elastic by the TC model
C_FULL_SCANS = 10
C_Q_REBUILDS = 11  # calendar-queue rebuilds (start, rescales, new predictions)
N_C = 12

# Columns of the particle row P.
P_X = 0            # x, y, z: 0, 1, 2
P_T = 3            # particle time tloc
P_V = 4            # vx, vy, vz: 4, 5, 6
P_R = 7            # radius
# Columns of the integer row IE (int32).  Its first 16 bytes (columns 0-3) hold the
# particle's event and stored-best times: TE is a float64 (N, 8) view of the same rows
# (columns T_EV, T_BEST), so the particle's own event data is one 64-byte line.
E_TYPE = 4
E_PARTNER = 5      # partner (collision) or face code axis*2 + (v > 0) (crossing)
E_PCOUNT = 6       # partner's count at prediction
B_PARTNER = 7      # stored best collision of the last full scan
B_PCOUNT = 8
E_CELL = 10        # cx, cy, cz, linear index: 10, 11, 12, 13
N_IE = 16          # columns 0-3: TE (T_EV, T_BEST as float64); 9, 14, 15 unused
# Columns of the queue links QI (N, 4) int32.
Q_LOC = 0          # ring slot (0..nb-1), nb = overflow, Q_IN_HEAP, Q_NONE
Q_NEXT = 1
Q_PREV = 2
Q_HPOS = 3         # place in the bucket heap
# Columns of TE (float64 view of the IE rows, see above; the queue functions also take
# any (N, >= 1) float array with the event times in column 0).
T_EV = 0
T_BEST = 1

# Calendar-queue scalars ``qs`` (int64).
QS_HN = 0          # events in the bucket heap
QS_BCUR = 1        # current bucket number
QS_RLAST = 2       # bucket number at the last move of the overflow into the ring
QS_NB = 3          # ring slots (a power of 2)
QS_RING = 4        # events in the ring lists
QS_OVER = 5        # events in the overflow list
QS_PF = 6          # prefetch walk of the next bucket's list: cursor (particle or -1) ...
QS_PFB = 7         # ... and the bucket it walks
N_QS = 8
Q_IN_HEAP = -1
Q_NONE = -2
#: mean events per bucket and span of the ring in mean event horizons (tuned, docs/edmd.md)
CQ_PER_BUCKET = 32.0
CQ_SPAN = 6.0
_B_FAR = np.int64(1) << 62


def cq_ring_slots(n):
    """Ring size of the calendar queue for n particles: a power of 2 >= CQ_SPAN n / CQ_PER_BUCKET."""
    want = max(16, int(math.ceil(CQ_SPAN * n / CQ_PER_BUCKET)))
    return 1 << (want - 1).bit_length()


# ------------------------------------------------------------------ bucket heap
# A 4-ary min-heap of particles with the keys in the heap array (hkey[k] is the
# key of particle heap[k]; one cache line of children per level); the place of
# particle i is pos[i, col].  Size n explicit (the array may be longer).


@_inline
def heap_sift_up(heap, hkey, pos, col, k):
    i = heap[k]
    key = hkey[k]
    while k > 0:
        parent = (k - 1) >> 2
        if key < hkey[parent]:
            p = heap[parent]
            heap[k] = p
            hkey[k] = hkey[parent]
            pos[p, col] = k
            k = parent
        else:
            break
    heap[k] = i
    hkey[k] = key
    pos[i, col] = k


@_inline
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
            h = heap[best]
            heap[k] = h
            hkey[k] = bk
            pos[h, col] = k
            k = best
        else:
            break
    heap[k] = i
    hkey[k] = key
    pos[i, col] = k


@_inline
def heap_push(heap, hkey, pos, col, n, i, key):
    """Insert particle i with key into a heap of size n (returns the new size)."""
    heap[n] = i
    hkey[n] = key
    heap_sift_up(heap, hkey, pos, col, n)
    return n + 1


@_inline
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
@_inline
def _cq_bucket(key, g):
    x = (key - g[G_Q_T0]) * g[G_Q_INV]
    if x < 4.0e18:
        return np.int64(math.floor(x))
    return _B_FAR


@_inline
def _cq_link(i, slot, QI, bhead):
    h = bhead[slot]
    QI[i, Q_NEXT] = h
    QI[i, Q_PREV] = -1
    if h >= 0:
        QI[h, Q_PREV] = i
    bhead[slot] = i
    QI[i, Q_LOC] = slot


@_inline
def _cq_unlink(i, slot, QI, bhead):
    p = QI[i, Q_PREV]
    nx = QI[i, Q_NEXT]
    if p >= 0:
        QI[p, Q_NEXT] = nx
    else:
        bhead[slot] = nx
    if nx >= 0:
        QI[nx, Q_PREV] = p


@_inline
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


@_inline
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


@_inline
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


@_kernel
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


@_inline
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


@_inline
def cq_prefetch_walk(P, IE, count, TE, QI, bhead, qs):
    """One step of a walk along the list of bucket Bcur + 1, prefetching its queue links and times.

    When that bucket becomes current, ``cq_top`` moves its events into the bucket
    heap: a serial chase of ``QI[j, Q_NEXT]`` through rows scattered in memory, one
    cache miss per event.  Walking the list one step per event beforehand (the
    row of the cursor was prefetched one event earlier) takes the misses off the
    critical path.  A hint only: a cursor whose particle has been moved to
    another list just walks that one.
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
            prefetch(P, pj, 0)
            prefetch(IE, pj, 0)
            prefetch(count, pj, 0)
            prefetch(QI, pj, 0)
        c = QI[c, Q_NEXT]
    if c >= 0:
        prefetch(QI, c, 0)
        prefetch(TE, c, 0)
    qs[QS_PF] = c


@_kernel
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


# ------------------------------------------------------- plain heap (alternative)
# All N particles in one 4-ary heap (sh_id/sh_key, size N), as before the calendar
# queue; an infinite key parks a particle.  Same interface as cq_*.
@_inline
def _heap_key(key):
    return -np.inf if key != key else key


@_inline
def gh_top(TE, QI, sh_id, sh_key, bhead, qs, g):
    if qs[QS_HN] == 0 or sh_key[0] == np.inf:
        return -1
    return sh_id[0]


@_inline
def gh_update(i, TE, QI, sh_id, sh_key, bhead, qs, g):
    k = QI[i, Q_HPOS]
    old = sh_key[k]
    key = _heap_key(TE[i, T_EV])
    sh_key[k] = key
    if key < old:
        heap_sift_up(sh_id, sh_key, QI, Q_HPOS, k)
    else:
        heap_sift_down(sh_id, sh_key, QI, Q_HPOS, k, qs[QS_HN])


@_inline
def gh_remove(i, QI, sh_id, sh_key, bhead, qs):
    k = QI[i, Q_HPOS]
    sh_key[k] = np.inf
    heap_sift_down(sh_id, sh_key, QI, Q_HPOS, k, qs[QS_HN])


@_kernel
def gh_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters):
    n = TE.shape[0]
    for i in range(n):
        sh_id[i] = i
        sh_key[i] = _heap_key(TE[i, T_EV])
        QI[i, Q_HPOS] = i
    for k in range((n - 2) // 4, -1, -1):
        heap_sift_down(sh_id, sh_key, QI, Q_HPOS, k, n)
    qs[QS_HN] = n
    counters[C_Q_REBUILDS] += 1


#: the event queue of the event loop: calendar queue (True) or one heap of all particles
CALENDAR_QUEUE = True


@_inline
def q_top(TE, QI, sh_id, sh_key, bhead, qs, g):
    if CALENDAR_QUEUE:
        return cq_top(TE, QI, sh_id, sh_key, bhead, qs, g)
    return gh_top(TE, QI, sh_id, sh_key, bhead, qs, g)


@_inline
def q_update(i, TE, QI, sh_id, sh_key, bhead, qs, g):
    if CALENDAR_QUEUE:
        cq_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)
    else:
        gh_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)


@_inline
def q_remove(i, QI, sh_id, sh_key, bhead, qs):
    if CALENDAR_QUEUE:
        cq_remove(i, QI, sh_id, sh_key, bhead, qs)
    else:
        gh_remove(i, QI, sh_id, sh_key, bhead, qs)


@_kernel
def q_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters):
    if CALENDAR_QUEUE:
        cq_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters)
    else:
        gh_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters)


@_kernel
def next_event_time(TE, QI, sh_id, sh_key, bhead, qs, g):
    """Time of the earliest pending event (inf if none)."""
    i = q_top(TE, QI, sh_id, sh_key, bhead, qs, g)
    if i < 0:
        return np.inf
    return TE[i, T_EV]


# --------------------------------------------------------------------- cells
@_kernel
def cell_index(x, w, m):
    c = int(x / w)
    if c < 0:
        c = 0
    elif c >= m:
        c = m - 1
    return c


@_kernel
def build_cells(P, w, m, IE, head, nxt, prv):
    head[:] = -1
    n = P.shape[0]
    for i in range(n):
        cx = cell_index(P[i, 0], w, m)
        cy = cell_index(P[i, 1], w, m)
        cz = cell_index(P[i, 2], w, m)
        c = (cx * m + cy) * m + cz
        IE[i, E_CELL] = cx
        IE[i, E_CELL + 1] = cy
        IE[i, E_CELL + 2] = cz
        IE[i, E_CELL + 3] = c
        prv[i] = -1
        h = head[c]
        nxt[i] = h
        if h >= 0:
            prv[h] = i
        head[c] = i


@_inline
def _cell_remove(i, c, head, nxt, prv):
    p = prv[i]
    nx = nxt[i]
    if p >= 0:
        nxt[p] = nx
    else:
        head[c] = nx
    if nx >= 0:
        prv[nx] = p


@_inline
def _cell_insert(i, c, IE, head, nxt, prv):
    IE[i, E_CELL + 3] = c
    prv[i] = -1
    h = head[c]
    nxt[i] = h
    if h >= 0:
        prv[h] = i
    head[c] = i


# ------------------------------------------------------------------ prediction
@_inline
def _scan(i, t, P, kind, IE, head, nxt, m, L, lo0, hi0, lo1, hi1, lo2, hi2, tmin, pmin):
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


@_inline
def _crossing(i, t, P, IE, w):
    """Time from t to the exit of ``i`` from its cell, and the face code axis*2 + (v > 0)."""
    dti = t - P[i, P_T]
    best = np.inf
    code = -1
    # branch-free (the signs of v are unpredictable): the same operands as
    # ((cc + 1) w - x)/v for v > 0, (cc w - x)/v for v < 0, no exit for v = 0
    for a in range(3):
        cc = np.int64(IE[i, E_CELL + a])
        v = P[i, P_V + a]
        x = P[i, a] + v * dti
        up = np.int64(v > 0.0)
        tau = ((cc + up) * w - x) / v
        tau = np.inf if v == 0.0 else tau
        tau = 0.0 if tau < 0.0 else tau
        better = tau < best
        best = tau if better else best
        code = 2 * a + up if better else code
    return best, code


@_inline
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


@_inline
def predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w):
    tcoll, p = _scan(i, t, P, kind, IE, head, nxt, m, L, -1, 1, -1, 1, -1, 1, np.inf, -1)
    if p >= 0:
        TE[i, T_BEST] = t + tcoll
        IE[i, B_PARTNER] = p
        IE[i, B_PCOUNT] = count[p]
    else:
        TE[i, T_BEST] = np.inf
        IE[i, B_PARTNER] = -1
        IE[i, B_PCOUNT] = 0
    tcross, face = _crossing(i, t, P, IE, w)
    _set_event(i, t, tcoll, p, tcross, face, TE, IE, count)


@_inline
def predict_after_crossing(i, t, face, P, kind, count, IE, TE, head, nxt, m, L, w):
    """Re-predict ``i`` after it entered a new cell through ``face``; True if a full scan was needed."""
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
    tcoll, q = _scan(i, t, P, kind, IE, head, nxt, m, L, lo0, hi0, lo1, hi1, lo2, hi2,
                     tstored, p)
    if q != p:
        TE[i, T_BEST] = t + tcoll
        IE[i, B_PARTNER] = q
        IE[i, B_PCOUNT] = count[q]
    tcross, fc = _crossing(i, t, P, IE, w)
    _set_event(i, t, tcoll, q, tcross, fc, TE, IE, count)
    return False


@_kernel
def initialise_events(P, kind, count, IE, TE, head, nxt, m, L, w, t,
                      QI, sh_id, sh_key, bhead, qs, g, counters):
    for i in range(P.shape[0]):
        predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w)
    q_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters)


@_kernel
def kinetic_energies(vel, mass, kind):
    eg = 0.0
    et = 0.0
    for i in range(vel.shape[0]):
        e = 0.5 * mass[i] * (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
        if kind[i] == 1:
            et += e
        else:
            eg += e
    return eg, et


@_kernel
def _integrate_to(t, g):
    dt = t - g[G_T_E]
    if dt > 0.0:
        g[G_INT_E_GAS] += g[G_E_GAS] * dt
        g[G_INT_E_TR] += g[G_E_TR] * dt
        g[G_INT_SQRT_E] += math.sqrt(g[G_E_GAS]) * dt
        g[G_T_E] = t


@_kernel
def _rescale(t, P, mass, kind, TE, t_last, g, counters):
    """Multiply every velocity by lambda so that the kinetic energy is E_ref again.

    Maps every event and stored-best time; the caller rebuilds the queue.
    """
    n = P.shape[0]
    for i in range(n):
        dt = t - P[i, P_T]
        P[i, 0] += P[i, 4] * dt
        P[i, 1] += P[i, 5] * dt
        P[i, 2] += P[i, 6] * dt
        P[i, P_T] = t
    eg, et = kinetic_energies(P[:, 4:7], mass, kind)
    lam = math.sqrt(g[G_E_REF] / (eg + et))
    inv = 1.0 / lam
    for i in range(n):
        P[i, 4] *= lam
        P[i, 5] *= lam
        P[i, 6] *= lam
        if TE[i, T_EV] < np.inf:
            TE[i, T_EV] = t + (TE[i, T_EV] - t) * inv
        if TE[i, T_BEST] < np.inf:
            TE[i, T_BEST] = t + (TE[i, T_BEST] - t) * inv
        t_last[i] = t - (t - t_last[i]) * inv
    g[G_TP0] = g[G_TP0] + g[G_LAMBDA] * (t - g[G_TM0])
    g[G_TM0] = t
    g[G_LAMBDA] *= lam
    # Momentum is conserved exactly, but its round-off is amplified by every
    # rescale while the thermal part keeps decaying: remove the drift before it
    # matters (a common shift leaves every pair time unchanged, only crossings
    # must be predicted again; the caller does that when this returns True).
    px = 0.0
    py = 0.0
    pz = 0.0
    mt = 0.0
    for i in range(n):
        px += mass[i] * P[i, 4]
        py += mass[i] * P[i, 5]
        pz += mass[i] * P[i, 6]
        mt += mass[i]
    eg, et = kinetic_energies(P[:, 4:7], mass, kind)
    drift = (px * px + py * py + pz * pz) / mt
    shifted = drift > 1e-20 * 2.0 * (eg + et)
    if shifted:
        for i in range(n):
            P[i, 4] -= px / mt
            P[i, 5] -= py / mt
            P[i, 6] -= pz / mt
        eg, et = kinetic_energies(P[:, 4:7], mass, kind)
    g[G_E_GAS] = eg
    g[G_E_TR] = et
    counters[C_RESCALES] += 1
    return shifted


@_inline
def _prefetch_next(P, IE, sh_id, qs):
    """Fetch the rows of the next few events' particles (the front of the bucket heap).

    A hint only (no effect on results): their cache misses overlap the present
    event.  (Also fetching the rows of the particles the next scan will test was
    measured slower, 837 vs 761 ns per event: the extra walk of the cell lists
    costs more than it hides.)
    """
    hn = qs[QS_HN]
    if hn < 2:
        return
    last = hn - 1 if hn - 1 < 4 else 4
    for q in range(1, last + 1):
        pj = sh_id[q]
        prefetch(P, pj, 0)
        prefetch(IE, pj, 0)  # also TE[pj] (same line in the event loop)


@_kernel
def run_events(P, img, mass, kind, tracer_id, count, IE, TE, head, nxt, prv, m, L, w,
               QI, sh_id, sh_key, bhead, qs, t_last, fast,
               alpha_gg, alpha_tg, t_c, collapse_dt, collapse_count,
               g, counters,
               out_tracer, out_time, out_pos, out_vpre, out_vpost, out_tphys, n_out_start,
               tracer_rows, quota, collision_stop, t_stop_md, t_stop_phys):
    """Process events until a stop condition; returns the number of filled output rows.

    A tracer emits a row for each collision until it has emitted ``quota``
    (``tracer_rows[tid]`` counts them): the counted sequences are selected by
    count, not by a common stopping time, so no tracer's last flight is cut
    short (a common stop biases the completed flights short by 1/(flights)).
    Tracers past their quota keep moving and colliding, silently.

    Stops before the first event that would (i) make the total number of
    collisions exceed ``collision_stop``, (ii) fall after MD time ``t_stop_md``
    or physical time ``t_stop_phys`` (then G_T is set to that time), or (iii)
    need more output rows than the buffers hold.  Failures set C_STATUS.
    """
    cap = out_tracer.shape[0]
    nout = n_out_start
    counters[C_STATUS] = OK
    tlim = min(t_stop_md, g[G_TM0] + (t_stop_phys - g[G_TP0]) / g[G_LAMBDA])
    while True:
        i = q_top(TE, QI, sh_id, sh_key, bhead, qs, g)
        if i < 0:
            # nothing can happen any more (every particle at rest and alone)
            if tlim < np.inf:
                _integrate_to(tlim, g)
                g[G_T] = tlim
            break
        t = TE[i, T_EV]
        _prefetch_next(P, IE, sh_id, qs)
        if CALENDAR_QUEUE:
            cq_prefetch_walk(P, IE, count, TE, QI, bhead, qs)
        if not (t >= g[G_T]):
            counters[C_STATUS] = NONFINITE
            counters[C_STATUS_I] = i
            counters[C_STATUS_J] = -1
            break
        if t > tlim:
            _integrate_to(tlim, g)
            g[G_T] = tlim
            break
        if counters[C_COLL_GG] + counters[C_COLL_TG] >= collision_stop:
            break
        if nout + 2 > cap:
            break
        counters[C_EVENTS] += 1
        et = IE[i, E_TYPE]
        if et == CROSSING:
            face = IE[i, E_PARTNER]
            a = face >> 1
            up = face & 1
            ca = IE[i, E_CELL + a]
            c = IE[i, E_CELL + 3]
            # the linear index (cx m + cy) m + cz moves by +-1, +-m or +-m^2 (periodic wrap)
            stride = 1 if a == 2 else (m if a == 1 else m * m)
            # no branch on the (unpredictable) direction: step -1 or +1, wrap (rare)
            step = 2 * up - 1
            ca += step
            c += step * stride
            wrap = 0
            if ca == m:
                ca = 0
                c -= m * stride
                wrap = 1
            elif ca < 0:
                ca = m - 1
                c += m * stride
                wrap = -1
            counters[C_CROSS] += 1
            dt = t - P[i, P_T]
            P[i, 0] += P[i, 4] * dt
            P[i, 1] += P[i, 5] * dt
            P[i, 2] += P[i, 6] * dt
            P[i, P_T] = t
            if wrap != 0:
                if wrap > 0:
                    P[i, a] -= L
                else:
                    P[i, a] += L
                img[i, a] += wrap
            _cell_remove(i, IE[i, E_CELL + 3], head, nxt, prv)
            IE[i, E_CELL + a] = ca
            _cell_insert(i, c, IE, head, nxt, prv)
            if predict_after_crossing(i, t, face, P, kind, count, IE, TE, head, nxt, m, L, w):
                counters[C_FULL_SCANS] += 1
            q_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)
        elif et == COLLISION:
            j = np.int64(IE[i, E_PARTNER])
            if count[j] != IE[i, E_PCOUNT]:
                counters[C_STALE] += 1
                counters[C_FULL_SCANS] += 1
                predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w)
                q_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)
                continue
            g[G_T] = t
            _integrate_to(t, g)
            # advance both to contact
            for a in range(3):
                P[i, a] += P[i, P_V + a] * (t - P[i, P_T])
                P[j, a] += P[j, P_V + a] * (t - P[j, P_T])
            P[i, P_T] = t
            P[j, P_T] = t
            d0 = P[i, 0] - P[j, 0]
            d1 = P[i, 1] - P[j, 1]
            d2 = P[i, 2] - P[j, 2]
            d0 -= L * np.rint(d0 / L)
            d1 -= L * np.rint(d1 / L)
            d2 -= L * np.rint(d2 / L)
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            sij = P[i, P_R] + P[j, P_R]
            if dist < sij * (1.0 - 1e-6):
                counters[C_STATUS] = OVERLAP
                counters[C_STATUS_I] = i
                counters[C_STATUS_J] = j
                break
            n0 = d0 / dist
            n1 = d1 / dist
            n2 = d2 / dist
            gn = (P[i, 4] - P[j, 4]) * n0 + (P[i, 5] - P[j, 5]) * n1 \
                + (P[i, 6] - P[j, 6]) * n2
            tracer_pair = kind[i] == 1 or kind[j] == 1
            a_ij = alpha_tg if tracer_pair else alpha_gg
            # TC model (Luding & McNamara): elastic if either collided less than t_c ago
            if t_c > 0.0 and (t - t_last[i] < t_c or t - t_last[j] < t_c):
                a_ij = 1.0
                counters[C_ELASTIC_TC] += 1
            # inelastic-collapse watch: runs of collisions closer than collapse_dt
            for side in range(2):
                p = i if side == 0 else j
                if t - t_last[p] < collapse_dt:
                    fast[p] += 1
                else:
                    fast[p] = 0
                t_last[p] = t
            mi = mass[i]
            mj = mass[j]
            mred = mi * mj / (mi + mj)
            dp = mred * (1.0 + a_ij) * gn  # momentum given by j to i is -dp n
            # pre-collision tracer velocities for the output
            wrote_i = False
            wrote_j = False
            for side in range(2):
                p = i if side == 0 else j
                tid = tracer_id[p]
                if tid >= 0 and tracer_rows[tid] < quota:
                    tracer_rows[tid] += 1
                    if side == 0:
                        wrote_i = True
                    else:
                        wrote_j = True
                    out_tracer[nout] = tid
                    out_time[nout] = t
                    for a in range(3):
                        out_pos[nout, a] = P[p, a] + L * img[p, a]
                        out_vpre[nout, a] = P[p, P_V + a]
                    out_tphys[nout] = g[G_TP0] + g[G_LAMBDA] * (t - g[G_TM0])
                    nout += 1
            ei = 0.5 * mi * (P[i, 4] ** 2 + P[i, 5] ** 2 + P[i, 6] ** 2)
            ej = 0.5 * mj * (P[j, 4] ** 2 + P[j, 5] ** 2 + P[j, 6] ** 2)
            P[i, 4] -= dp / mi * n0
            P[i, 5] -= dp / mi * n1
            P[i, 6] -= dp / mi * n2
            P[j, 4] += dp / mj * n0
            P[j, 5] += dp / mj * n1
            P[j, 6] += dp / mj * n2
            ei2 = 0.5 * mi * (P[i, 4] ** 2 + P[i, 5] ** 2 + P[i, 6] ** 2)
            ej2 = 0.5 * mj * (P[j, 4] ** 2 + P[j, 5] ** 2 + P[j, 6] ** 2)
            if kind[i] == 1:
                g[G_E_TR] += ei2 - ei
            else:
                g[G_E_GAS] += ei2 - ei
            if kind[j] == 1:
                g[G_E_TR] += ej2 - ej
            else:
                g[G_E_GAS] += ej2 - ej
            g[G_VIRIAL] += sij * abs(dp)
            # post-collision velocities for the rows written above
            k = nout
            if wrote_j:
                k -= 1
                for a in range(3):
                    out_vpost[k, a] = P[j, P_V + a]
            if wrote_i:
                k -= 1
                for a in range(3):
                    out_vpost[k, a] = P[i, P_V + a]
            if tracer_pair:
                counters[C_COLL_TG] += 1
                g[G_VIRIAL_TR] += sij * abs(dp)
            else:
                counters[C_COLL_GG] += 1
            count[i] += 1
            count[j] += 1
            if fast[i] > collapse_count or fast[j] > collapse_count:
                counters[C_STATUS] = COLLAPSE
                counters[C_STATUS_I] = i
                counters[C_STATUS_J] = j
                # keep a consistent state: re-predict before leaving
            counters[C_FULL_SCANS] += 2
            predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w)
            # one key at a time: the queue must be consistent before the next key changes
            q_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)
            predict_full(j, t, P, kind, count, IE, TE, head, nxt, m, L, w)
            q_update(j, TE, QI, sh_id, sh_key, bhead, qs, g)
            if counters[C_STATUS] != OK:
                break
            if g[G_E_GAS] + g[G_E_TR] < g[G_RESCALE_AT] * g[G_E_REF]:
                if not (g[G_E_GAS] + g[G_E_TR] > 1e-300 * g[G_E_REF]):
                    # nothing left to rescale: the gas has collapsed to rest
                    counters[C_STATUS] = COLLAPSE
                    counters[C_STATUS_I] = i
                    counters[C_STATUS_J] = j
                    break
                if _rescale(t, P, mass, kind, TE, t_last, g, counters):
                    initialise_events(P, kind, count, IE, TE, head, nxt, m, L, w, t,
                                      QI, sh_id, sh_key, bhead, qs, g, counters)
                else:
                    q_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters)
                tlim = min(t_stop_md, g[G_TM0] + (t_stop_phys - g[G_TP0]) / g[G_LAMBDA])
        else:
            # nothing can happen to this particle (at rest and alone): out of the queue
            q_remove(i, QI, sh_id, sh_key, bhead, qs)
    return nout


@_kernel
def positions_at(t, pos, vel, tloc, img, L, out_pos, out_img):
    """Positions of all particles at time t, wrapped into [0, L), with matching image flags."""
    for i in range(pos.shape[0]):
        dt = t - tloc[i]
        for a in range(3):
            x = pos[i, a] + vel[i, a] * dt
            k = math.floor(x / L)
            out_pos[i, a] = x - k * L
            if out_pos[i, a] >= L:  # x - k L can round up to L
                out_pos[i, a] -= L
                k += 1
            out_img[i, a] = img[i, a] + k


@nb.njit(cache=True)
def random_sequential_insertion(L, radii, max_tries, u):
    """Overlap-free random positions: each sphere in turn at uniform random places.

    ``u`` is a (tries, 3) array of uniforms from the caller's generator (so the
    configuration is fixed by the seed); returns (positions, used) or used = -1
    if some sphere found no place within ``max_tries`` attempts.
    """
    n = radii.shape[0]
    rmax = 0.0
    for i in range(n):
        if radii[i] > rmax:
            rmax = radii[i]
    m = max(1, int(L / (2.0 * rmax)))
    w = L / m
    head = -np.ones(m * m * m, np.int64)
    nxt = -np.ones(n, np.int64)
    pos = np.zeros((n, 3))
    k = 0
    ntot = u.shape[0]
    for i in range(n):
        placed = False
        for _ in range(max_tries):
            if k >= ntot:
                return pos, -1
            x0 = u[k, 0] * L
            x1 = u[k, 1] * L
            x2 = u[k, 2] * L
            k += 1
            c0 = min(int(x0 / w), m - 1)
            c1 = min(int(x1 / w), m - 1)
            c2 = min(int(x2 / w), m - 1)
            ok = True
            for dx in range(-1, 2):
                for dy in range(-1, 2):
                    for dz in range(-1, 2):
                        if not ok:
                            break
                        nx = (c0 + dx) % m
                        ny = (c1 + dy) % m
                        nz = (c2 + dz) % m
                        j = head[(nx * m + ny) * m + nz]
                        while j >= 0:
                            e0 = pos[j, 0] - x0
                            e1 = pos[j, 1] - x1
                            e2 = pos[j, 2] - x2
                            e0 -= L * np.rint(e0 / L)
                            e1 -= L * np.rint(e1 / L)
                            e2 -= L * np.rint(e2 / L)
                            s = radii[i] + radii[j]
                            if e0 * e0 + e1 * e1 + e2 * e2 < s * s:
                                ok = False
                                break
                            j = nxt[j]
            if ok:
                pos[i, 0] = x0
                pos[i, 1] = x1
                pos[i, 2] = x2
                c = (c0 * m + c1) * m + c2
                nxt[i] = head[c]
                head[c] = i
                placed = True
                break
        if not placed:
            return pos, -1
    return pos, k


@nb.njit(cache=True)
def min_gap(t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L):
    """Smallest |r_ij| / sigma_ij - 1 over interacting pairs in neighbouring cells, and the pair."""
    gmin = np.inf
    bi = -1
    bj = -1
    n = pos.shape[0]
    for i in range(n):
        cx = cell[i, 0]
        cy = cell[i, 1]
        cz = cell[i, 2]
        xi = pos[i] + vel[i] * (t - tloc[i])
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    nc = (((cx + dx) % m) * m + (cy + dy) % m) * m + (cz + dz) % m
                    j = head[nc]
                    while j >= 0:
                        if j > i and not (kind[i] == 1 and kind[j] == 1):
                            xj = pos[j] + vel[j] * (t - tloc[j])
                            d = xj - xi
                            d -= L * np.rint(d / L)
                            r = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
                            gap = r / (rad[i] + rad[j]) - 1.0
                            if gap < gmin:
                                gmin = gap
                                bi = i
                                bj = j
                        j = nxt[j]
    return gmin, bi, bj


@nb.njit(cache=True)
def occupancy_variance_ratio(x, L, grid):
    """Variance / mean of particle counts on a grid^3 coarse mesh (1 for an ideal gas)."""
    counts = np.zeros(grid * grid * grid)
    w = L / grid
    for i in range(x.shape[0]):
        c0 = min(int(x[i, 0] / w), grid - 1)
        c1 = min(int(x[i, 1] / w), grid - 1)
        c2 = min(int(x[i, 2] / w), grid - 1)
        counts[(c0 * grid + c1) * grid + c2] += 1.0
    mean = x.shape[0] / counts.shape[0]
    var = 0.0
    for c in range(counts.shape[0]):
        var += (counts[c] - mean) ** 2
    var /= counts.shape[0]
    return var / mean

