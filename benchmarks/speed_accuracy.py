"""Speed against accuracy of every simulator variant, and where (and how) each one fails.

    .venv/bin/python benchmarks/speed_accuracy.py            # full ladder, ~10-15 min on 2 cores
    .venv/bin/python benchmarks/speed_accuracy.py --quick    # smoke run, < 1 min

At two points (alpha = alpha0 = 0.8; A: m0/m = sigma0/sigma = 1, where Table I
prints c2/c1 = 0.500(0), c3/c2 = 0.506(1); B: m0/m = 2, sigma0/sigma = 1/2, a
heavy small tracer) every variant runs a ladder of tracer-collision budgets
growing x4, 10 replicas on one worker (``workers=1``: CPU seconds are the
cost of the whole estimate on one core):

  dsmc exact      the default scheme (dt = 0, N_gas = 20000): no time-step error
  dsmc dt=1, dt=2 the time-stepped variant: first-order time-step bias
  dsmc N_gas=100  a tiny Kac gas: finite-N bias O(1/N_gas)
  edmd n=0.01, 0.05  event-driven MD at number density n sigma^3: Enskog (finite
                  density) corrections, i.e. not the Boltzmann limit DSMC solves;
                  at B also a finite tracer fraction (x = 0.05)

Reference for the "error": a DSMC exact run with its own seed at the largest
budget (REFERENCE_BUDGET), shown as the top rung of "dsmc exact" in panel (a).
The chart (benchmarks/results/speed_accuracy.png) has (a) SE(c2/c1) against CPU
seconds, log-log, with the 1/sqrt(t) guide and the Table I resolution 5e-4, and
(b) |c2/c1 - reference| with its combined SE against CPU seconds: a variant whose
error stops falling with its SE converges to a biased value.

Outputs: benchmarks/results/speed_accuracy.{json,md,png} (overwritten; the JSON
holds every run with its parameters, seed, CPU/wall seconds and the load).
CPU seconds are ``time.process_time()`` of the worker process around
``dsmc_point``/``edmd_point`` (Numba compiled beforehand by a warm-up in every worker), so the
load of other jobs on the machine inflates them less than wall seconds.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import subprocess
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")

TARGET_SE = 5e-4          # Table I resolution of c2/c1 ("(0)" in the last digit)
REPLICAS = 10
ALPHA = 0.8

POINTS = {
    "A": {"mass_ratio": 1.0, "size_ratio": 1.0,
          "label": "A: m0/m = 1, s0/s = 1", "paper": {"c2/c1": 0.500, "c3/c2": 0.506}},
    "B": {"mass_ratio": 2.0, "size_ratio": 0.5,
          "label": "B: m0/m = 2, s0/s = 1/2", "paper": None},
}

# variant -> (method, options, failure mode it probes)
VARIANTS = {
    "dsmc exact": ("dsmc", {"dt": 0.0}, "none expected (reference scheme)"),
    "dsmc dt=1": ("dsmc", {"dt": 1.0}, "time-step error (first order in dt)"),
    "dsmc dt=2": ("dsmc", {"dt": 2.0}, "time-step error (first order in dt)"),
    "dsmc N_gas=100": ("dsmc", {"gas_particles": 100}, "finite-N Kac bias (O(1/N_gas))"),
    "edmd n=0.01": ("edmd", {"density": 0.01}, "finite density (Enskog), not the Boltzmann limit"),
    "edmd n=0.05": ("edmd", {"density": 0.05}, "finite density (Enskog), not the Boltzmann limit"),
}

# EDMD system per point (real tracers): A every particle is a tracer; B distinct tracer
# spheres, x = 0.05
# (the edmd README: x <= 0.05 agrees with x = 0.01 within 3 SE; x = 0.2 does not).
EDMD_SYSTEM = {"A": {"particles": 1000, "tracer_fraction": 0.01},
               "B": {"particles": 1000, "tracer_fraction": 0.05}}

# Budgets = counted tracer collisions over all replicas, per variant and point.  The
# ladders are cut where a rung would cost minutes on the shared 2-core machine (EDMD at
# B pays ~20 gas collisions per tracer collision; DSMC at B a larger K and equilibration).
_DSMC = {"A": [250_000, 1_000_000, 4_000_000], "B": [1_000_000, 4_000_000]}
LADDERS = {
    "full": {"dsmc exact": _DSMC, "dsmc dt=2": _DSMC,
             # one more rung at A: its bias there is about the SE at 4e6
             "dsmc dt=1": {"A": _DSMC["A"] + [16_000_000], "B": _DSMC["B"]},
             # cheap (the tiny gas costs little), so the ladder goes on until its bias shows
             "dsmc N_gas=100": {"A": [250_000, 1_000_000, 4_000_000, 16_000_000, 64_000_000],
                                "B": [250_000, 1_000_000, 4_000_000, 16_000_000, 64_000_000]},
             "edmd n=0.01": {"A": [250_000, 1_000_000, 4_000_000], "B": [10_000, 40_000]},
             "edmd n=0.05": {"A": [250_000, 1_000_000], "B": [10_000, 40_000, 160_000]},
             "reference": 16_000_000},
    # smoke run: point A only, one rung per variant
    "quick": {"dsmc exact": {"A": [40_000]}, "dsmc dt=1": {"A": [40_000]},
              "dsmc dt=2": {"A": [40_000]}, "dsmc N_gas=100": {"A": [40_000]},
              "edmd n=0.01": {"A": [100_000]}, "edmd n=0.05": {"A": [100_000]},
              "reference": 160_000},
}
REFERENCE_SEED = 9001


def _load():
    try:
        one, five, fifteen = os.getloadavg()
        return {"load1": one, "load5": five, "load15": fifteen}
    except OSError:  # pragma: no cover
        return {}


def _uptime():
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=5).stdout.strip()
    except Exception:  # pragma: no cover
        return ""


def _warm_up():
    """Load every Numba kernel once in this worker so no rung pays the compilation."""
    from edmd import EDMDParameters
    from hcs_tracer.points import dsmc_point, edmd_point

    for dt in (0.0, 1.0):
        dsmc_point(ALPHA, ALPHA, 1, 1, tracer_collisions=4000, replicas=1, seed=1, workers=1,
                   quiet=True, gas_particles=200, dt=dt, max_lag=16, msd_max_collisions=16)
    for m, s, x in ((1, 1, 0.01), (2, 0.5, 0.05)):
        p = EDMDParameters.from_fraction(ALPHA, ALPHA, m, s, particles=200, tracer_fraction=x,
                                         tracer_model="real", density=0.01,
                                         tracer_collisions=400, max_lag=4,
                                         msd_max_collisions=4, equilibration=1.0)
        edmd_point(p, replicas=1, seed=1, workers=1, quiet=True)


def run_one(task):
    """One rung: returns a flat record (never raises: a failure is a result too).

    ``task``: point, variant, budget, seed, optionally reference and alpha (= alpha0; default
    ALPHA; validation/failure_map.py runs the DSMC variants over alpha through this function).
    """
    point, variant, budget, seed = task["point"], task["variant"], task["budget"], task["seed"]
    alpha = task.get("alpha", ALPHA)
    method, options, _ = VARIANTS[variant]
    pt = POINTS[point]
    rec = {"point": point, "variant": variant, "method": method, "budget": budget, "seed": seed,
           "alpha": alpha,
           "replicas": REPLICAS, "workers": 1, "reference": task.get("reference", False),
           "options": dict(options), "load_start": _load()}
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        if method == "dsmc":
            from hcs_tracer.points import dsmc_point
            out = dsmc_point(alpha, alpha, pt["mass_ratio"], pt["size_ratio"],
                             tracer_collisions=budget, replicas=REPLICAS, seed=seed, workers=1,
                             quiet=True, **options)
        else:
            from edmd import EDMDParameters
            from edmd.point import default_max_lag
            from hcs_tracer.points import edmd_point
            k = default_max_lag(alpha, alpha, pt["mass_ratio"], pt["size_ratio"])
            system = dict(EDMD_SYSTEM[point])
            p = EDMDParameters.from_fraction(
                alpha, alpha, pt["mass_ratio"], pt["size_ratio"], tracer_model="real",
                tracer_collisions=budget // REPLICAS, max_lag=k, msd_max_collisions=2 * k,
                **system, **options)
            rec["options"].update(system)
            rec["options"]["box_over_critical_length"] = p.box_length / p.critical_length
            out = edmd_point(p, replicas=REPLICAS, seed=seed, workers=1, quiet=True,
                             tracer_collisions_requested=budget)
        rec["cpu_seconds"] = time.process_time() - c0
        rec["wall_seconds"] = time.perf_counter() - t0
        rec["core_seconds_reported"] = out.get("core_seconds")
        rec["tracer_collisions"] = out.get("tracer_collisions")
        r, rse = out["ratios"], out["ratios_se"]
        rec["c2/c1"], rec["c2/c1_se"] = r[0], rse[0]
        rec["c3/c2"], rec["c3/c2_se"] = r[1], rse[1]
        rec["msd_per_collision"] = out.get("msd_per_collision")
        rec["msd_per_collision_se"] = out.get("msd_per_collision_se")
        rec["temperature_ratio"] = out.get("temperature_ratio")
        rec["temperature_ratio_se"] = out.get("temperature_ratio_se")
        rec["perseverance_theory"] = (out.get("theory") or {}).get("perseverance")
        for key in ("clustering_warning", "stopping_overhead", "collisions", "gas_collisions_total",
                    "collisions_per_second", "box_length", "critical_length"):
            if key in out:
                rec[key] = out[key]
    except Exception as exc:  # a failing method is a measured outcome, not a crash
        rec["cpu_seconds"] = time.process_time() - c0
        rec["wall_seconds"] = time.perf_counter() - t0
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc(limit=3)
    rec["load_end"] = _load()
    return rec


def _cost(task):
    """Rough CPU seconds of a task (longest first, so the workers finish together)."""
    method = VARIANTS[task["variant"]][0]
    per = {"dsmc": 3e-6, "edmd": 2e-5 if task["point"] == "A" else 6e-4}[method]
    return 5 + per * task["budget"]


def make_tasks(mode):
    lad = LADDERS[mode]
    points = sorted({p for v in VARIANTS for p in lad[v]})
    tasks = []
    for point in points:
        tasks.append({"point": point, "variant": "dsmc exact", "budget": lad["reference"],
                      "seed": REFERENCE_SEED, "reference": True})
        for v_i, variant in enumerate(VARIANTS):
            for r_i, b in enumerate(lad[variant].get(point, [])):
                # every rung its own seed: the rungs are independent estimates
                tasks.append({"point": point, "variant": variant, "budget": b,
                              "seed": 1000 * (1 + list(POINTS).index(point)) + 10 * v_i + r_i})
    return sorted(tasks, key=lambda t: -_cost(t))


def _ok(r):
    return "error" not in r and r.get("c2/c1") is not None and r.get("c2/c1_se") is not None


def time_to_target(rungs):
    """CPU seconds to SE(c2/c1) <= TARGET_SE.

    Interpolated (log-log) between rungs if a rung reached it.  Else extrapolated
    with SE ~ 1/sqrt(budget) from the largest rung and the cost fitted to the ladder
    as cpu = fixed + per_collision * budget (least squares, >= 2 rungs): a run has a
    fixed cost (equilibration, and for DSMC the gas that every tracer needs), so
    SE ~ 1/sqrt(t) through the largest rung alone would overstate the time.  With
    one rung (or a fit without a positive slope) SE ~ 1/sqrt(t) is used as asked.
    Returns (cpu seconds, how, naive 1/sqrt(t) extrapolation).
    """
    rungs = sorted([r for r in rungs if _ok(r) and r["c2/c1_se"] > 0], key=lambda r: r["budget"])
    if not rungs:
        return None, "no successful rung", None
    top = rungs[-1]
    naive = top["cpu_seconds"] * (top["c2/c1_se"] / TARGET_SE) ** 2
    by_t = sorted(rungs, key=lambda r: r["cpu_seconds"])
    for i, r in enumerate(by_t):
        if r["c2/c1_se"] <= TARGET_SE:
            if i == 0:
                return r["cpu_seconds"], "reached at the smallest rung (upper bound)", naive
            a = by_t[i - 1]
            la, lb = math.log(a["cpu_seconds"]), math.log(r["cpu_seconds"])
            sa, sb = math.log(a["c2/c1_se"]), math.log(r["c2/c1_se"])
            f = (math.log(TARGET_SE) - sa) / (sb - sa) if sb != sa else 1.0
            return math.exp(la + f * (lb - la)), "reached (interpolated between rungs)", naive
    if len(rungs) >= 2:
        b = [float(r["budget"]) for r in rungs]
        t = [r["cpu_seconds"] for r in rungs]
        mb, mt = sum(b) / len(b), sum(t) / len(t)
        sxx = sum((x - mb) ** 2 for x in b)
        slope = sum((x - mb) * (y - mt) for x, y in zip(b, t)) / sxx
        fixed = mt - slope * mb
        if slope > 0:
            need = top["budget"] * (top["c2/c1_se"] / TARGET_SE) ** 2
            return (max(fixed, 0.0) + slope * need,
                    f"extrapolated: {need:.2g} collisions at {max(fixed, 0):.1f} s + "
                    f"{slope * 1e6:.2f} s/1e6 (ladder fit)", naive)
    return naive, "extrapolated (SE ~ 1/sqrt(t) from the largest rung)", naive


def analyse(records):
    summary = {}
    for point in [p for p in POINTS if any(r["point"] == p for r in records)]:
        ref = next((r for r in records if r["point"] == point and r["reference"] and _ok(r)), None)
        summary[point] = {"reference": None if ref is None else
                          {k: ref[k] for k in ("budget", "seed", "c2/c1", "c2/c1_se", "c3/c2",
                                               "c3/c2_se", "msd_per_collision",
                                               "msd_per_collision_se", "cpu_seconds")},
                          "variants": {}}
        for variant, (_, _, mode) in VARIANTS.items():
            rungs = [r for r in records if r["point"] == point and r["variant"] == variant]
            t, how, naive = time_to_target(rungs)
            ladder = sorted([r for r in rungs if not r["reference"]], key=lambda r: r["budget"])
            ok = [r for r in ladder if _ok(r)]
            entry = {"failure_mode_probed": mode, "time_to_target_cpu_seconds": t,
                     "time_to_target_how": how,
                     "time_to_target_naive_cpu_seconds": naive,
                     "errors": [f"budget {r['budget']}: {r['error']}" for r in rungs if "error" in r]}
            if ok and ref is not None:
                top = ok[-1]
                comb = math.hypot(top["c2/c1_se"], ref["c2/c1_se"])
                entry.update({"largest_budget": top["budget"], "c2/c1": top["c2/c1"],
                              "c2/c1_se": top["c2/c1_se"], "bias": top["c2/c1"] - ref["c2/c1"],
                              "bias_combined_se": comb,
                              "bias_in_se": (top["c2/c1"] - ref["c2/c1"]) / comb,
                              "msd_per_collision": top.get("msd_per_collision"),
                              "msd_per_collision_se": top.get("msd_per_collision_se"),
                              "cpu_seconds": top["cpu_seconds"]})
                entry["verdict"] = ("BIASED" if abs(entry["bias_in_se"]) > 3 else "consistent")
            summary[point]["variants"][variant] = entry
    return summary


COLORS = {"dsmc exact": "k", "dsmc dt=1": "tab:orange", "dsmc dt=2": "tab:red",
          "dsmc N_gas=100": "tab:purple", "edmd n=0.01": "tab:blue", "edmd n=0.05": "tab:cyan"}
STYLES = {"A": ("-", "o"), "B": ("--", "s")}


def plot(records, summary, path, note):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 5.4))
    tmin, tmax = math.inf, 0.0
    ylim = [0.0, 0.0]
    for point in summary:
        ls, mk = STYLES[point]
        ref = summary[point]["reference"]
        for variant in VARIANTS:
            rs = sorted([r for r in records if r["point"] == point and r["variant"] == variant
                         and _ok(r)], key=lambda r: r["cpu_seconds"])
            if not rs:
                continue
            t = np.array([r["cpu_seconds"] for r in rs])
            se = np.array([r["c2/c1_se"] for r in rs])
            tmin, tmax = min(tmin, t.min()), max(tmax, t.max())
            ax1.plot(t, se, ls=ls, marker=mk, color=COLORS[variant], ms=5,
                     label=f"{variant} ({point})")
            if ref is None:
                continue
            lad = [r for r in rs if not r["reference"]]
            if not lad:
                continue
            t2 = np.array([r["cpu_seconds"] for r in lad])
            err = np.array([r["c2/c1"] - ref["c2/c1"] for r in lad])
            comb = np.array([math.hypot(r["c2/c1_se"], ref["c2/c1_se"]) for r in lad])
            ax2.errorbar(t2, err, yerr=comb, ls=ls, lw=0.8, marker=mk, color=COLORS[variant],
                         ms=5, capsize=2)
            if comb[-1] < 4e-3:   # frame set by the precise rungs, not by the noisiest
                ylim = [min(ylim[0], err[-1] - 3 * comb[-1], -2 * TARGET_SE),
                        max(ylim[1], err[-1] + 3 * comb[-1], 2 * TARGET_SE)]
            biased = np.abs(err) > 3 * comb
            ax2.plot(t2[biased], err[biased], ls="none", marker=mk, ms=11, mfc="none", mec="r")
    if tmax > 0:
        tt = np.geomspace(tmin / 1.5, tmax * 1.5, 20)
        anchor = [r for r in records if r["variant"] == "dsmc exact" and r["reference"] and _ok(r)]
        if anchor:
            a = anchor[0]
            ax1.plot(tt, a["c2/c1_se"] * np.sqrt(a["cpu_seconds"] / tt), ":", color="0.5",
                     label="1/sqrt(t) through the reference")
        ax1.axhline(TARGET_SE, color="g", lw=1, ls="-.", label="Table I resolution 5e-4")
        for sign in (1, -1):
            ax2.axhline(sign * TARGET_SE, color="g", lw=1, ls="-.")
        ax2.axhline(0, color="0.3", lw=0.8)
    ax1.set_xscale("log"); ax1.set_yscale("log")
    ax1.set_xlabel("CPU seconds (10 replicas, one core)")
    ax1.set_ylabel("SE(c2/c1)  (jackknife over 10 replicas)")
    ax1.set_title("(a) precision per CPU second")
    ax1.legend(fontsize=7, ncol=2)
    ax2.set_xscale("log")
    if ylim[1] > ylim[0]:
        # set by the largest rungs (+-3 SE): the smallest rungs' bars may leave the frame
        pad = 0.1 * (ylim[1] - ylim[0])
        ax2.set_ylim(ylim[0] - pad, ylim[1] + pad)
    ax2.set_ylabel("c2/c1 - reference  (bars: combined SE)")
    ax2.set_title("(b) error vs reference = DSMC exact, largest budget, own seed\n"
                  "(red rings: > 3 SE from the reference; curve levelling off away from 0 = "
                  "biased method; green: +-5e-4)", fontsize=9)
    ax2.text(0.01, 0.02, "solid/circles: point A (m0/m = s0/s = 1);  dashed/squares: point B "
             "(m0/m = 2, s0/s = 1/2);  alpha = alpha0 = 0.8", transform=ax2.transAxes, fontsize=7,
             va="bottom")
    fig.suptitle(f"hcs-tracer speed vs accuracy, c2/c1 at alpha = alpha0 = 0.8  ({note})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _fmt(x, nd=5):
    return "—" if x is None else f"{x:.{nd}f}"


def table_md(records, summary, meta):
    lines = [f"Command: `{meta['command']}` — {meta['date']}, {meta['machine']}; "
             f"load: `{meta['uptime_start']}` at the start, `{meta['uptime_end']}` at the end; "
             f"total wall {meta['total_wall_seconds']:.0f} s with {meta['jobs']} worker processes.",
             "", f"Every run: alpha = alpha0 = {ALPHA}, {REPLICAS} replicas, workers = 1; CPU seconds "
             "= process_time of the worker around dsmc_point/edmd_point. Error bars: jackknife SE over replicas.",
             ""]
    for point in summary:
        pt = POINTS[point]
        ref = summary[point]["reference"]
        lines.append(f"### Point {pt['label']}")
        lines.append("")
        if ref:
            lines.append(f"Reference (DSMC exact, {ref['budget']:.3g} tracer collisions, seed "
                         f"{ref['seed']}): c2/c1 = {ref['c2/c1']:.5f} ± {ref['c2/c1_se']:.5f}, "
                         f"c3/c2 = {ref['c3/c2']:.5f} ± {ref['c3/c2_se']:.5f}, MSD/N = "
                         f"{_fmt(ref['msd_per_collision'], 4)} ± {_fmt(ref['msd_per_collision_se'], 4)}"
                         f" ({ref['cpu_seconds']:.0f} CPU s)."
                         + (f" Paper (Table I): c2/c1 = 0.500(0), c3/c2 = 0.506(1)."
                            if pt["paper"] else ""))
            lines.append("")
        lines.append("| variant | budget | CPU s | wall s | c2/c1 | SE | c3/c2 | SE | MSD/N | SE |")
        lines.append("|---|---:|---:|---:|---|---|---|---|---|---|")
        for variant in VARIANTS:
            for r in sorted([r for r in records if r["point"] == point and r["variant"] == variant],
                            key=lambda r: r["budget"]):
                name = variant + (" (reference)" if r["reference"] else "")
                if "error" in r:
                    lines.append(f"| {name} | {r['budget']:.3g} | {r['cpu_seconds']:.1f} | "
                                 f"{r['wall_seconds']:.1f} | FAILED: {r['error'][:120]} | | | | | |")
                    continue
                lines.append(f"| {name} | {r['budget']:.3g} | {r['cpu_seconds']:.1f} | "
                             f"{r['wall_seconds']:.1f} | {_fmt(r['c2/c1'])} | {_fmt(r['c2/c1_se'])} | "
                             f"{_fmt(r['c3/c2'])} | {_fmt(r['c3/c2_se'])} | "
                             f"{_fmt(r['msd_per_collision'], 4)} | {_fmt(r['msd_per_collision_se'], 4)} |")
        lines.append("")
        lines.append("| variant | CPU s to SE(c2/c1) ≤ 5e-4 | how | bias at largest budget | "
                     "in combined SE | verdict | failure mode probed |")
        lines.append("|---|---:|---|---|---:|---|---|")
        for variant, e in summary[point]["variants"].items():
            t = e["time_to_target_cpu_seconds"]
            bias = (f"{e['bias']:+.5f} ± {e['bias_combined_se']:.5f}" if "bias" in e else "—")
            z = f"{e['bias_in_se']:+.1f}" if "bias_in_se" in e else "—"
            lines.append(f"| {variant} | {'—' if t is None else f'{t:.3g}'} | "
                         f"{e['time_to_target_how']} | {bias} | {z} | {e.get('verdict', '—')} | "
                         f"{e['failure_mode_probed']} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke run (< 1 min)")
    ap.add_argument("--jobs", type=int, default=2,
                    help="worker processes running rungs side by side (each rung uses one core)")
    ap.add_argument("--output-prefix", default=os.path.join(RESULTS, "speed_accuracy"),
                    help="write <prefix>.json/.md/.png")
    ap.add_argument("--extend", metavar="PATH",
                    help="load the runs of an earlier JSON of the same mode and run only the rungs "
                         "it lacks (same seeds), then report on all of them")
    ap.add_argument("--from-json", metavar="PATH",
                    help="re-analyse and re-plot the runs of an earlier JSON (no simulation)")
    args = ap.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as f:
            old = json.load(f)
        return report(old["meta"], old["runs"], args.output_prefix)
    mode = "quick" if args.quick else "full"
    command = "python benchmarks/speed_accuracy.py" + (" --quick" if args.quick else "") + \
        ("" if args.jobs == 2 else f" --jobs {args.jobs}")
    meta = {"command": command, "mode": mode, "jobs": args.jobs,
            "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": f"{platform.machine()} {os.cpu_count()} CPUs, Python {platform.python_version()}",
            "uptime_start": _uptime(), "load_start": _load(), "target_se": TARGET_SE,
            "alpha": ALPHA, "replicas": REPLICAS, "points": POINTS, "ladders": LADDERS[mode],
            "edmd_system": EDMD_SYSTEM,
            "variants": {k: {"method": m, "options": o, "failure_mode": f}
                         for k, (m, o, f) in VARIANTS.items()},
            "reference": "DSMC exact (dt = 0, N_gas = 20000) with seed "
                         f"{REFERENCE_SEED} at {LADDERS[mode]['reference']} tracer collisions"}
    try:
        import hcs_tracer
        meta["version"] = getattr(hcs_tracer, "__version__", None)
    except Exception:  # pragma: no cover
        meta["version"] = None
    print(f"speed_accuracy ({mode}); {meta['uptime_start']}", flush=True)
    tasks = make_tasks(mode)
    records = []
    if args.extend:
        with open(args.extend) as f:
            old = json.load(f)
        if old["meta"]["mode"] != mode:
            raise ValueError(f"--extend {args.extend}: mode {old['meta']['mode']!r} differs from {mode!r}")
        records = list(old["runs"])
        have = {(r["point"], r["variant"], r["budget"], bool(r["reference"])) for r in records}
        tasks = [t for t in tasks if (t["point"], t["variant"], t["budget"],
                                      bool(t.get("reference", False))) not in have]
        prev = old["meta"]
        meta["command"] = prev["command"] + "; then " + command + f" --extend {args.extend}"
        meta["date"] = prev["date"] + f"; extended {meta['date']}"
        meta["uptime_start"] = prev["uptime_start"] + f"; extension: {meta['uptime_start']}"
        meta["load_start"] = prev["load_start"]
        meta["first_pass_wall_seconds"] = prev["total_wall_seconds"]
        print(f"extending {args.extend}: {len(tasks)} new rungs", flush=True)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs, initializer=_warm_up) as pool:
        for rec in pool.map(run_one, tasks):
            records.append(rec)
            status = rec.get("error") or (f"c2/c1 = {rec['c2/c1']:.5f} ± {rec['c2/c1_se']:.5f}"
                                          if _ok(rec) else "no estimate")
            print(f"  [{time.perf_counter() - t0:6.0f} s] {rec['point']} {rec['variant']:15s} "
                  f"{rec['budget']:>10.3g}{' (ref)' if rec['reference'] else '      '} "
                  f"cpu {rec['cpu_seconds']:7.1f} s  {status}", flush=True)
    meta["total_wall_seconds"] = time.perf_counter() - t0 + meta.get("first_pass_wall_seconds", 0.0)
    meta["uptime_end"] = _uptime()
    meta["load_end"] = _load()
    return report(meta, records, args.output_prefix)


def report(meta, records, prefix):
    summary = analyse(records)
    os.makedirs(os.path.dirname(prefix) or ".", exist_ok=True)
    md = table_md(records, summary, meta)
    with open(prefix + ".json", "w") as f:
        json.dump({"meta": meta, "summary": summary, "runs": records}, f, indent=1, default=float)
    with open(prefix + ".md", "w") as f:
        f.write("# Speed vs accuracy (benchmarks/speed_accuracy.py)\n\n" + md + "\n")
    load_note = (f"load avg {meta['load_start'].get('load1', float('nan')):.1f} -> "
                 f"{meta['load_end'].get('load1', float('nan')):.1f} on 2 cores, {meta['mode']}")
    plot(records, summary, prefix + ".png", load_note)
    print()
    print(md)
    print(f"wrote {prefix}.{{json,md,png}}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
