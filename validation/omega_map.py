"""Where the perseverance Omega holds: c2/c1 - Omega over (alpha = alpha0, m0/m) by DSMC.

    .venv/bin/python validation/omega_map.py            # 270 points + 5 EDMD checks, ~20 min
    .venv/bin/python validation/omega_map.py --quick    # 27 points, 1 EDMD check (~20 s)

The grid is alpha = alpha0 = 0.1, 0.2, ..., 1 times m0/m = 10^(k/4), k = -4..4 (0.1 ... 10,
log-spaced), for sigma0/sigma = 1/2, 1, 2 (the map: 1777 CPU s, ~15 min on 2 idle cores; the
EDMD spot checks 757 CPU s).  Each sigma0/sigma is one resumable `hcs-tracer sweep` (a TOML
file and a record store under <out>/omega_map[_quick]_stores/): a rerun computes only what is
missing, and another budget or seed needs another --out.  What the records cost (CPU and wall
seconds, load) is kept with them in <stores>/cost.json.

The figure has one panel per sigma0/sigma: the measured c2/c1 minus the theory's Omega
(Eq. Omegafinal, colour), the contour |c2/c1 - Omega| = 0.01, the region Omega >= 1 where the
collisional series c_k ~ Omega^(k-1) does not decay and the MSD per collision
1/(1 - Omega) (Eq. ele2pa) does not exist (theory, hatched), the points whose measured series
had not decayed by k = K (the summary's msd_per_collision_converged), the points where the
Maxwellian T0/T (Eq. ecubeta, theory.temperature_ratio) differs from the measured one by more
than 2 %, and EDMD spot checks with z = (EDMD - DSMC)/combined SE of c2/c1.

Writes <out>/omega_map[_quick].{csv,png,md} (one CSV row per map point, every number with its
SE) and omega_map[_quick]_edmd.csv (the spot checks).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import resource
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")

ALPHAS = tuple(round(0.1 * i, 10) for i in range(1, 11))
MASS_RATIOS = tuple(float(f"{10.0 ** (k / 4):.4g}") for k in range(-4, 5))
SIZE_RATIOS = (0.5, 1.0, 2.0)
QUICK_ALPHAS = (0.2, 0.6, 1.0)
QUICK_MASS_RATIOS = (0.1, 1.0, 10.0)

# DSMC run of a map point.  5000 gas particles instead of the default 20000: at alpha = 0.1
# (m0/m = 1, 1/10 with sigma0/sigma = 2, 3.16 with 1/2) N_gas = 2000, 5000 and 20000 gave the
# same c2/c1 within 1.3e-3 and 1 SE, and the gas that every tracer needs is the fixed cost of
# a replica.  Few tracers counting many collisions each (Q = 500): every counted sequence
# starts just after a collision, with a collision-biased velocity, and the time average T0/T
# carries that start for ~m/m0 collisions of a light tracer (elastic gas, m0/m = 0.1, where
# T0/T = 1: 1.057 at the automatic Q = 34, 0.9997 +- 0.0010 at Q = 500).  The MSD window
# (msd_max_collisions) is not used here, so it is short.
DSMC_RUN = {"full": {"tracer_collisions": 8_000_000, "replicas": 8, "seed": 1,
                     "gas_particles": 5000, "tracers": 2000, "msd_max_collisions": 16},
            "quick": {"tracer_collisions": 200_000, "replicas": 3, "seed": 1,
                      "gas_particles": 1000, "tracers": 200, "msd_max_collisions": 16}}

OMEGA_TOLERANCE = 0.01         # |c2/c1 - Omega| beyond which Omega misses (the paper's claim)
TEMPERATURE_TOLERANCE = 0.02   # |T0/T (Maxwellian) / T0/T (measured) - 1| beyond which it misses

# EDMD spot checks.  How EDMD represents a tracer unlike a gas particle, in one place: real
# particles at a tracer fraction x of the box (a tracer equal to a gas particle makes every
# particle a tracer).  x must be small: hot tracers heat the gas.  At alpha = 0.7, m0/m = 5.623,
# sigma0/sigma = 1/2 (N = 2000, 2 replicas) T0/T came out 5.49(7), 7.36(11), 8.12(25) at
# x = 0.05, 0.01, 0.0025, against 7.980(25) by DSMC (test particles); c2/c1 moved by 0.003.
EDMD_TRACERS = {"tracer_model": "real", "tracer_fraction": 0.0025}
EDMD_RUN = {"full": {"particles": 4000, "replicas": 10, "seed": 1},
            "quick": {"particles": 500, "replicas": 2, "seed": 1}}
# (alpha = alpha0, m0/m, sigma0/sigma, counted collisions per tracer, densities n sigma^3):
# two gas-particle tracers (one at strong inelasticity, where c2/c1 - Omega is largest) at two
# densities, extrapolated linearly to n -> 0 as DSMC is the Boltzmann limit (at one density
# EDMD's c2/c1 carries an O(n) Enskog shift, +0.0018 at n sigma^3 = 0.01 and alpha = 0.8),
# and at n sigma^3 = 0.01 alone (where the counting error is larger than that shift) a heavy
# tracer, a light large one and a heavy small tracer near Omega -> 1 (Omega = 0.975)
SPOT_CHECKS = {"full": ((0.5, 1.0, 1.0, 100, (0.01, 0.02)), (0.2, 1.0, 1.0, 100, (0.01, 0.02)),
                        (0.9, 3.162, 1.0, 1000, (0.01,)), (0.7, 0.3162, 2.0, 1000, (0.01,)),
                        (0.7, 5.623, 0.5, 1000, (0.01,))),
               "quick": ((0.6, 1.0, 1.0, 40, (0.01, 0.02)),)}


def map_grid(quick: bool = False):
    """(alphas, mass ratios, size ratios) of the map."""
    if quick:
        return QUICK_ALPHAS, QUICK_MASS_RATIOS, SIZE_RATIOS
    return ALPHAS, MASS_RATIOS, SIZE_RATIOS


def _label(x: float) -> str:
    return f"{x:g}".replace(".", "p")


def sweep_config(size_ratio, alphas, mass_ratios, run: dict, store: str) -> str:
    """The TOML text of the DSMC sweep of one sigma0/sigma (alpha0 = alpha)."""
    lines = ['method = "dsmc"', f"size_ratio = {float(size_ratio)!r}", f'store = "{store}"']
    lines += [f"{k} = {int(v)}" for k, v in run.items()]
    lines += ["", "[grid]", f"alpha = [{', '.join(repr(float(a)) for a in alphas)}]",
              f"mass_ratio = [{', '.join(repr(float(m)) for m in mass_ratios)}]", ""]
    return "\n".join(lines)


def edmd_max_lag(alpha, mass_ratio, size_ratio) -> int:
    from edmd import default_max_lag

    return default_max_lag(alpha, alpha, mass_ratio, size_ratio)


def spot_config(spot, density, run: dict, store: str) -> str:
    """The TOML text of one EDMD spot check at one density (a sweep of one point)."""
    from edmd import EDMDParameters

    alpha, m0, s0, per_tracer, _ = spot
    k = edmd_max_lag(alpha, m0, s0)
    per_tracer = max(int(per_tracer), 2 * (k + 1))
    probe = EDMDParameters.from_fraction(alpha, alpha, m0, s0, particles=run["particles"],
                                         density=density, **EDMD_TRACERS)
    total = per_tracer * probe.tracers * run["replicas"]
    lines = ['method = "edmd"', f"alpha = {float(alpha)!r}", f"mass_ratio = {float(m0)!r}",
             f"size_ratio = {float(s0)!r}", f"density = {float(density)!r}",
             f"tracer_collisions = {total}", f"max_lag = {k}", f'store = "{store}"']
    lines += [f"{key} = {v!r}" for key, v in run.items()]
    lines += [f"{key} = {v!r}" for key, v in EDMD_TRACERS.items()]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ classification
def classify(row: dict) -> dict:
    """The regions a map point belongs to, from its CSV row (measured and theory values).

    omega_diverges: theory Omega >= 1 (the series diverges; no finite MSD per collision);
    not_decayed: the measured series had not decayed by k = K;
    omega_miss: |c2/c1 - Omega| > OMEGA_TOLERANCE;
    temperature_miss: |T0/T Maxwellian / T0/T measured - 1| > TEMPERATURE_TOLERANCE.
    """
    return {"omega_diverges": bool(row["omega_theory"] >= 1.0),
            "not_decayed": not bool(row["msd_per_collision_converged"]),
            "omega_miss": bool(abs(row["c2/c1"] - row["omega_theory"]) > OMEGA_TOLERANCE),
            "temperature_miss": bool(abs(row["temperature_ratio_theory"]
                                         / row["temperature_ratio"] - 1.0)
                                     > TEMPERATURE_TOLERANCE)}


CSV_FIELDS = ("alpha", "alpha0", "mass_ratio", "size_ratio", "tracer_collisions", "replicas",
              "gas_particles", "tracers", "max_lag", "seed", "omega_theory", "c2/c1", "c2/c1_se",
              "c2/c1_minus_omega", "c2/c1_minus_omega_se", "c3/c2", "c3/c2_se",
              "msd_per_collision", "msd_per_collision_se", "msd_per_collision_theory",
              "series_tail", "series_tail_se", "series_remainder", "msd_per_collision_converged",
              "temperature_ratio", "temperature_ratio_se", "temperature_ratio_theory",
              "temperature_ratio_miss", "temperature_ratio_miss_se", "omega_diverges",
              "not_decayed", "omega_miss", "temperature_miss", "core_seconds")


def map_row(s: dict) -> dict:
    """One CSV row of a DSMC point summary (the ``hcs-tracer dsmc --json`` object)."""
    th = s["theory"]
    t_meas, t_se = s["temperature_ratio"], s["temperature_ratio_se"]
    t_th = th["temperature_ratio"]
    row = {"alpha": s["alpha"], "alpha0": s["alpha0"], "mass_ratio": s["mass_ratio"],
           "size_ratio": s["size_ratio"], "tracer_collisions": s["tracer_collisions"],
           "replicas": s["replicas"], "gas_particles": s["parameters"]["gas_particles"],
           "tracers": s["parameters"]["tracers"], "max_lag": s["parameters"]["max_lag"],
           "seed": s["seed"], "omega_theory": th["perseverance"],
           "c2/c1": s["ratios"][0], "c2/c1_se": s["ratios_se"][0],
           "c2/c1_minus_omega": s["ratios"][0] - th["perseverance"],
           "c2/c1_minus_omega_se": s["ratios_se"][0],
           "c3/c2": s["ratios"][1], "c3/c2_se": s["ratios_se"][1],
           "msd_per_collision": s["msd_per_collision"],
           "msd_per_collision_se": s["msd_per_collision_se"],
           "msd_per_collision_theory": th.get("msd_per_collision"),
           "series_tail": s["series_tail"], "series_tail_se": s["series_tail_se"],
           "series_remainder": s["series_remainder"],
           "msd_per_collision_converged": bool(s["msd_per_collision_converged"]),
           "temperature_ratio": t_meas, "temperature_ratio_se": t_se,
           "temperature_ratio_theory": t_th,
           # relative miss of the closed form; its SE from the measured value's alone
           "temperature_ratio_miss": t_th / t_meas - 1.0,
           "temperature_ratio_miss_se": t_th * t_se / t_meas ** 2,
           "core_seconds": s.get("core_seconds")}
    row.update(classify(row))
    return row


SPOT_FIELDS = ("estimate", "alpha", "alpha0", "mass_ratio", "size_ratio", "particles",
               "density", "tracers", "box_over_critical_length", "collisions_per_tracer",
               "tracer_collisions", "replicas", "max_lag", "omega_theory",
               "edmd_c2/c1", "edmd_c2/c1_se", "dsmc_c2/c1", "dsmc_c2/c1_se", "z_c2/c1",
               "edmd_c3/c2", "edmd_c3/c2_se", "dsmc_c3/c2", "dsmc_c3/c2_se", "z_c3/c2",
               "edmd_temperature_ratio", "edmd_temperature_ratio_se",
               "dsmc_temperature_ratio", "dsmc_temperature_ratio_se", "z_temperature_ratio",
               "clustering_warning", "core_seconds")


SPOT_QUANTITIES = (("c2/c1", "ratios", 0), ("c3/c2", "ratios", 1),
                   ("temperature_ratio", "temperature_ratio", None))


def _value(s, key, k):
    v, e = s[key], s[key + "_se"]
    return (v, e) if k is None else (v[k], e[k])


def zero_density(runs: list) -> dict:
    """The EDMD summary at two densities extrapolated linearly to n -> 0 (DSMC's limit).

    q(0) = (n2 q1 - n1 q2)/(n2 - n1), SE sqrt(n2^2 SE1^2 + n1^2 SE2^2)/(n2 - n1) (independent
    runs); the other keys are those of the lower density.
    """
    (a, b) = sorted(runs, key=lambda s: s["density"])
    n1, n2 = a["density"], b["density"]
    out = dict(a, density=0.0, ratios=list(a["ratios"]), ratios_se=list(a["ratios_se"]))
    for _, key, k in SPOT_QUANTITIES:
        (q1, e1), (q2, e2) = _value(a, key, k), _value(b, key, k)
        q = (n2 * q1 - n1 * q2) / (n2 - n1)
        e = math.hypot(n2 * e1, n1 * e2) / (n2 - n1)
        if k is None:
            out[key], out[key + "_se"] = q, e
        else:
            out[key][k], out[key + "_se"][k] = q, e
    return out


def spot_rows(runs: list, dsmc: dict) -> list:
    """The rows of one spot check: one per EDMD density, then n -> 0 if there are two."""
    runs = sorted(runs, key=lambda s: s["density"])
    rows = [spot_row(s, dsmc, f"n = {s['density']:g}") for s in runs]
    if len(runs) == 2:
        rows.append(spot_row(zero_density(runs), dsmc, "n -> 0"))
    elif len(runs) > 2:
        raise ValueError("a spot check has one or two EDMD densities")
    return rows


def spot_row(edmd: dict, dsmc: dict, estimate: str) -> dict:
    """One spot check: EDMD and the DSMC map point beside it, z = (EDMD - DSMC)/combined SE."""
    from hcs_tracer.cmd_compare import z_score

    row = {"estimate": estimate, "alpha": edmd["alpha"], "alpha0": edmd["alpha0"],
           "mass_ratio": edmd["mass_ratio"], "size_ratio": edmd["size_ratio"],
           "particles": edmd["particles"], "density": edmd["density"],
           "tracers": edmd["tracers"],
           "box_over_critical_length": edmd["box_length"] / edmd["critical_length"],
           "collisions_per_tracer": edmd["collisions_per_tracer"],
           "tracer_collisions": edmd["tracer_collisions"], "replicas": edmd["replicas"],
           "max_lag": edmd["parameters"]["max_lag"],
           "omega_theory": edmd["theory"]["perseverance"],
           "clustering_warning": edmd.get("clustering_warning"),
           "core_seconds": edmd.get("core_seconds")}
    for name, key, k in SPOT_QUANTITIES:
        pairs = []
        for sim, s in (("edmd", edmd), ("dsmc", dsmc)):
            v, e = _value(s, key, k)
            row[f"{sim}_{name}"], row[f"{sim}_{name}_se"] = v, e
            pairs += [v, e]
        # no z for T0/T when EDMD's tracer is a gas particle: there it is 1 by construction
        z = z_score(*pairs) if pairs[1] > 0 else math.nan
        row[f"z_{name}"] = None if math.isnan(z) else z
    return row


# ------------------------------------------------------------------ running
def _cpu_seconds() -> float:
    """CPU seconds of this process and its finished children (the sweeps' worker pools)."""
    own = time.process_time()
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own + kids.ru_utime + kids.ru_stime


def _warm_up():
    """Compile (or load) the DSMC kernels here, so the forked workers start with them."""
    from hcs_tracer.points import dsmc_point

    dsmc_point(0.8, 0.8, 1, 1, tracer_collisions=4000, replicas=1, seed=1, workers=1,
               quiet=True, gas_particles=200, max_lag=16, msd_max_collisions=16)


def run_sweeps(configs, stores, workers, quiet) -> dict:
    """Each (name, TOML text) as an hcs-tracer sweep with its store under ``stores``;
    {"summaries": all point summaries in order, "tasks": replica tasks, "computed": run now}."""
    from hcs_tracer.sweep import load_config, run_sweep

    os.makedirs(stores, exist_ok=True)
    out = {"summaries": [], "tasks": 0, "computed": 0}
    for name, text in configs:
        path = os.path.join(stores, name + ".toml")
        with open(path, "w") as fh:
            fh.write(text)
        if not quiet:
            print(f"sweep {os.path.basename(path)}", flush=True)
        res = run_sweep(load_config(path), workers=workers, quiet=quiet,
                        command=" ".join(sys.argv))
        out["summaries"] += res["summaries"]
        out["tasks"] += res["tasks"]
        out["computed"] += res["computed"]
    return out


def map_configs(grid, run) -> list:
    """(name, TOML text) of the DSMC sweep of each sigma0/sigma."""
    alphas, masses, sizes = grid
    names = [f"dsmc_s{_label(s0)}" for s0 in sizes]
    return [(n, sweep_config(s0, alphas, masses, run, n + ".sweep"))
            for n, s0 in zip(names, sizes)]


def spot_configs(spots, run) -> list:
    """(name, TOML text) of each EDMD spot check at each of its densities."""
    out = []
    for spot in spots:
        a, m, s, _, densities = spot
        for n in densities:
            name = f"edmd_a{_label(a)}_m{_label(m)}_s{_label(s)}_n{_label(n)}"
            out.append((name, spot_config(spot, n, run, name + ".sweep")))
    return out


# ------------------------------------------------------------------ figure
def _grid_of(rows, size_ratio, key):
    alphas = sorted({r["alpha"] for r in rows})
    masses = sorted({r["mass_ratio"] for r in rows})
    z = np.full((len(masses), len(alphas)), np.nan)
    for r in rows:
        if r["size_ratio"] == size_ratio:
            z[masses.index(r["mass_ratio"]), alphas.index(r["alpha"])] = float(r[key])
    return np.array(alphas), np.log10(masses), z


def _edges(x):
    mid = 0.5 * (x[1:] + x[:-1])
    return np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])


def draw(rows, spots, path, title):
    """The map: a panel per sigma0/sigma and the EDMD spot-check table beneath."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    import theory

    sizes = sorted({r["size_ratio"] for r in rows})
    dev = np.array([r["c2/c1_minus_omega"] for r in rows])
    vmax = max(0.02, float(np.ceil(np.nanmax(np.abs(dev)) / 0.005) * 0.005))
    vmax = min(vmax, 0.04)   # beyond, the colour saturates (the bar says so)
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-vmax, vmax=vmax)
    fig = Figure(figsize=(15.5, 7.8 + 0.2 * len(spots)))
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, len(sizes) + 1, width_ratios=[1] * len(sizes) + [0.05],
                          height_ratios=[1.0, 0.04 + 0.06 * len(spots)], hspace=0.22, wspace=0.12,
                          left=0.05, right=0.93, top=0.87, bottom=0.02)
    mesh = None
    for i, s0 in enumerate(sizes):
        ax = fig.add_subplot(gs[0, i])
        a, lm, d = _grid_of(rows, s0, "c2/c1_minus_omega")
        mesh = ax.pcolormesh(_edges(a), _edges(lm), d, cmap="RdBu_r", norm=norm,
                             shading="flat")
        if min(d.shape) >= 2:
            ax.contour(a, lm, np.abs(d), levels=[OMEGA_TOLERANCE], colors="k", linewidths=1.8)
        fa = np.linspace(_edges(a)[0], _edges(a)[-1], 200)
        fm = np.linspace(_edges(lm)[0], _edges(lm)[-1], 200)
        fa_c = np.clip(fa, 1e-3, 1.0)
        omega = theory.perseverance(fa_c[None, :], fa_c[None, :], 10.0 ** fm[:, None], s0)
        ax.contourf(fa, fm, omega, levels=[1.0, np.inf], colors="none", hatches=["///"])
        ax.contour(fa, fm, omega, levels=[1.0], colors="0.25", linewidths=1.2,
                   linestyles="--")
        sub = [r for r in rows if r["size_ratio"] == s0]
        nd = [r for r in sub if r["not_decayed"]]
        ax.scatter([r["alpha"] for r in nd], [math.log10(r["mass_ratio"]) for r in nd],
                   marker="x", c="k", s=28, lw=1.2, zorder=4)
        tm = [r for r in sub if r["temperature_miss"]]
        ax.scatter([r["alpha"] for r in tm], [math.log10(r["mass_ratio"]) for r in tm],
                   marker="o", facecolors="none", edgecolors="k", s=110, lw=1.2, zorder=4)
        for sp in final_spots(spots):
            if sp["size_ratio"] != s0:
                continue
            y = math.log10(sp["mass_ratio"])
            ax.scatter([sp["alpha"]], [y], marker="*", s=260, c="gold", edgecolors="k",
                       lw=0.8, zorder=5)
            z = sp["z_c2/c1"]
            ax.annotate(f"z={z:+.1f}", (sp["alpha"], y), xytext=(6, 7),
                        textcoords="offset points", fontsize=9, fontweight="bold", zorder=6,
                        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                              "alpha": 0.8})
        ticks = sorted({round(math.log10(m), 6) for m in (0.1, 0.3162, 1.0, 3.162, 10.0)
                        if _edges(lm)[0] <= math.log10(m) <= _edges(lm)[-1]})
        ax.set_yticks(ticks)
        ax.set_yticklabels([f"{10 ** t:.3g}" for t in ticks])
        ax.set_xlabel(r"$\alpha = \alpha_0$")
        if i == 0:
            ax.set_ylabel(r"$m_0/m$ (log scale)")
        ax.set_title(rf"$\sigma_0/\sigma = {s0:g}$", fontsize=12)
    cax = fig.add_subplot(gs[0, -1])
    cb = fig.colorbar(mesh, cax=cax, extend="both")
    cb.set_label(r"$c_2/c_1 - \Omega$  (DSMC $-$ Eq. Omegafinal)")
    handles = [Line2D([], [], color="k", lw=1.8, label=r"$|c_2/c_1-\Omega| = 0.01$"),
               Patch(facecolor="none", edgecolor="0.25", hatch="///",
                     label=r"$\Omega \geq 1$ (theory): series diverges"),
               Line2D([], [], ls="none", marker="x", color="k",
                      label="series not decayed by k = K"),
               Line2D([], [], ls="none", marker="o", mfc="none", mec="k", ms=10,
                      label=r"Maxwellian $T_0/T$ off by > 2 %"),
               Line2D([], [], ls="none", marker="*", mfc="gold", mec="k", ms=14,
                      label=r"EDMD spot check, z of $c_2/c_1$")]
    fig.legend(handles=handles, loc="upper center", ncol=5, fontsize=9, frameon=False,
               bbox_to_anchor=(0.5, 0.95))
    fig.suptitle(title, fontsize=11, y=0.995)
    tab = fig.add_subplot(gs[1, :])
    tab.axis("off")
    if spots:
        cols, cells = spot_table(spots)
        t = tab.table(cellText=cells, colLabels=cols, loc="upper center", cellLoc="center")
        t.auto_set_font_size(False)
        t.set_fontsize(8.5)
        t.auto_set_column_width(list(range(len(cols))))
        t.scale(1.1, 1.15)
        tab.set_title("EDMD spot checks (z = (EDMD − DSMC)/combined SE; at one density EDMD's "
                      "real gas carries an O(n) Enskog shift, n → 0: linear extrapolation from "
                      "two densities; stars show the last row of each point)", fontsize=9)
    fig.savefig(path, dpi=110)
    return path


def final_spots(spots) -> list:
    """The row compared of each spot check: n -> 0 where there are two densities."""
    last = {}
    for s in spots:
        last[(s["alpha"], s["mass_ratio"], s["size_ratio"])] = s
    return list(last.values())


def spot_table(spots):
    """(column labels, rows of cell texts) of the spot checks, for the figure and the report."""
    def pm(v, e, nd=4):
        return "—" if v is None else f"{v:.{nd}f} ± {e:.{nd}f}"

    def zz(z):
        return "—" if z is None else f"{z:+.2f}"

    cols = ["α = α0", "m0/m", "σ0/σ", "Ω", "EDMD", "tracers / N", "L/L_c", "c2/c1 EDMD",
            "c2/c1 DSMC", "z c2/c1", "z c3/c2", "T0/T EDMD", "T0/T DSMC", "z T0/T"]
    cells = [[f"{s['alpha']:g}", f"{s['mass_ratio']:g}", f"{s['size_ratio']:g}",
              f"{s['omega_theory']:.4f}", s["estimate"].replace("->", "→"),
              f"{s['tracers']} / {s['particles']}", f"{s['box_over_critical_length']:.2f}",
              pm(s["edmd_c2/c1"], s["edmd_c2/c1_se"]), pm(s["dsmc_c2/c1"], s["dsmc_c2/c1_se"]),
              zz(s["z_c2/c1"]), zz(s["z_c3/c2"]),
              pm(s["edmd_temperature_ratio"], s["edmd_temperature_ratio_se"], 3),
              pm(s["dsmc_temperature_ratio"], s["dsmc_temperature_ratio_se"], 3),
              zz(s["z_temperature_ratio"])] for s in spots]
    return cols, cells


# ------------------------------------------------------------------ report
def _fmt_points(rows):
    return ", ".join(f"({r['alpha']:g}, {r['mass_ratio']:g})" for r in rows) or "none"


def report_md(rows, spots, meta) -> str:
    lines = [f"# c2/c1 - Omega over (alpha = alpha0, m0/m){' (quick)' if meta['quick'] else ''}",
             "", meta["header"], "", f"![map]({meta['png']})", "",
             "Points as (alpha = alpha0, m0/m) per sigma0/sigma.", ""]
    for s0 in sorted({r["size_ratio"] for r in rows}):
        sub = [r for r in rows if r["size_ratio"] == s0]
        dev = [r for r in sub if r["omega_miss"]]
        worst = max(sub, key=lambda r: abs(r["c2/c1_minus_omega"]))
        conv = [r for r in dev if not r["omega_diverges"]]
        lines += [f"## sigma0/sigma = {s0:g} ({len(sub)} points)", "",
                  f"- |c2/c1 - Omega| > {OMEGA_TOLERANCE:g}: {len(dev)} points "
                  f"({len(conv)} of them with Omega < 1): {_fmt_points(dev)}",
                  f"- largest |c2/c1 - Omega|: {worst['c2/c1_minus_omega']:+.4f} "
                  f"± {worst['c2/c1_se']:.4f} at ({worst['alpha']:g}, {worst['mass_ratio']:g}), "
                  f"Omega = {worst['omega_theory']:.4f}",
                  f"- Omega >= 1 (theory): {_fmt_points([r for r in sub if r['omega_diverges']])}",
                  f"- series not decayed by K: "
                  f"{_fmt_points([r for r in sub if r['not_decayed']])}",
                  f"- Maxwellian T0/T off by > {100 * TEMPERATURE_TOLERANCE:g} %: "
                  + (", ".join(f"({r['alpha']:g}, {r['mass_ratio']:g}) "
                               f"{100 * r['temperature_ratio_miss']:+.1f} %"
                               for r in sub if r["temperature_miss"]) or "none"), ""]
    if spots:
        cols, cells = spot_table(spots)
        lines += ["## EDMD spot checks", "", "| " + " | ".join(cols) + " |",
                  "|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(c) + " |" for c in cells]
        lines.append("")
    lines += ["All numbers: " + ", ".join(f"`{f}`" for f in meta["csv"]) + "."]
    return "\n".join(lines) + "\n"


def write_csv(path, rows, fields):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def record_cost(stores, part, computed, cpu, wall, load) -> list:
    """Append one invocation's cost to <stores>/cost.json (if it computed anything); all entries.

    A resumed map is the sum of the invocations that computed its records, so the cost of
    the stores is kept with them, not with the last invocation (which may compute nothing).
    """
    import json

    path = os.path.join(stores, "cost.json")
    entries = []
    if os.path.exists(path):
        with open(path) as f:
            entries = json.load(f)
    if computed:
        entries.append({"part": part, "tasks_computed": computed, "cpu_seconds": cpu,
                        "wall_seconds": wall, "load_average": list(load),
                        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                        "command": " ".join(sys.argv)})
        with open(path, "w") as fh:
            json.dump(entries, fh, indent=1)
    return [e for e in entries if e["part"] == part]


def cost_note(entries, tasks, points) -> str:
    """What the records of a part cost: CPU and wall seconds, load, CPU per point."""
    if not entries:
        return "no record computed (the stores held them)"
    cpu = sum(e["cpu_seconds"] for e in entries)
    wall = sum(e["wall_seconds"] for e in entries)
    done = sum(e["tasks_computed"] for e in entries)
    loads = [x for e in entries for x in e["load_average"]]
    note = (f"{done} of {tasks} replica tasks computed in {len(entries)} run(s), {wall:.0f} s "
            f"wall, {cpu:.0f} CPU s (load average {min(loads):.1f}-{max(loads):.1f})")
    if done >= tasks:
        note += (f": {cpu / points:.2f} CPU s a point, ~{cpu / 2 / 60:.1f} min on 2 idle "
                 "cores")
    return note


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="3 x 3 points per sigma0/sigma, short runs, one EDMD check (smoke)")
    ap.add_argument("--no-edmd", action="store_true", help="the DSMC map only")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", default=RESULTS, help="output directory (default validation/results)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    mode = "quick" if args.quick else "full"
    stem = "omega_map_quick" if args.quick else "omega_map"
    stores = os.path.join(args.out, stem + "_stores")
    os.makedirs(args.out, exist_ok=True)

    from hcs_tracer import __version__

    load0 = os.getloadavg()
    t0, c0 = time.perf_counter(), _cpu_seconds()
    _warm_up()
    try:
        res = run_sweeps(map_configs(map_grid(args.quick), DSMC_RUN[mode]), stores,
                         args.workers, args.quiet)
    except ValueError as exc:   # a store holding another run's records
        print(f"omega_map.py: {exc}; or give this run its own --out", file=sys.stderr)
        return 2
    summaries = res["summaries"]
    dsmc_cost = record_cost(stores, "dsmc", res["computed"], _cpu_seconds() - c0,
                            time.perf_counter() - t0, (load0[0], os.getloadavg()[0]))
    rows = [map_row(s) for s in summaries]
    spots, notes = [], [f"DSMC map: {cost_note(dsmc_cost, res['tasks'], len(rows))}"]
    if not args.no_edmd:
        load1 = os.getloadavg()
        t1, c1 = time.perf_counter(), _cpu_seconds()
        try:
            res = run_sweeps(spot_configs(SPOT_CHECKS[mode], EDMD_RUN[mode]), stores,
                             args.workers, args.quiet)
        except ValueError as exc:
            print(f"omega_map.py: {exc}; or give this run its own --out", file=sys.stderr)
            return 2
        edmd = res["summaries"]
        edmd_cost = record_cost(stores, "edmd", res["computed"], _cpu_seconds() - c1,
                                time.perf_counter() - t1, (load1[0], os.getloadavg()[0]))
        notes.append(f"EDMD spot checks: {cost_note(edmd_cost, res['tasks'], len(edmd))}")
        by_point = {(s["alpha"], s["mass_ratio"], s["size_ratio"]): s for s in summaries}
        for a, m, s, _, _ in SPOT_CHECKS[mode]:
            spots += spot_rows([e for e in edmd if (e["alpha"], e["mass_ratio"],
                                                    e["size_ratio"]) == (a, m, s)],
                               by_point[(a, m, s)])
    run = DSMC_RUN[mode]
    header = (f"hcs-tracer {__version__}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
              f"command `validation/omega_map.py{' --quick' if args.quick else ''}`; "
              f"{len(rows)} DSMC points, {run['tracer_collisions']:,} counted tracer collisions "
              f"and {run['replicas']} replicas a point, {run['gas_particles']} gas particles and "
              f"{run['tracers']} tracers a replica, K from Omega (16..192), seed {run['seed']}. "
              + ". ".join(notes) + ".")
    csv_path = os.path.join(args.out, stem + ".csv")
    write_csv(csv_path, rows, CSV_FIELDS)
    written = [os.path.basename(csv_path)]
    if spots:
        spot_path = os.path.join(args.out, stem + "_edmd.csv")
        write_csv(spot_path, spots, SPOT_FIELDS)
        written.append(os.path.basename(spot_path))
    title = (f"Perseverance Ω (Eq. Omegafinal) against DSMC: {len(rows)} points, "
             f"{run['tracer_collisions']:.0e} tracer collisions and {run['replicas']} replicas "
             f"each (hcs-tracer {__version__}, validation/omega_map.py"
             f"{' --quick' if args.quick else ''})")
    png = draw(rows, spots, os.path.join(args.out, stem + ".png"), title)
    meta = {"quick": args.quick, "header": header, "png": os.path.basename(png), "csv": written}
    with open(os.path.join(args.out, stem + ".md"), "w") as fh:
        fh.write(report_md(rows, spots, meta))
    print(f"wrote {stem}.{{csv,png,md}} in {args.out}: {header}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
