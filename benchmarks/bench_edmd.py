"""EDMD throughput: collisions and events per second per core, the cell-size scan, and the
test-particle scan.

    .venv/bin/python benchmarks/bench_edmd.py            # N = 32000, alpha = 0.9, n = 0.01 and 0.05
    .venv/bin/python benchmarks/bench_edmd.py --quick    # fewer collisions, smaller scan
    .venv/bin/python benchmarks/bench_edmd.py --tracer-scan 0.25 0.5 1 2 4   # test particles

Each measurement: one replica in this process (one core), initial transient of
1 collision per particle (not timed; includes Numba compilation on a cold
cache), then ``--collisions`` collisions timed with perf_counter (wall) and
process_time (CPU; what to compare on a shared machine).  Prints a
table and appends one JSON record to benchmarks/results/edmd.json with the
date, command, machine and load average (the machine may be shared: say so).
``--repeat R`` runs R rounds over all cell sizes and keeps the fastest run of each.

Per density, a cost model is fitted to the cell-size scan (``cost_model``: CPU time per
collision = b * events + c * pair candidates) and extrapolated to its best cell size; when
that is below the project's target it also prints the event cost b, or the candidate cost c,
the target would need.  It says where a rate comes from, and it is only as good as the scan
is steady.

``--tracer-scan X ...``: test-particle tracers at N_gas = 32000, n sigma^3 = 0.01,
alpha = alpha0 = 0.8, m0/m = 2 (sigma0 = sigma), X N_gas of them, against the same gas
without tracers, all in this process and measured in alternating rounds of ``--collisions``
gas collisions each (CPU time, paired: the host's speed drifts between minutes).  The
figure of merit is tracer collisions per CPU second over the gas-only run's collisions per
CPU second (target >= 0.5); with ``--accumulate`` the rows also go through a
TracerAccumulator (timed apart, and in the total).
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
from scipy.optimize import brentq

from analysis import TracerAccumulator
from edmd import EDMDParameters, EDMDSimulation, memory_estimate
from edmd import _layout as S

RESULTS = Path(__file__).resolve().parent / "results" / "edmd.json"


def measure(n, particles, alpha, collisions, cell_size=None, seed=1):
    p = EDMDParameters(alpha=alpha, alpha0=alpha, gas_particles=particles, density=n,
                       tracer_collisions=1, cell_size=cell_size)
    sim = EDMDSimulation(p, seed)
    sim.advance(collisions=particles // 2)
    st = sim.state
    c0, e0 = sim.collisions, sim.events
    x0 = int(st.counters[S.C_CROSS])
    f0 = int(st.counters[S.C_FULL_SCANS])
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
            "crossings_per_collision": (int(st.counters[S.C_CROSS]) - x0) / dc,
            # 27-cell scans: the collision's two, stale events, crossings with a forgotten best
            "full_scans_per_collision": (int(st.counters[S.C_FULL_SCANS]) - f0) / dc,
            "state_bytes": _state_bytes(st)}


# The project's throughput targets (collisions per CPU second, N = 32000, alpha = 0.9).
TARGETS = {0.01: 240_000, 0.05: 330_000}
TARGET_PARTICLES, TARGET_ALPHA = 32000, 0.9


def cost_model(rows, target=None):
    """Least-squares fit of the CPU time per collision over a cell-size scan at one density:

        ns per collision = b * E + c * P

    E = events per collision (measured), P = pair candidates walked per collision, from the
    measured scans: occupancy * (9 * crossings + 27 * full scans) (the expected members of
    the cells visited; a crossing walks the 9 cells of the new face, a collision two full
    27-cell neighbourhoods, and ~0.1-0.2 more full scans per collision replace a crossing's
    9 cells when its stored best has gone stale).  b is the cost of an event without its
    candidates (the collision's own work counts as one event: a free constant made the fit
    ill-posed on scans of a few cell sizes), c the cost of one candidate (its cache miss
    included).

    The model's best cell size follows from crossings ~ k / w (k fitted: crossings * w is
    geometric, 2 * 1.5 * mean free path) and P ~ n w^3 (9 k / w + 27 f).  Returns the
    fit, the predicted best rate, and, below ``target`` (collisions per CPU second), the event
    cost b the target would need at the fitted c and the candidate cost c it would need at the
    fitted b (None if the scan has fewer than 3 cell sizes).
    """
    if len(rows) < 3 or len({round(r["cell_size"], 6) for r in rows}) < 3:
        return None
    y = np.array([1e9 * r["cpu_seconds"] / r["collisions"] for r in rows])
    E = np.array([r["events_per_collision"] for r in rows])
    occ = np.array([r["occupancy"] for r in rows])
    X = np.array([r["crossings_per_collision"] for r in rows])
    F = np.array([r["full_scans_per_collision"] for r in rows])
    P = occ * (9.0 * X + 27.0 * F)
    A = np.column_stack([E, P])
    (b, c), *_ = np.linalg.lstsq(A, y, rcond=None)
    rms = float(np.sqrt(np.mean((A @ np.array([b, c]) - y) ** 2)))
    meaningful = bool(b > 0.0 and c >= 0.0)
    w_obs = np.array([r["cell_size"] for r in rows])
    n = rows[0]["density"]
    nw3 = occ / w_obs ** 3                         # particles per volume (tracers included)
    k = float(np.mean(X * w_obs))
    other = float(np.mean(E - X))                  # collision, stale events, rescale share
    f = float(np.mean(F))
    L = rows[0]["cell_size"] * rows[0]["cells_per_side"]
    w = np.linspace(1.0, L / 3.0, 4000)

    def best(b_event, c_candidate):
        t = (b_event * (other + k / w) + c_candidate * float(np.mean(nw3)) * w ** 3
             * (9.0 * k / w + 27.0 * f))
        i = int(np.argmin(t))
        return float(w[i]), 1e9 / float(t[i])

    out = {"density": n, "event_ns": float(b), "candidate_ns": float(c),
           "rms_ns": rms, "crossings_times_w": k, "meaningful": meaningful,
           "best_cell_size": None, "best_rate": None, "target": target,
           "event_ns_for_target": None, "candidate_ns_for_target": None}
    if not meaningful:
        return out
    out["best_cell_size"], out["best_rate"] = best(b, c)
    if target is not None and out["best_rate"] < target:
        # the largest event cost (at the fitted candidate cost), and the largest candidate
        # cost (at the fitted event cost), with which the best cell size reaches the target
        if best(0.0, c)[1] > target:
            out["event_ns_for_target"] = brentq(lambda x: best(x, c)[1] - target, 0.0, b)
        if best(b, 0.0)[1] > target:
            out["candidate_ns_for_target"] = brentq(lambda x: best(b, x)[1] - target, 0.0, c)
    return out


def _state_bytes(st):
    """Bytes of the state arrays (``EDMDState.nbytes``)."""
    return st.nbytes


#: The test-particle target: N_gas, density, alpha = alpha0, m0/m and the ratio to reach.
TRACER_CASE = dict(gas_particles=32000, density=0.01, alpha=0.8, mass_ratio=2.0)
TRACER_TARGET = 0.5


def tracer_scan(fractions, collisions, rounds, accumulate, seed=1):
    """Rows of the test-particle scan: per fraction X, the median over ``rounds`` of tracer
    collisions per CPU second, and the gas-only run's collisions per CPU second beside it."""
    c = TRACER_CASE
    runs = []
    for x in [0.0] + list(fractions):
        p = EDMDParameters(alpha=c["alpha"], alpha0=c["alpha"], mass_ratio=c["mass_ratio"],
                           gas_particles=c["gas_particles"], density=c["density"],
                           tracers=int(round(x * c["gas_particles"])), tracer_model="test",
                           tracer_collisions=1)
        sim = EDMDSimulation(p, seed)
        sim.advance(gas_collisions=c["gas_particles"] // 2)
        acc = TracerAccumulator(p.tracers, max_lag=p.max_lag,
                                msd_max_collisions=p.msd_max_collisions) if (
            accumulate and p.tracers) else None
        runs.append({"x": x, "params": p, "sim": sim, "acc": acc, "rounds": []})
    for r in range(rounds + 1):   # round 0 is a warm-up; alternate the order of the runs
        for run in (runs if r % 2 == 0 else runs[::-1]):
            sim, acc = run["sim"], run["acc"]
            spent = [0.0]

            def consume(chunk, tphys, acc=acc, spent=spent):
                t = time.process_time()
                acc.accumulate(chunk)
                spent[0] += time.process_time() - t

            c0 = sim.state.counters.copy()
            t0 = time.process_time()
            sim.advance(gas_collisions=sim.gas_collisions + collisions,
                        on_events=consume if acc is not None else None)
            cpu = time.process_time() - t0
            d = sim.state.counters - c0
            if r > 0:
                run["rounds"].append((cpu, spent[0], int(d[S.C_COLL_GG]), int(d[S.C_COLL_TG]),
                                      int(d[S.C_EVENTS]), int(d[S.C_T_EVENTS]),
                                      int(d[S.C_T_CROSS]), int(d[S.C_T_RETESTS])))
    gas = np.array(runs[0]["rounds"], float)
    gas_rate = float(np.median(gas[:, 2] / gas[:, 0]))
    rows = [{"kind": "gas only", "tracers": 0, "gas_collisions_per_cpu_second": gas_rate,
             "rounds": rounds, "collisions_per_round": collisions}]
    for run in runs[1:]:
        a = np.array(run["rounds"], float)
        tot = a.sum(axis=0)
        rate = a[:, 3] / a[:, 0]
        loop_rate = a[:, 3] / (a[:, 0] - a[:, 1])
        rows.append({
            "kind": "test particles", "tracer_fraction": run["x"],
            "tracers": run["params"].tracers,
            "tracer_collisions_per_cpu_second": float(np.median(rate)),
            "ratio_to_gas_only": float(np.median(rate)) / gas_rate,
            "loop_tracer_collisions_per_cpu_second": float(np.median(loop_rate)),
            "accumulator_share": float(tot[1] / tot[0]),
            "gas_collisions_per_cpu_second": float(np.median(a[:, 2] / a[:, 0])),
            "tracer_collisions_per_gas_collision": float(tot[3] / tot[2]),
            "tracer_events_per_tracer_collision": float(tot[5] / tot[3]),
            "tracer_crossings_per_tracer_collision": float(tot[6] / tot[3]),
            "retests_per_gas_collision": float(tot[7] / tot[2]),
            "memory_estimate_bytes": memory_estimate(run["params"]),
            "state_bytes": run["sim"].state.nbytes})
    return rows


def print_tracer_scan(rows, accumulate):
    print(f"gas only (N_gas = {TRACER_CASE['gas_particles']}): "
          f"{rows[0]['gas_collisions_per_cpu_second'] / 1e3:.1f} k collisions/cpu-s")
    print(f"{'x':>5} {'tracers':>8} {'tr coll/cpu-s':>13} {'ratio':>6} {'loop only':>9} "
          f"{'acc share':>9} {'tr/gas coll':>11} {'ev/tr coll':>10} {'retest/gas':>10} "
          f"{'MiB':>6}")
    for r in rows[1:]:
        print(f"{r['tracer_fraction']:>5g} {r['tracers']:>8} "
              f"{r['tracer_collisions_per_cpu_second'] / 1e3:>11.1f} k "
              f"{r['ratio_to_gas_only']:>6.3f} {r['loop_tracer_collisions_per_cpu_second'] / 1e3:>7.1f} k "
              f"{r['accumulator_share'] if accumulate else float('nan'):>9.3f} "
              f"{r['tracer_collisions_per_gas_collision']:>11.2f} "
              f"{r['tracer_events_per_tracer_collision']:>10.2f} "
              f"{r['retests_per_gas_collision']:>10.1f} {r['memory_estimate_bytes'] / 2**20:>6.0f}")
    best = max(rows[1:], key=lambda r: r["ratio_to_gas_only"])
    print(f"best: {best['tracers']} test particles ({best['tracer_fraction']:g} N_gas), "
          f"ratio {best['ratio_to_gas_only']:.3f} (target >= {TRACER_TARGET})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=32000)
    ap.add_argument("--alpha", type=float, default=0.9)
    ap.add_argument("--collisions", type=int, default=300_000)
    ap.add_argument("--densities", type=float, nargs="+", default=[0.01, 0.05])
    ap.add_argument("--occupancies", type=float, nargs="+", default=[0.1, 0.25, 0.5, 1.0, 2.0],
                    help="cell-size scan: mean particles per cell")
    ap.add_argument("--repeat", type=int, default=1,
                    help="rounds over the scan; the fastest run of each cell size is kept")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-save", action="store_true")
    ap.add_argument("--tracer-scan", type=float, nargs="+", default=None, metavar="X",
                    help="the test-particle scan instead: X N_gas test particles per run")
    ap.add_argument("--accumulate", action="store_true",
                    help="tracer scan: feed the rows to a TracerAccumulator as simulate() does")
    a = ap.parse_args(argv)
    if a.repeat < 1:
        ap.error(f"--repeat must be >= 1; got {a.repeat}")
    if a.tracer_scan is not None:
        if any(not (x > 0) for x in a.tracer_scan):
            ap.error(f"--tracer-scan fractions must be > 0; got {a.tracer_scan}")
        load0 = os.getloadavg()
        print(f"EDMD test-particle scan: {TRACER_CASE}, load average {load0}")
        rows = tracer_scan(a.tracer_scan, a.collisions // 10, max(3, a.repeat), a.accumulate)
        print_tracer_scan(rows, a.accumulate)
        return _save(a, rows, [], load0)
    if a.quick:
        a.collisions = 60_000
        a.occupancies = [0.1, 0.25, 1.0]   # three cell sizes: the least the cost model fits
    load0 = os.getloadavg()
    rows, models = [], []
    print(f"EDMD benchmark: N={a.particles} alpha={a.alpha}, load average {load0}")
    print(f"{'n':>6} {'cell':>6} {'occ':>6} {'coll/s':>10} {'events/s':>10} {'ev/coll':>8} "
          f"{'cross/coll':>10} {'coll/cpu-s':>10} {'ns/ev-cpu':>9}")
    # untimed warm-up: the first simulation of a process measured ~1.5x slower in A/B runs
    measure(a.densities[0], min(a.particles, 4000), a.alpha, 20_000)
    for n in a.densities:
        configs = [("scan", max(1.0, (occ / n) ** (1.0 / 3.0)), a.collisions // 2)
                   for occ in a.occupancies] + [("default", None, a.collisions)]
        fastest = [None] * len(configs)
        # rounds over all cell sizes, the fastest of each kept: the host's speed drifts
        # from one minute to the next, and a cell-size scan must not follow the drift
        for _ in range(a.repeat):
            for c, (kind, w, ncoll) in enumerate(configs):
                r = measure(n, a.particles, a.alpha, ncoll, cell_size=w)
                r["kind"] = kind
                r["repeats"] = a.repeat
                if fastest[c] is None or (r["collisions_per_cpu_second"]
                                          > fastest[c]["collisions_per_cpu_second"]):
                    fastest[c] = r
        for x in fastest:
            print(f"{x['density']:>6g} {x['cell_size']:>6.2f} {x['occupancy']:>6.2f} "
                  f"{x['collisions_per_second']:>10.0f} {x['events_per_second']:>10.0f} "
                  f"{x['events_per_collision']:>8.1f} {x['crossings_per_collision']:>10.1f} "
                  f"{x['collisions_per_cpu_second']:>10.0f} {x['ns_per_event_cpu']:>9.0f}"
                  f"{'   <- default rule' if x['kind'] == 'default' else ''}")
        rows += fastest
        on_target = a.particles == TARGET_PARTICLES and a.alpha == TARGET_ALPHA
        model = cost_model(fastest, TARGETS.get(n) if on_target else None)
        if model is None:
            continue
        models.append(model)
        if not model["meaningful"]:
            print("  cost model: no meaningful fit (a negative cost: the host's speed changed "
                  "during the scan; raise --repeat)")
            continue
        line = (f"  cost model (CPU ns per collision, rms {model['rms_ns']:.0f}): "
                f"{model['event_ns']:.0f} per event + "
                f"{model['candidate_ns']:.1f} per pair candidate; best cell "
                f"{model['best_cell_size']:.2f} -> {model['best_rate'] / 1e3:.0f} k/cpu-s")
        if model["target"] and model["best_rate"] < model["target"]:
            need_b, need_c = model["event_ns_for_target"], model["candidate_ns_for_target"]
            line += (f"\n    the target {model['target'] / 1e3:.0f} k needs events of "
                     + (f"<= {need_b:.0f} ns" if need_b is not None else "(not even at 0 ns)")
                     + " or candidates of "
                     + (f"<= {need_c:.1f} ns" if need_c is not None else "(not even at 0 ns)"))
        print(line)
    return _save(a, rows, models, load0)


def _save(a, rows, models, load0):
    """Append the record of this run to results/edmd.json (unless --no-save)."""
    load1 = os.getloadavg()
    record = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
              "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
              "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
              "load_average_before": load0, "load_average_after": load1,
              "note": "one core per measurement; the machine may be shared (see load average)",
              "results": rows, "cost_models": models}
    if not a.no_save:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        old = json.loads(RESULTS.read_text()) if RESULTS.exists() else []
        old.append(record)
        RESULTS.write_text(json.dumps(old, indent=1))
        print(f"appended to {RESULTS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
