"""Cell lists and cell crossings of the EDMD event loop (private).

A cubic grid of M^3 cells of edge w = L/M >= the largest contact distance, so
every pair that can touch before one of them leaves its cell lies in the 27
cells around either.  Hard disks (every z and v_z exactly 0) use a square grid
of M^2 cells, one layer in z (M_z = 1), and the 9 cells around a cell; the
number of layers is read from the size of ``head`` (:func:`layers`), so the
kernels take the same arguments in both dimensions.  Each cell holds a doubly
linked list of its particles (``head`` per cell, ``nxt`` / ``prv`` per
particle; -1 ends a list); a particle's cell coordinates and linear index
(cx M + cy) M_z + cz are in its event row ``IE[i, E_CELL:E_CELL + 4]``.
Invariant: a particle is in exactly
the list of the cell that contains its position at its own time, between its
crossings (a crossing event moves it to the neighbour cell at the moment it
reaches the face).

The exit time of ``exit_time`` is branch-free (the signs of v are
unpredictable): it takes the face of each axis from the sign of v with
selects, with the operands of the branchy formula, so the results are the same
bit for bit.
"""

from __future__ import annotations

import numpy as np

from ._jit import inline, kernel
from ._layout import E_CELL, P_T, P_V

@kernel
def cell_index(x, w, m):
    c = int(x / w)
    if c < 0:
        c = 0
    elif c >= m:
        c = m - 1
    return c


@inline
def layers(head, m):
    """M_z, the cell layers along z of a grid of m cells along x and y: 1 (disks) if
    ``head`` holds m^2 cells, else m."""
    return 1 if head.shape[0] == m * m else m


@inline
def neighbour_cell(cx, cy, cz, q, m, mz):
    """Linear index of neighbour q (0..26: the offsets -1..1 along x, then y, then z) of
    cell (cx, cy, cz) on a periodic grid of m x m x mz cells.  With mz = 1 the offsets
    along z all give the same layer: callers visit only q % 3 == 1 there."""
    return ((((cx + q // 9 - 1) % m) * m + (cy + (q // 3) % 3 - 1) % m) * mz
            + (cz + q % 3 - 1) % mz)


@inline
def skip_neighbour(q, mz):
    """Neighbour q repeats one already visited (one layer in z: only q % 3 == 1 is new)."""
    return mz == 1 and q % 3 != 1


@kernel
def build_cells(P, w, m, IE, head, nxt, prv):
    head[:] = -1
    mz = layers(head, m)
    n = P.shape[0]
    for i in range(n):
        cx = cell_index(P[i, 0], w, m)
        cy = cell_index(P[i, 1], w, m)
        cz = cell_index(P[i, 2], w, mz)
        IE[i, E_CELL] = cx
        IE[i, E_CELL + 1] = cy
        IE[i, E_CELL + 2] = cz
        cell_insert(i, (cx * m + cy) * mz + cz, IE, head, nxt, prv)


@inline
def cell_remove(i, c, head, nxt, prv):
    p = prv[i]
    nx = nxt[i]
    if p >= 0:
        nxt[p] = nx
    else:
        head[c] = nx
    if nx >= 0:
        prv[nx] = p


@inline
def cell_insert(i, c, IE, head, nxt, prv):
    IE[i, E_CELL + 3] = c
    prv[i] = -1
    h = head[c]
    nxt[i] = h
    if h >= 0:
        prv[h] = i
    head[c] = i


@inline
def exit_time(i, t, P, IE, w):
    """Time from t to the exit of ``i`` from its cell, and the face code axis*2 + (v > 0)."""
    dti = t - P[i, P_T]
    best = np.inf
    code = -1
    # branch-free (the signs of v are unpredictable): the same operands as
    # ((cc + 1) w - x)/v for v > 0, (cc w - x)/v for v < 0, no exit for v = 0
    for a in range(3):
        cc = np.int64(IE[i, E_CELL + a])
        v = P[i, P_V + a]
        x = P[i, a] + v * dti
        up = np.int64(v > 0.0)
        tau = ((cc + up) * w - x) / v
        tau = np.inf if v == 0.0 else tau
        tau = 0.0 if tau < 0.0 else tau
        better = tau < best
        best = tau if better else best
        code = 2 * a + up if better else code
    return best, code



@inline
def cross_face(i, t, face, P, img, IE, head, nxt, prv, m, L):
    """Move ``i`` through the face ``face`` (axis*2 + (v > 0)) of its cell at time t.

    Advances it to t, wraps it into the box (counting the image), and moves it
    to the neighbour cell's list.  The linear index (cx m + cy) m_z + cz moves by
    +-1, +-m_z or +-m m_z (periodic wrap): no division, and no branch on the
    (unpredictable) direction.  Disks never cross a face along z (v_z = 0).
    """
    mz = layers(head, m)
    a = face >> 1
    up = face & 1
    ca = IE[i, E_CELL + a]
    c = IE[i, E_CELL + 3]
    stride = 1 if a == 2 else (mz if a == 1 else m * mz)
    side = mz if a == 2 else m
    step = 2 * up - 1
    ca += step
    c += step * stride
    wrap = 0
    if ca == side:
        ca = 0
        c -= side * stride
        wrap = 1
    elif ca < 0:
        ca = side - 1
        c += side * stride
        wrap = -1
    dt = t - P[i, P_T]
    P[i, 0] += P[i, 4] * dt
    P[i, 1] += P[i, 5] * dt
    P[i, 2] += P[i, 6] * dt
    P[i, P_T] = t
    if wrap != 0:
        if wrap > 0:
            P[i, a] -= L
        else:
            P[i, a] += L
        img[i, a] += wrap
    cell_remove(i, IE[i, E_CELL + 3], head, nxt, prv)
    IE[i, E_CELL + a] = ca
    cell_insert(i, c, IE, head, nxt, prv)
