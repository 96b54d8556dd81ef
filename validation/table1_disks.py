"""Table I for hard disks: c_{k+1}/c_k (k = 1..4) of the 24 rows by DSMC with dimension = 2,
beside the theory's Omega for disks and the spheres' table (validation/results/table1.json).

The 24 points are those of Table I of the paper (theory.TABLE1_PARAMETERS) at the budget of
the spheres' table (2e7 counted tracer collisions and 10 replicas a row, N_gas = 20000), so
the standard errors are comparable.  The rows run as `hcs-tracer sweep` stores, one per group
of rows that differ only in alpha (a rerun computes only what is missing; a store refuses
records of another run, of spheres among them).

    .venv/bin/python validation/table1_disks.py            # all 24 rows (a few CPU minutes)
    .venv/bin/python validation/table1_disks.py --quick    # 4 rows, short runs (make validate)

Ratios: where Omega(d = 2) is small or negative, c_k ~ Omega^(k-1) drops below its error bar
within a few k, and c_{k+1}/c_k is then a ratio of noise (no finite mean).  c2/c1 = c2 is
always reported; c_{k+1}/c_k for k >= 2 only where c_k is resolved, |c_k| >= RESOLVED x SE(c_k)
(elsewhere the table shows a dash and the JSON null; the c_k are in the JSON either way).

Checks that can fail (exit status 1): in the elastic rows (alpha = alpha0 = 1) the gas and the
tracer are Maxwellian at one temperature, so T0/T = 1 and <omega> = (4 mu0^(3/2) - 1)/3,
mu0 = m0/(m + m0) (App. A for disks, docs/theory.md), must hold within 4 SE + 0.002; so must
T0/T = 1 where the tracer is a gas particle (m0 = m, sigma0 = sigma, alpha0 = alpha); and no
majorant may be violated.

Outputs: validation/results/table1_disks[_quick].{md,csv,json} and table1_disks[_quick].png
(c2/c1 - Omega for d = 2 beside d = 3, row by row); the stores under
validation/results/table1_disks[_quick]/stores/.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

from table_files import costed_sweep, cpu_seconds, write_table_files

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
SPHERES = os.path.join(RESULTS, "table1.json")
RESOLVED = 10.0          # c_k resolved: |c_k| >= RESOLVED x SE(c_k)
QUICK_ROWS = (0, 3, 11, 20)
TOLERANCE = 0.002        # beside 4 SE in the exact checks


def groups(rows):
    """[(name, alpha0 or None (= alpha), m0/m, sigma0/sigma, [(row, alpha), ...])] of the rows:
    one sweep per group of rows that differ only in alpha."""
    from theory import TABLE1_PARAMETERS

    out = {}
    for i in rows:
        a, a0, m, s = (float(x) for x in TABLE1_PARAMETERS[i])
        key = (None if a0 == a else a0, m, s)
        out.setdefault(key, []).append((i, a))
    named = []
    for (a0, m, s), members in out.items():
        name = f"m{m:g}_s{s:g}" + ("" if a0 is None else f"_alpha0{a0:g}")
        named.append((name, a0, m, s, members))
    return named


def sweep_config(name, alpha0, m, s, alphas, collisions, replicas, seed, gas) -> str:
    lines = ['method = "dsmc"', "dimension = 2", f"mass_ratio = {m!r}", f"size_ratio = {s!r}",
             f"tracer_collisions = {int(collisions)}", f"replicas = {int(replicas)}",
             f"seed = {int(seed)}", f"gas_particles = {int(gas)}", f'store = "{name}.sweep"']
    if alpha0 is not None:
        lines.append(f"alpha0 = {alpha0!r}")
    lines += ["", "[grid]", f"alpha = [{', '.join(repr(a) for a in alphas)}]", ""]
    return "\n".join(lines)


def run_rows(rows, collisions, replicas, seed, gas, stores, workers, quiet):
    """({row: DSMC summary}, cost) through one hcs-tracer sweep store per group (resumable).

    The CPU and wall seconds of the runs that computed records are added up in
    ``<store>.cost.json`` next to each store, so ``cost`` (their sum over the groups) is what
    computing the rows took, however many invocations it was spread over."""
    os.makedirs(stores, exist_ok=True)
    out = {}
    cost = {"cpu_seconds": 0.0, "wall_seconds": 0.0, "tasks": 0, "load_average_start": []}
    for g, (name, a0, m, s, members) in enumerate(groups(rows)):
        path = os.path.join(stores, name + ".toml")
        with open(path, "w") as fh:
            fh.write(sweep_config(name, a0, m, s, [a for _, a in members], collisions, replicas,
                                  seed * 1000 + g, gas))
        if not quiet:
            print(f"[{g + 1}] {os.path.basename(path)}: rows {[i for i, _ in members]}",
                  flush=True)
        _, res, group_cost = costed_sweep(path, os.path.join(stores, name + ".cost.json"),
                                          workers=workers, quiet=quiet)
        cost = {k: cost[k] + group_cost[k] for k in cost}
        for (i, _), summary in zip(members, res["summaries"]):
            out[i] = summary
    return out, cost


def resolved_ratios(summary, terms=4):
    """c_{k+1}/c_k and SE for k = 1..terms; None for k >= 2 where c_k is not resolved."""
    c, c_se = summary["c"], summary["c_se"]
    ratios, ses = [], []
    for k in range(terms):
        ok = k == 0 or (c_se[k] is not None and abs(c[k]) >= RESOLVED * c_se[k])
        ratios.append(summary["ratios"][k] if ok else None)
        ses.append(summary["ratios_se"][k] if ok else None)
    return ratios, ses


def exact_checks(rec) -> list[str]:
    """The failed exact checks of one row (empty: passed)."""
    failed = []

    def within(key, want):
        v, se = rec[key], rec[key + "_se"]
        if v is None or se is None or abs(v - want) > 4 * se + TOLERANCE:
            failed.append(f"{key} = {v} ± {se}, exact {want:.6f}")

    if rec["majorant_violations"]:
        failed.append(f"{rec['majorant_violations']} majorant violations")
    elastic = rec["alpha"] == 1.0 and rec["alpha0"] == 1.0
    gas_particle = (rec["mass_ratio"] == 1.0 and rec["size_ratio"] == 1.0
                    and rec["alpha0"] == rec["alpha"])
    if elastic or gas_particle:
        within("temperature_ratio", 1.0)
    if elastic:
        mu0 = rec["mass_ratio"] / (1.0 + rec["mass_ratio"])
        within("mean_persistence_ratio", (4.0 * mu0 ** 1.5 - 1.0) / 3.0)
    return failed


def record(i, summary, spheres):
    import theory
    from theory import TABLE1_PARAMETERS

    a, a0, m, s = (float(x) for x in TABLE1_PARAMETERS[i])
    ratios, ratios_se = resolved_ratios(summary)
    rec = {"row": i, "alpha": a, "alpha0": a0, "mass_ratio": m, "size_ratio": s,
           "omega_theory": float(theory.perseverance(a, a0, m, s, dimension=2)),
           "omega_theory_spheres": float(theory.perseverance(a, a0, m, s)),
           "ratios": ratios, "ratios_se": ratios_se,
           "c": summary["c"][:5], "c_se": summary["c_se"][:5],
           "msd_per_collision": summary["msd_per_collision"],
           "msd_per_collision_se": summary["msd_per_collision_se"],
           "msd_per_collision_converged": summary["msd_per_collision_converged"],
           "msd_per_collision_theory": summary["theory"]["msd_per_collision"]}
    for key in ("temperature_ratio", "a2", "mean_persistence_ratio", "collision_frequency_ratio"):
        rec[key], rec[key + "_se"] = summary[key], summary[key + "_se"]
    rec["temperature_ratio_theory"] = summary["theory"]["temperature_ratio"]
    rec["mean_persistence_ratio_theory"] = summary["theory"]["mean_persistence_ratio"]
    rec["a2_theory"] = float(theory.hcs_fourth_cumulant(a, dimension=2))
    rec["majorant_violations"] = summary["majorant_violations"]
    rec.update({"tracer_collisions": summary["tracer_collisions"],
                "replicas": summary["replicas"], "tracers": summary["parameters"]["tracers"],
                "max_lag": summary["parameters"]["max_lag"],
                "core_seconds": summary["core_seconds"],
                "collisions_per_second": summary["collisions_per_second"]})
    sph = spheres.get(i)
    if sph is not None:
        rec["spheres_c2_c1"], rec["spheres_c2_c1_se"] = sph["ratios"][0], sph["ratios_se"][0]
        rec["spheres_omega_theory"] = sph["omega_theory"]
    rec["failed_checks"] = exact_checks(rec)
    return rec


def load_spheres(path=SPHERES) -> dict:
    """{row: record} of the spheres' Table I (validation/table1.py), {} if it is missing."""
    try:
        with open(path) as fh:
            return {r["row"]: r for r in json.load(fh)["records"]}
    except (OSError, ValueError, KeyError):
        return {}


def headline(records) -> dict:
    """Mean and largest |c2/c1 - Omega| in each dimension over the rows that have both."""
    both = [r for r in records if "spheres_c2_c1" in r]
    out = {"rows": len(both)}
    for d, value, omega in ((2, "ratios", "omega_theory"), (3, "spheres_c2_c1",
                                                            "spheres_omega_theory")):
        dev = [(r[value][0] if d == 2 else r[value]) - r[omega] for r in both]
        if not dev:
            continue
        worst = max(range(len(dev)), key=lambda j: abs(dev[j]))
        out[f"d{d}"] = {"mean_abs": sum(map(abs, dev)) / len(dev),
                        "mean": sum(dev) / len(dev),
                        "max_abs": abs(dev[worst]), "max_abs_row": both[worst]["row"]}
    return out


def plot(records, path):
    """c2/c1 - Omega row by row, disks beside spheres, with one SE; rows grouped as in
    Table I (the tracer of each group above it, alpha below each row)."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 4.4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x = np.array([r["row"] for r in records], dtype=float)
    disks = np.array([r["ratios"][0] - r["omega_theory"] for r in records])
    disks_se = np.array([r["ratios_se"][0] for r in records])
    ax.axhline(0.0, color="k", lw=0.8)
    ax.errorbar(x - 0.12, disks, yerr=disks_se, fmt="o", ms=4, capsize=2,
                label="hard disks (d = 2)")
    sph = [r for r in records if "spheres_c2_c1" in r]
    if sph:
        ax.errorbar(np.array([r["row"] for r in sph]) + 0.12,
                    [r["spheres_c2_c1"] - r["spheres_omega_theory"] for r in sph],
                    yerr=[r["spheres_c2_c1_se"] for r in sph], fmt="s", ms=4, mfc="none",
                    capsize=2, label="hard spheres (d = 3, validation/table1.py)")
    top = max(0.01, float(np.nanmax(disks))) * 1.25
    ax.set_ylim(-0.3 * top, top)
    for name, _, m, s, members in groups([r["row"] for r in records]):
        rows = [i for i, _ in members]
        alpha0 = dict(zip(*[[r["row"] for r in records], [r["alpha0"] for r in records]]))
        label = (f"m0/m = {m:g}\nσ0/σ = {s:g}" + ("" if "alpha0" not in name
                                                     else f"\nα0 = {alpha0[rows[0]]:g}"))
        ax.text(np.mean(rows), 0.97 * top, label, ha="center", va="top", fontsize=7)
        if rows[0] > 0:
            ax.axvline(rows[0] - 0.5, color="0.8", lw=0.8, zorder=0)
    ax.set_xticks(x)
    ax.set_xticklabels([f"{r['alpha']:g}" for r in records], fontsize=7)
    ax.set_xlabel("α of the row (Table I of the paper)", fontsize=8)
    ax.set_ylabel(r"$c_2/c_1 - \Omega$ (DSMC − theory)")
    ax.legend(fontsize=8, loc="lower center", ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def fmt(v, se, resolution=1e-4):
    if v is None:
        return "—"
    return f"{v:.4f}({round(se / resolution):d})"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help=f"rows {', '.join(map(str, QUICK_ROWS))} only, short runs (CI-sized)")
    ap.add_argument("--collisions", type=float, default=None,
                    help="counted tracer collisions per row (default 2e7; quick 1.5e6)")
    ap.add_argument("--replicas", type=int, default=None,
                    help="replicas per row (default 10; quick 4)")
    ap.add_argument("--rows", default=None, help="comma-separated rows 0..23 (default: all)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--gas-particles", type=int, default=20000)
    ap.add_argument("--out", default=RESULTS)
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)

    from theory import TABLE1_PARAMETERS

    if args.rows is not None:
        rows = [int(x) for x in args.rows.split(",")]
    else:
        rows = list(QUICK_ROWS) if args.quick else list(range(len(TABLE1_PARAMETERS)))
    coll = int(args.collisions or (1.5e6 if args.quick else 2e7))
    reps = args.replicas or (4 if args.quick else 10)
    suffix = "_quick" if args.quick else ""
    os.makedirs(args.out, exist_ok=True)
    load = os.getloadavg()
    print(f"Table I for disks by DSMC: {len(rows)} rows, {coll:,} counted tracer collisions and "
          f"{reps} replicas per row, N_gas = {args.gas_particles}; load average at start "
          f"{load[0]:.2f}", flush=True)
    t0, cpu0 = time.perf_counter(), cpu_seconds()
    try:
        summaries, cost = run_rows(rows, coll, reps, args.seed, args.gas_particles,
                                   os.path.join(args.out, f"table1_disks{suffix}", "stores"),
                                   args.workers, args.quiet)
    except ValueError as exc:   # a store holding another run's records
        print(f"table1_disks: {exc}", file=sys.stderr)
        return 2
    wall, cpu = time.perf_counter() - t0, cpu_seconds() - cpu0
    load_end = os.getloadavg()
    loads = ", ".join(f"{x:.1f}" for x in cost["load_average_start"])
    spheres = load_spheres()
    records = [record(i, summaries[i], spheres) for i in rows]
    head = headline(records)

    lines = [f"# Table I for hard disks by DSMC{' (quick)' if args.quick else ''}", "",
             f"Command: `.venv/bin/python validation/table1_disks.py"
             f"{' --quick' if args.quick else ''}`; {coll:,} counted tracer collisions and "
             f"{reps} independent replicas per row, N_gas = {args.gas_particles}.  Computing "
             f"the rows took {cost['cpu_seconds']:.0f} CPU seconds ({cost['tasks']} replicas, "
             f"{cost['wall_seconds']:.0f} s wall on {os.cpu_count()} cores shared with other "
             f"jobs, load average {loads} at the start of each group; on 2 idle cores about "
             f"{cost['cpu_seconds'] / 2:.0f} s).  Values c_{{k+1}}/c_k "
             "with the standard error in units of the last digit (1e-4); '—': c_k not "
             f"resolved (|c_k| < {RESOLVED:g} SE).  Ω: the theory "
             "(`theory.perseverance`, Eq. Omegafinal) for disks; the last two columns are the "
             "spheres' c2/c1 (validation/table1.py) and Ω.", "",
             "| α | α0 | m0/m | σ0/σ | c2/c1 | c3/c2 | c4/c3 | c5/c4 | Ω (d = 2) | "
             "c2/c1 − Ω (d = 2) | c2/c1 (d = 3) | Ω (d = 3) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for rec in records:
        r, e = rec["ratios"], rec["ratios_se"]
        sph = (fmt(rec["spheres_c2_c1"], rec["spheres_c2_c1_se"]) if "spheres_c2_c1" in rec
               else "—")
        lines.append(f"| {rec['alpha']:g} | {rec['alpha0']:g} | {rec['mass_ratio']:g} | "
                     f"{rec['size_ratio']:g} | " + " | ".join(fmt(r[k], e[k]) for k in range(4))
                     + f" | {rec['omega_theory']:.4f} | {r[0] - rec['omega_theory']:+.4f} | "
                     f"{sph} | {rec['omega_theory_spheres']:.4f} |")
    if "d2" in head and "d3" in head:
        lines += ["", f"Over the {head['rows']} rows: |c2/c1 − Ω| is "
                  f"{head['d2']['mean_abs']:.4f} on average and at most "
                  f"{head['d2']['max_abs']:.4f} (row {head['d2']['max_abs_row']}) for disks, "
                  f"{head['d3']['mean_abs']:.4f} and "
                  f"{head['d3']['max_abs']:.4f} (row {head['d3']['max_abs_row']}) for spheres."]
    failed = {rec["row"]: rec["failed_checks"] for rec in records if rec["failed_checks"]}
    lines += ["", "Exact checks (elastic rows: T0/T = 1 and <ω> = (4 μ0^(3/2) − 1)/3; tracer = "
              "gas particle: T0/T = 1; no majorant violation): "
              + ("all passed." if not failed else f"FAILED in rows {sorted(failed)}.")]
    text = "\n".join(lines) + "\n"
    write_table_files(
        args.out, f"table1_disks{suffix}", text, records,
        ("omega_theory", "omega_theory_spheres", "spheres_c2_c1", "spheres_c2_c1_se",
         "msd_per_collision", "msd_per_collision_se", "temperature_ratio",
         "temperature_ratio_theory", "a2", "a2_theory", "tracer_collisions", "replicas",
         "core_seconds"),
        {"dimension": 2, "records": records, "headline": head, "cost": cost,
         "cpu_seconds_this_run": cpu, "wall_seconds_this_run": wall, "load_average_start": load,
         "load_average_end": load_end, "collisions_per_row": coll, "replicas": reps,
         "gas_particles": args.gas_particles, "resolved": RESOLVED})
    plot(records, os.path.join(args.out, f"table1_disks{suffix}.png"))
    print(text)
    print(f"this run: {cpu:.0f} CPU seconds, {wall:.0f} s wall; computing the rows: "
          f"{cost['cpu_seconds']:.0f} CPU seconds")
    if failed:
        for row, why in failed.items():
            print(f"FAILED row {row}: {'; '.join(why)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
