"""validation/paper_figures.py: its curves run through hcs-tracer sweep, its l_e is Eq. ele2pb."""

import csv
import importlib.util
import math
from pathlib import Path

import pytest

import theory
from hcs_tracer.sweep import load_config

_PATH = Path(__file__).resolve().parents[1] / "validation" / "paper_figures.py"
_spec = importlib.util.spec_from_file_location("paper_figures", _PATH)
pf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(pf)


def test_curves_shared_by_figures_are_run_once():
    curves = pf.curves_of(["MSDa", "v1overv2", "lem0Var"])
    # MSDa and v1overv2 have the same five series; lem0Var adds none of its own
    assert len(curves) == 5 == len(set(curves))
    assert ("alpha", 2.0, 1.0) in curves and ("alpha", 0.5, 1.0) in curves
    assert len(pf.curves_of(list(pf.FIGURES))) == 19
    # App. A's figures reuse curves of ck1ckA and MSDa
    assert set(pf.curves_of(["ck1ckABC", "MSDABC"])) <= set(pf.curves_of(["ck1ckA", "MSDa"]))


@pytest.mark.parametrize("xvar", ["alpha", "alpha0"])
def test_a_curve_is_a_sweep_of_the_right_points(tmp_path, xvar):
    path = tmp_path / "c.toml"
    path.write_text(pf.sweep_config(xvar, 2.0, 0.5, (0.5, 0.9), 60000, 2, 3))
    sweep = load_config(path)
    assert sweep.method == "dsmc" and len(sweep.points) == 2
    for point, x in zip(sweep.points, (0.5, 0.9)):
        p = point.params
        assert (p.mass_ratio, p.size_ratio) == (2.0, 0.5) and point.replicas == 2
        if xvar == "alpha":
            assert p.alpha == p.alpha0 == x      # the common coefficient of restitution
        else:
            assert p.alpha == pf.FIXED_ALPHA and p.alpha0 == x


def test_effective_free_path_is_the_random_walk_formula():
    # with the MSD per collision of Eq. ele2pa, l_e/l_0 = sqrt(2 kappa/(1 - Omega)) (Eq. ele2pb)
    omega = theory.perseverance(0.8, 0.8, 2.0, 1.0)
    s = {"kappa": 1.03, "kappa_se": 0.0, "msd_per_collision": 1.0 / (1.0 - omega),
         "msd_per_collision_se": 0.01}
    assert pf.effective_free_path(s) == pytest.approx(
        theory.effective_free_path_random_walk(0.8, 0.8, 2.0, 1.0, 1.03), rel=1e-12)
    # SE: half the relative SE of the MSD
    assert pf.effective_free_path_se(s) == pytest.approx(
        0.5 * pf.effective_free_path(s) * 0.01 * (1.0 - omega), rel=1e-12)


@pytest.mark.slow
def test_a_small_figure_end_to_end_and_resumed(tmp_path):
    argv = ["--quick", "--figures", "lesigma0var", "--collisions", "2e5", "--out",
            str(tmp_path), "--quiet", "--workers", "2"]
    assert pf.main(argv) == 0
    assert (tmp_path / "lesigma0var.png").stat().st_size > 10_000
    rows = list(csv.DictReader(open(tmp_path / "points.csv")))
    assert len(rows) == 3 * len(pf.QUICK_GRID)
    for r in rows:
        if float(r["alpha"]) == 1.0:
            # elastic: l_e/l_0 within 4 SE + 2 % (the closed form's own error, Sec. V) of the
            # random walk with the measured kappa
            rw = theory.effective_free_path_random_walk(1.0, 1.0, 1.0, float(r["size_ratio"]),
                                                        float(r["kappa"]))
            assert abs(float(r["le_over_l0"]) - rw) < 4 * float(r["le_over_l0_se"]) + 0.02 * rw
            if float(r["size_ratio"]) == 1.0:
                # elastic hard spheres, m0 = m: kappa = 1.0506 (Sec. VI of arXiv:2505.02777)
                assert abs(float(r["kappa"]) - 1.0506) < 4 * float(r["kappa_se"])
    # a rerun computes nothing: every record is in the stores
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "stores").rglob("*.h5")}
    assert stamp and pf.main(argv) == 0
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "stores").rglob("*.h5")} == stamp
    assert math.isfinite(float(rows[0]["msd_per_collision"]))
