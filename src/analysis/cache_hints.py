"""Software prefetch for Numba kernels: a re-export of :func:`toolchain.prefetch` and
:func:`toolchain.prefetch_for_write` (hints only, no effect on results; no-ops on the plain
path).  New code imports them from :mod:`toolchain`."""

from toolchain import prefetch, prefetch_for_write

__all__ = ["prefetch", "prefetch_for_write"]
