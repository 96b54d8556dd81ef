"""`--dimension` of `hcs-tracer dsmc`, `edmd`, `compare` and `sweep` and the Python API: the key
`dimension` in every JSON object and run file, bad values, records of the other dimension."""

import json

import h5py
import pytest

from hcs_tracer.cli import main
from hcs_tracer.store import seal

import strict_json
from test_cli_dsmc import SMALL
from test_sweep import run_json, write_config


def _run(capsys, argv):
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_dsmc_json_and_run_file_of_disks_say_dimension_2(tmp_path, capsys):
    path = tmp_path / "disks.h5"
    out = run_json(capsys, ["dsmc", *SMALL, "--dimension", "2", "--json", "--workers", "1",
                            "--output", str(path)])
    assert out["dimension"] == 2 and out["parameters"]["dimension"] == 2
    assert out["theory"]["dimension"] == 2
    assert out["theory"]["perseverance"] == pytest.approx(0.2454, abs=5e-5)  # docs/theory.md
    assert "2 sqrt(2) n sigma" in out["units"]["length"]
    info = run_json(capsys, ["inspect", str(path), "--json"])
    assert info["parameters"]["dimension"] == 2 and info["summary"]["dimension"] == 2
    assert "2 sqrt(2) n sigma" in info["units"]["length"]
    with h5py.File(path, "r") as f:
        assert f["summary"]["free_path_edges"].attrs["units"] == out["units"]["length"]
    code, text, _ = _run(capsys, ["dsmc", *SMALL, "--dimension", "2", "--workers", "1"])
    assert code == 0 and text.startswith("DSMC  hard disks, alpha=0.8")
    spheres = run_json(capsys, ["dsmc", *SMALL, "--json", "--workers", "1"])
    assert spheres["dimension"] == 3 and spheres["parameters"]["dimension"] == 3
    assert spheres["ratios"] != out["ratios"]


def test_python_api_takes_the_dimension(capsys):
    from hcs_tracer.points import dsmc_point

    kw = dict(tracer_collisions=60000, replicas=2, seed=4, workers=1, gas_particles=500,
              tracers=200, max_lag=8, msd_max_collisions=16)
    disks = dsmc_point(0.8, 0.8, 1, 1, dimension=2, **kw)
    cli = run_json(capsys, ["dsmc", *SMALL, "--dimension", "2", "--seed", "4", "--json",
                            "--workers", "1"])
    assert disks["dimension"] == 2 and disks["ratios"] == cli["ratios"]
    assert dsmc_point(0.8, 0.8, 1, 1, dimension=3, **kw)["ratios"] == \
        dsmc_point(0.8, 0.8, 1, 1, **kw)["ratios"]


@pytest.mark.parametrize("value", ["4", "1", "2.5", "x", ""])
@pytest.mark.parametrize("command", ["dsmc", "compare", "edmd"])
def test_a_dimension_other_than_2_or_3_exits_2_naming_the_option(command, value, capsys):
    code, _, err = _run(capsys, [command, "--alpha", "0.8", "--dimension", value, "--quiet"])
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--dimension must be 2 (hard disks) or 3 (hard spheres)" in err
    assert "Traceback" not in err


def test_compare_of_disks_runs_dsmc_and_edmd_against_the_disk_theory(capsys):
    small = ["--alpha", "0.8", "--tracer-collisions", "1e5", "--replicas", "2", "--max-lag", "8",
             "--workers", "1", "--quiet", "--dimension", "2"]
    out = run_json(capsys, ["compare", *small, "--no-edmd", "--json"])
    assert out["parameters"]["dimension"] == 2 and out["edmd"] is None
    assert out["theory"]["dimension"] == 2 and out["dsmc"]["dimension"] == 2
    row = out["comparison"][0]
    assert row["quantity"] == "c2/c1" and row["theory"] == out["theory"]["perseverance"]
    code, text, _ = _run(capsys, ["compare", *small, "--no-edmd"])
    assert code == 0 and text.startswith("compare  hard disks, alpha=0.8")
    assert "c2/c1 0.015 to 0.05 above Omega for hard disks" in " ".join(text.split())
    edmd = ["--particles", "300", "--density", "0.02", "--edmd-tracer-collisions", "20000"]
    both = run_json(capsys, ["compare", *small, *edmd, "--json"])
    assert both["edmd"]["dimension"] == 2 and both["edmd"]["parameters"]["dimension"] == 2
    assert both["edmd"]["box_length"] == pytest.approx((300 / 0.02) ** 0.5)
    assert both["dsmc"]["ratios"] == out["dsmc"]["ratios"]
    code, _, err = _run(capsys, ["compare", *small, "--density", "1e-5", "--particles", "300"])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "n sigma^2" in err


def test_sweep_of_disks_and_a_record_of_the_other_dimension(tmp_path, capsys):
    config = write_config(tmp_path, dimension=2, grid={"alpha": [0.8]})
    summaries = run_json(capsys, ["sweep", str(config), "--workers", "1", "--quiet", "--json"])
    assert [s["dimension"] for s in summaries] == [2]
    store = tmp_path / "tiny.sweep"
    assert json.loads((store / "summary.json").read_text())[0]["parameters"]["dimension"] == 2
    header, row = (store / "summary.csv").read_text().splitlines()[:2]
    assert header.split(",")[-1] == "dimension" and row.split(",")[-1] == "2"
    record = store / "alpha=0.8" / "replica-0000.h5"
    before = record.read_bytes()
    # the same store asked for spheres: refused in one line, nothing recomputed
    config = write_config(tmp_path, dimension=3, grid={"alpha": [0.8]})
    code, _, err = _run(capsys, ["sweep", str(config), "--workers", "1", "--quiet"])
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "made for hard disks (dimension 2), this sweep asks for hard spheres (dimension 3)" \
        in err and "replica-0000.h5" in err
    assert record.read_bytes() == before
    # a grid over the dimension
    config = write_config(tmp_path, name="both", grid={"alpha": [0.8], "dimension": [2, 3]})
    both = run_json(capsys, ["sweep", str(config), "--workers", "1", "--quiet", "--json"])
    assert [s["dimension"] for s in both] == [2, 3]
    assert both[0]["ratios"] == summaries[0]["ratios"]   # the same point, seed and options


def test_a_record_without_the_dimension_key_is_one_of_spheres(tmp_path, capsys):
    # records written before the key existed hold spheres: a sweep of spheres reuses them
    config = write_config(tmp_path, grid={"alpha": [0.8]})
    first = run_json(capsys, ["sweep", str(config), "--workers", "1", "--quiet", "--json"])
    store = tmp_path / "tiny.sweep"
    for record in store.glob("*/replica-*.h5"):
        with h5py.File(record, "r+") as f:
            params = json.loads(f.attrs["parameters"])
            del params["dimension"]
            f.attrs["parameters"] = json.dumps(params)
        seal(record)   # as its writer would have
    (store / "summary.json").unlink()
    code, text, err = _run(capsys, ["sweep", str(config), "--workers", "1", "--quiet"])
    assert code == 0, err
    assert "(0 run now, 2 already in the store)" in text
    again = strict_json.loads((store / "summary.json").read_text())
    assert again[0]["ratios"] == first[0]["ratios"]
    config = write_config(tmp_path, dimension=2, grid={"alpha": [0.8]})
    code, _, err = _run(capsys, ["sweep", str(config), "--workers", "1", "--quiet"])
    assert code == 2 and "made for hard spheres (dimension 3)" in err


@pytest.mark.parametrize("value, word", [(4, "dimension must be 2"), (2.5, "dimension must be 2"),
                                         ("two", "dimension must be 2")])
def test_sweep_config_with_a_bad_dimension_exits_2_naming_the_key(tmp_path, capsys, value, word):
    config = write_config(tmp_path, dimension=value)
    code, _, err = _run(capsys, ["sweep", str(config), "--quiet"])
    assert code == 2 and word in err and "--dimension" not in err
    assert len(err.strip().splitlines()) == 1



EDMD_SMALL = ["--alpha", "0.8", "--particles", "300", "--density", "0.02", "--tracer-collisions",
              "6000", "--replicas", "2", "--max-lag", "4", "--equilibration", "2", "--workers",
              "1", "--quiet"]


def test_edmd_json_and_text_of_disks_say_dimension_2(capsys):
    out = run_json(capsys, ["edmd", *EDMD_SMALL, "--dimension", "2", "--json"])
    assert out["dimension"] == 2 and out["parameters"]["dimension"] == 2
    assert out["theory"]["dimension"] == 2
    assert out["theory"]["perseverance"] == pytest.approx(0.2454, abs=5e-5)  # docs/theory.md
    assert out["theory"]["a2"] == pytest.approx(
        16 * 0.2 * (1 - 2 * 0.64) / (57 - 25 * 0.8 + 30 * 0.64 * 0.2))   # van Noije-Ernst, d = 2
    assert out["box_length"] == pytest.approx((300 / 0.02) ** 0.5)
    assert out["packing_fraction"] == pytest.approx(3.141592653589793 * 0.02 / 4)
    assert "disk" in out["units"]["length"] and "2 sqrt2 n sigma" in out["units"]["summary_length"]
    # mean free path in units of l = 1/(2 sqrt2 n sigma): about 1/chi
    assert out["mean_free_path"] == pytest.approx(out["mean_free_path_sigma"]
                                                  * 2 * 2 ** 0.5 * 0.02)
    code, text, _ = _run(capsys, ["edmd", *EDMD_SMALL, "--dimension", "2"])
    assert code == 0 and text.startswith("EDMD  hard disks, alpha=0.8")
    assert "n sigma^2=0.02" in text
    spheres = run_json(capsys, ["edmd", *EDMD_SMALL, "--json"])
    assert spheres["dimension"] == 3 and spheres["parameters"]["dimension"] == 3
    assert spheres["box_length"] == pytest.approx((300 / 0.02) ** (1 / 3))


@pytest.mark.parametrize("args, words", [
    (["--density", "0"], "--density (n sigma^2) must be a finite number > 0"),
    (["--density", "1e-5"], "--density=1e-05 (n sigma^2) is below 0.0001"),
    (["--alpha", "0.7", "--particles", "4000", "--density", "0.05"], "L_c/l = 14.69"),
])
def test_edmd_of_disks_bad_input_exits_2_in_one_line(args, words, capsys):
    code, out, err = _run(capsys, ["edmd", "--alpha", "0.8", "--dimension", "2", "--quiet",
                                   *args])
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert words in err and "Traceback" not in err


def test_edmd_sweep_of_disks_refuses_a_record_of_spheres(tmp_path, capsys):
    from test_sweep import OPTIONS

    edmd = {k: None for k in OPTIONS} | dict(
        method="edmd", tracer_collisions=4000, replicas=2, seed=2, max_lag=4, equilibration=2,
        particles=200, density=0.02)
    config = write_config(tmp_path, grid={"alpha": [0.9]}, dimension=3, **edmd)
    spheres = run_json(capsys, ["sweep", str(config), "--workers", "1", "--quiet", "--json"])
    assert [s["dimension"] for s in spheres] == [3]
    record = tmp_path / "tiny.sweep" / "alpha=0.9" / "replica-0000.h5"
    before = record.read_bytes()
    config = write_config(tmp_path, grid={"alpha": [0.9]}, dimension=2, **edmd)
    code, _, err = _run(capsys, ["sweep", str(config), "--workers", "1", "--quiet"])
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "made for hard spheres (dimension 3), this sweep asks for hard disks (dimension 2)" \
        in err
    assert record.read_bytes() == before
    config = write_config(tmp_path, name="disks", grid={"alpha": [0.9]}, dimension=2, **edmd)
    disks = run_json(capsys, ["sweep", str(config), "--workers", "1", "--quiet", "--json"])
    ref = run_json(capsys, ["edmd", "--alpha", "0.9", "--dimension", "2", "--json", "--quiet",
                            "--workers", "1", "--particles", "200", "--density", "0.02",
                            "--tracer-collisions", "4000", "--replicas", "2", "--seed", "2",
                            "--max-lag", "4", "--equilibration", "2"])
    assert disks[0]["dimension"] == 2 and disks[0]["ratios"] == ref["ratios"]
