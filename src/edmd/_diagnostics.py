"""Diagnostics of the EDMD state that do not change it (private): energies, positions at a
time, the closest pair, density fluctuations.  The neighbour loops visit the 27 cells around
a cell, or the 9 of a grid with one layer in z (disks, ``_cells.layers``)."""

from __future__ import annotations

import math

import numpy as np

from ._cells import layers, neighbour_cell, skip_neighbour
from ._jit import allocating, kernel


@kernel
def kinetic_energies(vel, mass, kind):
    """(gas, distinct tracers): the kinetic energies of the two kinds of sphere."""
    eg = 0.0
    et = 0.0
    for i in range(vel.shape[0]):
        e = 0.5 * mass[i] * (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
        if kind[i] == 1:
            et += e
        else:
            eg += e
    return eg, et


@kernel
def positions_at(t, pos, vel, tloc, img, L, out_pos, out_img):
    """Positions of all particles at time t, wrapped into [0, L), with matching image flags."""
    for i in range(pos.shape[0]):
        dt = t - tloc[i]
        for a in range(3):
            x = pos[i, a] + vel[i, a] * dt
            k = math.floor(x / L)
            out_pos[i, a] = x - k * L
            if out_pos[i, a] >= L:  # x - k L can round up to L
                out_pos[i, a] -= L
                k += 1
            out_img[i, a] = img[i, a] + k


@allocating
def min_gap(t, pos, vel, tloc, rad, kind, cell, head, nxt, m, L):
    """Smallest |r_ij| / sigma_ij - 1 over interacting pairs in neighbouring cells, and the pair."""
    gmin = np.inf
    bi = -1
    bj = -1
    mz = layers(head, m)
    n = pos.shape[0]
    for i in range(n):
        cx = cell[i, 0]
        cy = cell[i, 1]
        cz = cell[i, 2]
        xi = pos[i] + vel[i] * (t - tloc[i])
        for q in range(27):
            if skip_neighbour(q, mz):
                continue
            j = head[neighbour_cell(cx, cy, cz, q, m, mz)]
            while j >= 0:
                if j > i and not (kind[i] == 1 and kind[j] == 1):
                    xj = pos[j] + vel[j] * (t - tloc[j])
                    d = xj - xi
                    d -= L * np.rint(d / L)
                    r = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
                    gap = r / (rad[i] + rad[j]) - 1.0
                    if gap < gmin:
                        gmin = gap
                        bi = i
                        bj = j
                j = nxt[j]
    return gmin, bi, bj


@allocating
def occupancy_variance_ratio(x, L, grid, gz):
    """Variance / mean of particle counts on a coarse mesh of grid x grid x gz cells (gz = grid
    for spheres, 1 for disks); 1 for an ideal gas."""
    counts = np.zeros(grid * grid * gz)
    w = L / grid
    wz = L / gz
    for i in range(x.shape[0]):
        c0 = min(int(x[i, 0] / w), grid - 1)
        c1 = min(int(x[i, 1] / w), grid - 1)
        c2 = min(int(x[i, 2] / wz), gz - 1)
        counts[(c0 * grid + c1) * gz + c2] += 1.0
    mean = x.shape[0] / counts.shape[0]
    var = 0.0
    for c in range(counts.shape[0]):
        var += (counts[c] - mean) ** 2
    var /= counts.shape[0]
    return var / mean



@allocating
def tracer_overlaps(t, tpos, tvel, ttloc, trad, tcell, tt_last, pos, vel, tloc, rad, t_last,
                    head, nxt, m, L, tolerance):
    """Overlaps of test particles with gas spheres that no collision explains.

    A test particle may overlap a gas sphere: after a collision in which the sphere does
    not recoil it passes through it (``_predict``).  It can have entered only at a
    collision with that sphere, or the pair's relative line has changed since it entered
    (a later collision of either).  So an overlap is explained when its entry time along
    the present relative line, t + tau_in (tau_in the earlier root of |d + u tau| = s), is
    not after the later of the two last-collision times (the gas sphere's: gas-gas
    collisions only), up to ``tolerance`` (relative, of the time and of the contact).
    Returns (overlapping pairs, unexplained pairs, the worst unexplained gap |r|/s - 1,
    its test particle and gas sphere).
    """
    overlapping = 0
    unexplained = 0
    worst = 0.0
    wk = -1
    wj = -1
    mz = layers(head, m)
    for k in range(tpos.shape[0]):
        xk = tpos[k] + tvel[k] * (t - ttloc[k])
        cx = tcell[k, 0]
        cy = tcell[k, 1]
        cz = tcell[k, 2]
        for q in range(27):
            if skip_neighbour(q, mz):
                continue
            j = head[neighbour_cell(cx, cy, cz, q, m, mz)]
            while j >= 0:
                d = xk - (pos[j] + vel[j] * (t - tloc[j]))
                d -= L * np.rint(d / L)
                s = trad[k] + rad[j]
                r2 = d[0] ** 2 + d[1] ** 2 + d[2] ** 2
                if r2 < s * s * (1.0 - tolerance):
                    overlapping += 1
                    u = tvel[k] - vel[j]
                    b = d[0] * u[0] + d[1] * u[1] + d[2] * u[2]
                    u2 = u[0] ** 2 + u[1] ** 2 + u[2] ** 2
                    disc = b * b - u2 * (r2 - s * s)
                    if u2 > 0.0:
                        entry = t + (-b - math.sqrt(max(disc, 0.0))) / u2
                        slack = tolerance * (1.0 + abs(t) + s / math.sqrt(u2))
                    else:  # no relative motion: overlapping since before any change
                        entry = -np.inf
                        slack = 0.0
                    if entry > max(tt_last[k], t_last[j]) + slack:
                        unexplained += 1
                        gap = math.sqrt(r2) / s - 1.0
                        if gap < worst:
                            worst = gap
                            wk = k
                            wj = j
                j = nxt[j]
    return overlapping, unexplained, worst, wk, wj
