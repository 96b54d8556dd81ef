"""Numba kernels of the streaming tracer accumulator (private; see accumulator.py).

State layout (one row per tracer ``t``; B = SUPERBLOCK = 128, hm = max(K, N_max)):

``hot[t, :]`` (float64, 16 columns = 128 bytes, one aligned pair of cache lines)
    everything a row of the tracer reads or writes: ``H_SEEN`` (rows seen, int64
    through the int view ``hoti``), ``H_LAST`` (time of its last row),
    ``H_ORIGIN`` (time of its first counted collision), ``H_NEXT`` (next MSD(t)
    grid point, int64), and the 11 scalar sums ``hot[t, H_SUMS + S_*]``.
``ring[t, hm + B, 3]``
    a linear buffer of positions: collision ``j`` (0 = first counted) of the
    current super-block ``s0 = j - j % B`` is in slot ``hm + j % B``, the hm
    collisions before ``s0`` in slots 0..hm-1 (shifted down when a super-block
    is complete), so the previous position is always in the slot before.
``lag_sums[t, k-1]``
    sum over the tracer's pairs (r_i, r_{i+k-1}), k = 1..K, of r_i . r_{i+k-1}.
``window_sums[t, g]``
    sum over the tracer's windows of |R_N|^2, N = msd_grid[g].

A chunk is first checked as a whole (``check_rows``: nothing is written before
every row is known to be valid), then folded in row by row (``fold_rows``).
Per event only the cheap statistics are updated (velocities, |r|, tau,
histograms, MSD(t)), one row at a time straight from the tracer's record (with
random tracers a run of rows of one tracer is almost always a single row, so
keeping sums in registers across a run only cost instructions); the O(K + G) pair and window sums are computed in
*super-blocks*: whenever a tracer completes B counted collisions, the pairs and
windows that END at those B collisions are summed from its buffer in one
vectorised pass (``superblock_sums``) and added to its sums.  The super-blocks
are fixed by the tracer's collision index, not by chunk boundaries, and an
unfinished super-block is summed on the fly (without touching the state) when
totals are read.  Every per-tracer sum is therefore updated by the same
operations in the same order whatever the chunking or the interleaving of the
tracers, and totals are reductions over tracers in index order: any chunking
gives bit-identical results.  No kernel uses ``reassoc`` fast-math: every
reduction's order is written out in LLVM IR (the lag sums in explicit 8-wide
vectors of fused multiply-adds, ``_lag_blocks``; the window sums of a full
super-block in per-grid-point vectors of explicit fused multiply-adds, ``_window_full``,
those of an unfinished or early one by a fixed halving tree, ``_window_tree``; which of
the two depends on (s0, nb) only), no kernel uses ``contract``, and the results are
the same bits whether LLVM targets AVX-512 or AVX2 (checked with
``NUMBA_CPU_NAME=haswell`` together with ``NUMBA_CPU_FEATURES`` set to Haswell's features
without avx512*: the CPU name alone keeps the host's features, hence zmm code).

Speed notes (measured): no array views, calls with array arguments or
numba-inlined helpers inside the per-event loop (each costs NRT reference
counting per event, ~20x the arithmetic); unsigned indices wherever a loop should
vectorise (numba's wrap-around of negative indices otherwise turns contiguous
loads into gathers, 4x slower in check_rows); the histogram cells of a block of
values come from an integer-only (vectorised) loop before the increments (3.5 ->
2.2 ns per value); histogram increments rotate over HIST_COPIES copies
(consecutive events often hit the same bin, and the CPU mispredicts such
store->load dependences); the per-tracer state of the row
PREFETCH rows ahead is prefetched (rows of random tracers miss the caches).
The lag kernel keeps up to 64 lags in zmm registers and lets each loaded vector
serve four rows (3 vector loads per 12 FMAs, before 13 per 12 multiply-adds): 22 ->
6.4 ns per event at K = 64 (unaligned 512-bit loads that straddle cache lines
were its bound); the window tree in registers: 8 -> 4.4 ns at 12 grid points, then
(``_window_full``: each head vector loaded once for WINDOW_GROUP grid points, 6 vector
operations per 8 windows, 64-byte aligned scratch) 4.1-4.6 -> 2.3-2.5 ns, superblock_sums
12.9-13.5 -> 11.1-11.3 ns per event (K = 64, in L1, min of interleaved runs);
the vectorised check: 6.1 -> 3.6-3.9 ns per row with the chunk in cache (from
DRAM both stay at the memory bandwidth, ~7-9 ns per 88-byte row).  The
512-bit hint (``min-legal-vector-width``) made no measurable difference here.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from .cache_hints import prefetch_for_write


@intrinsic
def _float_bits(typingctx, x):
    """The IEEE-754 bit pattern of a float64 as int64."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


VECTOR = 8        # doubles per explicit vector of the lag kernel (zmm with AVX-512, else split)
LAG_ROWS = 4      # rows r_y, r_{y+8}, r_{y+16}, r_{y+24} that share every loaded vector
LAG_SEGMENT = 8   # lag vectors (64 lags) kept in registers per pass over the rows


def _min_legal_vector_width(fn):
    """Let the x86 backend keep 512-bit vectors in `fn` (it prefers 256-bit ones otherwise);
    a speed hint only: without it the vectors are split, with the same results."""
    try:
        fn.attributes.add('"min-legal-vector-width"="512"')
    except ValueError:
        try:  # llvmlite validates attribute names against a fixed list
            set.add(fn.attributes, '"min-legal-vector-width"="512"')
        except Exception:  # noqa: BLE001 - a future llvmlite: do without the hint
            pass


def _is_c_vector(a):
    """Typing check of the vector kernels' array arguments: 1-d C-contiguous float64."""
    return (isinstance(a, types.Array) and a.ndim == 1 and a.dtype == types.float64
            and a.layout == "C")


def _ir_setup(context, builder, signature, args, narrays):
    """Common start of the vector kernels: (i64, i32, vty, data pointers of the first
    `narrays` array arguments, the llvm.fma vector intrinsic); marks the function for
    512-bit vectors."""
    vty = ir.VectorType(ir.DoubleType(), VECTOR)
    ptrs = [context.make_array(signature.args[k])(context, builder, args[k]).data
            for k in range(narrays)]
    fma = cgutils.get_or_insert_function(
        builder.module, ir.FunctionType(vty, [vty, vty, vty]), f"llvm.fma.v{VECTOR}f64")
    _min_legal_vector_width(builder.function)
    return ir.IntType(64), ir.IntType(32), vty, ptrs, fma


def _ir_vload(builder, vty, p, i):
    """Load the vector p[i : i + len(vty)] (8-byte alignment assumed, so any i)."""
    ld = builder.load(builder.bitcast(builder.gep(p, [i]), vty.as_pointer()))
    ld.align = 8
    return ld


def _ir_groups(builder, total, group, name, emit):
    """Emit ``for g0 in range(0, total, group): emit(g0, n)``, n = min(group, total - g0).

    ``total`` is a run-time i64; each n = 1..group gets its own copy of the body (a switch),
    so that emit can unroll over n and keep n vectors in registers.
    """
    i64 = ir.IntType(64)
    fn = builder.function
    pre = builder.block
    head = fn.append_basic_block(f"{name}.group")
    nxt = fn.append_basic_block(f"{name}.group.next")
    done = fn.append_basic_block(f"{name}.done")
    builder.cbranch(builder.icmp_signed(">", total, ir.Constant(i64, 0)), head, done)
    builder.position_at_end(head)
    g0 = builder.phi(i64)
    g0.add_incoming(ir.Constant(i64, 0), pre)
    left = builder.sub(total, g0)
    n_here = builder.select(builder.icmp_signed("<", left, ir.Constant(i64, group)), left,
                            ir.Constant(i64, group))
    switch = builder.switch(n_here, nxt)
    for n in range(1, group + 1):
        blk = fn.append_basic_block(f"{name}.n{n}")
        switch.add_case(ir.Constant(i64, n), blk)
        builder.position_at_end(blk)
        emit(g0, n)
        builder.branch(nxt)
    builder.position_at_end(nxt)
    g_new = builder.add(g0, ir.Constant(i64, group))
    g0.add_incoming(g_new, nxt)
    builder.cbranch(builder.icmp_signed("<", g_new, total), head, done)
    builder.position_at_end(done)


def _lag_codegen(rows_total):
    """LLVM IR of the lag kernel (see _lag_blocks) for a super-block of `rows_total` rows."""
    assert rows_total % (VECTOR * LAG_ROWS) == 0

    def codegen(context, builder, signature, args):
        f64 = ir.DoubleType()
        i64, i32, vty, ptrs, fma = _ir_setup(context, builder, signature, args, 4)
        nrows = context.cast(builder, args[4], signature.args[4], types.int64)
        nlag = context.cast(builder, args[5], signature.args[5], types.int64)
        fn = builder.function
        c64 = lambda v: ir.Constant(i64, v)  # noqa: E731

        def vptr(p, i):
            return builder.bitcast(builder.gep(p, [i]), vty.as_pointer())

        def vload(p, i):
            return _ir_vload(builder, vty, p, i)

        def broadcast(x):
            v = builder.insert_element(ir.Constant(vty, ir.Undefined), x, ir.Constant(i32, 0))
            return builder.shuffle_vector(v, ir.Constant(v.type, ir.Undefined),
                                          ir.Constant(ir.VectorType(i32, VECTOR), [0] * VECTOR))

        nblk = builder.sdiv(nlag, c64(VECTOR))
        groups = rows_total // LAG_ROWS         # (row0, rows row0 + 8a): 8 per 32 rows

        def segment(seg0, k):
            # a pass with k lag vectors in registers: acc[8 (seg0 + b) + lane], b < k
            entry = builder.block
            body = fn.append_basic_block(f"lag.k{k}.rows")
            tail = fn.append_basic_block(f"lag.k{k}.store")
            lag0 = builder.mul(seg0, c64(VECTOR))
            init = [vload(ptrs[3], builder.add(lag0, c64(VECTOR * b))) for b in range(k)]
            builder.branch(body)
            builder.position_at_end(body)
            g = builder.phi(i64)
            g.add_incoming(c64(0), entry)
            acc_phi = []
            for b in range(k):
                ph = builder.phi(vty)
                ph.add_incoming(init[b], entry)
                acc_phi.append(ph)
            acc = list(acc_phi)
            # row0 = 32 (g // 8) + g % 8; rows row0 + 8a, a < LAG_ROWS (zero at or past nrows)
            row0 = builder.add(builder.mul(builder.sdiv(g, c64(VECTOR)),
                                           c64(VECTOR * LAG_ROWS)),
                               builder.srem(g, c64(VECTOR)))
            r_row = []
            for a in range(LAG_ROWS):
                row = builder.add(row0, c64(VECTOR * a))
                live = builder.icmp_signed("<", row, nrows)
                r_row.append([broadcast(builder.select(live, builder.load(builder.gep(p, [row])),
                                                       ir.Constant(f64, 0.0)))
                              for p in ptrs[:3]])
            off0 = builder.add(row0, lag0)
            for q in range(k + LAG_ROWS - 1):
                # R[row0 + 8 (seg0 + q) + lane] is the partner of row row0 + 8a at lag
                # vector b = q - a: one load serves up to LAG_ROWS rows
                o = builder.add(off0, c64(VECTOR * q))
                vx, vy, vz = (vload(p, o) for p in ptrs[:3])
                for a in range(LAG_ROWS):
                    b = q - a
                    if 0 <= b < k:
                        rx, ry, rz = r_row[a]
                        s = builder.call(fma, [rx, vx, acc[b]])
                        s = builder.call(fma, [ry, vy, s])
                        acc[b] = builder.call(fma, [rz, vz, s])
            g_next = builder.add(g, c64(1))
            g.add_incoming(g_next, body)
            for ph, v in zip(acc_phi, acc):
                ph.add_incoming(v, body)
            builder.cbranch(builder.icmp_signed("<", g_next, c64(groups)), body, tail)
            builder.position_at_end(tail)
            for b in range(k):
                st = builder.store(acc[b], vptr(ptrs[3], builder.add(lag0, c64(VECTOR * b))))
                st.align = 8

        _ir_groups(builder, nblk, LAG_SEGMENT, "lag", segment)
        return context.get_dummy_value()

    return codegen


# Columns of the per-tracer scalar sums (the order of totals["sums"]).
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

# Columns of the per-tracer hot record (float64; H_SEEN and H_NEXT are int64 in the int view).
H_SEEN = 0        # rows of the tracer seen (discarded ones included)
H_LAST = 1        # time of its last row
H_ORIGIN = 2      # time of its first counted collision
H_NEXT = 3        # index of the next MSD(t) grid time not yet passed
H_SUMS = 4        # 4 .. 14: the sums S_*
H_COLUMNS = 16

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
    The reference check, used to name the problem once check_rows found one.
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


CHECK_BLOCK = 1024   # rows whose values are checked in one vectorised pass


@numba.njit(cache=True, error_model="numpy")
def check_rows(tracer, time, position, v_pre, v_post, latest):
    """The fast check of a chunk: -1 if every row is valid (as validate_chunk decides), else
    the number of rows checked before the first invalid one.

    ``latest`` (n_tracers,) holds the time of every tracer's last row and is updated to the
    end of the chunk; on failure the caller restores the entries of the rows checked.
    Blocks of CHECK_BLOCK rows: first vectorised passes without branches over each array
    (tracer range; x - x != 0, which is false exactly for a finite x; and velocity components
    whose square is 0), then the time order per tracer.  A zero speed needs three components
    whose squares are 0 (a sum of non-negative numbers is 0 only if all of them are), so a
    block in which any velocity component squares to 0, or with a bad value, is checked again
    row by row, in the same order as validate_chunk: the first invalid row is the one reported.
    """
    n_tracers = latest.shape[0]
    n = tracer.shape[0]
    pos = position.reshape(3 * n)
    va = v_pre.reshape(3 * n)
    vb = v_post.reshape(3 * n)
    for a0 in range(0, n, CHECK_BLOCK):
        a1 = min(n, a0 + CHECK_BLOCK)
        suspect = False
        # unsigned indices: no wrap-around of negative ones, so that the loops vectorise
        for i in range(np.uint64(a0), np.uint64(a1)):
            t = tracer[i]
            ti = time[i]
            suspect |= (t < 0) | (t >= n_tracers) | (ti - ti != 0.0)
        for k in range(np.uint64(3 * a0), np.uint64(3 * a1)):
            x = pos[k]
            a = va[k]
            b = vb[k]
            suspect |= (x - x != 0.0) | (a - a != 0.0) | (b - b != 0.0) | (a * a == 0.0) \
                | (b * b == 0.0)
        if suspect:
            for i in range(a0, a1):
                t = tracer[i]
                ti = time[i]
                k = 3 * i
                nonfinite = ((ti - ti) + (pos[k] - pos[k]) + (pos[k + 1] - pos[k + 1])
                             + (pos[k + 2] - pos[k + 2]) + (va[k] - va[k])
                             + (va[k + 1] - va[k + 1]) + (va[k + 2] - va[k + 2])
                             + (vb[k] - vb[k]) + (vb[k + 1] - vb[k + 1]) + (vb[k + 2] - vb[k + 2]))
                v1sq = va[k] * va[k] + va[k + 1] * va[k + 1] + va[k + 2] * va[k + 2]
                v2sq = vb[k] * vb[k] + vb[k + 1] * vb[k + 1] + vb[k + 2] * vb[k + 2]
                if (t < 0 or t >= n_tracers or nonfinite != 0.0 or v1sq == 0.0
                        or v2sq == 0.0):
                    return i
                if ti < latest[t]:
                    return i
                latest[t] = ti
            continue
        for i in range(a0, a1):
            ui = np.uint64(i)
            ut = np.uint64(tracer[ui])
            ti = time[ui]
            if ti < latest[ut]:
                return i
            latest[ut] = ti
    return -1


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


@numba.njit(inline="always")
def _table_cell(x, shift, k0, top):
    """The BINS_TABLE cell of x, clamped to 0..top (the table's last cell): integer
    operations only.  A value below edges[1] or at/above edges[-1] gets a clamped cell
    that _table_bin overrides."""
    return min(max((_float_bits(x) >> shift) - k0, np.int64(0)), top)


@numba.njit(inline="always")
def _table_cells(values, nv, shift, k0, top, cells):
    """cells[k] = _table_cell(values[k]) for k < nv, in a loop that vectorises."""
    for k in range(np.uint64(0), np.uint64(nv)):
        cells[k] = _table_cell(values[k], shift, k0, top)


@numba.njit(inline="always")
def _table_bin(x, cell, e0, e1, elast, ne, table_bin, table_split):
    """Histogram slot of x from its cell (_table_cells) for the BINS_TABLE layout (edges[0],
    edges[1], edges[-1] hoisted by the caller).  Inlined into the loops that use it: an
    out-of-line call per value costs ~20x more (array reference counting per call)."""
    c = np.uint64(cell)
    b = table_bin[c] + np.int64(x >= table_split[c])
    if x < e1:
        b = 1 if x >= e0 else 0
    elif x >= elast:
        b = ne
    return b


@numba.njit(cache=True)
def _bin_index(edges, layout, table_bin, table_split, x):
    """Histogram slot: 0 below edges[0], i+1 for edges[i] <= x < edges[i+1], nb+1 at/above the top.

    The same answer as numpy.searchsorted(edges, x, side="right"), see bins_layout.
    """
    ne = edges.shape[0]
    kind = layout[0]
    if kind == BINS_TABLE:
        c = _table_cell(x, np.int64(layout[3]), np.int64(layout[4]),
                        np.int64(table_bin.shape[0] - 1))
        return _table_bin(x, c, edges[0], edges[1], edges[ne - 1], ne, table_bin, table_split)
    if x < edges[0]:
        b = 0
    elif x >= edges[ne - 1]:
        b = ne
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
    """The histogram slots of an array of values, by the lookup _histogram_add uses
    (tests compare it with numpy.searchsorted)."""
    n = x.shape[0]
    out = np.empty(n, np.int64)
    ne = edges.shape[0]
    if layout[0] == BINS_TABLE:
        e0, e1, elast = edges[0], edges[1], edges[ne - 1]
        _table_cells(x, n, np.int64(layout[3]), np.int64(layout[4]),
                     np.int64(table_bin.shape[0] - 1), out)
        for k in range(n):
            out[k] = _table_bin(x[k], out[k], e0, e1, elast, ne, table_bin, table_split)
    else:
        for k in range(n):
            out[k] = _bin_index(edges, layout, table_bin, table_split, x[k])
    return out


SUPERBLOCK = 128


@intrinsic
def _lag_blocks(typingctx, RX, RY, RZ, acc, nrows, nlag):
    """acc[m] += sum over the rows y < nrows of R_y . R_{y+m}, m < nlag (a multiple of VECTOR;
    R zero-padded to SUPERBLOCK + nlag, acc to nlag), for the SUPERBLOCK rows of a super-block.

    Register blocking: the rows y, y+8, y+16, y+24 are taken together, so that each loaded
    vector R[y + 8q : y + 8q + 8] serves the lag vectors q, q-1, q-2, q-3 of the four rows,
    and up to LAG_SEGMENT lag vectors stay in registers for a whole pass over the rows.
    Fixed order, whatever the CPU: every lane m of acc is updated row by row, in the order
    y = 32c + d + 8a (c, d, a ascending), by acc = fma(z, z', fma(y, y', fma(x, x', acc)))
    (explicit fused multiply-adds, no reassociation; the zero rows y >= nrows add zeros).
    """
    for a in (RX, RY, RZ, acc):
        if not _is_c_vector(a):
            return None
    return types.void(RX, RY, RZ, acc, nrows, nlag), _lag_codegen(SUPERBLOCK)


HIST_COPIES = 8
PREFETCH_HOT = 24     # rows ahead whose tracer's hot record is prefetched
PREFETCH_RING = 12    # rows ahead whose tracer's next buffer slot is prefetched
STATS_BLOCK = 256     # rows whose free paths and times are binned in one pass


def _window_codegen(context, builder, signature, args):
    """LLVM IR of _window_tree."""
    i64, _, vty, ptrs, _ = _ir_setup(context, builder, signature, args, 3)
    ity = ir.VectorType(i64, VECTOR)
    a0, N, nw = (context.cast(builder, args[k], signature.args[k], types.int64)
                 for k in range(3, 6))
    lo = builder.sub(a0, N)
    nw_v = builder.insert_element(ir.Constant(ity, ir.Undefined), nw, ir.Constant(i64, 0))
    nw_v = builder.shuffle_vector(nw_v, ir.Constant(ity, ir.Undefined),
                                  ir.Constant(ir.VectorType(ir.IntType(32), VECTOR),
                                              [0] * VECTOR))
    zero_v = ir.Constant(vty, [0.0] * VECTOR)

    def vload(p, i):
        return _ir_vload(builder, vty, p, i)

    tree = []
    for k in range(SUPERBLOCK // VECTOR):
        off = ir.Constant(i64, VECTOR * k)
        d = [builder.fsub(vload(p, builder.add(a0, off)), vload(p, builder.add(lo, off)))
             for p in ptrs]
        sq = builder.fadd(builder.fadd(builder.fmul(d[0], d[0]), builder.fmul(d[1], d[1])),
                          builder.fmul(d[2], d[2]))
        lanes = ir.Constant(ity, list(range(VECTOR * k, VECTOR * (k + 1))))
        tree.append(builder.select(builder.icmp_signed("<", lanes, nw_v), sq, zero_v))
    while len(tree) > 1:                       # value l += value l + h, h = 64, 32, 16, 8
        h = len(tree) // 2
        tree = [builder.fadd(tree[k], tree[k + h]) for k in range(h)]
    e = [builder.extract_element(tree[0], ir.Constant(i64, k)) for k in range(VECTOR)]
    while len(e) > 1:                          # ((e0 + e1) + (e2 + e3)) + ((e4 + e5) + ...)
        e = [builder.fadd(e[k], e[k + 1]) for k in range(0, len(e), 2)]
    return e[0]


@intrinsic
def _window_tree(typingctx, PX, PY, PZ, a0, N, nw):
    """Sum over l < nw (<= SUPERBLOCK) of |P[a0 + l] - P[a0 - N + l]|^2 (P = PX, PY, PZ, read
    up to a0 + SUPERBLOCK): the squares zero-padded to SUPERBLOCK values and added up by a
    fixed halving tree (value l += value l + h, h = 64, 32, ..., 1), in vectors."""
    for a in (PX, PY, PZ):
        if not _is_c_vector(a):
            return None
    return types.float64(PX, PY, PZ, a0, N, nw), _window_codegen


WINDOW_GROUP = 6  # grid points per pass of _window_full (accumulators in registers;
                  # 3, 4, 6 and 12 measured the same within noise: FP-throughput bound)


def _window_full_codegen(group):
    """LLVM IR of _window_full, with up to `group` grid points per pass over the block."""

    def codegen(context, builder, signature, args):
        i64, i32, vty, ptrs, fma = _ir_setup(context, builder, signature, args, 3)
        a0 = context.cast(builder, args[3], signature.args[3], types.int64)
        gty, oty = signature.args[4], signature.args[5]
        garr = context.make_array(gty)(context, builder, args[4])
        oarr = context.make_array(oty)(context, builder, args[5])
        G = builder.extract_value(garr.shape, 0)
        c64 = lambda v: ir.Constant(i64, v)  # noqa: E731

        def item(arr, aty, i):
            return cgutils.get_item_pointer2(context, builder, arr.data,
                                             cgutils.unpack_tuple(builder, arr.shape),
                                             cgutils.unpack_tuple(builder, arr.strides),
                                             aty.layout, [i], wraparound=False,
                                             boundscheck=False)

        def vload(p, i):
            return _ir_vload(builder, vty, p, i)

        def lane_sum(v):                       # value l += value l + h, h = 4, 2, 1
            h = VECTOR // 2
            while h >= 1:
                hi = builder.shuffle_vector(v, ir.Constant(v.type, ir.Undefined),
                                            ir.Constant(ir.VectorType(i32, h),
                                                        list(range(h, 2 * h))))
                lo = builder.shuffle_vector(v, ir.Constant(v.type, ir.Undefined),
                                            ir.Constant(ir.VectorType(i32, h), list(range(h))))
                v = builder.fadd(lo, hi)
                h //= 2
            return builder.extract_element(v, ir.Constant(i32, 0))

        zero_v = ir.Constant(vty, [0.0] * VECTOR)

        def grid_points(g0, n):
            gi = [builder.add(g0, c64(i)) for i in range(n)]
            lo = [builder.sub(a0, context.cast(builder, builder.load(item(garr, gty, g)), gty.dtype,
                                                types.int64)) for g in gi]
            acc = [zero_v] * n
            for k in range(SUPERBLOCK // VECTOR):
                off = c64(VECTOR * k)
                h = [vload(p, builder.add(a0, off)) for p in ptrs]
                for i in range(n):
                    o = builder.add(lo[i], off)
                    s = acc[i]
                    for c in range(3):
                        d = builder.fsub(h[c], vload(ptrs[c], o))
                        s = builder.call(fma, [d, d, s])
                    acc[i] = s
            for i in range(n):
                p = item(oarr, oty, gi[i])
                builder.store(builder.fadd(builder.load(p), lane_sum(acc[i])), p)

        _ir_groups(builder, G, group, "win", grid_points)
        return context.get_dummy_value()

    return codegen


@intrinsic
def _window_full(typingctx, PX, PY, PZ, a0, grid, out):
    """out[g] += sum over l < SUPERBLOCK of |P[a0 + l] - P[a0 - N + l]|^2, N = grid[g], for
    every g (P = PX, PY, PZ; a0 >= max N): the windows of a full super-block, all starting at
    slot a0.  Up to WINDOW_GROUP grid points per pass, so each head vector P[a0 + 8k] is
    loaded once for all of them.  Fixed order, whatever the CPU and the grouping: per grid
    point a vector accumulator, lane m = sum over k = 0..15 in order of
    acc = fma(dz, dz, fma(dy, dy, fma(dx, dx, acc))), d = P[a0 + 8k + m] - P[a0 - N + 8k + m]
    (explicit fused multiply-adds), then its lanes by a halving tree (l += l + h, h = 4, 2, 1)."""
    for a in (PX, PY, PZ):
        if not _is_c_vector(a):
            return None
    if not (isinstance(grid, types.Array) and grid.ndim == 1
            and isinstance(grid.dtype, types.Integer)):
        return None
    if not (isinstance(out, types.Array) and out.ndim == 1 and out.dtype == types.float64):
        return None
    return types.void(PX, PY, PZ, a0, grid, out), _window_full_codegen(WINDOW_GROUP)


@numba.njit(cache=True)
def _aligned_scratch(n, head):
    """np.zeros(n) whose element `head` is 64-byte aligned (a C-contiguous slice of a
    slightly longer array; numba's own arrays are only 32-byte aligned)."""
    a = np.zeros(n + VECTOR)
    o = ((64 - (a.ctypes.data + 8 * head) % 64) % 64) // 8
    return a[o:o + n]


@numba.njit(cache=True)
def new_scratch(C, K):
    """Work arrays of superblock_sums: positions PX, PY, PZ (C, padded to 2 C - SUPERBLOCK for
    the window vectors), displacements RX, RY, RZ (SUPERBLOCK + Kv + 4) and lag partial sums
    (Kv = K rounded up to VECTOR).

    64-byte aligned (cache lines), the positions at slot hm = C - SUPERBLOCK (where the
    head vectors of _window_full start), the others at 0: with numba's 32-byte alignment
    every 8-wide load straddled two cache lines (the alignment alone, with the window tree
    everywhere: superblock_sums 14.2 -> 13.7 ns per event in L1, K = 64)."""
    kv = (K + VECTOR - 1) // VECTOR * VECTOR
    n = SUPERBLOCK + kv + 4
    c = 2 * C - SUPERBLOCK
    hm = C - SUPERBLOCK
    return (_aligned_scratch(c, hm), _aligned_scratch(c, hm), _aligned_scratch(c, hm),
            _aligned_scratch(n, 0), _aligned_scratch(n, 0), _aligned_scratch(n, 0),
            _aligned_scratch(kv, 0))


@numba.njit(cache=True, error_model="numpy")
def superblock_sums(ring, t, s0, nb, msd_grid, lag_out, win_out,
                    PX, PY, PZ, RX, RY, RZ, acc):
    """Add to lag_out / win_out the pairs and windows ending at collisions s0 .. s0+nb-1.

    Pairs (r_{jj-m}, r_jj) with jj - m >= 1, m = 0..K-1; windows P_jj - P_{jj-N} with
    jj >= N.  Reads the tracer's buffer ring[t] only (slot u = collision s0 - hm + u).
    The summation order depends on (s0, nb) only, never on chunking:

    - lags: acc[m] = sum over the block's collisions, in the fixed order of _lag_blocks, of
      r_y . r_{y+m} (displacements newest first), in explicit 8-wide vectors of fused
      multiply-adds; missing partners r_i (i < 1) and the padding are zeros, which add
      exactly nothing;
    - windows of a full block (nb == B) with s0 >= hm, so that every window starts at slot
      hm (N <= hm): all grid points at once, per grid point a vector accumulator of fused
      multiply-adds over the 16 vectors of 8 windows in order, then a fixed lane tree
      (_window_full; the head vectors P[hm + 8k] are loaded once per WINDOW_GROUP grid
      points: windows 4.1-4.6 -> 2.3-2.5 ns per event at 12 grid points, K = 64, in L1);
    - windows otherwise (the unfinished block read with the totals, the first blocks): for
      each N, the |R_N|^2 of the windows ending in the block, zero-padded to B values and
      added up by a fixed pairwise (halving) tree, in vectors (_window_tree).
    """
    C = ring.shape[1]
    K = lag_out.shape[0]
    G = msd_grid.shape[0]
    hm = C - SUPERBLOCK
    end = hm + nb                  # slots in use: 0 .. end-1
    # the buffer as one flat row: LLVM vectorises the stride-3 loads there (shuffles), not
    # through the 3-d index (1.55 -> 0.8 ns per event in L1)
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
    _lag_blocks(RX, RY, RZ, acc, nb, kv)
    for m in range(K):
        lag_out[m] += acc[m]
    # windows of N collisions ending at jj = s0 .. s0+nb-1 with jj >= N (slot a = jj - s0 + hm)
    if nb == SUPERBLOCK and s0 >= hm:
        # the common case: a full block, every window starts at slot hm (N <= hm <= s0)
        _window_full(PX, PY, PZ, hm, msd_grid, win_out)
        return
    # else the |R_N|^2 of the (at most B) windows, zero-padded to B, by a fixed halving tree
    for g in range(G):
        N = msd_grid[g]
        a0 = hm + (N - s0 if N > s0 else 0)
        if end > a0:
            win_out[g] += _window_tree(PX, PY, PZ, a0, N, end - a0)


@numba.njit(cache=True)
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


@numba.njit(cache=True, error_model="numpy")
def _histogram_add(values, nv, edges, layout, table_bin, table_split, hist, hc, cells):
    """Add values[:nv] to the histogram copies hist[HIST_COPIES, nb + 2] (the lookup of
    _bin_index); returns the next copy to use.  For the table layout the cells of all
    values come first, in a vectorised loop (``cells``, >= nv int64, is its work space),
    and the increments use unsigned indices into the flattened copies (no wrap-around
    code per increment): 2.1-2.4 against 3.4-3.5 ns per value in L1."""
    ne = edges.shape[0]
    nbin = np.uint64(hist.shape[1])
    flat = hist.reshape(hist.shape[0] * hist.shape[1])
    if layout[0] == BINS_TABLE:
        e0, e1, elast = edges[0], edges[1], edges[ne - 1]
        _table_cells(values, nv, np.int64(layout[3]), np.int64(layout[4]),
                     np.int64(table_bin.shape[0] - 1), cells)
        for k in range(np.uint64(0), np.uint64(nv)):
            b = _table_bin(values[k], cells[k], e0, e1, elast, ne, table_bin, table_split)
            flat[np.uint64(hc) * nbin + np.uint64(b)] += 1
            hc = (hc + 1) & (HIST_COPIES - 1)
    else:
        for k in range(nv):
            hist[hc, _bin_index(edges, layout, table_bin, table_split, values[k])] += 1
            hc = (hc + 1) & (HIST_COPIES - 1)
    return hc


@numba.njit(cache=True, error_model="numpy")
def fold_rows(tracer, time, position, v_pre, v_post, discard, hot, hoti, ring, origin_pos,
              lag_sums, msd_grid, window_sums,
              path_edges, path_layout, path_tbin, path_tsplit, path_hist,
              time_edges, time_layout, time_tbin, time_tsplit, time_hist,
              time_grid, time_r2, time_n):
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
    GT = time_grid.shape[0]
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
        if j == 0:
            hot[ut, H_ORIGIN] = ti
            origin_pos[ut, 0] = px
            origin_pos[ut, 1] = py
            origin_pos[ut, 2] = pz
        else:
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
                _histogram_add(hist_t, nh, time_edges, time_layout, time_tbin, time_tsplit,
                               th, hc, hist_cells)
                hc = _histogram_add(hist_r, nh, path_edges, path_layout, path_tbin,
                                    path_tsplit, ph, hc, hist_cells)
                nh = 0
            if GT > 0:
                g = hoti[ut, H_NEXT]
                t0 = hot[ut, H_ORIGIN]
                rel = ti - t0
                while g < GT and time_grid[g] <= rel:
                    f = (time_grid[g] - (lt - t0)) / tau
                    ex = qx + f * rx - origin_pos[ut, 0]
                    ey = qy + f * ry - origin_pos[ut, 1]
                    ez = qz + f * rz - origin_pos[ut, 2]
                    time_r2[ut, g] = ex * ex + ey * ey + ez * ez
                    time_n[ut, g] = j if time_grid[g] == rel else j - 1
                    g += 1
                hoti[ut, H_NEXT] = g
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
    _histogram_add(hist_t, nh, time_edges, time_layout, time_tbin, time_tsplit, th, hc,
                   hist_cells)
    _histogram_add(hist_r, nh, path_edges, path_layout, path_tbin, path_tsplit, ph, hc,
                   hist_cells)
    for c in range(HIST_COPIES):
        for b in range(path_hist.shape[0]):
            path_hist[b] += ph[c, b]
        for b in range(time_hist.shape[0]):
            time_hist[b] += th[c, b]
