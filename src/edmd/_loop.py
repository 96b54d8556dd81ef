"""The EDMD event loop: events in time order until a stop condition (private).

``run_events`` pops the earliest pending event of the calendar queue
(``_queue``) and processes it:

- a cell crossing moves the particle to the neighbour cell (``_cells``) and
  predicts its next event from the 9 new cells ahead (``_predict``);
- a collision whose partner has collided since its prediction is stale: the
  particle rescans its 27 cells;
- a valid collision applies the binary rule (``_collision``) to both spheres,
  emits a row for each tracer among them, and both rescan their 27 cells.

Particles are advanced lazily ("particle time"): the position of ``i`` is the
one at its own time ``P[i, P_T]`` and is moved only when ``i`` takes part in an
event.  Positions stay in [0, L) up to round-off; ``img`` counts box crossings,
so the unwrapped position is ``pos + L*img``.

Time is MD time.  When the kinetic energy has fallen below ``g[G_RESCALE_AT]``
of its reference, all velocities are multiplied by lambda (``_rescale``); every
predicted time maps to t + (t_event - t)/lambda (no event is recomputed) and the
queue is rebuilt.  The physical HCS time advances by Lambda dt_md, Lambda the
product of the factors so far: the rescaled dynamics is the same hard-sphere
dynamics on a clock slowed by Lambda (a velocity rescale only changes the time
scale of a hard-sphere system).

:func:`run_events_arguments` builds the kernel's arguments, by name, from an
``EDMDState``.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from ._cells import cross_face
from ._collision import contact_normal, normal_impulse, tc_restitution, watch_collapse
from ._diagnostics import kinetic_energies
from ._jit import inline, kernel, prefetch
from ._layout import (C_COLL_GG, C_COLL_TG, C_CROSS, C_ELASTIC_TC, C_EVENTS, C_FULL_SCANS,
                      C_RESCALES, C_STALE, C_STATUS, C_STATUS_I, C_STATUS_J, C_STATUS_TRACER,
                      C_T_CROSS, C_T_EVENTS, C_T_RETESTS, C_T_SQUEEZES, C_T_STALE, COLLAPSE,
                      COLLISION,
                      CROSSING, E_PARTNER, E_PCOUNT, E_TYPE, G_E_GAS, G_E_REF, G_E_TEST, G_E_TR,
                      G_INT_E_GAS, G_INT_E_TEST, G_INT_E_TR, G_INT_SQRT_E, G_LAMBDA,
                      G_RESCALE_AT, G_T, G_T_E, G_T_E_TEST, G_TM0, G_TP0, G_VIRIAL, G_VIRIAL_TR,
                      NONFINITE, OK, OVERLAP, P_R, P_T, P_V, QS_HN, T_BEST, T_EV, X_PARTNER,
                      X_PCOUNT)
from ._predict import (initialise_events, initialise_tracer_events, predict_after_crossing,
                       predict_full, predict_tracer_after_crossing, predict_tracer_full,
                       retest_tracers, slab_ahead)
from ._queue import cq_build, cq_prefetch_walk, cq_remove, cq_top, cq_update

@kernel
def _integrate_to(t, g):
    """The time integrals of the energies (for T0/T, pressure, collision frequency) up to t."""
    dt = t - g[G_T_E]
    if dt > 0.0:
        g[G_INT_E_GAS] += g[G_E_GAS] * dt
        g[G_INT_E_TR] += g[G_E_TR] * dt
        g[G_INT_SQRT_E] += math.sqrt(g[G_E_GAS]) * dt
        g[G_T_E] = t


@kernel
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
    if not shifted:
        px = 0.0
        py = 0.0
        pz = 0.0
    return shifted, lam, px / mt, py / mt, pz / mt


@kernel
def _rescale_tracers(t, lam, s0, s1, s2, TP, TTE, tt_last, mass0, g):
    """The gas's rescale (factor lambda, then the shift s) applied to the test particles:
    the same frame and clock for both, so every pair time maps like the gas's."""
    inv = 1.0 / lam
    e = 0.0
    for k in range(TP.shape[0]):
        dt = t - TP[k, P_T]
        TP[k, 0] += TP[k, 4] * dt
        TP[k, 1] += TP[k, 5] * dt
        TP[k, 2] += TP[k, 6] * dt
        TP[k, P_T] = t
        TP[k, 4] = TP[k, 4] * lam - s0
        TP[k, 5] = TP[k, 5] * lam - s1
        TP[k, 6] = TP[k, 6] * lam - s2
        if TTE[k, T_EV] < np.inf:
            TTE[k, T_EV] = t + (TTE[k, T_EV] - t) * inv
        if TTE[k, T_BEST] < np.inf:
            TTE[k, T_BEST] = t + (TTE[k, T_BEST] - t) * inv
        tt_last[k] = t - (t - tt_last[k]) * inv
        e += TP[k, 4] ** 2 + TP[k, 5] ** 2 + TP[k, 6] ** 2
    g[G_E_TEST] = 0.5 * mass0 * e


@kernel
def _integrate_tracers_to(t, g):
    """The time integral of the test particles' kinetic energy (for T0/T) up to t."""
    dt = t - g[G_T_E_TEST]
    if dt > 0.0:
        g[G_INT_E_TEST] += g[G_E_TEST] * dt
        g[G_T_E_TEST] = t


@inline
def _fail(counters, status, i, j, tracer):
    """Record a failure: its status, the particle (a test particle if ``tracer``), its partner."""
    counters[C_STATUS] = status
    counters[C_STATUS_I] = i
    counters[C_STATUS_J] = j
    counters[C_STATUS_TRACER] = tracer


@inline
def _normal_speed(Ri, i, Rj, j, n0, n1, n2):
    """(v_i - v_j).n of rows i of Ri and j of Rj."""
    return (Ri[i, 4] - Rj[j, 4]) * n0 + (Ri[i, 5] - Rj[j, 5]) * n1 + (Ri[i, 6] - Rj[j, 6]) * n2


@inline
def _row_before(r, tid, t, R, img, p, L, g, out_tracer, out_time, out_pos, out_vpre, out_tphys):
    """Row r of the output for tracer ``tid`` (row p of R, images img) colliding at t: its
    unwrapped position, its velocity before, the physical time."""
    out_tracer[r] = tid
    out_time[r] = t
    for a in range(3):
        out_pos[r, a] = R[p, a] + L * img[p, a]
        out_vpre[r, a] = R[p, P_V + a]
    out_tphys[r] = g[G_TP0] + g[G_LAMBDA] * (t - g[G_TM0])


@inline
def _row_after(r, R, p, out_vpost):
    """The velocity after the collision of row r (row p of R)."""
    for a in range(3):
        out_vpost[r, a] = R[p, P_V + a]


@inline
def _prefetch_next(P, IE, sh_id, qs):
    """Fetch the rows of the next few events' particles (the front of the bucket heap).

    A hint only (no effect on results): their cache misses overlap the present
    event.
    """
    hn = qs[QS_HN]
    if hn < 2:
        return
    last = hn - 1 if hn - 1 < 4 else 4
    for q in range(1, last + 1):
        pj = sh_id[q]
        prefetch(P, pj, 0)
        prefetch(IE, pj, 0)  # also TE[pj] (same line in the event loop)


@kernel
def run_events(P, img, mass, kind, tracer_id, count, IE, TE, head, nxt, prv, m, L, w,
               QI, sh_id, sh_key, bhead, qs, t_last, fast,
               tracers, mass0,
               alpha_gg, alpha_tg, t_c, collapse_dt, collapse_count,
               g, counters,
               out_tracer, out_time, out_pos, out_vpre, out_vpost, out_tphys, n_out_start,
               tracer_rows, quota, collision_stop, gas_collision_stop, t_stop_md, t_stop_phys):
    """Process events until a stop condition; returns the number of filled output rows.

    The gas's events and, if there are test particles (``tracers``: a :data:`TracerArrays`
    of their arrays, None without them), theirs, in one time order (a gas event first on a
    tie).  ``tracers is None`` is decided when the kernel is compiled (Numba prunes those
    branches for a None argument), so the loop of a gas without test particles carries none
    of their code.  A tracer emits a row for each collision
    until it has emitted ``quota`` (``tracer_rows[tid]`` counts them): the counted
    sequences are selected by count, not by a common stopping time, so no tracer's last
    flight is cut short (a common stop biases the completed flights short by
    1/(flights)).  Tracers past their quota keep moving and colliding, silently.

    Stops before the first event that would (i) make the total number of collisions
    exceed ``collision_stop`` or the gas-gas collisions exceed ``gas_collision_stop``,
    (ii) fall after MD time ``t_stop_md`` or physical time ``t_stop_phys`` (then G_T is
    set to that time), or (iii) need more output rows than the buffers hold.  Failures
    set C_STATUS; the state is consistent (every particle has its predicted event) on
    return.
    """
    cap = out_tracer.shape[0]
    nout = n_out_start
    if tracers is not None:
        TP = tracers.TP
        timg = tracers.timg
        TIE = tracers.TIE
        TTE = tracers.TTE
        thead = tracers.thead
        tnxt = tracers.tnxt
        tprv = tracers.tprv
        TQI = tracers.TQI
        tsh_id = tracers.tsh_id
        tsh_key = tracers.tsh_key
        tbhead = tracers.tbhead
        tqs = tracers.tqs
        tqg = tracers.tqg
        tt_last = tracers.tt_last
        tfast = tracers.tfast
    counters[C_STATUS] = OK
    tlim = min(t_stop_md, g[G_TM0] + (t_stop_phys - g[G_TP0]) / g[G_LAMBDA])
    while True:
        i = cq_top(TE, QI, sh_id, sh_key, bhead, qs, g)
        t = TE[i, T_EV] if i >= 0 else np.inf
        k = -1
        if tracers is not None:
            kt = cq_top(TTE, TQI, tsh_id, tsh_key, tbhead, tqs, tqg)
            # the test particle first only if strictly earlier (or its time is NaN)
            if kt >= 0 and t == t and not (TTE[kt, T_EV] >= t):
                k = kt
                t = TTE[kt, T_EV]
        if i < 0 and k < 0:
            # nothing can happen any more (every particle at rest and alone)
            if tlim < np.inf:
                _integrate_to(tlim, g)
                _integrate_tracers_to(tlim, g)
                g[G_T] = tlim
            break
        if k < 0:
            _prefetch_next(P, IE, sh_id, qs)
            cq_prefetch_walk(IE, TE, QI, bhead, qs, P, IE, count, QI)
        elif tracers is not None:
            # the same hints for the test particles' queue; their partners are gas spheres
            _prefetch_next(TP, TIE, tsh_id, tqs)
            cq_prefetch_walk(TIE, TTE, TQI, tbhead, tqs, P, P, count, P)
        if not (t >= g[G_T]):
            _fail(counters, NONFINITE, i if k < 0 else k, -1, 0 if k < 0 else 1)
            break
        if t > tlim:
            _integrate_to(tlim, g)
            _integrate_tracers_to(tlim, g)
            g[G_T] = tlim
            break
        if (counters[C_COLL_GG] + counters[C_COLL_TG] >= collision_stop
                or counters[C_COLL_GG] >= gas_collision_stop):
            break
        if nout + 2 > cap:
            break
        counters[C_EVENTS] += 1
        if tracers is not None:
            if k >= 0:
                # ------------------------------------------------ a test particle's event
                counters[C_T_EVENTS] += 1
                et = TIE[k, E_TYPE]
                if et == CROSSING:
                    face = TIE[k, E_PARTNER]
                    counters[C_T_CROSS] += 1
                    cross_face(k, t, face, TP, timg, TIE, thead, tnxt, tprv, m, L)
                    predict_tracer_after_crossing(k, t, face, TP, TIE, TTE, P, count, head, nxt,
                                                  m, L, w)
                    cq_update(k, TTE, TQI, tsh_id, tsh_key, tbhead, tqs, tqg)
                    continue
                j = np.int64(TIE[k, E_PARTNER])
                if et != COLLISION or count[j] != TIE[k, E_PCOUNT]:
                    counters[C_T_STALE] += 1
                    predict_tracer_full(k, t, TP, TIE, TTE, P, count, head, nxt, m, L, w)
                    cq_update(k, TTE, TQI, tsh_id, tsh_key, tbhead, tqs, tqg)
                    continue
                g[G_T] = t
                _integrate_tracers_to(t, g)
                dtk = t - TP[k, P_T]
                for a in range(3):
                    TP[k, a] += TP[k, P_V + a] * dtk
                TP[k, P_T] = t
                # the gas sphere where it is now, without moving it (the gas does not feel k)
                dtj = t - P[j, P_T]
                n0, n1, n2, dist = contact_normal(TP[k, 0] - (P[j, 0] + P[j, 4] * dtj),
                                                  TP[k, 1] - (P[j, 1] + P[j, 5] * dtj),
                                                  TP[k, 2] - (P[j, 2] + P[j, 6] * dtj), L)
                s = TP[k, P_R] + P[j, P_R]
                if dist < s * (1.0 - 1e-6):
                    _fail(counters, OVERLAP, k, j, 1)
                    break
                if t - tt_last[k] < collapse_dt and \
                        mass[j] * (1.0 + alpha_tg) >= mass[j] + mass0:
                    # A squeeze: the binary rule turns the test particle back (m/(m + m0)
                    # (1 + alpha0) >= 1), and between gas spheres that do not feel it, closing
                    # in, it would collide ever faster without end.  A contact within
                    # collapse_dt of its previous collision passes into the sphere instead
                    # (and counts as its last contact: the overlap it starts is explained).
                    counters[C_T_SQUEEZES] += 1
                    tt_last[k] = t
                    TIE[k, X_PARTNER] = j
                    TIE[k, X_PCOUNT] = count[j]
                    predict_tracer_full(k, t, TP, TIE, TTE, P, count, head, nxt, m, L, w)
                    cq_update(k, TTE, TQI, tsh_id, tsh_key, tbhead, tqs, tqg)
                    continue
                gn = _normal_speed(TP, k, P, j, n0, n1, n2)
                a0, elastic = tc_restitution(alpha_tg, t, t_c, tt_last[k], t_last[j])
                if elastic:
                    counters[C_ELASTIC_TC] += 1
                watch_collapse(k, t, tt_last, tfast, collapse_dt)
                dp = normal_impulse(mass0, mass[j], a0, gn)
                row = tracer_rows[k] < quota
                if row:
                    tracer_rows[k] += 1
                    _row_before(nout, k, t, TP, timg, k, L, g, out_tracer, out_time, out_pos,
                                out_vpre, out_tphys)
                e0 = TP[k, 4] ** 2 + TP[k, 5] ** 2 + TP[k, 6] ** 2
                sk = dp / mass0
                TP[k, 4] -= sk * n0
                TP[k, 5] -= sk * n1
                TP[k, 6] -= sk * n2
                e1 = TP[k, 4] ** 2 + TP[k, 5] ** 2 + TP[k, 6] ** 2
                g[G_E_TEST] += 0.5 * mass0 * (e1 - e0)
                g[G_VIRIAL_TR] += s * abs(dp)
                if row:
                    _row_after(nout, TP, k, out_vpost)
                    nout += 1
                counters[C_COLL_TG] += 1
                TIE[k, X_PARTNER] = j
                TIE[k, X_PCOUNT] = count[j]
                predict_tracer_full(k, t, TP, TIE, TTE, P, count, head, nxt, m, L, w)
                cq_update(k, TTE, TQI, tsh_id, tsh_key, tbhead, tqs, tqg)
                if tfast[k] > collapse_count:
                    _fail(counters, COLLAPSE, k, j, 1)
                    break
                continue
        # ------------------------------------------------------------ a gas event
        et = IE[i, E_TYPE]
        if et == CROSSING:
            face = IE[i, E_PARTNER]
            counters[C_CROSS] += 1
            cross_face(i, t, face, P, img, IE, head, nxt, prv, m, L)
            if predict_after_crossing(i, t, face, P, kind, count, IE, TE, head, nxt, m, L, w):
                counters[C_FULL_SCANS] += 1
            cq_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)
            if tracers is not None:
                # the test particles that have just become i's neighbours
                lo0, hi0, lo1, hi1, lo2, hi2 = slab_ahead(face)
                counters[C_T_RETESTS] += retest_tracers(
                    i, t, P, IE, count, lo0, hi0, lo1, hi1, lo2, hi2, TP, TIE, TTE, thead,
                    tnxt, m, L, TQI, tsh_id, tsh_key, tbhead, tqs, tqg)
        elif et == COLLISION:
            j = np.int64(IE[i, E_PARTNER])
            if count[j] != IE[i, E_PCOUNT]:
                counters[C_STALE] += 1
                counters[C_FULL_SCANS] += 1
                predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w)
                cq_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)
                continue
            g[G_T] = t
            _integrate_to(t, g)
            # advance both to contact
            for a in range(3):
                P[i, a] += P[i, P_V + a] * (t - P[i, P_T])
                P[j, a] += P[j, P_V + a] * (t - P[j, P_T])
            P[i, P_T] = t
            P[j, P_T] = t
            n0, n1, n2, dist = contact_normal(P[i, 0] - P[j, 0], P[i, 1] - P[j, 1],
                                              P[i, 2] - P[j, 2], L)
            sij = P[i, P_R] + P[j, P_R]
            if dist < sij * (1.0 - 1e-6):
                _fail(counters, OVERLAP, i, j, 0)
                break
            gn = _normal_speed(P, i, P, j, n0, n1, n2)
            tracer_pair = kind[i] == 1 or kind[j] == 1
            a_ij, elastic = tc_restitution(alpha_tg if tracer_pair else alpha_gg, t, t_c,
                                           t_last[i], t_last[j])
            if elastic:
                counters[C_ELASTIC_TC] += 1
            watch_collapse(i, t, t_last, fast, collapse_dt)
            watch_collapse(j, t, t_last, fast, collapse_dt)
            mi = mass[i]
            mj = mass[j]
            dp = normal_impulse(mi, mj, a_ij, gn)  # momentum given by j to i is -dp n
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
                    _row_before(nout, tid, t, P, img, p, L, g, out_tracer, out_time, out_pos,
                                out_vpre, out_tphys)
                    nout += 1
            ei = 0.5 * mi * (P[i, 4] ** 2 + P[i, 5] ** 2 + P[i, 6] ** 2)
            ej = 0.5 * mj * (P[j, 4] ** 2 + P[j, 5] ** 2 + P[j, 6] ** 2)
            si = dp / mi
            sj = dp / mj
            P[i, 4] -= si * n0
            P[i, 5] -= si * n1
            P[i, 6] -= si * n2
            P[j, 4] += sj * n0
            P[j, 5] += sj * n1
            P[j, 6] += sj * n2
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
            kr = nout
            if wrote_j:
                kr -= 1
                _row_after(kr, P, j, out_vpost)
            if wrote_i:
                kr -= 1
                _row_after(kr, P, i, out_vpost)
            if tracer_pair:
                counters[C_COLL_TG] += 1
                g[G_VIRIAL_TR] += sij * abs(dp)
            else:
                counters[C_COLL_GG] += 1
            count[i] += 1
            count[j] += 1
            if fast[i] > collapse_count or fast[j] > collapse_count:
                _fail(counters, COLLAPSE, i, j, 0)
                # keep a consistent state: re-predict before leaving
            counters[C_FULL_SCANS] += 2
            predict_full(i, t, P, kind, count, IE, TE, head, nxt, m, L, w)
            # one key at a time: the queue must be consistent before the next key changes
            cq_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)
            predict_full(j, t, P, kind, count, IE, TE, head, nxt, m, L, w)
            cq_update(j, TE, QI, sh_id, sh_key, bhead, qs, g)
            if tracers is not None:
                # both spheres turned: the test particles around them learn their new paths
                for side in range(2):
                    p = i if side == 0 else j
                    counters[C_T_RETESTS] += retest_tracers(
                        p, t, P, IE, count, -1, 1, -1, 1, -1, 1, TP, TIE, TTE, thead, tnxt,
                        m, L, TQI, tsh_id, tsh_key, tbhead, tqs, tqg)
            if counters[C_STATUS] != OK:
                break
            if g[G_E_GAS] + g[G_E_TR] < g[G_RESCALE_AT] * g[G_E_REF]:
                if not (g[G_E_GAS] + g[G_E_TR] > 1e-300 * g[G_E_REF]):
                    # nothing left to rescale: the gas has collapsed to rest
                    _fail(counters, COLLAPSE, i, j, 0)
                    break
                # the rescale depends on the gas alone; the test particles follow it
                shifted, lam, s0, s1, s2 = _rescale(t, P, mass, kind, TE, t_last, g, counters)
                if tracers is not None:
                    _integrate_tracers_to(t, g)
                    _rescale_tracers(t, lam, s0, s1, s2, TP, TTE, tt_last, mass0, g)
                if shifted:
                    initialise_events(P, kind, count, IE, TE, head, nxt, m, L, w, t,
                                      QI, sh_id, sh_key, bhead, qs, g, counters)
                    if tracers is not None:
                        initialise_tracer_events(TP, TIE, TTE, P, count, head, nxt, m, L, w,
                                                 t, TQI, tsh_id, tsh_key, tbhead, tqs, tqg,
                                                 counters)
                else:
                    cq_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters)
                    if tracers is not None:
                        cq_build(t, TTE, TQI, tsh_id, tsh_key, tbhead, tqs, tqg, counters)
                tlim = min(t_stop_md, g[G_TM0] + (t_stop_phys - g[G_TP0]) / g[G_LAMBDA])
        else:
            # nothing can happen to this particle (at rest and alone): out of the queue
            cq_remove(i, QI, sh_id, sh_key, bhead, qs)
    return nout


#: The test-particle arrays of an ``EDMDState``, handed to :func:`run_events` as one
#: named tuple (``tracers``), by name.
TRACER_ARRAYS = ("TP", "timg", "TIE", "TTE", "thead", "tnxt", "tprv", "TQI", "tsh_id", "tsh_key",
                 "tbhead", "tqs", "tqg", "tt_last", "tfast")
TracerArrays = namedtuple("TracerArrays", TRACER_ARRAYS)


def run_events_arguments(state, *, alpha_gg, alpha_tg, t_c, collapse_dt, collapse_count,
                         out, out_tphys, quota, collision_stop, gas_collision_stop, t_stop_md,
                         t_stop_phys) -> dict:
    """The arguments of :func:`run_events`, by name and in its order, from an ``EDMDState``.

    ``out``: the :class:`analysis.CollisionEvents` buffer the rows go to (its
    ``tracer``, ``time``, ``position``, ``v_pre``, ``v_post``), ``out_tphys`` the
    (rows,) physical times beside it; the rows are written from the first.  ``tracers``
    is None without test particles.  Call as
    ``run_events(*run_events_arguments(...).values())``.
    """
    st = state
    tracers = (TracerArrays(**{name: getattr(st, name) for name in TRACER_ARRAYS})
               if st.n_test else None)
    return dict(
        P=st.P, img=st.img, mass=st.mass, kind=st.kind, tracer_id=st.tracer_id,
        count=st.count, IE=st.IE, TE=st.TE, head=st.head, nxt=st.nxt, prv=st.prv,
        m=st.m, L=st.L, w=st.w, QI=st.QI, sh_id=st.sh_id, sh_key=st.sh_key,
        bhead=st.bhead, qs=st.qs, t_last=st.t_last, fast=st.fast,
        tracers=tracers, mass0=st.mass0,
        alpha_gg=float(alpha_gg), alpha_tg=float(alpha_tg), t_c=float(t_c),
        collapse_dt=float(collapse_dt), collapse_count=int(collapse_count),
        g=st.g, counters=st.counters,
        out_tracer=out.tracer, out_time=out.time, out_pos=out.position, out_vpre=out.v_pre,
        out_vpost=out.v_post, out_tphys=out_tphys, n_out_start=0,
        tracer_rows=st.tracer_rows, quota=int(quota), collision_stop=int(collision_stop),
        gas_collision_stop=int(gas_collision_stop), t_stop_md=float(t_stop_md),
        t_stop_phys=float(t_stop_phys))
