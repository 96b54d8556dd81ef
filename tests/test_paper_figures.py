"""validation/paper_figures.py: its curves run through hcs-tracer sweep, its l_e is Eq. ele2pb."""

import csv
import json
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


# --- the EDMD values of Table I (validation/table1_edmd.py) on the figures ------------------

# Table I of arXiv:2505.02777: alpha = alpha0 in {0.4, 0.6, 0.8, 1} for five (m0/m, sigma0/sigma),
# and alpha in {0.4, 0.6, 0.8, 1} at alpha0 = 0.7 for the equal tracer
_TABLE1_SERIES = ((1.0, 1.0), (2.0, 1.0), (0.5, 1.0), (1.0, 2.0), (1.0, 0.5))
_TABLE1_ALPHAS = (0.4, 0.6, 0.8, 1.0)


def _table1_edmd(unconverged=(2.0, 1.0, 0.4)):
    """A file of validation/table1_edmd.py's shape; every value tells its row (1000 + row)."""
    rows = [(a, a, m0, s0) for m0, s0 in _TABLE1_SERIES for a in _TABLE1_ALPHAS]
    rows += [(a, 0.7, 1.0, 1.0) for a in _TABLE1_ALPHAS]
    records = []
    for i, (a, a0, m0, s0) in enumerate(rows):
        block = {"ratios": [0.5 + i / 1000 + k / 10_000 for k in range(4)],
                 "ratios_se": [1e-4 * (k + 1) for k in range(4)],
                 "msd_per_collision": 1000.0 + i, "msd_per_collision_se": 0.01,
                 "temperature_ratio": 1.0, "temperature_ratio_se": 0.001,
                 "mean_persistence_ratio": 0.4, "mean_persistence_ratio_se": 0.001,
                 "msd_per_collision_converged": (m0, s0, a) != unconverged}
        records.append({"row": i, "alpha": a, "alpha0": a0, "mass_ratio": m0, "size_ratio": s0,
                        "omega_theory": 0.5, "edmd": block, "dsmc": dict(block),
                        "z": {"c2/c1": 0.0}})
    return {"records": records, "quick": False, "wall_seconds": 1.0, "command": "test"}


def _write(path, doc):
    path.write_text(json.dumps(doc))
    return path


def test_edmd_values_land_on_the_curve_of_their_mass_and_size_ratios(tmp_path):
    records = pf.load_edmd(_write(tmp_path / "t.json", _table1_edmd()))
    # the Table I series each figure's caption holds (ck1ckA: m0/m = 2, 1, 1/2 at sigma0 = sigma;
    # ck1ckB: m0/m = 1, 2 with sigma0/sigma = 1/2, 1, 2; MSDa: all five)
    expected = {"ck1ckA": {(2.0, 1.0), (1.0, 1.0), (0.5, 1.0)},
                "ck1ckB": {(2.0, 1.0), (1.0, 1.0), (1.0, 0.5), (1.0, 2.0)},
                "MSDa": set(_TABLE1_SERIES),
                "ck1ckABC": {(1.0, 1.0)}, "MSDABC": {(2.0, 1.0), (1.0, 1.0), (0.5, 1.0)}}
    for name in pf.FIGURES:
        points = pf.edmd_points(name, records)
        assert set(points) == expected.get(name, set()), name
        for (m0, s0), recs in points.items():
            assert [r["alpha"] for r in recs] == list(_TABLE1_ALPHAS)
            for r, a in zip(recs, _TABLE1_ALPHAS):
                # the record of that row: alpha = alpha0 = a at (m0, s0), not an alpha0 = 0.7 row
                i = 4 * _TABLE1_SERIES.index((m0, s0)) + _TABLE1_ALPHAS.index(a)
                assert r["alpha0"] == a and r["edmd"]["msd_per_collision"] == 1000.0 + i
                base = pf.FIGURES[name][2].removesuffix("_abc")
                p = pf.measured(r["edmd"], base)
                if base == "ratios":
                    assert p["ratios"][3] == pytest.approx((0.5 + i / 1000 + 3e-4, 4e-4))
                else:
                    assert p["msd"] == (1000.0 + i, 0.01)
                    assert p["converged"] == ((m0, s0, a) != (2.0, 1.0, 0.4))  # drawn open


def _summary(alpha, alpha0, m0, s0):
    """A DSMC point summary with the theory's values (the figures' drawing needs no DSMC run)."""
    omega = float(theory.perseverance(alpha, alpha0, m0, s0))
    return {"alpha": alpha, "alpha0": alpha0, "mass_ratio": m0, "size_ratio": s0,
            "tracer_collisions": 1000, "replicas": 2, "ratios": [omega] * 4,
            "ratios_se": [1e-3] * 4,
            # Omega > 1 at m0/m = 8, alpha <= 0.6: a finite stand-in for the undecayed series
            "msd_per_collision": 1.0 / (1.0 - min(omega, 0.9)),
            "msd_per_collision_se": 0.01, "msd_per_collision_converged": True, "kappa": 1.05,
            "kappa_se": 0.001, "velocity_ratio": 1.0, "velocity_ratio_se": 0.001,
            "mean_velocity_ratio": 1.0, "mean_velocity_ratio_se": 0.001, "core_seconds": 1.0,
            "theory": {"perseverance": omega, "velocity_ratio": 1.0}}


@pytest.fixture
def no_dsmc(monkeypatch, tmp_path):
    """main() with the curves' sweeps replaced by theory-valued summaries and its default
    EDMD file looked for in tmp_path/results."""
    def run_curves(curves, grid, *args):
        return {(xvar, m0, s0): [_summary(x, x if xvar == "alpha" else pf.FIXED_ALPHA, m0, s0)
                                 if xvar == "alpha" else _summary(pf.FIXED_ALPHA, x, m0, s0)
                                 for x in grid] for xvar, m0, s0 in curves}
    monkeypatch.setattr(pf, "run_curves", run_curves)
    monkeypatch.setattr(pf, "RESULTS", str(tmp_path / "results"))
    (tmp_path / "results").mkdir()
    return tmp_path


# 9 curves: the 7 of ck1ckA and 2 more of MSDa (lem0Var has none of its own)
_ARGV = ["--figures", "ck1ckA", "MSDa", "lem0Var", "--quiet"]


def test_without_an_edmd_file_the_figures_are_made_and_say_so(no_dsmc, capsys):
    out = no_dsmc / "figs"
    assert pf.main(_ARGV + ["--out", str(out)]) == 0
    said = capsys.readouterr().out.splitlines()
    assert said[0] == f"paper_figures.py: No EDMD points: {no_dsmc}/results/table1_edmd.json " \
                      "does not exist."
    for name in ("ck1ckA", "MSDa", "lem0Var"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    rows = list(csv.DictReader(open(out / "points.csv")))
    assert {r["method"] for r in rows} == {"dsmc"} and len(rows) == 9 * len(pf.GRID)
    assert "No EDMD points" in (out / "index.md").read_text()


def test_the_default_edmd_file_is_drawn_and_listed(no_dsmc, capsys):
    _write(no_dsmc / "results" / "table1_edmd_quick.json", _table1_edmd())
    out = no_dsmc / "figs"
    assert pf.main(_ARGV + ["--quick", "--out", str(out)]) == 0
    assert "EDMD" not in capsys.readouterr().out
    rows = list(csv.DictReader(open(out / "points.csv")))
    edmd = [r for r in rows if r["method"] == "edmd"]
    # MSDa holds all five alpha = alpha0 series of Table I (4 rows each), ck1ckA three of them
    assert len(edmd) == 20 and len(rows) - len(edmd) == 9 * len(pf.QUICK_GRID)
    row = next(r for r in edmd if r["curve"] == "alpha_eq_alpha0_m2_s1" and r["alpha"] == "0.4")
    assert float(row["msd_per_collision"]) == 1004.0 and row["msd_per_collision_converged"] == \
        "False" and float(row["c2/c1"]) == pytest.approx(0.504)
    assert float(row["omega_theory"]) == pytest.approx(theory.perseverance(0.4, 0.4, 2.0, 1.0))
    index = (out / "index.md").read_text()
    assert f"of `{no_dsmc}/results/table1_edmd_quick.json`" in index
    assert "drawn on: ck1ckA, MSDa." in index and "edmd alpha_eq_alpha0_m2_s1 alpha=0.4" in index
    # --edmd none: the same figures without them
    assert pf.main(_ARGV + ["--quick", "--out", str(out), "--edmd", "none"]) == 0
    assert {r["method"] for r in csv.DictReader(open(out / "points.csv"))} == {"dsmc"}


def _records_with(change):
    doc = _table1_edmd()
    change(doc["records"][3])
    return doc


@pytest.mark.parametrize("content", [
    "{\"records\": [", json.dumps({"rows": []}), json.dumps([1, 2]),
    json.dumps(_records_with(lambda r: r.pop("edmd"))),
    json.dumps(_records_with(lambda r: r["edmd"].pop("msd_per_collision_se"))),
    json.dumps(_records_with(lambda r: r["edmd"]["ratios"].pop())),
    json.dumps(_records_with(lambda r: r["edmd"].update(ratios="0.5"))),
    json.dumps(_records_with(lambda r: r["edmd"].update(msd_per_collision_converged=1))),
    json.dumps(_records_with(lambda r: r.update(alpha=None))),
    json.dumps(_records_with(lambda r: r.update(mass_ratio="2"))),
    None])
def test_a_file_not_of_table1_edmd_exits_2_in_one_line(no_dsmc, capsys, monkeypatch, content):
    path = no_dsmc / "bad.json"
    if content is not None:            # None: a file that does not exist
        path.write_text(content)
    monkeypatch.setattr(pf, "run_curves", lambda *a: pytest.fail("ran the curves"))
    assert pf.main(_ARGV + ["--out", str(no_dsmc / "figs"), "--edmd", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and "--edmd" in err
    assert "Traceback" not in err and not (no_dsmc / "figs").exists()
