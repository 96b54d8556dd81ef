"""Counts and sizes: every integer option of every command within int64, budgets within a sane
run time, files within the free disk, memory exhausted for real: one line and exit 2, at once.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hcs_tracer.budget import CEILING_SECONDS, NOMINAL_RATE, check_run_time, duration
from hcs_tracer.cli import INT64_MAX, UsageError, build_parser, main

# the smallest valid command line of each command (sweep: built from a config in the test)
BASE = {
    "theory": ["theory", "--alpha", "0.8"],
    "dsmc": ["dsmc", "--alpha", "0.8", "--tracer-collisions", "60000", "--replicas", "2",
             "--gas-particles", "500", "--tracers", "200", "--max-lag", "8",
             "--msd-max-collisions", "16", "--quiet", "--workers", "1"],
    "edmd": ["edmd", "--alpha", "0.9", "--particles", "200", "--tracer-collisions", "4000",
             "--replicas", "2", "--max-lag", "4", "--transient", "2", "--quiet", "--workers", "1"],
    "compare": ["compare", "--alpha", "0.8", "--tracer-collisions", "60000", "--replicas", "2",
                "--max-lag", "8", "--no-edmd", "--quiet", "--workers", "1"],
    "demo": ["demo", "--theory-only"],
    "inspect": ["inspect", "run.h5"],
}


def one_line(argv, capsys, *words, code=2):
    t0 = time.perf_counter()
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == code, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    assert time.perf_counter() - t0 < 30, "refused only after running"
    return err


def integer_options():
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, parser in sub.choices.items():
        for action in parser._actions:
            if action.option_strings and action.type is int:
                yield name, action.option_strings[0]


@pytest.mark.parametrize("command, option", list(integer_options()))
def test_every_integer_option_beyond_int64_is_refused(command, option, tmp_path, capsys):
    if command == "sweep":
        from test_sweep import write_config

        argv = ["sweep", str(write_config(tmp_path)), "--quiet"]
    else:
        argv = list(BASE[command])
    one_line([*argv, option, str(10 ** 30)], capsys, option, "integer range")


@pytest.mark.parametrize("command, option", [("dsmc", "--tracer-collisions"),
                                             ("edmd", "--tracer-collisions"),
                                             ("compare", "--tracer-collisions"),
                                             ("compare", "--edmd-tracer-collisions")])
def test_budgets_beyond_int64_are_refused(command, option, capsys):
    argv = [*BASE[command], option, "1e30"]
    if option == "--edmd-tracer-collisions":
        argv.remove("--no-edmd")
    one_line(argv, capsys, option, "integer range")


@pytest.mark.parametrize("command, words", [
    ("dsmc", ["30-day limit", "years of CPU"]),
    ("compare", ["30-day limit", "years of CPU"]),
    # EDMD: ~11000 collisions per particle already overflow the physical time's scale (below)
    ("edmd", ["overflows"])])
def test_a_budget_no_machine_could_finish_is_refused(command, words, capsys):
    one_line([*BASE[command], "--tracer-collisions", "1e18"], capsys, "--tracer-collisions", *words)


@pytest.mark.parametrize("key, value, word", [
    ("tracer_collisions", 1e30, "integer range"),
    ("tracer_collisions", 1e18, "30-day limit"),
    ("gas_particles", 10 ** 30, "integer range"),
    ("max_lag", 10 ** 30, "integer range"),
    ("replicas", 10 ** 30, "integer range"),
    ("seed", 10 ** 30, "integer range"),
])
def test_sweep_config_sizes_are_refused_naming_the_key_and_point(key, value, word, tmp_path,
                                                                 capsys):
    from test_sweep import write_config

    config = write_config(tmp_path, grid={"alpha": [0.8]}, **{key: value})
    err = one_line(["sweep", str(config), "--quiet"], capsys, key, word, "(point alpha=0.8)")
    assert "--" not in err  # the config's key names, not the options'
    assert not (tmp_path / "tiny.sweep").exists()


def test_theory_lists_and_series_have_a_sane_size(capsys):
    one_line(["theory", "--alpha", "0.8", "--terms", str(10 ** 9)], capsys, "--terms")
    many = ",".join(f"0.{i:03d}1" for i in range(1, 1000))
    one_line(["theory", "--alpha", many, "--alpha0", many, "--mass-ratio", "1,2"], capsys,
             "1,996,002 points", "shorter lists")


def test_workers_beyond_a_few_per_core_are_refused(tmp_path, capsys):
    from test_sweep import write_config

    for argv in (BASE["dsmc"], ["sweep", str(write_config(tmp_path)), "--quiet"]):
        one_line([*argv, "--workers", "1000000"], capsys, "--workers must be in 1..")


def test_edmd_physical_time_overflow_is_refused_before_the_run(capsys):
    # alpha = 0.9: zeta/nu = (1 - 0.81)/3 (1 + 3 a2/16); lambda^2 ~ exp(zeta s) overflows at
    # s ~ 709/zeta ~ 11200 collisions per particle; 1e8 over 200 particles is ~5e5 per particle
    err = one_line([*BASE["edmd"], "--tracer-collisions", "1e8", "--replicas", "1"], capsys,
                   "--tracer-collisions", "overflows")
    assert "collisions per particle at alpha = 0.9" in err


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MB file system."""
    from mounts import tmpfs

    d = tmp_path / "small"
    d.mkdir()
    with tmpfs(d, "size=1m"):
        yield d


def test_edmd_trajectory_larger_than_any_disk_is_refused(tmp_path, capsys):
    # --frame-interval 1e-9 MD times over ~40 collisions per particle: ~1e12 frames
    one_line([*BASE["edmd"], "--trajectory", str(tmp_path / "t.h5md"), "--frame-interval",
              "1e-9"], capsys, "--trajectory", "free there", "a larger --frame-interval")
    assert list(tmp_path.iterdir()) == []


def test_edmd_collision_log_larger_than_its_disk_is_refused(small_disk, capsys):
    # 2 replicas x 200 tracers x (10 dropped + 100 counted) rows of 96 bytes: 2.1 MB > 1 MB
    one_line([*BASE["edmd"], "--tracer-collisions", "40000", "--collision-log",
              str(small_disk / "c.h5")], capsys, "--collision-log", "2.11 MB", "free there",
             "--log-tracers")
    assert list(small_disk.iterdir()) == []
    # the same log of 10 tracers fits: 110 kB
    assert main([*BASE["edmd"], "--tracer-collisions", "40000", "--collision-log",
                 str(small_disk / "c.h5"), "--log-tracers", "10"]) == 0
    assert [p.name for p in small_disk.iterdir()] == ["c.h5"]


def test_out_of_memory_for_real_is_one_line(tmp_path):
    """Address space capped at 3 GiB, a gas that needs ~13 GB: MemoryError (or the
    simulator's own memory check) becomes one line and exit 2, in-process and in workers."""
    src = str(Path(__file__).resolve().parents[1] / "src")
    for workers in ("1", "2"):
        code = (
            "import resource, sys\n"
            "resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))\n"
            "from hcs_tracer.cli import main\n"
            "sys.exit(main(['dsmc', '--alpha', '0.8', '--gas-particles', '400000000', '--tracers',"
            " '100', '--tracer-collisions', '1e6', '--replicas', '2', '--max-lag', '8',"
            " '--msd-max-collisions', '16', '--equilibration', '0', '--quiet', '--workers', "
            f"'{workers}']))\n")
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=300, env=dict(os.environ, PYTHONPATH=src))
        err = r.stderr.strip()
        assert r.returncode == 2, err
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert "memory" in err


def test_run_time_estimate_and_announcement(capsys):
    rate = NOMINAL_RATE["dsmc"]
    # 5 replicas of 2 h each on 2 workers: three rounds, 6 h
    wall = check_run_time([("dsmc", 2 * 3600 * rate, 5)], workers=2, quiet=False,
                          what="hcs-tracer dsmc", kept_in="run.h5")
    assert wall == 3 * 2 * 3600
    assert capsys.readouterr().err == (
        "hcs-tracer dsmc: about 6 h on 2 workers (estimated from the benchmarks' rates); "
        "Ctrl-C stops it cleanly and keeps the finished replicas in run.h5\n")
    # a sweep: 100 tasks of 1 h share 4 workers, 25 h; no wall-time ceiling
    assert check_run_time([("edmd", 3600 * NOMINAL_RATE["edmd"], 100)], workers=4, quiet=True,
                          what="sweep", resumable=True) == 25 * 3600
    # below 10 minutes nothing is said
    check_run_time([("dsmc", 60 * rate, 2)], workers=2, quiet=False, what="x")
    assert capsys.readouterr().err == ""
    with pytest.raises(UsageError, match="30-day limit of one run"):
        check_run_time([("dsmc", 20 * 86400 * rate, 4)], workers=2, quiet=True, what="x")
    with pytest.raises(UsageError, match="one edmd replica would take about 31 days"):
        check_run_time([("edmd", (CEILING_SECONDS + 86400) * NOMINAL_RATE["edmd"], 1)],
                       workers=64, quiet=True, what="x", resumable=True)
    assert [duration(s) for s in (30, 700, 5400, 2 * 86400, 3e7, 1e13)] == [
        "about 30 s", "about 12 min", "about 2 h", "about 2 days", "about 347 days",
        "about 3e+05 years"]
    assert INT64_MAX == 9223372036854775807


def test_more_replicas_at_once_than_fit_in_memory_are_refused(capsys):
    """One replica takes ~60 % of the machine's memory (the simulator's own estimate): it
    fits alone, two at once (--workers 2) do not."""
    import dsmc
    from dsmc.parameters import physical_memory

    base = dict(alpha=0.8, alpha0=0.8, tracers=100, max_lag=8, msd_max_collisions=16)
    per_gas = (dsmc.memory_estimate(dsmc.DSMCParameters(gas_particles=200_000, **base))
               - dsmc.memory_estimate(dsmc.DSMCParameters(gas_particles=100_000, **base))) / 1e5
    n = int(0.6 * physical_memory() / per_gas)
    err = one_line(["dsmc", "--alpha", "0.8", "--gas-particles", str(n), "--tracers", "100",
                    "--max-lag", "8", "--msd-max-collisions", "16", "--tracer-collisions", "1e5",
                    "--replicas", "2", "--workers", "2", "--quiet"], capsys,
                   "--workers: 2 dsmc replicas at once", "use --workers 1 or fewer")
    print(err)
