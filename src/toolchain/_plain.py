"""The plain path: the interfaces of :mod:`toolchain._fast` in public Numba only.

Nothing here imports llvmlite or ``numba.core``, passes a private option or writes IR:
``numba.njit`` with its documented options and plain loops.  The loops follow the
summation order of the fast kernels step by step; they differ from them only where
the fast kernels fuse a multiply and an add into one rounding (``lag_dots``,
``window_sums``), i.e. at the rounding level.
"""

from __future__ import annotations

import functools
import types as pytypes

import numba
import numpy as np

__all__ = ["jit", "prefetch", "prefetch_for_write", "block_kernels", "VECTOR", "QUALNAME_SUFFIX"]

VECTOR = 8                      # the fast kernels' vector width (padding of callers' scratch)
QUALNAME_SUFFIX = "__plain"     # plain-path kernels are cached under their own names


def jit(*, cache: bool = True, refcounting: bool = True, **options):
    """``numba.njit(cache=cache, **options)`` on a copy of the function named
    ``<qualname>__plain``; ``refcounting`` is ignored (the runtime stays on).

    The copy matters for the on-disk cache: Numba keys a cached function by its file,
    line and qualified name, not by the kernels it calls, so a kernel compiled on the
    fast path (with intrinsics inlined into it) would otherwise be loaded again here.
    """
    del refcounting

    def decorate(fn):
        copy = pytypes.FunctionType(fn.__code__, fn.__globals__, fn.__name__,
                                    fn.__defaults__, fn.__closure__)
        copy.__kwdefaults__ = fn.__kwdefaults__
        copy.__doc__ = fn.__doc__
        copy.__module__ = fn.__module__
        copy.__qualname__ = fn.__qualname__ + QUALNAME_SUFFIX
        return numba.njit(cache=cache, **options)(copy)

    return decorate


@numba.njit(inline="always")
def prefetch(arr, i, j):
    """No-op: a cache hint has no plain-Numba spelling."""
    return None


@numba.njit(inline="always")
def prefetch_for_write(arr, i, j):
    """No-op: a cache hint has no plain-Numba spelling."""
    return None


@functools.lru_cache(maxsize=None)
def block_kernels(rows: int):
    """(lag_dots, window_sum, window_sums) for blocks of ``rows`` values, as plain loops in
    the fast kernels' order (contracts: :func:`toolchain.block_kernels`)."""
    if rows % (4 * VECTOR) or (rows // VECTOR) & (rows // VECTOR - 1):
        raise ValueError(f"rows must be a multiple of {4 * VECTOR} whose eighth is a "
                         f"power of 2, got {rows}")
    groups = rows // 4

    @numba.njit
    def lag_dots(RX, RY, RZ, acc, nrows, nlag):
        for g in range(groups):
            row0 = 4 * VECTOR * (g // VECTOR) + g % VECTOR
            for a in range(4):
                y = row0 + VECTOR * a
                live = y < nrows
                rx = RX[y] if live else 0.0
                ry = RY[y] if live else 0.0
                rz = RZ[y] if live else 0.0
                for m in range(nlag):
                    s = acc[m] + rx * RX[y + m]
                    s = s + ry * RY[y + m]
                    acc[m] = s + rz * RZ[y + m]

    @numba.njit
    def window_sum(PX, PY, PZ, a0, N, nw):
        v = np.zeros(rows)
        lo = a0 - N
        for l in range(min(nw, rows)):
            dx = PX[a0 + l] - PX[lo + l]
            dy = PY[a0 + l] - PY[lo + l]
            dz = PZ[a0 + l] - PZ[lo + l]
            v[l] = (dx * dx + dy * dy) + dz * dz
        h = rows // 2
        while h >= VECTOR:
            for l in range(h):
                v[l] += v[l + h]
            h //= 2
        n = VECTOR
        while n > 1:
            for k in range(n // 2):
                v[k] = v[2 * k] + v[2 * k + 1]
            n //= 2
        return v[0]

    @numba.njit
    def window_sums(PX, PY, PZ, a0, grid, out):
        acc = np.empty(VECTOR)
        for g in range(grid.shape[0]):
            lo = a0 - grid[g]
            acc[:] = 0.0
            for k in range(rows // VECTOR):
                for lane in range(VECTOR):
                    o = VECTOR * k + lane
                    dx = PX[a0 + o] - PX[lo + o]
                    dy = PY[a0 + o] - PY[lo + o]
                    dz = PZ[a0 + o] - PZ[lo + o]
                    acc[lane] = ((acc[lane] + dx * dx) + dy * dy) + dz * dz
            h = VECTOR // 2
            while h >= 1:
                for l in range(h):
                    acc[l] = acc[l] + acc[l + h]
                h //= 2
            out[g] = out[g] + acc[0]

    return lag_dots, window_sum, window_sums
