"""Numba kernel of the accumulator: folding a checked chunk into the per-tracer state.

:func:`fold_rows` takes the rows in chunk order.  Per row it updates, straight in the
tracer's hot record (:mod:`analysis._record`), the cheap statistics (velocities, |r|,
tau) and writes the position into the tracer's buffer;
the free paths and free times go to the histograms in blocks of STATS_BLOCK rows; when
the row completes a super-block, :func:`analysis._kernels_pairs.superblock_sums` adds the
block's pair and window sums.  Per tracer, its rows are taken in their (time) order, so
every per-tracer sum gets the same operations in the same order whatever the chunking or
the interleaving of tracers (the histograms hold integer counts: order-free).

Rows of random tracers miss the caches: the hot record of the row PREFETCH_HOT rows ahead
and the buffer slot of the row PREFETCH_RING rows ahead are prefetched (hints only, no
effect on any value).  The loop has no array views, calls with array arguments or
Numba-inlined helpers per row (each would cost reference counting per row), and indexes
with unsigned integers where a loop should vectorise (signed indices carry wrap-around
code that turns contiguous loads into gathers).
"""

from __future__ import annotations

import numpy as np

from toolchain import jit, prefetch_for_write

from ._kernels_histograms import HIST_COPIES, histogram_add
from ._kernels_pairs import SUPERBLOCK, new_scratch, superblock_sums
from ._record import (H_LAST, H_SEEN, H_SUMS, S_COS, S_FREE_TIME,
                      S_FREE_TIME2, S_OMEGA, S_PATH, S_PATH4, S_V1, S_V1_OVER_V2, S_V1SQ, S_V2,
                      S_V2SQ)

PREFETCH_HOT = 24     # rows ahead whose tracer's hot record is prefetched
PREFETCH_RING = 12    # rows ahead whose tracer's next buffer slot is prefetched
STATS_BLOCK = 256     # rows whose free paths and times are binned in one pass


@jit(error_model="numpy")
def fold_rows(tracer, time, position, v_pre, v_post, discard, hot, hoti, ring, lag_sums,
              msd_grid, window_sums,
              path_edges, path_layout, path_tbin, path_tsplit, path_hist,
              time_edges, time_layout, time_tbin, time_tsplit, time_hist):
    """Fold the rows of a checked chunk into the per-tracer state, in chunk order.

    Per tracer, its rows are taken in their (time) order and every sum gets the same
    operations in the same order, whatever the chunking or the interleaving.  Rows of random
    tracers miss the caches: the state of the rows ahead is prefetched.
    """
    n = tracer.shape[0]
    C = ring.shape[1]
    K = lag_sums.shape[1]
    B = SUPERBLOCK
    hm = C - B
    PX, PY, PZ, RX, RY, RZ, acc = new_scratch(C, K)
    ph = np.zeros((HIST_COPIES, path_hist.shape[0]), np.int64)
    th = np.zeros((HIST_COPIES, time_hist.shape[0]), np.int64)
    hist_r = np.empty(STATS_BLOCK)
    hist_t = np.empty(STATS_BLOCK)
    hist_cells = np.empty(STATS_BLOCK, np.int64)
    ring_flat = ring.reshape((ring.shape[0], C * 3))      # for the cache hints only
    hc = 0
    nh = 0
    for i in range(n):
        # cache hints for the rows ahead (no effect on results)
        if i + PREFETCH_HOT < n:
            tp = tracer[i + PREFETCH_HOT]
            prefetch_for_write(hot, tp, 0)
            prefetch_for_write(hot, tp, 8)
        if i + PREFETCH_RING < n:
            tp = tracer[i + PREFETCH_RING]
            jp = hoti[tp, H_SEEN] - discard
            up = (jp if jp > 0 else 0) & (B - 1)
            sp = hm + up
            prefetch_for_write(ring_flat, tp, 3 * sp - 3)
            prefetch_for_write(ring_flat, tp, 3 * sp + 2)
            if up == B - 1:
                # that row completes a super-block: all of the buffer is read
                for e in range(0, 3 * C, 8):
                    prefetch_for_write(ring_flat, tp, e)
                for e in range(0, K, 8):
                    prefetch_for_write(lag_sums, tp, e)
        ui = np.uint64(i)
        t = tracer[ui]
        ut = np.uint64(t)
        sn = hoti[ut, H_SEEN] + 1
        hoti[ut, H_SEEN] = sn
        ti = time[ui]
        lt = hot[ut, H_LAST]
        hot[ut, H_LAST] = ti
        j = sn - 1 - discard
        if j < 0:
            continue
        ax = v_pre[ui, 0]
        ay = v_pre[ui, 1]
        az = v_pre[ui, 2]
        bx = v_post[ui, 0]
        by = v_post[ui, 1]
        bz = v_post[ui, 2]
        v1sq = ax * ax + ay * ay + az * az
        v2sq = bx * bx + by * by + bz * bz
        v1 = np.sqrt(v1sq)
        v2 = np.sqrt(v2sq)
        w = 1.0 / (v1 * v2)                  # one division for three ratios
        cos12 = (ax * bx + ay * by + az * bz) * w
        hot[ut, H_SUMS + S_COS] += cos12
        hot[ut, H_SUMS + S_OMEGA] += (v2sq * w) * cos12        # (v2 / v1) cos
        hot[ut, H_SUMS + S_V1_OVER_V2] += v1sq * w             # v1 / v2
        hot[ut, H_SUMS + S_V1] += v1
        hot[ut, H_SUMS + S_V2] += v2
        hot[ut, H_SUMS + S_V1SQ] += v1sq
        hot[ut, H_SUMS + S_V2SQ] += v2sq
        px = position[ui, 0]
        py = position[ui, 1]
        pz = position[ui, 2]
        u = j & (B - 1)
        us = np.uint64(hm + u)
        if j > 0:
            qx = ring[ut, us - np.uint64(1), 0]
            qy = ring[ut, us - np.uint64(1), 1]
            qz = ring[ut, us - np.uint64(1), 2]
            rx = px - qx
            ry = py - qy
            rz = pz - qz
            r2 = rx * rx + ry * ry + rz * rz
            rr = np.sqrt(r2)
            tau = ti - lt
            hot[ut, H_SUMS + S_PATH] += rr
            hot[ut, H_SUMS + S_PATH4] += r2 * r2
            hot[ut, H_SUMS + S_FREE_TIME] += tau
            hot[ut, H_SUMS + S_FREE_TIME2] += tau * tau
            hist_r[nh] = rr
            hist_t[nh] = tau
            nh += 1
            if nh == STATS_BLOCK:
                # the histograms of the block's free paths and free times (counts: order-free)
                histogram_add(hist_t, nh, time_edges, time_layout, time_tbin, time_tsplit,
                               th, hc, hist_cells)
                hc = histogram_add(hist_r, nh, path_edges, path_layout, path_tbin,
                                    path_tsplit, ph, hc, hist_cells)
                nh = 0
        ring[ut, us, 0] = px
        ring[ut, us, 1] = py
        ring[ut, us, 2] = pz
        if u == B - 1:
            superblock_sums(ring, t, j - u, B, msd_grid, lag_sums[t],
                            window_sums[t], PX, PY, PZ, RX, RY, RZ, acc)
            # the last hm positions become the history of the next super-block
            for s in range(hm):
                ring[t, s, 0] = ring[t, s + B, 0]
                ring[t, s, 1] = ring[t, s + B, 1]
                ring[t, s, 2] = ring[t, s + B, 2]
    histogram_add(hist_t, nh, time_edges, time_layout, time_tbin, time_tsplit, th, hc,
                   hist_cells)
    histogram_add(hist_r, nh, path_edges, path_layout, path_tbin, path_tsplit, ph, hc,
                   hist_cells)
    for c in range(HIST_COPIES):
        for b in range(path_hist.shape[0]):
            path_hist[b] += ph[c, b]
        for b in range(time_hist.shape[0]):
            time_hist[b] += th[c, b]
