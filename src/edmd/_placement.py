"""Initial positions of the EDMD spheres (private)."""

from __future__ import annotations

import numpy as np

from ._jit import allocating


@allocating
def random_sequential_insertion(L, radii, max_tries, u):
    """Overlap-free random positions: each sphere in turn at uniform random places.

    ``u`` is a (tries, 3) array of uniforms from the caller's generator (so the
    configuration is fixed by the seed); returns (positions, used) or used = -1
    if some sphere found no place within ``max_tries`` attempts.
    """
    n = radii.shape[0]
    rmax = 0.0
    for i in range(n):
        if radii[i] > rmax:
            rmax = radii[i]
    # cells of at least the largest contact distance, about one sphere each: a dilute box
    # would otherwise need (L / sigma)^3 cells; the grid decides nothing, only which placed
    # spheres a candidate is tested against (all those it could overlap)
    m = max(1, min(int(L / (2.0 * rmax)), int(round(n ** (1.0 / 3.0)))))
    w = L / m
    head = np.full(m * m * m, -1, np.int64)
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
            x2 = u[k, 2] * L
            k += 1
            c0 = min(int(x0 / w), m - 1)
            c1 = min(int(x1 / w), m - 1)
            c2 = min(int(x2 / w), m - 1)
            ok = True
            for dx in range(-1, 2):
                for dy in range(-1, 2):
                    for dz in range(-1, 2):
                        if not ok:
                            break
                        nx = (c0 + dx) % m
                        ny = (c1 + dy) % m
                        nz = (c2 + dz) % m
                        j = head[(nx * m + ny) * m + nz]
                        while j >= 0:
                            e0 = pos[j, 0] - x0
                            e1 = pos[j, 1] - x1
                            e2 = pos[j, 2] - x2
                            e0 -= L * np.rint(e0 / L)
                            e1 -= L * np.rint(e1 / L)
                            e2 -= L * np.rint(e2 / L)
                            s = radii[i] + radii[j]
                            if e0 * e0 + e1 * e1 + e2 * e2 < s * s:
                                ok = False
                                break
                            j = nxt[j]
            if ok:
                pos[i, 0] = x0
                pos[i, 1] = x1
                pos[i, 2] = x2
                c = (c0 * m + c1) * m + c2
                nxt[i] = head[c]
                head[c] = i
                placed = True
                break
        if not placed:
            return pos, -1
    return pos, k



@allocating
def outside_spheres(L, pos, rad, radius, u):
    """Which of the candidate centres ``u * L`` of spheres of ``radius`` lie outside every
    sphere (pos, rad); a candidate may overlap other candidates (test particles do not
    interact).  Returns a boolean array, one per row of ``u``."""
    n = pos.shape[0]
    rmax = 0.0
    for i in range(n):
        if rad[i] > rmax:
            rmax = rad[i]
    m = max(1, int(L / (rmax + radius)))
    w = L / m
    head = -np.ones(m * m * m, np.int64)
    nxt = -np.ones(n, np.int64)
    for i in range(n):
        c0 = min(int(pos[i, 0] / w), m - 1)
        c1 = min(int(pos[i, 1] / w), m - 1)
        c2 = min(int(pos[i, 2] / w), m - 1)
        c = (c0 * m + c1) * m + c2
        nxt[i] = head[c]
        head[c] = i
    ok = np.ones(u.shape[0], np.bool_)
    for k in range(u.shape[0]):
        x0 = u[k, 0] * L
        x1 = u[k, 1] * L
        x2 = u[k, 2] * L
        c0 = min(int(x0 / w), m - 1)
        c1 = min(int(x1 / w), m - 1)
        c2 = min(int(x2 / w), m - 1)
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    j = head[(((c0 + dx) % m) * m + (c1 + dy) % m) * m + (c2 + dz) % m]
                    while j >= 0 and ok[k]:
                        e0 = pos[j, 0] - x0
                        e1 = pos[j, 1] - x1
                        e2 = pos[j, 2] - x2
                        e0 -= L * np.rint(e0 / L)
                        e1 -= L * np.rint(e1 / L)
                        e2 -= L * np.rint(e2 / L)
                        s = rad[j] + radius
                        if e0 * e0 + e1 * e1 + e2 * e2 < s * s:
                            ok[k] = False
                        j = nxt[j]
    return ok
