"""DSMC throughput: gas and tracer collisions per second per core, and time to SE(c2/c1) <= 5e-4.

    .venv/bin/python benchmarks/bench_dsmc.py            # ~2-4 min
    .venv/bin/python benchmarks/bench_dsmc.py --quick    # ~30 s

Figures (single process = one core unless stated):
  gas_collisions_per_s      the gas alone (no tracers), N_gas = default
  tracer_kernel_per_s       tracer collisions/s of the kernel alone, events written, with the
                            gas stream switched off (the gas is then frozen: this is the
                            tracers' own cost, N_tr = default)
  analysis_ns_per_event     the analysis accumulator alone, on recorded DSMC events
  tracer_with_analysis_per_s  as tracer_kernel_per_s with every event fed to the accumulator
                            (K = 26 and the default K = 192)
  replica_collisions_per_s  gas + tracer collisions/s of a full replica (everything), and the
                            extra gas work of the count quota (gas collisions per counted
                            tracer collision against the stationary ratio N nu / (2 N_tr nu0))
  time_to_se                wall seconds of `hcs_tracer.points.dsmc_point` (all cores) to reach SE(c2/c1) <= 5e-4
                            at alpha = alpha0 = 0.8, m0 = m, sigma0 = sigma, 10 replicas
  dimension_pair            hard disks against hard spheres, paired in this process: the gas alone,
                            the tracer kernel alone and a full replica, d = 3 and d = 2 alternately
                            (``--dimension 2``: only this; ``--rounds`` pairs), with the median of
                            the per-round ratios d = 2 / d = 3
Appends one record to benchmarks/results/dsmc.json.  CPU time (process_time) is used for
per-core rates, so other load on the machine inflates them less than wall time would.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def gas_rate(n_gas, seconds, dimension=3):
    from dsmc import DSMCParameters, DSMCSimulation

    p = DSMCParameters(alpha=0.8, alpha0=0.8, gas_particles=n_gas, tracers=1, dimension=dimension)
    sim = DSMCSimulation(p, 1, buffer_events=16)
    sim.advance(gas_collisions=10 * n_gas, gas_only=True)
    n0, t0 = sim.gas_collisions, time.process_time()
    while time.process_time() - t0 < seconds:
        sim.advance(gas_collisions=sim.gas_collisions + 2_000_000, gas_only=True)
    return (sim.gas_collisions - n0) / (time.process_time() - t0)


def _tracers_only(n_tr, chunk, dimension=3):
    """A stationary DSMCSimulation with the gas stream switched off: only tracer candidates."""
    from dsmc import DSMCParameters, DSMCSimulation
    from dsmc import _kernels as K

    p = DSMCParameters(alpha=0.8, alpha0=0.8, tracers=n_tr, dimension=dimension)
    sim = DSMCSimulation(p, 2, buffer_events=chunk)
    sim.advance(gas_collisions=10 * p.gas_particles)
    sim.state.params[K.P_GAS_RATE] = 0.0
    sim.advance(tracer_collisions=sim.tracer_collisions + chunk)
    return p, sim


def _next_chunk(sim, chunk, on_events):
    return sim.advance(tracer_collisions=sim.tracer_collisions + chunk, on_events=on_events)


def tracer_kernel_rate(n_tr, seconds, chunk=1 << 15, dimension=3):
    """Tracer collisions/s of the kernel with events written; a few chunks kept for the analysis."""
    p, sim = _tracers_only(n_tr, chunk, dimension)
    events = []

    def keep(ev):
        if len(events) < 8:
            events.append(type(ev)(*(a.copy() for a in (ev.tracer, ev.time, ev.position,
                                                          ev.v_pre, ev.v_post))))

    n, t0 = 0, time.process_time()
    while time.process_time() - t0 < seconds:
        n += _next_chunk(sim, chunk, keep)
    return n / (time.process_time() - t0), events, p


def analysis_cost(events, p, max_lag):
    from analysis import TracerAccumulator

    acc = TracerAccumulator(p.tracers, max_lag=max_lag, msd_max_collisions=2 * max_lag)
    acc.accumulate(events[0])
    t0 = time.process_time()
    n = 0
    for ev in events[1:]:
        acc.accumulate(ev)
        n += len(ev)
    return (time.process_time() - t0) / n * 1e9


def tracer_with_analysis_rate(n_tr, seconds, max_lag, chunk=1 << 15):
    """Kernel + accumulator, one process: tracer collisions per CPU second."""
    from analysis import TracerAccumulator

    p, sim = _tracers_only(n_tr, chunk)
    acc = TracerAccumulator(n_tr, max_lag=max_lag, msd_max_collisions=max(256, 2 * max_lag))
    _next_chunk(sim, chunk, acc.accumulate)
    n, t0 = 0, time.process_time()
    while time.process_time() - t0 < seconds:
        n += _next_chunk(sim, chunk, acc.accumulate)
    return n / (time.process_time() - t0)


def replica_rate(collisions, dimension=3):
    """A full replica at the defaults (alpha = 0.8): everything, per CPU second."""
    from dsmc import DSMCParameters, simulate

    p = DSMCParameters(alpha=0.8, alpha0=0.8, dimension=dimension)
    t0 = time.process_time()
    acc, s = simulate(p, 3, collisions)
    cpu = time.process_time() - t0
    gas = s["gas_collisions"] + s["equilibration_gas_collisions"]
    tr = s["counted_tracer_collisions"] + s["equilibration_tracer_collisions"]
    stationary = p.gas_particles / (2 * p.tracers * s["collision_frequency_ratio"])
    return {"replica_collisions_per_s": (gas + tr) / cpu,
            "replica_counted_tracer_collisions_per_s": s["counted_tracer_collisions"] / cpu,
            "replica_gas_collisions": gas, "replica_tracer_collisions": tr, "replica_cpu_s": cpu,
            "replica_collisions_per_tracer": s["collisions_per_tracer"],
            "quota_extra_gas_fraction":
                s["gas_collisions"] / s["counted_tracer_collisions"] / stationary - 1.0,
            "accumulator_bytes": acc.memory_bytes}


def time_to_se(target, quick):
    """Wall time of the first dsmc_point whose jackknife SE(c2/c1) <= target.

    Budgets grow by (SE/target)^2 x 1.2 from a first guess; the SE from 10
    replicas scatters by ~25%, so one pilot's extrapolation is not trusted.
    """
    from hcs_tracer.points import dsmc_point

    budget = 2_000_000 if quick else 8_000_000
    tries = []
    for attempt in range(4):
        t = time.perf_counter()
        out = dsmc_point(0.8, 0.8, tracer_collisions=budget, replicas=10, seed=11 + attempt,
                        quiet=True)
        w = time.perf_counter() - t
        se = out["ratios_se"][0]
        tries.append({"tracer_collisions": budget, "se": se, "wall_s": w,
                      "c2_c1": out["ratios"][0]})
        if se <= target or quick:
            break
        budget = int(budget * (se / target) ** 2 * 1.2)
    rec = {"tries": tries, "target": target}
    last = tries[-1]
    if last["se"] <= target:
        rec["time_to_se_s"] = last["wall_s"]
        rec["achieved_se"] = last["se"]
        rec["collisions_for_target"] = last["tracer_collisions"]
    else:
        rec["time_to_se_estimated_s"] = last["wall_s"] * (last["se"] / target) ** 2
    return rec


def dimension_pair(n_gas, n_tr, seconds, rounds, replica_collisions):
    """Disks against spheres, alternately in this process (the same load for both): CPU-time
    rates of the gas alone, the tracer kernel alone and a full replica (all collisions), each
    round d = 3 then d = 2; the median of the rates and of the per-round ratios d2/d3."""
    import statistics

    cases = {"gas_collisions_per_s": lambda d: gas_rate(n_gas, seconds, d),
             "tracer_kernel_per_s": lambda d: tracer_kernel_rate(n_tr, seconds, dimension=d)[0],
             "replica_collisions_per_s":
                 lambda d: replica_rate(replica_collisions, d)["replica_collisions_per_s"]}
    rates = {name: {3: [], 2: []} for name in cases}
    for _ in range(rounds):
        for name, measure in cases.items():
            for d in (3, 2):
                rates[name][d].append(measure(d))
    out = {"rounds": rounds}
    for name, r in rates.items():
        ratios = [b / a for a, b in zip(r[3], r[2])]
        out[name] = {"d3": statistics.median(r[3]), "d2": statistics.median(r[2]),
                     "ratio_d2_d3": statistics.median(ratios), "ratios": ratios}
    return out


def memory_1e5_tracers():
    """Peak RSS of one replica with 10^5 tracers at the default K (192), in a child process."""
    import subprocess
    code = ("import resource\n"
            "from dsmc import DSMCParameters, simulate\n"
            "p = DSMCParameters(alpha=0.8, alpha0=0.8, tracers=100000)\n"
            "simulate(p, 1, p.min_tracer_collisions())\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    return int(r.stdout.strip().splitlines()[-1]) * 1024 if r.returncode == 0 else None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-memory", action="store_true", help="skip the 10^5-tracer memory run")
    ap.add_argument("--dimension", type=int, choices=(2,), default=None,
                    help="2: only the paired comparison of hard disks with hard spheres")
    ap.add_argument("--rounds", type=int, default=None,
                    help="rounds of the paired comparison (default 3; quick 1)")
    args = ap.parse_args(argv)
    from dsmc import DSMCParameters

    n_gas = DSMCParameters(alpha=1, alpha0=1).gas_particles
    n_tr = DSMCParameters(alpha=1, alpha0=1).tracers
    secs = 2.0 if args.quick else 6.0
    load0 = os.getloadavg()
    rec = {"date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
           "command": "python benchmarks/bench_dsmc.py" + " ".join([""] + (argv or sys.argv[1:])),
           "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
           "load_average_start": load0, "gas_particles": n_gas}
    if args.dimension is not None:
        return save(pair_only(rec, n_gas, n_tr, args))
    g = gas_rate(n_gas, secs)
    rec["gas_collisions_per_s"] = g
    print(f"gas alone, N_gas={n_gas}: {g / 1e6:.2f} M collisions/s per core", flush=True)
    rec["tracers"] = n_tr
    tk, events, p = tracer_kernel_rate(n_tr, secs)
    rec["tracer_kernel_per_s"] = tk
    print(f"tracer kernel (events written, gas stream off), N_tr={n_tr}: {tk / 1e6:.2f} M/s",
          flush=True)
    for K in (26, 192):
        ns = analysis_cost(events, p, K)
        rec[f"analysis_ns_per_event_K{K}"] = ns
        print(f"analysis alone, K={K}: {ns:.0f} ns per event", flush=True)
        ta = tracer_with_analysis_rate(n_tr, secs, K)
        rec[f"tracer_with_analysis_per_s_K{K}"] = ta
        print(f"tracer kernel + analysis, K={K}: {ta / 1e6:.2f} M tracer collisions/s", flush=True)
    rr = replica_rate(2_000_000 if args.quick else 6_000_000)
    rec.update(rr)
    print(f"full replica (alpha=0.8, defaults, {rr['replica_collisions_per_tracer']} collisions "
          f"per tracer): {rr['replica_collisions_per_s'] / 1e6:.2f} M collisions/s per core "
          f"(gas + tracer); the count quota costs {100 * rr['quota_extra_gas_fraction']:.0f} % "
          f"extra gas collisions", flush=True)
    ts = time_to_se(5e-4, args.quick)
    rec["time_to_se"] = ts
    print("time to SE(c2/c1) <= 5e-4 at alpha=0.8 (10 replicas, all cores): "
          + (f"{ts['time_to_se_s']:.0f} s (achieved SE {ts['achieved_se']:.2e}, "
             f"{ts['collisions_for_target']:,} tracer collisions)" if "time_to_se_s" in ts else
             f"~{ts['time_to_se_estimated_s']:.0f} s estimated from a pilot"), flush=True)
    if not args.no_memory and not args.quick:
        rss = memory_1e5_tracers()
        rec["peak_rss_bytes_1e5_tracers_K192"] = rss
        print(f"peak RSS, one replica with 10^5 tracers at K=192: "
              f"{'failed' if rss is None else f'{rss / 2**30:.2f} GiB'}", flush=True)
    pair_only(rec, n_gas, n_tr, args)
    return save(rec)


def pair_only(rec, n_gas, n_tr, args):
    """The dimension_pair figures into ``rec`` (printed as they come)."""
    rounds = args.rounds or (1 if args.quick else 3)
    pair = dimension_pair(n_gas, n_tr, 1.0 if args.quick else 3.0, rounds,
                          2_000_000 if args.quick else 6_000_000)
    rec["dimension_pair"] = pair
    for name, r in pair.items():
        if name != "rounds":
            print(f"disks vs spheres, {name}: d=3 {r['d3'] / 1e6:.2f} M, d=2 {r['d2'] / 1e6:.2f} M "
                  f"per CPU second, ratio d2/d3 {r['ratio_d2_d3']:.3f} (median of {rounds} "
                  "paired rounds)", flush=True)
    return rec


def save(rec) -> int:
    rec["load_average_end"] = os.getloadavg()
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "dsmc.json")
    history = []
    if os.path.exists(path):
        try:
            with open(path) as f:
                history = json.load(f)
        except (OSError, ValueError):
            history = []
    history.append(rec)
    with open(path, "w") as f:
        json.dump(history, f, indent=1)
    print(f"appended to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
