"""The binary collision rule of inelastic hard spheres and its guards (private).

Collision rule (paper Eq. a1 for the tracer; both partners in general): with
g = v_i - v_j and n the unit vector from j to i at contact,

    v_i' = v_i - (m_j/(m_i+m_j)) (1+alpha_ij) (g.n) n,
    v_j' = v_j + (m_i/(m_i+m_j)) (1+alpha_ij) (g.n) n,

i.e. momentum dp n with dp = m_i m_j/(m_i+m_j) (1+alpha_ij) (g.n) passes from i
to j.  The TC model (Luding & McNamara, Granular Matter 1, 113 (1998)) makes a
collision elastic if either sphere collided less than t_c before; the collapse
watch counts, per sphere, runs of collisions closer than ``collapse_dt``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import inline


@inline
def contact_normal(d0, d1, d2, L):
    """Unit normal (n0, n1, n2) and length of the minimum image of the separation d."""
    d0 -= L * np.rint(d0 / L)
    d1 -= L * np.rint(d1 / L)
    d2 -= L * np.rint(d2 / L)
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return d0 / dist, d1 / dist, d2 / dist, dist


@inline
def normal_impulse(mi, mj, alpha, gn):
    """dp = m_i m_j/(m_i+m_j) (1 + alpha) (g.n): i's velocity changes by -dp/m_i n."""
    mred = mi * mj / (mi + mj)
    return mred * (1.0 + alpha) * gn


@inline
def tc_restitution(alpha, t, t_c, t_last_i, t_last_j):
    """(restitution, elastic?) of a collision at t under the TC model (t_c = 0: off)."""
    if t_c > 0.0 and (t - t_last_i < t_c or t - t_last_j < t_c):
        return 1.0, True
    return alpha, False


@inline
def watch_collapse(p, t, t_last, fast, collapse_dt):
    """Record a collision of p at t: the run of fast collisions grows or restarts."""
    if t - t_last[p] < collapse_dt:
        fast[p] += 1
    else:
        fast[p] = 0
    t_last[p] = t
