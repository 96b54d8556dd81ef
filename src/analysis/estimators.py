"""Estimators: every reported quantity as a pure function of summed counts.

A *totals* dict holds plain sums and sample counts (what accumulators add up
and what replicas merge exactly).  Each estimator maps totals to a number or
an array, so one code path serves a single run, pooled replicas and every
delete-one jackknife sample.

Definitions (paper, Sec. III and VI; docs/analysis.md, "What it computes"):

- r_i = P_i - P_{i-1}, displacement between consecutive counted collisions of
  one tracer; the first counted collision of a tracer gives no displacement.
- <r1.rk> = stationary average over all pairs (r_i, r_{i+k-1}) (Eq. MSDles2).
- c_1 = 1, c_k = 2<r1.rk>/<r^2> for k >= 2 (Eq. ckDef).
- MSD per collision, large N: sum_{k=1}^{K} c_k (Eq. ell2redSer); finite N:
  1 + sum_{k=1}^{N-1} (1 - k/N) c_{k+1} (Eq. MSDles2 divided by N<r^2>).
- kappa = <r^2>/(2<r>^2) (Eq. kappaDef with l0 = <r>).
- v1 = |v_pre|, v2 = |v_post|; <omega> = <(v2/v1) cos theta12> (Eq. omega),
  <v1/v2>, <v1>/<v2> (Fig. 6), and the measured perseverance
  Omega = <v1/v2><omega> (Eq. OmegaDef).
"""

from __future__ import annotations

import numpy as np

from . import _record as R

__all__ = ["ESTIMATORS", "evaluate", "jackknife", "finite_msd_from_c", "series_converged",
           "SERIES_TAIL_TOLERANCE", "SERIES_TAIL_LARGE"]

# The truncated sum sum_{k<=K} c_k stands for the whole series only if what it leaves out
# is negligible: below the sum's error bar, or below this fraction of the sum.
SERIES_TAIL_TOLERANCE = 1e-3
SERIES_TAIL_LARGE = 0.05


def _div(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        out = np.where(b > 0, a / np.where(b > 0, b, 1.0), np.nan)
    return out if out.ndim else float(out)


def dot_products(T):
    """<r1.rk>, k = 1..K."""
    return _div(T["lag_sums"], T["pair_counts"])


def mean_square_free_path(T):
    """<r^2> (lag 1 of the dot products)."""
    return _div(T["lag_sums"][0], T["pair_counts"][0])


def c(T):
    """c_k, k = 1..K (Eq. ckDef); c[0] = 1."""
    d = dot_products(T)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 2.0 * d / d[0]
    out[0] = 1.0 if np.isfinite(d[0]) and d[0] > 0 else np.nan
    return out


def ratios(T):
    """c_{k+1}/c_k, k = 1..K-1."""
    ck = c(T)
    with np.errstate(divide="ignore", invalid="ignore"):
        return ck[1:] / ck[:-1]


def msd_per_collision(T):
    """Large-N <R_N^2>/(N<r^2>) = sum_{k=1}^{K} c_k (Eq. ell2redSer)."""
    return float(np.sum(c(T)))


def series_tail(T):
    """c_K, the last term of the measured collisional series (k = K = max_lag)."""
    return float(c(T)[-1])


def series_remainder(T):
    """sum_{k>K} c_k left out of msd_per_collision, continuing the last terms geometrically.

    rho = (c_K / c_{K-m})^(1/m) over the last m = min(4, K-1) steps (Eq. rbrkok: c_k ~
    Omega^(k-1)); the remainder is c_K rho / (1 - rho), inf if the terms do not decay
    (rho >= 1), 0 where the last terms are not positive (a series already down in noise).
    """
    ck = c(T)
    K = ck.size
    if K < 2 or not (ck[-1] > 0.0):
        return 0.0
    m = min(4, K - 1)
    if not (ck[-1 - m] > 0.0):
        return 0.0
    rho = (ck[-1] / ck[-1 - m]) ** (1.0 / m)
    return float(np.inf) if rho >= 1.0 else float(ck[-1] * rho / (1.0 - rho))


def series_converged(tail, tail_se, remainder, msd, msd_se, replicas=None) -> bool:
    """Whether sum_{k<=K} c_k is the MSD per collision within its error, not a truncation.

    False when the last term c_K is significantly positive and the estimated remainder
    (:func:`series_remainder`, inf if the terms do not decay) is larger than what would
    notice it: the sum's standard error, or SERIES_TAIL_TOLERANCE of the sum.  Then the
    series has not decayed by k = K, the sum is a lower bound, and K (max_lag) must grow.

    "Significantly positive": above SERIES_TAIL_LARGE (c_1 = 1: a correlation at lag K
    still that large is no noise at any sample size used here) or 10 SERIES_TAIL_TOLERANCE
    of the sum, or, with a jackknife SE over ``replicas`` independent replicas, above the
    one-sided 0.1 % point of Student's t with replicas - 1 degrees of freedom times that SE
    (4.3 SE for 10 replicas; with 2 replicas the SE itself is too uncertain to rely on:
    318 SE).
    """
    def finite(x):
        return x is not None and bool(np.isfinite(x))

    if not (finite(tail) and finite(msd)) or remainder is None or np.isnan(remainder):
        return False
    significant = tail > min(SERIES_TAIL_LARGE, 10.0 * SERIES_TAIL_TOLERANCE * abs(msd))
    if not significant and finite(tail_se) and replicas is not None and replicas >= 2:
        from scipy.stats import t as student_t

        significant = tail > float(student_t.ppf(1.0 - 1e-3, replicas - 1)) * tail_se
    matters = remainder > max(msd_se if finite(msd_se) else 0.0, SERIES_TAIL_TOLERANCE * abs(msd))
    return not (significant and matters)


def finite_msd_from_c(ck, n):
    """<R_N^2>/(N<r^2>) = 1 + sum_{k=1}^{N-1}(1-k/N) c_{k+1} (Eq. MSDles2), truncated at k+1 = K."""
    ck = np.asarray(ck, dtype=float)
    n = np.atleast_1d(np.asarray(n, dtype=np.int64))
    out = np.empty(n.shape, dtype=float)
    for i, N in enumerate(n):
        kmax = min(int(N) - 1, ck.shape[0] - 1)
        k = np.arange(1, kmax + 1)
        out[i] = ck[0] + np.sum((1.0 - k / N) * ck[k])
    return out


def msd_series(T):
    """Finite-N MSD per collision from the c_k, on the window grid."""
    return finite_msd_from_c(c(T), T["msd_grid"])


def msd_window(T):
    """<R_N^2>/(N<r^2>) measured directly on windows of N collisions, on the grid."""
    mean_r2n = _div(T["window_sums"], T["window_counts"])
    return mean_r2n / (T["msd_grid"] * mean_square_free_path(T))


def mean_free_path(T):
    """<r> (the tracer mean free path l0)."""
    return _div(T["sums"][R.S_PATH], T["n_free_paths"])


def kappa(T):
    """kappa = <r^2>/(2<r>^2) (Eq. kappaDef)."""
    return mean_square_free_path(T) / (2.0 * mean_free_path(T) ** 2)


def mean_free_time(T):
    """Mean time between consecutive counted collisions of a tracer."""
    return _div(T["sums"][R.S_FREE_TIME], T["n_free_paths"])


def mean_square_free_time(T):
    return _div(T["sums"][R.S_FREE_TIME2], T["n_free_paths"])


def mean_cos_theta(T):
    """<cos theta12> between v_pre and v_post."""
    return _div(T["sums"][R.S_COS], T["n_collisions"])


def mean_persistence_ratio(T):
    """<omega> = <(v2/v1) cos theta12> (Eq. omega)."""
    return _div(T["sums"][R.S_OMEGA], T["n_collisions"])


def velocity_ratio(T):
    """<v1/v2>."""
    return _div(T["sums"][R.S_V1_OVER_V2], T["n_collisions"])


def mean_velocity_ratio(T):
    """<v1>/<v2>."""
    return _div(T["sums"][R.S_V1], T["sums"][R.S_V2])


def perseverance(T):
    """Measured Omega = <v1/v2><omega> (Eq. OmegaDef), to compare with c_{k+1}/c_k."""
    return velocity_ratio(T) * mean_persistence_ratio(T)


def mean_square_speed_pre(T):
    """<v1^2> (tracer speed squared just before a collision)."""
    return _div(T["sums"][R.S_V1SQ], T["n_collisions"])


def mean_square_speed_post(T):
    return _div(T["sums"][R.S_V2SQ], T["n_collisions"])


def msd_time(T):
    """<R^2(t)>, R(t) = r(t) - r(0) from the time origin, on the time grid."""
    return _div(T["time_r2"], T["time_counts"])


def collisions_time(T):
    """<N(t)>: collisions in (0, t] after the time origin, on the time grid."""
    return _div(T["time_n"], T["time_counts"])


def collisions_time_variance(T):
    """Var N(t) = <N(t)^2> - <N(t)>^2 over tracers, on the time grid (the spread of the
    number of collisions that N = s0(t), Eq. x, neglects)."""
    return _div(T["time_n2"], T["time_counts"]) - _div(T["time_n"], T["time_counts"]) ** 2


def _density(hist, edges):
    hist = np.asarray(hist, dtype=float)
    total = hist.sum()
    widths = np.diff(edges)
    return _div(hist[1:-1], total * widths) if total > 0 else np.full(widths.shape, np.nan)


def free_path_density(T):
    """Histogram estimate of the free-path pdf on free_path_bins (out-of-range counts normalise)."""
    return _density(T["path_hist"], T["path_edges"])


def free_time_density(T):
    """Histogram estimate of the free-time pdf on free_time_bins."""
    return _density(T["time_hist"], T["time_edges"])


ESTIMATORS = {f.__name__: f for f in (
    dot_products, c, ratios, mean_free_path, mean_square_free_path, kappa, msd_per_collision,
    series_tail, series_remainder, msd_window, msd_series, mean_free_time, mean_square_free_time,
    mean_cos_theta, mean_persistence_ratio, velocity_ratio, mean_velocity_ratio, perseverance,
    mean_square_speed_pre, mean_square_speed_post, msd_time, collisions_time,
    collisions_time_variance,
    free_path_density, free_time_density,
)}

# Parts of a totals dict that are fixed grids (equal across mergeable runs), not sums.
GRID_KEYS = ("msd_grid", "path_edges", "time_edges", "time_grid")


def evaluate(name, T):
    try:
        f = ESTIMATORS[name]
    except KeyError:
        raise ValueError(f"unknown estimate {name!r}; choose one of {sorted(ESTIMATORS)}") from None
    return f(T)


def add_totals(a, b):
    """Exact combination of two totals dicts (grids are checked equal, sums added)."""
    out = {}
    for key, va in a.items():
        vb = b[key]
        if key in GRID_KEYS:
            out[key] = va
        else:
            out[key] = va + vb
    return out


def sum_totals(parts):
    # leave-one-out samples are re-summed rather than subtracted from the pool: no cancellation
    out = parts[0]
    for p in parts[1:]:
        out = add_totals(out, p)
    return out


def jackknife(name, parts):
    """(value from pooled sums, delete-one jackknife standard error) over independent parts.

    SE^2 = (M-1)/M sum_i (theta_(i) - mean theta_(.))^2, theta_(i) from the pooled sums
    without part i.  For a plain mean of equal-size parts this is exactly the standard
    error of the mean of the part means.  NaN SE for fewer than two parts.
    """
    parts = list(parts)
    pooled = sum_totals(parts)
    value = np.asarray(evaluate(name, pooled), dtype=float)
    m = len(parts)
    if m < 2:
        return _as_out(value), _as_out(np.full(value.shape, np.nan))
    samples = np.array([np.asarray(evaluate(name, sum_totals(parts[:i] + parts[i + 1:])),
                                   dtype=float) for i in range(m)])
    with np.errstate(invalid="ignore"):
        mean = samples.mean(axis=0)
        se = np.sqrt((m - 1) / m * np.sum((samples - mean) ** 2, axis=0))
    return _as_out(value), _as_out(se)


def _as_out(x):
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x
