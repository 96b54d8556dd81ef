#!/usr/bin/env python
"""Table I of the paper by event-driven MD in the Boltzmann limit n -> 0, beside the DSMC.

Every row of Table I (the ratios c_{k+1}/c_k, k = 1..4, of the reduced collisional
series c_k = 2<r_1.r_k>/<r^2>, Eq. ell2redSer) is measured by EDMD with test-particle
tracers (the gas does not feel them: the tracer limit DSMC simulates) at two number
densities n_a < n_b and extrapolated linearly to n = 0 (:mod:`edmd.dilute_limit`: the
densities and the split of the collisions between them are the CPU-cheapest design the
measured ladder of ``benchmarks/speed_accuracy.py --edmd-ladder`` found).  Beside each
EDMD value: the project's own DSMC Table I (validation/results/table1.json, from
validation/table1.py), the perseverance Omega (`theory.perseverance`, Eq. Omegafinal) and
z = (EDMD - DSMC)/sqrt(SE_EDMD^2 + SE_DSMC^2) for the four ratios, the MSD per collision
sum_{k<=K} c_k (Eq. ele2pa; the same K as the DSMC row), the temperature ratio T0/T and
the mean persistence ratio <omega> (Eq. omegral).

The budget of a row.  Its per-collision standard deviations s = SE sqrt(N) of c2/c1 and
c3/c2 are read from the DSMC row (an independent simulation of the same tracer statistics),
and the row gets the "direct" collisions N = SAFETY max((s21/5e-4)^2, (s32/1e-3)^2), spread
over the two densities by :func:`edmd.dilute_limit.plan_collisions` so that
SE(c2/c1) <= 5e-4 and SE(c3/c2) <= 1e-3 after the extrapolation.  A row that misses a
target (the DSMC SE is itself a 10-replica estimate) gets another round at both densities
with the collisions its measured SE says it lacks (x 1.2), pooled with the first (at most
MAX_ROUNDS rounds in all).

It runs as one `hcs-tracer sweep` of listed points (validation/results/table1_edmd[_quick]/
stores/, not kept in git): a rerun computes only what is missing, so an interrupted run
loses nothing that finished.  CPU and wall seconds of the runs that computed records add up
in ``cost.json`` beside the store.

    .venv/bin/python validation/table1_edmd.py            # all 24 rows at the targets
    .venv/bin/python validation/table1_edmd.py --quick    # the 4 complete rows, ~1/25 budget

Writes validation/results/table1_edmd[_quick].{md,csv,json}.  Exit status 1 if some
|z| > 4 or a value is not finite, 2 for invalid options or a store of another run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
DSMC_TABLE = os.path.join(RESULTS, "table1.json")

TARGETS = (5e-4, 1e-3)        # SE(c2/c1), SE(c3/c2) after the extrapolation
SAFETY = 1.3                  # on the planned collisions (the DSMC SE is a 10-replica estimate)
TOP_UP = 1.2                  # on the collisions a further round adds
MAX_ROUNDS = 3                # the first and at most two more
REPLICAS = 8
QUICK_ROWS = (0, 1, 2, 3)     # the complete rows of Table I
QUICK_SCALE = 1 / 25          # quick: SE ~ 5 x the targets
COUNTED_PER_TRACER = 250      # counted collisions per test particle aimed at (few: tail waits)
Z_FAIL = 4.0
RATIO_NAMES = ("c2/c1", "c3/c2", "c4/c3", "c5/c4")
QUANTITIES = RATIO_NAMES + ("msd_per_collision", "temperature_ratio", "mean_persistence_ratio")


def load_dsmc(path=DSMC_TABLE) -> dict:
    """{row: DSMC record} of validation/table1.py's JSON; ValueError naming what to run."""
    if not os.path.exists(path):
        raise ValueError(f"{path} is missing: run validation/table1.py first (the DSMC table "
                         "this one is compared with)")
    with open(path) as fh:
        records = json.load(fh)["records"]
    need = ("ratios", "ratios_se", "tracer_collisions", "max_lag", "temperature_ratio_se",
            "mean_persistence_ratio_se")
    for rec in records:
        missing = [k for k in need if k not in rec]
        if missing:
            raise ValueError(f"{path} row {rec.get('row')} lacks {', '.join(missing)}: rerun "
                             "validation/table1.py (it writes them)")
    return {int(r["row"]): r for r in records}


def direct_collisions(dsmc_row, scale=1.0) -> float:
    """Counted collisions at one density that would reach TARGETS (x SAFETY, x scale)."""
    n = dsmc_row["tracer_collisions"]
    need = max((dsmc_row["ratios_se"][k] / TARGETS[k]) ** 2 * n for k in range(2))
    return SAFETY * scale * need


def point_options(row, density, collisions, dsmc_row, design, seed, replicas, tag):
    """The [[points]] table of one (row, density, round): hcs-tracer edmd options."""
    from theory import TABLE1_PARAMETERS

    a, a0, m, s = (float(x) for x in TABLE1_PARAMETERS[row])
    gas = int(design["gas_particles"])
    k = int(dsmc_row["max_lag"])
    per_replica = -(-int(collisions) // replicas)
    per_tracer = max(COUNTED_PER_TRACER, 2 * (k + 1))
    tracers = int(min(design["tracers_per_gas"] * gas, max(gas, per_replica // per_tracer)))
    tracers = max(1, min(tracers, per_replica // (2 * (k + 1))))
    return {"name": f"row{row:02d}_n{density:g}{tag}", "alpha": a, "alpha0": a0,
            "mass_ratio": m, "size_ratio": s, "density": float(density), "particles": gas,
            "tracer_model": "test", "tracers": tracers,
            "tracer_collisions": int(per_replica * replicas), "max_lag": k,
            "seed": int(seed)}


def toml_value(v) -> str:
    return json.dumps(v)      # numbers and strings as JSON are valid TOML


def write_config(path, store, points, replicas) -> None:
    lines = ['method = "edmd"', f"replicas = {int(replicas)}", f'store = "{store}"', ""]
    for p in points:
        lines.append("[[points]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in p.items()]
        lines.append("")
    with open(path, "w") as fh:
        fh.write("\n".join(lines))


def run_points(points, replicas, stores, workers, quiet):
    """(sweep, cost) after running the listed points (resumable); the cost of the tasks
    computed now is added to ``stores/cost.json``."""
    import hashlib

    from table_files import costed_sweep

    os.makedirs(stores, exist_ok=True)
    # one config file per set of points, so runs of other rows may share the store at once
    key = hashlib.sha256(json.dumps(points, sort_keys=True).encode()).hexdigest()[:12]
    config = os.path.join(stores, f"table1_edmd-{key}.toml")
    write_config(config, "table1_edmd.sweep", points, replicas)
    sweep, _, cost = costed_sweep(config, os.path.join(stores, "cost.json"), workers=workers,
                                  quiet=quiet)
    return sweep, cost


def pooled_summary(sweep, names) -> dict:
    """The ``hcs-tracer edmd --json`` object of the replicas of several points (the rounds of
    one row and density: same physics, other seeds), from their records."""
    import h5py

    from edmd import summarise
    from hcs_tracer.points import read_replica
    from hcs_tracer.store import verify

    by_name = {p.name: p for p in sweep.points}
    results, requested = [], 0
    for name in names:
        point = by_name[name]
        requested += point.tracer_collisions
        for i in range(point.replicas):
            path = sweep.record_path(point, i)
            with h5py.File(path, "r") as f:
                verify(f, path)
                results.append(read_replica(f[f"replicas/{i:06d}"]))
    first = by_name[names[0]]
    return summarise(first.params, results, seed=first.seed,
                     tracer_collisions_requested=requested)


def values_of(summary) -> dict:
    """{quantity: (value, SE)} of one summary (EDMD at one density, or a DSMC row)."""
    out = {q: (summary["ratios"][k], summary["ratios_se"][k]) for k, q in enumerate(RATIO_NAMES)}
    for q in QUANTITIES[len(RATIO_NAMES):]:
        out[q] = (summary[q], summary.get(q + "_se"))
    return out


def extrapolated(per_density) -> dict:
    """{quantity: {value, se, slope, slope_se}} at n -> 0 from {density: values_of(...)}."""
    from edmd.dilute_limit import extrapolate_to_zero

    densities = sorted(per_density)
    out = {}
    for q in QUANTITIES:
        vals = [per_density[n][q][0] for n in densities]
        ses = [per_density[n][q][1] for n in densities]
        if any(v is None or not math.isfinite(v) for v in vals + ses) or min(ses) <= 0:
            out[q] = {"value": None, "se": None, "slope": None, "slope_se": None}
            continue
        a, a_se, b, b_se = extrapolate_to_zero(densities, vals, ses)
        out[q] = {"value": a, "se": a_se, "slope": b, "slope_se": b_se}
    return out


def shortfall(extra, targets=TARGETS) -> float:
    """How many times the collisions done a row still needs to reach ``targets`` (0: none)."""
    worst = 0.0
    for k, q in enumerate(RATIO_NAMES[:2]):
        se = extra[q]["se"]
        if se is None:
            return math.inf
        worst = max(worst, (se / targets[k]) ** 2 - 1.0)
    return worst


def row_record(row, dsmc_row, per_density, extra, summaries, plan, targets=TARGETS) -> dict:
    import theory
    from theory import TABLE1_PARAMETERS

    a, a0, m, s = (float(x) for x in TABLE1_PARAMETERS[row])
    from hcs_tracer.cmd_compare import z_score

    omega = float(theory.perseverance(a, a0, m, s))
    dsmc = values_of(dsmc_row)
    edmd = {"ratios": [extra[q]["value"] for q in RATIO_NAMES],
            "ratios_se": [extra[q]["se"] for q in RATIO_NAMES],
            "slopes": [extra[q]["slope"] for q in RATIO_NAMES],
            "slopes_se": [extra[q]["slope_se"] for q in RATIO_NAMES]}
    for q in QUANTITIES[len(RATIO_NAMES):]:
        edmd[q], edmd[q + "_se"] = extra[q]["value"], extra[q]["se"]
        edmd[q + "_slope"], edmd[q + "_slope_se"] = extra[q]["slope"], extra[q]["slope_se"]
    edmd["msd_per_collision_converged"] = all(s_["msd_per_collision_converged"]
                                              for s_ in summaries.values())
    dsmc_out = {"ratios": list(dsmc_row["ratios"][:4]), "ratios_se": list(dsmc_row["ratios_se"][:4])}
    for q in QUANTITIES[len(RATIO_NAMES):]:
        dsmc_out[q], dsmc_out[q + "_se"] = dsmc[q]
    dsmc_out["msd_per_collision_converged"] = dsmc_row.get("msd_per_collision_converged", True)
    z = {q: None if None in (extra[q]["value"], extra[q]["se"], *dsmc[q])
         else z_score(extra[q]["value"], extra[q]["se"], *dsmc[q]) for q in QUANTITIES}
    densities = sorted(per_density)
    systems = []
    for n in densities:
        sm = summaries[n]
        systems.append({"density": n, "gas_particles": sm["gas_particles"],
                        "tracers": sm["tracers"], "replicas": sm["replicas"],
                        "tracer_collisions": sm["tracer_collisions"],
                        "box_over_critical": sm["box_length"] / sm["critical_length"],
                        "core_seconds": sm["core_seconds"],
                        "clustering_warning": sm["clustering_warning"],
                        "values": {q: list(per_density[n][q]) for q in QUANTITIES}})
    return {"row": row, "alpha": a, "alpha0": a0, "mass_ratio": m, "size_ratio": s,
            "omega_theory": omega, "edmd": edmd, "dsmc": dsmc_out, "z": z,
            "ratios": edmd["ratios"], "ratios_se": edmd["ratios_se"],
            "targets_met": all(edmd["ratios_se"][k] is not None
                               and edmd["ratios_se"][k] <= targets[k] for k in range(2)),
            "rounds": plan["rounds"], "systems": systems,
            "core_seconds": sum(x["core_seconds"] for x in systems)}


def z_distribution(records) -> dict:
    """Counts of |z| beyond 2 and 3 against what a normal distribution gives."""
    zs = [r["z"][q] for r in records for q in QUANTITIES if r["z"][q] is not None]
    m = len(zs)
    beyond = {t: sum(abs(z) > t for z in zs) for t in (2, 3)}
    chance = {t: m * math.erfc(t / math.sqrt(2)) for t in (2, 3)}
    return {"count": m, "beyond_2": beyond[2], "beyond_3": beyond[3],
            "expected_beyond_2": chance[2], "expected_beyond_3": chance[3],
            "max_abs": max((abs(z) for z in zs), default=None),
            "mean": sum(zs) / m if m else None,
            "per_quantity": {q: [r["z"][q] for r in records] for q in QUANTITIES}}


def fmt(v, se, digits=4):
    if v is None or se is None:
        return "—"
    return f"{v:.{digits}f}({round(se * 10 ** digits):d})"


def markdown(records, dist, meta) -> str:
    lines = [f"# Table I by EDMD at n → 0{' (quick)' if meta['quick'] else ''}", "",
             f"Command: `{meta['command']}`; hcs-tracer {meta['version']}, seed {meta['seed']}. "
             f"EDMD with test-particle tracers ({meta['gas_particles']} gas spheres, up to "
             f"{meta['tracers_per_gas']:g} test particles per gas sphere, {meta['replicas']} "
             f"replicas per density and round) at n σ³ = {meta['densities'][0]:g} and "
             f"{meta['densities'][1]:g}, extrapolated linearly to n = 0 "
             "(`edmd.dilute_limit`); DSMC: validation/results/table1.json (validation/table1.py). "
             f"Computing the rows took {meta['cpu_seconds']:.0f} CPU seconds "
             f"({meta['tasks']} replicas; {meta['wall_seconds']:.0f} s wall summed over the "
             f"invocations that computed them, which may overlap, on {meta['cores']} cores; "
             f"load average {meta['load']} at their starts). "
             "Values with the standard error in units of the last digit (1e-4); "
             "z = (EDMD − DSMC)/combined SE.", "",
             "| α | α0 | m0/m | σ0/σ | | c2/c1 | c3/c2 | c4/c3 | c5/c4 | MSD/N⟨r²⟩ | T0/T | ⟨ω⟩ |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        e, d, z = r["edmd"], r["dsmc"], r["z"]
        head = f"| {r['alpha']:g} | {r['alpha0']:g} | {r['mass_ratio']:g} | {r['size_ratio']:g}"
        tail = [(e["msd_per_collision"], e["msd_per_collision_se"]),
                (e["temperature_ratio"], e["temperature_ratio_se"]),
                (e["mean_persistence_ratio"], e["mean_persistence_ratio_se"])]
        dtail = [(d["msd_per_collision"], d["msd_per_collision_se"]),
                 (d["temperature_ratio"], d["temperature_ratio_se"]),
                 (d["mean_persistence_ratio"], d["mean_persistence_ratio_se"])]
        lines.append(head + " | EDMD | " + " | ".join(
            fmt(v, s) for v, s in list(zip(e["ratios"], e["ratios_se"])) + tail) + " |")
        lines.append("| | | | | DSMC | " + " | ".join(
            fmt(v, s) for v, s in list(zip(d["ratios"], d["ratios_se"])) + dtail) + " |")
        lines.append("| | | | | z | " + " | ".join(
            "—" if z[q] is None else f"{z[q]:+.2f}" for q in QUANTITIES) + " |")
        lines.append(f"| | | | | Ω | {r['omega_theory']:.4f} | | | | "
                     f"{1 / (1 - r['omega_theory']):.4f} | | |")
    met = sum(r["targets_met"] for r in records)
    lines += ["", f"z over {dist['count']} values: |z| > 2 in {dist['beyond_2']} "
              f"(chance: {dist['expected_beyond_2']:.1f}), |z| > 3 in {dist['beyond_3']} "
              f"(chance: {dist['expected_beyond_3']:.2f}); max |z| = {dist['max_abs']:.2f}, "
              f"mean z = {dist['mean']:+.2f}.",
              f"SE(c2/c1) ≤ {meta['targets'][0]:.2g} and SE(c3/c2) ≤ {meta['targets'][1]:.2g}: {met} of "
              f"{len(records)} rows.", "",
              "Per row and density (the O(n) slope b of c2/c1 is the last column):", "",
              "| α | α0 | m0/m | σ0/σ | n σ³ | tracers | replicas | tracer collisions | L/L_c | "
              "c2/c1 | CPU s | b (c2/c1) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        for sy in r["systems"]:
            v, se = sy["values"]["c2/c1"]
            lines.append(f"| {r['alpha']:g} | {r['alpha0']:g} | {r['mass_ratio']:g} | "
                         f"{r['size_ratio']:g} | {sy['density']:g} | {sy['tracers']} | "
                         f"{sy['replicas']} | {sy['tracer_collisions']:.3g} | "
                         f"{sy['box_over_critical']:.3f} | {fmt(v, se)} | "
                         f"{sy['core_seconds']:.0f} | {r['edmd']['slopes'][0]:+.3f} ± "
                         f"{r['edmd']['slopes_se'][0]:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help=f"rows {', '.join(map(str, QUICK_ROWS))} only, 1/25 of the budget")
    ap.add_argument("--rows", default=None, help="comma-separated rows 0..23 (default: all)")
    ap.add_argument("--scale", type=float, default=None,
                    help="multiply every row's budget (default 1; quick 1/25)")
    ap.add_argument("--replicas", type=int, default=None,
                    help=f"replicas per density and round (default {REPLICAS}; quick 4)")
    ap.add_argument("--no-top-up", action="store_true",
                    help="no further round for a row that misses a target")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--dsmc", default=DSMC_TABLE,
                    help="the DSMC Table I to compare with (validation/table1.py's JSON)")
    ap.add_argument("--out", default=RESULTS)
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)

    from analysis.json_values import json_text
    from edmd.dilute_limit import DESIGN, check_box, plan_collisions
    from hcs_tracer import __version__
    from theory import TABLE1_PARAMETERS

    rows = ([int(x) for x in args.rows.split(",")] if args.rows else
            list(QUICK_ROWS) if args.quick else list(range(len(TABLE1_PARAMETERS))))
    if any(not 0 <= r < len(TABLE1_PARAMETERS) for r in rows):
        print(f"table1_edmd: --rows must be in 0..{len(TABLE1_PARAMETERS) - 1}", file=sys.stderr)
        return 2
    scale = args.scale if args.scale is not None else (QUICK_SCALE if args.quick else 1.0)
    replicas = args.replicas or (4 if args.quick else REPLICAS)
    if not (scale > 0 and math.isfinite(scale)) or replicas < 2:
        print("table1_edmd: --scale must be positive and --replicas at least 2", file=sys.stderr)
        return 2
    try:
        dsmc = load_dsmc(args.dsmc)
        n_a, n_b = DESIGN["densities"]
        for r in rows:
            check_box(float(TABLE1_PARAMETERS[r][0]), n_b, DESIGN["gas_particles"],
                      what=f"table1_edmd row {r}")
    except ValueError as exc:
        print(f"table1_edmd: {exc}", file=sys.stderr)
        return 2
    # a smaller budget aims at proportionally larger error bars (quick: 5 x the targets)
    targets = tuple(t / math.sqrt(scale) for t in TARGETS)
    suffix = "_quick" if args.quick else ""
    stores = os.path.join(args.out, f"table1_edmd{suffix}", "stores")
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()

    plans = {}
    points = []
    for r in rows:
        budget = plan_collisions(direct_collisions(dsmc[r], scale))
        plans[r] = {"rounds": 1, "names": {n: [] for n in (n_a, n_b)}}
        for j, (n, coll) in enumerate(sorted(budget.items())):
            p = point_options(r, n, coll, dsmc[r], DESIGN, args.seed * 100000 + r * 100 + j,
                              replicas, "")
            plans[r]["names"][n].append(p["name"])
            points.append(p)
    if not args.quiet:
        print(f"Table I by EDMD at n -> 0: {len(rows)} rows, {len(points)} points x "
              f"{replicas} replicas; load average {load0:.2f}", flush=True)

    def reduce(sweep, rows):
        out = {}
        for r in rows:
            summaries = {n: pooled_summary(sweep, names)
                         for n, names in plans[r]["names"].items()}
            per_density = {n: values_of(s) for n, s in summaries.items()}
            out[r] = (summaries, per_density, extrapolated(per_density))
        return out

    try:
        sweep, cost = run_points(points, replicas, stores, args.workers, args.quiet)
        reduced = reduce(sweep, rows)
        for rnd in range(2, 1 if args.no_top_up else MAX_ROUNDS + 1):
            more = []
            for r in rows:
                lack = shortfall(reduced[r][2], targets)
                if lack <= 0:
                    continue
                lack = min(lack, 3.0) * TOP_UP
                plans[r]["rounds"] = rnd
                for j, n in enumerate((n_a, n_b)):
                    done = reduced[r][0][n]["tracer_collisions"]
                    p = point_options(r, n, lack * done, dsmc[r], DESIGN,
                                      args.seed * 100000 + r * 100 + 10 * rnd + 30 + j,
                                      replicas, f"_round{rnd}")
                    plans[r]["names"][n].append(p["name"])
                    more.append(p)
            if not more:
                break
            again = [r for r in rows if plans[r]["rounds"] == rnd]
            if not args.quiet:
                print(f"round {rnd} for rows {again}", flush=True)
            points += more
            sweep, cost = run_points(points, replicas, stores, args.workers, args.quiet)
            reduced.update(reduce(sweep, again))   # the other rows' records are unchanged
    except ValueError as exc:       # a store holding another run's records, a refused point
        print(f"table1_edmd: {exc}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - t0

    records = [row_record(r, dsmc[r], reduced[r][1], reduced[r][2], reduced[r][0], plans[r],
                          targets) for r in rows]
    dist = z_distribution(records)
    meta = {"quick": args.quick, "command": " ".join(["validation/table1_edmd.py"] + sys.argv[1:]),
            "version": __version__, "seed": args.seed, "gas_particles": DESIGN["gas_particles"],
            "tracers_per_gas": DESIGN["tracers_per_gas"], "replicas": replicas,
            "densities": [n_a, n_b], "targets": list(targets), "cpu_seconds": cost["cpu_seconds"],
            "wall_seconds": cost["wall_seconds"], "tasks": cost["tasks"], "cores": os.cpu_count(),
            "load": ", ".join(f"{x:.1f}" for x in cost["load_average_start"]) or f"{load0:.1f}"}
    text = markdown(records, dist, meta)
    os.makedirs(args.out, exist_ok=True)
    stem = os.path.join(args.out, f"table1_edmd{suffix}")
    with open(stem + ".md", "w") as fh:
        fh.write(text)
    write_csv(stem + ".csv", records)
    with open(stem + ".json", "w") as fh:
        fh.write(json_text({"records": records, "z_distribution": dist, "meta": meta,
                            "targets": {"c2/c1": targets[0], "c3/c2": targets[1]},
                            "design": DESIGN, "this_invocation_wall_seconds": wall},
                           indent=1) + "\n")
    if not args.quiet:
        print(text)
    bad = [r["row"] for r in records
           if any(v is None or (isinstance(v, float) and not math.isfinite(v))
                  for v in r["edmd"]["ratios"] + r["edmd"]["ratios_se"])]
    far = [(r["row"], q) for r in records for q in QUANTITIES
           if r["z"][q] is not None and abs(r["z"][q]) > Z_FAIL]
    if bad or far:
        print(f"table1_edmd: FAILED: not finite in rows {bad}; |z| > {Z_FAIL:g} at {far}",
              file=sys.stderr)
        return 1
    return 0


def write_csv(path, records) -> None:
    import csv

    head = ["row", "alpha", "alpha0", "mass_ratio", "size_ratio", "omega_theory"]
    cols = []
    for q in QUANTITIES:
        cols += [f"edmd_{q}", f"edmd_{q}_se", f"dsmc_{q}", f"dsmc_{q}_se", f"z_{q}"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head + cols + ["targets_met", "rounds", "core_seconds"])
        for r in records:
            e, d = r["edmd"], r["dsmc"]
            vals = []
            for k, q in enumerate(QUANTITIES):
                if k < len(RATIO_NAMES):
                    ev, es, dv, ds = e["ratios"][k], e["ratios_se"][k], d["ratios"][k], \
                        d["ratios_se"][k]
                else:
                    ev, es, dv, ds = e[q], e[q + "_se"], d[q], d[q + "_se"]
                vals += [ev, es, dv, ds, r["z"][q]]
            w.writerow([r[c] for c in head] + vals
                       + [r["targets_met"], r["rounds"], r["core_seconds"]])


if __name__ == "__main__":
    sys.exit(main())
