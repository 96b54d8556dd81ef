"""Initial positions of the EDMD spheres (private).

Both placements test a candidate centre against the spheres already placed in the 27 cells
around it, on a grid of cells at least as large as the largest contact distance and holding
about one sphere each; the grid only selects which spheres a candidate is tested against
(all those it could overlap), so the positions depend on the uniforms alone.  Disks: the
uniforms have two columns (x, y), every z is 0, and the grid is square (one layer in z, the
9 cells around a cell).
"""

from __future__ import annotations

import numpy as np

from ._cells import neighbour_cell, skip_neighbour
from ._jit import allocating, inline


@inline
def _cell_of(x, w, m):
    return min(int(x / w), m - 1)


@inline
def _overlaps(x0, x1, x2, r, pos, rad, head, nxt, m, mz, w, L):
    """Does a sphere of radius r at x overlap one of the spheres in the grid?"""
    c0 = _cell_of(x0, w, m)
    c1 = _cell_of(x1, w, m)
    c2 = _cell_of(x2, w, mz)
    for q in range(27):
        if skip_neighbour(q, mz):
            continue
        j = head[neighbour_cell(c0, c1, c2, q, m, mz)]
        while j >= 0:
            e0 = pos[j, 0] - x0
            e1 = pos[j, 1] - x1
            e2 = pos[j, 2] - x2
            e0 -= L * np.rint(e0 / L)
            e1 -= L * np.rint(e1 / L)
            e2 -= L * np.rint(e2 / L)
            s = r + rad[j]
            if e0 * e0 + e1 * e1 + e2 * e2 < s * s:
                return True
            j = nxt[j]
    return False


@inline
def _grid_side(L, n, contact, d):
    """Cells per side: at least ``contact`` wide, about one sphere each (d: the dimension)."""
    return max(1, min(int(L / contact), int(round(n ** (1.0 / d)))))


@inline
def _add(i, x0, x1, x2, head, nxt, m, mz, w):
    c = (_cell_of(x0, w, m) * m + _cell_of(x1, w, m)) * mz + _cell_of(x2, w, mz)
    nxt[i] = head[c]
    head[c] = i


@allocating
def random_sequential_insertion(L, radii, max_tries, u):
    """Overlap-free random positions: each sphere in turn at uniform random places.

    ``u`` is a (tries, 3) array of uniforms from the caller's generator (so the
    configuration is fixed by the seed), (tries, 2) for disks (z = 0); returns
    (positions, used) or used = -1 if some sphere found no place within
    ``max_tries`` attempts.
    """
    n = radii.shape[0]
    d = u.shape[1]
    rmax = 0.0
    for i in range(n):
        if radii[i] > rmax:
            rmax = radii[i]
    m = _grid_side(L, n, 2.0 * rmax, d)
    mz = m if d == 3 else 1
    w = L / m
    head = np.full(m * m * mz, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    pos = np.zeros((n, 3))
    k = 0
    ntot = u.shape[0]
    for i in range(n):
        placed = False
        for _ in range(max_tries):
            if k >= ntot:
                return pos, -1
            x0 = u[k, 0] * L
            x1 = u[k, 1] * L
            x2 = u[k, 2] * L if d == 3 else 0.0
            k += 1
            if not _overlaps(x0, x1, x2, radii[i], pos, radii, head, nxt, m, mz, w, L):
                pos[i, 0] = x0
                pos[i, 1] = x1
                pos[i, 2] = x2
                _add(i, x0, x1, x2, head, nxt, m, mz, w)
                placed = True
                break
        if not placed:
            return pos, -1
    return pos, k


@allocating
def outside_spheres(L, pos, rad, radius, u):
    """Which of the candidate centres ``u * L`` of spheres of ``radius`` lie outside every
    sphere (pos, rad); a candidate may overlap other candidates (test particles do not
    interact).  ``u`` has two columns for disks (z = 0).  Returns a boolean array, one per
    row of ``u``."""
    n = pos.shape[0]
    d = u.shape[1]
    rmax = 0.0
    for i in range(n):
        if rad[i] > rmax:
            rmax = rad[i]
    m = _grid_side(L, n, rmax + radius, d)
    mz = m if d == 3 else 1
    w = L / m
    head = np.full(m * m * mz, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    for i in range(n):
        _add(i, pos[i, 0], pos[i, 1], pos[i, 2], head, nxt, m, mz, w)
    ok = np.ones(u.shape[0], np.bool_)
    for k in range(u.shape[0]):
        z = u[k, 2] * L if d == 3 else 0.0
        ok[k] = not _overlaps(u[k, 0] * L, u[k, 1] * L, z, radius, pos, rad, head,
                              nxt, m, mz, w, L)
    return ok
