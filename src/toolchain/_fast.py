"""The fast path: every private Numba / llvmlite feature the kernels use, and nothing else.

This is the only module of the repository that imports llvmlite, ``numba.core`` or
``numba.extending`` or passes a private compiler option; :mod:`toolchain` imports it only
if it passes :func:`self_test`, else it uses :mod:`toolchain._plain` (same interfaces).

* :func:`jit` with ``refcounting=False`` passes ``_nrt=False``: the function is compiled
  without Numba's reference-counting runtime, so passing arrays to a called kernel costs
  no atomic increments.  Such a function must not allocate.
* :func:`prefetch`, :func:`prefetch_for_write`: ``llvm.prefetch`` on the address of an
  array element; hints only, never a change of any value.
* :func:`block_kernels`: three vector kernels written directly in LLVM IR, with explicit
  fused multiply-adds (``llvm.fma``) and an explicit summation order.  No instruction
  carries a fast-math flag (no ``reassoc``, no ``contract``), so LLVM may not reorder or
  fuse anything else: the bits of every result depend on the inputs only, not on the
  CPU's vector width (AVX-512 and AVX2 give the same bits: the 8-wide vectors are split
  by the backend, lane by lane; checked with ``NUMBA_CPU_NAME=haswell`` and
  ``NUMBA_CPU_FEATURES`` set to Haswell's features without ``avx512*``).  The arrays are 1-d C-contiguous float64 and are read
  with 8-byte alignment, so any slot is a valid start; callers align them to 64 bytes
  for speed.
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import sys
from pathlib import Path

import llvmlite
import llvmlite.binding as llvm
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["jit", "prefetch", "prefetch_for_write", "block_kernels", "self_test", "VECTOR"]


def jit(*, cache: bool = True, refcounting: bool = True, **options):
    """``numba.njit(cache=cache, **options)``; ``refcounting=False`` adds ``_nrt=False``."""
    if not refcounting:
        options["_nrt"] = False
    return numba.njit(cache=cache, **options)


# ---- software prefetch ---------------------------------------------------------------
def _hint(arr, i, j, write):
    if not (isinstance(arr, types.Array) and arr.ndim in (1, 2)):
        return None
    sig = types.void(arr, i, j)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = [context.cast(builder, args[k], signature.args[k], types.intp)
               for k in range(1, 1 + aryty.ndim)]
        ptr = cgutils.get_item_pointer2(context, builder, ary.data,
                                        cgutils.unpack_tuple(builder, ary.shape),
                                        cgutils.unpack_tuple(builder, ary.strides),
                                        aryty.layout, idx, wraparound=False, boundscheck=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        # (address, rw, locality 3 = keep in all levels, data cache)
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, int(write)),
                          ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def prefetch(typingctx, arr, i, j):
    """Hint that ``arr[i, j]`` (``arr[i]`` if 1-d) will be read soon."""
    return _hint(arr, i, j, write=False)


@intrinsic
def prefetch_for_write(typingctx, arr, i, j):
    """Hint that ``arr[i, j]`` (``arr[i]`` if 1-d) will be written soon (``prefetchw``)."""
    return _hint(arr, i, j, write=True)


# ---- vector kernels in LLVM IR -------------------------------------------------------
VECTOR = 8        # doubles per explicit vector (one zmm with AVX-512, split otherwise)
LAG_ROWS = 4      # rows y, y+8, y+16, y+24 that share every loaded vector of lag_dots
LAG_SEGMENT = 8   # lag vectors (64 lags) kept in registers per pass over the rows
WINDOW_GROUP = 6  # grid points per pass of window_sums (accumulators kept in registers)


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
    """LLVM IR of lag_dots (see block_kernels) for blocks of `rows_total` rows."""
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


def _window_codegen(rows):
    """LLVM IR of window_sum (see block_kernels) for blocks of `rows` values."""

    def codegen(context, builder, signature, args):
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
        for k in range(rows // VECTOR):
            off = ir.Constant(i64, VECTOR * k)
            d = [builder.fsub(vload(p, builder.add(a0, off)), vload(p, builder.add(lo, off)))
                 for p in ptrs]
            sq = builder.fadd(builder.fadd(builder.fmul(d[0], d[0]), builder.fmul(d[1], d[1])),
                              builder.fmul(d[2], d[2]))
            lanes = ir.Constant(ity, list(range(VECTOR * k, VECTOR * (k + 1))))
            tree.append(builder.select(builder.icmp_signed("<", lanes, nw_v), sq, zero_v))
        while len(tree) > 1:                       # value l += value l + h, h = rows/2 .. 8
            h = len(tree) // 2
            tree = [builder.fadd(tree[k], tree[k + h]) for k in range(h)]
        e = [builder.extract_element(tree[0], ir.Constant(i64, k)) for k in range(VECTOR)]
        while len(e) > 1:                          # ((e0 + e1) + (e2 + e3)) + ((e4 + e5) + ...)
            e = [builder.fadd(e[k], e[k + 1]) for k in range(0, len(e), 2)]
        return e[0]

    return codegen


def _window_full_codegen(rows, group):
    """LLVM IR of window_sums (see block_kernels) for blocks of `rows` values, with up to
    `group` grid points per pass over the block."""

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
            for k in range(rows // VECTOR):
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


@functools.lru_cache(maxsize=None)
def block_kernels(rows: int):
    """(lag_dots, window_sum, window_sums) for blocks of ``rows`` values (a multiple of 32
    whose eighth is a power of 2); the contracts are those of :func:`toolchain.block_kernels`."""
    if rows % (VECTOR * LAG_ROWS) or (rows // VECTOR) & (rows // VECTOR - 1):
        raise ValueError(f"rows must be a multiple of {VECTOR * LAG_ROWS} whose eighth is a "
                         f"power of 2, got {rows}")
    lag_cg = _lag_codegen(rows)
    tree_cg = _window_codegen(rows)
    full_cg = _window_full_codegen(rows, WINDOW_GROUP)

    @intrinsic
    def lag_dots(typingctx, RX, RY, RZ, acc, nrows, nlag):
        if all(map(_is_c_vector, (RX, RY, RZ, acc))):
            return types.void(RX, RY, RZ, acc, nrows, nlag), lag_cg

    @intrinsic
    def window_sum(typingctx, PX, PY, PZ, a0, N, nw):
        if all(map(_is_c_vector, (PX, PY, PZ))):
            return types.float64(PX, PY, PZ, a0, N, nw), tree_cg

    @intrinsic
    def window_sums(typingctx, PX, PY, PZ, a0, grid, out):
        if (all(map(_is_c_vector, (PX, PY, PZ)))
                and isinstance(grid, types.Array) and grid.ndim == 1
                and isinstance(grid.dtype, types.Integer)
                and isinstance(out, types.Array) and out.ndim == 1
                and out.dtype == types.float64):
            return types.void(PX, PY, PZ, a0, grid, out), full_cg

    return lag_dots, window_sum, window_sums


# ---- the probe -----------------------------------------------------------------------
PROBE_ROWS = 32
_probe_lag, _probe_tree, _probe_full = block_kernels(PROBE_ROWS)


@jit(refcounting=False)
def _probe(R, acc, nlag, P, a0, N, nw, grid, out, hinted):
    prefetch(hinted, 0, 0)
    prefetch_for_write(hinted, 1, 0)
    prefetch(R[0], 0, 0)
    _probe_lag(R[0], R[1], R[2], acc, PROBE_ROWS, nlag)
    _probe_full(P[0], P[1], P[2], a0, grid, out)
    return _probe_tree(P[0], P[1], P[2], a0, N, nw)


def self_test(*, remembered: bool = True) -> None:
    """Compile (or load from Numba's cache) one small function that uses every feature
    above, with 32-row blocks, and check its numbers against numpy (window_sum bit for bit,
    the fused multiply-add sums to 1e-13 of their terms' magnitude).  Raises on any failure:
    :mod:`toolchain` then selects the plain path.

    A pass is remembered like Numba's own cache, by a marker file in ``__pycache__`` named
    by everything the result depends on (the Python, Numba and llvmlite versions, the
    host CPU and its features, Numba's CPU overrides and this file's source), so that
    later processes skip the compile: it would cost every import of the package the
    start-up of Numba's code generator.  ``remembered=False`` runs it regardless.
    """
    marker = _pass_marker()
    if remembered and marker.exists():
        return
    _run_self_test()
    try:
        marker.parent.mkdir(exist_ok=True)
        marker.write_text("passed\n")
    except OSError:   # a read-only install: test again next time
        pass


def _pass_marker() -> Path:
    here = Path(__file__)
    key = "\n".join([sys.version, numba.__version__, llvmlite.__version__, platform.machine(),
                     llvm.get_host_cpu_name(), llvm.get_host_cpu_features().flatten(),
                     os.environ.get("NUMBA_CPU_NAME", ""),
                     os.environ.get("NUMBA_CPU_FEATURES", ""),
                     hashlib.sha256(here.read_bytes()).hexdigest()])
    digest = hashlib.sha256(key.encode()).hexdigest()[:20]
    return here.parent / "__pycache__" / f"fast-path-self-test-{digest}.passed"


def _run_self_test() -> None:
    rng = np.random.default_rng(20261221)
    nlag = 2 * VECTOR
    R = rng.normal(size=(3, PROBE_ROWS + nlag + 4))
    acc = np.zeros(nlag)
    P = rng.normal(size=(3, 3 * PROBE_ROWS)).cumsum(axis=1)
    a0, N, nw = PROBE_ROWS, 5, 19
    grid = np.array([1, 3, 8, 13, 21, 32], np.int64)
    out = np.zeros(grid.size)
    tree = _probe(R, acc, nlag, P, a0, N, nw, grid, out, np.zeros((2, 4)))
    lag_terms = np.array([R[:, :PROBE_ROWS] * R[:, m:m + PROBE_ROWS] for m in range(nlag)])
    _close("lag_dots", acc, lag_terms.sum(axis=(1, 2)), np.abs(lag_terms).sum(axis=(1, 2)))
    win = np.array([((P[:, a0:a0 + PROBE_ROWS] - P[:, a0 - n:a0 - n + PROBE_ROWS]) ** 2)
                    .sum() for n in grid])
    _close("window_sums", out, win, win)
    d = P[:, a0:a0 + PROBE_ROWS] - P[:, a0 - N:a0 - N + PROBE_ROWS]
    v = [(d[0, l] * d[0, l] + d[1, l] * d[1, l]) + d[2, l] * d[2, l] if l < nw else 0.0
         for l in range(PROBE_ROWS)]
    h = PROBE_ROWS // 2
    while h >= VECTOR:
        v = [v[l] + v[l + h] for l in range(h)]
        h //= 2
    while len(v) > 1:
        v = [v[k] + v[k + 1] for k in range(0, len(v), 2)]
    if tree != v[0]:
        raise ArithmeticError(f"window_sum gave {tree!r}, its fixed order gives {v[0]!r}")


def _close(name, got, want, scale):
    if not np.all(np.abs(got - want) <= 1e-13 * scale):
        raise ArithmeticError(f"{name} gave {got!r}, numpy {want!r}")
