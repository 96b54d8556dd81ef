"""Numba kernels of the streaming tracer accumulator (private; see accumulator.py).

State layout (one row per tracer):

``ring[t, C, 3]``
    positions of the last ``C = max(K, N_max) + B`` counted collisions of
    tracer ``t``; collision ``j`` of the tracer (0 = first counted) lives in
    slot ``j mod C`` (``slot_of[t]`` is the next slot).
``lag_sums[t, k-1]``
    sum over the tracer's pairs (r_i, r_{i+k-1}), k = 1..K, of r_i . r_{i+k-1}.
``window_sums[t, g]``
    sum over the tracer's windows of |R_N|^2, N = msd_grid[g].
``sums[t, :]``
    the per-tracer scalar sums, columns named below.

A chunk is folded in tracer by tracer: sort_rows orders (pieces of) it by
tracer with a stable counting sort, checking every row on the way, and
process_sorted then takes each tracer's rows in their time order while the
tracer's counters, sums and ring stay in L1.  Nothing is written to the state
before the whole chunk has been checked, so a bad chunk changes nothing.  Per
event only the cheap statistics are updated (velocities, |r|, tau, histograms,
MSD(t)); the O(K + G) pair and window sums are computed in *super-blocks*:
whenever a tracer completes B = SUPERBLOCK counted collisions (j = B-1, 2B-1,
...), the pairs and windows that END at those B collisions are summed from the
ring in one vectorised pass and added to the tracer's sums.  The super-blocks
are fixed by the tracer's collision index, not by chunk boundaries, and an
unfinished super-block is summed on the fly (without touching the state) when
totals are read.  Per tracer every operation and its order are therefore
independent of how the events were chunked, interleaved or sorted, and totals
are reductions over tracers in index order: any chunking gives bit-identical
results.

Speed notes (measured): no array views, calls with array arguments or
numba-inlined helpers inside the per-event loop (each costs NRT reference
counting per event, ~20x the arithmetic); histogram increments rotate over
HIST_COPIES copies (consecutive events often hit the same bin, and the CPU
mispredicts such store->load dependences).
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic


@intrinsic
def _float_bits(typingctx, x):
    """The IEEE-754 bit pattern of a float64 as int64."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


# Columns of the per-tracer scalar sums.
S_PATH = 0        # sum |r_i|
S_FREE_TIME = 1   # sum tau_i (time between consecutive counted collisions)
S_FREE_TIME2 = 2  # sum tau_i^2
S_COS = 3         # sum cos(theta12) between v_pre and v_post
S_OMEGA = 4       # sum (v2/v1) cos(theta12)
S_V1_OVER_V2 = 5  # sum v1/v2
S_V1 = 6          # sum |v_pre|
S_V2 = 7          # sum |v_post|
S_V1SQ = 8        # sum |v_pre|^2
S_V2SQ = 9        # sum |v_post|^2
S_PATH4 = 10      # sum |r_i|^4 (spread of r^2)
N_SUMS = 11

# Error codes of validate_chunk (index of the first offending row is returned too).
OK = 0
E_TRACER_RANGE = 1
E_TIME_NAN = 2
E_POSITION_NAN = 3
E_VPRE_NAN = 4
E_VPOST_NAN = 5
E_VPRE_ZERO = 6
E_VPOST_ZERO = 7
E_TIME_ORDER = 8


@numba.njit(cache=True)
def validate_chunk(tracer, time, position, v_pre, v_post, n_tracers, last_time):
    """First invalid row of a chunk: (error code, row), (OK, -1) if none.

    Touches no accumulator state: a chunk is either taken whole or refused.
    """
    latest = last_time.copy()
    n = tracer.shape[0]
    for i in range(n):
        t = tracer[i]
        if t < 0 or t >= n_tracers:
            return E_TRACER_RANGE, i
        ti = time[i]
        if not np.isfinite(ti):
            return E_TIME_NAN, i
        s1 = 0.0
        s2 = 0.0
        for c in range(3):
            if not np.isfinite(position[i, c]):
                return E_POSITION_NAN, i
            a = v_pre[i, c]
            b = v_post[i, c]
            if not np.isfinite(a):
                return E_VPRE_NAN, i
            if not np.isfinite(b):
                return E_VPOST_NAN, i
            s1 += a * a
            s2 += b * b
        if s1 == 0.0:
            return E_VPRE_ZERO, i
        if s2 == 0.0:
            return E_VPOST_ZERO, i
        if ti < latest[t]:
            return E_TIME_ORDER, i
        latest[t] = ti
    return OK, -1


# Histogram edge layouts with an O(1) bin lookup.
BINS_GENERAL = 0
BINS_LINEAR = 1
BINS_TABLE = 2


def bins_layout(edges):
    """Lookup structure of a set of histogram edges: (layout, table_bin, table_split).

    layout = [kind, a, b, shift, k0] (float64).
    BINS_TABLE (edges[1] > 0): values below edges[1] are in the first bin; above it,
    the bit pattern of a positive float is monotonic in its value, so
    ``(bits(x) >> shift) - k0`` indexes cells of equal width in log2 x.  shift is
    chosen so that no cell holds more than one edge strictly inside it, and then
    bin(x) = table_bin[cell] + (x >= table_split[cell]), exactly, without branches.
    BINS_LINEAR (equal widths): guess (x - a) * b, corrected against the edges.
    BINS_GENERAL: bisection.
    """
    e = np.asarray(edges, dtype=np.float64)
    n = e.size - 1
    none = (np.zeros(0, np.int64), np.zeros(0, np.float64))
    if e.size > 1 and e[1] > 0:
        bits = e[1:].view(np.int64)
        for mant_bits in range(3, 17):
            shift = 52 - mant_bits
            k = bits >> shift
            k0, k1 = int(k[0]), int(k[-1])
            if k1 - k0 + 1 > 1 << 17:
                break
            inner = bits[(bits & ((1 << shift) - 1)) != 0]
            if inner.size and np.bincount((inner >> shift) - k0).max() > 1:
                continue
            cells = np.arange(k0, k1 + 1, dtype=np.int64)
            lower = (cells << shift).view(np.float64)
            table_bin = np.searchsorted(e, lower, side="right").astype(np.int64)
            table_split = np.full(cells.size, np.inf)
            table_split[(inner >> shift) - k0] = inner.view(np.float64)
            layout = np.array([BINS_TABLE, 0.0, 0.0, shift, k0], dtype=np.float64)
            return layout, table_bin, table_split
    d = np.diff(e)
    if np.allclose(d, d[0], rtol=1e-9, atol=0.0):
        return np.array([BINS_LINEAR, e[0], n / (e[-1] - e[0]), 0, 0], np.float64), *none
    return np.array([BINS_GENERAL, 0, 0, 0, 0], np.float64), *none


@numba.njit(cache=True)
def _bin_index(edges, layout, table_bin, table_split, x):
    """Histogram slot: 0 below edges[0], i+1 for edges[i] <= x < edges[i+1], nb+1 at/above the top.

    The same answer as numpy.searchsorted(edges, x, side="right"), see bins_layout.
    The hot loop (process_sorted) spells the same lookup out inline: a call or a
    numba-inlined function there costs ~20x more (array reference counting per call).
    """
    ne = edges.shape[0]
    kind = layout[0]
    if x < edges[0]:
        b = 0
    elif x >= edges[ne - 1]:
        b = ne
    elif kind == BINS_TABLE and x < edges[1]:
        b = 1
    elif kind == BINS_TABLE:
        cell = (_float_bits(x) >> np.int64(layout[3])) - np.int64(layout[4])
        b = table_bin[cell] + np.int64(x >= table_split[cell])
    elif kind == BINS_GENERAL:
        lo = 0
        n = ne
        while n > 1:
            half = n >> 1
            lo += half * (edges[lo + half] <= x)
            n -= half
        b = lo + 1
    else:
        i = int((x - layout[1]) * layout[2])
        i = min(max(i, 0), ne - 2)
        while edges[i] > x:
            i -= 1
        while edges[i + 1] <= x:
            i += 1
        b = i + 1
    return b


@numba.njit(cache=True)
def bin_indices(edges, layout, table_bin, table_split, x):
    """The histogram slots of an array of values: the lookup of process_sorted, spelled
    out the same way (tests compare it with numpy.searchsorted)."""
    out = np.empty(x.shape[0], np.int64)
    ne = edges.shape[0]
    kind = layout[0]
    shift = np.int64(layout[3])
    k0 = np.int64(layout[4])
    for k in range(x.shape[0]):
        xv = x[k]
        # ---- the lookup, as in process_sorted ----
        if xv < edges[0]:
            b = 0
        elif xv >= edges[ne - 1]:
            b = ne
        elif kind == BINS_TABLE and xv < edges[1]:
            b = 1
        elif kind == BINS_TABLE:
            cell = (_float_bits(xv) >> shift) - k0
            b = table_bin[cell] + np.int64(xv >= table_split[cell])
        else:
            b = _bin_index(edges, layout, table_bin, table_split, xv)
        out[k] = b
    return out


SUPERBLOCK = 128
HIST_COPIES = 8


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def superblock_sums(ring, t, s0, nb, K, msd_grid, lag_out, win_out, scratch):
    """Add to lag_out / win_out the pairs and windows ending at collisions s0 .. s0+nb-1.

    Pairs (r_{jj-m}, r_jj) with jj - m >= 1; windows P_jj - P_{jj-N} with jj >= N.
    Reads the tracer's ring only.  The summation pattern depends on (s0, nb) and the
    data only, never on chunking; fastmath lets LLVM vectorise the window reductions.
    scratch: (7, C) floats.
    """
    C = ring.shape[1]
    G = msd_grid.shape[0]
    hm = C - SUPERBLOCK           # max(K, N_max): history needed before s0
    base = s0 - hm                # collision index of linear slot 0
    lo = base if base > 0 else 0
    end = s0 + nb
    PX = scratch[0]
    PY = scratch[1]
    PZ = scratch[2]
    RX = scratch[3]               # displacements, newest first: RX[end-1-jj] = r_jj
    RY = scratch[4]
    RZ = scratch[5]
    acc = scratch[6]
    # unrolled from the ring in two straight pieces (the ring wraps once at most)
    n_lin = end - lo
    x_lo = lo - base
    first = lo % C
    n1 = C - first if C - first < n_lin else n_lin
    for u in range(n1):
        uu = np.uint64(u)
        src = np.uint64(first) + uu
        dst = np.uint64(x_lo) + uu
        PX[dst] = ring[t, src, 0]
        PY[dst] = ring[t, src, 1]
        PZ[dst] = ring[t, src, 2]
    for u in range(n_lin - n1):
        uu = np.uint64(u)
        dst = np.uint64(x_lo + n1) + uu
        PX[dst] = ring[t, uu, 0]
        PY[dst] = ring[t, uu, 1]
        PZ[dst] = ring[t, uu, 2]
    d_lo = s0 - K + 1
    if d_lo < 1:
        d_lo = 1
    # displacements newest first: RX[y] = r_jj with y = end - 1 - jj
    for u in range(end - d_lo):
        uu = np.uint64(u)
        x = np.uint64(end - 1 - base) - uu
        RX[uu] = PX[x] - PX[x - np.uint64(1)]
        RY[uu] = PY[x] - PY[x - np.uint64(1)]
        RZ[uu] = PZ[x] - PZ[x - np.uint64(1)]
    for m in range(K):
        acc[m] = 0.0
    # lags: for each collision, all its lags at once (contiguous in m, no reduction);
    # two consecutive collisions per pass where both have all K lags (halves the
    # traffic on acc)
    jj = s0 if s0 > 1 else 1
    while jj < end:
        if jj >= K and jj + 1 < end:
            y1 = np.uint64(end - 2 - jj)          # collision jj + 1
            y0 = y1 + np.uint64(1)                # collision jj
            ax = RX[y0]
            ay = RY[y0]
            az = RZ[y0]
            bx = RX[y1]
            by = RY[y1]
            bz = RZ[y1]
            for m in range(K):
                um = np.uint64(m)
                p = y0 + um
                q = y1 + um
                acc[um] += ((ax * RX[p] + ay * RY[p] + az * RZ[p])
                            + (bx * RX[q] + by * RY[q] + bz * RZ[q]))
            jj += 2
        else:
            M = K if K < jj else jj
            y0 = np.uint64(end - 1 - jj)
            dx = RX[y0]
            dy = RY[y0]
            dz = RZ[y0]
            for m in range(M):
                um = np.uint64(m)
                y = y0 + um
                acc[um] += dx * RX[y] + dy * RY[y] + dz * RZ[y]
            jj += 1
    for m in range(K):
        lag_out[m] += acc[m]
    # windows: for each N, a reduction over the collisions
    for g in range(G):
        N = msd_grid[g]
        j_lo = s0 if s0 > N else N
        if j_lo >= end:
            break
        x0 = np.uint64(j_lo - base)
        xn = np.uint64(j_lo - base - N)
        s = 0.0
        for u in range(end - j_lo):
            uu = np.uint64(u)
            a = x0 + uu
            b = xn + uu
            dx = PX[a] - PX[b]
            dy = PY[a] - PY[b]
            dz = PZ[a] - PZ[b]
            s += dx * dx + dy * dy + dz * dz
        win_out[g] += s


@numba.njit(cache=True)
def reduce_pair_sums(selection, counted, ring, lag_sums, msd_grid, window_sums):
    """Totals over the selected tracers (in order) of the lag and window sums,

    each tracer's unfinished super-block included (computed here, state untouched).
    """
    C = ring.shape[1]
    K = lag_sums.shape[1]
    G = msd_grid.shape[0]
    B = SUPERBLOCK
    scratch = np.empty((7, max(C, K)))
    lag_tot = np.zeros(K)
    win_tot = np.zeros(G)
    lag_t = np.empty(K)
    win_t = np.empty(G)
    for ii in range(selection.shape[0]):
        t = selection[ii]
        for m in range(K):
            lag_t[m] = lag_sums[t, m]
        for g in range(G):
            win_t[g] = window_sums[t, g]
        c = counted[t]
        s0 = (c // B) * B
        if c > s0:
            superblock_sums(ring, t, s0, c - s0, K, msd_grid, lag_t, win_t, scratch)
        for m in range(K):
            lag_tot[m] += lag_t[m]
        for g in range(G):
            win_tot[g] += win_t[g]
    return lag_tot, win_tot




# Columns of the packed, tracer-sorted rows of a chunk (sort_rows -> process_sorted).
W_TIME = 0
W_POS = 1         # 1, 2, 3: position
W_COS = 4         # per-event velocity statistics, in the order of the S_* sums
W_OMEGA = 5
W_V1_OVER_V2 = 6
W_V1 = 7
W_V2 = 8
W_V1SQ = 9
W_V2SQ = 10
W_COLUMNS = 11


@numba.njit(cache=True)
def sort_rows(tracer, time, position, v_pre, v_post, a, b, latest, start, fill, packed):
    """Stable counting sort of the rows a..b-1 of a chunk by tracer, checking them on the way.

    Rows of tracer t go to packed[start[t]:start[t+1]] in chunk order (stable, so
    each tracer's time order is kept), with the per-event velocity statistics
    already computed.  Returns False at the first row that validate_chunk would
    refuse (the caller asks it which row and why).  Writes the work arrays only:
    latest (n_tracers,: the last time of every tracer so far, updated), start
    (n_tracers+1,), fill (n_tracers,), packed (>= b - a, W_COLUMNS).
    """
    n_tracers = fill.shape[0]
    for t in range(n_tracers + 1):
        start[t] = 0
    for i in range(a, b):
        t = tracer[i]
        if t < 0 or t >= n_tracers:
            return False
        start[t + 1] += 1
    for t in range(n_tracers):
        start[t + 1] += start[t]
        fill[t] = start[t]
    for i in range(a, b):
        t = tracer[i]
        ti = time[i]
        px = position[i, 0]
        py = position[i, 1]
        pz = position[i, 2]
        ax = v_pre[i, 0]
        ay = v_pre[i, 1]
        az = v_pre[i, 2]
        bx = v_post[i, 0]
        by = v_post[i, 1]
        bz = v_post[i, 2]
        # x - x is 0 for a finite x and NaN otherwise: one test for all ten numbers
        nonfinite = ((ti - ti) + (px - px) + (py - py) + (pz - pz) + (ax - ax) + (ay - ay)
                     + (az - az) + (bx - bx) + (by - by) + (bz - bz))
        v1sq = ax * ax + ay * ay + az * az
        v2sq = bx * bx + by * by + bz * bz
        if nonfinite != 0.0 or v1sq == 0.0 or v2sq == 0.0 or ti < latest[t]:
            return False
        latest[t] = ti
        v1 = np.sqrt(v1sq)
        v2 = np.sqrt(v2sq)
        cos12 = (ax * bx + ay * by + az * bz) / (v1 * v2)
        d = fill[t]
        fill[t] = d + 1
        packed[d, W_TIME] = ti
        packed[d, W_POS] = px
        packed[d, W_POS + 1] = py
        packed[d, W_POS + 2] = pz
        packed[d, W_COS] = cos12
        packed[d, W_OMEGA] = (v2 / v1) * cos12
        packed[d, W_V1_OVER_V2] = v1 / v2
        packed[d, W_V1] = v1
        packed[d, W_V2] = v2
        packed[d, W_V1SQ] = v1sq
        packed[d, W_V2SQ] = v2sq
    return True


@numba.njit(cache=True)
def process_sorted(start, packed, discard,
                   seen, counted, slot_of, last_time, origin_time, origin_pos,
                   ring, lag_sums, msd_grid, window_sums, sums,
                   path_edges, path_layout, path_tbin, path_tsplit, path_hist,
                   time_edges, time_layout, time_tbin, time_tsplit, time_hist,
                   time_grid, next_time, time_r2, time_n):
    """Fold the rows sorted by sort_rows into the per-tracer state, tracer by tracer.

    Per tracer the same operations in the same order as row by row (its rows
    keep their time order), so the sums are bit-identical for any chunking; but
    the tracer's state and ring stay in L1 while its rows are folded in.
    """
    C = ring.shape[1]
    K = lag_sums.shape[1]
    B = SUPERBLOCK
    scratch = np.empty((7, max(C, K)))
    GT = time_grid.shape[0]
    n_tracers = seen.shape[0]
    ph = np.zeros((HIST_COPIES, path_hist.shape[0]), np.int64)
    th = np.zeros((HIST_COPIES, time_hist.shape[0]), np.int64)
    path_ne = path_edges.shape[0]
    path_table = path_layout[0] == BINS_TABLE
    path_shift = np.int64(path_layout[3])
    path_k0 = np.int64(path_layout[4])
    time_ne = time_edges.shape[0]
    time_table = time_layout[0] == BINS_TABLE
    time_shift = np.int64(time_layout[3])
    time_k0 = np.int64(time_layout[4])
    hc = 0
    for t in range(n_tracers):
        k = start[t]
        kend = start[t + 1]
        if k == kend:
            continue
        sn = seen[t]
        lt = last_time[t]
        while k < kend and sn < discard:
            sn += 1
            lt = packed[k, W_TIME]
            k += 1
        if k < kend:
            j = counted[t]
            slot = slot_of[t]
            s_path = sums[t, S_PATH]
            s_tau = sums[t, S_FREE_TIME]
            s_tau2 = sums[t, S_FREE_TIME2]
            s_cos = sums[t, S_COS]
            s_omega = sums[t, S_OMEGA]
            s_v12 = sums[t, S_V1_OVER_V2]
            s_v1 = sums[t, S_V1]
            s_v2 = sums[t, S_V2]
            s_v1sq = sums[t, S_V1SQ]
            s_v2sq = sums[t, S_V2SQ]
            s_path4 = sums[t, S_PATH4]
            if j > 0:
                ps = slot - 1 if slot > 0 else C - 1
                qx = ring[t, ps, 0]
                qy = ring[t, ps, 1]
                qz = ring[t, ps, 2]
            else:
                qx = 0.0
                qy = 0.0
                qz = 0.0
            sn += kend - k
            while k < kend:
                ti = packed[k, W_TIME]
                px = packed[k, W_POS]
                py = packed[k, W_POS + 1]
                pz = packed[k, W_POS + 2]
                s_cos += packed[k, W_COS]
                s_omega += packed[k, W_OMEGA]
                s_v12 += packed[k, W_V1_OVER_V2]
                s_v1 += packed[k, W_V1]
                s_v2 += packed[k, W_V2]
                s_v1sq += packed[k, W_V1SQ]
                s_v2sq += packed[k, W_V2SQ]
                if j == 0:
                    origin_time[t] = ti
                    origin_pos[t, 0] = px
                    origin_pos[t, 1] = py
                    origin_pos[t, 2] = pz
                else:
                    rx = px - qx
                    ry = py - qy
                    rz = pz - qz
                    r2 = rx * rx + ry * ry + rz * rz
                    rr = np.sqrt(r2)
                    tau = ti - lt
                    s_path += rr
                    s_path4 += r2 * r2
                    s_tau += tau
                    s_tau2 += tau * tau
                    if rr < path_edges[0]:
                        bp = 0
                    elif rr >= path_edges[path_ne - 1]:
                        bp = path_ne
                    elif path_table and rr < path_edges[1]:
                        bp = 1
                    elif path_table:
                        cell = (_float_bits(rr) >> path_shift) - path_k0
                        bp = path_tbin[cell] + np.int64(rr >= path_tsplit[cell])
                    else:
                        bp = _bin_index(path_edges, path_layout, path_tbin, path_tsplit, rr)
                    ph[hc, bp] += 1
                    if tau < time_edges[0]:
                        bt = 0
                    elif tau >= time_edges[time_ne - 1]:
                        bt = time_ne
                    elif time_table and tau < time_edges[1]:
                        bt = 1
                    elif time_table:
                        cell = (_float_bits(tau) >> time_shift) - time_k0
                        bt = time_tbin[cell] + np.int64(tau >= time_tsplit[cell])
                    else:
                        bt = _bin_index(time_edges, time_layout, time_tbin, time_tsplit, tau)
                    th[hc, bt] += 1
                    hc = (hc + 1) & (HIST_COPIES - 1)
                    if GT > 0:
                        g = next_time[t]
                        t0 = origin_time[t]
                        rel = ti - t0
                        while g < GT and time_grid[g] <= rel:
                            f = (time_grid[g] - (lt - t0)) / tau
                            ex = qx + f * rx - origin_pos[t, 0]
                            ey = qy + f * ry - origin_pos[t, 1]
                            ez = qz + f * rz - origin_pos[t, 2]
                            time_r2[t, g] = ex * ex + ey * ey + ez * ez
                            time_n[t, g] = j if time_grid[g] == rel else j - 1
                            g += 1
                        next_time[t] = g
                ring[t, slot, 0] = px
                ring[t, slot, 1] = py
                ring[t, slot, 2] = pz
                qx = px
                qy = py
                qz = pz
                lt = ti
                j += 1
                slot += 1
                if slot == C:
                    slot = 0
                if j % B == 0:
                    superblock_sums(ring, t, j - B, B, K, msd_grid, lag_sums[t],
                                    window_sums[t], scratch)
                k += 1
            counted[t] = j
            slot_of[t] = slot
            sums[t, S_PATH] = s_path
            sums[t, S_FREE_TIME] = s_tau
            sums[t, S_FREE_TIME2] = s_tau2
            sums[t, S_COS] = s_cos
            sums[t, S_OMEGA] = s_omega
            sums[t, S_V1_OVER_V2] = s_v12
            sums[t, S_V1] = s_v1
            sums[t, S_V2] = s_v2
            sums[t, S_V1SQ] = s_v1sq
            sums[t, S_V2SQ] = s_v2sq
            sums[t, S_PATH4] = s_path4
        seen[t] = sn
        last_time[t] = lt
    for c in range(HIST_COPIES):
        for b in range(path_hist.shape[0]):
            path_hist[b] += ph[c, b]
        for b in range(time_hist.shape[0]):
            time_hist[b] += th[c, b]
