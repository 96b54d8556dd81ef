"""`hcs-tracer dsmc` and `hcs-tracer inspect`: JSON keys, exit codes, run files, reproducibility."""

import subprocess
import sys

import pytest

from hcs_tracer.cli import main

import strict_json

SMALL = ["--alpha", "0.8", "--tracer-collisions", "60000", "--replicas", "2", "--gas-particles",
         "500", "--tracers", "200", "--max-lag", "8", "--msd-max-collisions", "16", "--quiet"]

REQUIRED_KEYS = ("method", "alpha", "alpha0", "mass_ratio", "size_ratio", "seed", "replicas",
                 "tracer_collisions", "c", "c_se", "ratios", "ratios_se", "msd_per_collision",
                 "msd_per_collision_se", "mean_free_path", "mean_square_free_path", "kappa",
                 "velocity_ratio", "mean_velocity_ratio", "mean_persistence_ratio",
                 "temperature_ratio", "a2", "wall_seconds", "collisions_per_second", "theory",
                 "series_tail", "series_remainder", "msd_per_collision_converged")


def _json(capsys, argv):
    assert main(argv) == 0
    return strict_json.loads(capsys.readouterr().out)


def test_json_has_the_contract_keys(capsys):
    out = _json(capsys, ["dsmc", *SMALL, "--seed", "3", "--json", "--workers", "1"])
    for key in REQUIRED_KEYS:
        assert key in out, key
    assert out["method"] == "dsmc" and out["seed"] == 3 and out["replicas"] == 2
    assert out["tracer_collisions"] == 60000
    assert len(out["ratios"]) >= 5 and len(out["ratios_se"]) == len(out["ratios"])
    assert out["c"][0] == 1.0
    assert out["theory"]["alpha"] == 0.8 and "perseverance" in out["theory"]
    assert out["collisions_per_second"] > 0


def test_same_seed_identical_for_any_workers(capsys):
    a = _json(capsys, ["dsmc", *SMALL, "--seed", "5", "--json", "--workers", "1"])
    b = _json(capsys, ["dsmc", *SMALL, "--seed", "5", "--json", "--workers", "2"])
    for key in ("c", "ratios", "ratios_se", "msd_per_collision", "kappa", "temperature_ratio", "a2",
                "mean_persistence_ratio"):
        assert a[key] == b[key], key


def test_human_output(capsys):
    assert main(["dsmc", *SMALL, "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "c_{k+1}/c_k" in text and "T0/T" in text


def test_summary_warns_when_the_series_is_cut_short():
    from hcs_tracer.report import format_summary

    out = {"ratios": [0.99], "ratios_se": [0.01], "msd_per_collision": 100.2,
           "msd_per_collision_se": 1.4, "max_lag": 192, "series_tail": 0.2189,
           "series_tail_se": 0.0213, "series_remainder": 14.47,
           "msd_per_collision_converged": False}
    text = format_summary(out, ["header"])
    assert "has not decayed by k = K = 192: c_K = 0.2189 ± 0.0213" in text
    assert "add about 14.5" in text and "--max-lag" in text     # not broken at its hyphens
    assert max(map(len, text.splitlines())) <= 100
    assert "warning" not in format_summary(dict(out, msd_per_collision_converged=True), ["h"])


@pytest.mark.parametrize("args, word", [
    (["--alpha", "0"], "--alpha"), (["--alpha", "1.5"], "--alpha"),
    (["--alpha", "0.8", "--alpha0", "2"], "--alpha0"),
    (["--alpha", "0.8", "--mass-ratio", "0"], "--mass-ratio"),
    (["--alpha", "0.8", "--size-ratio", "-1"], "--size-ratio"),
    (["--alpha", "0.8", "--tracer-collisions", "500", "--max-lag", "50"], "--tracer-collisions"),
    (["--alpha", "0.8", "--tracer-collisions", "abc"], "--tracer-collisions"),
    (["--alpha", "0.8", "--replicas", "0"], "--replicas"),
    (["--alpha", "0.8", "--gas-particles", "50"], "--gas-particles must be an integer >= 100"),
    (["--alpha", "0.8", "--dt", "-1"], "--dt (time step"),
])
def test_bad_input_exits_2_naming_the_parameter(args, word, capsys):
    assert main(["dsmc", *args, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert word in err
    assert "Traceback" not in err


@pytest.mark.parametrize("args, start", [
    (["--gas-particles", "1000000000000"], "--gas-particles=1000000000000 needs an estimated"),
    (["--tracers", "100000000"], "--tracers=100000000 needs an estimated"),
])
def test_a_replica_larger_than_memory_exits_2_with_one_line(args, start, capsys):
    # 10^12 gas particles need 32 TB, 10^8 tracers ~1 TB: more than any machine here
    assert main(["dsmc", "--alpha", "0.8", *args, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and start in err and "memory of this machine" in err
    assert ("lower --gas-particles" if "gas" in start else "--max-lag") in err


def test_output_file_and_inspect(tmp_path, capsys):
    path = tmp_path / "run.h5"
    out = _json(capsys, ["dsmc", *SMALL, "--seed", "9", "--json", "--workers", "1",
                         "--output", str(path)])
    assert main(["inspect", str(path)]) == 0
    text = capsys.readouterr().out
    assert "dsmc" in text and "seed            9" in text and "c2/c1" in text
    info = _json(capsys, ["inspect", str(path), "--json"])
    assert info["method"] == "dsmc" and info["seed"] == 9
    assert info["parameters"]["gas_particles"] == 500
    assert "length" in info["units"] and info["package_version"]
    assert len(info["replicas"]) == 2 and all(r["has_analysis"] for r in info["replicas"])
    assert info["summary"]["ratios"] == out["ratios"]
    # the stored accumulators reproduce the summary
    import h5py

    from analysis import ReplicaEnsemble, TracerAccumulator
    with h5py.File(path, "r") as f:
        accs = [TracerAccumulator.load(f["replicas"][k]["analysis"]) for k in sorted(f["replicas"])]
    assert ReplicaEnsemble(accs).to_dict()["ratios"] == out["ratios"]


def test_run_file_holds_its_results_as_labelled_datasets(tmp_path, capsys):
    """/summary and every replica hold c_k, ratios, MSD window and histograms as datasets with
    units, equal to the JSON summary and to the stored accumulators."""
    import h5py
    import numpy as np

    from analysis import TracerAccumulator
    from dsmc.simulation import UNITS

    path = tmp_path / "run.h5"
    out = _json(capsys, ["dsmc", *SMALL, "--seed", "9", "--json", "--workers", "1",
                         "--output", str(path)])

    def floats(values):
        return np.array([np.nan if v is None else v for v in values])

    with h5py.File(path, "r") as f:
        s = f["summary"]
        for name in ("c", "c_se", "ratios", "ratios_se", "msd_window", "msd_window_se",
                     "msd_series", "msd_series_se"):
            np.testing.assert_array_equal(s[name][()], floats(out[name]), err_msg=name)
            assert s[name].attrs["units"] == "1" and s[name].attrs["long_name"]
        np.testing.assert_array_equal(s["msd_grid"][()], out["msd_grid"])
        np.testing.assert_array_equal(s["lag"][()], np.arange(1, len(out["c"]) + 1))
        assert s["c"].dims[0]["k"] == s["lag"]  # labelled axis (HDF5 dimension scale)
        assert s["free_path_edges"].attrs["units"] == UNITS["length"]
        assert s["free_time_edges"].attrs["units"] == UNITS["time"]
        accs = [TracerAccumulator.load(f["replicas"][k]["analysis"]) for k in sorted(f["replicas"])]
        totals = [a.totals() for a in accs]
        np.testing.assert_array_equal(s["free_path_counts"][()],
                                      sum(t["path_hist"] for t in totals))
        np.testing.assert_array_equal(s["free_time_counts"][()],
                                      sum(t["time_hist"] for t in totals))
        np.testing.assert_array_equal(s["free_path_edges"][()], totals[0]["path_edges"])
        for key, acc in zip(sorted(f["replicas"]), accs):
            r = f["replicas"][key]["results"]
            np.testing.assert_array_equal(r["c"][()], floats(acc.to_dict()["c"]))
            np.testing.assert_array_equal(r["free_path_counts"][()], acc.totals()["path_hist"])
            assert "c_se" not in r  # one replica: no error bar
    info = _json(capsys, ["inspect", str(path), "--json"])
    assert info["summary_results"]["ratios"]["values"] == out["ratios"]
    assert info["replicas"][0]["results"]["c"]["units"] == "1"
    assert main(["inspect", str(path)]) == 0
    text = capsys.readouterr().out
    assert "datasets in /summary" in text and "free_path_counts" in text


def test_inspect_missing_file(capsys):
    assert main(["inspect", "/nonexistent/run.h5"]) == 2
    err = capsys.readouterr().err
    assert "/nonexistent/run.h5 does not exist" in err and err.count("\n") == 1


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "hcs_tracer.cli", "dsmc", "--help"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "--tracer-collisions" in r.stdout


def test_parameter_messages_say_the_options():
    from hcs_tracer.cli import in_option_names

    fields = ("tracers", "max_lag", "msd_max_collisions", "tracer_collisions", "dt")
    msg = ("tracer_collisions=500 is too few for K=26 (max_lag) and msd_max_collisions=52: with "
           "2 replicas x 200 tracers; raise --tracer-collisions or lower --max-lag / --tracers")
    assert in_option_names(msg, fields) == (
        "--tracer-collisions=500 is too few for K=26 (--max-lag) and --msd-max-collisions=52: with "
        "2 replicas x 200 tracers; raise --tracer-collisions or lower --max-lag / --tracers")
    # a leading plain name is the field; inside the text it is a word
    assert in_option_names("tracers must be >= 1; got 0 tracers", fields) == \
        "--tracers must be >= 1; got 0 tracers"
    assert in_option_names("dt (time step) must be >= 0", fields) == "--dt (time step) must be >= 0"
    # parts of longer names are not names
    assert in_option_names("my_max_lag and max_lags stay", fields) == "my_max_lag and max_lags stay"
