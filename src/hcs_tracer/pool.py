"""Independent replicas in parallel worker processes (or on a Dask cluster), with one progress bar.

A *task* is a callable ``task(replica, seed, progress)`` that runs one
independent replica and returns a picklable result; ``progress(n)`` advances
the shared progress bar by ``n`` units (for the simulators: collisions of any
kind, transients included).

Reproducibility: replica ``i`` always receives the same integer seed, derived
from the run seed by :class:`numpy.random.SeedSequence`, and results are
returned in replica order.  Hence the same run seed gives bit-identical
results whatever the number of worker processes.  The same tasks run on a
Dask cluster through :func:`run_tasks_dask` (``hcs-tracer sweep --scheduler``).

Workers are forked from the parent when the run starts, so they inherit the
tasks (nothing but results is pickled) and every kernel compiled in the parent
before.  The parent hands each idle worker one job at a time over the worker's
own pipe; a worker sends back progress counts, then its result.  The workers
never outlive the parent: an interrupted parent (``KeyboardInterrupt``, also
raised for SIGTERM by the command line) ends them before it returns, and a
parent killed outright (SIGKILL) takes them along: each worker asks the kernel
for SIGKILL when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``) and also
polls its parent's pid once a second (the fallback elsewhere).  Workers ignore
SIGINT: a terminal's Ctrl-C reaches every process of the group, and it is the
parent's job to stop the run.

A worker that dies (killed by the out-of-memory killer, say) ends the run with
:class:`WorkerDied`; an exception in a task ends it with that exception (the
worker's traceback attached as its cause).
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import multiprocessing.connection as mp_connection
import os
import pickle
import signal
import sys
import threading
import time
import traceback

import numpy as np

__all__ = ["replica_seeds", "run_replicas", "run_tasks", "run_tasks_dask", "default_workers",
           "WorkerDied", "SKIP"]

# A claim hook's answer for a job that another process has finished meanwhile (run_tasks).
SKIP = "skip"
# Seconds between two looks at jobs that another process holds, and between progress messages
# of a worker.
_RETRY_SECONDS = 1.0
_PROGRESS_SECONDS = 0.2
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


class WorkerDied(RuntimeError):
    """A worker process ended without returning its job's result (killed by a signal)."""


class _RemoteTraceback(Exception):
    def __init__(self, text):
        self.text = text

    def __str__(self):
        return self.text


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def replica_seeds(seed: int, replicas: int) -> list[int]:
    """One 63-bit integer seed per replica, independent streams (SeedSequence.spawn)."""
    if replicas < 1:
        raise ValueError(f"replicas must be >= 1, got {replicas}")
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed}")
    children = np.random.SeedSequence(seed).spawn(replicas)
    return [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)) for c in children]


def _progress_bar(total, desc, quiet, unit="it"):
    from tqdm.auto import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: workers fork from a single-threaded parent

    # smoothing=0: the rate is the mean since the start (the kernels are compiled before the
    # bar starts, and the transients are counted), the steadiest ETA for one homogeneous run
    return tqdm(total=total, desc=desc, disable=quiet, file=sys.stderr, unit_scale=True,
                unit=unit, dynamic_ncols=True, mininterval=0.5, smoothing=0)


def _finish_bar(bar) -> None:
    """The estimated total is off by a few per cent: end the bar at what was done, 100 %."""
    if bar.total is not None and bar.n != bar.total:
        bar.total = bar.n
        bar.refresh()


def run_replicas(task, replicas: int, seed: int, *, workers: int | None = None,
                 total: float | None = None, desc: str = "", quiet: bool = False,
                 on_result=None, unit: str = "it") -> list:
    """Run ``replicas`` independent replicas of ``task``; results in replica order.

    ``total`` is the progress bar's total (units the task reports); ``on_result``
    is called in the parent as ``on_result(replica, result)`` as soon as a
    replica finishes, so an interrupted run keeps every finished replica.
    """
    seeds = replica_seeds(seed, replicas)
    results: list = [None] * replicas

    def collect(i, result):
        results[i] = result
        if on_result is not None:
            on_result(i, result)

    run_tasks([(task, i, s) for i, s in enumerate(seeds)], workers=workers, total=total,
              desc=desc, quiet=quiet, on_result=collect, unit=unit)
    return results


class _Jobs:
    """Which job runs next: in order, through the ``claim`` hook (see :func:`run_tasks`).

    A job another process holds is set aside and tried again once a second whenever
    nothing else is left to start."""

    def __init__(self, n, claim, units, bar, desc, quiet):
        self._order = list(range(n))
        self._held = []
        self._claim = claim
        self._units = units
        self._bar = bar
        self._desc = desc
        self._quiet = quiet
        self._next_retry = 0.0
        self._said_waiting = False
        self.releases = {}

    def __bool__(self):
        return bool(self._order or self._held)

    def next(self):
        """The next job to run here, or None (none left now, or only held ones)."""
        if not self._order and self._held and time.monotonic() >= self._next_retry:
            self._order, self._held = self._held, []
            self._next_retry = time.monotonic() + _RETRY_SECONDS
        while self._order:
            j = self._order.pop(0)
            if self._claim is None:
                return j
            got = self._claim(j)
            if got is SKIP:
                self._bar.update(self._units[j] if self._units else 0)
            elif got is None:
                self._held.append(j)
            else:
                self.releases[j] = got
                return j
        if self._held and not self._said_waiting and not self._quiet:
            self._said_waiting = True
            self._bar.write(f"{self._desc}: waiting for {len(self._held)} task(s) that another "
                            "process is running", file=sys.stderr)
        return None

    def release(self, j):
        release = self.releases.pop(j, None)
        if release is not None:
            release()

    def release_all(self):
        for j in list(self.releases):
            self.release(j)

    def wait(self):
        """Nothing to run here: sleep until the held jobs are worth another look."""
        time.sleep(max(0.0, min(_RETRY_SECONDS, self._next_retry - time.monotonic())))


def run_tasks(jobs, *, workers: int | None = None, total: float | None = None, desc: str = "",
              quiet: bool = False, on_result, units=None, claim=None, unit: str = "it") -> None:
    """Run independent ``jobs`` = [(task, replica, seed), ...] with one progress bar.

    The replicas of one point (:func:`run_replicas`) or of many (``hcs-tracer
    sweep``).  ``on_result(j, result)`` is called in the parent as soon as job
    ``j`` finishes (in completion order); results are not kept here, so a long
    sweep holds at most one result per worker in memory.  ``units``: the progress
    units each job reports, estimated (their sum is the bar's total, else ``total``);
    ``unit``: their name on the bar.

    ``claim(j)``, called in the parent just before job ``j`` would start, lets
    several processes share jobs: it returns a callable (the job is this
    process's; the callable is called once ``on_result`` has run or the job has
    failed), None (another process holds the job: it is tried again later) or
    :data:`SKIP` (another process has finished it).
    """
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    workers = min(workers, len(jobs))
    if not jobs:
        return
    if units is not None:
        total = float(sum(units))
    if workers == 1:
        bar = _progress_bar(total, desc, quiet, unit)
        order = _Jobs(len(jobs), claim, units, bar, desc, quiet)
        try:
            while order:
                j = order.next()
                if j is None:
                    order.wait()
                    continue
                task, replica, seed = jobs[j]
                on_result(j, task(replica, seed, bar.update))
                order.release(j)
            _finish_bar(bar)
        finally:
            order.release_all()
            bar.close()
        return
    pool = _Workers(jobs, workers)  # forked before the bar's thread exists
    bar = _progress_bar(total, desc, quiet, unit)
    order = _Jobs(len(jobs), claim, units, bar, desc, quiet)
    try:
        while order or pool.busy:
            while pool.idle:
                j = order.next()
                if j is None:
                    break
                pool.start(j)
            if not pool.busy:
                order.wait()
                continue
            for kind, j, payload in pool.messages(timeout=0.5):
                if kind == "progress":
                    bar.update(payload)
                else:
                    on_result(j, payload)
                    order.release(j)
        _finish_bar(bar)
    finally:
        pool.close()  # the workers are gone before anything else is cleaned up
        order.release_all()
        bar.close()


class _Workers:
    """Forked worker processes, one pipe each, one job at a time."""

    def __init__(self, jobs, n):
        ctx = mp.get_context("fork")
        parent = os.getpid()
        self._procs, self._conns = [], []
        self.idle = []
        self.busy = {}          # connection -> job
        try:
            for _ in range(n):
                here, there = ctx.Pipe(duplex=True)
                proc = ctx.Process(target=_work, args=(jobs, there, parent), daemon=True)
                proc.start()
                there.close()   # only the worker holds its end: its death is EOF here
                self._procs.append(proc)
                self._conns.append(here)
                self.idle.append(here)
        except BaseException:
            self.close()
            raise

    def start(self, j):
        conn = self.idle.pop()
        self.busy[conn] = j
        try:
            conn.send(j)
        except OSError:  # it died while idle
            raise self._died(conn) from None

    def messages(self, timeout):
        """(kind, job, payload) received within ``timeout``: kind "progress" or "done"."""
        out = []
        for conn in mp_connection.wait(list(self.busy), timeout=timeout):
            j = self.busy[conn]
            try:
                kind, payload = conn.recv()
            except (EOFError, OSError):
                raise self._died(conn) from None
            if kind == "error":
                exc, text = payload
                exc.__cause__ = _RemoteTraceback(text)
                raise exc
            out.append((kind, j, payload))
            if kind == "done":
                del self.busy[conn]
                self.idle.append(conn)
        return out

    def _died(self, conn):
        proc = self._procs[self._conns.index(conn)]
        proc.join(timeout=1.0)
        code = proc.exitcode
        how = (f"was killed by signal {-code} ({signal.Signals(-code).name}"
               + (", e.g. by the out-of-memory killer: lower the memory per replica or "
                  "--workers" if -code == signal.SIGKILL else "") + ")"
               if code is not None and code < 0 else f"exited with status {code}")
        return WorkerDied(f"a worker process {how}")

    def close(self):
        """Stop every worker (at once if it is still running a job) and reap it."""
        for proc, conn in zip(self._procs, self._conns):
            if proc.is_alive() and conn not in self.busy:
                try:
                    conn.send(None)
                except OSError:
                    pass
        for proc, conn in zip(self._procs, self._conns):
            if conn in self.busy:
                proc.terminate()
        deadline = time.monotonic() + 2.0
        for proc in self._procs:
            proc.join(timeout=max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join()
        for conn in self._conns:
            conn.close()
        self.busy.clear()
        self.idle.clear()


def _die_with_parent(parent: int) -> None:
    """End this process (SIGKILL) when the process ``parent`` ends, by any signal."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog remains
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)

    def watchdog():
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watchdog, name="parent-watchdog", daemon=True).start()


class _PipeProgress:
    """A worker's ``progress(n)``: counts, sent to the parent at most every 0.2 s."""

    def __init__(self, conn):
        self._conn = conn
        self._pending = 0
        self._last = time.monotonic()

    def __call__(self, n) -> None:
        self._pending += int(n)
        now = time.monotonic()
        if now - self._last >= _PROGRESS_SECONDS:
            self.flush()
            self._last = now

    def flush(self) -> None:
        if self._pending:
            self._conn.send(("progress", self._pending))
            self._pending = 0


def _work(jobs, conn, parent):
    """A worker: run the jobs the parent sends (their index in ``jobs``) until it sends None."""
    _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):  # not the parent's handlers: just end
        signal.signal(sig, signal.SIG_DFL)
    progress = _PipeProgress(conn)
    while True:
        try:
            j = conn.recv()
        except EOFError:
            return
        if j is None:
            return
        task, replica, seed = jobs[j]
        try:
            result = task(replica, seed, progress)
            progress.flush()
            message = pickle.dumps(("done", result), protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException as exc:  # sent to the parent, which raises it
            progress.flush()
            conn.send(("error", (_portable(exc), traceback.format_exc())))
            return
        conn.send_bytes(message)


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling, else a RuntimeError that says what it was."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def _no_progress(n: int) -> None:
    """Progress callback of a task on a remote worker: the client counts finished tasks."""


def run_tasks_dask(client, jobs, *, desc: str = "", quiet: bool = False, on_result,
                   claim=None) -> None:
    """:func:`run_tasks` on a Dask cluster (``client``: a ``distributed.Client``).

    Each job is one Dask task; ``on_result(j, result)`` runs on the client as
    tasks complete (so results are written where the store is).  The bar
    counts finished tasks, since remote workers cannot advance it.  ``claim``:
    as for :func:`run_tasks`; at most twice as many jobs as the cluster has
    threads are claimed and submitted at a time.
    """
    from distributed import wait as dask_wait

    if not jobs:
        return
    window = max(1, 2 * sum(client.nthreads().values()))
    bar = _progress_bar(len(jobs), desc, quiet)
    order = _Jobs(len(jobs), claim, [1] * len(jobs), bar, desc, quiet)
    futures = {}
    try:
        while order or futures:
            while len(futures) < window:
                j = order.next()
                if j is None:
                    break
                task, replica, seed = jobs[j]
                futures[client.submit(task, replica, seed, _no_progress, pure=False)] = j
            if not futures:
                order.wait()
                continue
            try:
                dask_wait(list(futures), timeout=_RETRY_SECONDS, return_when="FIRST_COMPLETED")
            except TimeoutError:  # none finished: look at the held jobs again
                pass
            for fut in [f for f in futures if f.done()]:
                j = futures.pop(fut)
                result = fut.result()
                fut.release()  # the cluster need not keep a result the client has written
                on_result(j, result)
                order.release(j)
                bar.update(1)
        _finish_bar(bar)
    finally:
        for fut in futures:  # interrupted: do not leave the cluster computing for nobody
            fut.cancel()
        order.release_all()
        bar.close()
