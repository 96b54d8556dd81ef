"""Numba kernels of the accumulator: the check of a chunk before anything is folded in.

A chunk is taken whole or refused.  :func:`check_rows` decides, fast, whether every row
is valid and advances the per-tracer last times it keeps (the caller restores them if a
row is refused); :func:`validate_chunk` is the reference check, row by row, that names
the first invalid row and why.  The two find the same first invalid row (tested with
random bad values, within and across blocks of CHECK_BLOCK rows).

A row is valid if its tracer index is in range, its time, position and velocities are
finite, neither velocity is zero and its time is not before the tracer's previous row.
"""

from __future__ import annotations

import numpy as np

from toolchain import jit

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


@jit()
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


@jit(error_model="numpy")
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

