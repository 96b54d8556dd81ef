"""`hcs-tracer dsmc --msd-times` and `hcs-tracer edmd --msd-times`: the option, its JSON keys and
its bad input."""

import pytest

from hcs_tracer.cli import main

import strict_json

SMALL = ["--alpha", "0.8", "--tracer-collisions", "60000", "--replicas", "2", "--gas-particles",
         "500", "--tracers", "200", "--max-lag", "8", "--msd-max-collisions", "16", "--quiet",
         "--workers", "1"]
# EDMD: 300 gas spheres at n = 0.01 (L = 31 sigma < L_c), 300 test particles
EDMD_SMALL = ["--alpha", "0.8", "--alpha0", "0.7", "--mass-ratio", "2", "--size-ratio", "0.5",
              "--particles", "300", "--tracer-collisions", "6000", "--replicas", "2",
              "--max-lag", "2", "--msd-max-collisions", "2", "--equilibration", "3", "--quiet",
              "--workers", "1"]
SMALL_OF = {"dsmc": SMALL, "edmd": EDMD_SMALL}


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
@pytest.mark.parametrize("command", ["dsmc", "edmd"])
def test_bad_msd_times_exit_2_naming_the_option(command, value, word, capsys):
    assert main([command, *SMALL_OF[command], f"--msd-times={value}"]) == 2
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


@pytest.mark.parametrize("command, times", [("dsmc", "1e-2:1e2:2"), ("edmd", "1e-2:1e1:1")])
def test_human_output_has_the_time_rows(command, times, capsys):
    assert main([command, *SMALL_OF[command], "--msd-times", times]) == 0
    text = capsys.readouterr().out
    assert "t/tau(0)     <R^2(t)> (ell^2)          <N(t)>" in text
    rows = text[text.index("t/tau(0)"):].splitlines()[1:3]
    assert [float(r.split()[0]) for r in rows] == [0.01, 0.1]


def test_units_of_the_time_keys_only_with_msd_times(capsys):
    assert main(["dsmc", *SMALL, "--msd-times", "1e-2:1e1:1", "--json"]) == 0
    units = strict_json.loads(capsys.readouterr().out)["units"]
    assert "tau(0)" in units["msd_time_grid"] and "ell^2" in units["msd_time"]


def test_edmd_msd_times_json_keys_units_and_seed(capsys):
    """The keys and units of dsmc's time run, <R^2(t)> in ell^2 (the summary's length), every
    tracer behind every time, and the same seed gives the same JSON."""
    args = ["edmd", *EDMD_SMALL, "--msd-times", "1e-2:1e1:2", "--json", "--seed", "3"]
    assert main(args) == 0
    text = capsys.readouterr().out
    out = strict_json.loads(text)
    grid = out["msd_time_grid"]
    assert len(grid) == 7 and grid[-1] == pytest.approx(10.0)
    for key in ("msd_time", "msd_time_se", "collisions_time", "collisions_time_se",
                "collisions_time_variance", "collisions_time_variance_se", "msd_time_counts"):
        assert len(out[key]) == len(grid), key
    assert out["msd_time_counts"] == [600] * len(grid)       # 2 replicas x 300 tracers
    assert all(b > a for a, b in zip(out["msd_time"], out["msd_time"][1:]))
    assert out["msd_time_end"] >= 10.0 and out["msd_time_tracer_collisions"] > 0
    assert "tau(0)" in out["units"]["msd_time_grid"] and "Enskog" in out["units"]["msd_time_grid"]
    assert "ell^2" in out["units"]["msd_time"]
    # ballistic start in ell and tau(0): <R^2>/t^2 = <v(0)^2> tau(0)^2 / ell^2 (sigma units)
    ell = 1.0 / (2 ** 0.5 * 3.141592653589793 * 0.01)
    v2 = 3.0 * out["msd_time_origin_temperature_ratio"] / 2.0   # 3 T0/m0, T0 = ratio x T(0)
    tau = out["msd_time_mean_free_time"]
    # T(0) from tau(0) = 1/(4 sqrt(pi) n chi sqrt(T(0))), chi(phi) at this packing fraction
    from edmd import carnahan_starling_chi
    chi = float(carnahan_starling_chi(out["packing_fraction"]))
    temperature = (1.0 / (4.0 * 3.141592653589793 ** 0.5 * 0.01 * chi * tau)) ** 2
    assert out["msd_time"][0] / grid[0] ** 2 == pytest.approx(
        v2 * temperature * tau ** 2 / ell ** 2, rel=0.15)      # 2 x 300 tracers: 6 % SE
    assert out["tracer_collisions"] == 6000                   # the counted run as before
    assert main(args) == 0
    again = strict_json.loads(capsys.readouterr().out)

    def timeless(d):   # wall-clock keys aside
        return {k: v for k, v in d.items() if "second" not in k}
    assert timeless(again) == timeless(out)


def test_edmd_without_msd_times_no_time_keys(capsys):
    assert main(["edmd", *EDMD_SMALL, "--json"]) == 0
    out = strict_json.loads(capsys.readouterr().out)
    assert not any(k.startswith("msd_time") for k in out)
    assert "msd_times" not in out["parameters"] and "msd_time_grid" not in out["units"]


def test_edmd_msd_times_beyond_the_float_range_refused_before_running(capsys):
    # a budget of 5000 collisions per tracer: the time run's s0(T_MAX) = 3412 fits in it
    assert main(["edmd", *EDMD_SMALL, "--alpha", "0.3", "--alpha0", "0.3",
                 "--tracer-collisions", "3e6", "--msd-times", "1e-3:1e300"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("hcs-tracer edmd: error: --msd-times")
    assert "holds in a float" in err and "e+151 tau(0)" in err and "lower T_MAX" in err


def test_edmd_msd_times_beyond_the_budget_say_what_it_reaches(capsys):
    # elastic: s0(t) = Upsilon t, Upsilon = 0.4871 at m0/m = 2, sigma0/sigma = 1/2 (Eq. nu0nu);
    # 6000 / (2 x 300) = 10 collisions per tracer reach t = 10/Upsilon = 20.5 tau(0)
    assert main(["edmd", *EDMD_SMALL, "--alpha", "1", "--alpha0", "1",
                 "--msd-times", "1e-2:1e3"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("hcs-tracer edmd: error: --msd-times")
    assert "more than the 10 per tracer" in err and "reaches t ~ 20.5 tau(0)" in err, err
    assert "--tracer-collisions" in err
