"""edmd.dilute_limit against independent computations: exact lines, numpy.polyfit, a Monte
Carlo of the intercept's scatter, a brute-force scan of the CPU split, and the L_c check."""

from __future__ import annotations

import math

import numpy as np
import pytest

import theory
from edmd import dilute_limit as dl


def test_two_points_give_the_line_through_them_and_the_weights_of_the_formula():
    a, b = 0.6808, 0.46
    n_a, n_b, se_a, se_b = 0.003, 0.02, 4e-4, 9e-4
    got_a, got_sa, got_b, got_sb = dl.extrapolate_to_zero([n_a, n_b], [a + b * n_a, a + b * n_b],
                                                          [se_a, se_b])
    assert got_a == pytest.approx(a, abs=1e-12)
    assert got_b == pytest.approx(b, rel=1e-9)
    # Q(0) = w_a Q_a - w_b Q_b, w_a = n_b/(n_b - n_a), w_b = n_a/(n_b - n_a)
    w_a, w_b = 0.02 / 0.017, 0.003 / 0.017
    assert dl.extrapolation_weights(n_a, n_b) == pytest.approx((w_a, w_b), rel=1e-12)
    assert got_sa == pytest.approx(math.hypot(w_a * se_a, w_b * se_b), rel=1e-9)
    # the slope's SE: (Q_b - Q_a)/(n_b - n_a)
    assert got_sb == pytest.approx(math.hypot(se_a, se_b) / (n_b - n_a), rel=1e-9)


def test_one_density_is_returned_unchanged():
    assert dl.extrapolate_to_zero([0.001], [0.681], [5e-4])[:2] == (0.681, 5e-4)
    assert all(math.isnan(x) for x in dl.extrapolate_to_zero([0.001], [0.681], [5e-4])[2:])


def test_weighted_least_squares_matches_numpy_polyfit():
    rng = np.random.default_rng(5)
    n = np.array([0.001, 0.002, 0.003, 0.005, 0.01, 0.02])
    se = rng.uniform(2e-4, 2e-3, n.size)
    y = 0.68 + 0.5 * n + rng.normal(0, se)
    a, sa, b, sb = dl.extrapolate_to_zero(n, y, se)
    coef, cov = np.polyfit(n, y, 1, w=1 / se, cov="unscaled")
    assert (b, a) == pytest.approx(tuple(coef), rel=1e-9)
    assert (sb, sa) == pytest.approx(tuple(np.sqrt(np.diag(cov))), rel=1e-9)


def test_the_intercept_se_is_the_scatter_of_intercepts_of_synthetic_data():
    rng = np.random.default_rng(2026)
    n = np.array([0.003, 0.01, 0.02])
    se = np.array([6e-4, 8e-4, 1e-3])
    truth = 0.6808 + 0.46 * n
    trials = 4000
    fits = np.array([dl.extrapolate_to_zero(n, truth + rng.normal(0, se), se)
                     for _ in range(trials)])
    sa = fits[0, 1]                                   # the same for every trial (known errors)
    # mean within 4 SE of the mean; the sample SD within 4 of its SE, sigma/sqrt(2(M-1))
    assert abs(fits[:, 0].mean() - 0.6808) < 4 * sa / math.sqrt(trials)
    assert abs(fits[:, 0].std(ddof=1) - sa) < 4 * sa / math.sqrt(2 * (trials - 1))


@pytest.mark.parametrize("n_a, n_b, ratio", [(0.003, 0.02, 2.6), (0.001, 0.01, 4.0),
                                             (0.005, 0.03, 0.5)])
def test_the_optimal_split_minimises_cpu_at_fixed_variance(n_a, n_b, ratio):
    r_a = 87_000.0
    r_b = ratio * r_a
    w_a, w_b = n_b / (n_b - n_a), n_a / (n_b - n_a)
    direct = 1e6          # the variance of Q(0) must be s^2/direct: w_a^2/N_a + w_b^2/N_b = 1/N
    # brute force: N_a on a fine grid, N_b from the variance constraint
    n_as = np.linspace(w_a ** 2 * direct * 1.0001, w_a ** 2 * direct * 6, 200_001)
    n_bs = w_b ** 2 / (1 / direct - w_a ** 2 / n_as)
    cpu = n_as / r_a + n_bs / r_b
    k = int(np.argmin(cpu))
    share_a, share_b = dl.collision_shares(n_a, n_b, ratio)
    assert share_a * direct == pytest.approx(n_as[k], rel=1e-3)
    assert share_b * direct == pytest.approx(n_bs[k], rel=1e-3)
    f = dl.cost_factor([n_a, n_b], [r_a, r_b])
    assert f * direct == pytest.approx(cpu[k], rel=1e-8)
    # the shares meet the variance constraint exactly
    assert w_a ** 2 / share_a + w_b ** 2 / share_b == pytest.approx(1.0, rel=1e-12)


def test_one_density_costs_one_over_its_rate():
    assert dl.cost_factor([0.001], [22_000.0]) == pytest.approx(1 / 22_000.0)


def test_plan_collisions_gives_the_direct_error_bar():
    direct = 2_000_000
    plan = dl.plan_collisions(direct)
    n_a, n_b = dl.DESIGN["densities"]
    assert set(plan) == {n_a, n_b}
    w_a, w_b = n_b / (n_b - n_a), n_a / (n_b - n_a)
    variance = w_a ** 2 / plan[n_a] + w_b ** 2 / plan[n_b]      # in units of s^2
    assert variance == pytest.approx(1 / direct, rel=1e-5)
    assert variance <= 1 / direct                                 # rounded up, never short


def test_check_box_returns_l_over_lc_and_refuses_a_box_above_it():
    alpha, n = 0.4, 0.02
    ell = 1 / (math.sqrt(2) * math.pi * n)
    lc = float(theory.critical_length(alpha)) * ell
    n_max = n * lc ** 3
    fine = int(0.9 * n_max)
    assert dl.check_box(alpha, n, fine) == pytest.approx((fine / n) ** (1 / 3) / lc, rel=1e-12)
    with pytest.raises(ValueError, match=r"use at most \d+ gas spheres or a lower upper density"):
        dl.check_box(alpha, n, int(1.1 * n_max) + 1)
    with pytest.raises(ValueError, match="my plan: .*alpha = 0.4"):
        dl.check_box(alpha, n, 10 * int(n_max), what="my plan")
    assert dl.check_box(1.0, n, 10 ** 7) == 0.0                    # no instability at alpha = 1


@pytest.mark.parametrize("call", [
    lambda: dl.extrapolation_weights(0.02, 0.003),
    lambda: dl.extrapolation_weights(0.0, 0.01),
    lambda: dl.extrapolation_weights(0.01, math.inf),
    lambda: dl.collision_shares(0.003, 0.02, -1.0),
    lambda: dl.collision_shares(0.003, 0.02, math.nan),
    lambda: dl.cost_factor([0.001, 0.002, 0.003], [1.0, 1.0, 1.0]),
    lambda: dl.cost_factor([0.001, 0.002], [1.0, 0.0]),
    lambda: dl.cost_factor([0.001, 0.002], [1.0]),
    lambda: dl.plan_collisions(0),
    lambda: dl.plan_collisions(math.inf),
    lambda: dl.extrapolate_to_zero([0.01, 0.01], [0.6, 0.7], [1e-3, 1e-3]),
    lambda: dl.extrapolate_to_zero([-0.01, 0.01], [0.6, 0.7], [1e-3, 1e-3]),
    lambda: dl.extrapolate_to_zero([0.01, 0.02], [0.6, 0.7], [0.0, 1e-3]),
    lambda: dl.extrapolate_to_zero([0.01, 0.02], [0.6], [1e-3, 1e-3]),
    lambda: dl.extrapolate_to_zero([], [], []),
])
def test_bad_inputs_raise_value_error(call):
    with pytest.raises(ValueError):
        call()


def _speed_accuracy():
    import importlib.util
    import sys
    from pathlib import Path

    if "speed_accuracy" not in sys.modules:
        path = Path(__file__).resolve().parents[1] / "benchmarks" / "speed_accuracy.py"
        spec = importlib.util.spec_from_file_location("speed_accuracy", path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules["speed_accuracy"] = mod
        spec.loader.exec_module(mod)
    return sys.modules["speed_accuracy"]


def test_the_ladder_analysis_of_synthetic_cells():
    """benchmarks/speed_accuracy.py --edmd-ladder on made-up cells: exact line, known rates."""
    sa = _speed_accuracy()
    cfg = dict(sa.EDMD_LADDER["full"], densities=[0.001, 0.003, 0.01, 0.02], tracers_per_gas=[4],
               extra_cells=[], q_cells=[])
    a, b, s, count = 0.6808, 0.46, 1.3, 4_000_000
    rates = {0.001: 30e3, 0.003: 80e3, 0.01: 150e3, 0.02: 200e3}
    records = [{"kind": "edmd", "density": n, "tracers_per_gas": 4, "replicas": 4,
                "collisions_per_tracer": 64, "tracer_collisions": count, "c2/c1": a + b * n,
                "c2/c1_se": s / math.sqrt(count), "s": s, "rate": r} for n, r in rates.items()]
    out = sa.analyse_ladder(records, cfg)
    line = out["fits"]["line"]
    assert line["intercept"] == pytest.approx(a, abs=1e-12)
    assert line["slope"] == pytest.approx(b, rel=1e-9)
    assert line["chi2"] == pytest.approx(0.0, abs=1e-12)
    assert out["s_pooled"]["all"][0] == pytest.approx(s)
    direct = (s / 5e-4) ** 2
    assert out["direct_collisions"] == pytest.approx(direct)
    one = {e["density"]: e for e in out["singles"] if e["set"] == "4"}
    assert one[0.003]["cpu_seconds"] == pytest.approx(direct / 80e3)
    assert one[0.003]["bias"] == pytest.approx(b * 0.003)
    assert one[0.003]["cpu_seconds_rms"] is None            # b n = 1.4e-3 > 5e-4: never
    # sqrt(SE^2 + (b n)^2) = 5e-4 needs SE^2 = 5e-4^2 - (b n)^2
    assert one[0.001]["cpu_seconds_rms"] == pytest.approx(s ** 2 / (5e-4 ** 2 - (b * 0.001) ** 2)
                                                          / 30e3)
    costs = {tuple(p["densities"]): p["cpu_seconds"] for p in out["pairs"] if p["set"] == "4"}
    for (n_a, n_b), t in costs.items():
        w_a, w_b = n_b / (n_b - n_a), n_a / (n_b - n_a)
        assert t == pytest.approx(direct * (w_a / math.sqrt(rates[n_a])
                                            + w_b / math.sqrt(rates[n_b])) ** 2)
    assert out["best_pair"]["cpu_seconds"] == pytest.approx(min(costs.values()))
