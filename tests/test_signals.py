"""Signals for real: SIGKILL, SIGTERM and SIGINT sent to `hcs-tracer dsmc|edmd|sweep` running
in a subprocess with 2 workers.  No worker outlives its parent, an interrupted run leaves no
half-written file, and the exit status and the one line say what happened.

The runs are small (seconds) and every wait is on a condition (the workers exist, the run file
holds a replica), not on a guess of how long the host takes.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _as_from_a_terminal():
    # A child inherits an ignored SIGINT (as a shell's background job does, on purpose), and
    # Python then installs no KeyboardInterrupt handler: start every run as a terminal would.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(argv, cwd):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "hcs_tracer.cli", *argv], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_as_from_a_terminal)


def children(pid) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def alive(pid) -> bool:
    """Running (a zombie waiting to be reaped by init is dead)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def workers_of(proc, n=2):
    """The pids of ``n`` worker processes of ``proc`` (compiling the kernels may come first)."""
    return wait_for(lambda: (lambda k: k if len(k) >= n else None)(children(proc.pid)), 240,
                    "the workers")


# the notice of a kernel compilation, which a cache load slower than
# hcs_tracer.points.COMPILE_NOTICE_SECONDS on a busy host also prints (two lines)
COMPILE_NOTICE = re.compile(r"^(dsmc|edmd): (compiling the|kernels compiled in) ")


def finish(proc, timeout=60):
    """(exit status, stdout, stderr lines) without progress bars and compile notices."""
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, [line for line in err.replace("\r", "\n").splitlines()
                                  if line.strip() and "%|" not in line
                                  and not COMPILE_NOTICE.match(line)]


# a DSMC run of 12 replicas of ~1 s each on 2 workers: many are left when the first ends
DSMC = ["dsmc", "--alpha", "0.8", "--tracer-collisions", "2.4e7", "--replicas", "12",
        "--gas-particles", "2000", "--tracers", "2000", "--workers", "2"]


def test_sigkill_of_dsmc_takes_its_workers_along(tmp_path):
    proc = start([*DSMC, "--quiet", "--output", "run.h5"], tmp_path)
    kids = workers_of(proc)
    time.sleep(0.5)
    proc.kill()
    proc.wait(timeout=30)
    wait_for(lambda: not any(alive(k) for k in kids), 10, "the workers to die with the parent")
    # the killed run's temporary is removed by the next run writing that file
    assert [p.name for p in tmp_path.iterdir()] == [f".run.h5.{proc.pid}.tmp"]
    rerun = start(["dsmc", "--alpha", "0.8", "--tracer-collisions", "60000", "--replicas", "2",
                   "--gas-particles", "500", "--tracers", "200", "--max-lag", "8",
                   "--msd-max-collisions", "16", "--quiet", "--output", "run.h5"], tmp_path)
    assert finish(rerun)[0] == 0
    assert [p.name for p in tmp_path.iterdir()] == ["run.h5"]


def test_sigterm_keeps_the_finished_replicas_and_nothing_half_written(tmp_path):
    import h5py

    # 40 replicas of ~1 s: on a quiet host 12 could all end between the first flush and the
    # signal, and then there is nothing to interrupt
    long_run = [("8e7" if a == "2.4e7" else "40" if a == "12" else a) for a in DSMC]
    proc = start([*long_run, "--output", "run.h5"], tmp_path)
    kids = workers_of(proc)
    tmp = tmp_path / f".run.h5.{proc.pid}.tmp"

    def replicas_written():  # as last flushed by the writer (read without its lock)
        try:
            with h5py.File(tmp, "r", locking=False) as f:
                return len(f["replicas"])
        except Exception:  # not there yet, or caught between two flushes
            return 0

    wait_for(replicas_written, 240, "a finished replica")
    proc.send_signal(signal.SIGTERM)
    code, out, err = finish(proc)
    assert code == 143 and out == ""
    assert len(err) == 1 and err[0].startswith("hcs-tracer dsmc: interrupted by SIGTERM; "), err
    assert "run.h5 keeps the" in err[0] and "of 40 (no summary)" in err[0]
    assert not any(alive(k) for k in kids)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]
    with h5py.File(tmp_path / "run.h5", "r") as f:
        assert f.attrs["status"] == "interrupted" and "summary" not in f
        kept = len(f["replicas"])
    assert 1 <= kept < 40 and f"keeps the {kept} finished replica" in err[0]
    from hcs_tracer.cli import main

    assert main(["inspect", str(tmp_path / "run.h5")]) == 0  # readable, sealed


@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, 143, "interrupted by SIGTERM"),
                                             (signal.SIGINT, 130, "interrupted")])
def test_interrupt_before_the_first_replica_leaves_the_old_file(sig, code, word, tmp_path):
    old = tmp_path / "run.h5"
    old.write_bytes(b"the previous run")
    # long enough to be announced (not --quiet): the estimate comes first, then the run
    proc = start(["dsmc", "--alpha", "0.8", "--tracer-collisions", "8e10", "--replicas", "40",
                  "--tracers", "2000", "--workers", "2", "--output", "run.h5", "--force"],
                 tmp_path)
    kids = workers_of(proc)
    proc.send_signal(sig)
    rc, out, err = finish(proc)
    assert rc == code and out == ""
    assert err[0].startswith("hcs-tracer dsmc: about ") and " h on 2 workers" in err[0]
    assert "Ctrl-C stops it cleanly and keeps the finished replicas in run.h5" in err[0]
    assert err[-1] == f"hcs-tracer dsmc: {word}", err
    assert [line for line in err if "compil" not in line][1:-1] == []
    assert not any(alive(k) for k in kids)
    assert [p.name for p in tmp_path.iterdir()] == ["run.h5"]
    assert old.read_bytes() == b"the previous run"


def test_sigterm_of_edmd_leaves_no_trajectory_or_log(tmp_path):
    proc = start(["edmd", "--alpha", "0.9", "--particles", "2000", "--tracer-collisions", "2e7",
                  "--replicas", "2", "--workers", "2", "--quiet", "--trajectory", "t.h5md",
                  "--frame-interval", "500", "--collision-log", "c.h5", "--log-tracers", "10"],
                 tmp_path)
    kids = workers_of(proc)
    wait_for(lambda: (tmp_path / f".t.h5md.{proc.pid}.tmp").exists(), 120,
             "replica 0 to start its trajectory")
    proc.send_signal(signal.SIGTERM)
    rc, out, err = finish(proc)
    assert rc == 143 and err == ["hcs-tracer edmd: interrupted by SIGTERM"]
    assert not any(alive(k) for k in kids)
    assert list(tmp_path.iterdir()) == []


def test_a_killed_worker_ends_the_run_in_one_line(tmp_path):
    proc = start([*DSMC, "--quiet"], tmp_path)
    kids = workers_of(proc)
    time.sleep(0.5)
    os.kill(kids[0], signal.SIGKILL)
    rc, out, err = finish(proc)
    assert rc == 1 and out == ""
    assert len(err) == 1 and "a worker process was killed by signal 9 (SIGKILL" in err[0], err
    assert not any(alive(k) for k in kids)


def test_sigkill_of_a_sweep_then_resume(tmp_path):
    from test_sweep import write_config

    config = write_config(tmp_path, tracer_collisions=1_200_000, replicas=2, gas_particles=2000,
                          tracers=2000)
    store = tmp_path / "tiny.sweep"
    proc = start(["sweep", str(config), "--workers", "2", "--quiet"], tmp_path)
    kids = workers_of(proc)
    proc.kill()
    proc.wait(timeout=30)
    wait_for(lambda: not any(alive(k) for k in kids), 10, "the workers to die with the parent")
    # the dead sweep's claims are free (the kernel dropped its locks): a rerun does every task
    rerun = start(["sweep", str(config), "--workers", "2", "--quiet", "--json"], tmp_path)
    rc, out, err = finish(rerun, timeout=600)
    assert rc == 0, err
    assert [s["alpha"] for s in json.loads(out)] == [0.8, 0.9]
    names = sorted(p.name for p in store.rglob("*") if p.is_file())
    assert names == ["replica-0000.h5"] * 2 + ["replica-0001.h5"] * 2 + \
        ["summary.csv", "summary.json"]
