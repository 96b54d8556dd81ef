"""Throughput of the analysis accumulator: events per second through accumulate().

    .venv/bin/python benchmarks/bench_analysis.py            # K=64, 1e4 tracers, 1e7 events
    .venv/bin/python benchmarks/bench_analysis.py --quick    # smaller, for a smoke run
    .venv/bin/python benchmarks/bench_analysis.py --repeat 3 # keep the fastest of 3 runs a case
    .venv/bin/python benchmarks/bench_analysis.py --tracers 200 2000 10000   # rate vs state size

Synthetic events: every row picks a tracer at random (as a simulator's
collisions do), Gaussian free paths, exponential free times, random velocities.
One chunk is generated and fed repeatedly (times shifted so that every tracer's
rows stay in time order), so generation does not enter the timing.  Rates are
given per wall second and per CPU second of this process (time.process_time):
the machine is shared, and the CPU-time rate is the steadier figure.
Also measured: the whole-chunk check alone (check_ns_per_event) and the
super-block sums alone on a buffer in L1 (superblock_ns_per_event, the cost per
event of the pair and window sums without cache misses).
Appends the figures to benchmarks/results/analysis.json.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import sys
import time
from pathlib import Path

import numba
import numpy as np

from analysis import CollisionEvents, TracerAccumulator
from analysis import _kernels_checks, _kernels_pairs

RESULTS = Path(__file__).resolve().parent / "results" / "analysis.json"


def synthetic_chunk(rng, n_tracers, n_events):
    tracer = rng.integers(0, n_tracers, n_events)
    order = np.argsort(tracer, kind="stable")
    starts = np.searchsorted(tracer[order], np.arange(n_tracers))

    def per_tracer_cumsum(inc):
        s = np.empty_like(inc)
        cs = np.cumsum(inc[order], axis=0)
        first = np.repeat(starts, np.diff(np.append(starts, n_events)))
        base = np.where(first > 0, cs[np.maximum(first - 1, 0)].T, 0).T if inc.ndim > 1 else \
            np.where(first > 0, cs[np.maximum(first - 1, 0)], 0)
        s[order] = cs - base
        return s

    time_ = per_tracer_cumsum(rng.exponential(1.0, n_events))
    pos = per_tracer_cumsum(rng.normal(size=(n_events, 3)))
    return CollisionEvents(tracer, time_, pos, rng.normal(size=(n_events, 3)),
                           rng.normal(size=(n_events, 3))), float(time_.max()) + 1.0


def superblock_cost(max_lag, grid, capacity, reps=2000):
    """CPU ns per event of the super-block sums alone (buffer in L1), min of 3."""
    B = _kernels_pairs.SUPERBLOCK
    ring = np.random.default_rng(0).normal(size=(1, capacity, 3)).cumsum(axis=1)
    lag = np.zeros(max_lag)
    win = np.zeros(grid.size)
    scratch = _kernels_pairs.new_scratch(capacity, max_lag)
    _superblock_loop(ring, 10 * B, grid, lag, win, scratch, 1)
    best = np.inf
    for _ in range(3):
        c0 = time.process_time()
        _superblock_loop(ring, 10 * B, grid, lag, win, scratch, reps)
        best = min(best, time.process_time() - c0)
    return 1e9 * best / (reps * B)


@numba.njit
def _superblock_loop(ring, s0, grid, lag, win, scratch, reps):
    PX, PY, PZ, RX, RY, RZ, acc = scratch
    for _ in range(reps):
        _kernels_pairs.superblock_sums(ring, 0, s0, _kernels_pairs.SUPERBLOCK, grid, lag, win,
                                       PX, PY, PZ, RX, RY, RZ, acc)


def run(n_tracers, max_lag, msd_max, n_events, chunk, seed=1):
    rng = np.random.default_rng(seed)
    ev, span = synthetic_chunk(rng, n_tracers, chunk)
    acc = TracerAccumulator(n_tracers, max_lag=max_lag, msd_max_collisions=msd_max)
    acc.accumulate(ev.head(min(1000, chunk)))  # compile / load the kernels
    acc.reset()
    rounds = max(1, n_events // chunk)
    shifted = [CollisionEvents(ev.tracer, ev.time + r * span, ev.position, ev.v_pre, ev.v_post)
               for r in range(rounds)]
    t0 = time.perf_counter()
    c0 = time.process_time()
    for e in shifted:
        acc.accumulate(e)
    elapsed = time.perf_counter() - t0
    cpu = time.process_time() - c0
    # where the time goes: the whole-chunk check (check_rows, on one chunk) and the
    # super-block pair and window sums (superblock_sums on a buffer in L1, once per event)
    e = shifted[0].as_contiguous()
    latest = np.full(n_tracers, -np.inf)
    c1 = time.process_time()
    _kernels_checks.check_rows(e.tracer, e.time, e.position, e.v_pre, e.v_post, latest)
    check_ns = 1e9 * (time.process_time() - c1) / chunk
    superblock_ns = superblock_cost(max_lag, acc.msd_grid, acc._ring.shape[1])
    total = rounds * chunk
    return dict(n_tracers=n_tracers, max_lag=max_lag, msd_max_collisions=msd_max,
                msd_grid_points=int(acc.msd_grid.size), events=total, chunk=chunk,
                seconds=round(elapsed, 4), cpu_seconds=round(cpu, 4),
                events_per_second=round(total / elapsed),
                events_per_cpu_second=round(total / cpu),
                check_ns_per_event=round(check_ns, 1),
                superblock_ns_per_event=round(superblock_ns, 1),
                memory_bytes=acc.memory_bytes,
                memory_bytes_per_tracer=round(acc.memory_bytes / n_tracers))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sizes (smoke run)")
    p.add_argument("--no-save", action="store_true", help="do not append to results/analysis.json")
    p.add_argument("--repeat", type=int, default=1,
                   help="run every case this many times, in rounds over the cases, and keep "
                        "the fastest (shared machine)")
    p.add_argument("--tracers", type=int, nargs="+", metavar="N",
                   help="instead of the standard cases: the target case (K = 64, N_max = 64, "
                        "chunks of 1e5) at each of these tracer counts, to see where the state "
                        "leaves the caches")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error("--repeat must be >= 1")
    if args.tracers and min(args.tracers) < 1:
        p.error("--tracers must be >= 1")
    n = 10**6 if args.quick else 10**7
    cases = [
        # >= 1000 rows per tracer (--quick: 100): ~8 super-blocks each, as at 10^4 tracers
        dict(n_tracers=t, max_lag=64, msd_max=64, chunk=10**5,
             n_events=max(n, (100 if args.quick else 1000) * t))
        for t in args.tracers
    ] if args.tracers else [
        # the project's target case (>= 20 M events/CPU-s): K = 64, 1e4 tracers, ~1e7 events
        dict(n_tracers=10**4, max_lag=64, msd_max=64, n_events=n, chunk=10**6),
        dict(n_tracers=10**4, max_lag=64, msd_max=64, n_events=n, chunk=10**5),
        dict(n_tracers=10**4, max_lag=64, msd_max=256, n_events=n, chunk=10**6),
        # package defaults at the paper's scale; 3 n events, so that every tracer completes
        # super-blocks of 128 collisions (with n = 1e7, 100 per tracer would complete none)
        dict(n_tracers=10**5, max_lag=192, msd_max=256, n_events=3 * n, chunk=10**6),
        # ... in DSMC's chunks (1 << 15 events: a third of a row per tracer)
        dict(n_tracers=10**5, max_lag=192, msd_max=256, n_events=3 * n, chunk=1 << 15),
    ]
    load = os.getloadavg()
    rows = []
    # repeats in rounds over all cases, not back to back: a slow minute of the host then costs
    # each case one run, not all the runs of one case
    all_runs = [[] for _ in cases]
    for r in range(args.repeat):
        for runs, case in zip(all_runs, cases):
            runs.append(run(**case))
            print(f"  round {r + 1}/{args.repeat}: {case['n_tracers']} tracers, K = "
                  f"{case['max_lag']}, chunk {case['chunk']}: "
                  f"{runs[-1]['events_per_cpu_second'] / 1e6:.2f} M events/CPU-s",
                  file=sys.stderr, flush=True)
    for runs in all_runs:
        r = max(runs, key=lambda x: x["events_per_cpu_second"])
        r["repeats"] = args.repeat
        r["events_per_cpu_second_all"] = [x["events_per_cpu_second"] for x in runs]
        rows.append(r)
        print(f"tracers={r['n_tracers']:>7} K={r['max_lag']:>4} N_max={r['msd_max_collisions']:>4} "
              f"chunk={r['chunk']:>8}: {r['events_per_second'] / 1e6:7.2f} M events/s wall, "
              f"{r['events_per_cpu_second'] / 1e6:7.2f} M events/CPU-s "
              f"(check {r['check_ns_per_event']:.1f} ns, super-blocks {r['superblock_ns_per_event']:.1f} ns"
              f" per event), "
              f"state {r['memory_bytes'] / 2**20:8.1f} MiB "
              f"({r['memory_bytes_per_tracer']} B/tracer)", flush=True)
    record = dict(date=dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                  command=" ".join([Path(sys.executable).name, *sys.argv]),
                  machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} cpus",
                  load_average_before=[round(x, 2) for x in load],
                  load_average_after=[round(x, 2) for x in os.getloadavg()],
                  note="one core; machine shared with other jobs (see load averages)",
                  results=rows)
    if not args.no_save:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        history = json.loads(RESULTS.read_text()) if RESULTS.exists() else []
        history.append(record)
        RESULTS.write_text(json.dumps(history, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
