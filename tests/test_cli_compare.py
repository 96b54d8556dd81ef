"""`hcs-tracer compare`: JSON contract, z from the two summaries, --no-edmd, bad input, plot, seeds."""

import contextlib
import io
import json
import math
import re

import pytest

from hcs_tracer.cli import build_parser, main

import strict_json

# Tiny runs (a few seconds each, one process): DSMC with 2 replicas, EDMD with
# 500 spheres at n sigma^3 = 0.05 (L = 0.25 L_c), K = 8.
SMALL = ["--alpha", "0.8", "--tracer-collisions", "1e5", "--replicas", "2", "--max-lag", "8",
         "--particles", "500", "--density", "0.05", "--edmd-tracer-collisions", "20000",
         "--workers", "1", "--quiet"]

QUANTITIES = ["c2/c1", "c3/c2", "c4/c3", "c5/c4", "msd_per_collision", "mean_cos_theta",
              "mean_persistence_ratio", "velocity_ratio", "mean_velocity_ratio", "kappa",
              "temperature_ratio"]

# quantity -> (summary key, index into it or None), written out here independently of the module
SUMMARY_KEY = {f"c{k + 2}/c{k + 1}": ("ratios", k) for k in range(4)}
SUMMARY_KEY.update({q: (q, None) for q in QUANTITIES[4:]})


def _run(argv):
    """(exit status, stdout, stderr) of `hcs-tracer compare ARGV` in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(["compare", *argv])
    return status, out.getvalue(), err.getvalue()


def _json(argv):
    status, out, err = _run([*argv, "--json"])
    assert status == 0, err
    # strict JSON: NaN or Infinity would make this raise
    return strict_json.loads(out)


@pytest.fixture(scope="module")
def plotted(tmp_path_factory):
    path = tmp_path_factory.mktemp("compare") / "ck.png"
    return _json([*SMALL, "--seed", "3", "--plot", str(path)]), path


def _value(summary, quantity):
    key, index = SUMMARY_KEY[quantity]
    return (summary[key], summary[key + "_se"]) if index is None else \
        (summary[key][index], summary[key + "_se"][index])


def test_json_keys_and_types(plotted):
    out, _ = plotted
    assert set(out) >= {"parameters", "theory", "dsmc", "edmd", "comparison"}
    par = out["parameters"]
    assert par["alpha"] == 0.8 and par["alpha0"] == 0.8 and par["seed"] == 3
    assert par["replicas"] == 2 and par["max_lag"] == 8 and par["particles"] == 500
    assert par["density"] == 0.05 and par["tracer_collisions"] == 100000
    assert out["theory"]["valid"] is True and 0 < out["theory"]["perseverance"] < 1
    assert out["dsmc"]["method"] == "dsmc" and out["edmd"]["method"] == "edmd"
    assert out["dsmc"]["parameters"]["max_lag"] == 8 == out["edmd"]["parameters"]["max_lag"]
    assert out["edmd"]["particles"] == 500 and out["edmd"]["tracer_collisions"] == 20000
    assert [r["quantity"] for r in out["comparison"]] == QUANTITIES
    for r in out["comparison"]:
        assert set(r) == {"quantity", "theory", "dsmc", "dsmc_se", "edmd", "edmd_se", "z"}
        for key in ("theory", "dsmc", "dsmc_se", "edmd", "edmd_se", "z"):
            assert r[key] is None or isinstance(r[key], float), (r["quantity"], key)
        assert isinstance(r["dsmc"], float) and isinstance(r["edmd"], float)
    assert out["warnings"] == []


def test_comparison_rows_come_from_the_summaries(plotted):
    out, _ = plotted
    omega = out["theory"]["perseverance"]
    n_z = 0
    for r in out["comparison"]:
        q = r["quantity"]
        d, d_se = _value(out["dsmc"], q)
        e, e_se = _value(out["edmd"], q)
        assert (r["dsmc"], r["dsmc_se"], r["edmd"], r["edmd_se"]) == (d, d_se, e, e_se), q
        if d_se ** 2 + e_se ** 2 > 0:
            assert r["z"] == pytest.approx((e - d) / math.sqrt(d_se ** 2 + e_se ** 2),
                                           rel=1e-12), q
            n_z += 1
        else:
            assert r["z"] is None, q
        if q.startswith("c"):
            assert r["theory"] == omega
    assert n_z >= 9  # all but perhaps T0/T of an equal tracer (EDMD: exactly 1)
    rows = {r["quantity"]: r for r in out["comparison"]}
    assert rows["msd_per_collision"]["theory"] == pytest.approx(1 / (1 - omega))
    # Eq. vpvA goes beside <v1>/<v2>; nothing beside the per-collision <v1/v2>, <cos>, kappa
    assert rows["mean_velocity_ratio"]["theory"] == out["theory"]["velocity_ratio"]
    assert rows["velocity_ratio"]["theory"] is None and rows["kappa"]["theory"] is None
    assert rows["mean_cos_theta"]["theory"] is None
    # the measured values are physical: the two simulators agree roughly even in tiny runs
    assert abs(rows["c2/c1"]["dsmc"] - omega) < 0.05 and abs(rows["c2/c1"]["edmd"] - omega) < 0.1


def test_plot_is_a_png(plotted):
    _, path = plotted
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_human_table(plotted):
    from hcs_tracer.cmd_compare import format_comparison

    text = format_comparison(plotted[0])
    assert "z(E-D)" in text and "DSMC-theory" in text and "c5/c4" in text and "T0/T" in text
    assert "n -> 0" in text and "validation/edmd_vs_dsmc.py" in text
    assert text.count("arXiv:2505.02777") == 1 and "Eq. (Omegafinal) of Yuste et al." in text


def test_same_seed_same_numbers(plotted):
    again = _json([*SMALL, "--seed", "3"])
    assert again["comparison"] == plotted[0]["comparison"]
    for side in ("dsmc", "edmd"):
        for key in ("c", "c_se", "ratios", "ratios_se", "msd_per_collision", "kappa"):
            assert again[side][key] == plotted[0][side][key], (side, key)


def test_no_edmd_gives_null():
    out = _json([*SMALL, "--no-edmd"])
    assert out["edmd"] is None and out["parameters"]["edmd_tracer_collisions"] is None
    assert out["dsmc"]["method"] == "dsmc"
    for r in out["comparison"]:
        assert r["edmd"] is None and r["edmd_se"] is None and r["z"] is None
        assert isinstance(r["dsmc"], float)


def test_omega_at_least_one_is_reported():
    # Table I's heavy small tracer at alpha = 0.5: Omega = 1.0033 (theory.md)
    status, out, err = _run(["--alpha", "0.5", "--mass-ratio", "6", "--size-ratio", "0.5",
                             "--tracer-collisions", "1e5", "--replicas", "2", "--max-lag", "8",
                             "--no-edmd", "--workers", "1", "--quiet", "--json"])
    assert status == 0
    obj = json.loads(out)
    assert obj["theory"]["valid"] is False and obj["theory"]["perseverance"] >= 1
    assert obj["warnings"] and "Omega >= 1" in obj["warnings"][0]
    assert "warning" in err and "Omega >= 1" in err
    rows = {r["quantity"]: r for r in obj["comparison"]}
    assert rows["msd_per_collision"]["theory"] is None
    # ... and the measured series, cut at K = 8 while c_k ~ 0.99^(k-1), is flagged as such
    assert obj["dsmc"]["msd_per_collision_converged"] is False
    assert any("DSMC's collisional series has not decayed by k = K = 8" in w
               for w in obj["warnings"])


@pytest.mark.parametrize("args, word", [
    (["--alpha", "1.5"], "--alpha"),
    (["--alpha", "0.8", "--replicas", "0"], "--replicas"),
    (["--alpha", "0.8", "--replicas", "1"], "--replicas"),
    (["--alpha", "0.8", "--mass-ratio", "-1"], "--mass-ratio"),
    (["--alpha", "0.8", "--max-lag", "3"], "--max-lag"),
    (["--alpha", "0.8", "--tracer-collisions", "abc"], "--tracer-collisions"),
    # too small a DSMC budget for K: refused as by `hcs-tracer dsmc`
    (["--alpha", "0.8", "--tracer-collisions", "100"], "--tracer-collisions"),
    (["--alpha", "0.8", "--edmd-tracer-collisions", "10"], "--edmd-tracer-collisions"),
    (["--alpha", "0.8", "--density", "-0.01"], "--density"),
    # a box beyond L_c: refused as by `hcs-tracer edmd`
    (["--alpha", "0.8", "--particles", "200000", "--density", "0.05"], "--allow-unstable"),
    # the automatic N cannot stay well below L_c in so dense a gas
    (["--alpha", "0.4", "--density", "0.2"], "L_c"),
    (["--alpha", "0.8", "--plot", "/nonexistent-dir/ck.png"], "--plot"),
    (["--alpha", "0.8", "--plot", "ck.notaformat"], "--plot"),
])
def test_bad_input_exits_2_with_one_line(args, word):
    status, out, err = _run([*args, "--quiet"])
    assert status == 2
    assert out == ""
    assert word in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_dsmc_budget_message_names_only_compare_options():
    # the DSMC check suggests lowering --tracers, which `hcs-tracer dsmc` has and compare has not
    status, out, err = _run(["--alpha", "0.8", "--tracer-collisions", "100", "--quiet"])
    assert status == 2 and "too few" in err
    assert "--tracers" not in err
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    parser_options = {o for act in sub.choices["compare"]._actions for o in act.option_strings}
    named = set(re.findall(r"--[a-z0-9-]+", err))
    assert named and named <= parser_options, named - parser_options
