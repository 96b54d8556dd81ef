"""`--dimension` of `hcs-tracer dsmc`, `compare` and `sweep` and the Python API: the key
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


def test_compare_of_disks_needs_no_edmd_and_runs_dsmc_against_the_disk_theory(capsys):
    small = ["--alpha", "0.8", "--tracer-collisions", "1e5", "--replicas", "2", "--max-lag", "8",
             "--workers", "1", "--quiet", "--dimension", "2"]
    code, _, err = _run(capsys, ["compare", *small])
    assert code == 2 and "EDMD of hard disks is not available" in err and "--no-edmd" in err
    assert len(err.strip().splitlines()) == 1
    out = run_json(capsys, ["compare", *small, "--no-edmd", "--json"])
    assert out["parameters"]["dimension"] == 2 and out["edmd"] is None
    assert out["theory"]["dimension"] == 2 and out["dsmc"]["dimension"] == 2
    row = out["comparison"][0]
    assert row["quantity"] == "c2/c1" and row["theory"] == out["theory"]["perseverance"]
    code, text, _ = _run(capsys, ["compare", *small, "--no-edmd"])
    assert code == 0 and text.startswith("compare  hard disks, alpha=0.8")
    assert "c2/c1 0.015 to 0.05 above Omega for hard disks" in " ".join(text.split())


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



def test_edmd_of_disks_is_refused_in_one_line_pointing_to_dsmc(capsys):
    code, out, err = _run(capsys, ["edmd", "--alpha", "0.8", "--dimension", "2", "--quiet"])
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "EDMD of hard disks is not available" in err and "dsmc --dimension 2" in err
