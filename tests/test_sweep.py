"""`hcs-tracer sweep`: config checks, records, resuming, summaries equal to `hcs-tracer dsmc`, Dask."""

import json
import shutil

import pytest

from hcs_tracer.cli import main

import strict_json

# the tiny DSMC point of test_cli_dsmc.py, at two alphas
OPTIONS = dict(tracer_collisions=60000, replicas=2, seed=3, gas_particles=500, tracers=200,
               max_lag=8, msd_max_collisions=16)
ALPHAS = (0.8, 0.9)


def _toml(value) -> str:
    return json.dumps(value)  # numbers, strings, booleans and lists are valid TOML as JSON


def write_config(directory, grid=None, name="tiny", **overrides):
    """A sweep file in ``directory`` (store: ``<name>.sweep`` next to it)."""
    options = {"method": "dsmc"} | OPTIONS | overrides
    lines = [f"{k} = {_toml(v)}" for k, v in options.items() if v is not None]
    lines.append("[grid]")
    lines += [f"{k} = {_toml(v)}" for k, v in (grid or {"alpha": list(ALPHAS)}).items()]
    path = directory / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def not_timing(summary: dict) -> dict:
    """The summary without run times, which no two runs share."""
    return {k: v for k, v in summary.items() if "seconds" not in k and "per_second" not in k}


def run_json(capsys, argv):
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return strict_json.loads(captured.out)


@pytest.fixture
def count_tasks(monkeypatch):
    """Counts replica tasks run (in-process: the sweeps here use --workers 1)."""
    from dsmc.point import ReplicaTask

    calls = []
    original = ReplicaTask.__call__

    def counted(self, replica, seed, progress):
        calls.append((self.params.alpha, replica))
        return original(self, replica, seed, progress)

    monkeypatch.setattr(ReplicaTask, "__call__", counted)
    return calls


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A finished 2-point x 2-replica sweep: (config, store, its summaries)."""
    import io
    from contextlib import redirect_stdout

    directory = tmp_path_factory.mktemp("sweep")
    config = write_config(directory)
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["sweep", str(config), "--workers", "1", "--quiet", "--json"]) == 0
    return config, directory / "tiny.sweep", json.loads(buf.getvalue())


def copy_of(done, tmp_path):
    """The finished sweep copied to tmp_path (tests that change the store use it)."""
    config, store, summaries = done
    shutil.copytree(store, tmp_path / "tiny.sweep")
    return shutil.copy(config, tmp_path / "tiny.toml"), tmp_path / "tiny.sweep", summaries


@pytest.mark.parametrize("change, word", [
    (dict(colisions=5), "colisions"),                          # unknown key
    (dict(output="x.h5"), "output"),                           # a per-command option, not a point's
    (dict(method="md"), "method"),
    (dict(max_lag=0), "max_lag"),
    (dict(max_lag=8.5), "max_lag"),                            # wrong type
    (dict(replicas=0), "replicas"),
    (dict(tracer_collisions=500), "tracer_collisions"),        # too few for K (dsmc's own check)
    (dict(tracer_collisions="abc"), "tracer_collisions"),
    (dict(store=3), "store"),
    (dict(grid={"alpha": [0.8, 1.5]}), "alpha"),               # refused by the dsmc checks
    (dict(grid={"alpha": 0.8}), "grid.alpha"),                 # not a list
    (dict(grid={"alpha": [0.8, 0.8]}), "grid.alpha"),
    (dict(grid={"alpha": [0.8], "seed": [1, 2]}), "seed"),     # both scalar and grid
    (dict(grid={"mass_ratio": [1.0]}), "alpha"),               # required
    (dict(grid={"alpha": [0.8], "particles": [10]}), "particles"),  # an edmd option
])
def test_config_errors_exit_2_naming_the_key(change, word, tmp_path, capsys):
    grid = change.pop("grid", None)
    config = write_config(tmp_path, grid=grid, **change)
    assert main(["sweep", str(config), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert word in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "tiny.sweep").exists()  # checked before running anything


def test_records_and_summaries_equal_hcs_tracer_dsmc(done, capsys):
    config, store, summaries = done
    assert sorted(p.name for p in store.iterdir()) == ["alpha=0.8", "alpha=0.9", "summary.csv",
                                                       "summary.json"]
    assert sorted(p.name for p in (store / "alpha=0.8").iterdir()) == ["replica-0000.h5",
                                                                       "replica-0001.h5"]
    assert json.loads((store / "summary.json").read_text()) == summaries
    small = [f"--{k.replace('_', '-')}={v}" for k, v in OPTIONS.items()]
    for alpha, s in zip(ALPHAS, summaries):
        ref = run_json(capsys, ["dsmc", f"--alpha={alpha}", *small, "--quiet", "--json",
                                "--workers", "1"])
        assert not_timing(s) == not_timing(ref)  # exactly, not approximately
    rows = (store / "summary.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("method,alpha,alpha0,mass_ratio,size_ratio")
    assert "c5/c4_se" in rows[0] and "omega_theory" in rows[0]
    assert float(rows[1].split(",")[8]) == summaries[0]["ratios"][0]
    info = run_json(capsys, ["inspect", str(store / "alpha=0.9" / "replica-0001.h5"), "--json"])
    assert info["seed"] == 3 and info["parameters"]["alpha"] == 0.9
    assert [r["index"] for r in info["replicas"]] == [1]


def test_rerun_recomputes_nothing(done, tmp_path, count_tasks, capsys):
    config, store, summaries = copy_of(done, tmp_path)
    records = sorted(store.glob("*/replica-*.h5"))
    mtimes = [p.stat().st_mtime_ns for p in records]
    assert main(["sweep", str(config), "--workers", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "4 tasks (0 run now, 4 already in the store)" in out and "0.8" in out
    assert count_tasks == []
    assert [p.stat().st_mtime_ns for p in records] == mtimes
    assert json.loads((store / "summary.json").read_text()) == summaries


def test_deleted_record_alone_is_recomputed(done, tmp_path, count_tasks, capsys):
    config, store, summaries = copy_of(done, tmp_path)
    (store / "alpha=0.9" / "replica-0001.h5").unlink()
    (store / "summary.json").unlink()
    again = run_json(capsys, ["sweep", str(config), "--workers", "1", "--quiet", "--json"])
    assert count_tasks == [(0.9, 1)]
    assert [not_timing(s) for s in again] == [not_timing(s) for s in summaries]
    assert again[0] == summaries[0]  # the untouched point: even its recorded run times


def test_record_with_other_parameters_is_refused(done, tmp_path, count_tasks, capsys):
    config, store, _ = copy_of(done, tmp_path)
    before = (store / "alpha=0.8" / "replica-0000.h5").read_bytes()
    config = write_config(tmp_path, gas_particles=600)  # same store, other parameters
    assert main(["sweep", str(config), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "gas_particles" in err and "replica-0000.h5" in err and "Traceback" not in err
    assert count_tasks == []
    assert (store / "alpha=0.8" / "replica-0000.h5").read_bytes() == before
    config = write_config(tmp_path, seed=4)
    assert main(["sweep", str(config), "--workers", "1", "--quiet"]) == 2
    assert "seed" in capsys.readouterr().err


def test_dask_cluster_gives_identical_results(done, tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    _, _, summaries = done
    config = write_config(tmp_path, name="dask")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        out = run_json(capsys, ["sweep", str(config), "--scheduler", cluster.scheduler_address,
                                "--quiet", "--json"])
    assert [not_timing(s) for s in out] == [not_timing(s) for s in summaries]
    assert len(list((tmp_path / "dask.sweep").glob("*/replica-*.h5"))) == 4


def test_scheduler_without_distributed_says_what_to_install(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    config = write_config(tmp_path)
    assert main(["sweep", str(config), "--scheduler", "tcp://127.0.0.1:8786", "--quiet"]) == 2
    assert "pip install 'hcs-tracer[distributed]'" in capsys.readouterr().err


def test_edmd_sweep_equals_hcs_tracer_edmd(tmp_path, capsys):
    edmd = dict(tracer_collisions=4000, replicas=2, seed=2, max_lag=4, equilibration=2,
                tracer_fraction=0.1)
    config = write_config(tmp_path, grid={"alpha": [0.9], "particles": [200, 300]},
                          **({k: None for k in OPTIONS} | edmd | {"method": "edmd"}))
    out = run_json(capsys, ["sweep", str(config), "--workers", "1", "--quiet", "--json"])
    ref = run_json(capsys, ["edmd", "--alpha", "0.9", "--particles", "300", "--quiet", "--json",
                            "--workers", "1",
                            *[f"--{k.replace('_', '-')}={v}" for k, v in edmd.items()]])
    assert [s["particles"] for s in out] == [200, 300]
    assert not_timing(out[1]) == not_timing(ref)
    assert "particles" in (tmp_path / "tiny.sweep" / "summary.csv").read_text().splitlines()[0]


def test_inspect_store_points_replicas_and_summary(done, tmp_path, capsys):
    """inspect STORE/: points, replicas done and missing, whether summary.json is up to date."""
    config, store, summaries = copy_of(done, tmp_path)
    info = run_json(capsys, ["inspect", str(store), "--json"])
    assert info["kind"] == "sweep store" and info["records"] == 4 and info["records_missing"] == 0
    assert [p["name"] for p in info["points"]] == ["alpha=0.8", "alpha=0.9"]
    for p in info["points"]:
        assert p["replicas"] == 2 and p["done"] == [0, 1] and p["missing"] == []
        assert p["complete"] and p["summarised"] and p["method"] == "dsmc" and p["seed"] == 3
    assert info["summary"]["exists"] and info["summary"]["up_to_date"]
    assert info["summary"]["points"] == len(summaries) == 2
    assert main(["inspect", str(store)]) == 0
    assert "up to date" in capsys.readouterr().out

    (store / "alpha=0.9" / "replica-0001.h5").unlink()  # the summary now lists a broken point
    bad = store / "alpha=0.8" / "replica-0000.h5"
    bad.write_bytes(bad.read_bytes()[:1000])             # and a record is cut short
    info = run_json(capsys, ["inspect", str(store), "--json"])
    p8, p9 = info["points"]
    assert p9["done"] == [0] and p9["missing"] == [1] and not p9["complete"]
    assert p8["done"] == [1] and p8["missing"] == [0] and list(p8["unreadable"]) == [bad.name]
    assert info["records"] == 2 and info["records_missing"] == 2 and info["unreadable"] == 1
    assert not info["summary"]["up_to_date"]
    assert info["summary"]["not_complete"] == ["alpha=0.8", "alpha=0.9"]
    assert main(["inspect", str(store)]) == 0
    text = capsys.readouterr().out
    assert "OUT OF DATE" in text and "unreadable replica-0000.h5" in text

    (store / "summary.json").unlink()
    info = run_json(capsys, ["inspect", str(store), "--json"])
    assert not info["summary"]["exists"] and not info["summary"]["up_to_date"]


def test_inspect_store_summary_older_than_a_record(done, tmp_path, capsys):
    import os

    config, store, summaries = copy_of(done, tmp_path)
    record = store / "alpha=0.9" / "replica-0000.h5"
    later = (store / "summary.json").stat().st_mtime + 10
    os.utime(record, (later, later))  # a record written after the summary (another process)
    info = run_json(capsys, ["inspect", str(store), "--json"])
    assert info["summary"]["older_than_records"] == ["alpha=0.9"]
    assert not info["summary"]["up_to_date"]


def test_inspect_directory_that_is_not_a_store(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    (tmp_path / "other" / "sub").mkdir(parents=True)
    (tmp_path / "other" / "sub" / "notes.txt").write_text("x")
    for d in ("empty", "other"):
        assert main(["inspect", str(tmp_path / d)]) == 2
        err = capsys.readouterr().err
        assert "not a sweep store" in err and err.count("\n") == 1 and "Traceback" not in err


# ------------------------------------------------ damaged records, concurrent sweeps
def _sweep_fails_in_one_line(config, capsys, *words):
    code = main(["sweep", str(config), "--workers", "1", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err
    return err


def _flip_data_bytes(path):
    """Damage a record in place (same size): invert 8 bytes in the middle of its largest
    dataset's data, as a bad disk block or a stray write would."""
    import h5py

    with h5py.File(path, "r") as f:
        sets = []
        f.visititems(lambda n, o: sets.append(o) if isinstance(o, h5py.Dataset) else None)
        big = max((d for d in sets if d.id.get_offset() is not None),
                  key=lambda d: d.id.get_storage_size())
        offset = big.id.get_offset() + big.id.get_storage_size() // 2
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        fh.seek(offset)
        data = fh.read(8)
        fh.seek(offset)
        fh.write(bytes(b ^ 0xFF for b in data))
    assert path.stat().st_size == size


def test_record_damaged_in_place_is_named_then_recomputed_alone(done, tmp_path, count_tasks,
                                                                 capsys):
    config, store, summaries = copy_of(done, tmp_path)
    record = store / "alpha=0.9" / "replica-0001.h5"
    _flip_data_bytes(record)
    _sweep_fails_in_one_line(config, capsys, str(record), "damaged", "delete it to recompute it")
    assert count_tasks == []
    record.unlink()
    again = run_json(capsys, ["sweep", str(config), "--workers", "1", "--quiet", "--json"])
    assert count_tasks == [(0.9, 1)]
    assert [not_timing(s) for s in again] == [not_timing(s) for s in summaries]


@pytest.mark.parametrize("damage", ["truncated", "not hdf5", "signature", "garbage blocks"])
def test_any_unreadable_record_gives_one_line_naming_it(damage, done, tmp_path, count_tasks,
                                                        capsys):
    config, store, summaries = copy_of(done, tmp_path)
    record = store / "alpha=0.8" / "replica-0000.h5"
    data = record.read_bytes()
    if damage == "truncated":
        record.write_bytes(data[: len(data) // 2])
    elif damage == "not hdf5":
        record.write_text("a text file where a record should be\n")
    elif damage == "signature":
        record.write_bytes(b"\0" * 8 + data[8:])
    else:
        # 64 bytes of garbage at 16 places over the file, one place at a time: each is either
        # harmless (unused space: the checksum still matches) or refused in one line
        refused = 0
        for k in range(16):
            at = k * len(data) // 16
            record.write_bytes(data[:at] + b"\xa5" * 64 + data[at + 64:])
            code = main(["sweep", str(config), "--workers", "1", "--quiet", "--json"])
            out, err = capsys.readouterr()
            if code == 0:
                assert [not_timing(s) for s in strict_json.loads(out)] == \
                    [not_timing(s) for s in summaries]
            else:
                assert code == 2 and len(err.strip().splitlines()) == 1, err
                assert str(record) in err and "Traceback" not in err
                refused += 1
        assert refused >= 8 and count_tasks == []
        return
    _sweep_fails_in_one_line(config, capsys, str(record), "delete it to recompute it")
    assert count_tasks == []


def _start_sweep(config, *options):
    import os
    import subprocess
    import sys
    from pathlib import Path

    src = str(Path(__file__).resolve().parents[1] / "src")
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "hcs_tracer.cli", "sweep", str(config),
                             "--workers", "1", *options], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _run_now(stdout) -> int:
    import re

    return int(re.search(r"\((\d+) run now", stdout).group(1))


def test_two_sweeps_on_one_store_share_the_tasks(tmp_path):
    # 6 tasks of ~0.5 s: two processes started together overlap
    config = write_config(tmp_path, tracer_collisions=3_000_000, replicas=3,
                          gas_particles=2000, tracers=2000)
    procs = [_start_sweep(config, "--quiet") for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1] for o in outs]
    computed = [_run_now(o[0]) for o in outs]
    assert sum(computed) == 6, computed            # every task once, none twice
    print("tasks computed by each process:", computed)
    records = sorted((tmp_path / "tiny.sweep").glob("*/replica-*.h5"))
    assert len(records) == 6
    assert not list((tmp_path / "tiny.sweep").glob("*/.*"))   # no claim or temporary left
    # both processes end with the summaries of every point
    tables = [o[0].split("\n", 2)[2] for o in outs]
    assert tables[0] == tables[1] and tables[0].count("±") == 6


def test_a_task_held_by_another_process_is_waited_for_then_run(tmp_path):
    import fcntl
    import os
    import time

    from hcs_tracer.sweep import TaskClaims

    config = write_config(tmp_path)
    held = tmp_path / "tiny.sweep" / "alpha=0.9" / "replica-0001.h5"
    held.parent.mkdir(parents=True)
    fd = os.open(TaskClaims.claim_path(held), os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as a live process running that task holds it
    try:
        proc = _start_sweep(config)
        others = [tmp_path / "tiny.sweep" / p / f"replica-{i:04d}.h5"
                  for p, i in (("alpha=0.8", 0), ("alpha=0.8", 1), ("alpha=0.9", 0))]
        deadline = time.monotonic() + 240
        while not all(p.exists() for p in others) and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.5)
        assert proc.poll() is None and not held.exists()   # waiting, not computing it
    finally:
        os.close(fd)                                        # the holder ends
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err
    assert "waiting for 1 task(s) that another process is running" in err
    assert _run_now(out) == 4 and held.exists()


def write_points_config(directory, points, name="listed", **overrides):
    """A sweep file with a [[points]] list instead of a [grid]."""
    options = {"method": "dsmc"} | OPTIONS | overrides
    lines = [f"{k} = {_toml(v)}" for k, v in options.items() if v is not None]
    for p in points:
        lines.append("[[points]]")
        lines += [f"{k} = {_toml(v)}" for k, v in p.items()]
    path = directory / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_listed_points_equal_hcs_tracer_dsmc_with_their_own_options(tmp_path, capsys):
    # two points that are no Cartesian product: each sets its own alpha and budget
    points = [{"alpha": 0.8}, {"name": "second", "alpha": 0.9, "tracer_collisions": 80000,
                               "seed": 5}]
    config = write_points_config(tmp_path, points)
    summaries = run_json(capsys, ["sweep", str(config), "--workers", "1", "--quiet", "--json"])
    store = tmp_path / "listed.sweep"
    assert sorted(p.name for p in store.iterdir()) == ["alpha=0.8", "second", "summary.csv",
                                                       "summary.json"]
    for p, s in zip(points, summaries):
        own = OPTIONS | {k: v for k, v in p.items() if k != "name"}
        argv = [f"--{k.replace('_', '-')}={v}" for k, v in own.items()]
        ref = run_json(capsys, ["dsmc", *argv, "--quiet", "--json", "--workers", "1"])
        assert not_timing(s) == not_timing(ref)
    header = (store / "summary.csv").read_text().splitlines()[0].split(",")
    assert "alpha" in header and "tracer_collisions" in header and "seed" in header


@pytest.mark.parametrize("points, extra, word", [
    ([{"alpha": 0.8}, {"alpha": 0.8}], {}, "share the name"),
    ([{"alpha": 0.8, "colisions": 3}], {}, "points.colisions"),
    ([{"alpha": 1.5}], {}, "alpha"),
    ([{"alpha": 0.8, "max_lag": 8.5}], {}, "points[0].max_lag"),
    ([{"mass_ratio": 2.0}], {}, "alpha"),                       # required in every point
    ([{"alpha": 0.8, "name": "../up"}], {}, "points[0].name"),
])
def test_listed_points_errors_exit_2_naming_the_key(points, extra, word, tmp_path, capsys):
    config = write_points_config(tmp_path, points, **extra)
    assert main(["sweep", str(config), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert word in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "listed.sweep").exists()


def test_grid_and_points_together_are_refused(tmp_path, capsys):
    config = write_points_config(tmp_path, [{"alpha": 0.8}])
    config.write_text(config.read_text() + "[grid]\nmass_ratio = [1.0]\n")
    assert main(["sweep", str(config), "--quiet"]) == 2
    assert "not both" in capsys.readouterr().err
