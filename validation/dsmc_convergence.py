"""Convergence of the DSMC: bias of c2/c1, c3/c2 and MSD/N against dt and against N_gas.

The default scheme (dt = 0) is an exact event stream: its only approximation
is the finite gas (Kac correlations, O(1/N_gas)).  The time-stepped "blocked"
variant (dt > 0: gas advanced in blocks of dt mean free times, tracers against
the frozen gas) is run for comparison.  For each series the script prints and
writes a table (markdown + CSV) and a figure, fits the O(1/N_gas) slope, and
compares the bias at the defaults with the statistical error of a Table I row.

    .venv/bin/python validation/dsmc_convergence.py            # full (~10 min on 2 cores)
    .venv/bin/python validation/dsmc_convergence.py --quick    # CI-sized

Outputs: validation/results/dsmc_convergence[_quick].{md,csv,json,png}
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")

QUANTITIES = (("c2/c1", lambda o: o["ratios"][0], lambda o: o["ratios_se"][0]),
              ("c3/c2", lambda o: o["ratios"][1], lambda o: o["ratios_se"][1]),
              ("MSD/N", lambda o: o["msd_per_collision"], lambda o: o["msd_per_collision_se"]),
              ("a2", lambda o: o["a2"], lambda o: o["a2_se"]))


def run(alpha, n_gas, dt, collisions, replicas, seed, workers, tracers):
    from hcs_tracer.points import dsmc_point

    t = time.perf_counter()
    out = dsmc_point(alpha, alpha, 1.0, 1.0, tracer_collisions=collisions, replicas=replicas,
                    seed=seed, workers=workers, quiet=True, gas_particles=n_gas, dt=dt,
                    tracers=tracers, max_lag=24, msd_max_collisions=48)
    row = {"alpha": alpha, "gas_particles": n_gas, "dt": dt, "replicas": replicas,
           "tracer_collisions": out["tracer_collisions"], "wall_seconds": time.perf_counter() - t}
    for name, v, e in QUANTITIES:
        row[name] = v(out)
        row[name + " se"] = e(out)
    print(f"  alpha={alpha} N_gas={n_gas:>6} dt={dt:<5} " + "  ".join(
        f"{n}={row[n]:.5f}±{row[n + ' se']:.5f}" for n, _, _ in QUANTITIES)
        + f"  ({row['wall_seconds']:.0f} s)", flush=True)
    return row


def fit_inverse_n(rows, name):
    """Weighted least squares q = q_inf + b / N_gas; returns (q_inf, se, b, se_b)."""
    x = np.array([1.0 / r["gas_particles"] for r in rows])
    y = np.array([r[name] for r in rows])
    w = 1.0 / np.array([r[name + " se"] for r in rows]) ** 2
    A = np.vstack([np.ones_like(x), x]).T
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    coef = cov @ (A.T @ (w * y))
    return coef[0], math.sqrt(cov[0, 0]), coef[1], math.sqrt(cov[1, 1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small budgets (CI)")
    ap.add_argument("--alpha", type=float, default=0.4, help="alpha = alpha0 (default 0.4, the "
                    "most inelastic complete Table I row)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--seed", type=int, default=20240)
    ap.add_argument("--out", default=RESULTS)
    args = ap.parse_args(argv)

    from dsmc import DSMCParameters
    default_n = DSMCParameters(alpha=1, alpha0=1).gas_particles
    if args.quick:
        n_list, dt_list, coll, reps, tracers = [250, 1000, default_n], [0.5, 2.0], 1_000_000, 4, 2000
    else:
        n_list = [125, 500, 2000, default_n, 4 * default_n]
        dt_list = [0.1, 0.5, 1.0, 2.0]
        coll, reps, tracers = 6_000_000, 8, 10000
    print(f"DSMC convergence at alpha = alpha0 = {args.alpha}, m0 = m, sigma0 = sigma; "
          f"{coll:,} counted tracer collisions per point, {reps} replicas", flush=True)
    rows_n = [run(args.alpha, n, 0.0, coll, reps, args.seed + i, args.workers, tracers)
              for i, n in enumerate(n_list)]
    rows_dt = [run(args.alpha, default_n, dt, coll, reps, args.seed + 100 + i, args.workers, tracers)
               for i, dt in enumerate(dt_list)]
    exact = [r for r in rows_n if r["gas_particles"] == default_n][0]

    os.makedirs(args.out, exist_ok=True)
    stem = os.path.join(args.out, "dsmc_convergence" + ("_quick" if args.quick else ""))
    all_rows = rows_n + rows_dt
    keys = list(all_rows[0])
    with open(stem + ".csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(all_rows)

    lines = [f"# DSMC convergence (alpha = alpha0 = {args.alpha}, m0/m = sigma0/sigma = 1)", "",
             f"Command: `.venv/bin/python validation/dsmc_convergence.py{' --quick' if args.quick else ''}`"
             f" — {coll:,} counted tracer collisions and {reps} replicas per point, ± one SE.", "",
             "| N_gas | dt (mean free times) | " + " | ".join(n for n, _, _ in QUANTITIES) + " |",
             "|---|---|" + "---|" * len(QUANTITIES)]
    for r in all_rows:
        lines.append(f"| {r['gas_particles']} | {'exact (0)' if r['dt'] == 0 else r['dt']} | "
                     + " | ".join(f"{r[n]:.5f} ± {r[n + ' se']:.5f}" for n, _, _ in QUANTITIES)
                     + " |")
    lines += ["", "Fit q(N_gas) = q_inf + b/N_gas over the exact (dt = 0) points; bias at the default "
              f"N_gas = {default_n} is b/N_gas:", "",
              "| quantity | q_inf | b | bias at default N_gas | Table I SE of a row |", "|---|---|---|---|---|"]
    table_se = {"c2/c1": "< 5e-4", "c3/c2": "1e-3", "MSD/N": "—", "a2": "—"}
    summary = {}
    for name, _, _ in QUANTITIES:
        q, qse, b, bse = fit_inverse_n(rows_n, name)
        bias = b / default_n
        summary[name] = dict(q_inf=q, q_inf_se=qse, slope=b, slope_se=bse, bias_default=bias,
                             bias_default_se=bse / default_n)
        lines.append(f"| {name} | {q:.5f} ± {qse:.5f} | {b:.3g} ± {bse:.2g} | "
                     f"{bias:.2g} ± {bse / default_n:.2g} | {table_se[name]} |")
    lines += ["", f"Time-stepped variant at N_gas = {default_n}, difference from the exact scheme "
              "(dt = 0) in combined SE:", "", "| dt | " + " | ".join(
                  f"Δ {n}" for n, _, _ in QUANTITIES[:3]) + " |", "|---|---|---|---|"]
    for r in rows_dt:
        cells = []
        for n, _, _ in QUANTITIES[:3]:
            d = r[n] - exact[n]
            s = math.hypot(r[n + " se"], exact[n + " se"])
            cells.append(f"{d:+.5f} ({d / s:+.1f} SE)")
        lines.append(f"| {r['dt']} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    with open(stem + ".md", "w") as f:
        f.write(text)
    with open(stem + ".json", "w") as f:
        json.dump({"rows": all_rows, "fit": summary, "default_gas_particles": default_n,
                   "quick": args.quick}, f, indent=1)
    print(text)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), constrained_layout=True)
    for col, (name, _, _) in enumerate(QUANTITIES[:3]):
        ax = axes[0, col]
        x = np.array([1.0 / r["gas_particles"] for r in rows_n])
        ax.errorbar(x, [r[name] for r in rows_n], [r[name + " se"] for r in rows_n], fmt="o")
        q = summary[name]
        xx = np.linspace(0, x.max() * 1.05, 50)
        ax.plot(xx, q["q_inf"] + q["slope"] * xx, "-", lw=1)
        ax.axvline(1.0 / default_n, color="gray", ls=":", lw=1)
        ax.set_xlabel("1 / N_gas  (dt = 0, exact stream)")
        ax.set_ylabel(name)
        ax = axes[1, col]
        xs = [0.0] + [r["dt"] for r in rows_dt]
        ys = [exact[name]] + [r[name] for r in rows_dt]
        es = [exact[name + " se"]] + [r[name + " se"] for r in rows_dt]
        ax.errorbar(xs, ys, es, fmt="s")
        ax.set_xlabel(f"dt / mean free time  (N_gas = {default_n})")
        ax.set_ylabel(name)
    fig.suptitle(f"DSMC convergence, alpha = alpha0 = {args.alpha}, m0 = m, sigma0 = sigma")
    fig.savefig(stem + ".png", dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
