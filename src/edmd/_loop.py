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

import numpy as np

from analysis.cache_hints import prefetch

from ._cells import cross_face
from ._collision import contact_normal, normal_impulse, tc_restitution, watch_collapse
from ._diagnostics import kinetic_energies
from ._jit import inline, kernel
from ._layout import (C_COLL_GG, C_COLL_TG, C_CROSS, C_ELASTIC_TC, C_EVENTS, C_FULL_SCANS,
                      C_RESCALES, C_STALE, C_STATUS, C_STATUS_I, C_STATUS_J, COLLAPSE,
                      COLLISION, CROSSING, E_PARTNER, E_PCOUNT, E_TYPE, G_E_GAS, G_E_REF,
                      G_E_TR, G_INT_E_GAS, G_INT_E_TR, G_INT_SQRT_E, G_LAMBDA, G_RESCALE_AT,
                      G_T, G_T_E, G_TM0, G_TP0, G_VIRIAL, G_VIRIAL_TR, NONFINITE, OK, OVERLAP,
                      P_R, P_T, P_V, QS_HN, T_BEST, T_EV)
from ._predict import initialise_events, predict_after_crossing, predict_full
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
    return shifted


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
    need more output rows than the buffers hold.  Failures set C_STATUS; the
    state is consistent (every particle has its predicted event) on return.
    """
    cap = out_tracer.shape[0]
    nout = n_out_start
    counters[C_STATUS] = OK
    tlim = min(t_stop_md, g[G_TM0] + (t_stop_phys - g[G_TP0]) / g[G_LAMBDA])
    while True:
        i = cq_top(TE, QI, sh_id, sh_key, bhead, qs, g)
        if i < 0:
            # nothing can happen any more (every particle at rest and alone)
            if tlim < np.inf:
                _integrate_to(tlim, g)
                g[G_T] = tlim
            break
        t = TE[i, T_EV]
        _prefetch_next(P, IE, sh_id, qs)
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
            counters[C_CROSS] += 1
            cross_face(i, t, face, P, img, IE, head, nxt, prv, m, L)
            if predict_after_crossing(i, t, face, P, kind, count, IE, TE, head, nxt, m, L, w):
                counters[C_FULL_SCANS] += 1
            cq_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)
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
                counters[C_STATUS] = OVERLAP
                counters[C_STATUS_I] = i
                counters[C_STATUS_J] = j
                break
            gn = (P[i, 4] - P[j, 4]) * n0 + (P[i, 5] - P[j, 5]) * n1 \
                + (P[i, 6] - P[j, 6]) * n2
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
                    out_tracer[nout] = tid
                    out_time[nout] = t
                    for a in range(3):
                        out_pos[nout, a] = P[p, a] + L * img[p, a]
                        out_vpre[nout, a] = P[p, P_V + a]
                    out_tphys[nout] = g[G_TP0] + g[G_LAMBDA] * (t - g[G_TM0])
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
            cq_update(i, TE, QI, sh_id, sh_key, bhead, qs, g)
            predict_full(j, t, P, kind, count, IE, TE, head, nxt, m, L, w)
            cq_update(j, TE, QI, sh_id, sh_key, bhead, qs, g)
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
                    cq_build(t, TE, QI, sh_id, sh_key, bhead, qs, g, counters)
                tlim = min(t_stop_md, g[G_TM0] + (t_stop_phys - g[G_TP0]) / g[G_LAMBDA])
        else:
            # nothing can happen to this particle (at rest and alone): out of the queue
            cq_remove(i, QI, sh_id, sh_key, bhead, qs)
    return nout


def run_events_arguments(state, *, alpha_gg, alpha_tg, t_c, collapse_dt, collapse_count,
                         out, out_tphys, quota, collision_stop, t_stop_md, t_stop_phys) -> dict:
    """The arguments of :func:`run_events`, by name and in its order, from an ``EDMDState``.

    ``out``: the :class:`analysis.CollisionEvents` buffer the rows go to (its
    ``tracer``, ``time``, ``position``, ``v_pre``, ``v_post``), ``out_tphys`` the
    (rows,) physical times beside it; the rows are written from the first.  Call
    as ``run_events(*run_events_arguments(...).values())``.
    """
    st = state
    return dict(
        P=st.P, img=st.img, mass=st.mass, kind=st.kind, tracer_id=st.tracer_id,
        count=st.count, IE=st.IE, TE=st.TE, head=st.head, nxt=st.nxt, prv=st.prv,
        m=st.m, L=st.L, w=st.w, QI=st.QI, sh_id=st.sh_id, sh_key=st.sh_key,
        bhead=st.bhead, qs=st.qs, t_last=st.t_last, fast=st.fast,
        alpha_gg=float(alpha_gg), alpha_tg=float(alpha_tg), t_c=float(t_c),
        collapse_dt=float(collapse_dt), collapse_count=int(collapse_count),
        g=st.g, counters=st.counters,
        out_tracer=out.tracer, out_time=out.time, out_pos=out.position, out_vpre=out.v_pre,
        out_vpost=out.v_post, out_tphys=out_tphys, n_out_start=0,
        tracer_rows=st.tracer_rows, quota=int(quota), collision_stop=int(collision_stop),
        t_stop_md=float(t_stop_md), t_stop_phys=float(t_stop_phys))
