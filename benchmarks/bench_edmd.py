"""EDMD throughput: collisions and events per second per core, and the cell-size scan.

    .venv/bin/python benchmarks/bench_edmd.py            # N = 32000, alpha = 0.9, n = 0.01 and 0.05
    .venv/bin/python benchmarks/bench_edmd.py --quick    # fewer collisions, smaller scan

Each measurement: one replica in this process (one core), initial transient of
1 collision per particle (not timed; includes Numba compilation on a cold
cache), then ``--collisions`` collisions timed with perf_counter (wall) and
process_time (CPU; what to compare on a shared machine).  Prints a
table and appends one JSON record to benchmarks/results/edmd.json with the
date, command, machine and load average (the machine may be shared: say so).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from edmd import EDMDParameters, EDMDSimulation
from edmd import _kernels as K

RESULTS = Path(__file__).resolve().parent / "results" / "edmd.json"


def measure(n, particles, alpha, collisions, cell_size=None, seed=1):
    p = EDMDParameters(alpha=alpha, alpha0=alpha, particles=particles, density=n,
                       tracer_collisions=1, cell_size=cell_size)
    sim = EDMDSimulation(p, seed)
    sim.advance(collisions=particles // 2)
    st = sim.state
    c0, e0 = sim.collisions, sim.events
    x0 = int(st.counters[K.C_CROSS])
    t0, cpu0 = time.perf_counter(), time.process_time()
    sim.advance(collisions=c0 + collisions)
    dt = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    dc, de = sim.collisions - c0, sim.events - e0
    return {"density": n, "particles": particles, "alpha": alpha, "cell_size": st.w,
            "cells_per_side": st.m, "occupancy": particles / st.m ** 3,
            "collisions": dc, "seconds": dt, "collisions_per_second": dc / dt,
            # CPU time of this process: less sensitive to the other jobs on a shared machine
            "cpu_seconds": cpu, "collisions_per_cpu_second": dc / cpu,
            "events_per_second": de / dt, "events_per_cpu_second": de / cpu,
            "ns_per_event_cpu": 1e9 * cpu / de, "events_per_collision": de / dc,
            "crossings_per_collision": (int(st.counters[K.C_CROSS]) - x0) / dc,
            "state_bytes": _state_bytes(st)}


def _state_bytes(st):
    """Bytes of the state arrays, views of memory already counted (``TE`` in ``IE``) once."""
    seen, total = [], 0
    for f in vars(st):
        a = getattr(st, f)
        if not hasattr(a, "nbytes"):
            continue
        if any(np.shares_memory(a, b) for b in seen):
            continue
        seen.append(a)
        total += a.nbytes
    return int(total)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=32000)
    ap.add_argument("--alpha", type=float, default=0.9)
    ap.add_argument("--collisions", type=int, default=300_000)
    ap.add_argument("--densities", type=float, nargs="+", default=[0.01, 0.05])
    ap.add_argument("--occupancies", type=float, nargs="+", default=[0.1, 0.25, 0.5, 1.0, 2.0],
                    help="cell-size scan: mean particles per cell")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-save", action="store_true")
    a = ap.parse_args(argv)
    if a.quick:
        a.collisions = 60_000
        a.occupancies = [0.25, 1.0]
    load0 = os.getloadavg()
    rows = []
    print(f"EDMD benchmark: N={a.particles} alpha={a.alpha}, load average {load0}")
    print(f"{'n':>6} {'cell':>6} {'occ':>6} {'coll/s':>10} {'events/s':>10} {'ev/coll':>8} "
          f"{'cross/coll':>10} {'coll/cpu-s':>10} {'ns/ev-cpu':>9}")
    # untimed warm-up: the first simulation of a process measured ~1.5x slower in A/B runs
    measure(a.densities[0], min(a.particles, 4000), a.alpha, 20_000)
    for n in a.densities:
        scan = []
        for occ in a.occupancies:
            w = max(1.0, (occ / n) ** (1.0 / 3.0))
            r = measure(n, a.particles, a.alpha, a.collisions // 2, cell_size=w)
            r["kind"] = "scan"
            scan.append(r)
        r = measure(n, a.particles, a.alpha, a.collisions)
        r["kind"] = "default"
        for x in scan + [r]:
            print(f"{x['density']:>6g} {x['cell_size']:>6.2f} {x['occupancy']:>6.2f} "
                  f"{x['collisions_per_second']:>10.0f} {x['events_per_second']:>10.0f} "
                  f"{x['events_per_collision']:>8.1f} {x['crossings_per_collision']:>10.1f} "
                  f"{x['collisions_per_cpu_second']:>10.0f} {x['ns_per_event_cpu']:>9.0f}"
                  f"{'   <- default rule' if x['kind'] == 'default' else ''}")
        rows += scan + [r]
    load1 = os.getloadavg()
    record = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
              "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
              "load_average_before": load0, "load_average_after": load1,
              "note": "one core per measurement; the machine may be shared (see load average)",
              "results": rows}
    if not a.no_save:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        old = json.loads(RESULTS.read_text()) if RESULTS.exists() else []
        old.append(record)
        RESULTS.write_text(json.dumps(old, indent=1))
        print(f"appended to {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
