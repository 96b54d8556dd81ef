"""Where each simulator fails: EDMD's shear instability over (alpha, N, n), DSMC's time step.

    .venv/bin/python validation/failure_map.py            # ~6 min on 2 idle cores
    .venv/bin/python validation/failure_map.py --quick    # smoke run (~30 s)
    .venv/bin/python validation/failure_map.py --from-json validation/results/failure_map.json

EDMD simulates a periodic box of side L = (N/n)^(1/3).  The homogeneous cooling state is
unstable to the shear mode of the smallest wavenumber 2 pi/L once L exceeds
L_c = (L_c/l)(alpha) l, l = 1/(sqrt2 pi n sigma^2) (theory.critical_length, first Sonine
approximation; dilute gas), and the gas then forms vortices and clusters.  So a box of N
spheres is stable below N_c = n L_c^3 = (L_c/l)^3 / ((sqrt2 pi)^3 n^2) spheres.  The figure:

(a) N_c over (alpha, n sigma^3): above the contour of N a box of N spheres exceeds L_c;
(b) EDMD runs with allow_unstable at alpha = 0.5, n sigma^3 = 0.05 (L_c = 63 sigma, so boxes from
    0.5 to 2 L_c hold 1.6e3 to 1.0e5 spheres, and alpha = 0.5 grows the mode fast,
    (zeta/2)(1 - (L_c/L)^2) per unit time, while a gas this dilute stays near the dilute L_c):
    the shear amplitude |u_k| sqrt(N m/T) (EDMD's diagnostic: 1 on average in a homogeneous
    gas; the largest of the six transverse components at k = 2 pi/L) against collisions per
    particle, with the theory's growth rate for L > L_c;
(c) that amplitude late in the run against L/L_c, with L = L_c marked;
(d) DSMC's time-stepped variant (dt = 1, 2 mean free times): c2/c1 minus the exact scheme at
    the same alpha, for the two points of benchmarks/speed_accuracy.py (A: m0/m = sigma0/sigma
    = 1; B: m0/m = 2, sigma0/sigma = 1/2), through that benchmark's own run_one.

Writes validation/results/failure_map[_quick].{png,json} (the JSON holds every run, its
parameters, seeds and CPU seconds).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
SPEED_ACCURACY = os.path.join(os.path.dirname(HERE), "benchmarks", "speed_accuracy.py")

# (b, c): the unstable EDMD runs
SHEAR_ALPHA = 0.5
SHEAR_DENSITY = 0.05
SHEAR = {"full": {"box_fractions": (0.5, 0.7, 0.9, 1.1, 1.4, 2.0), "collisions_per_particle": 80,
                  "seeds": (1, 2, 3)},
         "quick": {"box_fractions": (0.7, 1.4), "collisions_per_particle": 20, "seeds": (1,)}}
LATE_FRACTION = 0.25    # (c): the median amplitude over the last quarter of the run

# (d): the DSMC time-step bias, through benchmarks/speed_accuracy.py
DT = {"full": {"alphas": (0.2, 0.4, 0.6, 0.8, 1.0), "points": ("A", "B"),
               "budget": 4_000_000},
      "quick": {"alphas": (0.5,), "points": ("A",), "budget": 100_000}}
DT_VARIANTS = ("dsmc exact", "dsmc dt=1", "dsmc dt=2")


def speed_accuracy():
    """benchmarks/speed_accuracy.py as a module (its run_one runs the DSMC variants)."""
    if "speed_accuracy" not in sys.modules:
        spec = importlib.util.spec_from_file_location("speed_accuracy", SPEED_ACCURACY)
        mod = importlib.util.module_from_spec(spec)
        # registered, so that its functions pickle by name for the worker processes
        sys.modules["speed_accuracy"] = mod
        spec.loader.exec_module(mod)
    return sys.modules["speed_accuracy"]


# ------------------------------------------------------------------ EDMD region
def critical_particles(alpha, density):
    """N_c = n L_c^3: the most spheres a box can hold below the shear-instability size."""
    import theory

    lc_over_l = np.asarray(theory.critical_length(alpha), dtype=float)
    n = np.asarray(density, dtype=float)
    return (lc_over_l / (math.sqrt(2.0) * math.pi)) ** 3 / n ** 2


def particles_for(alpha, density, box_fraction) -> int:
    """N for a box L = box_fraction L_c (nearest integer)."""
    return int(round(float(critical_particles(alpha, density)) * box_fraction ** 3))


def growth_rate_theory(alpha, box_fraction):
    """Growth rate of the shear mode per collision per particle, (zeta/(2 nu))(1 - (L_c/L)^2).

    In units of the thermal speed the mode u ~ exp[(zeta/2 - eta k^2/rho) t] and
    k_c^2 = rho zeta/(2 eta) (theory.critical_length), so the rate is (zeta/2)(1 - (k/k_c)^2)
    with k = 2 pi/L; nu is the collision frequency a particle counts, zeta/nu the
    a2-corrected cooling rate divided by 1 - a2/16 (van Noije & Ernst, Granular Matter 1, 57
    (1998)).
    """
    import theory

    a2 = float(theory.hcs_fourth_cumulant(alpha))
    zeta_over_nu = float(theory.cooling_rate_sonine(alpha)) / (1.0 - a2 / 16.0)
    return 0.5 * zeta_over_nu * (1.0 - 1.0 / np.asarray(box_fraction, dtype=float) ** 2)


def run_shear(task):
    """One EDMD run with allow_unstable: the diagnostics every collision per particle."""
    from edmd import EDMDParameters, InelasticCollapseError
    from edmd.simulation import EDMDSimulation

    c0 = time.process_time()
    p = EDMDParameters(alpha=task["alpha"], alpha0=task["alpha"], gas_particles=task["particles"],
                       density=task["density"], allow_unstable=True,
                       tracer_collisions=task["particles"])
    sim = EDMDSimulation(p, seed=task["seed"])
    rec = dict(task, box_length=p.box_length, critical_length=p.critical_length,
               box_fraction_actual=p.box_length / p.critical_length, error=None)
    series = {k: [] for k in ("collisions_per_particle", "shear_amplitude",
                              "occupancy_variance_ratio", "physical_time")}
    s = sim.sample()
    for c in range(1, task["collisions_per_particle"] + 1):
        for k in series:
            series[k].append(float(s[k]))
        try:
            sim.advance(collisions=int(math.ceil(c * p.particles / 2)))
        except InelasticCollapseError as exc:   # the clustered gas collapses: an outcome
            rec["error"] = f"InelasticCollapseError: {exc}"
            break
        s = sim.sample()
    else:
        for k in series:
            series[k].append(float(s[k]))
    rec["series"] = series
    rec["cpu_seconds"] = time.process_time() - c0
    return rec


def shear_tasks(mode):
    cfg = SHEAR[mode]
    return [{"alpha": SHEAR_ALPHA, "density": SHEAR_DENSITY, "box_fraction": f,
             "particles": particles_for(SHEAR_ALPHA, SHEAR_DENSITY, f), "seed": seed,
             "collisions_per_particle": cfg["collisions_per_particle"]}
            for f in cfg["box_fractions"] for seed in cfg["seeds"]]


def shear_summary(runs) -> list:
    """Per box fraction: the geometric mean amplitude over seeds, its late level and growth."""
    out = []
    for f in sorted({r["box_fraction"] for r in runs}):
        rs = [r for r in runs if r["box_fraction"] == f]
        n = min(len(r["series"]["shear_amplitude"]) for r in rs)
        c = np.array(rs[0]["series"]["collisions_per_particle"][:n])
        amp = np.exp(np.mean([np.log(r["series"]["shear_amplitude"][:n]) for r in rs], axis=0))
        late = amp[int((1.0 - LATE_FRACTION) * n):]
        out.append({"box_fraction": f, "box_fraction_actual": rs[0]["box_fraction_actual"],
                    "particles": rs[0]["particles"], "seeds": [r["seed"] for r in rs],
                    "collisions_per_particle": c.tolist(), "shear_amplitude": amp.tolist(),
                    "late_amplitude": float(np.median(late)),
                    "late_amplitude_range": [float(np.min(late)), float(np.max(late))],
                    "growth_rate_fit": growth_fit(c, amp),
                    "growth_rate_theory": float(growth_rate_theory(SHEAR_ALPHA,
                                                                   rs[0]["box_fraction_actual"])),
                    "collapsed": [r["seed"] for r in rs if r["error"]]})
    return out


def growth_fit(c, amp, lo=2.0, hi=30.0):
    """Slope of ln(amplitude) against collisions per particle while lo <= amplitude <= hi
    (above the noise, below saturation), from the first crossing of lo; None if too short."""
    c, amp = np.asarray(c), np.asarray(amp)
    above = np.nonzero(amp >= lo)[0]
    if len(above) == 0:
        return None
    start = above[0]
    beyond = np.nonzero(amp[start:] > hi)[0]
    stop = start + (beyond[0] if len(beyond) else len(amp) - start)
    if stop - start < 5:
        return None
    return float(np.polyfit(c[start:stop], np.log(amp[start:stop]), 1)[0])


# ------------------------------------------------------------------ DSMC time step
def dt_tasks(mode):
    cfg = DT[mode]
    tasks = []
    for ai, a in enumerate(cfg["alphas"]):
        for pi, point in enumerate(cfg["points"]):
            for vi, variant in enumerate(DT_VARIANTS):
                tasks.append({"point": point, "variant": variant, "budget": cfg["budget"],
                              "alpha": a, "seed": 5000 + 100 * ai + 10 * pi + vi})
    return tasks


def dt_bias(records) -> list:
    """c2/c1 of each time-stepped run minus the exact run at the same point and alpha."""
    out = []
    ok = [r for r in records if "error" not in r]
    for r in ok:
        if r["variant"] == "dsmc exact":
            continue
        ref = next((e for e in ok if e["variant"] == "dsmc exact" and e["point"] == r["point"]
                    and e["alpha"] == r["alpha"]), None)
        if ref is None:
            continue
        comb = math.hypot(r["c2/c1_se"], ref["c2/c1_se"])
        out.append({"point": r["point"], "variant": r["variant"], "alpha": r["alpha"],
                    "dt": r["options"]["dt"], "bias": r["c2/c1"] - ref["c2/c1"],
                    "bias_se": comb, "bias_in_se": (r["c2/c1"] - ref["c2/c1"]) / comb,
                    "c2/c1": r["c2/c1"], "c2/c1_se": r["c2/c1_se"],
                    "exact_c2/c1": ref["c2/c1"], "exact_c2/c1_se": ref["c2/c1_se"]})
    return sorted(out, key=lambda b: (b["point"], b["dt"], b["alpha"]))


# ------------------------------------------------------------------ figure
def _plain_log_ticks(axis, ticks=None):
    """Ticks 1, 2, 5, 10, ... (or ``ticks``) on a log axis labelled 0.5, 2, 10 (not
    5 x 10^-1); no labels on minor ticks."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, NullFormatter

    axis.set_major_locator(FixedLocator(ticks) if ticks is not None
                           else LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def draw(result, path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13.5, 10.5))
    FigureCanvasAgg(fig)
    axs = fig.subplots(2, 2)
    fig.subplots_adjust(left=0.07, right=0.97, top=0.9, bottom=0.06, hspace=0.3, wspace=0.25)
    # (a) the region
    ax = axs[0, 0]
    al = np.linspace(0.05, 0.995, 160)
    dens = np.geomspace(1e-3, 0.2, 160)
    nc = critical_particles(al[None, :], dens[:, None])
    mesh = ax.pcolormesh(al, dens, nc, norm=LogNorm(1e2, 1e9), cmap="viridis", shading="auto")
    levels = [1e3, 4e3, 1e4, 1e5, 1e6, 1e7]
    cs = ax.contour(al, dens, nc, levels=levels, colors="w", linewidths=0.9)
    ax.clabel(cs, fmt=lambda v: f"N = {v:.0e}".replace("e+0", "e"), fontsize=7)
    ax.contour(al, dens, nc, levels=[4000], colors="r", linewidths=2.0)
    ax.plot([SHEAR_ALPHA], [SHEAR_DENSITY], "w*", ms=14, mec="k")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\alpha$")
    ax.set_ylabel(r"$n\sigma^3$")
    ax.set_title("(a) EDMD: most spheres N_c = n L_c³ a box holds below the shear\n"
                 "instability (theory L_c); a box of N above its contour clusters.  Red: N = 4000\n"
                 "(hcs-tracer edmd's default); star: the runs of (b), (c)", fontsize=9)
    fig.colorbar(mesh, ax=ax, label=r"$N_c$ (spheres)")
    # (b) amplitude against time
    ax = axs[0, 1]
    summ = result["shear_summary"]
    colours = {s["box_fraction"]: c for s, c in zip(
        summ, ("tab:blue", "tab:cyan", "tab:green", "tab:orange", "tab:red", "tab:purple",
               "tab:brown"))}
    for s in summ:
        c = np.array(s["collisions_per_particle"])
        amp = np.array(s["shear_amplitude"])
        lab = f"L/L_c = {s['box_fraction_actual']:.2f} (N = {s['particles']})"
        if s["collapsed"]:
            lab += ", collapsed"
        ax.plot(c, amp, color=colours[s["box_fraction"]], lw=1.4, label=lab)
        rate = s["growth_rate_theory"]
        if rate > 0:
            i0 = int(np.argmax(amp >= 2.0)) if np.any(amp >= 2.0) else 0
            cc = np.linspace(c[i0], c[-1], 20)
            guide = amp[i0] * np.exp(rate * (cc - c[i0]))
            keep = guide <= amp.max()
            ax.plot(cc[keep], guide[keep], ls="--", color=colours[s["box_fraction"]], lw=1)
    ax.axhline(1.0, color="0.4", lw=0.8, ls=":", label="homogeneous gas")
    ax.set_yscale("log")
    ax.set_xlabel("collisions per particle")
    ax.set_ylabel(r"shear amplitude $|u_k|\sqrt{Nm/T}$,  $k = 2\pi/L$")
    ax.set_title(f"(b) EDMD with allow_unstable, α = {SHEAR_ALPHA:g}, nσ³ = {SHEAR_DENSITY:g}, "
                 f"L_c = {result['critical_length']:.0f} σ\n(geometric mean over "
                 f"{len(summ[0]['seeds'])} seeds); dashed: theory growth (ζ/2)(1 − (L_c/L)²) "
                 "for L > L_c", fontsize=9)
    _plain_log_ticks(ax.yaxis)
    ax.legend(fontsize=7.5, loc="upper left")
    # (c) late amplitude against L/L_c
    ax = axs[1, 0]
    x = np.array([s["box_fraction_actual"] for s in summ])
    y = np.array([s["late_amplitude"] for s in summ])
    lo = y - np.array([s["late_amplitude_range"][0] for s in summ])
    hi = np.array([s["late_amplitude_range"][1] for s in summ]) - y
    for xi, yi, lo_i, hi_i, s in zip(x, y, lo, hi, summ):
        ax.errorbar([xi], [yi], yerr=[[lo_i], [hi_i]], fmt="o", color=colours[s["box_fraction"]],
                    ms=7, capsize=3, mec="k")
    ax.axvline(1.0, color="r", lw=1.5, label="L = L_c (theory)")
    ax.axhline(1.0, color="0.4", lw=0.8, ls=":", label="homogeneous gas")
    from edmd.simulation import SHEAR_THRESHOLD

    ax.axhline(SHEAR_THRESHOLD, color="tab:orange", lw=1, ls="--",
               label=f"ClusteringWarning threshold ({SHEAR_THRESHOLD:g})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    _plain_log_ticks(ax.xaxis, [0.5, 0.7, 1.0, 1.4, 2.0])
    _plain_log_ticks(ax.yaxis)
    ax.set_xlabel(r"$L/L_c$")
    ax.set_ylabel("shear amplitude, last quarter of the run (median, range)")
    ax.set_title(f"(c) EDMD: below L_c the amplitude stays O(1), above it grows\n"
                 f"(late = the last {100 * LATE_FRACTION:g} % of "
                 f"{SHEAR[result['mode']]['collisions_per_particle']} collisions per particle)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    # (d) DSMC time step
    ax = axs[1, 1]
    styles = {("A", 1.0): ("tab:orange", "-o"), ("A", 2.0): ("tab:red", "-o"),
              ("B", 1.0): ("tab:orange", "--s"), ("B", 2.0): ("tab:red", "--s")}
    for (point, dt), (col, fmt) in styles.items():
        b = [r for r in result["dt_bias"] if r["point"] == point and r["dt"] == dt]
        if not b:
            continue
        ax.errorbar([r["alpha"] for r in b], [r["bias"] for r in b],
                    yerr=[r["bias_se"] for r in b], fmt=fmt, color=col, ms=5, capsize=3,
                    label=f"{point}: dt = {dt:g}")
    ax.axhline(0.0, color="0.3", lw=0.8)
    for sgn in (1, -1):
        ax.axhline(sgn * 5e-4, color="g", lw=1, ls="-.")
    ax.plot([], [], color="g", ls="-.", label="Table I resolution ±5e-4")
    ax.set_xlabel(r"$\alpha = \alpha_0$")
    ax.set_ylabel(r"$c_2/c_1$ (dt) $-$ $c_2/c_1$ (exact DSMC)")
    ax.set_title("(d) DSMC time-stepped variant: bias of c2/c1 against α\n(A: m0/m = σ0/σ = 1; "
                 "B: m0/m = 2, σ0/σ = 1/2; dt in mean free times; bars: combined SE)",
                 fontsize=9)
    ax.legend(fontsize=8)
    fig.suptitle("Where each method fails (validation/failure_map.py"
                 f"{' --quick' if result['mode'] == 'quick' else ''}, hcs-tracer "
                 f"{result['version']})", fontsize=11)
    fig.savefig(path, dpi=110)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run: 2 EDMD runs, 3 DSMC runs")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--from-json", metavar="PATH", help="redraw the figure of an earlier JSON")
    ap.add_argument("--out", default=RESULTS, help="output directory (default validation/results)")
    args = ap.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            result = json.load(fh)
        print(f"wrote {draw(result, os.path.splitext(args.from_json)[0] + '.png')}")
        return 0
    from hcs_tracer import __version__

    mode = "quick" if args.quick else "full"
    stem = os.path.join(args.out, "failure_map" + ("_quick" if args.quick else ""))
    os.makedirs(args.out, exist_ok=True)
    sa = speed_accuracy()
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    shear, dsmc = shear_tasks(mode), dt_tasks(mode)
    # longest first, so that the two workers finish together
    shear.sort(key=lambda t: -t["particles"])
    with ProcessPoolExecutor(max_workers=args.jobs, initializer=sa._warm_up) as pool:
        shear_futures = [pool.submit(run_shear, t) for t in shear]
        dsmc_futures = [pool.submit(sa.run_one, t) for t in dsmc]
        shear_runs = [f.result() for f in shear_futures]
        dsmc_runs = [f.result() for f in dsmc_futures]
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    for r in dsmc_runs:
        if "error" in r:
            print(f"failure_map.py: DSMC run failed: {r['error']}", file=sys.stderr)
            return 1
    result = {
        "mode": mode, "version": __version__,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "command": "validation/failure_map.py" + (" --quick" if args.quick else ""),
        "units": {"length": "sigma (gas diameter)", "time": "collisions per particle (EDMD); "
                  "dt in mean free times (DSMC)", "density": "n sigma^3"},
        "wall_seconds": wall, "load_average": [load0[0], load1[0]],
        "cpu_seconds": {"edmd": sum(r["cpu_seconds"] for r in shear_runs),
                        "dsmc": sum(r["cpu_seconds"] for r in dsmc_runs)},
        "shear": {"alpha": SHEAR_ALPHA, "density": SHEAR_DENSITY, **SHEAR[mode]},
        "critical_length": shear_runs[0]["critical_length"],
        "critical_length_over_mean_free_path": shear_runs[0]["critical_length"]
        * math.sqrt(2.0) * math.pi * SHEAR_DENSITY,
        "shear_summary": shear_summary(shear_runs), "shear_runs": shear_runs,
        "dt": {**DT[mode], "variants": DT_VARIANTS, "replicas": sa.REPLICAS,
               "points": {p: sa.POINTS[p] for p in DT[mode]["points"]}},
        "dt_bias": dt_bias(dsmc_runs), "dt_runs": dsmc_runs,
    }
    with open(stem + ".json", "w") as fh:
        json.dump(result, fh, indent=1, default=float)
    draw(result, stem + ".png")
    print(f"wrote {stem}.{{json,png}}: {wall:.0f} s wall, EDMD "
          f"{result['cpu_seconds']['edmd']:.0f} CPU s, DSMC {result['cpu_seconds']['dsmc']:.0f} "
          f"CPU s, load {load0[0]:.1f} -> {load1[0]:.1f}")
    for s in result["shear_summary"]:
        print(f"  L/L_c = {s['box_fraction_actual']:.2f}: late amplitude "
              f"{s['late_amplitude']:.1f}, "
              f"growth fit {s['growth_rate_fit']}, theory {s['growth_rate_theory']:+.3f}"
              + (f", collapsed (seeds {s['collapsed']})" if s["collapsed"] else ""))
    for b in result["dt_bias"]:
        print(f"  {b['point']} dt={b['dt']:g} alpha={b['alpha']:g}: {b['bias']:+.5f} ± "
              f"{b['bias_se']:.5f} ({b['bias_in_se']:+.1f} SE)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
