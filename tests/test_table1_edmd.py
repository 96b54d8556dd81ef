"""validation/table1_edmd.py: the budget of a row, the extrapolation to n = 0, the z summary,
a tiny run end to end (files, resumed without recomputing) and its refusals."""

import copy
import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from edmd.dilute_limit import DESIGN

_PATH = Path(__file__).resolve().parents[1] / "validation" / "table1_edmd.py"
if str(_PATH.parent) not in sys.path:   # the script imports its neighbour table_files
    sys.path.insert(0, str(_PATH.parent))
_spec = importlib.util.spec_from_file_location("table1_edmd", _PATH)
t1e = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(t1e)


def dsmc_row(row=2, se21=4e-4, se32=4e-4, n=2e7, max_lag=26):
    return {"row": row, "ratios": [0.4991, 0.5057, 0.5095, 0.5118],
            "ratios_se": [se21, se32, 8e-4, 1.2e-3], "tracer_collisions": n, "max_lag": max_lag,
            "msd_per_collision": 2.0163, "msd_per_collision_se": 2.1e-3,
            "msd_per_collision_converged": True, "temperature_ratio": 1.0,
            "temperature_ratio_se": 1e-3, "mean_persistence_ratio": 0.4661,
            "mean_persistence_ratio_se": 1e-3}


def test_direct_budget_is_set_by_the_tighter_of_the_two_targets():
    # s = SE sqrt(N); N_direct = SAFETY s^2 / target^2 for the binding ratio
    row = dsmc_row(se21=4e-4, se32=4e-4)
    assert t1e.direct_collisions(row) == pytest.approx(t1e.SAFETY * 2e7 * (4e-4 / 5e-4) ** 2)
    row = dsmc_row(se21=2e-4, se32=1.1e-3)   # c3/c2 binds
    assert t1e.direct_collisions(row, 0.5) == pytest.approx(
        0.5 * t1e.SAFETY * 2e7 * (1.1e-3 / 1e-3) ** 2)


@pytest.mark.parametrize("collisions", [2e5, 3e6, 1e8])
def test_a_point_has_enough_collisions_per_tracer_and_at_most_the_design_tracers(collisions):
    row = dsmc_row(max_lag=96)
    p = t1e.point_options(2, 0.003, collisions, row, DESIGN, seed=7, replicas=8, tag="")
    per_replica = p["tracer_collisions"] // 8
    assert p["tracer_collisions"] >= collisions
    assert 1 <= p["tracers"] <= DESIGN["tracers_per_gas"] * DESIGN["gas_particles"]
    assert per_replica // p["tracers"] >= 2 * (96 + 1)      # the analysis needs 2(K+1)
    assert p["tracer_model"] == "test" and p["max_lag"] == 96
    assert p["particles"] == DESIGN["gas_particles"] and p["density"] == 0.003


def test_extrapolation_recovers_a_line_and_propagates_the_errors():
    # exact points on Q(n) = 0.5 + 0.4 n: the intercept and slope come back exactly
    per_density = {}
    for n, se in ((0.003, 4e-4), (0.02, 8e-4)):
        vals = {q: (0.5 + 0.4 * n, se) for q in t1e.QUANTITIES}
        per_density[n] = vals
    out = t1e.extrapolated(per_density)
    w_a, w_b = 0.02 / 0.017, 0.003 / 0.017
    for q in t1e.QUANTITIES:
        assert out[q]["value"] == pytest.approx(0.5, abs=1e-12)
        assert out[q]["slope"] == pytest.approx(0.4, rel=1e-9)
        assert out[q]["se"] == pytest.approx(math.hypot(w_a * 4e-4, w_b * 8e-4), rel=1e-9)


def test_a_missing_error_bar_gives_no_value_rather_than_a_wrong_one():
    per_density = {n: {q: (0.5, 1e-3) for q in t1e.QUANTITIES} for n in (0.003, 0.02)}
    per_density[0.02]["temperature_ratio"] = (1.0, None)
    out = t1e.extrapolated(per_density)
    assert out["temperature_ratio"]["value"] is None
    assert out["c2/c1"]["value"] == pytest.approx(0.5, abs=1e-12)


def test_shortfall_is_the_extra_fraction_of_collisions_the_worst_target_needs():
    extra = {"c2/c1": {"se": 1e-3}, "c3/c2": {"se": 1e-3}}
    assert t1e.shortfall(extra) == pytest.approx(3.0)          # (1e-3/5e-4)^2 - 1
    extra = {"c2/c1": {"se": 4e-4}, "c3/c2": {"se": 9e-4}}
    assert t1e.shortfall(extra) == 0.0                         # both met: nothing to add


def test_z_distribution_counts_against_the_normal_tail():
    rng = np.random.default_rng(11)
    records = [{"z": {q: float(z) for q, z in zip(t1e.QUANTITIES, rng.normal(size=7))}}
               for _ in range(400)]
    d = t1e.z_distribution(records)
    assert d["count"] == 2800
    assert d["expected_beyond_2"] == pytest.approx(2800 * 0.0455, rel=1e-2)
    # binomial: beyond 2 is 127 +- 11 for 2800 normal draws
    assert abs(d["beyond_2"] - d["expected_beyond_2"]) < 4 * math.sqrt(d["expected_beyond_2"])


def test_dsmc_table_without_the_new_columns_says_what_to_rerun(tmp_path):
    old = dsmc_row()
    del old["mean_persistence_ratio_se"]
    path = tmp_path / "table1.json"
    path.write_text(json.dumps({"records": [old]}))
    with pytest.raises(ValueError, match="rerun validation/table1.py"):
        t1e.load_dsmc(str(path))
    with pytest.raises(ValueError, match="run validation/table1.py first"):
        t1e.load_dsmc(str(tmp_path / "absent.json"))


def test_bad_options_exit_2(tmp_path, capsys):
    assert t1e.main(["--rows", "24", "--out", str(tmp_path)]) == 2
    assert "--rows" in capsys.readouterr().err
    assert t1e.main(["--scale", "0", "--out", str(tmp_path)]) == 2
    assert "--scale" in capsys.readouterr().err


def test_a_plan_whose_box_would_reach_L_c_is_refused(tmp_path, capsys, monkeypatch):
    import edmd.dilute_limit as dl

    big = dict(DESIGN, gas_particles=10 ** 8)
    monkeypatch.setattr(dl, "DESIGN", big)
    assert t1e.main(["--rows", "0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "L_c" in err and "gas spheres" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "table1_edmd").exists()


def test_tiny_run_writes_the_table_and_resumes_without_recomputing(tmp_path):
    rows = {2: dsmc_row(2)}
    dsmc = tmp_path / "table1.json"
    dsmc.write_text(json.dumps({"records": list(rows.values())}))
    argv = ["--rows", "2", "--scale", "0.0015", "--replicas", "2", "--workers", "1",
            "--no-top-up", "--quiet", "--dsmc", str(dsmc), "--out", str(tmp_path)]
    code = t1e.main(argv)
    assert code in (0, 1)      # 1 only if a |z| > 4 at this tiny budget
    out = json.loads((tmp_path / "table1_edmd.json").read_text())
    rec = out["records"][0]
    assert rec["row"] == 2 and [s["density"] for s in rec["systems"]] == list(
        DESIGN["densities"])
    e = rec["edmd"]
    assert all(math.isfinite(v) for v in e["ratios"] + e["ratios_se"])
    # the extrapolation of what the two densities measured
    (na, va), (nb, vb) = [(s["density"], s["values"]["c2/c1"]) for s in rec["systems"]]
    w_a, w_b = nb / (nb - na), na / (nb - na)
    assert e["ratios"][0] == pytest.approx(w_a * va[0] - w_b * vb[0], rel=1e-12)
    assert rec["z"]["c2/c1"] == pytest.approx(
        (e["ratios"][0] - 0.4991) / math.hypot(e["ratios_se"][0], 4e-4), rel=1e-9)
    assert "| z |" in (tmp_path / "table1_edmd.md").read_text()
    header = (tmp_path / "table1_edmd.csv").read_text().splitlines()[0]
    assert "edmd_c2/c1" in header and "z_mean_persistence_ratio" in header
    cost = json.loads((tmp_path / "table1_edmd" / "stores" / "cost.json").read_text())
    assert cost["tasks"] == 4
    before = copy.deepcopy(out["records"])
    assert t1e.main(argv) == code
    again = json.loads((tmp_path / "table1_edmd.json").read_text())
    assert again["records"] == before                  # same numbers, read from the records
    cost2 = json.loads((tmp_path / "table1_edmd" / "stores" / "cost.json").read_text())
    assert cost2 == cost                               # nothing computed the second time
