"""``hcs-tracer compare``: theory, DSMC and EDMD side by side at one point.

Runs the paper's closed forms (``hcs-tracer theory``), then DSMC
(``hcs-tracer dsmc``) and event-driven MD (``hcs-tracer edmd``) at the same
(alpha, alpha0, m0/m, sigma0/sigma) with the same seed and the same lag K,
and prints one row per measured quantity: theory, DSMC ± SE, EDMD ± SE,
z = (EDMD - DSMC)/combined SE and DSMC - theory.  Each simulator column is
exactly what its own sub-command prints for the same options.

EDMD is a real gas at density n, DSMC the n -> 0 (Boltzmann) limit, so a
finite-density EDMD differs from DSMC by O(n); ``validation/edmd_vs_dsmc.py``
extrapolates several densities to n = 0.  The theory's Omega is the paper's
approximate closed form (Eq. Omegafinal), not an exact result.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from dataclasses import replace
from pathlib import Path

from .cli import UsageError
from .point_options import (add_dimension_argument, add_point_arguments, add_run_arguments,
                            check_point_and_run, parse_dimension)
from .report import COMMON_ROWS, plus_minus, series_note, wrapped

HELP = "theory vs DSMC vs EDMD side by side: c_{k+1}/c_k, MSD, velocity ratios, z = (EDMD-DSMC)/SE"

# The EDMD particle number when --particles is not given: a box at this
# fraction of the shear-instability size L_c (as validation/edmd_vs_dsmc.py),
# capped at `hcs-tracer edmd`'s default N.  At n sigma^3 = 0.01 the cap
# decides for every alpha (0.6 L_c holds >= 6e4 spheres), so the box is at
# most ~0.25 L_c; at higher densities L_c (in sigma) shrinks like 1/n and the
# box fraction decides.
EDMD_MAX_PARTICLES = 4000
EDMD_MIN_PARTICLES = 500

# Default EDMD budget: every tracer counts this many collisions (at least
# 2(K+1), so every lag has many samples from every tracer).  A budget per
# tracer costs about the same whatever the tracer: when the tracer is a gas
# particle all N spheres are tracers, otherwise only a fraction x of them and
# the gas does ~N Q / 2 collisions per replica either way.
EDMD_COLLISIONS_PER_TRACER = 100

N_RATIOS = 4  # c2/c1 ... c5/c4

# How far the DSMC's c2/c1 is from Omega over the 24 points of Table I (validation/table1.py,
# validation/table1_disks.py), by dimension
TABLE1_GAP = {3: "within ~0.01 of Omega",
              2: "0.015 to 0.05 above Omega for hard disks"}

# The rows after the ratios (summary keys, both simulators report them) and
# their labels.  The theory beside each is the one hcs-tracer dsmc|edmd print
# beside it (report.COMMON_ROWS: e.g. Eq. vpvA goes beside <v1>/<v2>, not
# beside the per-collision <v1/v2>); <cos theta12> and kappa have none.
ROWS = (
    ("msd_per_collision", "MSD per collision (sum c_k)"),
    ("mean_cos_theta", "<cos theta12>"),
    ("mean_persistence_ratio", "<(v2/v1) cos theta12> = <omega>"),
    ("velocity_ratio", "<v1/v2> (per collision)"),
    ("mean_velocity_ratio", "<v1>/<v2>"),
    ("kappa", "kappa = <r^2>/(2<r>^2)"),
    ("temperature_ratio", "T0/T"),
)
PREDICTION = {key: theory_key for _, key, theory_key in COMMON_ROWS}


def add_parser(subparsers):
    p = subparsers.add_parser("compare", help=HELP, description=__doc__.splitlines()[0])
    add_point_arguments(p)
    add_dimension_argument(p)
    add_run_arguments(p, default_collisions="1e7", run_file=False,
                      collisions_help="DSMC counted tracer collisions over all replicas "
                                      "(default 1e7, as hcs-tracer dsmc)")
    g = p.add_argument_group("EDMD options")
    g.add_argument("--edmd-tracer-collisions", type=str, default=None, metavar="N",
                   help="EDMD requested tracer collisions over all replicas (default: "
                        f"{EDMD_COLLISIONS_PER_TRACER} per tracer, at least 2(K+1))")
    g.add_argument("--density", type=float, default=0.01, metavar="n",
                   help="EDMD gas number density n sigma^d (n sigma^2 for disks; default 0.01)")
    g.add_argument("--particles", type=int, default=None, metavar="N",
                   help="EDMD spheres per replica (default: a box well below the shear-"
                        "instability size L_c, as validation/edmd_vs_dsmc.py chooses it, at most "
                        f"{EDMD_MAX_PARTICLES})")
    g.add_argument("--tc", type=float, default=0.0, metavar="T_C",
                   help="EDMD TC model time in mean free times (default 0: off; see hcs-tracer edmd)")
    g.add_argument("--allow-unstable", action="store_true",
                   help="run EDMD even if the box exceeds the shear-instability size L_c")
    g.add_argument("--no-edmd", action="store_true", help="theory and DSMC only")
    p.add_argument("--max-lag", type=int, default=None, metavar="K",
                   help="lags k = 1..K of <r1.rk> for both simulators (default: from Omega, "
                        "16..64, as hcs-tracer edmd; with --dimension 2 --no-edmd, as "
                        "hcs-tracer dsmc)")
    p.add_argument("--plot", metavar="PATH",
                   help="write a figure of c_k against k (log axis): theory, DSMC, EDMD (PNG "
                        "unless PATH names another matplotlib format)")
    p.set_defaults(run=run)
    return p


# ----------------------------------------------------------------------------
# Checking the options (everything before the first simulation starts)
# ----------------------------------------------------------------------------

def lag_of(args, alpha0, dimension=3) -> int:
    """K for both simulators: --max-lag, else EDMD's default (EDMD's memory bounds K); for
    disks without EDMD (--no-edmd) DSMC's default."""
    point = (args.alpha, alpha0, args.mass_ratio, args.size_ratio)
    if args.max_lag is not None:
        k = args.max_lag
    elif dimension == 3 or not args.no_edmd:
        from edmd import default_max_lag

        k = default_max_lag(*point, dimension=dimension)
    else:
        from dsmc import default_max_lag

        k = default_max_lag(*point, dimension=dimension)
    if k < N_RATIOS + 1:
        raise UsageError(f"--max-lag must be >= {N_RATIOS + 1} (the table shows c2/c1 ... "
                         f"c{N_RATIOS + 1}/c{N_RATIOS}); got {k}")
    return k


def check_dsmc(args, max_lag):
    """(DSMCParameters, the DSMC budget over all replicas), through ``hcs-tracer dsmc``'s own checks
    (:func:`hcs_tracer.cmd_dsmc.build_parameters`, with its defaults for every simulation
    option compare does not have): too small a budget for K is refused as there."""
    from . import cmd_dsmc

    dsmc_args = argparse.Namespace(**vars(args))
    for name in cmd_dsmc.OPTIONS:
        setattr(dsmc_args, name, None)
    dsmc_args.max_lag = max_lag
    try:
        params, total, _ = cmd_dsmc.build_parameters(dsmc_args)
    except UsageError as exc:
        # compare has no --tracers or --msd-max-collisions (DSMC's defaults are used): do not
        # name them as options
        msg = str(exc).replace(" / --tracers", "")
        msg = msg.replace("--msd-max-collisions=", "MSD window N_max=")
        raise UsageError(msg) from None
    return params, total


def edmd_particles(args) -> int:
    """--particles, else N for a box at edmd.point.stable_box_fraction of L_c (0.6 for spheres,
    0.45 for disks; at most EDMD_MAX_PARTICLES)."""
    from edmd.point import particles_for_box_fraction, stable_box_fraction

    if args.particles is not None:
        return args.particles
    dimension = parse_dimension(args.dimension)
    fraction = stable_box_fraction(dimension)
    if not (math.isfinite(args.density) and args.density > 0):
        raise UsageError(f"--density (n sigma^{dimension}) must be a finite number > 0; got "
                         f"{args.density:g}")
    try:
        n, _, _, box_over_lc = particles_for_box_fraction(
            args.alpha, args.density, fraction, EDMD_MAX_PARTICLES, EDMD_MIN_PARTICLES,
            dimension)
    except ValueError as exc:
        raise UsageError(f"{exc}: use a lower --density (or give --particles)") from None
    # The floor on N can push the box towards L_c (dense gas, small alpha), where the
    # shear mode grows within the run: not the HCS that DSMC simulates.
    if box_over_lc > fraction * (1 + 1e-9):
        raise UsageError(
            f"at --density {args.density:g} even N = {n} spheres fill a box of {box_over_lc:.2f} "
            f"L_c (shear instability at alpha = {args.alpha:g}; the automatic choice stays below "
            f"{fraction:g} L_c): use a lower --density, or give --particles")
    return n


def build_edmd_parameters(args, max_lag):
    """(EDMDParameters, requested total) of the EDMD side.

    The options go through ``hcs-tracer edmd``'s own checks
    (:func:`hcs_tracer.cmd_edmd.build_parameters`, with its defaults for every
    option compare does not have), so an unstable box, too dense a gas or too
    small a budget is refused with the same message as there.
    """
    from . import cmd_edmd

    particles = edmd_particles(args)
    auto = args.edmd_tracer_collisions is None
    per_tracer = max(EDMD_COLLISIONS_PER_TRACER, 2 * (max_lag + 1))
    # the automatic budget needs the tracer count, known once the parameters are:
    # ask for enough first (tracers <= N), then set Q per tracer exactly
    requested = (str(per_tracer * particles * args.replicas) if auto
                 else args.edmd_tracer_collisions)
    edmd_args = cmd_edmd.add_parser(argparse.ArgumentParser().add_subparsers()).parse_args(
        ["--alpha", repr(args.alpha)])
    for name in ("alpha0", "mass_ratio", "size_ratio", "replicas", "seed", "workers", "density",
                 "tc", "allow_unstable", "dimension"):
        setattr(edmd_args, name, getattr(args, name))
    edmd_args.particles = particles
    edmd_args.tracer_collisions = requested
    edmd_args.max_lag = max_lag
    try:
        params, total = cmd_edmd.build_parameters(edmd_args)
    except ValueError as exc:
        raise UsageError(str(exc).replace("--tracer-collisions", "--edmd-tracer-collisions")) \
            from None
    if auto:
        params = replace(params, tracer_collisions=per_tracer * params.tracers)
        total = params.tracer_collisions * args.replicas
    return params, total


def check_plot_path(path):
    """The figure format of ``path``, one matplotlib knows (checked before the runs; the path
    itself is checked with the other outputs, :func:`hcs_tracer.outputs.check_outputs`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fmt = Path(path).suffix[1:].lower() or "png"
    if fmt not in FigureCanvasAgg(Figure()).get_supported_filetypes():
        raise UsageError(f"--plot {path}: unknown figure format {fmt!r} (use e.g. .png)")
    return fmt


# ----------------------------------------------------------------------------
# The comparison
# ----------------------------------------------------------------------------

def _finite(x):
    return x is not None and not isinstance(x, bool) and math.isfinite(float(x))


def z_score(edmd, edmd_se, dsmc, dsmc_se) -> float:
    """z = (EDMD - DSMC)/sqrt(SE_DSMC^2 + SE_EDMD^2); NaN without a positive combined SE."""
    combined = math.hypot(dsmc_se, edmd_se)
    return (edmd - dsmc) / combined if combined > 0 else math.nan


def _measured(summary, key, index=None):
    """(value, SE) of a summary key (one element of a list key); None where undefined."""
    if summary is None:
        return None, None
    v, e = summary.get(key), summary.get(key + "_se")
    if index is not None:
        v = v[index] if v is not None and len(v) > index else None
        e = e[index] if e is not None and len(e) > index else None
    return (float(v) if _finite(v) else None), (float(e) if _finite(e) else None)


def comparison_rows(theory_record: dict, dsmc: dict, edmd: dict | None) -> list[dict]:
    """One dict per quantity: theory, dsmc, dsmc_se, edmd, edmd_se, z (None where undefined)."""
    rows = []
    items = [(f"c{k + 2}/c{k + 1}", "ratios", k, "perseverance") for k in range(N_RATIOS)]
    items += [(key, key, None, PREDICTION.get(key)) for key, _ in ROWS]
    for quantity, key, index, theory_key in items:
        d, d_se = _measured(dsmc, key, index)
        e, e_se = _measured(edmd, key, index)
        th = theory_record.get(theory_key) if theory_key else None
        z = None
        if None not in (d, d_se, e, e_se):
            z = z_score(e, e_se, d, d_se)
            z = z if math.isfinite(z) else None
        rows.append({"quantity": quantity, "theory": th if _finite(th) else None,
                     "dsmc": d, "dsmc_se": d_se, "edmd": e, "edmd_se": e_se, "z": z})
    return rows


def run(args) -> int:
    import theory
    from analysis.json_values import json_text

    from edmd import expected_collisions

    from .budget import check_memory, check_run_time
    from .cmd_theory import INVALID_WORDS
    from .outputs import check_outputs
    from .points import dsmc_point, dsmc_task, edmd_point

    alpha0 = check_point_and_run(args)
    dimension = parse_dimension(args.dimension)
    if args.replicas < 2:
        raise UsageError(f"--replicas must be >= 2 (standard errors are jackknife estimates "
                         f"over replicas); got {args.replicas}")
    max_lag = lag_of(args, alpha0, dimension)
    dsmc_params, dsmc_total = check_dsmc(args, max_lag)
    edmd_params, edmd_total = (None, None) if args.no_edmd else build_edmd_parameters(args, max_lag)
    if args.plot:
        check_plot_path(args.plot)
    check_outputs({"--plot": args.plot}, force=args.force)
    parts = [("dsmc", dsmc_task(dsmc_params, dsmc_total, args.replicas)[0].expected_work(),
              args.replicas)]
    if edmd_params is not None:
        parts.append(("edmd", expected_collisions(edmd_params), args.replicas))
    check_memory([("dsmc", dsmc_params, args.replicas)]
                 + ([("edmd", edmd_params, args.replicas)] if edmd_params is not None else []),
                 workers=args.workers)
    check_run_time(parts, workers=args.workers, quiet=args.quiet, what="hcs-tracer compare")

    theory_record = theory.point_summary(args.alpha, alpha0, args.mass_ratio, args.size_ratio,
                                         dimension=dimension)
    notes = []
    if not theory_record["valid"]:
        notes.append(f"Omega = {theory_record['perseverance']:.4f}: {INVALID_WORDS}")
    dsmc = dsmc_point(args.alpha, alpha0, args.mass_ratio, args.size_ratio,
                      tracer_collisions=dsmc_total, replicas=args.replicas, seed=args.seed,
                      workers=args.workers, quiet=args.quiet, max_lag=max_lag,
                      dimension=dimension)
    edmd = None
    if edmd_params is not None:
        from edmd import ClusteringWarning

        with warnings.catch_warnings():
            if args.quiet or args.json:
                warnings.simplefilter("ignore", ClusteringWarning)
            edmd = edmd_point(edmd_params, args.replicas, args.seed, workers=args.workers,
                              quiet=args.quiet, tracer_collisions_requested=edmd_total)
        if edmd.get("clustering_warning"):
            notes.append("the EDMD gas became inhomogeneous (shear mode or clusters: see "
                         "max_shear_amplitude in the EDMD summary); its numbers are not the HCS's")
    for name, res in (("DSMC", dsmc), ("EDMD", edmd)):
        note = "" if res is None else series_note(res, name)
        if note:
            notes.append(note)
    out = {
        "parameters": {
            "dimension": dimension, "alpha": args.alpha, "alpha0": alpha0,
            "mass_ratio": args.mass_ratio, "size_ratio": args.size_ratio, "seed": args.seed,
            "replicas": args.replicas,
            "max_lag": max_lag, "tracer_collisions": dsmc_total,
            "edmd_tracer_collisions": edmd_total,
            "density": None if edmd is None else edmd_params.density,
            "particles": None if edmd is None else edmd_params.particles,
        },
        "theory": theory_record,
        "dsmc": dsmc,
        "edmd": edmd,
        "comparison": comparison_rows(theory_record, dsmc, edmd),
        "warnings": notes,
    }
    # the results first: a figure that cannot be written (its directory removed meanwhile,
    # a full disk) must not cost them
    if args.json:
        for note in notes:
            print(f"hcs-tracer compare: warning: {note}", file=sys.stderr)
        print(json_text(out), flush=True)
    else:
        print(format_comparison(out), flush=True)
    if args.plot:
        try:
            plot_collisional_series(out, args.plot)
        except Exception as exc:  # any failure of matplotlib or the file system: one line
            print(f"hcs-tracer compare: error: the figure {args.plot} could not be written "
                  f"({exc}); the results above are complete", file=sys.stderr)
            return 1
        if not args.json:
            print(f"  figure: {args.plot}")
    return 0


# ----------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------

def _value_se(value, se):
    """'v ± e' as report.plus_minus, but an SE below the table's 4 decimals keeps two
    significant digits (e.g. EDMD's <v1>/<v2> over all N tracers): '± 0.0000' beside a
    large z would read as a contradiction."""
    if value is not None and se is not None and 0 < se < 5e-5:
        return f"{value:.4f} ± {se:.1e}"
    return plus_minus(value, se)


def _signed(x, spec):
    return "—" if x is None else format(x, "+" + spec)


def format_comparison(out: dict) -> str:
    """The human table: header, one row per quantity, footer on density and theory."""
    par, th, dsmc, edmd = out["parameters"], out["theory"], out["dsmc"], out["edmd"]
    omega = th["perseverance"]
    msd = th["msd_per_collision"]
    dp = dsmc["parameters"]
    lines = [
        f"compare  {'hard disks, ' if par['dimension'] == 2 else ''}alpha={par['alpha']:g} "
        f"alpha0={par['alpha0']:g} m0/m={par['mass_ratio']:g} "
        f"sigma0/sigma={par['size_ratio']:g}  seed={par['seed']}, {par['replicas']} replicas "
        f"each, K={par['max_lag']}",
        f"  theory  Omega = {omega:.4f} (Eq. (Omegafinal) of Yuste et al., arXiv:2505.02777), "
        f"1/(1-Omega) = "
        f"{'undefined' if msd is None else format(msd, '.4f')}",
        f"  DSMC    {dsmc['tracer_collisions']:,} counted tracer collisions, "
        f"{dp['gas_particles']} gas particles and {dp['tracers']} tracers per replica; "
        f"wall {dsmc['wall_seconds']:.1f} s",
    ]
    if edmd is None:
        lines.append("  EDMD    not run (--no-edmd)")
    else:
        lines.append(
            f"  EDMD    {edmd['tracer_collisions']:,} counted tracer collisions "
            f"({edmd['collisions_per_tracer']} per tracer); N={edmd['particles']} "
            f"({edmd['tracers']} tracers), n sigma^{edmd['dimension']}={edmd['density']:g}, "
            f"L={edmd['box_length']:.1f} sigma = {edmd['box_length'] / edmd['critical_length']:.2f}"
            f" L_c; wall {edmd['wall_seconds']:.1f} s")
    labels = {f"c{k + 2}/c{k + 1}": f"c{k + 2}/c{k + 1}" for k in range(N_RATIOS)}
    labels.update(dict(ROWS))
    head = (f"  {'quantity':<33} {'theory':>8}   {'DSMC ± SE':<19} {'EDMD ± SE':<19} "
            f"{'z(E-D)':>7}  {'DSMC-theory':>11}")
    lines += ["", head, "  " + "-" * (len(head) - 2)]
    for r in out["comparison"]:
        theory_cell = "—" if r["theory"] is None else format(r["theory"], ".4f")
        diff = None if None in (r["theory"], r["dsmc"]) else r["dsmc"] - r["theory"]
        edmd_cell = "—" if edmd is None else _value_se(r["edmd"], r["edmd_se"])
        lines.append(f"  {labels[r['quantity']]:<33} {theory_cell:>8}   "
                     f"{_value_se(r['dsmc'], r['dsmc_se']):<19} {edmd_cell:<19} "
                     f"{_signed(r['z'], '.2f'):>7}  {_signed(diff, '.4f'):>11}")
    lines.append("")
    for note in out["warnings"]:
        lines += wrapped("WARNING: " + note)
    lines += wrapped("z = (EDMD - DSMC)/sqrt(SE_DSMC^2 + SE_EDMD^2), SE = jackknife over "
                      "replicas; '—': no closed form for that quantity, or no SE.")
    if edmd is not None:
        from edmd import contact_value

        d = edmd["dimension"]
        chi = float(contact_value(edmd["packing_fraction"], d))
        known = ("at alpha = 0.8 EDMD's c2/c1 is higher by +0.0018 at n sigma^3 = 0.01, +0.0067 "
                 "at 0.05, docs/speed_accuracy.md" if d == 3 else
                 "for disks at alpha = alpha0 = 0.8 EDMD's c2/c1 is lower by 0.0031 at "
                 "n sigma^2 = 0.01 for the equal tracer, higher by 0.0057 for m0/m = 2, "
                 "docs/edmd.md")
        lines += wrapped(
            f"Density: EDMD is a real gas at n sigma^{d} = {edmd['density']:g} (packing fraction "
            f"{edmd['packing_fraction']:.4f}, {'Carnahan-Starling' if d == 3 else 'Henderson'} "
            f"chi = {chi:.4f}); DSMC solves the "
            f"Boltzmann equation, the n -> 0 limit. Their difference has an O(n) part (Enskog "
            f"corrections: {known}), so a |z| beyond 2 with small SEs need not "
            "be an error. validation/edmd_vs_dsmc.py runs several densities and extrapolates "
            "EDMD to n = 0.")
    lines += wrapped(
        "Theory: Omega is the paper's closed form (Eq. (Omegafinal): Maxwellian gas and tracer, "
        "<omega> from Eq. omegral, <v1>/<v2> estimated by Eq. vpvA), an approximation, not "
        "exact. It predicts c_{k+1}/c_k = Omega for every k (a geometric series, Eq. rbrkok) "
        "and an MSD per collision of 1/(1 - Omega) (Eq. ele2pa); the measured ratios drift with "
        f"k (Table I: c2/c1 {TABLE1_GAP[par['dimension']]}, later ratios further), and a DSMC - "
        "theory beyond the DSMC SE is the theory's error, not noise. T0/T is Eq. ecubeta "
        "(Maxwellians). "
        "The measured MSD per collision is "
        f"sum_(k<={par['max_lag']}) c_k.")
    return "\n".join(lines)


def plot_collisional_series(out: dict, path) -> None:
    """c_k against k on a log axis: theory Omega^(k-1) (theory.collisional_series), DSMC and
    EDMD with their standard errors.  Agg canvas: no display, no global pyplot state."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    import theory

    th, par = out["theory"], out["parameters"]
    omega = th["perseverance"]
    fig = Figure(figsize=(6.0, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    k = np.arange(1, par["max_lag"] + 1)
    label = f"theory $\\Omega^{{k-1}}$, $\\Omega$ = {omega:.4f}"
    if not th["valid"]:
        label += r" ($\Omega \geq 1$: theory does not apply)"
    ax.plot(k, theory.collisional_series(k, omega), "k--", lw=1, label=label)
    sims = [(out["dsmc"], "DSMC (n → 0)", "o", -0.08)]
    if out["edmd"] is not None:
        sims.append((out["edmd"], f"EDMD, n$\\sigma^3$ = {out['edmd']['density']:g}", "s", 0.08))
    for summary, name, marker, shift in sims:
        c = np.array([np.nan if v is None else v for v in summary["c"]], dtype=float)
        se = np.array([np.nan if v is None else v for v in summary["c_se"]], dtype=float)
        kk = np.arange(1, c.size + 1)
        shown = np.isfinite(c) & (c > 0)  # a log axis cannot show c_k <= 0 (noise at large k)
        ax.errorbar(kk[shown] + shift, c[shown], yerr=np.nan_to_num(se[shown]), fmt=marker,
                    ms=4, mfc="none" if marker == "s" else None, capsize=2, label=name)
    ax.set_yscale("log")
    ax.set_xlabel("k")
    ax.set_ylabel(r"$c_k$")
    ax.set_title(f"α = {par['alpha']:g}, α0 = {par['alpha0']:g}, m0/m = {par['mass_ratio']:g}, "
                 f"σ0/σ = {par['size_ratio']:g}; {par['replicas']} replicas, seed {par['seed']}",
                 fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    from .outputs import written_atomically

    with written_atomically(path) as tmp:
        fig.savefig(tmp, dpi=120, format=check_plot_path(path))
