"""``hcs-tracer demo``: the theory for the 24 rows of the paper's Table I, then a short DSMC check.

The DSMC part measures one of the four rows the paper prints in full
(alpha = alpha0 = 0.8, m0/m = sigma0/sigma = 1) in a few seconds and puts the
measured c_{k+1}/c_k next to the paper's values and Omega.
"""

from __future__ import annotations

import numpy as np

import theory
from analysis.json_values import json_text
from theory.table1 import TABLE1_COMPLETE_ROWS, TABLE1_OMEGA, TABLE1_PARAMETERS

HELP = "theory for the 24 rows of the paper's Table I and a short DSMC check of one row (make demo)"

# The row simulated by the demo and its budget: ~5 s on 2 cores, SE(c2/c1) ~ 1e-3.
DEMO_ROW = dict(alpha=0.8, alpha0=0.8, mass_ratio=1.0, size_ratio=1.0)
DEMO_TRACER_COLLISIONS = 4_000_000
DEMO_REPLICAS = 10

COLUMNS = (
    ("alpha", "alpha", "g"), ("alpha0", "alpha0", "g"), ("m0/m", "mass_ratio", "g"),
    ("s0/s", "size_ratio", "g"), ("T0/T", "temperature_ratio", ".4f"),
    ("<omega>", "mean_persistence_ratio", ".4f"), ("<v1/v2>", "velocity_ratio", ".4f"),
    ("Omega", "perseverance", ".4f"), ("paper", "omega_paper", ".4f"),
    ("1/(1-Om)", "msd_per_collision", ".4f"), ("le/l0 S1", "ell_e_sonine1", ".4f"),
    ("le/l0 S2", "ell_e_sonine2", ".4f"), ("le/l0 RW", "ell_e_random_walk", ".4f"),
)


def add_parser(subparsers):
    p = subparsers.add_parser("demo", help=HELP, description=HELP)
    p.add_argument("--kappa", default=1.0, type=float, metavar="K",
                   help="<r^2>/(2 l0^2) for the random-walk l_e/l0 column (default 1)")
    p.add_argument("--json", action="store_true", help="machine-readable output (a JSON list)")
    p.add_argument("--theory-only", action="store_true", help="skip the short DSMC run")
    p.add_argument("--seed", type=int, default=1, help="seed of the DSMC run (default 1)")
    p.set_defaults(run=run)
    return p


def table1_records(kappa=1.0) -> list[dict]:
    records = []
    for (a, a0, m, s), om_paper in zip(TABLE1_PARAMETERS, TABLE1_OMEGA):
        rec = theory.summary(float(a), float(a0), float(m), float(s), kappa)
        rec["omega_paper"] = float(om_paper)
        records.append(rec)
    return records


def run(args) -> int:
    from .cmd_theory import format_table  # one table formatter for both commands

    records = table1_records(args.kappa)
    if args.json:
        print(json_text(records))
        return 0
    print("Theory for the 24 rows of Table I (Yuste, Gomez Gonzalez & Garzo), d = 3, chi = chi0 = 1.")
    print("Omega: Eq. (Omegafinal) of Yuste et al., arXiv:2505.02777; paper: the Omega column of "
          "Table I; l_e/l0: first/second Sonine\n"
          "(Eq. ell2lambdaKTb with the factor m/m0, see theory.sonine) and random walk with "
          f"kappa = {args.kappa:g} (Eq. ele2pb).\n")
    print(format_table(records, COLUMNS))
    diff = np.array([r["perseverance"] - r["omega_paper"] for r in records])
    print(f"\nmax |Omega - paper| over the 24 rows: {np.abs(diff).max():.2e} (paper prints 4 decimals)")
    print("\nDSMC rows printed in the paper (m0/m = sigma0/sigma = 1, alpha = alpha0): c_{k+1}/c_k vs Omega")
    for row in TABLE1_COMPLETE_ROWS:
        om = float(theory.perseverance(row["alpha"], row["alpha0"], row["mass_ratio"], row["size_ratio"]))
        ratios = "  ".join(f"{r:.3f}({round(se * 1000):d})" for r, se in zip(row["ratios"], row["ratios_se"]))
        print(f"  alpha = {row['alpha']:.1f}:  {ratios}   Omega = {om:.4f}")
    print("The DSMC columns of the other 20 rows are held out of the reference on purpose "
          "(measure them with hcs-tracer dsmc).")
    if not args.theory_only:
        _dsmc_check(args.seed)
    return 0


def _dsmc_check(seed: int) -> None:
    """Measure the alpha = 0.8 row with DSMC and compare with the paper and Omega."""
    from hcs_tracer.points import dsmc_point

    row = next(r for r in TABLE1_COMPLETE_ROWS
               if all(r[k] == v for k, v in DEMO_ROW.items()))
    print(f"\nDSMC of the row alpha = alpha0 = {DEMO_ROW['alpha']}, m0/m = sigma0/sigma = 1: "
          f"{DEMO_TRACER_COLLISIONS:.0e} tracer collisions, {DEMO_REPLICAS} replicas "
          f"(hcs-tracer dsmc --alpha {DEMO_ROW['alpha']} --tracer-collisions "
          f"{DEMO_TRACER_COLLISIONS:.0e} --replicas {DEMO_REPLICAS} --seed {seed})", flush=True)
    out = dsmc_point(**DEMO_ROW, tracer_collisions=DEMO_TRACER_COLLISIONS, replicas=DEMO_REPLICAS,
                    seed=seed, quiet=False)
    omega = out["theory"]["perseverance"]
    print(f"  {'':10s} {'DSMC (this run)':>17s} {'paper':>10s} {'Omega':>8s}")
    for k in range(4):
        paper = f"{row['ratios'][k]:.3f}({round(row['ratios_se'][k] * 1000):d})"
        print(f"  c{k + 2}/c{k + 1}      {out['ratios'][k]:9.4f} ± {out['ratios_se'][k]:.4f} "
              f"{paper:>10s} {omega:8.4f}")
    print(f"  MSD/N<r2>  {out['msd_per_collision']:9.4f} ± {out['msd_per_collision_se']:.4f} "
          f"{'':>10s} {out['theory']['msd_per_collision']:8.4f}  (= 1/(1-Omega))")
    print(f"  wall time {out['wall_seconds']:.1f} s, {out['collisions_per_second'] / 1e6:.2f} M "
          "collisions/s per core (gas + tracer)")
