"""Output files of every command: checked before any work, never half-written, --force.

The failures are real: a missing directory, a directory where a file is asked for, a path
whose parent is a regular file, an existing file, two options on one file, and a read-only
directory.  Root ignores permission bits, so the read-only directory is a read-only tmpfs
mounted for the test (the test is skipped where mounting is not allowed and the user is root;
another user gets a chmod 555 directory).  Every refusal must come before any simulation:
the runs asked for would take minutes, the refusal comes in seconds.
"""

import os
import subprocess
import time

import pytest

from hcs_tracer.cli import main

DSMC = ["dsmc", "--alpha", "0.8", "--tracer-collisions", "60000", "--replicas", "2",
        "--gas-particles", "500", "--tracers", "200", "--max-lag", "8", "--msd-max-collisions",
        "16", "--quiet", "--workers", "1"]
EDMD = ["edmd", "--alpha", "0.9", "--particles", "200", "--tracer-collisions", "4000",
        "--replicas", "2", "--max-lag", "4", "--transient", "2", "--quiet", "--workers", "1"]
# the same commands with budgets of several minutes: a check after the work would show
LONG = {"dsmc": ["--tracer-collisions", "4e9", "--replicas", "4", "--tracers", "2000"],
        "edmd": ["--tracer-collisions", "4e7", "--replicas", "4000"]}
COMPARE = ["compare", "--alpha", "0.8", "--tracer-collisions", "2e8", "--replicas", "2",
           "--quiet", "--workers", "1"]


def refused(argv, capsys, *words):
    """Run the CLI, expect exit 2 and one line holding ``words``, within a few seconds."""
    t0 = time.perf_counter()
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    assert time.perf_counter() - t0 < 30, "refused only after running"
    return err


@pytest.fixture
def read_only_dir(tmp_path):
    """A directory no process can create a file in, root included."""
    from mounts import tmpfs

    d = tmp_path / "ro"
    d.mkdir()
    if os.geteuid() != 0:
        d.chmod(0o555)
        yield d
        d.chmod(0o755)
        return
    with tmpfs(d, "ro,size=64k"):
        yield d


def file_options(tmp_path):
    """(argv, option) for every file option of every command, with long budgets."""
    return [
        (["dsmc", *DSMC[1:], *LONG["dsmc"]], "--output"),
        ([*EDMD, *LONG["edmd"]], "--output"),
        ([*EDMD, *LONG["edmd"], "--frame-interval", "1"], "--trajectory"),
        ([*EDMD, *LONG["edmd"]], "--collision-log"),
        (COMPARE, "--plot"),
    ]


@pytest.mark.parametrize("index", range(5))
@pytest.mark.parametrize("case", ["missing directory", "a directory", "parent is a file",
                                  "exists", "read-only"])
def test_bad_output_paths_are_refused_before_any_work(index, case, tmp_path, capsys, request):
    argv, option = file_options(tmp_path)[index]
    if case == "missing directory":
        path, word = tmp_path / "no" / "such" / "x.png", "does not exist"
    elif case == "a directory":
        path, word = tmp_path, "is a directory"
    elif case == "parent is a file":
        (tmp_path / "plain").write_text("x")
        path, word = tmp_path / "plain" / "x.png", "is not a directory"
    elif case == "exists":
        path, word = tmp_path / "old.png", "--force"
        path.write_bytes(b"the user's file")
    else:
        path, word = request.getfixturevalue("read_only_dir") / "x.png", "cannot create a file"
    refused([*argv, option, str(path)], capsys, option, word)
    if case == "exists":
        assert path.read_bytes() == b"the user's file"
    leftovers = [p.name for p in tmp_path.rglob("*") if p.name.startswith(".")]
    assert leftovers == []


@pytest.mark.parametrize("first, second", [("--output", "--trajectory"),
                                           ("--output", "--collision-log"),
                                           ("--trajectory", "--collision-log")])
def test_two_options_on_one_file_are_refused(first, second, tmp_path, capsys):
    path = tmp_path / "same.h5"
    os.symlink(path, tmp_path / "link.h5")  # the same file by another name counts too
    for other in (path, tmp_path / "link.h5"):
        refused([*EDMD, *LONG["edmd"], "--frame-interval", "1", first, str(path), second,
                 str(other), "--force"], capsys, first, second, "same file")
    assert not path.exists()


def test_force_replaces_an_existing_file_with_a_complete_one(tmp_path, capsys):
    from hcs_tracer.store import read_run

    path = tmp_path / "run.h5"
    path.write_bytes(b"an older file")
    assert main([*DSMC, "--output", str(path), "--force"]) == 0
    info = read_run(path)
    assert info["status"] == "complete" and len(info["replicas"]) == 2
    assert info["summary"]["replicas"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]  # no temporary left


def test_edmd_files_of_replica_0_are_complete(tmp_path, capsys):
    from edmd.io import read_collision_log_metadata, read_frames

    traj, log = tmp_path / "t.h5md", tmp_path / "c.h5"
    assert main([*EDMD, "--trajectory", str(traj), "--frame-interval", "2",
                 "--collision-log", str(log)]) == 0
    assert read_frames(traj).n_frames >= 2 and read_collision_log_metadata(log)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.h5", "t.h5md"]


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path, capsys):
    dead = subprocess.Popen(["true"])
    dead.wait()  # its pid names no live process now
    stale = tmp_path / f".run.h5.{dead.pid}.tmp"
    stale.write_bytes(b"left by a killed run")
    live = tmp_path / f".run.h5.{os.getppid()}.tmp"   # a running process's: kept
    live.write_bytes(b"another run's")
    assert main([*DSMC, "--output", str(tmp_path / "run.h5")]) == 0
    assert not stale.exists() and live.exists()


def test_a_figure_that_cannot_be_written_keeps_the_results(tmp_path, capsys, monkeypatch):
    """The figure's directory disappears while compare runs: the table is printed first."""
    import shutil

    import hcs_tracer.points as points

    figures = tmp_path / "figures"
    figures.mkdir()
    real = points.dsmc_point

    def dsmc_then_remove_the_directory(*args, **kwargs):
        out = real(*args, **kwargs)
        shutil.rmtree(figures)
        return out

    monkeypatch.setattr(points, "dsmc_point", dsmc_then_remove_the_directory)
    code = main(["compare", "--alpha", "0.8", "--tracer-collisions", "60000", "--replicas", "2",
                 "--max-lag", "8", "--no-edmd", "--quiet", "--workers", "1",
                 "--plot", str(figures / "c.png")])
    out, err = capsys.readouterr()
    assert code == 1
    assert "c2/c1" in out and "DSMC" in out                     # the results, complete
    assert len(err.strip().splitlines()) == 1 and "could not be written" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("case", ["a file", "under a file", "read-only"])
def test_sweep_store_that_cannot_be_written_is_refused(case, tmp_path, capsys, request):
    from test_sweep import write_config

    if case == "a file":
        store = tmp_path / "store"
        store.write_text("x")
    elif case == "under a file":
        (tmp_path / "plain").write_text("x")
        store = tmp_path / "plain" / "store"
    else:
        store = request.getfixturevalue("read_only_dir") / "store"
    config = write_config(tmp_path, store=str(store))
    refused(["sweep", str(config), "--quiet"], capsys, "store")


def test_a_run_file_damaged_in_place_is_named_by_inspect(tmp_path, capsys):
    from test_sweep import _flip_data_bytes

    path = tmp_path / "run.h5"
    assert main([*DSMC, "--output", str(path)]) == 0
    assert main(["inspect", str(path)]) == 0
    capsys.readouterr()
    _flip_data_bytes(path)
    refused(["inspect", str(path)], capsys, str(path), "damaged", "checksum")
