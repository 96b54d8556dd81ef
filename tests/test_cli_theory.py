"""`hcs-tracer theory` and `hcs-tracer demo`, run in-process through the dispatcher."""

import json

import pytest

import theory
from hcs_tracer.cli import main
from theory.table1 import TABLE1_OMEGA

REQUIRED_KEYS = {
    "alpha", "alpha0", "mass_ratio", "size_ratio", "beta", "temperature_ratio", "upsilon",
    "mean_persistence_ratio", "velocity_ratio", "perseverance", "perseverance_lrr",
    "perseverance_rrr", "persistence_collisions", "msd_per_collision", "valid",
}


def run_json(capsys, *argv):
    assert main(["theory", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_single_point_json(capsys):
    rec = run_json(capsys, "--alpha", "0.8", "--mass-ratio", "1", "--size-ratio", "1")
    assert isinstance(rec, dict) and REQUIRED_KEYS <= set(rec)
    assert rec["alpha0"] == 0.8  # --alpha0 defaults to --alpha
    assert rec["perseverance"] == pytest.approx(0.4940, abs=5e-5)
    assert rec["msd_per_collision"] == pytest.approx(1 / (1 - rec["perseverance"]))
    assert rec["valid"] is True


def test_divergent_series_gives_null_and_invalid(capsys):
    rec = run_json(capsys, "--alpha", "0.5", "--alpha0", "0.5", "--mass-ratio", "6", "--size-ratio", "0.5")
    assert rec["perseverance"] > 1
    assert rec["msd_per_collision"] is None and rec["valid"] is False
    assert main(["theory", "--alpha", "0.5", "--mass-ratio", "6", "--size-ratio", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "does not converge" in out


def test_grid_gives_a_list_of_the_right_length(capsys):
    recs = run_json(capsys, "--alpha", "0.4,0.6,0.8", "--alpha0", "0.7,1", "--mass-ratio", "1,2",
                    "--size-ratio", "0.5")
    assert isinstance(recs, list) and len(recs) == 3 * 2 * 2 * 1
    assert {(r["alpha"], r["alpha0"], r["mass_ratio"]) for r in recs} == {
        (a, a0, m) for a in (0.4, 0.6, 0.8) for a0 in (0.7, 1.0) for m in (1.0, 2.0)}
    for r in recs:
        assert REQUIRED_KEYS <= set(r)
        assert r["perseverance"] == pytest.approx(
            theory.perseverance(r["alpha"], r["alpha0"], r["mass_ratio"], r["size_ratio"]), rel=1e-14)
    # --alpha0 omitted: alpha0 = alpha point by point, not a product
    recs = run_json(capsys, "--alpha", "0.4,0.6", "--mass-ratio", "1,2")
    assert len(recs) == 4 and all(r["alpha"] == r["alpha0"] for r in recs)


def test_kappa_enters_the_random_walk_free_path(capsys):
    rec = run_json(capsys, "--alpha", "1", "--kappa", "1.0506")
    assert rec["ell_e_random_walk"] == pytest.approx((2 * 1.0506 / (1 - rec["perseverance"])) ** 0.5)
    assert rec["ell_e_sonine2"] / rec["ell_e_sonine1"] == pytest.approx((59 / 58) ** 0.5)


def test_human_output(capsys):
    assert main(["theory", "--alpha", "0.6", "--alpha0", "0.7", "--mass-ratio", "2"]) == 0
    out = capsys.readouterr().out
    for label in ("beta", "T0/T", "Upsilon", "<omega>", "<v1/v2>", "Omega_LRR", "Omega_RRR",
                  "1/(1-Omega)", "first Sonine", "second Sonine"):
        assert label in out
    # the equation labels are findable: the paper is named once, by its arXiv number
    assert out.count("arXiv:2505.02777") == 1 and "Eq. (Omegafinal) of Yuste et al." in out
    assert main(["theory", "--alpha", "0.4,0.6", "--mass-ratio", "6", "--size-ratio", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "1 of 2 points" in out and "does not converge" in out


@pytest.mark.parametrize("argv,word", [
    (["--alpha", "1.5"], "--alpha"),
    (["--alpha", "0"], "--alpha"),
    (["--alpha", "0.5", "--alpha0", "2"], "--alpha0"),
    (["--alpha", "0.5", "--mass-ratio=-1"], "--mass-ratio"),
    (["--alpha", "0.5", "--mass-ratio", "0,1"], "--mass-ratio"),
    (["--alpha", "0.5", "--size-ratio", "abc"], "--size-ratio"),
    (["--alpha", "0.5,", ], "--alpha"),
    (["--alpha", "0.5", "--kappa", "-1"], "--kappa"),
])
def test_bad_input_exits_2_with_one_line(capsys, argv, word):
    assert main(["theory", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in captured.err


def test_missing_alpha_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["theory"])
    assert exc.value.code == 2


def test_demo_prints_table1(capsys):
    assert main(["demo", "--theory-only"]) == 0
    out = capsys.readouterr().out
    for om in TABLE1_OMEGA:
        assert f"{om:.4f}" in out
    assert "max |Omega - paper|" in out
    assert out.count("arXiv:2505.02777") == 1 and "Eq. (Omegafinal) of Yuste et al." in out
    assert main(["demo", "--json"]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert len(recs) == 24
    for r, om in zip(recs, TABLE1_OMEGA):
        assert r["omega_paper"] == om and abs(r["perseverance"] - om) <= 5e-5 + 1e-12
