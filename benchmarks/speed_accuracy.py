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
import contextlib
import datetime as _dt
import json
import math
import os
import platform
import subprocess
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed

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


def _warm_up_test_particles():
    from edmd.point import point_parameters
    from hcs_tracer.points import edmd_point

    p = point_parameters(ALPHA, ALPHA, 2.0, 1.0, density=0.01, tracer_collisions=400,
                         gas_particles=200, tracers_per_gas=1, tracer_model="test",
                         equilibration=1.0)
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
    with _measured(rec):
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
    return rec


@contextlib.contextmanager
def _measured(rec):
    """CPU (process_time) and wall seconds of the block into ``rec``, then the load; an
    exception in the block becomes rec["error"]: a failing method is a measured outcome."""
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        yield
    except Exception as exc:
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["traceback"] = traceback.format_exc(limit=3)
    finally:
        rec["cpu_seconds"] = time.process_time() - c0
        rec["wall_seconds"] = time.perf_counter() - t0
        rec["load_end"] = _load()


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


# ---------------------------------------------------------------- the EDMD n -> 0 ladder
#
# ``--edmd-ladder``: test-particle EDMD at one point over a grid of densities and test
# particles per gas sphere (TF), to choose the n -> 0 procedure of edmd.dilute_limit by measured
# CPU time to SE(c2/c1) = TARGET_SE at n -> 0.  Every cell runs ``replicas`` replicas of Q
# counted collisions per tracer (the same Q in every cell, so the E + slowest-tracer overhead
# per counted collision is the same and the cells differ only by n and TF).
EDMD_LADDER = {
    "full": {"alpha": ALPHA, "mass_ratio": 2.0, "size_ratio": 1.0, "gas_particles": 4000,
             "replicas": 4, "collisions_per_tracer": 64,
             "densities": [0.001, 0.002, 0.003, 0.005, 0.01, 0.02, 0.03],
             "tracers_per_gas": [1, 4], "extra_cells": [[0.003, 8]],
             # [n, TF, Q, replicas]: other splits of the same collisions per replica between
             # test particles and collisions per test particle (TF Q = 256 and 512)
             "q_cells": [[0.003, 1, 256, 2], [0.003, 2, 128, 2], [0.003, 4, 128, 2]],
             "linear_up_to": 0.02, "dsmc_reference": 16_000_000, "dsmc_replicas": 10},
    # smoke run (< 1 min after compilation): a small box, three cells
    "quick": {"alpha": ALPHA, "mass_ratio": 2.0, "size_ratio": 1.0, "gas_particles": 500,
              "replicas": 4, "collisions_per_tracer": 16, "densities": [0.005, 0.01, 0.02],
              "tracers_per_gas": [1], "extra_cells": [[0.01, 2]], "q_cells": [[0.01, 1, 64, 2]],
              "linear_up_to": 0.02,
              "dsmc_reference": 200_000, "dsmc_replicas": 4},
}
LADDER_SEED = 20_000
LADDER_REFERENCE_SEED = 9002


def ladder_tasks(mode):
    """The cells of the ladder (and its DSMC n = 0 reference), longest first."""
    cfg = EDMD_LADDER[mode]
    q, reps = cfg["collisions_per_tracer"], cfg["replicas"]
    cells = [[n, tf, q, reps] for n in cfg["densities"] for tf in cfg["tracers_per_gas"]]
    cells += [[*c, q, reps] for c in cfg["extra_cells"] if [*c, q, reps] not in cells]
    cells += [list(c) for c in cfg.get("q_cells", [])]
    tasks = [{"kind": "dsmc", "mode": mode, "budget": cfg["dsmc_reference"],
              "seed": LADDER_REFERENCE_SEED}]
    for n, tf, q_cell, reps_cell in cells:
        i = cfg["densities"].index(n) if n in cfg["densities"] else len(cfg["densities"])
        seed = LADDER_SEED + 100 * i + int(tf) + (0 if q_cell == q else 10 * (1 + q_cell // 64))
        tasks.append({"kind": "edmd", "mode": mode, "density": n, "tracers_per_gas": tf,
                      "q": q_cell, "reps": reps_cell, "seed": seed})
    # rough CPU: 1/R falls as n (cell crossings) and a TF-fold budget costs about TF^0.8
    cost = {"dsmc": lambda t: 2e-6 * t["budget"],
            "edmd": lambda t: (t["tracers_per_gas"] ** 0.8 * t["q"] * t["reps"]
                               / t["density"] ** 0.6)}
    return sorted(tasks, key=lambda t: -cost[t["kind"]](t))


def _warm_up_ladder():
    """Compile the test-particle EDMD and the DSMC kernels in this worker."""
    from hcs_tracer.points import dsmc_point

    dsmc_point(ALPHA, ALPHA, 2.0, 1.0, tracer_collisions=4000, replicas=1, seed=1, workers=1,
               quiet=True, gas_particles=200, max_lag=16, msd_max_collisions=16)
    _warm_up_test_particles()


_CELL_KEYS = ("tracer_collisions", "collisions", "box_length", "critical_length", "cell_size",
              "clustering_warning", "collisions_per_second", "temperature_ratio",
              "temperature_ratio_se", "msd_per_collision", "msd_per_collision_se")


def _cell_q(task, cfg):
    """(Q, replicas) of a ladder cell (a task or its record)."""
    return task.get("q", cfg["collisions_per_tracer"]), task.get("reps", cfg["replicas"])


def run_ladder_cell(task):
    """One cell (or the DSMC reference) of the ladder: a flat record; a failure is a record."""
    from hcs_tracer.points import dsmc_point, edmd_point

    cfg = EDMD_LADDER[task["mode"]]
    point = (cfg["alpha"], cfg["alpha"], cfg["mass_ratio"], cfg["size_ratio"])
    rec = dict(task, load_start=_load())
    with _measured(rec):
        if task["kind"] == "dsmc":
            rec["replicas"] = cfg["dsmc_replicas"]
            out = dsmc_point(*point, tracer_collisions=task["budget"],
                             replicas=cfg["dsmc_replicas"], seed=task["seed"], workers=1,
                             quiet=True)
        else:
            from edmd.dilute_limit import check_box
            from edmd.point import point_parameters

            n, tf = task["density"], task["tracers_per_gas"]
            q, reps = _cell_q(task, cfg)
            check_box(cfg["alpha"], n, cfg["gas_particles"], what="--edmd-ladder")
            tracers = int(round(tf * cfg["gas_particles"]))
            p = point_parameters(*point, density=n, replicas=reps,
                                 tracer_collisions=q * tracers * reps,
                                 gas_particles=cfg["gas_particles"], tracers_per_gas=tf,
                                 tracer_model="test")
            rec.update({"replicas": reps, "gas_particles": p.gas_particles,
                        "tracers": p.tracers, "collisions_per_tracer": p.collisions_per_tracer,
                        "tracer_discard": p.tracer_discard, "max_lag": p.max_lag})
            out = edmd_point(p, replicas=reps, seed=task["seed"], workers=1, quiet=True)
        r, rse = out["ratios"], out["ratios_se"]
        rec["c2/c1"], rec["c2/c1_se"] = r[0], rse[0]
        rec["c3/c2"], rec["c3/c2_se"] = r[1], rse[1]
        rec.update({k: out[k] for k in _CELL_KEYS if k in out})
        # per-collision standard deviation: SE = s / sqrt(N)
        rec["s"] = rec["c2/c1_se"] * math.sqrt(rec["tracer_collisions"])
        if task["kind"] == "edmd":
            rec["box_over_critical_length"] = rec["box_length"] / rec["critical_length"]
    if "error" not in rec:
        # counted tracer collisions per CPU second (compile excluded: warmed-up worker)
        rec["rate"] = rec["tracer_collisions"] / rec["cpu_seconds"]
    return rec


def _pooled_s(cells):
    """sqrt of the dof-weighted mean of s^2 over cells (each jackknife SE has replicas - 1
    dof) and its SE, s / sqrt(2 dof) (chi-square with dof degrees of freedom)."""
    dof = [c["replicas"] - 1 for c in cells]
    s2 = sum(d * c["s"] ** 2 for d, c in zip(dof, cells)) / sum(dof)
    return math.sqrt(s2), math.sqrt(s2) / math.sqrt(2 * sum(dof))


def _weighted_polyfit(n, y, se, degree):
    """Coefficients (highest power first), their SEs, chi^2 and dof of the weighted LSQ
    polynomial (errors taken as known)."""
    import numpy as np

    n, y, se = (np.asarray(v, dtype=float) for v in (n, y, se))
    coef, cov = np.polyfit(n, y, degree, w=1.0 / se, cov="unscaled")
    chi2 = float(np.sum(((y - np.polyval(coef, n)) / se) ** 2))
    return ([float(c) for c in coef], [float(math.sqrt(v)) for v in np.diag(cov)], chi2,
            len(n) - degree - 1)


def _chi2_p(chi2, dof):
    from scipy.stats import chi2 as chi2_dist

    return float(chi2_dist.sf(chi2, dof)) if dof > 0 else None


def _design_time(n_a, n_b, rates, direct):
    """CPU seconds of the two-density design (n_a, n_b) at the optimal split, and the split."""
    from edmd.dilute_limit import collision_shares, cost_factor

    f = cost_factor([n_a, n_b], [rates[n_a], rates[n_b]])
    share_a, share_b = collision_shares(n_a, n_b, rates[n_b] / rates[n_a])
    return {"densities": [n_a, n_b], "F": f, "cpu_seconds": direct * f,
            "collisions": [direct * share_a, direct * share_b],
            "rate_ratio": rates[n_b] / rates[n_a]}


def analyse_ladder(records, cfg):
    """Rates, s, the fits of c2/c1(n) and the CPU seconds of every n -> 0 design."""
    from edmd.dilute_limit import DESIGN, extrapolate_to_zero

    every = sorted([r for r in records if r["kind"] == "edmd" and "error" not in r],
                   key=lambda r: (r["density"], r["tracers_per_gas"]))
    main_q = (cfg["collisions_per_tracer"], cfg["replicas"])
    # the rates of the designs come from the cells at the ladder's Q; the others (q_cells)
    # measure how R changes with Q, and add their values and s
    cells = [c for c in every if _cell_q(c, cfg) == main_q]
    ref = next((r for r in records if r["kind"] == "dsmc" and "error" not in r), None)
    out = {"errors": [f"{r['kind']} n={r.get('density')} TF={r.get('tracers_per_gas')}: "
                      f"{r['error']}" for r in records if "error" in r]}
    if not cells:
        return out
    tfs = sorted({c["tracers_per_gas"] for c in cells})
    densities = sorted({c["density"] for c in cells})
    s_all, s_all_se = _pooled_s(every)
    out["s_pooled"] = {"all": [s_all, s_all_se]}
    for tf in tfs:
        out["s_pooled"][str(tf)] = list(_pooled_s([c for c in every
                                                    if c["tracers_per_gas"] == tf]))
    q_effect = []
    for c in every:
        if _cell_q(c, cfg) == main_q:
            continue
        base = next((b for b in cells if b["density"] == c["density"]
                     and b["tracers_per_gas"] == c["tracers_per_gas"]), None)
        q_effect.append({"density": c["density"], "tracers_per_gas": c["tracers_per_gas"],
                         "q": _cell_q(c, cfg)[0], "replicas": _cell_q(c, cfg)[1],
                         "collisions_per_replica": c["tracer_collisions"] / _cell_q(c, cfg)[1],
                         "rate": c["rate"], "s": c["s"],
                         "rate_over_ladder_q": None if base is None else c["rate"] / base["rate"]})
    out["q_effect"] = q_effect
    # c2/c1 at each density: the cells combined with SE = s_pooled / sqrt(N) (the pooled s is
    # steadier than each 4-replica jackknife SE, so the weights do not follow its noise)
    per_n = []
    for n in densities:
        cs = [c for c in every if c["density"] == n]
        total = sum(c["tracer_collisions"] for c in cs)
        value = sum(c["tracer_collisions"] * c["c2/c1"] for c in cs) / total
        per_n.append({"density": n, "c2/c1": value, "c2/c1_se": s_all / math.sqrt(total),
                      "tracer_collisions": total})
    out["c2/c1_by_density"] = per_n
    fits = {}
    lin = [d for d in per_n if d["density"] <= cfg["linear_up_to"] + 1e-12]
    if len(lin) >= 2:
        a, sa, b, sb = extrapolate_to_zero([d["density"] for d in lin],
                                           [d["c2/c1"] for d in lin],
                                           [d["c2/c1_se"] for d in lin])
        _, _, chi2, dof = _weighted_polyfit([d["density"] for d in lin],
                                            [d["c2/c1"] for d in lin],
                                            [d["c2/c1_se"] for d in lin], 1)
        fits["line"] = {"up_to": cfg["linear_up_to"], "intercept": a, "intercept_se": sa,
                        "slope": b, "slope_se": sb, "chi2": chi2, "dof": dof,
                        "p": _chi2_p(chi2, dof)}
    args = ([d["density"] for d in per_n], [d["c2/c1"] for d in per_n],
            [d["c2/c1_se"] for d in per_n])
    if len(per_n) > len(lin) and len(per_n) >= 3:
        coef, se, chi2, dof = _weighted_polyfit(*args, 1)
        fits["line_all"] = {"up_to": max(densities), "intercept": coef[1],
                            "intercept_se": se[1], "slope": coef[0], "slope_se": se[0],
                            "chi2": chi2, "dof": dof, "p": _chi2_p(chi2, dof)}
    if len(per_n) >= 4:
        coef, se, chi2, dof = _weighted_polyfit(*args, 2)
        fits["quadratic_all"] = {"up_to": max(densities), "intercept": coef[2],
                                 "intercept_se": se[2], "slope": coef[1], "slope_se": se[1],
                                 "curvature": coef[0], "curvature_se": se[0], "chi2": chi2,
                                 "dof": dof, "p": _chi2_p(chi2, dof)}
    out["fits"] = fits
    if ref is not None:
        out["dsmc_reference"] = {k: ref[k] for k in ("budget", "seed", "replicas", "c2/c1",
                                                    "c2/c1_se", "cpu_seconds", "rate", "s")}
        for name, fit in fits.items():
            comb = math.hypot(fit["intercept_se"], ref["c2/c1_se"])
            fit["intercept_minus_dsmc_in_se"] = (fit["intercept"] - ref["c2/c1"]) / comb
    # CPU seconds to SE(c2/c1) = TARGET_SE at n -> 0
    direct = (s_all / TARGET_SE) ** 2
    slope = fits.get("line", {}).get("slope")
    slope_se = fits.get("line", {}).get("slope_se")
    rates = {str(tf): {c["density"]: c["rate"] for c in cells if c["tracers_per_gas"] == tf}
             for tf in tfs}
    best_tf = {}
    for n in densities:
        tf = max((c for c in cells if c["density"] == n), key=lambda c: c["rate"])
        best_tf[n] = tf["tracers_per_gas"]
    rates["best"] = {n: max(c["rate"] for c in cells if c["density"] == n) for n in densities}
    singles, pairs = [], []
    quad = fits.get("quadratic_all")
    for key, r in rates.items():
        for n in sorted(r):
            e = {"tracers_per_gas": best_tf[n] if key == "best" else int(key), "set": key,
                 "density": n, "rate": r[n], "cpu_seconds": direct / r[n]}
            if slope is not None:
                bias = slope * n
                e.update({"bias": bias, "bias_se": slope_se * n,
                          "bias_over_target": bias / TARGET_SE})
                # CPU to an RMS error sqrt(SE^2 + bias^2) = TARGET_SE: SE^2 = target^2 - bias^2
                e["cpu_seconds_rms"] = (s_all ** 2 / (TARGET_SE ** 2 - bias ** 2) / r[n]
                                        if abs(bias) < TARGET_SE else None)
            singles.append(e)
        ns = sorted(r)
        for i, n_a in enumerate(ns):
            for n_b in ns[i + 1:]:
                d = _design_time(n_a, n_b, r, direct)
                d.update({"set": key, "tracers_per_gas": [best_tf[n] if key == "best"
                                                          else int(key) for n in (n_a, n_b)],
                          "linear_range": n_b <= cfg["linear_up_to"] + 1e-12})
                if quad is not None:
                    # Q = a + b n + c n^2: the line through n_a, n_b misses a by -c n_a n_b
                    d["curvature_bias"] = -quad["curvature"] * n_a * n_b
                    d["curvature_bias_se"] = quad["curvature_se"] * n_a * n_b
                pairs.append(d)
    out["direct_collisions"] = direct
    out["singles"] = singles
    out["pairs"] = pairs
    usable = [p for p in pairs if p["linear_range"]]
    if usable:
        best = min(usable, key=lambda p: p["cpu_seconds"])
        out["best_pair"] = best
        tf_key = str(int(DESIGN["tracers_per_gas"]))
        n_a, n_b = DESIGN["densities"]
        mine = next((p for p in pairs if p["set"] == tf_key and p["densities"] == [n_a, n_b]),
                    None)
        same = [p for p in usable if p["set"] == tf_key]
        if same:
            out["best_pair_design_tf"] = min(same, key=lambda p: p["cpu_seconds"])
        if mine is not None:
            out["design"] = dict(mine, design=DESIGN,
                                 over_best=mine["cpu_seconds"] / best["cpu_seconds"])
            if same:
                out["design"]["over_best_design_tf"] = (
                    mine["cpu_seconds"] / out["best_pair_design_tf"]["cpu_seconds"])
            out["design"]["is_best_within_15_percent"] = out["design"]["over_best"] <= 1.15
    return out


def ladder_md(records, summary, meta, cfg):
    lines = [f"Command: `{meta['command']}` — {meta['date']}, {meta['machine']}, hcs-tracer "
             f"{meta['version']}; load: `{meta['uptime_start']}` at the start, "
             f"`{meta['uptime_end']}` at the end; total wall {meta['total_wall_seconds']:.0f} s "
             f"with {meta['jobs']} worker processes.", "",
             f"Point: alpha = alpha0 = {cfg['alpha']}, m0/m = {cfg['mass_ratio']}, sigma0/sigma = "
             f"{cfg['size_ratio']}; test-particle tracers, N_gas = {cfg['gas_particles']}, "
             f"{cfg['replicas']} replicas a cell, Q = {cfg['collisions_per_tracer']} counted "
             "collisions per tracer and replica (the same in every cell). R = counted tracer "
             "collisions per CPU second (process_time of the worker around edmd_point, compiled "
             "beforehand); s = SE(c2/c1) sqrt(N), SE the jackknife over replicas.", "",
             "| n sigma^3 | TF | tracers | Q | replicas | N counted | CPU s | R (1/CPU s) | "
             "c2/c1 | SE | s | c3/c2 | SE | L/L_c | seed |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---:|---|---|---:|---:|"]
    for r in sorted([r for r in records if r["kind"] == "edmd"],
                    key=lambda r: (r["density"], r["tracers_per_gas"])):
        if "error" in r:
            lines.append(f"| {r['density']:g} | {r['tracers_per_gas']} | | | | | "
                         f"{r['cpu_seconds']:.1f} | FAILED: {r['error'][:100]} | | | | | | | "
                         f"{r['seed']} |")
            continue
        q, reps = _cell_q(r, cfg)
        lines.append(f"| {r['density']:g} | {r['tracers_per_gas']} | {r['tracers']} | {q} | "
                     f"{reps} | {r['tracer_collisions']:.3g} | {r['cpu_seconds']:.1f} | "
                     f"{r['rate'] / 1e3:.1f} k | {r['c2/c1']:.5f} | {r['c2/c1_se']:.5f} | "
                     f"{r['s']:.3f} | {r['c3/c2']:.5f} | {r['c3/c2_se']:.5f} | "
                     f"{r['box_over_critical_length']:.3f} | {r['seed']} |")
    lines.append("")
    ref = summary.get("dsmc_reference")
    if ref:
        lines.append(f"DSMC (n = 0) reference: c2/c1 = {ref['c2/c1']:.5f} ± {ref['c2/c1_se']:.5f}"
                     f" ({ref['budget']:.3g} collisions, {ref['replicas']} replicas, seed "
                     f"{ref['seed']}, {ref['cpu_seconds']:.0f} CPU s; s = {ref['s']:.3f}).")
        lines.append("")
    if "s_pooled" not in summary:
        return "\n".join(lines + summary["errors"])
    sp = summary["s_pooled"]
    lines.append("Pooled s (dof-weighted mean of s^2): " + ", ".join(
        f"{'all cells' if k == 'all' else 'TF = ' + k}: {v[0]:.3f} ± {v[1]:.3f}"
        for k, v in sp.items()) + ".")
    for n in sorted({e["density"] for e in summary.get("q_effect", [])}):
        lines.append("")
        lines.append(f"Test particles against collisions per test particle at n = {n:g} (R per "
                     "cell; the same counted collisions per replica, TF Q N_gas, in a column):")
        lines.append("")
        group = [c for c in records if c["kind"] == "edmd" and "error" not in c
                 and c["density"] == n]
        budgets = sorted({c["tracers_per_gas"] * _cell_q(c, cfg)[0] for c in group})
        lines.append("| TF \\ TF Q | " + " | ".join(str(b) for b in budgets) + " |")
        lines.append("|---|" + "---:|" * len(budgets))
        for tf in sorted({c["tracers_per_gas"] for c in group}):
            row = []
            for b in budgets:
                c = next((c for c in group if c["tracers_per_gas"] == tf
                          and tf * _cell_q(c, cfg)[0] == b), None)
                row.append("" if c is None else f"{c['rate'] / 1e3:.1f} k (Q = {_cell_q(c, cfg)[0]})")
            lines.append(f"| {tf} | " + " | ".join(row) + " |")
    lines.append("")
    lines.append("Fits of c2/c1(n) (the cells of a density combined; SE = s_pooled/sqrt(N)):")
    lines.append("")
    lines.append("| fit | n range | c2/c1(0) | SE | slope | SE | curvature | chi^2 / dof | p | "
                 "(c2/c1(0) - DSMC)/SE |")
    lines.append("|---|---|---|---|---|---|---|---|---|---:|")
    for name, f in summary["fits"].items():
        curv = (f"{f['curvature']:.2f} ± {f['curvature_se']:.2f}" if "curvature" in f else "—")
        z = f.get("intercept_minus_dsmc_in_se")
        lines.append(f"| {name} | n ≤ {f['up_to']:g} | {f['intercept']:.5f} | "
                     f"{f['intercept_se']:.5f} | {f['slope']:.3f} | {f['slope_se']:.3f} | {curv} | "
                     f"{f['chi2']:.2f} / {f['dof']} | "
                     f"{'—' if f['p'] is None else format(f['p'], '.2f')} | "
                     f"{'—' if z is None else format(z, '+.1f')} |")
    lines.append("")
    lines.append(f"CPU seconds to SE(c2/c1) = {TARGET_SE:g} at n -> 0: N = (s_pooled/"
                 f"{TARGET_SE:g})^2 = {summary['direct_collisions']:.3g} direct collisions, times "
                 "F = 1/R (one density) or F = (w_a/sqrt(R_a) + w_b/sqrt(R_b))^2 (two, optimal "
                 "split). One density: bias b n from the line's slope; 'CPU s to RMS' makes "
                 f"sqrt(SE^2 + (b n)^2) = {TARGET_SE:g} (none if |b n| ≥ the target).")
    lines.append("")
    lines.append("| one density | TF | R | CPU s to SE | bias b n | bias / target | "
                 "CPU s to RMS |")
    lines.append("|---:|---|---:|---:|---|---:|---:|")
    for e in summary["singles"]:
        rms = e.get("cpu_seconds_rms")
        lines.append(f"| {e['density']:g} | {e['tracers_per_gas']}"
                     f"{' (best)' if e['set'] == 'best' else ''} | {e['rate'] / 1e3:.1f} k | "
                     f"{e['cpu_seconds']:.0f} | "
                     f"{e['bias']:+.5f} ± {e['bias_se']:.5f} | {e['bias_over_target']:+.2f} | "
                     f"{'—' if rms is None else format(rms, '.0f')} |")
    lines.append("")
    lines.append("Pairs: the 'best' TF set takes the fastest TF at each density; curvature bias "
                 "-c n_a n_b from the quadratic fit (c ± SE), the error of the line if c is real.")
    lines.append("")
    lines.append("| pair (n_a, n_b) | TF | R_b/R_a | F (µs) | N_a, N_b | CPU s to SE | "
                 "curvature bias | n_b in the linear range |")
    lines.append("|---|---|---:|---:|---|---:|---|---|")
    for p in sorted(summary["pairs"], key=lambda p: p["cpu_seconds"]):
        if p["set"] == "best" and all(str(t) == str(p["tracers_per_gas"][0])
                                      for t in p["tracers_per_gas"]):
            continue          # the same as that TF's row
        cb = (f"{p['curvature_bias']:+.5f} ± {p['curvature_bias_se']:.5f}"
              if "curvature_bias" in p else "—")
        lines.append(f"| ({p['densities'][0]:g}, {p['densities'][1]:g}) | "
                     f"{'/'.join(str(t) for t in p['tracers_per_gas'])} | {p['rate_ratio']:.2f} | "
                     f"{p['F'] * 1e6:.2f} | {p['collisions'][0]:.3g}, {p['collisions'][1]:.3g} | "
                     f"{p['cpu_seconds']:.0f} | {cb} | {'yes' if p['linear_range'] else 'no'} |")
    lines.append("")
    if "best_pair" in summary:
        b = summary["best_pair"]
        lines.append(f"Cheapest pair in the linear range: ({b['densities'][0]:g}, "
                     f"{b['densities'][1]:g}), TF {b['tracers_per_gas']}, {b['cpu_seconds']:.0f} "
                     "CPU s.")
    if "design" in summary:
        d = summary["design"]
        lines.append(f"edmd.dilute_limit.DESIGN {d['design']}: {d['cpu_seconds']:.0f} CPU s, "
                     f"{d['over_best']:.2f} × the cheapest pair "
                     f"({'within' if d['is_best_within_15_percent'] else 'beyond'} 15 %).")
        if "best_pair_design_tf" in summary:
            b = summary["best_pair_design_tf"]
            lines.append(f"Cheapest pair at DESIGN's TF: ({b['densities'][0]:g}, "
                         f"{b['densities'][1]:g}), {b['cpu_seconds']:.0f} CPU s; DESIGN "
                         f"{d['over_best_design_tf']:.2f} × that.")

    return "\n".join(lines + [""] + summary["errors"])


def plot_ladder(records, summary, cfg, path, note):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    every = [r for r in records if r["kind"] == "edmd" and "error" not in r]
    main_q = (cfg["collisions_per_tracer"], cfg["replicas"])
    cells = [c for c in every if _cell_q(c, cfg) == main_q]
    tfs = sorted({c["tracers_per_gas"] for c in every})
    colors = dict(zip(tfs, ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]))
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(16, 5.2))
    for c in every:
        if _cell_q(c, cfg) != main_q:
            ax1.plot([c["density"] * 1.03], [c["rate"]], "D", mfc="none", ms=7,
                     color=colors[c["tracers_per_gas"]])
            ax1.annotate(f" TF {c['tracers_per_gas']}, Q {_cell_q(c, cfg)[0]}",
                         (c["density"] * 1.03, c["rate"]), fontsize=6)
            ax2.errorbar([c["density"] * 1.06], [c["c2/c1"]], yerr=[c["c2/c1_se"]], fmt="D",
                         mfc="none", ms=4, capsize=2, color=colors[c["tracers_per_gas"]])
    for tf in tfs:
        cs = sorted([c for c in cells if c["tracers_per_gas"] == tf], key=lambda c: c["density"])
        if not cs:
            continue
        n = np.array([c["density"] for c in cs])
        ax1.plot(n, [c["rate"] for c in cs], "o-", color=colors[tf],
                 label=f"TF = {tf}, Q = {main_q[0]}")
        shift = 1 + 0.04 * (tfs.index(tf) - (len(tfs) - 1) / 2)
        ax2.errorbar(n * shift, [c["c2/c1"] for c in cs], yerr=[c["c2/c1_se"] for c in cs],
                     fmt="o", color=colors[tf], ms=4, capsize=2, label=f"EDMD, TF = {tf}")
    ax1.set_xscale("log"); ax1.set_yscale("log")
    ax1.set_xlabel("n sigma^3"); ax1.set_ylabel("R: counted tracer collisions per CPU second")
    ax1.set_title(f"(a) rate, N_gas = {cfg['gas_particles']}, TF test particles per gas sphere,\n"
                  "Q counted collisions each (diamonds: other TF x Q)", fontsize=9)
    ax1.legend(fontsize=8)
    fits = summary.get("fits", {})
    nn = np.linspace(0, max(c["density"] for c in cells) * 1.05, 100)
    if "line" in fits:
        f = fits["line"]
        ax2.plot(nn, f["intercept"] + f["slope"] * nn, "k-", lw=1,
                 label=f"line over n ≤ {f['up_to']:g}: {f['intercept']:.4f} ± "
                       f"{f['intercept_se']:.4f} + {f['slope']:.2f} n (chi2 {f['chi2']:.1f}/"
                       f"{f['dof']})")
    if "quadratic_all" in fits:
        f = fits["quadratic_all"]
        ax2.plot(nn, f["intercept"] + f["slope"] * nn + f["curvature"] * nn ** 2, "k:", lw=1,
                 label=f"quadratic over all n (curvature {f['curvature']:.1f} ± "
                       f"{f['curvature_se']:.1f})")
    ref = summary.get("dsmc_reference")
    if ref:
        ax2.errorbar([0], [ref["c2/c1"]], yerr=[ref["c2/c1_se"]], fmt="s", color="k", mfc="w",
                     capsize=3, label="DSMC (n = 0)")
    ax2.set_xlabel("n sigma^3"); ax2.set_ylabel("c2/c1  (jackknife SE)")
    ax2.set_title("(b) c2/c1 against density")
    ax2.legend(fontsize=7)
    singles = [e for e in summary.get("singles", []) if e["set"] != "best"]
    for tf in tfs:
        es = [e for e in singles if e["tracers_per_gas"] == tf]
        if not es:
            continue
        ax3.plot([e["density"] for e in es], [e["cpu_seconds"] for e in es], "o--",
                 color=colors[tf], mfc="none", label=f"one density, TF = {tf} (SE only, biased)")
        rms = [e for e in es if e.get("cpu_seconds_rms")]
        ax3.plot([e["density"] for e in rms], [e["cpu_seconds_rms"] for e in rms], "x",
                 color=colors[tf], ms=7)
        pairs = [p for p in summary.get("pairs", []) if p["set"] == str(tf)
                 and p["linear_range"]]
        for n_b in sorted({p["densities"][1] for p in pairs}):
            ps = sorted([p for p in pairs if p["densities"][1] == n_b],
                        key=lambda p: p["densities"][0])
            ax3.plot([p["densities"][0] for p in ps], [p["cpu_seconds"] for p in ps], "-",
                     color=colors[tf], lw=0.6 + 2.5 * n_b / cfg["linear_up_to"], alpha=0.7)
    if "design" in summary:
        d = summary["design"]
        ax3.plot([d["densities"][0]], [d["cpu_seconds"]], "*", color="k", ms=14,
                 label=f"DESIGN {tuple(d['densities'])}, TF {d['tracers_per_gas'][0]}: "
                       f"{d['cpu_seconds']:.0f} s")
    if "best_pair" in summary:
        b = summary["best_pair"]
        ax3.plot([b["densities"][0]], [b["cpu_seconds"]], "P", color="r", ms=10,
                 label=f"cheapest pair {tuple(b['densities'])}, TF {b['tracers_per_gas']}: "
                       f"{b['cpu_seconds']:.0f} s")
    ax3.set_xscale("log"); ax3.set_yscale("log")
    ax3.set_xlabel("n sigma^3 (one density), n_a (pairs: lines, thicker = larger n_b)")
    ax3.set_ylabel(f"CPU seconds to SE(c2/c1) = {TARGET_SE:g} at n -> 0")
    ax3.set_title("(c) time to accuracy (x: one density to RMS error incl. bias)", fontsize=9)
    ax3.legend(fontsize=7)
    fig.suptitle(f"EDMD test-particle n -> 0 ladder, alpha = alpha0 = {cfg['alpha']}, m0/m = "
                 f"{cfg['mass_ratio']:g}, s0/s = {cfg['size_ratio']:g}  ({note})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report_ladder(meta, records, prefix):
    cfg = meta["ladder"]
    summary = analyse_ladder(records, cfg)
    os.makedirs(os.path.dirname(prefix) or ".", exist_ok=True)
    md = ladder_md(records, summary, meta, cfg)
    with open(prefix + ".json", "w") as f:
        json.dump({"meta": meta, "summary": summary, "runs": records}, f, indent=1,
                  default=float)
    with open(prefix + ".md", "w") as f:
        f.write("# EDMD n -> 0 ladder (benchmarks/speed_accuracy.py --edmd-ladder)\n\n" + md
                + "\n")
    note = (f"load avg {meta['load_start'].get('load1', float('nan')):.1f} -> "
            f"{meta['load_end'].get('load1', float('nan')):.1f} on 2 cores, {meta['mode']}")
    if any("error" not in r and r["kind"] == "edmd" for r in records):
        plot_ladder(records, summary, cfg, prefix + ".png", note)
    print()
    print(md)
    print(f"wrote {prefix}.{{json,md,png}}")
    return 0


def _machine_meta(command, mode, jobs):
    meta = {"command": command, "mode": mode, "jobs": jobs,
            "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": f"{platform.machine()} {os.cpu_count()} CPUs, "
                       f"Python {platform.python_version()}",
            "uptime_start": _uptime(), "load_start": _load(), "target_se": TARGET_SE}
    try:
        import hcs_tracer
        meta["version"] = getattr(hcs_tracer, "__version__", None)
    except Exception:  # pragma: no cover
        meta["version"] = None
    return meta


def _task_key(t):
    """What identifies a rung (a ladder cell) across runs of the same mode, for --extend."""
    if "kind" in t:   # a cell of the EDMD ladder (its records hold Q and the replicas run)
        if t["kind"] == "dsmc":
            return ("dsmc", t["budget"], t["seed"])
        return ("edmd", t["density"], t["tracers_per_gas"],
                t.get("q", t.get("collisions_per_tracer")), t.get("reps", t.get("replicas")))
    return (t["point"], t["variant"], t["budget"], bool(t.get("reference", False)))


def _describe(rec):
    if "kind" in rec:
        what = ("dsmc n=0 reference" if rec["kind"] == "dsmc" else
                f"edmd n={rec['density']:<6g} TF={rec['tracers_per_gas']}")
    else:
        what = (f"{rec['point']} {rec['variant']:15s} {rec['budget']:>10.3g}"
                f"{' (ref)' if rec['reference'] else '      '}")
    status = rec.get("error") or (f"c2/c1 = {rec['c2/c1']:.5f} ± {rec['c2/c1_se']:.5f}"
                                  if _ok(rec) else "no estimate")
    return f"{what} cpu {rec['cpu_seconds']:7.1f} s  {status}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke run (< 1 min)")
    ap.add_argument("--edmd-ladder", action="store_true",
                    help="the EDMD test-particle n -> 0 ladder instead of the variants "
                         "(writes <prefix>_edmd_ladder.{json,md,png})")
    ap.add_argument("--jobs", type=int, default=2,
                    help="worker processes running rungs side by side (each rung uses one core)")
    ap.add_argument("--output-prefix", default=None,
                    help="write <prefix>.json/.md/.png (default benchmarks/results/"
                         "speed_accuracy, or speed_accuracy_edmd_ladder for the ladder)")
    ap.add_argument("--extend", metavar="PATH",
                    help="load the runs of an earlier JSON of the same mode and run only the rungs "
                         "it lacks (same seeds), then report on all of them")
    ap.add_argument("--from-json", metavar="PATH",
                    help="re-analyse and re-plot the runs of an earlier JSON (no simulation)")
    args = ap.parse_args(argv)
    ladder = args.edmd_ladder
    if args.from_json:
        with open(args.from_json) as f:
            old = json.load(f)
        ladder = old["meta"]["mode"].startswith("edmd-ladder")
    prefix = args.output_prefix or os.path.join(
        RESULTS, "speed_accuracy_edmd_ladder" if ladder else "speed_accuracy")
    if args.from_json:
        return (report_ladder if ladder else report)(old["meta"], old["runs"], prefix)
    size = "quick" if args.quick else "full"
    mode = f"edmd-ladder {size}" if ladder else size
    command = ("python benchmarks/speed_accuracy.py" + (" --edmd-ladder" if ladder else "")
               + (" --quick" if args.quick else "")
               + ("" if args.jobs == 2 else f" --jobs {args.jobs}"))
    meta = _machine_meta(command, mode, args.jobs)
    if ladder:
        meta["ladder"] = EDMD_LADDER[size]
        from edmd.dilute_limit import DESIGN
        meta["design_at_run"] = DESIGN
        tasks, run, init, rep = ladder_tasks(size), run_ladder_cell, _warm_up_ladder, report_ladder
    else:
        meta.update({"alpha": ALPHA, "replicas": REPLICAS, "points": POINTS,
                     "ladders": LADDERS[mode], "edmd_system": EDMD_SYSTEM,
                     "variants": {k: {"method": m, "options": o, "failure_mode": f}
                                  for k, (m, o, f) in VARIANTS.items()},
                     "reference": "DSMC exact (dt = 0, N_gas = 20000) with seed "
                                  f"{REFERENCE_SEED} at {LADDERS[mode]['reference']} tracer "
                                  "collisions"})
        tasks, run, init, rep = make_tasks(mode), run_one, _warm_up, report
    print(f"speed_accuracy ({mode}); {meta['uptime_start']}", flush=True)
    records = []
    if args.extend:
        with open(args.extend) as f:
            old = json.load(f)
        if old["meta"]["mode"] != mode:
            raise ValueError(f"--extend {args.extend}: mode {old['meta']['mode']!r} differs from {mode!r}")
        records = list(old["runs"])
        have = {_task_key(r) for r in records}
        tasks = [t for t in tasks if _task_key(t) not in have]
        prev = old["meta"]
        meta["command"] = prev["command"] + "; then " + command + f" --extend {args.extend}"
        meta["date"] = prev["date"] + f"; extended {meta['date']}"
        meta["uptime_start"] = prev["uptime_start"] + f"; extension: {meta['uptime_start']}"
        meta["load_start"] = prev["load_start"]
        meta["first_pass_wall_seconds"] = prev["total_wall_seconds"]
        print(f"extending {args.extend}: {len(tasks)} new rungs", flush=True)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs, initializer=init) as pool:
        for fut in as_completed([pool.submit(run, t) for t in tasks]):
            records.append(fut.result())
            print(f"  [{time.perf_counter() - t0:6.0f} s] {_describe(records[-1])}", flush=True)
            # the runs so far, for --extend if this process is stopped
            with open(prefix + ".partial.json", "w") as f:
                json.dump({"meta": dict(meta, total_wall_seconds=time.perf_counter() - t0
                                        + meta.get("first_pass_wall_seconds", 0.0)),
                           "runs": records}, f, indent=1, default=float)
    os.remove(prefix + ".partial.json")
    meta["total_wall_seconds"] = time.perf_counter() - t0 + meta.get("first_pass_wall_seconds", 0.0)
    meta["uptime_end"] = _uptime()
    meta["load_end"] = _load()
    return rep(meta, records, prefix)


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
