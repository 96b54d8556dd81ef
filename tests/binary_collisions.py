"""Direct Monte Carlo of binary collisions of smooth inelastic hard disks (d = 2) or spheres
(d = 3).

An independent check of `theory`: it knows only Maxwellian velocities, uniformly random contact
directions sigma_hat weighted by the collision rate Theta(sigma_hat.g)(sigma_hat.g), and the
binary collision rule v1' = v1 - mu12 (1 + alpha)(sigma_hat.g) sigma_hat (paper, Eq. a1).
Every average over collisions is a ratio of sample sums; its standard error is a jackknife
over blocks of samples.  Units: gas mass m = 1 and temperature T = 1.
"""

import math

import numpy as np


def sphere_area(d):
    """Surface of the unit sphere in d dimensions, 2 pi^(d/2)/Gamma(d/2): 2 pi (d = 2),
    4 pi (d = 3)."""
    return 2.0 * math.pi ** (d / 2) / math.gamma(d / 2)


def unit_vectors(rng, n, d):
    u = rng.normal(size=(n, d))
    return u / np.linalg.norm(u, axis=1)[:, None]


def dot(a, b):
    return np.einsum("ij,ij->i", a, b)


class Pairs:
    """n colliding pairs: particle 1 of velocity variance ``var1`` per component (T1/m1), its
    partner Maxwellian at T/m = 1, a contact direction uniform on the sphere.

    ``speed_weighted=True`` draws |v1| from the half-normal of the same variance instead of
    the Maxwell speed distribution and carries the ratio of the two densities in ``importance``
    (proportional to |v1|^(d-1)): exact, and it keeps averages of (.)/|v1| of finite variance
    in d = 2.
    """

    def __init__(self, rng, n, d, var1=1.0, speed_weighted=False):
        self.d = d
        if speed_weighted:
            speed = np.abs(rng.normal(size=n)) * math.sqrt(var1)
            self.v1 = speed[:, None] * unit_vectors(rng, n, d)
            self.importance = speed ** (d - 1)
        else:
            self.v1 = rng.normal(size=(n, d)) * math.sqrt(var1)
            self.importance = np.ones(n)
        self.v2 = rng.normal(size=(n, d))
        # a direction uniform on the sphere, turned to the colliding side: every sample collides
        # and carries the rate sigma.g (the half sphere's weight, 1/2, cancels in every ratio)
        sigma_hat = unit_vectors(rng, n, d)
        sg = dot(sigma_hat, self.v1 - self.v2)
        self.sigma_hat = np.where((sg < 0.0)[:, None], -sigma_hat, sigma_hat)
        self.sg = np.abs(sg)
        self.rate = self.sg  # Theta(sigma.g)(sigma.g)

    def after(self, mu12, alpha):
        """(v1', v2') after the collision; mu12 = m2/(m1+m2), the partner's mass fraction."""
        kick = ((1.0 + alpha) * self.sg)[:, None] * self.sigma_hat
        return self.v1 - mu12 * kick, self.v2 + (1.0 - mu12) * kick


def ratio(num, den, blocks=40):
    """sum(num)/sum(den) and its jackknife standard error over ``blocks`` blocks."""
    num_b = np.array([x.sum() for x in np.array_split(num, blocks)])
    den_b = np.array([x.sum() for x in np.array_split(den, blocks)])
    est = num_b.sum() / den_b.sum()
    loo = (num_b.sum() - num_b) / (den_b.sum() - den_b)
    se = math.sqrt((blocks - 1) / blocks * np.sum((loo - loo.mean()) ** 2))
    return float(est), se


def sonine2(c2, d):
    """The second Sonine polynomial S2(c^2) = c^4/2 - (d+2) c^2/2 + d(d+2)/8, c = v/sqrt(2T/m):
    a first-Sonine distribution is f_M [1 + a2 S2(c^2)]."""
    return 0.5 * c2**2 - 0.5 * (d + 2) * c2 + d * (d + 2) / 8.0


def elastic_c2(d, mass_ratio=1.0, n=1_000_000, seed=1):
    """(c2, standard error) of a tracer in an elastic gas, c2 = 2<r1.r2>/<r^2> (Eq. ckDef),
    exactly (no approximation of the paper's App. A): in equilibrium the velocities of a
    tracer's flights are a Markov chain and the flight of velocity v lasts an exponential time
    of rate nu0(v), proportional to <|v - w|> over the Maxwellian gas velocity w (a non-central
    chi mean, 1F1(-1/2; d/2; -v^2/2) up to a constant).  So <r1.r2> = <v1.v2 /(nu0(v1) nu0(v2))>
    and <r^2> = 2 <v1^2/nu0(v1)^2>, v1 a flight velocity (the rate-weighted pairs below) and v2
    the velocity after the collision that ends it (Eq. a1 with alpha0 = 1).  Units T/m = 1."""
    from scipy import special

    def rate(v):
        return special.hyp1f1(-0.5, d / 2.0, -dot(v, v) / 2.0)

    p = Pairs(np.random.default_rng(seed), n, d, var1=1.0 / mass_ratio)
    v2, _ = p.after(1.0 / (1.0 + mass_ratio), 1.0)
    nu1, nu2 = rate(p.v1), rate(v2)
    return ratio(p.rate * dot(p.v1, v2) / (nu1 * nu2), p.rate * dot(p.v1, p.v1) / nu1 ** 2)
