"""An independent simulation of the homogeneous inelastic hard-disk (d = 2) or hard-sphere
(d = 3) gas, in numpy: the reference for the gas statistics of `dsmc` (a2 of the HCS).

It shares no code and no sampling trick with `dsmc`: candidate pairs are drawn in small
batches of distinct particles, the contact direction sigma_hat uniformly on the unit sphere
(circle), and a candidate is accepted with probability |sigma_hat.g|/g_max, which gives
every pair the collision rate of hard particles, proportional to Theta(sigma_hat.g)
(sigma_hat.g), and sigma_hat its weight.  The rule is App. B's,
v_i -> v_i - (1 + alpha)/2 (sigma_hat.g) sigma_hat, v_j -> v_j + ...; the scaled
distribution is held at unit temperature by rescaling.  The sequence of collisions of this
Kac process (not its clock) fixes the scaled distribution, so no time is kept.

A batch is a small fraction of N, so that its candidates are those of independently drawn
pairs up to O(batch/N).
"""

import numpy as np

from binary_collisions import dot, unit_vectors


def hcs_fourth_cumulant(alpha, d, *, particles=2000, collisions_per_particle=200,
                        equilibration=20, batch=0.01, seed=1, blocks=10):
    """(a2, standard error) of the stationary scaled distribution: a2 = (d/(d+2))<c^4>/<c^2>^2
    - 1, sampled about once per collision per particle after ``equilibration`` collisions per
    particle; the error is that of the mean of ``blocks`` consecutive blocks of samples."""
    rng = np.random.default_rng(seed)
    n = particles
    v = rng.normal(size=(n, d))
    m = max(1, int(batch * n))
    half_1pa = 0.5 * (1.0 + alpha)
    collisions, next_sample, samples = 0, equilibration * n, []
    while collisions < (equilibration + collisions_per_particle) * n:
        idx = rng.choice(n, 2 * m, replace=False)
        i, j = idx[:m], idx[m:]
        s = unit_vectors(rng, m, d)
        sg = dot(v[i] - v[j], s)
        g_max = 2.0 * np.sqrt(dot(v, v).max())
        hit = rng.random(m) * g_max < np.abs(sg)
        kick = (half_1pa * sg[hit])[:, None] * s[hit]
        v[i[hit]] -= kick
        v[j[hit]] += kick
        collisions += int(hit.sum())
        if collisions >= next_sample:
            next_sample += n // 2
            v -= v.mean(axis=0)
            v /= np.sqrt(dot(v, v).mean() / d)
            c2 = dot(v, v)
            samples.append(d / (d + 2.0) * (c2 * c2).mean() / c2.mean() ** 2 - 1.0)
    samples = np.array(samples)
    means = np.array([b.mean() for b in np.array_split(samples, blocks)])
    return float(samples.mean()), float(means.std(ddof=1) / np.sqrt(blocks))
