"""Names of the slots of the EDMD state arrays: columns of the per-particle rows, indices of
the scalar arrays, event types and status codes (private; shared by every kernel module).

Per-particle rows (what an event touches, in 64-byte cache lines)
----------------------------------------------------------------
``P`` (N, 8) float64, one 64-byte row per sphere: x, y, z, the particle's own
time ``tloc``, vx, vy, vz, radius; a pair test reads one row of the partner.
``IE`` (N, 16) int32, one row, read only by the particle's own events: its event
(type, partner or face, partner count), its stored best collision (partner,
count) and its cell (cx, cy, cz, linear index).  ``TE``: the event and
stored-best times, a float64 (N, 8) view of the first 16 bytes of the same rows
(columns ``T_EV``, ``T_BEST``; the integer columns start at 4), so a particle's
own event data is one line.  The queue functions take any float array with the
event times in column 0.

Test-particle tracers have rows of the same layout in their own arrays (``TP``,
``TIE``/``TTE``): a tracer's partner is a gas sphere, and columns ``X_PARTNER``,
``X_PCOUNT`` of ``TIE`` hold the gas sphere it last collided with and that
sphere's collision count then (the pair it may not collide with again until
either changes its path).
"""

from __future__ import annotations

# Event types (IE[:, E_TYPE]).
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
G_E_TEST = 16      # kinetic energy of the test-particle tracers
G_INT_E_TEST = 17  # int E_test dt (MD)
G_T_E_TEST = 18    # time up to which int E_test dt is done
N_G = 19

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
C_T_EVENTS = 12    # test-particle events popped (crossings, collisions, stale)
C_T_CROSS = 13     # test-particle cell crossings
C_T_STALE = 14     # stale test-particle events popped
C_T_RETESTS = 15   # test particles re-predicted against a gas sphere that moved or turned
C_STATUS_TRACER = 16  # 1: C_STATUS_I is a test particle, C_STATUS_J its gas partner
C_T_SQUEEZES = 17  # test-particle contacts passed through in a squeeze (``_loop``)
N_C = 18

# Columns of the particle row P.
P_X = 0            # x, y, z: 0, 1, 2
P_T = 3            # particle time tloc
P_V = 4            # vx, vy, vz: 4, 5, 6
P_R = 7            # radius
# Columns of the integer row IE (int32); columns 0-3 are the float64 TE columns.
E_TYPE = 4
E_PARTNER = 5      # partner (collision) or face code axis*2 + (v > 0) (crossing)
E_PCOUNT = 6       # partner's count at prediction
B_PARTNER = 7      # stored best collision of the last full scan
B_PCOUNT = 8
E_CELL = 10        # cx, cy, cz, linear index: 10, 11, 12, 13
X_PARTNER = 9      # test particles: the gas sphere of the last collision (-1: none) ...
X_PCOUNT = 14      # ... and its collision count at that collision
N_IE = 16          # column 15 unused (and 9, 14 for gas spheres)
# Columns of TE (float64 view of the IE rows).
T_EV = 0
T_BEST = 1
# Columns of the queue links QI (N, 4) int32.
Q_LOC = 0          # ring slot (0..nb-1), nb = overflow, Q_IN_HEAP, Q_NONE
Q_NEXT = 1
Q_PREV = 2
Q_HPOS = 3         # place in the bucket heap
Q_IN_HEAP = -1
Q_NONE = -2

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
