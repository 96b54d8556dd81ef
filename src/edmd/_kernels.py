"""Numba kernels of the event-driven hard-sphere MD (private; see ``edmd.simulation``).

Event scheme (one event per particle, indexed 4-ary min-heap)
-------------------------------------------------------------
Every particle ``i`` holds exactly one pending event, its earliest predicted
one: a collision with a partner ``p`` (``ev_type = COLLISION``) or the
crossing of a face of its cell (``CROSSING``).  ``ev_pcount[i]`` stores the
partner's event counter at prediction time; the event is stale (and is simply
re-predicted when it reaches the top of the heap) if the partner has collided
since.  The heap holds the particles ordered by ``ev_time``.

Particles are advanced lazily ("particle time"): ``pos[i]`` is the position
at the particle's own time ``tloc[i]`` and is moved only when ``i`` takes part
in an event.  ``pos`` stays in [0, L) up to round-off; ``img`` counts box
crossings, so the unwrapped position is ``pos + L*img``.

Besides its event a particle keeps ``best_*``: the earliest collision found in
its last full 27-cell scan.  A crossing then needs only the 9 new cells ahead
of it, as long as that stored collision is still valid; otherwise (partner
changed since) the particle rescans all 27 cells.  This keeps every future
collision known to at least one of its two particles: the one that scanned
last (with the other's current trajectory) found it, and anything it forgot
is later than its stored best.

Time is MD time.  Rescaling all velocities by lambda at time t maps every
predicted time to t + (t_event - t)/lambda, monotonic, so the heap order is
kept and no event is recomputed.  Physical HCS time: dt_phys = Lambda dt_md
(Lambda = product of the factors so far, NOTES.md).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# The event loop allocates nothing: compiled without the reference-counting
# runtime, so passing the state arrays down the call chain costs no atomic
# increments (with NRT they took a quarter of the run time).
_kernel = nb.njit(cache=True, _nrt=False)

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
N_G = 14

# Indices into the integer counters array.
C_EVENTS = 0       # heap pops (all kinds, stale included)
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
N_C = 11


# The event queue: a 4-ary min-heap of particles keyed by their event time.
# Keys live in the heap array itself (hkey[k] is the time of particle heap[k]),
# so a level costs one cache line of children and no dependent load; four
# children per node halve the depth of a binary heap.  ev_time[i] is the same
# time indexed by particle.


@_kernel
def heap_sift_up(heap, hkey, hpos, k):
    i = heap[k]
    key = hkey[k]
    while k > 0:
        parent = (k - 1) >> 2
        if key < hkey[parent]:
            p = heap[parent]
            heap[k] = p
            hkey[k] = hkey[parent]
            hpos[p] = k
            k = parent
        else:
            break
    heap[k] = i
    hkey[k] = key
    hpos[i] = k


@_kernel
def heap_sift_down(heap, hkey, hpos, k):
    n = heap.shape[0]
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
            hpos[h] = k
            k = best
        else:
            break
    heap[k] = i
    hkey[k] = key
    hpos[i] = k


@_kernel
def heap_update(heap, hkey, hpos, ev_time, i):
    """Give particle i the key ev_time[i] and restore the heap order."""
    k = hpos[i]
    old = hkey[k]
    hkey[k] = ev_time[i]
    if ev_time[i] < old:
        heap_sift_up(heap, hkey, hpos, k)
    else:
        heap_sift_down(heap, hkey, hpos, k)


@_kernel
def heap_build(heap, hkey, hpos, ev_time):
    n = heap.shape[0]
    for i in range(n):
        heap[i] = i
        hkey[i] = ev_time[i]
        hpos[i] = i
    for k in range((n - 2) // 4, -1, -1):
        heap_sift_down(heap, hkey, hpos, k)


@_kernel
def cell_index(x, w, m):
    c = int(x / w)
    if c < 0:
        c = 0
    elif c >= m:
        c = m - 1
    return c


@_kernel
def build_cells(pos, w, m, cell, head, nxt, prv):
    head[:] = -1
    n = pos.shape[0]
    for i in range(n):
        cx = cell_index(pos[i, 0], w, m)
        cy = cell_index(pos[i, 1], w, m)
        cz = cell_index(pos[i, 2], w, m)
        c = (cx * m + cy) * m + cz
        cell[i, 0] = cx
        cell[i, 1] = cy
        cell[i, 2] = cz
        cell[i, 3] = c
        prv[i] = -1
        nxt[i] = head[c]
        if head[c] >= 0:
            prv[head[c]] = i
        head[c] = i


@_kernel
def _cell_remove(i, cell, head, nxt, prv):
    c = cell[i, 3]
    if prv[i] >= 0:
        nxt[prv[i]] = nxt[i]
    else:
        head[c] = nxt[i]
    if nxt[i] >= 0:
        prv[nxt[i]] = prv[i]


@_kernel
def _cell_insert(i, c, cell, head, nxt, prv):
    cell[i, 3] = c
    prv[i] = -1
    nxt[i] = head[c]
    if head[c] >= 0:
        prv[head[c]] = i
    head[c] = i


@_kernel
def _scan(i, t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L,
          lo0, hi0, lo1, hi1, lo2, hi2, tmin, pmin):
    """Earliest collision of ``i`` after ``t`` with particles in a block of neighbour cells.

    The block is given as offsets ``lo_k..hi_k`` along the three axes, relative to
    ``i``'s cell.
    Returns (time from t, partner) improved over (tmin, pmin).
    """
    cx = cell[i, 0]
    cy = cell[i, 1]
    cz = cell[i, 2]
    dti = t - tloc[i]
    xi0 = pos[i, 0] + vel[i, 0] * dti
    xi1 = pos[i, 1] + vel[i, 1] * dti
    xi2 = pos[i, 2] + vel[i, 2] * dti
    vi0 = vel[i, 0]
    vi1 = vel[i, 1]
    vi2 = vel[i, 2]
    ri = rad[i]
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
            for dz in range(lo2, hi2 + 1):
                nz = cz + dz
                sz = 0.0
                if nz < 0:
                    nz += m
                    sz = -L
                elif nz >= m:
                    nz -= m
                    sz = L
                j = head[(nx * m + ny) * m + nz]
                while j >= 0:
                    if j != i and not (ki == 1 and kind[j] == 1):
                        dtj = t - tloc[j]
                        d0 = pos[j, 0] + vel[j, 0] * dtj + sx - xi0
                        d1 = pos[j, 1] + vel[j, 1] * dtj + sy - xi1
                        d2 = pos[j, 2] + vel[j, 2] * dtj + sz - xi2
                        u0 = vel[j, 0] - vi0
                        u1 = vel[j, 1] - vi1
                        u2 = vel[j, 2] - vi2
                        b = d0 * u0 + d1 * u1 + d2 * u2
                        if b < 0.0:
                            s = ri + rad[j]
                            q = d0 * d0 + d1 * d1 + d2 * d2 - s * s
                            u2s = u0 * u0 + u1 * u1 + u2 * u2
                            disc = b * b - u2s * q
                            if disc > 0.0:
                                tau = q / (-b + math.sqrt(disc))
                                if tau < 0.0:
                                    tau = 0.0  # round-off overlap while approaching: now
                                if tau < tmin:
                                    tmin = tau
                                    pmin = j
                    j = nxt[j]
    return tmin, pmin


@_kernel
def _crossing(i, t, pos, vel, tloc, cell, m, w):
    """Time from t to the exit of ``i`` from its cell, and the face code axis*2 + (v > 0)."""
    cc0 = cell[i, 0]
    cc1 = cell[i, 1]
    cc2 = cell[i, 2]
    dti = t - tloc[i]
    best = np.inf
    code = -1
    for a in range(3):
        cc = cc0 if a == 0 else (cc1 if a == 1 else cc2)
        v = vel[i, a]
        x = pos[i, a] + v * dti
        if v > 0.0:
            tau = ((cc + 1) * w - x) / v
            face = 2 * a + 1
        elif v < 0.0:
            tau = (cc * w - x) / v
            face = 2 * a
        else:
            continue
        if tau < 0.0:
            tau = 0.0
        if tau < best:
            best = tau
            code = face
    return best, code


@_kernel
def _set_event(i, t, tcoll, partner, tcross, face, ev_time, ev_type, ev_partner, ev_pcount,
               count):
    if partner >= 0 and tcoll <= tcross:
        ev_time[i] = t + tcoll
        ev_type[i] = COLLISION
        ev_partner[i] = partner
        ev_pcount[i] = count[partner]
    elif face >= 0:
        ev_time[i] = t + tcross
        ev_type[i] = CROSSING
        ev_partner[i] = face
        ev_pcount[i] = 0
    else:
        ev_time[i] = np.inf
        ev_type[i] = NO_EVENT
        ev_partner[i] = -1
        ev_pcount[i] = 0


@_kernel
def predict_full(i, t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L, w, count,
                 ev_time, ev_type, ev_partner, ev_pcount, best_time, best_partner, best_pcount):
    tcoll, p = _scan(i, t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L,
                     -1, 1, -1, 1, -1, 1, np.inf, -1)
    if p >= 0:
        best_time[i] = t + tcoll
        best_partner[i] = p
        best_pcount[i] = count[p]
    else:
        best_time[i] = np.inf
        best_partner[i] = -1
        best_pcount[i] = 0
    tcross, face = _crossing(i, t, pos, vel, tloc, cell, m, w)
    _set_event(i, t, tcoll, p, tcross, face, ev_time, ev_type, ev_partner, ev_pcount, count)


@_kernel
def predict_after_crossing(i, t, face, pos, vel, tloc, rad, kind, cell, head, nxt, m, L, w,
                           count, ev_time, ev_type, ev_partner, ev_pcount,
                           best_time, best_partner, best_pcount):
    """Re-predict ``i`` after it entered a new cell through ``face``; True if a full scan was needed."""
    # No stored collision means none with any old neighbour: nothing was forgotten.
    p = best_partner[i]
    if p >= 0 and count[p] != best_pcount[i]:
        predict_full(i, t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L, w, count,
                     ev_time, ev_type, ev_partner, ev_pcount, best_time, best_partner, best_pcount)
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
    tstored = best_time[i] - t
    if tstored < 0.0:
        tstored = 0.0
    tcoll, q = _scan(i, t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L,
                     lo0, hi0, lo1, hi1, lo2, hi2, tstored, p)
    if q != p:
        best_time[i] = t + tcoll
        best_partner[i] = q
        best_pcount[i] = count[q]
    tcross, fc = _crossing(i, t, pos, vel, tloc, cell, m, w)
    _set_event(i, t, tcoll, q, tcross, fc, ev_time, ev_type, ev_partner, ev_pcount, count)
    return False


@_kernel
def initialise_events(pos, vel, tloc, rad, kind, cell, head, nxt, m, L, w, count, t,
                      ev_time, ev_type, ev_partner, ev_pcount, best_time, best_partner,
                      best_pcount, heap, hkey, hpos):
    for i in range(pos.shape[0]):
        predict_full(i, t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L, w, count,
                     ev_time, ev_type, ev_partner, ev_pcount, best_time, best_partner, best_pcount)
    heap_build(heap, hkey, hpos, ev_time)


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
def _rescale(t, pos, vel, tloc, mass, kind, ev_time, best_time, t_last, heap, hkey, g, counters):
    """Multiply every velocity by lambda so that the kinetic energy is E_ref again."""
    n = pos.shape[0]
    for i in range(n):
        dt = t - tloc[i]
        pos[i, 0] += vel[i, 0] * dt
        pos[i, 1] += vel[i, 1] * dt
        pos[i, 2] += vel[i, 2] * dt
        tloc[i] = t
    eg, et = kinetic_energies(vel, mass, kind)
    lam = math.sqrt(g[G_E_REF] / (eg + et))
    inv = 1.0 / lam
    for i in range(n):
        vel[i, 0] *= lam
        vel[i, 1] *= lam
        vel[i, 2] *= lam
        if ev_time[i] < np.inf:
            ev_time[i] = t + (ev_time[i] - t) * inv
        if best_time[i] < np.inf:
            best_time[i] = t + (best_time[i] - t) * inv
        t_last[i] = t - (t - t_last[i]) * inv
    for k in range(n):
        hkey[k] = ev_time[heap[k]]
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
        px += mass[i] * vel[i, 0]
        py += mass[i] * vel[i, 1]
        pz += mass[i] * vel[i, 2]
        mt += mass[i]
    eg, et = kinetic_energies(vel, mass, kind)
    drift = (px * px + py * py + pz * pz) / mt
    shifted = drift > 1e-20 * 2.0 * (eg + et)
    if shifted:
        for i in range(n):
            vel[i, 0] -= px / mt
            vel[i, 1] -= py / mt
            vel[i, 2] -= pz / mt
        eg, et = kinetic_energies(vel, mass, kind)
    g[G_E_GAS] = eg
    g[G_E_TR] = et
    counters[C_RESCALES] += 1
    return shifted


@_kernel
def run_events(pos, img, vel, tloc, mass, rad, kind, tracer_id, count,
               cell, head, nxt, prv, m, L, w,
               ev_time, ev_type, ev_partner, ev_pcount, best_time, best_partner, best_pcount,
               heap, hkey, hpos, t_last, fast,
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
        i = heap[0]
        t = ev_time[i]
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
        et = ev_type[i]
        if et == COLLISION:
            j = ev_partner[i]
            if count[j] != ev_pcount[i]:
                counters[C_STALE] += 1
                counters[C_FULL_SCANS] += 1
                predict_full(i, t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L, w, count,
                             ev_time, ev_type, ev_partner, ev_pcount, best_time, best_partner,
                             best_pcount)
                heap_update(heap, hkey, hpos, ev_time, i)
                continue
            g[G_T] = t
            _integrate_to(t, g)
            # advance both to contact
            for a in range(3):
                pos[i, a] += vel[i, a] * (t - tloc[i])
                pos[j, a] += vel[j, a] * (t - tloc[j])
            tloc[i] = t
            tloc[j] = t
            d0 = pos[i, 0] - pos[j, 0]
            d1 = pos[i, 1] - pos[j, 1]
            d2 = pos[i, 2] - pos[j, 2]
            d0 -= L * np.rint(d0 / L)
            d1 -= L * np.rint(d1 / L)
            d2 -= L * np.rint(d2 / L)
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            sij = rad[i] + rad[j]
            if dist < sij * (1.0 - 1e-6):
                counters[C_STATUS] = OVERLAP
                counters[C_STATUS_I] = i
                counters[C_STATUS_J] = j
                break
            n0 = d0 / dist
            n1 = d1 / dist
            n2 = d2 / dist
            gn = (vel[i, 0] - vel[j, 0]) * n0 + (vel[i, 1] - vel[j, 1]) * n1 \
                + (vel[i, 2] - vel[j, 2]) * n2
            tracer_pair = kind[i] == 1 or kind[j] == 1
            a_ij = alpha_tg if tracer_pair else alpha_gg
            # TC model (Luding & McNamara): elastic if either collided less than t_c ago
            if t_c > 0.0 and (t - t_last[i] < t_c or t - t_last[j] < t_c):
                a_ij = 1.0
                counters[C_ELASTIC_TC] += 1
            # inelastic-collapse watch: runs of collisions closer than collapse_dt
            for p in (i, j):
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
                        out_pos[nout, a] = pos[p, a] + L * img[p, a]
                        out_vpre[nout, a] = vel[p, a]
                    out_tphys[nout] = g[G_TP0] + g[G_LAMBDA] * (t - g[G_TM0])
                    nout += 1
            ei = 0.5 * mi * (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
            ej = 0.5 * mj * (vel[j, 0] ** 2 + vel[j, 1] ** 2 + vel[j, 2] ** 2)
            vel[i, 0] -= dp / mi * n0
            vel[i, 1] -= dp / mi * n1
            vel[i, 2] -= dp / mi * n2
            vel[j, 0] += dp / mj * n0
            vel[j, 1] += dp / mj * n1
            vel[j, 2] += dp / mj * n2
            ei2 = 0.5 * mi * (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
            ej2 = 0.5 * mj * (vel[j, 0] ** 2 + vel[j, 1] ** 2 + vel[j, 2] ** 2)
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
                    out_vpost[k, a] = vel[j, a]
            if wrote_i:
                k -= 1
                for a in range(3):
                    out_vpost[k, a] = vel[i, a]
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
            predict_full(i, t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L, w, count,
                         ev_time, ev_type, ev_partner, ev_pcount, best_time, best_partner,
                         best_pcount)
            # one key at a time: the heap must be consistent before the next key changes
            heap_update(heap, hkey, hpos, ev_time, i)
            predict_full(j, t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L, w, count,
                         ev_time, ev_type, ev_partner, ev_pcount, best_time, best_partner,
                         best_pcount)
            heap_update(heap, hkey, hpos, ev_time, j)
            if counters[C_STATUS] != OK:
                break
            if g[G_E_GAS] + g[G_E_TR] < g[G_RESCALE_AT] * g[G_E_REF]:
                if not (g[G_E_GAS] + g[G_E_TR] > 1e-300 * g[G_E_REF]):
                    # nothing left to rescale: the gas has collapsed to rest
                    counters[C_STATUS] = COLLAPSE
                    counters[C_STATUS_I] = i
                    counters[C_STATUS_J] = j
                    break
                if _rescale(t, pos, vel, tloc, mass, kind, ev_time, best_time, t_last, heap, hkey,
                            g, counters):
                    initialise_events(pos, vel, tloc, rad, kind, cell, head, nxt, m, L, w, count,
                                      t, ev_time, ev_type, ev_partner, ev_pcount, best_time,
                                      best_partner, best_pcount, heap, hkey, hpos)
                tlim = min(t_stop_md, g[G_TM0] + (t_stop_phys - g[G_TP0]) / g[G_LAMBDA])
        elif et == CROSSING:
            counters[C_CROSS] += 1
            face = ev_partner[i]
            a = face >> 1
            up = face & 1
            for b in range(3):
                pos[i, b] += vel[i, b] * (t - tloc[i])
            tloc[i] = t
            c0 = cell[i, 0]
            c1 = cell[i, 1]
            c2 = cell[i, 2]
            ca = c0 if a == 0 else (c1 if a == 1 else c2)
            if up:
                ca += 1
                if ca == m:
                    ca = 0
                    pos[i, a] -= L
                    img[i, a] += 1
            else:
                ca -= 1
                if ca < 0:
                    ca = m - 1
                    pos[i, a] += L
                    img[i, a] -= 1
            if a == 0:
                c0 = ca
            elif a == 1:
                c1 = ca
            else:
                c2 = ca
            _cell_remove(i, cell, head, nxt, prv)
            cell[i, 0] = c0
            cell[i, 1] = c1
            cell[i, 2] = c2
            _cell_insert(i, (c0 * m + c1) * m + c2, cell, head, nxt, prv)
            full = predict_after_crossing(i, t, face, pos, vel, tloc, rad, kind, cell, head, nxt,
                                          m, L, w, count, ev_time, ev_type, ev_partner, ev_pcount,
                                          best_time, best_partner, best_pcount)
            if full:
                counters[C_FULL_SCANS] += 1
            heap_update(heap, hkey, hpos, ev_time, i)
        else:
            # nothing can happen to this particle (at rest and alone): park it
            ev_time[i] = np.inf
            heap_update(heap, hkey, hpos, ev_time, i)
            if ev_time[heap[0]] == np.inf:
                _integrate_to(tlim, g)
                g[G_T] = tlim
                break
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

