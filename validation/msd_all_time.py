"""The MSD at all times: <R^2(t)> and <N(t)> in physical HCS time from DSMC against the paper's
all-time approximation <R^2(t)> ~ <R^2_N> at N = s0(t) (Eqs. x, MSDRWNfinita, s0t), the
local slope against the regimes of Sec. IV C, and <R^2_N> against N (Eqs. MSDRWNfinita, Nsmall).

    .venv/bin/python validation/msd_all_time.py            # 4 replicas a point (~15 min)
    .venv/bin/python validation/msd_all_time.py --quick    # smoke run (make validate)

Three points chosen to show the regimes (times in units of the gas's mean free time tau(0) at
t = 0; tau0(0) is the tracer's, t_n~ the time of n~ = -1/ln(Omega) collisions, t_zeta Haff's):
  diffusive     alpha = alpha0 = 0.998, m0 = m, sigma0 = sigma: t_n~ ~ 1 << t << t_zeta ~ 1500,
                a window of normal diffusion <R^2> ~ t before the ln t regime;
  log-ballistic alpha = alpha0 = 0.1, m0/m = 2, sigma0/sigma = 1/2 (a heavy small tracer at
                strong inelasticity): t_zeta ~ 6 << t << t_n~ ~ 1600, straight in N while
                N ~ ln t, so <R^2> ~ ln^2 t;
  elastic       alpha = alpha0 = 1 (the control): ballistic, then normal diffusion for ever.
Each point: one `hcs-tracer dsmc --msd-times` run and, where EDMD is physical (the diffusive
and elastic points), one `hcs-tracer edmd --msd-times` run of the equal tracer at n sigma^3 =
0.01 (its <R^2(t)> in units of the Enskog mean free path ell/chi, its time in the Enskog
tau(0): the Enskog gas is the Boltzmann gas with every rate times chi).  Not at alpha = 0.1:
there EDMD ends in inelastic collapse (1000 spheres at n sigma^3 = 0.01 collapse after ~3000
MD time units, before T_MAX; the box, 3.3 ell, is below L_c = 14 ell, so it is not the
shear instability) and the TC model that would prevent it changes the dynamics.  Writes
validation/results/msd_all_time[_quick].{json,png}; the JSON holds every curve of the figure
and, per point, where the measured <R^2(t)> and Eq. (x) evaluated at the measured <N(t)>
(with the measured MSD per collision) agree within 5 %: the approximation N = <N(t)>, which
neglects the spread of N(t), fails where they do not.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
sys.path.insert(0, os.path.join(HERE, "..", "src"))

import theory  # noqa: E402
from analysis.json_values import jsonable  # noqa: E402
from dsmc.simulation import NU_MAXWELL  # noqa: E402
from hcs_tracer import __version__  # noqa: E402
from hcs_tracer.points import dsmc_point  # noqa: E402

# name: (alpha, m0/m, sigma0/sigma, T_MAX in tau(0), tracers, gas particles); the diffusive
# point's time run has s0(T_MAX) ~ 4600 collisions per tracer: fewer tracers and gas there
POINTS = {
    "diffusive": (0.998, 1.0, 1.0, 3e4, 1000, 5000),
    "log-ballistic": (0.1, 2.0, 0.5, 1e7, 2000, 20000),
    "elastic": (1.0, 1.0, 1.0, 1e3, 2000, 20000),
}
QUICK = dict(replicas=2, tracers=300, gas=3000)
# EDMD: the points where it is physical, its spheres and density (L = 46 sigma = 2 ell < L_c)
EDMD_POINTS = ("diffusive", "elastic")
EDMD_PARTICLES = {"full": 1000, "quick": 300}
EDMD_DENSITY = 0.01
T_MIN = 1e-3
PER_DECADE = 5
AGREEMENT = 0.05        # |measured/Eq. x - 1| below this: N = <N(t)> holds
REGIME_COLOURS = {"pre-collisional": "#dddddd", "ballistic": "#fde0c5", "diffusive": "#c9e7c9",
                  "log-ballistic": "#f7c6d9", "subdiffusive": "#cfd8f0"}


def run_point(name, alpha, m0, s0, t_max, *, replicas, tracers, gas, seed, workers):
    from dsmc.point import point_parameters, time_run_collisions
    from hcs_tracer.point_options import parse_msd_times

    msd_times = parse_msd_times(f"{T_MIN:g}:{t_max:g}:{PER_DECADE}")
    probe = point_parameters(alpha, alpha, m0, s0, tracer_collisions=10 ** 12, replicas=replicas,
                             tracers=tracers, gas_particles=gas, msd_times=msd_times)
    span = max(probe.max_lag, probe.msd_max_collisions) + 1
    quota = int(max(3 * span, math.ceil(1.2 * time_run_collisions(probe))))
    t0 = time.process_time()
    out = dsmc_point(alpha, alpha, m0, s0, tracer_collisions=quota * tracers * replicas,
                     replicas=replicas, seed=seed, workers=workers, quiet=True,
                     tracers=tracers, gas_particles=gas, msd_times=msd_times)
    out["validation_process_seconds"] = time.process_time() - t0
    return out


def run_edmd_point(alpha, m0, s0, t_max, *, replicas, particles, seed, workers):
    """One `hcs-tracer edmd --msd-times` run of the equal tracer (every sphere a tracer) with
    a counted run of 1.2 s0(T_MAX) collisions per tracer (the budget rule asks for >= 1)."""
    from edmd import EDMDParameters
    from hcs_tracer.point_options import parse_msd_times
    from hcs_tracer.points import edmd_point

    msd_times = parse_msd_times(f"{T_MIN:g}:{t_max:g}:{PER_DECADE}")
    quota = int(max(64, math.ceil(1.2 * float(theory.tracer_collisions(t_max, alpha, alpha,
                                                                        m0, s0)))))
    p = EDMDParameters(alpha, alpha, m0, s0, gas_particles=particles, density=EDMD_DENSITY,
                       tracer_collisions=quota * particles, max_lag=16, msd_max_collisions=32,
                       msd_times=msd_times)
    t0 = time.process_time()
    out = edmd_point(p, replicas, seed, workers=workers, quiet=True)
    out["validation_process_seconds"] = time.process_time() - t0
    return out


def analyse_edmd(out, dsmc):
    """EDMD's curves in the Enskog units (ell/chi, tau(0) = 1/nu_E(0)) next to DSMC's, and z =
    (EDMD - DSMC)/(combined SE) of <R^2(t)> on the common grid."""
    from edmd import carnahan_starling_chi

    chi = float(carnahan_starling_chi(out["packing_fraction"]))
    r2 = np.array(out["msd_time"], dtype=float) * chi ** 2
    r2_se = np.array(out["msd_time_se"], dtype=float) * chi ** 2
    n = np.array(out["collisions_time"], dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (r2 - dsmc["msd_time"]) / np.hypot(r2_se, dsmc["msd_time_se"])
    return {"t": np.array(out["msd_time_grid"]), "msd_time": r2, "msd_time_se": r2_se,
            "collisions_time": n, "collisions_time_se": np.array(out["collisions_time_se"],
                                                                 dtype=float),
            "chi": chi, "density": out["density"], "particles": out["particles"],
            "replicas": out["replicas"], "z_vs_dsmc": z,
            "max_abs_z_vs_dsmc": float(np.nanmax(np.abs(z))),
            "core_seconds": out["core_seconds"]}


def analyse(name, out):
    """Every curve of one point's panels, and the numbers the report quotes."""
    a, m0, s0 = out["alpha"], out["mass_ratio"], out["size_ratio"]
    t = np.array(out["msd_time_grid"])
    r2 = np.array(out["msd_time"], dtype=float)
    r2_se = np.array(out["msd_time_se"], dtype=float)
    n = np.array(out["collisions_time"], dtype=float)
    n_var = np.array(out["collisions_time_variance"], dtype=float)
    rr = out["mean_square_free_path"]
    omega_th = float(theory.perseverance(a, a, m0, s0))
    # the measured MSD per collision 1/(1 - Omega_eff): Eq. MSDRWNfinita with it has the
    # measured large-N slope, so a mismatch with it is the N = <N(t)> approximation alone
    omega_eff = 1.0 - 1.0 / out["msd_per_collision"]
    scales = {k: float(v) for k, v in theory.msd_time_scales(a, a, m0, s0).items()}
    fine = np.geomspace(t[0], t[-1], 400)
    s0t = np.asarray(theory.tracer_collisions(fine, a, a, m0, s0))
    eq_x = np.asarray(theory.msd_all_time(fine, a, a, m0, s0))          # theory Omega, s0(t)
    eq_x_meas = np.asarray(theory.msd_after_collisions(n, omega_eff))    # measured <N(t)>
    v2 = 1.5 * out["msd_time_origin_temperature_ratio"] / m0 / NU_MAXWELL ** 2
    with np.errstate(divide="ignore", invalid="ignore"):   # <N(t)> = 0: no collision yet
        ratio = r2 / rr / eq_x_meas
        fano = n_var / n
    bad = np.flatnonzero(~(np.abs(ratio - 1) < AGREEMENT))
    last_bad = int(bad[-1]) if bad.size else -1
    slope = np.gradient(np.log(r2), np.log(t))
    slope_th = np.gradient(np.log(eq_x), np.log(fine))
    regimes = theory.msd_regime(fine, a, a, m0, s0)
    N = np.array(out["msd_grid"], dtype=float)
    window = np.array(out["msd_window"], dtype=float) * N
    window_se = np.array(out["msd_window_se"], dtype=float) * N
    return {
        "name": name, "alpha": a, "mass_ratio": m0, "size_ratio": s0,
        "replicas": out["replicas"], "tracers": out["parameters"]["tracers"],
        "gas_particles": out["parameters"]["gas_particles"], "seed": out["seed"],
        "omega_theory": omega_th, "omega_measured": out["perseverance"],
        "omega_effective": omega_eff, "msd_per_collision": out["msd_per_collision"],
        "mean_square_free_path": rr, "scales": scales,
        "origin_temperature_ratio": out["msd_time_origin_temperature_ratio"],
        "t": t, "msd_time": r2, "msd_time_se": r2_se, "collisions_time": n,
        "collisions_time_se": np.array(out["collisions_time_se"], dtype=float),
        "collisions_time_variance": n_var,
        "s0": np.asarray(theory.tracer_collisions(t, a, a, m0, s0)),
        "ballistic": v2 * t ** 2,
        "eq_x_measured_n": eq_x_meas * rr, "ratio_to_eq_x_measured_n": ratio,
        "local_slope": slope,
        "fine_t": fine, "fine_s0": s0t, "fine_eq_x": eq_x * rr, "fine_slope": slope_th,
        "fine_regime": list(regimes),
        "N": N, "msd_after_collisions": window, "msd_after_collisions_se": window_se,
        "agreement_tolerance": AGREEMENT,
        # the first grid time from which the ratio stays within the tolerance
        "agrees_from": float(t[last_bad + 1]) if last_bad + 1 < t.size else None,
        "ratio_at": {f"{x:g} tau0(0)": float(np.interp(np.log(x * scales["tau0"]), np.log(t),
                                                        ratio))
                     for x in (0.01, 0.1, 1.0, 3.0, 10.0, 30.0)},
        "ratio_at_t_min": float(ratio[0]),
        "fano_max": float(np.nanmax(fano)),
        "n_over_s0_late": float(n[-1] / np.asarray(theory.tracer_collisions(t[-1], a, a, m0,
                                                                             s0))),
        "core_seconds": out["core_seconds"],
        "time_run_tracer_collisions": out.get("msd_time_tracer_collisions"),
        "time_end": out.get("msd_time_end"),
    }


def draw(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = len(results)
    fig, axes = plt.subplots(rows, 4, figsize=(19, 4.3 * rows), squeeze=False)
    for row, r in zip(axes, results):
        sc = r["scales"]
        title = (f"{r['name']}: α = α0 = {r['alpha']:g}, m0/m = {r['mass_ratio']:g}, "
                 f"σ0/σ = {r['size_ratio']:g}")
        t, fine = r["t"], r["fine_t"]
        rr = r["mean_square_free_path"]

        def marks(ax):
            for key, label, ls, y in (("tau0", "τ0(0)", ":", 0.97), ("t_n", "t_ñ", "--", 0.88),
                                      ("t_zeta", "t_ζ", "-.", 0.79)):
                x = sc[key]
                if math.isfinite(x) and t[0] <= x <= t[-1]:
                    ax.axvline(x, color="0.3", ls=ls, lw=1)
                    ax.text(x, y, " " + label, transform=ax.get_xaxis_transform(),
                            va="top", fontsize=9, color="0.2")

        def shade(ax):
            reg = r["fine_regime"]
            start = 0
            for i in range(1, len(reg) + 1):
                if i == len(reg) or reg[i] != reg[start]:
                    ax.axvspan(fine[start], fine[min(i, len(fine) - 1)],
                               color=REGIME_COLOURS.get(reg[start], "white"), lw=0, zorder=0)
                    start = i

        ax = row[0]
        shade(ax)
        ax.errorbar(t, r["msd_time"] / rr, yerr=2 * r["msd_time_se"] / rr, fmt="o", ms=3,
                    color="k", label="DSMC ⟨R²(t)⟩ (±2 SE)")
        ax.plot(fine, r["fine_eq_x"] / rr, "-", color="tab:red",
                label="Eq. (x): ⟨R²_N⟩ at N = s0(t), theory Ω")
        ax.plot(t, r["eq_x_measured_n"] / rr, "--", color="tab:blue",
                label="Eq. (x) at N = measured ⟨N(t)⟩, measured ⟨R²⟩/N")
        ax.plot(t, r["ballistic"] / rr, ":", color="tab:green", label="⟨v(0)²⟩ t²")
        e = r.get("edmd")
        if e is not None:
            ax.errorbar(e["t"], e["msd_time"] / rr, yerr=2 * e["msd_time_se"] / rr, fmt="x",
                        ms=4, color="tab:orange",
                        label=f"EDMD ⟨R²(t)⟩ (±2 SE), nσ³ = {e['density']:g}, ℓ/χ")
        ax.set(xscale="log", yscale="log", xlabel="t / τ(0)", ylabel="⟨R²(t)⟩ / ⟨r²⟩",
               ylim=(max(1e-8, np.nanmin(r["msd_time"] / rr) / 3),
                     np.nanmax(r["msd_time"] / rr) * 3))
        ax.set_title(title, fontsize=10, loc="left")
        marks(ax)
        ax.legend(fontsize=7.5, loc="lower right")

        ax = row[1]
        ax.plot(t, r["collisions_time"] / r["s0"], "o-", ms=3, color="k",
                label="⟨N(t)⟩ / s0(t) (Eq. s0t)")
        if e is not None:
            ax.plot(e["t"], e["collisions_time"] / r["s0"], "x-", ms=4, color="tab:orange",
                    label="EDMD ⟨N(t)⟩ / s0(t)")
        ax.plot(t, r["ratio_to_eq_x_measured_n"], "s-", ms=3, color="tab:blue",
                label="⟨R²(t)⟩ / Eq. (x) at measured ⟨N(t)⟩")
        with np.errstate(divide="ignore", invalid="ignore"):
            fano = r["collisions_time_variance"] / r["collisions_time"]
        ax.plot(t, fano, "^-", ms=3,
                color="tab:purple", label="Var N(t) / ⟨N(t)⟩ (1: Poisson)")
        ax.axhspan(1 - AGREEMENT, 1 + AGREEMENT, color="0.85", zorder=0)
        ax.axhline(1, color="0.5", lw=0.8)
        ax.set(xscale="log", xlabel="t / τ(0)", ylabel="ratio", ylim=(0, 2.5))
        marks(ax)
        ax.legend(fontsize=7.5, loc="upper left")

        ax = row[2]
        shade(ax)
        ax.plot(t, r["local_slope"], "o-", ms=3, color="k", label="DSMC d ln⟨R²⟩/d ln t")
        ax.plot(fine, r["fine_slope"], "-", color="tab:red", label="Eq. (x)")
        for y in (1, 2):
            ax.axhline(y, color="0.5", lw=0.8)
        ax.set(xscale="log", xlabel="t / τ(0)", ylabel="local slope", ylim=(-0.1, 2.3))
        marks(ax)
        handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in REGIME_COLOURS.values()]
        leg = ax.legend(fontsize=7.5, loc="lower left")
        ax.add_artist(leg)
        ax.legend(handles, list(REGIME_COLOURS), fontsize=7, loc="upper right",
                  title="msd_regime", title_fontsize=7)

        ax = row[3]
        N = r["N"]
        ax.errorbar(N, r["msd_after_collisions"], yerr=2 * r["msd_after_collisions_se"],
                    fmt="o", ms=3, color="k", label="DSMC ⟨R²_N⟩ (±2 SE)")
        nn = np.geomspace(1, N[-1], 200)
        for om, style, label in ((r["omega_theory"], "-", "theory Ω"),
                                 (r["omega_effective"], "--", "measured ⟨R²⟩/N")):
            if om < 1:
                ax.plot(nn, theory.msd_after_collisions(nn, om), style, color="tab:red",
                        label=f"Eq. MSDRWNfinita, Ω = {om:.3f} ({label})")
        om = r["omega_theory"]
        small = (nn + nn ** 2) / 2 + (nn - nn ** 3) / 6 * (1 - om)
        ax.plot(nn, np.where(small > 0, small, np.nan), ":", color="tab:orange",
                label="Eq. Nsmall (N ≪ ñ)")
        nt = sc["n_tilde"]
        if math.isfinite(nt) and nt <= N[-1]:
            ax.axvline(nt, color="0.3", ls="--", lw=1)
            ax.text(nt, 0.97, " ñ", transform=ax.get_xaxis_transform(), va="top", fontsize=9)
        ax.set(xscale="log", yscale="log", xlabel="collisions N", ylabel="⟨R²_N⟩ / ⟨r²⟩")
        ax.legend(fontsize=7.5, loc="upper left")
    fig.suptitle("MSD at all times, DSMC and EDMD (physical HCS time t, units of the gas's "
                 "mean free time τ(0) at t = 0) against Eqs. (x), (s0t), (MSDRWNfinita), "
                 "(Nsmall)", fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 2 replicas x 300 tracers, 3000 gas particles a point")
    ap.add_argument("--replicas", type=int, default=None, help="per point (default 4)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-edmd", action="store_true", help="DSMC only")
    ap.add_argument("--out", default=RESULTS)
    args = ap.parse_args(argv)
    replicas = args.replicas or (QUICK["replicas"] if args.quick else 4)
    results, runs = [], {}
    for name, (alpha, m0, s0, t_max, tracers, gas) in POINTS.items():
        if args.quick:
            tracers, gas = QUICK["tracers"], QUICK["gas"]
            t_max = min(t_max, 1e4)
        t0 = time.time()
        out = run_point(name, alpha, m0, s0, t_max, replicas=replicas, tracers=tracers, gas=gas,
                        seed=args.seed, workers=args.workers)
        res = analyse(name, out)
        if name in EDMD_POINTS and not args.no_edmd:
            eout = run_edmd_point(alpha, m0, s0, t_max, replicas=replicas, seed=args.seed,
                                  particles=EDMD_PARTICLES["quick" if args.quick else "full"],
                                  workers=args.workers)
            res["edmd"] = analyse_edmd(eout, res)
            runs[name + " edmd"] = {k: eout[k] for k in ("parameters", "tracer_collisions",
                                                         "core_seconds")}
            print(f"{name} EDMD: max |z| of <R^2(t)> against DSMC "
                  f"{res['edmd']['max_abs_z_vs_dsmc']:.2f}; {eout['core_seconds']:.0f} core s",
                  flush=True)
        results.append(res)
        runs[name] = {k: out[k] for k in ("parameters", "tracer_collisions",
                                          "tracer_collisions_total", "gas_collisions_total",
                                          "core_seconds")}
        at = ", ".join(f"{k}: {v:.3f}" for k, v in res["ratio_at"].items())
        since = "never" if res["agrees_from"] is None else f"from t = {res['agrees_from']:.3g}"
        print(f"{name}: <R^2(t)>/Eq. x(<N(t)>) within 5 % {since} tau(0) on; at {at}; max Var N/<N> {res['fano_max']:.2f}; <N>/s0 at the end "
              f"{res['n_over_s0_late']:.3f}; {out['core_seconds']:.0f} core s "
              f"({time.time() - t0:.0f} s wall)", flush=True)
    suffix = "_quick" if args.quick else ""
    os.makedirs(args.out, exist_ok=True)
    png = os.path.join(args.out, f"msd_all_time{suffix}.png")
    draw(results, png)
    doc = {"script": "validation/msd_all_time.py", "version": __version__,
           "command": " ".join(["validation/msd_all_time.py"] + (argv or sys.argv[1:])),
           "units": {"time": "the gas's mean free time tau(0) = 1/nu(0) at t = 0",
                     "length": "the gas's Maxwell mean free path ell",
                     "msd": "ell^2 (the figure divides by the measured <r^2>)"},
           "points": results, "runs": runs}
    with open(os.path.join(args.out, f"msd_all_time{suffix}.json"), "w") as f:
        json.dump(jsonable(doc), f, indent=1)
        f.write("\n")
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
