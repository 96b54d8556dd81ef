"""toolchain: the fence around the private Numba and llvmlite features the kernels use.

Both simulators, ``dsmc`` and ``edmd``, and ``analysis`` compile their kernels through
this package and import none of Numba's or llvmlite's internals themselves; it imports
nothing of theirs.  It has two implementations of one interface:

``fast`` (:mod:`toolchain._fast`)
    kernels compiled without the reference-counting runtime (the private option
    ``_nrt=False``), software prefetch (``llvm.prefetch``) and three vector kernels
    written in LLVM IR with explicit fused multiply-adds;
``plain`` (:mod:`toolchain._plain`)
    ``numba.njit`` with documented options only, prefetch hints as no-ops, the
    vector kernels as plain loops in the same summation order.

Selection, once, at import: ``plain`` if the environment variable
``HCS_TRACER_PLAIN_NUMBA`` is set to anything but ``""`` or ``"0"``; otherwise
``fast`` if :func:`toolchain._fast.self_test` passes (imports, definitions, a first
compile of one function that uses every fast feature, and its numbers against numpy; a
pass is remembered in ``__pycache__`` for the same versions, CPU and source), else
``plain`` with a :class:`RuntimeWarning` that gives the reason.  :data:`MODE`
says which one is in use and :data:`PLAIN_REASON` why.

What the choice changes (``tests/test_toolchain.py`` runs both on the same events):
DSMC trajectories are bit-identical (the runtime only counts references);
every analysis total is bit-identical except the lag sums ⟨r_i·r_{i+k-1}⟩ and the
full-block window sums |R_N|², which the fast kernels round once per fused
multiply-add: there the two paths agree to 1e-12 of the sum of the magnitudes of
the terms.  Kernels of the two paths are cached on disk under different names, so
neither loads the other's machine code.

Tested with numba 0.68.1 and llvmlite 0.50.0 (the caps in ``pyproject.toml``).
"""

from __future__ import annotations

import os
import warnings

__all__ = ["MODE", "PLAIN_REASON", "ENVIRONMENT_VARIABLE", "VECTOR", "jit", "prefetch",
           "prefetch_for_write", "block_kernels"]

ENVIRONMENT_VARIABLE = "HCS_TRACER_PLAIN_NUMBA"


def _select():
    if os.environ.get(ENVIRONMENT_VARIABLE, "") not in ("", "0"):
        return "plain", f"{ENVIRONMENT_VARIABLE}={os.environ[ENVIRONMENT_VARIABLE]}"
    try:
        from . import _fast

        _fast.self_test()
    except Exception as exc:  # noqa: BLE001 - any failure of the fast path selects the plain one
        reason = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
        warnings.warn(f"the fast Numba path is unavailable ({reason}); the kernels use plain "
                      f"Numba (same trajectories, analysis sums equal to 1e-12, slower)",
                      RuntimeWarning, stacklevel=3)
        return "plain", reason
    return "fast", None


MODE, PLAIN_REASON = _select()

if MODE == "fast":
    from . import _fast as _impl
else:
    from . import _plain as _impl

VECTOR = _impl.VECTOR
prefetch = _impl.prefetch
prefetch_for_write = _impl.prefetch_for_write


def jit(*, cache: bool = True, refcounting: bool = True, **options):
    """Decorator: ``numba.njit(cache=cache, **options)`` for a kernel of this repository.

    ``refcounting=False`` (used on the fast path only): compile without Numba's
    reference-counting runtime; the function must not allocate.  A kernel that calls
    another one compiled here, or :func:`prefetch` or the :func:`block_kernels`, must be
    compiled here too (its machine code contains theirs).  ``options`` are documented
    ``numba.njit`` options (``error_model``, ``inline``, ...).
    """
    return _impl.jit(cache=cache, refcounting=refcounting, **options)


def block_kernels(rows: int):
    """The three vector kernels for blocks of ``rows`` values (128 in ``analysis``; a multiple
    of 32 whose eighth is a power of 2), as ``(lag_dots, window_sum, window_sums)``.

    Arguments P*, R* are 1-d C-contiguous float64 arrays (three components of one vector
    each), acc and out float64 arrays, grid an integer array.  Every order below is fixed
    by the arguments alone, whatever the CPU:

    ``lag_dots(RX, RY, RZ, acc, nrows, nlag)``
        acc[m] += sum over rows y < nrows of R_y . R_{y+m}, for m < nlag (a multiple of
        VECTOR; R readable up to rows + nlag - 1, zero rows past nrows add nothing).  Lane
        m is updated row by row in the order y = 32c + d + 8a (c, d, a ascending; d < 8,
        a < 4) by ``acc = ((acc + x x') + y y') + z z'``, each step one fused multiply-add
        on the fast path.
    ``window_sum(PX, PY, PZ, a0, N, nw)`` -> float
        sum over l < nw (<= rows) of |P[a0 + l] - P[a0 - N + l]|^2: the squares
        ``(dx dx + dy dy) + dz dz`` zero-padded to ``rows`` values, then v[l] += v[l + h]
        for h = rows/2, ..., 8, then the eight left by adjacent pairs,
        ((v0 + v1) + (v2 + v3)) + ((v4 + v5) + (v6 + v7)).  No fused operation: both
        paths give the same bits.  P is read up to a0 + rows on the fast path.
    ``window_sums(PX, PY, PZ, a0, grid, out)``
        out[g] += sum over l < rows of |P[a0 + l] - P[a0 - N + l]|^2, N = grid[g] <= a0,
        for every g: per grid point eight lane sums, lane j over l = 8k + j (k ascending)
        by ``acc = ((acc + dx dx) + dy dy) + dz dz`` (fused on the fast path), then
        v[l] += v[l + h] for h = 4, 2, 1.
    """
    return _impl.block_kernels(int(rows))
