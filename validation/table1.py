"""Regenerate Table I of the paper with the DSMC: c_{k+1}/c_k (k = 1..4) for all 24 rows.

Writes a markdown table and a CSV with our values, our standard errors
(jackknife over independent replicas), the paper's Omega and the theory's
Omega, and checks the four complete rows (m0/m = sigma0/sigma = 1,
alpha = alpha0) against the printed values: every ratio within 3 combined
standard errors (ours and the paper's, "(0)" read as 5e-4) plus 0.001.

    .venv/bin/python validation/table1.py            # all 24 rows at the paper's error bars
    .venv/bin/python validation/table1.py --quick    # CI-sized: the 4 complete rows, short runs

Outputs: validation/results/table1[_quick].{md,csv,json}.  Exit status 1 if a
complete row fails the check.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from table_files import write_table_files

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")


def check_row(out, paper_row, resolution):
    """(passed, worst margin) of the 3-combined-SE + 0.001 criterion over c2/c1 .. c5/c4."""
    ok, worst = True, -math.inf
    for k in range(4):
        ours, se = out["ratios"][k], out["ratios_se"][k]
        paper = paper_row["ratios"][k]
        pse = max(paper_row["ratios_se"][k], resolution)
        tol = 3 * math.hypot(se, pse) + 0.001
        dev = abs(ours - paper)
        worst = max(worst, dev / tol)
        ok &= dev <= tol
    return ok, worst


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="only the 4 complete rows, short runs (a CI-sized check)")
    ap.add_argument("--collisions", type=float, default=None,
                    help="counted tracer collisions per row (default 2e7; quick 1.5e6)")
    ap.add_argument("--replicas", type=int, default=None, help="replicas per row (default 10; quick 4)")
    ap.add_argument("--rows", default=None, help="comma-separated row indices 0..23 (default: all)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--gas-particles", type=int, default=None)
    ap.add_argument("--out", default=RESULTS)
    args = ap.parse_args(argv)

    import theory
    from dsmc import DSMCParameters
    from hcs_tracer.points import dsmc_point
    from theory import (TABLE1_COMPLETE_ROWS, TABLE1_OMEGA, TABLE1_PARAMETERS,
                        TABLE1_SE_RESOLUTION)

    complete = {r["row"]: r for r in TABLE1_COMPLETE_ROWS}
    if args.rows is not None:
        rows = [int(x) for x in args.rows.split(",")]
    elif args.quick:
        rows = sorted(complete)
    else:
        rows = list(range(len(TABLE1_PARAMETERS)))
    coll = int(args.collisions or (1.5e6 if args.quick else 2e7))
    reps = args.replicas or (4 if args.quick else 10)
    n_gas = args.gas_particles or DSMCParameters(alpha=1, alpha0=1).gas_particles
    suffix = "_quick" if args.quick else ""
    os.makedirs(args.out, exist_ok=True)
    load = os.getloadavg()
    print(f"Table I by DSMC: {len(rows)} rows, {coll:,} counted tracer collisions and {reps} "
          f"replicas per row, N_gas = {n_gas}; load average at start {load[0]:.2f}", flush=True)

    t_all = time.perf_counter()
    records = []
    for i in rows:
        a, a0, m, s = (float(x) for x in TABLE1_PARAMETERS[i])
        t0 = time.perf_counter()
        out = dsmc_point(a, a0, m, s, tracer_collisions=coll, replicas=reps,
                        seed=args.seed * 1000 + i, workers=args.workers, quiet=True,
                        gas_particles=n_gas)
        rec = {"row": i, "alpha": a, "alpha0": a0, "mass_ratio": m, "size_ratio": s,
               "omega_paper": float(TABLE1_OMEGA[i]),
               "omega_theory": float(theory.perseverance(a, a0, m, s)),
               "ratios": out["ratios"][:5], "ratios_se": out["ratios_se"][:5],
               "msd_per_collision": out["msd_per_collision"],
               "msd_per_collision_se": out["msd_per_collision_se"],
               # false: sum_{k<=K} c_k is cut short by K (a lower bound), see docs/analysis.md
               "msd_per_collision_converged": out["msd_per_collision_converged"],
               "temperature_ratio": out["temperature_ratio"],
               "temperature_ratio_se": out["temperature_ratio_se"],
               "mean_persistence_ratio": out["mean_persistence_ratio"],
               "mean_persistence_ratio_se": out["mean_persistence_ratio_se"], "a2": out["a2"],
               "tracer_collisions": out["tracer_collisions"], "replicas": out["replicas"],
               "tracers": out["parameters"]["tracers"], "max_lag": out["parameters"]["max_lag"],
               "wall_seconds": time.perf_counter() - t0,
               "collisions_per_second": out["collisions_per_second"]}
        if i in complete:
            rec["paper_ratios"] = list(complete[i]["ratios"])
            rec["paper_ratios_se"] = list(complete[i]["ratios_se"])
            rec["check_passed"], rec["check_worst"] = check_row(out, complete[i],
                                                                TABLE1_SE_RESOLUTION)
        records.append(rec)
        r = rec["ratios"]
        e = rec["ratios_se"]
        flag = ""
        if "check_passed" in rec:
            flag = f"  paper check: {'PASS' if rec['check_passed'] else 'FAIL'} " \
                   f"(worst {rec['check_worst']:.2f} of the tolerance)"
        print(f"  row {i:2d} a={a:g} a0={a0:g} m0/m={m:g} s0/s={s:g}: "
              + " ".join(f"{r[k]:.4f}({e[k]:.4f})" for k in range(4))
              + f"  Omega={rec['omega_paper']:.4f}  [{rec['wall_seconds']:.0f} s]{flag}", flush=True)
    wall = time.perf_counter() - t_all

    def fmt(v, se):
        return f"{v:.4f}({round(se * 1e4):d})"

    lines = [f"# Table I by DSMC{' (quick)' if args.quick else ''}", "",
             f"Command: `.venv/bin/python validation/table1.py{' --quick' if args.quick else ''}`; "
             f"{coll:,} counted tracer collisions and {reps} independent replicas per row, "
             f"N_gas = {n_gas}; total wall {wall:.0f} s on {os.cpu_count()} cores (load average "
             f"at start {load[0]:.2f}).  Values c_{{k+1}}/c_k with the standard error in units "
             "of the last digit (1e-4); Omega from the paper and from `theory.perseverance`.", "",
             "| α | α0 | m0/m | σ0/σ | c2/c1 | c3/c2 | c4/c3 | c5/c4 | Ω (paper) | Ω (theory) | paper check |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for rec in records:
        r, e = rec["ratios"], rec["ratios_se"]
        check = ""
        if "check_passed" in rec:
            pr, pe = rec["paper_ratios"], rec["paper_ratios_se"]
            check = ("PASS" if rec["check_passed"] else "FAIL") + " vs " + " ".join(
                f"{pr[k]:.3f}({round(pe[k] * 1e3):d})" for k in range(4))
        lines.append(f"| {rec['alpha']:g} | {rec['alpha0']:g} | {rec['mass_ratio']:g} | "
                     f"{rec['size_ratio']:g} | " + " | ".join(fmt(r[k], e[k]) for k in range(4))
                     + f" | {rec['omega_paper']:.4f} | {rec['omega_theory']:.4f} | {check} |")
    text = "\n".join(lines) + "\n"
    write_table_files(
        args.out, f"table1{suffix}", text, records,
        ("omega_paper", "omega_theory", "msd_per_collision", "msd_per_collision_se",
         "temperature_ratio", "temperature_ratio_se", "mean_persistence_ratio",
         "mean_persistence_ratio_se", "a2", "tracer_collisions", "replicas", "wall_seconds"),
        {"records": records, "wall_seconds": wall, "load_average_start": load,
         "collisions_per_row": coll, "replicas": reps, "gas_particles": n_gas})
    print(text)
    print(f"total wall {wall:.0f} s")
    failed = [rec["row"] for rec in records if rec.get("check_passed") is False]
    if failed:
        print(f"FAILED complete rows: {failed}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
