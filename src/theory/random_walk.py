"""The tracer as a persistent random walker: collisional series and MSD (Secs. III, IV).

Functions of the perseverance ``omega`` (= Omega, Eq. Omegafinal) take any
array of it, so they apply equally to a measured ratio c_{k+1}/c_k; given Omega
they hold in any dimension.  Those of the physical parameters take ``dimension``
(3: spheres, 2: disks) for the HCS quantities they need.

Validity.  The geometric series sum_k Omega^(k-1) converges only for
Omega < 1; for Omega >= 1 (unphysical, Sec. IV B) every quantity that needs
1/(1 - Omega) is NaN.  :func:`series_converges` is the validity mask.
Times are in units of the gas's initial mean free time tau(0).
"""

from __future__ import annotations

import numpy as np

from ._domain import check_nonnegative, scalar_or_array
from .hcs import cooling_time, tracer_collisions, upsilon
from .persistence import perseverance

__all__ = [
    "series_converges",
    "persistence_collisions",
    "series_length",
    "collisional_series",
    "msd_per_collision",
    "msd_after_collisions",
    "msd_per_collision_finite",
    "msd_all_time",
    "msd_time_scales",
    "msd_regime",
    "MSD_REGIMES",
]


def _omega(omega) -> np.ndarray:
    w = np.asarray(omega, dtype=float)
    if np.isnan(w).any():
        raise ValueError("omega (perseverance) must not be NaN")
    return w


def series_converges(omega):
    """Validity mask of the random-walk MSD: True where the collisional series converges,
    Omega < 1."""
    return scalar_or_array(_omega(omega) < 1.0)


def persistence_collisions(omega):
    """n~ = -1/ln(Omega), the persistence collisions (Eq. tilden).

    Correlations decay as <r1.r_{1+n}> ~ exp(-n/n~) (Eq. descorre).  NaN
    outside 0 <= Omega < 1 (n~ = 0 at Omega = 0).  Omega < 0, an anti-persistent walk
    (light tracers among disks), has no persistence: c_k alternates in sign.
    """
    w = _omega(omega)
    ok = (w >= 0.0) & (w < 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        n = -1.0 / np.log(np.where(ok, w, 0.5))
    return scalar_or_array(np.where(ok, n, np.nan))


def series_length(omega, tolerance):
    """Smallest n >= 0 with |Omega|^n <= tolerance: how many terms c_k ~ Omega^(k-1)
    (Eq. rbrkok) it takes for the collisional series to decay by ``tolerance``,
    n = ceil(ln(tolerance) / ln |Omega|)
    (= ceil(-ln(tolerance) n~) for Omega > 0, Eq. tilden).

    ``tolerance`` in (0, 1).  0 at Omega = 0; inf where |Omega| >= 1 (the series does not
    decay).  For -1 < Omega < 0 (an anti-persistent walk: light tracers among disks) c_k
    alternates in sign and its magnitude decays as |Omega|^(k-1).
    """
    w = np.abs(_omega(omega))
    tol = np.asarray(tolerance, dtype=float)
    if not ((tol > 0.0) & (tol < 1.0)).all():
        raise ValueError(f"tolerance must be in (0, 1); got {tolerance!r}")
    decays = w < 1.0
    with np.errstate(divide="ignore"):   # ln 0 = -inf: n = ceil(ln(tol) / -inf) = 0 at Omega = 0
        n = np.ceil(np.log(tol) / np.log(np.where(decays, w, 0.5)))
    return scalar_or_array(np.where(decays, n, np.inf))


def collisional_series(k, omega):
    """c_k ~ Omega^(k-1), the reduced collisional series' terms (Eq. rbrkok); c_1 = 1 (Eq. ceq1).

    k : integer(s) >= 1.  c_k = 2 <r1.rk>/<r^2> for k >= 2 (Eq. ckge2).
    """
    k_arr = np.asarray(k)
    if not np.issubdtype(k_arr.dtype, np.integer):
        kf = np.asarray(k, dtype=float)
        if not np.all(kf == np.round(kf)):
            raise ValueError("k (index of the collisional series) must be an integer >= 1")
        k_arr = kf.astype(np.int64)
    if (k_arr < 1).any():
        raise ValueError("k (index of the collisional series) must be >= 1; "
                         f"got {int(k_arr.min())}")
    w = _omega(omega)
    return scalar_or_array(np.power(w, (k_arr - 1).astype(float)))


def msd_per_collision(omega):
    """l_e^2/<r^2> = <R_N^2>/(N <r^2>) -> 1/(1 - Omega) for large N (Eqs. MSDRWN, ele2pa).

    NaN where Omega >= 1 (the series does not converge).
    """
    w = _omega(omega)
    ok = w < 1.0
    return scalar_or_array(np.where(ok, 1.0 / (1.0 - np.where(ok, w, 0.0)), np.nan))


def msd_after_collisions(n, omega):
    """<R_N^2>/<r^2> = sum_{k=0}^{N-1} (N-k) Omega^k (Eq. MSDRWNfinita).

    = [N - Omega(1-Omega^N)/(1-Omega)]/(1-Omega).

    n >= 0 (real n is allowed: the analytic continuation used by the all-time
    MSD, Eq. x).  Evaluated without cancellation: as
    [Omega^(N+1) - 1 + (N+1)(1-Omega)]/(1-Omega)^2 with expm1 when
    (N+1)(1-Omega) > 0.1, otherwise by its series
    sum_j binom(N+1, j+2) (Omega-1)^j, whose first two terms are Eq. (Nsmall) (the MSD for
    few collisions, N << n~).
    NaN where Omega >= 1.
    """
    n = check_nonnegative("n", n, "number of collisions")
    w = _omega(omega)
    n, w = np.broadcast_arrays(n, w)
    x = 1.0 - w
    ok = x > 0.0
    x_safe = np.where(ok, x, 0.5)
    w_safe = 1.0 - x_safe
    big = (n + 1.0) * x_safe > 0.1
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        # Omega^(N+1) - 1: expm1 keeps precision for Omega near 1, power for Omega <= 0.
        log_w = np.log(np.where(w_safe > 0.0, w_safe, 1.0))
        pw = np.where(w_safe > 0.5, np.expm1((n + 1.0) * log_w), np.power(w_safe, n + 1.0) - 1.0)
        closed = (pw + (n + 1.0) * x_safe) / x_safe**2
        term = 0.5 * n * (n + 1.0)  # binom(N+1, 2)
        series = term.copy()
        for j in range(40):  # term ratio <= 0.1/3: 40 terms is far below rounding
            term = term * (-x_safe) * (n - 1.0 - j) / (j + 3.0)
            series = series + term
        s = np.where(big, closed, series)
    return scalar_or_array(np.where(ok, s, np.nan))


def msd_per_collision_finite(n, omega):
    """<R_N^2>/(N <r^2>) for finite N (Eq. MSDRWNfinita divided by N); n > 0.

    Tends to :func:`msd_per_collision` = 1/(1-Omega) as N -> infinity and is 1
    at N = 1.  NaN where Omega >= 1.
    """
    from ._domain import check_positive

    n = check_positive("n", n, "number of collisions")
    return scalar_or_array(np.asarray(msd_after_collisions(n, omega)) / n)


def msd_all_time(t, alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, omega=None,
                 dimension=3):
    """<R^2(t)>/<r^2> ~ <R_N^2>/<r^2> at N = s0(t) (Eqs. x, MSDRWNfinita, s0t), t in units of
    tau(0).

    ``omega`` defaults to :func:`theory.perseverance` of the parameters; pass a
    measured value to use that instead.  Replaces the distribution of N at time
    t by its mean (xi_N = delta(N - s0), Sec. IV C 3).  NaN where Omega >= 1.
    """
    kw = dict(chi=chi, chi0=chi0, dimension=dimension)
    s0 = tracer_collisions(t, alpha, alpha0, mass_ratio, size_ratio, **kw)
    if omega is None:
        omega = perseverance(alpha, alpha0, mass_ratio, size_ratio, **kw)
    return msd_after_collisions(s0, omega)


MSD_REGIMES = (
    "pre-collisional",   # t < tau0(0): before the first collision, <R^2> ~ t^2
    "ballistic",         # tau0(0) < t < min(t_n, t_zeta): <R^2> ~ s0^2 ~ t^2
    "diffusive",         # t_n < t < t_zeta: <R^2> ~ s0 ~ t
    "log-ballistic",     # t_zeta < t < t_n: <R^2> ~ s0^2 ~ ln^2 t
    "subdiffusive",      # t > max(t_n, t_zeta): <R^2> ~ s0 ~ ln t
    "undefined",         # Omega >= 1 or Omega < 0: no persistence time
)


def msd_time_scales(alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, omega=None,
                    dimension=3):
    """The time scales of the MSD regimes (Sec. IV C), in units of tau(0).

    Returns a dict of arrays:
      ``tau0``    tau0(0) = 1/nu0(0) = 1/Upsilon, the tracer's initial mean free time;
      ``t_n``     t_n~ with s0(t_n~) = n~, i.e. t_zeta expm1(n~ tau0(0)/t_zeta)
                  (= n~ tau0(0) for alpha = 1); NaN where Omega >= 1 or Omega < 0;
      ``t_zeta``  Haff's time 2d/(1-alpha^2) (+inf for alpha = 1);
      ``n_tilde`` the persistence collisions (Eq. tilden).
    """
    kw = dict(chi=chi, chi0=chi0, dimension=dimension)
    ups = np.asarray(upsilon(alpha, alpha0, mass_ratio, size_ratio, **kw))
    if omega is None:
        omega = perseverance(alpha, alpha0, mass_ratio, size_ratio, **kw)
    n_tilde = np.asarray(persistence_collisions(omega))
    t_zeta = np.asarray(cooling_time(alpha, dimension=dimension)) * np.ones_like(ups)
    tau0 = 1.0 / ups
    finite = np.isfinite(t_zeta)
    tz_safe = np.where(finite, t_zeta, 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        t_n = np.where(finite, tz_safe * np.expm1(n_tilde * tau0 / tz_safe), n_tilde * tau0)
    return {
        "tau0": scalar_or_array(tau0),
        "t_n": scalar_or_array(t_n),
        "t_zeta": scalar_or_array(t_zeta),
        "n_tilde": scalar_or_array(n_tilde),
    }


def msd_regime(t, alpha, alpha0, mass_ratio, size_ratio, *, chi=1.0, chi0=1.0, omega=None,
               dimension=3):
    """Name of the MSD regime (Sec. IV C 3) time t (units of tau(0)) belongs to; one of MSD_REGIMES.

    The paper's regimes are separated by "<<"; here the crossover times
    tau0(0), t_n~, t_zeta themselves are the boundaries, so a time near a
    boundary is in a crossover, not deep in the named regime.
    """
    t = check_nonnegative("t", t, "time in units of tau(0)")
    sc = msd_time_scales(alpha, alpha0, mass_ratio, size_ratio, chi=chi, chi0=chi0, omega=omega,
                         dimension=dimension)
    tau0, t_n, t_zeta = (np.asarray(sc[k]) for k in ("tau0", "t_n", "t_zeta"))
    t, tau0, t_n, t_zeta = np.broadcast_arrays(t, tau0, t_n, t_zeta)
    out = np.full(t.shape, "subdiffusive", dtype=object)
    out[(t >= t_zeta) & (t < t_n)] = "log-ballistic"
    out[(t >= t_n) & (t < t_zeta)] = "diffusive"
    out[(t < t_n) & (t < t_zeta)] = "ballistic"
    out[t < tau0] = "pre-collisional"
    out[np.isnan(t_n)] = "undefined"
    return out[()] if out.ndim == 0 else out
