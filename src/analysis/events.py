"""The one data contract between the simulators and the analysis layer.

Both simulators (``dsmc`` and ``edmd``) emit, in chunks, one row per
tracer--gas collision.  A chunk is a :class:`CollisionEvents`: a small
dataclass of plain numpy arrays (struct-of-arrays, so Numba kernels can fill
preallocated buffers and the accumulators can read them without copies).

=============  ==========  ====================================================
field          shape       meaning
=============  ==========  ====================================================
``tracer``     (n,) int64  tracer index, 0 <= tracer < n_tracers
``time``       (n,) f8     simulation time of the collision (scaled /
                           thermostatted time for DSMC, MD time for EDMD)
``position``   (n, 3) f8   unwrapped tracer position at contact
``v_pre``      (n, 3) f8   tracer velocity just before the collision
``v_post``     (n, 3) f8   tracer velocity just after the collision
=============  ==========  ====================================================

Rows of one tracer must appear in time order, within a chunk and across
chunks; rows of different tracers may be interleaved arbitrarily.  Units are
whatever the simulator uses, consistently within a run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CollisionEvents"]


@dataclass(frozen=True)
class CollisionEvents:
    """A chunk of tracer--gas collision events (see module docstring)."""

    tracer: np.ndarray
    time: np.ndarray
    position: np.ndarray
    v_pre: np.ndarray
    v_post: np.ndarray

    def __post_init__(self):
        n = np.shape(self.tracer)[0] if np.ndim(self.tracer) == 1 else -1
        if n < 0:
            raise ValueError(f"tracer must be a 1-d array, got shape {np.shape(self.tracer)}")
        if np.shape(self.time) != (n,):
            raise ValueError(f"time must have shape ({n},), got {np.shape(self.time)}")
        for name in ("position", "v_pre", "v_post"):
            shape = np.shape(getattr(self, name))
            if shape != (n, 3):
                raise ValueError(f"{name} must have shape ({n}, 3), got {shape}")

    def __len__(self) -> int:
        return int(self.tracer.shape[0])

    @classmethod
    def empty(cls, n: int = 0) -> "CollisionEvents":
        """Preallocated buffers for ``n`` events (what a kernel fills)."""
        return cls(
            tracer=np.zeros(n, dtype=np.int64),
            time=np.zeros(n, dtype=np.float64),
            position=np.zeros((n, 3), dtype=np.float64),
            v_pre=np.zeros((n, 3), dtype=np.float64),
            v_post=np.zeros((n, 3), dtype=np.float64),
        )

    def head(self, n: int) -> "CollisionEvents":
        """The first ``n`` rows (views, no copy): a kernel filled ``n`` slots."""
        return CollisionEvents(
            self.tracer[:n], self.time[:n], self.position[:n], self.v_pre[:n], self.v_post[:n]
        )

    @classmethod
    def concatenate(cls, chunks) -> "CollisionEvents":
        chunks = list(chunks)
        return cls(*(np.concatenate([getattr(c, f) for c in chunks]) for f in
                     ("tracer", "time", "position", "v_pre", "v_post")))

    def as_contiguous(self) -> "CollisionEvents":
        """Arrays with the dtypes and C layout the Numba accumulators expect."""
        return CollisionEvents(
            np.ascontiguousarray(self.tracer, dtype=np.int64),
            np.ascontiguousarray(self.time, dtype=np.float64),
            np.ascontiguousarray(self.position, dtype=np.float64),
            np.ascontiguousarray(self.v_pre, dtype=np.float64),
            np.ascontiguousarray(self.v_post, dtype=np.float64),
        )
