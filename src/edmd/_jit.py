"""How the edmd kernels are compiled: the compiler options, in one place (private).

Every kernel module of the package takes its decorators and the prefetch hint from
here, and here from :mod:`toolchain` (the fence around Numba's private options, with a
plain-Numba fallback):

``kernel``
    A compiled function that allocates nothing, compiled without Numba's
    reference-counting runtime on the fast path (``refcounting=False``): passing the
    state arrays down the call chain then costs no atomic increments.
    ``error_model="numpy"``: a float division by zero gives inf/nan instead of raising,
    so divisions carry no test-and-branch.
``inline``
    The same, inlined at the Numba IR level into its callers (the hot helpers
    of the event loop): an out-of-line call passes every array as an exploded
    struct of about ten words on the stack.
``allocating``
    A compiled function that allocates its results (placement, diagnostics).
``prefetch``
    :func:`toolchain.prefetch`, a cache hint (no effect on results).

All are cached on disk (``__pycache__`` next to the sources).  Numba's cache
checks only the source file of the compiled function itself, not the files of
the functions it inlines or calls, and the kernels are split over several
modules: :func:`_invalidate_stale_cache` therefore clears the package's cache
whenever any kernel source has changed, so a cached kernel never runs with an
old copy of a helper from another module.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import toolchain
from toolchain import prefetch

__all__ = ["kernel", "inline", "allocating", "prefetch"]

_HERE = Path(__file__).resolve().parent
_STAMP = "edmd-kernel-sources.sha256"


def _invalidate_stale_cache(directory: Path = _HERE) -> bool:
    """Delete the Numba cache of the kernel modules if any of their sources changed.

    The stamp (a hash of every ``_*.py`` file of the package) is kept beside the
    cache; returns True if the cache was cleared.  A read-only installation keeps
    whatever cache it has (nothing can be written there anyway).
    """
    digest = hashlib.sha256()
    for path in sorted(directory.glob("_*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    stamp = digest.hexdigest()
    cache = directory / "__pycache__"
    stamp_file = cache / _STAMP
    try:
        if stamp_file.exists() and stamp_file.read_text() == stamp:
            return False
        cache.mkdir(exist_ok=True)
        for f in list(cache.glob("_*.nbi")) + list(cache.glob("_*.nbc")):
            f.unlink(missing_ok=True)
        stamp_file.write_text(stamp)
    except OSError:
        return False
    return True


_invalidate_stale_cache()

kernel = toolchain.jit(refcounting=False, error_model="numpy")
inline = toolchain.jit(refcounting=False, error_model="numpy", inline="always")
allocating = toolchain.jit()
