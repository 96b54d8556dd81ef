"""The Boltzmann limit n -> 0 from EDMD: a two-density linear extrapolation and its plan.

DSMC solves the Boltzmann(-Lorentz) equation, the n -> 0 limit of a gas of hard spheres;
EDMD simulates the gas at a finite number density n (in sigma^-3).  A quantity Q measured
by EDMD at density n is Q(n) = Q(0) + b n + O(n^2): the O(n) term holds the excluded volume
and the correlated (ring) collisions of a real gas.  Two densities n_a < n_b give

    Q(0) = w_a Q(n_a) - w_b Q(n_b),   w_a = n_b/(n_b - n_a),  w_b = n_a/(n_b - n_a),
    SE(Q(0))^2 = w_a^2 SE_a^2 + w_b^2 SE_b^2

(:func:`extrapolate_to_zero`, the weighted least-squares line for any number of densities).

The cost of an error bar.  If one counted tracer collision at density n costs 1/R(n) CPU
seconds and Q's per-collision variance is s^2 (so SE_i^2 = s^2/N_i after N_i collisions),
the CPU time T = sum N_i/R(n_i) that gives SE(Q(0)) = s/sqrt(N) is smallest with
N_i proportional to w_i sqrt(R(n_i)) (a Lagrange multiplier), and then

    T = N F,   F = (sum_i w_i / sqrt(R(n_i)))^2

CPU seconds per "direct" collision (:func:`cost_factor`, :func:`collision_shares`).
A single density n_a with no extrapolation has F = 1/R(n_a) but leaves the bias b n_a.
The rate R falls as n falls (a free flight crosses ~1/(n w^2 sigma^2) cells of edge w), so
the lower density costs more per collision and the lever arm n_b - n_a sets the weights;
:data:`DESIGN` is the pair chosen by the measured ladder of ``benchmarks/speed_accuracy.py``
(``--edmd-ladder``; its numbers are in docs/edmd.md).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["DESIGN", "extrapolate_to_zero", "extrapolation_weights", "collision_shares",
           "cost_factor", "check_box", "plan_collisions"]

# The two densities (n sigma^3), the test particles per gas sphere and the ratio
# R(n_b)/R(n_a) of counted tracer collisions per CPU second, measured at alpha = alpha0 = 0.8,
# m0/m = 2 with 4000 gas spheres and 16000 test particles of 250 counted collisions each:
# 87 k at n = 0.003 and 227 k at n = 0.02 per CPU second (quiet 2-core host).  The ladder of
# benchmarks/speed_accuracy.py --edmd-ladder (n = 0.001 ... 0.03, 1-8 test particles per gas
# sphere, 64 counted collisions each; benchmarks/results/speed_accuracy_edmd_ladder.md)
# finds this pair within 10 % of the cheapest pair with n_b <= 0.02 at 4 per gas sphere
# (0.005, 0.02), c2/c1 linear in n over [0, 0.02] (chi^2 5.4 for 4 dof; n -> 0 within 0.8 SE
# of DSMC), and R(0.02)/R(0.003) = 3.4 there; 3.4 instead of 2.6 moves the split by 14 % and
# its CPU time by 0.1 %.
DESIGN = {"densities": (0.003, 0.02), "tracers_per_gas": 4.0, "rate_ratio": 2.6,
          "gas_particles": 4000}


def extrapolate_to_zero(densities, values, errors):
    """Weighted least-squares line Q = a + b n through (n_i, Q_i ± SE_i); (a, SE(a), b, SE(b)).

    Two densities: the line through both points (the weights of the module docstring).
    One density: (Q, SE, nan, nan), no extrapolation.  Raises ValueError for densities that
    repeat or are not positive and finite, or (several densities) errors that are not positive.
    """
    n = np.asarray(densities, dtype=float)
    y = np.asarray(values, dtype=float)
    se = np.asarray(errors, dtype=float)
    if n.ndim != 1 or n.shape != y.shape or n.shape != se.shape or n.size == 0:
        raise ValueError("densities, values and errors must be 1-d arrays of one length")
    if not (np.all(np.isfinite(n)) and np.all(n > 0)):
        raise ValueError(f"densities must be positive and finite; got {n.tolist()}")
    if len(set(n.tolist())) != n.size:
        raise ValueError(f"densities repeat: {n.tolist()}; a line needs distinct densities")
    if n.size == 1:
        return float(y[0]), float(se[0]), math.nan, math.nan
    if not np.all(se > 0):
        raise ValueError(f"standard errors must be positive; got {se.tolist()}")
    w = 1.0 / se ** 2
    design = np.stack([np.ones_like(n), n], axis=1)
    cov = np.linalg.inv(design.T @ (w[:, None] * design))
    a, b = cov @ (design.T @ (w * y))
    return float(a), float(math.sqrt(cov[0, 0])), float(b), float(math.sqrt(cov[1, 1]))


def extrapolation_weights(n_a, n_b):
    """(w_a, w_b) of Q(0) = w_a Q(n_a) - w_b Q(n_b), for 0 < n_a < n_b."""
    if not (0 < n_a < n_b and math.isfinite(n_b)):
        raise ValueError(f"need 0 < n_a < n_b (finite); got n_a = {n_a}, n_b = {n_b}")
    return n_b / (n_b - n_a), n_a / (n_b - n_a)


def collision_shares(n_a, n_b, rate_ratio):
    """(N_a/N, N_b/N): the counted collisions at n_a and n_b per "direct" collision N that give
    SE(Q(0)) = s/sqrt(N) in the least CPU time, with ``rate_ratio`` = R(n_b)/R(n_a)."""
    if not (rate_ratio > 0 and math.isfinite(rate_ratio)):
        raise ValueError(f"rate_ratio must be positive and finite; got {rate_ratio}")
    w_a, w_b = extrapolation_weights(n_a, n_b)
    root = math.sqrt(rate_ratio)      # sqrt(R_b/R_a); rates in units of R_a
    total = w_a + w_b / root          # sum_i w_i/sqrt(R_i)
    return total * w_a, total * w_b * root


def cost_factor(densities, rates):
    """F: CPU seconds per "direct" collision of the cheapest split (module docstring).

    ``densities``: one (no extrapolation: F = 1/R) or two; ``rates``: counted tracer
    collisions per CPU second measured at each."""
    n = [float(x) for x in densities]
    r = [float(x) for x in rates]
    if len(n) != len(r) or len(n) not in (1, 2) or not all(x > 0 for x in r):
        raise ValueError("cost_factor takes one or two densities with a positive rate each")
    if len(n) == 1:
        return 1.0 / r[0]
    w_a, w_b = extrapolation_weights(*n)
    return (w_a / math.sqrt(r[0]) + w_b / math.sqrt(r[1])) ** 2


def check_box(alpha, density, gas_particles, *, what="the n -> 0 plan"):
    """L/L_c of N gas spheres at this density; ValueError if the box reaches L_c.

    L = (N/n)^(1/3); L_c = (L_c/l) l with the shear-instability length of
    :func:`theory.critical_length` and l = 1/(sqrt2 pi n sigma^2) (infinite for alpha = 1).
    The plan never shrinks the box silently: the message says what to change.
    """
    import theory

    from .parameters import box_length

    box = box_length(gas_particles, density)
    lc = float(theory.critical_length(alpha)) * float(theory.mean_free_path(density))
    if box >= lc:
        n_max = int(density * lc ** 3)
        raise ValueError(
            f"{what}: at n sigma^3 = {density:g} a box of {gas_particles} gas spheres has "
            f"L = {box:.1f} sigma >= L_c = {lc:.1f} sigma (shear instability at alpha = "
            f"{alpha:g}); use at most {n_max} gas spheres or a lower upper density")
    return box / lc


def plan_collisions(direct, design=DESIGN):
    """{density: counted tracer collisions} that give the error bar of ``direct`` collisions
    at one density, by extrapolation over ``design["densities"]`` (:func:`collision_shares`)."""
    if not (direct > 0 and math.isfinite(direct)):
        raise ValueError(f"direct collisions must be positive and finite; got {direct}")
    n_a, n_b = design["densities"]
    share_a, share_b = collision_shares(n_a, n_b, design["rate_ratio"])
    return {n_a: int(math.ceil(direct * share_a)), n_b: int(math.ceil(direct * share_b))}
