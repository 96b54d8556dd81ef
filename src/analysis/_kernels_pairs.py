"""Numba kernels of the accumulator: the lag and window sums, super-block by super-block.

Per tracer t (B = SUPERBLOCK = 128, hm = max(K, N_max), C = hm + B):

``ring[t, C, 3]``
    a linear buffer of positions: collision ``j`` (0 = first counted) of the current
    super-block ``s0 = j - j % B`` is in slot ``hm + j % B``, the hm collisions before
    ``s0`` in slots 0..hm-1 (shifted down when a super-block is complete), so the previous
    position is always in the slot before.
``lag_sums[t, k-1]``
    sum over the tracer's pairs (r_i, r_{i+k-1}), k = 1..K, of r_i . r_{i+k-1}.
``window_sums[t, g]``
    sum over the tracer's windows of |R_N|^2, N = msd_grid[g].

The O(K + G) pair and window sums of a collision are not formed one collision at a time:
whenever a tracer completes B counted collisions, the pairs and windows that END at those
B collisions are summed from its buffer in one vectorised pass (:func:`superblock_sums`)
and added to its sums; an unfinished super-block is summed on the fly, without touching
the state, when totals are read (:func:`reduce_pair_sums`).  The super-blocks are fixed by
the tracer's collision index, never by chunk boundaries, and every summation order inside
one is fixed by (s0, nb) alone (the vector kernels of :func:`toolchain.block_kernels`,
which no fast-math flag may reorder), so each tracer's sums get the same operations in the
same order whatever the chunking or the interleaving of tracers, and the totals over
tracers are taken in index order: any chunking gives bit-identical totals.
"""

from __future__ import annotations

import numpy as np

from toolchain import VECTOR, block_kernels, jit

from ._record import H_SEEN

SUPERBLOCK = 128   # counted collisions per super-block (B)

lag_dots, window_sum, window_sums = block_kernels(SUPERBLOCK)


@jit()
def _aligned_scratch(n, head):
    """np.zeros(n) whose element `head` is 64-byte aligned (a C-contiguous slice of a
    slightly longer array; numba's own arrays are only 32-byte aligned)."""
    a = np.zeros(n + VECTOR)
    o = ((64 - (a.ctypes.data + 8 * head) % 64) % 64) // 8
    return a[o:o + n]


@jit()
def new_scratch(C, K):
    """Work arrays of superblock_sums: positions PX, PY, PZ (C, padded to 2 C - SUPERBLOCK for
    the window vectors), displacements RX, RY, RZ (SUPERBLOCK + Kv + 4) and lag partial sums
    (Kv = K rounded up to VECTOR).

    64-byte aligned (cache lines), the positions at slot hm = C - SUPERBLOCK (where the
    head vectors of the full-block window sums start), the others at 0, so that no 8-wide
    load straddles two cache lines."""
    kv = (K + VECTOR - 1) // VECTOR * VECTOR
    n = SUPERBLOCK + kv + 4
    c = 2 * C - SUPERBLOCK
    hm = C - SUPERBLOCK
    return (_aligned_scratch(c, hm), _aligned_scratch(c, hm), _aligned_scratch(c, hm),
            _aligned_scratch(n, 0), _aligned_scratch(n, 0), _aligned_scratch(n, 0),
            _aligned_scratch(kv, 0))


@jit(error_model="numpy")
def superblock_sums(ring, t, s0, nb, msd_grid, lag_out, win_out,
                    PX, PY, PZ, RX, RY, RZ, acc):
    """Add to lag_out / win_out the pairs and windows ending at collisions s0 .. s0+nb-1.

    Pairs (r_{jj-m}, r_jj) with jj - m >= 1, m = 0..K-1; windows P_jj - P_{jj-N} with
    jj >= N.  Reads the tracer's buffer ring[t] only (slot u = collision s0 - hm + u).
    The summation order depends on (s0, nb) only, never on chunking:

    - lags: acc[m] = sum over the block's collisions, in the fixed order of ``lag_dots``,
      of r_y . r_{y+m} (displacements newest first); missing partners r_i (i < 1) and the
      padding are zeros, which add exactly nothing;
    - windows of a full block (nb == B) with s0 >= hm, so that every window starts at slot
      hm (N <= hm): all grid points at once (``window_sums``);
    - windows otherwise (the unfinished block read with the totals, the first blocks): for
      each N, the |R_N|^2 of the windows ending in the block, zero-padded to B values and
      added up by a fixed halving tree (``window_sum``).
    (The orders: :func:`toolchain.block_kernels`.)
    """
    C = ring.shape[1]
    K = lag_out.shape[0]
    G = msd_grid.shape[0]
    hm = C - SUPERBLOCK
    end = hm + nb                  # slots in use: 0 .. end-1
    # the buffer as one flat row: LLVM vectorises the stride-3 loads there (shuffles), not
    # through the 3-d index
    f = ring[t].reshape(3 * C)
    for u in range(end):
        uu = np.uint64(u)
        PX[uu] = f[np.uint64(3) * uu]
        PY[uu] = f[np.uint64(3) * uu + np.uint64(1)]
        PZ[uu] = f[np.uint64(3) * uu + np.uint64(2)]
    # displacements, newest first: R[y] = r_c, c = s0 + nb - 1 - y (slot x = end - 1 - y);
    # zero where c < 1 (no displacement) and in the padding
    ny = RX.shape[0]
    nvalid = s0 + nb - 1
    if nvalid > nb + K - 1:
        nvalid = nb + K - 1
    for y in range(nvalid):
        x = np.uint64(end - 1 - y)
        uy = np.uint64(y)
        RX[uy] = PX[x] - PX[x - np.uint64(1)]
        RY[uy] = PY[x] - PY[x - np.uint64(1)]
        RZ[uy] = PZ[x] - PZ[x - np.uint64(1)]
    for y in range(nvalid, ny):
        RX[y] = 0.0
        RY[y] = 0.0
        RZ[y] = 0.0
    kv = acc.shape[0]
    for m in range(kv):
        acc[m] = 0.0
    lag_dots(RX, RY, RZ, acc, nb, kv)
    for m in range(K):
        lag_out[m] += acc[m]
    # windows of N collisions ending at jj = s0 .. s0+nb-1 with jj >= N (slot a = jj - s0 + hm)
    if nb == SUPERBLOCK and s0 >= hm:
        # the common case: a full block, every window starts at slot hm (N <= hm <= s0)
        window_sums(PX, PY, PZ, hm, msd_grid, win_out)
        return
    # else the |R_N|^2 of the (at most B) windows, zero-padded to B, by a fixed halving tree
    for g in range(G):
        N = msd_grid[g]
        a0 = hm + (N - s0 if N > s0 else 0)
        if end > a0:
            win_out[g] += window_sum(PX, PY, PZ, a0, N, end - a0)


@jit()
def reduce_pair_sums(selection, hoti, discard, ring, lag_sums, msd_grid, window_sums):
    """Totals over the selected tracers (in order) of the lag and window sums,

    each tracer's unfinished super-block included (computed here, state untouched).
    """
    C = ring.shape[1]
    K = lag_sums.shape[1]
    G = msd_grid.shape[0]
    B = SUPERBLOCK
    PX, PY, PZ, RX, RY, RZ, acc = new_scratch(C, K)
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
        c = hoti[t, H_SEEN] - discard
        s0 = (c // B) * B
        if c > s0:
            superblock_sums(ring, t, s0, c - s0, msd_grid, lag_t, win_t,
                            PX, PY, PZ, RX, RY, RZ, acc)
        for m in range(K):
            lag_tot[m] += lag_t[m]
        for g in range(G):
            win_tot[g] += win_t[g]
    return lag_tot, win_tot
