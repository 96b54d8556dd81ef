#!/usr/bin/env python
"""Cross-check of the two simulators: event-driven MD against DSMC at low density.

For the four complete rows of Table I (alpha = alpha0 = 0.4, 0.6, 0.8, 1 with
m0/m = sigma0/sigma = 1) and for m0/m = 2 and sigma0/sigma = 1/2 at
alpha = alpha0 = 0.8, both simulators measure the ratios c2/c1 ... c5/c4 of
the reduced collisional series and the MSD per collision sum_k c_k
(Eq. ell2redSer).  They should agree within the combined standard error once
EDMD is dilute: DSMC solves the Boltzmann(-Lorentz) equation (n -> 0), EDMD
is a real gas at density n, so with several densities the EDMD values are
extrapolated to n = 0 by a weighted linear fit in n.

Next to them: the perseverance Omega (theory.perseverance, Eq. Omegafinal)
and 1/(1 - Omega), the theory's c_{k+1}/c_k and MSD per collision.

Usage::

    python validation/edmd_vs_dsmc.py --quick          # smoke test (1-2 minutes), not judged
    python validation/edmd_vs_dsmc.py                  # full: 3 densities -> n = 0
    python validation/edmd_vs_dsmc.py --density 0.01 --replicas 10 --tracer-collisions 1e6

Writes validation/results/edmd_vs_dsmc{_quick}.{md,csv,json,png}.
Exit status 1 if some |EDMD - DSMC| exceeds --tolerance combined SEs (full
mode only) or a value is not finite; 2 for invalid options.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import functools
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

import theory
from analysis import ReplicaEnsemble
from edmd.dilute_limit import extrapolate_to_zero
from edmd.point import STABLE_BOX_FRACTION, particles_for_box_fraction
from hcs_tracer import __version__
from hcs_tracer.cmd_compare import z_score
from hcs_tracer.pool import run_replicas

RESULTS = Path(__file__).resolve().parent / "results"

# (alpha, alpha0, mass_ratio, size_ratio)
CASES = [
    (0.4, 0.4, 1.0, 1.0),
    (0.6, 0.6, 1.0, 1.0),
    (0.8, 0.8, 1.0, 1.0),
    (1.0, 1.0, 1.0, 1.0),
    (0.8, 0.8, 2.0, 1.0),
    (0.8, 0.8, 1.0, 0.5),
]
N_RATIOS = 4  # c2/c1 ... c5/c4
QUANTITIES = [f"c{k + 1}/c{k}" for k in range(1, N_RATIOS + 1)] + ["msd_per_collision"]


# ----------------------------------------------------------------------------
# The two simulators, one replica each (module-level functions: picklable)
# ----------------------------------------------------------------------------

def dsmc_parameters(case, args):
    import dsmc

    tracers = int(min(10000, max(10, args.dsmc_tracer_collisions // (10 * (args.max_lag + 1)))))
    return dsmc.DSMCParameters(alpha=case[0], alpha0=case[1], mass_ratio=case[2],
                               size_ratio=case[3], gas_particles=args.dsmc_gas_particles,
                               tracers=tracers, max_lag=args.max_lag,
                               msd_max_collisions=args.max_lag)


def run_dsmc_replica(replica, seed, progress, *, params, tracer_collisions):
    """One DSMC replica: (accumulator, scalars)."""
    import dsmc

    acc, scalars = dsmc.simulate(params, seed, tracer_collisions, progress)
    acc.finish()
    return acc, scalars


def edmd_parameters(case, density, n_particles, args):
    """EDMDParameters of one point; each tracer gets >= 2 (K+1) counted collisions."""
    import edmd

    def make(tracer_collisions):
        # real tracer spheres at the fraction of --tracer-fraction (the mixture this
        # cross-check was made with; test particles are EDMDParameters' default)
        return edmd.EDMDParameters.from_fraction(
            case[0], case[1], case[2], case[3], particles=int(n_particles),
            tracer_fraction=args.tracer_fraction, tracer_model="real", density=float(density),
            tracer_collisions=int(tracer_collisions), equilibration=args.transient, tc=args.tc,
            max_lag=args.max_lag, msd_max_collisions=args.max_lag)

    p = make(args.tracer_collisions)
    need = 2 * (args.max_lag + 1) * p.tracers
    return p if p.tracer_collisions >= need else make(need)


def run_edmd_replica(replica, seed, progress, *, params):
    """One EDMD replica: (accumulator, scalars)."""
    import edmd

    res = edmd.simulate(params, seed, progress)
    res.accumulator.finish()
    return res.accumulator, res.scalars


# ----------------------------------------------------------------------------
# Geometry of the EDMD box
# ----------------------------------------------------------------------------

def packing_fraction(density):
    return math.pi * density / 6.0


def enskog_chi(density):
    """Carnahan-Starling contact value chi = (1 - phi/2)/(1 - phi)^3 ~ 1 + 5 phi/2."""
    from edmd import carnahan_starling_chi

    return float(carnahan_starling_chi(packing_fraction(density)))


def edmd_particles(alpha, density, box_fraction, max_particles, min_particles):
    """N for a box L = box_fraction * L_c(alpha): edmd.point.particles_for_box_fraction,
    with the remedy in this script's options.  Returns (N, L, L/l, L/L_c)."""
    try:
        return particles_for_box_fraction(alpha, density, box_fraction, max_particles,
                                          min_particles)
    except ValueError as exc:
        raise ValueError(f"{exc}: lower --min-particles or raise the density") from None


# ----------------------------------------------------------------------------
# Statistics
# ----------------------------------------------------------------------------

def ensemble_values(accumulators):
    """{quantity: (value, se)} from replica accumulators (jackknife SEs)."""
    ens = ReplicaEnsemble(accumulators)
    r, r_se = ens.estimate("ratios")
    m, m_se = ens.estimate("msd_per_collision")
    out = {q: (float(r[i]), float(r_se[i])) for i, q in enumerate(QUANTITIES[:N_RATIOS])}
    out["msd_per_collision"] = (float(m), float(m_se))
    out["tracer_collisions"] = int(sum(a.n_collisions for a in accumulators))
    return out


def theory_values(case, max_lag):
    """Omega for every ratio, 1/(1 - Omega) for the MSD per collision; and the
    latter truncated like the measurement, sum_{k=1}^{K} Omega^(k-1)."""
    omega = float(theory.perseverance(*case))
    out = {q: omega for q in QUANTITIES[:N_RATIOS]}
    out["msd_per_collision"] = float(theory.msd_per_collision(omega))
    truncated = dict(out)
    truncated["msd_per_collision"] = float(np.sum(theory.collisional_series(
        np.arange(1, max_lag + 1), omega)))
    return omega, out, truncated


def sub_seed(seed, *keys):
    """Independent integer seed for one (method, case, density) stream."""
    ss = np.random.SeedSequence([int(seed), *[int(k) for k in keys]])
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


# ----------------------------------------------------------------------------
# Driver
# ----------------------------------------------------------------------------

def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="CI size: one density, few replicas and collisions (about a minute)")
    p.add_argument("--density", type=float, nargs="+", default=None,
                   help="EDMD number densities n sigma^3; several -> linear extrapolation to n = 0 "
                        "(default: 0.01 0.02 0.04; quick: 0.04)")
    p.add_argument("--replicas", type=int, default=None, help="replicas per method and point "
                   "(default 10)")
    p.add_argument("--tracer-collisions", type=float, default=None,
                   help="counted tracer collisions per replica (default 3e5; quick 1e4)")
    p.add_argument("--dsmc-tracer-collisions", type=float, default=None,
                   help="DSMC counted tracer collisions per replica (default: as "
                        "--tracer-collisions; quick 1e5, DSMC is cheap)")
    p.add_argument("--max-lag", type=int, default=None,
                   help="K of the collisional series, MSD per collision = sum_{k<=K} c_k "
                        "(default 30; quick 10)")
    p.add_argument("--tracer-fraction", type=float, default=None,
                   help="EDMD tracers per particle when the tracer differs from the gas "
                        "(default 0.05; quick 0.2, which is no longer the tracer limit)")
    p.add_argument("--transient", type=float, default=20.0,
                   help="EDMD collisions per particle discarded before counting")
    p.add_argument("--tc", type=float, default=1e-4,
                   help="EDMD TC-model time in mean free times (guards against inelastic "
                        "collapse; 0 = off)")
    p.add_argument("--dsmc-gas-particles", type=int, default=None,
                   help="DSMC gas particles (default 20000; quick 2000)")
    p.add_argument("--box-fraction", type=float, default=STABLE_BOX_FRACTION,
                   help="EDMD box edge as a fraction of L_c(alpha) (must be < 1)")
    p.add_argument("--max-particles", type=int, default=None,
                   help="cap on EDMD N (default 20000; quick 1500)")
    p.add_argument("--min-particles", type=int, default=500, help="floor on EDMD N")
    p.add_argument("--cases", type=str, default=None,
                   help="subset of cases as 'a,a0,m,s;...' (default: the four complete Table I "
                        "rows, and m0/m = 2 and sigma0/sigma = 1/2 at alpha = alpha0 = 0.8)")
    p.add_argument("--seed", type=int, default=20240521)
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--tolerance", type=float, default=4.0,
                   help="agreement threshold in combined standard errors")
    p.add_argument("--output", type=Path, default=None,
                   help="output stem (default validation/results/edmd_vs_dsmc[_quick])")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--reuse-edmd", type=Path, default=None, metavar="RESULTS.json",
                   help="take the EDMD values from an earlier run's JSON (same EDMD options "
                        "required) and run only the DSMC side, e.g. after a DSMC change")
    args = p.parse_args(argv)
    quick = args.quick
    if args.density is None:
        args.density = [0.04] if quick else [0.01, 0.02, 0.04]
    if args.replicas is None:
        args.replicas = 10
    if args.tracer_collisions is None:
        args.tracer_collisions = 1e4 if quick else 3e5
    if args.tracer_fraction is None:
        args.tracer_fraction = 0.2 if quick else 0.05
    if args.max_lag is None:
        args.max_lag = 10 if quick else 30
    if args.dsmc_gas_particles is None:
        args.dsmc_gas_particles = 2000 if quick else 20000
    if args.max_particles is None:
        args.max_particles = 1500 if quick else 20000
    if args.output is None:
        args.output = RESULTS / ("edmd_vs_dsmc_quick" if quick else "edmd_vs_dsmc")
    if args.cases is None:
        args.cases = CASES
    else:
        args.cases = [tuple(float(x) for x in c.split(",")) for c in args.cases.split(";")]
        for c in args.cases:
            if len(c) != 4:
                raise ValueError(f"--cases entries need 4 numbers a,a0,m,s; got {c}")
    for c in args.cases:
        theory.validate_parameters(*c)
    if any(n <= 0 or n > 0.2 for n in args.density):
        raise ValueError(f"--density values must be in (0, 0.2], got {args.density}")
    if len(set(args.density)) != len(args.density):
        raise ValueError(f"--density values must be distinct, got {args.density}")
    if args.replicas < 2:
        raise ValueError(f"--replicas must be >= 2 (jackknife), got {args.replicas}")
    if not 0 < args.box_fraction < 1:
        raise ValueError(f"--box-fraction must be in (0, 1), got {args.box_fraction}")
    if args.max_lag < N_RATIOS + 1:
        raise ValueError(f"--max-lag must be >= {N_RATIOS + 1}, got {args.max_lag}")
    args.tracer_collisions = int(args.tracer_collisions)
    if args.dsmc_tracer_collisions is None:
        args.dsmc_tracer_collisions = 1e5 if quick else args.tracer_collisions
    args.dsmc_tracer_collisions = int(args.dsmc_tracer_collisions)
    if args.tracer_collisions < 1 or args.dsmc_tracer_collisions < 1:
        raise ValueError("--tracer-collisions and --dsmc-tracer-collisions must be >= 1")
    return args


def _scalar_mean(scalars, key):
    vals = [float(sc[key]) for sc in scalars if sc.get(key) is not None]
    return float(np.mean(vals)) if vals else math.nan


def warm_up():
    """Compile (or load) both simulators' Numba kernels once in the parent process.

    The replica workers are forked from it, so they inherit the compiled
    kernels instead of each compiling them again.
    """
    import dsmc
    import edmd

    t0 = time.perf_counter()
    dsmc.simulate(dsmc.DSMCParameters(alpha=0.8, alpha0=0.8, gas_particles=200, tracers=10,
                                      max_lag=2, msd_max_collisions=2), 1, 100)
    for m in (1.0, 2.0):
        edmd.simulate(edmd.EDMDParameters.from_fraction(
            0.8, 0.8, m, particles=200, tracer_fraction=0.1, tracer_model="real", density=0.05,
            tracer_collisions=400, equilibration=1.0, max_lag=2, msd_max_collisions=2), 1)
    status(f"kernels ready ({time.perf_counter() - t0:.1f} s)")


def plan(args):
    """One line per EDMD point: the system it will simulate (stderr)."""
    for case in args.cases:
        for n in args.density:
            n_part, _, box_ell, box_lc = edmd_particles(
                case[0], n, args.box_fraction, args.max_particles, args.min_particles)
            ep = edmd_parameters(case, n, n_part, args)
            status(f"plan: EDMD {case_label(case)} n={n:g}: N={n_part}, tracers={ep.tracers}, "
                   f"L/l={box_ell:.1f}, L/L_c={box_lc:.2f}, {ep.tracer_collisions:.3g} tracer "
                   f"collisions x {args.replicas} replicas")


# The options that fix the EDMD side of the comparison (--reuse-edmd checks them).
EDMD_OPTIONS = ("density", "replicas", "tracer_collisions", "max_lag", "tracer_fraction",
                "transient", "tc", "box_fraction", "max_particles", "min_particles", "seed")


def reused_edmd(args):
    """{(case label, density): (EDMD values as ensemble_values gives them, system row)}."""
    old = json.loads(Path(args.reuse_edmd).read_text())
    opts = old["options"]
    differ = [k for k in EDMD_OPTIONS if opts.get(k) != getattr(args, k)]
    if [list(map(float, c)) for c in opts["cases"]] != [list(map(float, c)) for c in args.cases]:
        differ.append("cases")
    if differ:
        raise ValueError(f"--reuse-edmd {args.reuse_edmd}: its EDMD options differ in "
                         f"{', '.join(differ)}; run with the same options or without reuse")
    out = {}
    for system in old["edmd_systems"]:
        key = (system["case"], float(system["density"]))
        values = {p["quantity"]: (p["edmd"], p["edmd_se"]) for p in old["edmd_per_density"]
                  if p["case"] == key[0] and float(p["density"]) == key[1]}
        values["tracer_collisions"] = system["tracer_collisions_per_replica"] * opts["replicas"]
        out[key] = (values, system)
    return out, old["header"]


def run(args):
    reused = None
    if args.reuse_edmd is not None:
        reused, _ = reused_edmd(args)
    warm_up()
    rows = []           # one per (case, quantity)
    per_density = []    # one per (case, density, quantity): the raw EDMD values
    setups = []         # one per (case, density): the EDMD system and its diagnostics
    timing = {"dsmc": 0.0, "edmd": 0.0}
    for ic, case in enumerate(args.cases):
        label = case_label(case)
        dp = dsmc_parameters(case, args)
        t0 = time.perf_counter()
        out = run_replicas(
            functools.partial(run_dsmc_replica, params=dp,
                              tracer_collisions=args.dsmc_tracer_collisions),
            args.replicas, sub_seed(args.seed, 0, ic), workers=args.workers,
            total=args.replicas * args.dsmc_tracer_collisions, desc=f"DSMC {label}",
            quiet=args.quiet)
        timing["dsmc"] += time.perf_counter() - t0
        dsmc = ensemble_values([acc for acc, _ in out])
        status(f"DSMC {label}: {time.perf_counter() - t0:.1f} s")

        edmd_by_n = []
        for idn, n in enumerate(args.density):
            if reused is not None:
                values, system = reused[(label, n)]
                edmd_by_n.append(values)
                setups.append(system)
                continue
            n_part, box, box_ell, box_lc = edmd_particles(
                case[0], n, args.box_fraction, args.max_particles, args.min_particles)
            ep = edmd_parameters(case, n, n_part, args)
            t0 = time.perf_counter()
            out = run_replicas(
                functools.partial(run_edmd_replica, params=ep), args.replicas,
                sub_seed(args.seed, 1, ic, idn), workers=args.workers,
                total=args.replicas * ep.tracer_collisions,
                desc=f"EDMD {label} n={n:g} N={n_part}", quiet=args.quiet)
            dt = time.perf_counter() - t0
            timing["edmd"] += dt
            status(f"EDMD {label} n={n:g} N={n_part}: {dt:.1f} s")
            edmd_by_n.append(ensemble_values([acc for acc, _ in out]))
            sc = [s for _, s in out]
            setups.append(dict(
                case=label, density=n, particles=n_part, tracers=ep.tracers,
                box=ep.box_length, box_over_mean_free_path=ep.box_length / ep.mean_free_path,
                box_over_critical_length=ep.box_length / ep.critical_length,
                packing_fraction=ep.packing_fraction, chi=enskog_chi(n),
                gas_collision_frequency_ratio=_scalar_mean(sc, "gas_collision_frequency_ratio"),
                compressibility_factor=_scalar_mean(sc, "compressibility_factor"),
                clustering_warnings=int(sum(bool(s.get("clustering_warning")) for s in sc)),
                tc_elastic_collisions=int(sum(s.get("tc_elastic_collisions", 0) for s in sc)),
                tracer_collisions_per_replica=ep.tracer_collisions,
                collisions=int(sum(s["collisions"] for s in sc)), wall_seconds=dt,
                collisions_per_second=_scalar_mean(sc, "collisions_per_second")))

        omega, th, th_k = theory_values(case, args.max_lag)
        for q in QUANTITIES:
            vals = [e[q][0] for e in edmd_by_n]
            ses = [e[q][1] for e in edmd_by_n]
            for n, v, se in zip(args.density, vals, ses):
                per_density.append(dict(case=label, quantity=q, density=n, edmd=v, edmd_se=se))
            e0, e0_se, slope, slope_se = extrapolate_to_zero(args.density, vals, ses)
            d, d_se = dsmc[q]
            rows.append(dict(
                alpha=case[0], alpha0=case[1], mass_ratio=case[2], size_ratio=case[3],
                case=label, quantity=q, dsmc=d, dsmc_se=d_se, edmd=e0, edmd_se=e0_se,
                edmd_density=0.0 if len(args.density) > 1 else args.density[0],
                edmd_slope=slope, edmd_slope_se=slope_se, theory=th[q],
                theory_truncated=th_k[q], omega=omega,
                z=z_score(e0, e0_se, d, d_se),
                dsmc_tracer_collisions=dsmc["tracer_collisions"],
                edmd_tracer_collisions=sum(e["tracer_collisions"] for e in edmd_by_n)))
    return rows, per_density, setups, timing


def status(msg):
    print(f"[{_dt.datetime.now():%H:%M:%S}] {msg}", file=sys.stderr, flush=True)


def case_label(case):
    a, a0, m, s = case
    if a == a0:
        return f"a=a0={a:g} m0/m={m:g} s0/s={s:g}"
    return f"a={a:g} a0={a0:g} m0/m={m:g} s0/s={s:g}"


def density_note(args):
    if len(args.density) > 1:
        return ("EDMD extrapolated to n sigma^3 = 0 by a weighted linear fit over n sigma^3 = "
                + ", ".join(f"{n:g}" for n in args.density))
    n = args.density[0]
    return (f"EDMD at n sigma^3 = {n:g} (packing fraction {packing_fraction(n):.4f}, "
            f"Enskog chi = {enskog_chi(n):.4f}); not extrapolated: expect O(n) differences")


def markdown(rows, setups, args, timing, header):
    lines = [f"# EDMD vs DSMC cross-check{' (quick)' if args.quick else ''}", "", header, "",
             density_note(args) + ".", "",
             f"Replicas {args.replicas} per method and point; counted tracer collisions per "
             f"replica: DSMC {args.dsmc_tracer_collisions:.3g} ({args.dsmc_gas_particles} gas "
             f"particles), EDMD {args.tracer_collisions:.3g} (at least 2(K+1) per tracer); K = "
             f"{args.max_lag}; SE = jackknife over replicas; "
             "z = (EDMD - DSMC)/sqrt(SE_EDMD^2 + SE_DSMC^2). Theory: Omega for c_{k+1}/c_k, "
             "1/(1 - Omega) for the MSD per collision.", "",
             "| case | quantity | DSMC | EDMD | theory | z |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['quantity']} | {r['dsmc']:.4f} ± {r['dsmc_se']:.4f} | "
                     f"{r['edmd']:.4f} ± {r['edmd_se']:.4f} | {r['theory']:.4f} | {r['z']:+.2f} |")
    lines += ["", "EDMD systems (ν/ν_M: measured gas collision frequency over the dilute "
              "Maxwellian one, ≈ χ times (1 - a2/16); Z: compressibility factor):", "",
              "| case | n σ³ | N | tracers | L/ℓ | L/L_c | φ | χ (CS) | ν/ν_M | Z | "
              "tracer coll./replica | coll./s | clustering warnings |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in setups:
        lines.append(f"| {s['case']} | {s['density']:g} | {s['particles']} | {s['tracers']} | "
                     f"{s['box_over_mean_free_path']:.2f} | {s['box_over_critical_length']:.3f} | "
                     f"{s['packing_fraction']:.4f} | {s['chi']:.4f} | "
                     f"{s['gas_collision_frequency_ratio']:.4f} | {s['compressibility_factor']:.4f} | "
                     f"{s['tracer_collisions_per_replica']:.3g} | {s['collisions_per_second']:.3g} | "
                     f"{s['clustering_warnings']} |")
    zs = np.array([r["z"] for r in rows])
    lines += ["", f"max |z| = {np.nanmax(np.abs(zs)):.2f}; |z| > 2: {int(np.sum(np.abs(zs) > 2))} "
              f"of {zs.size}; |z| > {args.tolerance:g}: {int(np.sum(np.abs(zs) > args.tolerance))}.",
              f"Wall time: DSMC {timing['dsmc']:.1f} s, EDMD {timing['edmd']:.1f} s."]
    return "\n".join(lines) + "\n"


def print_table(rows, args):
    print(density_note(args))
    h = f"{'case':<36} {'quantity':<18} {'DSMC':>17} {'EDMD':>17} {'theory':>8} {'z':>6}"
    print(h)
    print("-" * len(h))
    for r in rows:
        print(f"{r['case']:<36} {r['quantity']:<18} {r['dsmc']:8.4f} ±{r['dsmc_se']:7.4f} "
              f"{r['edmd']:8.4f} ±{r['edmd_se']:7.4f} {r['theory']:8.4f} {r['z']:+6.2f}")


def figure(rows, per_density, path, args):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(r["case"] for r in rows))
    panels = len(cases) + 2
    ncols = 4
    nrows = math.ceil(panels / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 3.0 * nrows), squeeze=False)
    axes = axes.ravel()
    k = np.arange(1, N_RATIOS + 1)
    for ax, case in zip(axes, cases):
        rr = [r for r in rows if r["case"] == case and r["quantity"] != "msd_per_collision"]
        ax.errorbar(k - 0.08, [r["dsmc"] for r in rr], [r["dsmc_se"] for r in rr], fmt="o",
                    label="DSMC", capsize=2)
        ax.errorbar(k + 0.08, [r["edmd"] for r in rr], [r["edmd_se"] for r in rr], fmt="s",
                    mfc="none", label="EDMD", capsize=2)
        ax.axhline(rr[0]["omega"], color="k", lw=1, ls="--", label="Ω")
        ax.set_title(case, fontsize=8)
        ax.set_xticks(k)
        ax.set_xlabel("k")
        ax.set_ylabel("$c_{k+1}/c_k$")
    axes[0].legend(fontsize=7)

    ax = axes[len(cases)]
    rm = [r for r in rows if r["quantity"] == "msd_per_collision"]
    x = np.arange(len(rm))
    ax.errorbar(x - 0.1, [r["dsmc"] for r in rm], [r["dsmc_se"] for r in rm], fmt="o", label="DSMC",
                capsize=2)
    ax.errorbar(x + 0.1, [r["edmd"] for r in rm], [r["edmd_se"] for r in rm], fmt="s", mfc="none",
                label="EDMD", capsize=2)
    ax.plot(x, [r["theory"] for r in rm], "k_", ms=14, label="1/(1-Ω)")
    ax.set_xticks(x)
    ax.set_xticklabels([f"{r['alpha']:g}/{r['mass_ratio']:g}/{r['size_ratio']:g}" for r in rm],
                       rotation=45, fontsize=7)
    ax.set_xlabel("α / m0/m / σ0/σ")
    ax.set_ylabel(r"$\langle R_N^2\rangle/(N\langle r^2\rangle)$")
    ax.legend(fontsize=7)

    # EDMD - DSMC of c2/c1 against density, with the fit to n = 0
    ax = axes[len(cases) + 1]
    dens = np.array(args.density)
    grid = np.linspace(0.0, dens.max() * 1.05, 50)
    for i, case in enumerate(cases):
        row = next(r for r in rows if r["case"] == case and r["quantity"] == "c2/c1")
        pts = [p for p in per_density if p["case"] == case and p["quantity"] == "c2/c1"]
        off = (i - len(cases) / 2) * dens.max() * 0.012
        line = ax.errorbar([p["density"] + off for p in pts],
                           [p["edmd"] - row["dsmc"] for p in pts],
                           [math.hypot(p["edmd_se"], row["dsmc_se"]) for p in pts], fmt="s",
                           mfc="none", capsize=2, label=case)
        if len(dens) > 1:
            ax.plot(grid, row["edmd"] + row["edmd_slope"] * grid - row["dsmc"], lw=1,
                    color=line[0].get_color())
            ax.errorbar([0.0 + off], [row["edmd"] - row["dsmc"]],
                        [math.hypot(row["edmd_se"], row["dsmc_se"])], fmt="o",
                        color=line[0].get_color(), capsize=2)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel(r"$n\sigma^3$")
    ax.set_ylabel(r"$c_2/c_1$: EDMD $-$ DSMC")
    ax.set_xlim(-0.05 * dens.max(), 1.15 * dens.max())
    ax.legend(fontsize=5)
    for a in axes[panels:]:
        a.set_visible(False)
    fig.suptitle(density_note(args), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    try:
        args = parse_args(argv)
        if args.reuse_edmd is not None:
            reused_edmd(args)
        plan(args)
    except (ValueError, OSError, KeyError) as exc:
        print(f"edmd_vs_dsmc: {exc}", file=sys.stderr)
        return 2
    t_start = time.perf_counter()
    rows, per_density, setups, timing = run(args)
    wall = time.perf_counter() - t_start
    load = os.getloadavg()
    header = (f"hcs-tracer {__version__}, {_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC, "
              f"seed {args.seed}, command `{' '.join(sys.argv)}`, {platform.node()} "
              f"({os.cpu_count()} cores, load average {load[0]:.1f} at the end), wall {wall:.0f} s")
    if args.reuse_edmd is not None:
        header += (f". EDMD values reused from `{args.reuse_edmd}` (its run: "
                   f"{reused_edmd(args)[1]}); only the DSMC side was run now")
    print_table(rows, args)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    stem = args.output
    md = markdown(rows, setups, args, timing, header)
    stem.with_suffix(".md").write_text(md)
    with open(stem.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    stem.with_suffix(".json").write_text(json.dumps(
        dict(header=header, density_note=density_note(args), rows=rows, edmd_per_density=per_density,
             edmd_systems=setups, timing_s=timing,
             options={k: (v if not isinstance(v, Path) else str(v)) for k, v in vars(args).items()}),
        indent=1, default=float))
    figure(rows, per_density, stem.with_suffix(".png"), args)
    zs = np.abs([r["z"] for r in rows])
    print(md.splitlines()[-2])
    print(f"wrote {stem.with_suffix('.md')}, .csv, .json, .png")
    if not np.all(np.isfinite(zs)):
        print("some comparisons are not finite (too few collisions per tracer for K?)",
              file=sys.stderr)
        return 1
    bad = int(np.sum(zs > args.tolerance))
    if bad and not args.quick:
        print(f"{bad} comparison(s) differ by more than {args.tolerance:g} combined SE",
              file=sys.stderr)
        return 1
    if bad:
        print(f"quick mode (smoke test at n = {args.density[0]:g}, not judged): {bad} "
              f"comparison(s) beyond {args.tolerance:g} combined SE", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
