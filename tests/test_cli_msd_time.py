"""`hcs-tracer dsmc --msd-times`: the option, its JSON keys and its bad input."""

import pytest

from hcs_tracer.cli import main

import strict_json

SMALL = ["--alpha", "0.8", "--tracer-collisions", "60000", "--replicas", "2", "--gas-particles",
         "500", "--tracers", "200", "--max-lag", "8", "--msd-max-collisions", "16", "--quiet",
         "--workers", "1"]


def test_msd_times_json_keys_and_grid(capsys):
    assert main(["dsmc", *SMALL, "--msd-times", "1e-2:1e2:2", "--json", "--seed", "2"]) == 0
    out = strict_json.loads(capsys.readouterr().out)
    grid = out["msd_time_grid"]
    assert len(grid) == 9 and grid[0] == pytest.approx(1e-2) and grid[-1] == pytest.approx(1e2)
    for key in ("msd_time", "msd_time_se", "collisions_time", "collisions_time_se",
                "collisions_time_variance", "msd_time_counts"):
        assert len(out[key]) == len(grid), key
    assert out["msd_time_counts"] == [400] * len(grid)       # 2 replicas x 200 tracers
    assert all(b > a for a, b in zip(out["msd_time"], out["msd_time"][1:]))
    assert out["msd_time_end"] >= 1e2 and out["parameters"]["msd_times"][-1] == pytest.approx(1e2)
    # the time run is extra work, not counted collisions
    assert out["tracer_collisions"] == 60000
    assert out["msd_time_tracer_collisions"] > 0


def test_without_msd_times_no_time_keys(capsys):
    assert main(["dsmc", *SMALL, "--json"]) == 0
    out = strict_json.loads(capsys.readouterr().out)
    assert "msd_time" not in out and "msd_times" not in out["parameters"]


@pytest.mark.parametrize("value, word", [
    ("1e-3", "takes T_MIN:T_MAX[:PER_DECADE]"), ("a:b", "takes T_MIN:T_MAX"),
    ("1:2:3:4", "takes T_MIN:T_MAX"), ("0:10", "must be finite times > 0"),
    ("-1:10", "must be finite times > 0"), ("1:inf", "must be finite times > 0"),
    ("10:1", "T_MAX must exceed T_MIN"), ("1:1", "T_MAX must exceed T_MIN"),
    ("1:10:0", "PER_DECADE must be an integer >= 1"), ("1:10:2.5", "PER_DECADE must be"),
    ("1e-3:1e3:1e9", "too dense"),
])
def test_bad_msd_times_exit_2_naming_the_option(value, word, capsys):
    assert main(["dsmc", *SMALL, f"--msd-times={value}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--msd-times" in err and word in err, err
    assert "Traceback" not in err


def test_msd_times_beyond_the_budget_say_what_it_reaches(capsys):
    # elastic: s0(t) = t/tau0(0) = t, 60000/(2 x 200) = 150 collisions per tracer reach t = 150
    assert main(["dsmc", *SMALL, "--alpha", "1", "--msd-times", "1e-2:1e3"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("hcs-tracer dsmc: error: --msd-times")
    assert "s0(T_MAX) = 1000 collisions per tracer" in err and "reaches t ~ 150 tau(0)" in err
    # in the HCS 150 collisions per tracer reach t = 1e9 tau(0) (s0 = 124): N grows like ln t
    assert main(["dsmc", *SMALL, "--alpha", "0.3", "--msd-times", "1e-2:1e9", "--max-lag", "4",
                 "--msd-max-collisions", "4", "--gas-particles", "200", "--tracers", "20",
                 "--tracer-collisions", "6000", "--json"]) == 0
    capsys.readouterr()


def test_msd_times_too_dense_for_memory_exit_2(monkeypatch, capsys):
    import dsmc.parameters

    monkeypatch.setattr(dsmc.parameters, "physical_memory", lambda: 10 ** 9)
    assert main(["dsmc", "--alpha", "0.8", "--tracers", "20000", "--tracer-collisions", "1e8",
                 "--msd-times", "1e-3:1e3:1000", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--msd-times (6001 times x 20000 tracers)" in err
    assert "memory of this machine" in err and "fewer --msd-times" in err


def test_human_output_has_the_time_rows(capsys):
    assert main(["dsmc", *SMALL, "--msd-times", "1e-2:1e2:2"]) == 0
    text = capsys.readouterr().out
    assert "t/tau(0)     <R^2(t)> (ell^2)          <N(t)>" in text
    assert max(map(len, text.splitlines())) <= 100


def test_units_of_the_time_keys_only_with_msd_times(capsys):
    assert main(["dsmc", *SMALL, "--msd-times", "1e-2:1e1:1", "--json"]) == 0
    units = strict_json.loads(capsys.readouterr().out)["units"]
    assert "tau(0)" in units["msd_time_grid"] and "ell^2" in units["msd_time"]
