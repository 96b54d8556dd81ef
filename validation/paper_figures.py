"""Regenerate the paper's DSMC figures from this package: c_{k+1}/c_k, MSD per collision,
velocity ratios and l_e/l_0 against the coefficients of restitution, with the theory's lines.

    .venv/bin/python validation/paper_figures.py            # 7 values of alpha (or alpha0) a curve
    .venv/bin/python validation/paper_figures.py --quick    # smoke run: 3 values, short runs
    .venv/bin/python validation/paper_figures.py --figures ck1ckA MSDa

The figures are those of Sec. V-VI and App. A of the paper, named by their LaTeX labels:
ck1ckA, ck1ckB, ck1ckD (c_{k+1}/c_k, k = 1..4, with Omega of Eq. Omegafinal), MSDa, MSDb
(<R^2>/(<N><r^2>) with 1/(1 - Omega), Eq. ele2pa), v1overv2 (<v1/v2> and <v1>/<v2> with
Eq. vpvA), lem0Var and lesigma0var (l_e/l_0 with the random walk, Eq. ele2pb with the
measured kappa, and the first and second Sonine approximations), ck1ckABC and MSDABC
(Omega and 1/(1 - Omega) against Omega_LRR and Omega_RRR, Eqs. xgralEB and xgralEC).  The
series of each figure (mass and size ratios, alpha = alpha0 or alpha = 0.7) are those of its
caption.

Every curve is one `hcs-tracer sweep` (a TOML file and a record store under
validation/results/paper_figures[_quick]/stores/): a rerun computes only what is missing,
so an interrupted run loses nothing that had finished, and curves shared by several
figures are computed once (another --collisions, --replicas or --seed needs another --out:
a store refuses the records of a different run).  Writes <figure>.png, points.csv and
index.md next to the stores.
A point whose collisional series has not decayed by k = K is drawn with an open marker in
the MSD and l_e figures (its value is a lower bound; see docs/analysis.md).

The EDMD values of Table I (n -> 0, from validation/table1_edmd.py) are drawn beside the DSMC
points on the figures against alpha = alpha0 of c_{k+1}/c_k and of the MSD per collision
(ck1ckA, ck1ckB, MSDa and App. A's ck1ckABC, MSDABC), on the curve of the same m0/m and
sigma0/sigma, shifted by EDMD_DX in alpha: c_{k+1}/c_k as the filled marker of that k in the
curve's colour (the DSMC ones are open), the MSD per collision as a diamond, open when the
series has not decayed.  --edmd PATH names the file (default
validation/results/table1_edmd[_quick].json when it exists; --edmd none: no EDMD points).
points.csv holds them as rows with method = edmd.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")

GRID = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
QUICK_GRID = (0.5, 0.8, 1.0)
FIXED_ALPHA = 0.7          # figures against alpha0 (ck1ckD, MSDb)
SIGMA_COLOURS = {0.5: "tab:blue", 1.0: "black", 2.0: "tab:red"}
K_MARKERS = ("o", "s", "^", "v")
SERIES_MARKERS = {(2.0, 1.0): "s", (1.0, 0.5): "*", (1.0, 1.0): "v", (1.0, 2.0): "^",
                  (0.5, 1.0): "o"}
_MSD_SERIES = ((2.0, 1.0), (1.0, 0.5), (1.0, 1.0), (1.0, 2.0), (0.5, 1.0))
EDMD_DX = 0.012            # the EDMD marker's shift in alpha, so that it hides no DSMC marker
EDMD_LABEL = "EDMD, n -> 0 (Table I)"

# label: (x variable, [(m0/m, sigma0/sigma), ...] from top to bottom as in the caption, kind)
FIGURES = {
    "ck1ckA": ("alpha", ((8.0, 1.0), (6.0, 1.0), (4.0, 1.0), (2.0, 1.0), (1.0, 1.0), (0.5, 1.0),
                         (0.125, 1.0)), "ratios"),
    "ck1ckB": ("alpha", ((6.0, 0.5), (6.0, 1.0), (6.0, 2.0), (2.0, 0.5), (2.0, 1.0), (2.0, 2.0),
                         (1.0, 0.5), (1.0, 1.0), (1.0, 2.0)), "ratios"),
    "ck1ckD": ("alpha0", ((6.0, 1.0), (2.0, 1.0), (1.0, 0.5), (1.0, 1.0), (1.0, 2.0),
                          (0.5, 1.0)), "ratios"),
    "MSDa": ("alpha", _MSD_SERIES, "msd"),
    "MSDb": ("alpha0", _MSD_SERIES, "msd"),
    "v1overv2": ("alpha", _MSD_SERIES, "velocity"),
    "lem0Var": ("alpha", ((2.0, 1.0), (1.0, 1.0), (0.5, 1.0)), "le"),
    "lesigma0var": ("alpha", ((1.0, 0.5), (1.0, 1.0), (1.0, 2.0)), "le"),
    # App. A: Omega against its left/right rectangle-rule variants (curves of ck1ckA, MSDa)
    "ck1ckABC": ("alpha", ((4.0, 1.0), (1.0, 1.0), (0.125, 1.0)), "ratios_abc"),
    "MSDABC": ("alpha", ((2.0, 1.0), (1.0, 1.0), (0.5, 1.0)), "msd_abc"),
}
# line styles: (style, colour or None for the curve's colour), as the captions say
LINE_STYLES = {"random walk": ("-", None), "1st Sonine": (":", None), "2nd Sonine": ("--", None),
               # App. A: Omega and its rectangle-rule variants
               "Omega_LRR": ("--", "tab:red"), "Omega_RRR": (":", "tab:blue")}


def curve_name(xvar: str, m0: float, s0: float) -> str:
    fixed = "alpha_eq_alpha0" if xvar == "alpha" else f"alpha_{FIXED_ALPHA:g}"
    return f"{fixed}_m{m0:g}_s{s0:g}".replace(".", "p")


def curves_of(figures) -> list:
    """The distinct (x variable, m0/m, sigma0/sigma) curves the figures need, in first-use order."""
    out = []
    for name in figures:
        xvar, series, _ = FIGURES[name]
        for m0, s0 in series:
            if (xvar, m0, s0) not in out:
                out.append((xvar, m0, s0))
    return out


def sweep_config(xvar, m0, s0, grid, collisions, replicas, seed) -> str:
    """The TOML text of one curve's sweep (alpha0 = alpha unless the curve is against alpha0)."""
    lines = ['method = "dsmc"', f"mass_ratio = {m0!r}", f"size_ratio = {s0!r}",
             f"tracer_collisions = {int(collisions)}", f"replicas = {int(replicas)}",
             f"seed = {int(seed)}", f'store = "{curve_name(xvar, m0, s0)}.sweep"']
    if xvar == "alpha0":
        lines.append(f"alpha = {FIXED_ALPHA!r}")
    lines += ["", "[grid]", f"{xvar} = [{', '.join(repr(float(x)) for x in grid)}]", ""]
    return "\n".join(lines)


def run_curves(curves, grid, collisions, replicas, seed, stores, workers, quiet) -> dict:
    """{curve: [summary per grid value]} through hcs-tracer sweep stores (resumable)."""
    from hcs_tracer.sweep import load_config, run_sweep

    os.makedirs(stores, exist_ok=True)
    out = {}
    for i, (xvar, m0, s0) in enumerate(curves):
        path = os.path.join(stores, curve_name(xvar, m0, s0) + ".toml")
        with open(path, "w") as fh:
            fh.write(sweep_config(xvar, m0, s0, grid, collisions, replicas, seed))
        if not quiet:
            print(f"[{i + 1}/{len(curves)}] {os.path.basename(path)}", flush=True)
        res = run_sweep(load_config(path), workers=workers, quiet=quiet,
                        command=" ".join(sys.argv))
        out[(xvar, m0, s0)] = res["summaries"]
    return out


def measured(s: dict, kind: str) -> dict:
    """The plotted numbers of one point summary (value, SE)."""
    r = {"converged": bool(s.get("msd_per_collision_converged", True))}
    if kind == "ratios":
        r["ratios"] = [(s["ratios"][k], s["ratios_se"][k]) for k in range(4)]
    elif kind == "msd":
        r["msd"] = (s["msd_per_collision"], s["msd_per_collision_se"])
    elif kind == "velocity":
        r["v1_over_v2"] = (s["velocity_ratio"], s["velocity_ratio_se"])
        r["mean_ratio"] = (s["mean_velocity_ratio"], s["mean_velocity_ratio_se"])
    else:
        r["le"] = (effective_free_path(s), effective_free_path_se(s))
    return r


def _number(value) -> float:
    # JSON null stands for a value the EDMD run could not measure: drawn as no marker
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{value!r} is not a number")
    return float(value)


def load_edmd(path) -> list:
    """The records of a Table I EDMD file (validation/table1_edmd.py), each
    {alpha, alpha0, mass_ratio, size_ratio, edmd: {ratios, ratios_se, msd_per_collision,
    msd_per_collision_se, msd_per_collision_converged}} with floats; ValueError naming the
    file and what is wrong otherwise."""
    import json

    try:
        with open(path) as fh:
            doc = json.load(fh)
    except OSError as exc:
        raise ValueError(f"cannot read {path} ({exc.strerror})") from None
    except ValueError as exc:
        raise ValueError(f"{path} is not JSON ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("records"), list):
        raise ValueError(f"{path} has no list 'records' (not a validation/table1_edmd.py file)")
    records = []
    for i, rec in enumerate(doc["records"]):
        try:
            if not isinstance(rec, dict):
                raise ValueError("not an object")
            e = rec["edmd"]
            if not isinstance(e, dict):
                raise ValueError("'edmd' is not an object")
            out = {key: _number(rec[key])
                   for key in ("alpha", "alpha0", "mass_ratio", "size_ratio")}
            if not all(math.isfinite(v) for v in out.values()):
                raise ValueError("alpha, alpha0, mass_ratio and size_ratio must be numbers")
            if not (isinstance(e["ratios"], list) and isinstance(e["ratios_se"], list)):
                raise ValueError("edmd ratios and ratios_se are not lists")
            ratios = [_number(v) for v in e["ratios"]]
            ratios_se = [_number(v) for v in e["ratios_se"]]
            if len(ratios) != 4 or len(ratios_se) != 4:
                raise ValueError("edmd ratios and ratios_se need 4 values (c2/c1 .. c5/c4)")
            if not isinstance(e["msd_per_collision_converged"], bool):
                raise ValueError("edmd msd_per_collision_converged is not true/false")
            out["edmd"] = {"ratios": ratios, "ratios_se": ratios_se,
                           "msd_per_collision": _number(e["msd_per_collision"]),
                           "msd_per_collision_se": _number(e["msd_per_collision_se"]),
                           "msd_per_collision_converged": e["msd_per_collision_converged"]}
        except (KeyError, TypeError, ValueError) as exc:
            what = f"no key {exc}" if isinstance(exc, KeyError) else str(exc)
            raise ValueError(f"{path}: record {i}: {what} (not a validation/table1_edmd.py "
                             "file)") from None
        records.append(out)
    return records


def edmd_points(name: str, records) -> dict:
    """{(m0/m, sigma0/sigma): [record, ...]}: the EDMD records (load_edmd) that figure `name`
    draws, on the curve of the same mass and size ratios.  Only the figures against
    alpha = alpha0 of c_{k+1}/c_k or of the MSD per collision take them: a record at
    alpha != alpha0 lies on none of their curves."""
    xvar, series, kind = FIGURES[name]
    if xvar != "alpha" or kind.removesuffix("_abc") not in ("ratios", "msd"):
        return {}
    out = {}
    for rec in records:
        if not math.isclose(rec["alpha"], rec["alpha0"], rel_tol=1e-9):
            continue
        for m0, s0 in series:
            if (math.isclose(rec["mass_ratio"], m0, rel_tol=1e-9)
                    and math.isclose(rec["size_ratio"], s0, rel_tol=1e-9)):
                out.setdefault((m0, s0), []).append(rec)
    return out


def effective_free_path(s: dict) -> float:
    """l_e/l_0 measured: l_e^2 = <R^2>/<N> = msd_per_collision <r^2> and l_0 = <r>, i.e.
    sqrt(2 kappa msd_per_collision) (Eqs. ele2pb, kappaDef)."""
    return math.sqrt(2.0 * s["kappa"] * s["msd_per_collision"])


def effective_free_path_se(s: dict) -> float:
    # first-order propagation of the two relative errors, taken as independent
    le = effective_free_path(s)
    rel = math.hypot(s["msd_per_collision_se"] / s["msd_per_collision"],
                     s["kappa_se"] / s["kappa"])
    return 0.5 * le * rel


def theory_lines(xvar, m0, s0, kind, kappa=1.0):
    """(x, {label: y}) on a fine grid for the solid/dashed lines of a curve."""
    import theory

    x = np.linspace(min(GRID[0], QUICK_GRID[0]) - 0.05, 1.0, 66)
    a, a0 = (x, x) if xvar == "alpha" else (np.full_like(x, FIXED_ALPHA), x)
    omega = theory.perseverance(a, a0, m0, s0)
    if kind == "ratios":
        return x, {"Omega": omega}
    if kind == "msd":
        return x, {"1/(1 - Omega)": theory.msd_per_collision(omega)}
    if kind in ("ratios_abc", "msd_abc"):
        omegas = {"Omega": omega, "Omega_LRR": theory.perseverance_lrr(a, a0, m0, s0),
                  "Omega_RRR": theory.perseverance_rrr(a, a0, m0, s0)}
        if kind == "msd_abc":
            return x, {k: theory.msd_per_collision(v) for k, v in omegas.items()}
        return x, omegas
    if kind == "velocity":
        return x, {"Eq. vpvA": theory.velocity_ratio(a, a0, m0, s0)}
    return x, {"random walk": theory.effective_free_path_random_walk(a, a0, m0, s0, kappa),
               "1st Sonine": theory.effective_free_path_sonine(a, a0, m0, s0, order=1),
               "2nd Sonine": theory.effective_free_path_sonine(a, a0, m0, s0, order=2)}


def draw(name, data, grid, path, edmd=()):
    """One figure as the paper draws it, with the EDMD records `edmd` that it takes
    (edmd_points); returns the path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    xvar, series, kind = FIGURES[name]
    base = kind.removesuffix("_abc")     # what is measured: the App. A figures are ratios, msd
    fig = Figure(figsize=(6.4, 5.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(111)
    edmd_by_curve = edmd_points(name, edmd)
    for i, (m0, s0) in enumerate(series):
        summaries = data[(xvar, m0, s0)]
        # the paper's colours: by sigma0/sigma in Figs. ck1ckB/D, top to bottom in the l_e ones
        colour = {"ratios": SIGMA_COLOURS.get(s0, "grey"),
                  "le": ("tab:blue", "black", "tab:red")[i % 3]}.get(kind, "black")
        label = f"m0/m={m0:g}, s0/s={s0:g}"
        points = [measured(s, base) for s in summaries]
        kappa = float(np.mean([s["kappa"] for s in summaries]))
        tx, lines = theory_lines(xvar, m0, s0, kind, kappa)
        for lab, y in lines.items():
            style, fixed = LINE_STYLES.get(lab, ("-", None))
            ax.plot(tx, y, style, color=fixed or colour, lw=1)
        # as the paper: no c5/c4 for m0/m = 1/8 (c4 is near zero: ratios of noise)
        n_ratios = 3 if m0 < 0.2 else 4
        for rec in edmd_by_curve.get((m0, s0), ()):
            x, p = rec["alpha"], measured(rec["edmd"], base)
            if base == "ratios":
                for k in range(n_ratios):
                    v, e = p["ratios"][k]
                    ax.errorbar([x + EDMD_DX], [v], yerr=[e], fmt=K_MARKERS[k], color=colour,
                                ms=5)
            else:
                v, e = p["msd"]
                ax.errorbar([x + EDMD_DX], [v], yerr=[e], fmt="D", color=colour, ms=5,
                            mfc=colour if p["converged"] else "none")
        if base == "ratios":
            for k in range(n_ratios):
                y = [p["ratios"][k][0] for p in points]
                e = [p["ratios"][k][1] for p in points]
                ax.errorbar(grid, y, yerr=e, fmt=K_MARKERS[k], color=colour, mfc="none", ms=5,
                            label=label if k == 0 else None)
        else:
            key = {"msd": "msd", "velocity": "v1_over_v2", "le": "le"}[base]
            marker = SERIES_MARKERS.get((m0, s0), "o") if kind != "le" else "o"
            for p, x in zip(points, grid):
                v, e = p[key]
                filled = p["converged"] or kind == "velocity"
                ax.errorbar([x], [v], yerr=[e], fmt=marker, color=colour, ms=6,
                            mfc=colour if filled else "none")
            ax.plot([], [], marker, color=colour, label=label)
            if kind == "velocity":
                y = [p["mean_ratio"][0] for p in points]
                e = [p["mean_ratio"][1] for p in points]
                ax.errorbar(grid, y, yerr=e, fmt=marker, color=colour, mfc="none", ms=6)
    ax.set_xlabel(r"$\alpha=\alpha_0$" if xvar == "alpha" else
                  rf"$\alpha_0$ ($\alpha={FIXED_ALPHA:g}$)")
    ax.set_ylabel({"ratios": r"$c_{k+1}/c_k$", "msd": r"$\langle R^2\rangle/(\langle N\rangle"
                   r"\langle r^2\rangle)$", "velocity": r"$\langle v_1/v_2\rangle$ (filled), "
                   r"$\langle v_1\rangle/\langle v_2\rangle$ (open)",
                   "le": r"$\ell_e/\ell_0$"}[base])
    if base == "ratios":
        # the lines set the range; a point beyond it is noise (its error bar says so)
        ax.set_ylim(min(line.get_ydata().min() for line in ax.get_lines()) - 0.1, 1.05)
        ax.axhline(1.0, color="grey", lw=0.5)
    if edmd_by_curve:
        ax.plot([], [], "o" if base == "ratios" else "D", color="grey", label=EDMD_LABEL)
    note = {"ratios": "k = 1, 2, 3, 4: circles, squares, up, down triangles (no k = 4 for "
                      "m0/m = 1/8, as the paper); lines: Omega",
            "msd": "lines: 1/(1 - Omega); open: series not decayed by K (a lower bound)",
            "velocity": "lines: Eq. vpvA",
            "le": "solid: random walk (measured kappa), dotted/dashed: 1st/2nd Sonine; "
                  "open: series not decayed",
            "ratios_abc": "k = 1..4 as ck1ckA; Omega (black), Omega_LRR (red dashed), "
                          "Omega_RRR (blue dotted)",
            "msd_abc": "1/(1 - Omega) with Omega (black), Omega_LRR (red dashed), "
                       "Omega_RRR (blue dotted)"}[kind]
    if edmd_by_curve:
        note += (f"\nEDMD (n -> 0, Table I) at +{EDMD_DX:g} in alpha: "
                 + ("filled markers of the same k" if base == "ratios" else
                    "diamonds, open when not decayed"))
    dynamics = "DSMC and EDMD" if edmd_by_curve else "DSMC"
    ax.set_title(f"{name} ({dynamics}, hcs-tracer)\n{note}", fontsize=8)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


CSV_FIELDS = ("method", "curve", "alpha", "alpha0", "mass_ratio", "size_ratio",
              "tracer_collisions", "replicas", "c2/c1", "c2/c1_se", "c3/c2", "c3/c2_se",
              "c4/c3", "c4/c3_se", "c5/c4", "c5/c4_se", "omega_theory", "msd_per_collision",
              "msd_per_collision_se", "msd_per_collision_converged", "kappa", "kappa_se",
              "le_over_l0", "le_over_l0_se", "velocity_ratio", "velocity_ratio_se",
              "mean_velocity_ratio", "mean_velocity_ratio_se", "velocity_ratio_theory")


def csv_rows(data, edmd=(), figures=()) -> list:
    """One row a DSMC point (method = dsmc), then one a drawn EDMD record of `edmd` (method =
    edmd, on the curve that figures draw it on; no kappa, velocity or l_e columns)."""
    import theory

    rows = []
    for (xvar, m0, s0), summaries in data.items():
        for s in summaries:
            row = {"method": "dsmc", "curve": curve_name(xvar, m0, s0), "alpha": s["alpha"],
                   "alpha0": s["alpha0"], "mass_ratio": s["mass_ratio"],
                   "size_ratio": s["size_ratio"],
                   "tracer_collisions": s["tracer_collisions"], "replicas": s["replicas"]}
            for k in range(4):
                row[f"c{k + 2}/c{k + 1}"] = s["ratios"][k]
                row[f"c{k + 2}/c{k + 1}_se"] = s["ratios_se"][k]
            row.update({"omega_theory": s["theory"]["perseverance"],
                        "msd_per_collision": s["msd_per_collision"],
                        "msd_per_collision_se": s["msd_per_collision_se"],
                        "msd_per_collision_converged": s["msd_per_collision_converged"],
                        "kappa": s["kappa"], "kappa_se": s["kappa_se"],
                        "le_over_l0": effective_free_path(s),
                        "le_over_l0_se": effective_free_path_se(s),
                        "velocity_ratio": s["velocity_ratio"],
                        "velocity_ratio_se": s["velocity_ratio_se"],
                        "mean_velocity_ratio": s["mean_velocity_ratio"],
                        "mean_velocity_ratio_se": s["mean_velocity_ratio_se"],
                        "velocity_ratio_theory": s["theory"]["velocity_ratio"]})
            rows.append(row)
    drawn = {}                 # id(record): curve, in the order of the figures
    for name in figures:
        for (m0, s0), recs in edmd_points(name, edmd).items():
            for rec in recs:
                drawn.setdefault(id(rec), (rec, curve_name("alpha", m0, s0)))
    for rec, curve in drawn.values():
        e = rec["edmd"]
        row = {"method": "edmd", "curve": curve,
               **{key: rec[key] for key in ("alpha", "alpha0", "mass_ratio", "size_ratio")},
               "omega_theory": float(theory.perseverance(rec["alpha"], rec["alpha0"],
                                                         rec["mass_ratio"], rec["size_ratio"]))}
        for k in range(4):
            row[f"c{k + 2}/c{k + 1}"] = e["ratios"][k]
            row[f"c{k + 2}/c{k + 1}_se"] = e["ratios_se"][k]
        row.update({key: e[key] for key in ("msd_per_collision", "msd_per_collision_se",
                                            "msd_per_collision_converged")})
        rows.append(row)
    return rows


def _shown(path) -> str:
    """A path as index.md shows it: relative to the repository when inside it."""
    rel = os.path.relpath(os.path.abspath(path), os.path.dirname(HERE))
    return path if rel.startswith("..") else rel


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 values a curve, short runs (smoke)")
    ap.add_argument("--figures", nargs="+", choices=sorted(FIGURES), default=list(FIGURES))
    ap.add_argument("--collisions", type=float, default=None,
                    help="counted tracer collisions a point (default 4e6; quick 3e5)")
    ap.add_argument("--replicas", type=int, default=None,
                    help="replicas a point (default 4; quick 2)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=None, help="output directory "
                    "(default validation/results/paper_figures[_quick])")
    ap.add_argument("--edmd", default=None, metavar="PATH",
                    help="Table I by EDMD (validation/table1_edmd.py) to draw beside the DSMC "
                    "points; default validation/results/table1_edmd[_quick].json if it exists; "
                    "'none': no EDMD points")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    grid = QUICK_GRID if args.quick else GRID
    collisions = args.collisions or (3e5 if args.quick else 4e6)
    replicas = args.replicas or (2 if args.quick else 4)
    out = args.out or os.path.join(RESULTS,
                                   "paper_figures_quick" if args.quick else "paper_figures")
    edmd_path = args.edmd or os.path.join(
        RESULTS, "table1_edmd_quick.json" if args.quick else "table1_edmd.json")
    edmd, edmd_note = [], None
    if args.edmd == "none":
        edmd_note = "No EDMD points (--edmd none)."
    elif args.edmd is None and not os.path.exists(edmd_path):
        edmd_note = f"No EDMD points: {_shown(edmd_path)} does not exist."
    else:
        try:
            edmd = load_edmd(edmd_path)
        except ValueError as exc:
            print(f"paper_figures.py: --edmd: {exc}; give a file of validation/table1_edmd.py "
                  "or --edmd none", file=sys.stderr)
            return 2
    if edmd_note:
        print(f"paper_figures.py: {edmd_note}", flush=True)
    os.makedirs(out, exist_ok=True)

    t0 = time.perf_counter()
    curves = curves_of(args.figures)
    try:
        data = run_curves(curves, grid, collisions, replicas, args.seed,
                          os.path.join(out, "stores"), args.workers, args.quiet)
    except ValueError as exc:  # a store holding another run's records (or a refused point)
        print(f"paper_figures.py: {exc}; or give this run its own --out", file=sys.stderr)
        return 2
    written = [draw(name, data, grid, os.path.join(out, f"{name}.png"), edmd)
               for name in args.figures]
    rows = csv_rows(data, edmd, args.figures)
    with open(os.path.join(out, "points.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        w.writeheader()
        w.writerows(rows)
    from hcs_tracer import __version__

    command_args = argv if argv is not None else sys.argv[1:]
    wall = time.perf_counter() - t0
    core = sum(s.get("core_seconds") or 0.0 for ss in data.values() for s in ss)
    not_decayed = [r for r in rows if not r["msd_per_collision_converged"]]
    with_edmd = [name for name in args.figures if edmd_points(name, edmd)]
    if edmd_note is None:
        n_edmd = sum(r["method"] == "edmd" for r in rows)
        edmd_note = (f"EDMD points (Table I at n -> 0, {n_edmd} of the {len(edmd)} records of "
                     f"`{_shown(edmd_path)}`; rows with method = edmd in `points.csv`) are drawn "
                     f"on: {', '.join(with_edmd) if with_edmd else 'none of these figures'}.")
    lines = [f"# The paper's DSMC figures, regenerated{' (quick)' if args.quick else ''}", "",
             f"hcs-tracer {__version__}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
             f"command `{' '.join(['validation/paper_figures.py'] + command_args)}`; "
             f"{len(rows)} points on {len(curves)} curves, {int(collisions):,} counted tracer "
             f"collisions and {replicas} replicas a point, seed {args.seed}; the records hold "
             f"{core:.0f} core-seconds of DSMC; this run took {wall:.0f} s (it computed only "
             "what the stores did not hold).", ""]
    for name, path in zip(args.figures, written):
        lines.append(f"- `{name}`: ![{name}]({os.path.basename(path)})")
    lines += ["", edmd_note, "", "Points whose collisional series had not decayed by k = K "
              f"(MSD per collision a lower bound): {len(not_decayed)}"
              + ("" if not not_decayed else ": " + ", ".join(
                  f"{r['method']} {r['curve']} alpha={r['alpha']:g} alpha0={r['alpha0']:g}"
                  for r in not_decayed)),
              "", "All numbers: `points.csv`."]
    with open(os.path.join(out, "index.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print(f"wrote {len(written)} figures, points.csv and index.md in {out} ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
