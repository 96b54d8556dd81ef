"""validation/failure_map.py: EDMD's stability region, the growth fit, DSMC's time-step bias."""

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

import theory
from edmd import EDMDParameters, box_length

_PATH = Path(__file__).resolve().parents[1] / "validation" / "failure_map.py"
_spec = importlib.util.spec_from_file_location("failure_map", _PATH)
fm = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fm)


@pytest.mark.parametrize("alpha, density", [(0.5, 0.05), (0.9, 0.01), (0.2, 0.1)])
def test_a_box_of_critical_particles_has_the_side_of_the_critical_length(alpha, density):
    n = float(fm.critical_particles(alpha, density))
    # EDMD's own box of n spheres (all of them gas: the tracer is a gas particle) and L_c; the
    # box by edmd.box_length, since a replica of millions of spheres would not fit in memory
    lc = EDMDParameters(alpha=alpha, alpha0=alpha, density=density,
                        allow_unstable=True).critical_length
    assert box_length(int(round(n)), density) / lc == pytest.approx(1.0, rel=1e-3)
    for f in (0.5, 2.0):
        side = box_length(fm.particles_for(alpha, density, f), density)
        assert side / lc == pytest.approx(f, rel=1e-3)


def test_shear_growth_rate_vanishes_at_the_critical_length():
    assert fm.growth_rate_theory(0.5, 1.0) == pytest.approx(0.0, abs=1e-15)
    assert fm.growth_rate_theory(0.5, 0.9) < 0 < fm.growth_rate_theory(0.5, 1.1)
    # a box much larger than L_c: the mode grows at half the cooling rate per collision,
    # (1 - alpha^2)/3 (1 + 3 a2/16)/(1 - a2/16) / 2 with van Noije & Ernst's a2
    a2 = float(theory.hcs_fourth_cumulant(0.5))
    assert fm.growth_rate_theory(0.5, 1e6) == pytest.approx(
        0.5 * (0.75 / 3) * (1 + 3 * a2 / 16) / (1 - a2 / 16), rel=1e-9)
    assert fm.growth_rate_theory(1.0, 2.0) == 0.0       # elastic: no cooling, no instability


def test_growth_fit_recovers_an_exponential_between_noise_and_saturation():
    c = np.arange(0.0, 80.0)
    rng = np.random.default_rng(3)
    amp = np.minimum(1.2 * np.exp(0.07 * c), 100.0) * np.exp(0.02 * rng.standard_normal(80))
    assert fm.growth_fit(c, amp) == pytest.approx(0.07, rel=0.05)
    # a bounded O(1) amplitude never reaches the window: no growth rate
    assert fm.growth_fit(c, 1.0 + 0.5 * rng.random(80)) is None


def test_dt_bias_is_the_stepped_run_minus_the_exact_one_at_the_same_point_and_alpha():
    def rec(variant, alpha, c21, se, point="A"):
        dt = {"dsmc exact": 0.0, "dsmc dt=1": 1.0, "dsmc dt=2": 2.0}[variant]
        return {"point": point, "variant": variant, "alpha": alpha, "options": {"dt": dt},
                "c2/c1": c21, "c2/c1_se": se}

    records = [rec("dsmc exact", 0.4, 0.680, 0.0006), rec("dsmc dt=2", 0.4, 0.693, 0.0008),
               rec("dsmc exact", 0.8, 0.499, 0.0003), rec("dsmc dt=1", 0.8, 0.500, 0.0004),
               rec("dsmc dt=1", 0.8, 0.7, 0.001, point="B"),        # no exact run at B: no bias
               dict(rec("dsmc dt=2", 0.8, 0.0, 0.0), error="ValueError: x")]
    bias = fm.dt_bias(records)
    assert [(b["point"], b["dt"], b["alpha"]) for b in bias] == [("A", 1.0, 0.8), ("A", 2.0, 0.4)]
    assert bias[1]["bias"] == pytest.approx(0.013)
    assert bias[1]["bias_se"] == pytest.approx(0.001)
    assert bias[1]["bias_in_se"] == pytest.approx(13.0)


def test_dt_runs_go_through_the_speed_accuracy_benchmark():
    sa = fm.speed_accuracy()
    tasks = fm.dt_tasks("full")
    assert {t["variant"] for t in tasks} <= set(sa.VARIANTS)
    assert {(t["point"], t["alpha"]) for t in tasks} == {
        (p, a) for p in fm.DT["full"]["points"] for a in fm.DT["full"]["alphas"]}
    assert len({t["seed"] for t in tasks}) == len(tasks)       # every run its own seed


@pytest.mark.slow
def test_quick_failure_map_end_to_end(tmp_path):
    assert fm.main(["--quick", "--out", str(tmp_path)]) == 0
    out = json.loads((tmp_path / "failure_map_quick.json").read_text())
    assert (tmp_path / "failure_map_quick.png").stat().st_size > 20_000
    small, large = out["shear_summary"]
    assert small["box_fraction_actual"] < 1 < large["box_fraction_actual"]
    # above L_c the shear mode grows past EDMD's clustering threshold, below it does not
    from edmd.simulation import SHEAR_THRESHOLD

    assert small["late_amplitude"] < SHEAR_THRESHOLD < large["late_amplitude"]
    assert [b["dt"] for b in out["dt_bias"]] == [1.0, 2.0]
    assert all(math.isfinite(b["bias"]) and b["bias_se"] > 0 for b in out["dt_bias"])
