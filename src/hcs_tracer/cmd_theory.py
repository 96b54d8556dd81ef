"""``hcs-tracer theory``: the paper's closed forms at one point or on a grid of points.

Comma-separated values of ``--alpha``, ``--alpha0``, ``--mass-ratio`` and
``--size-ratio`` span the Cartesian grid of all combinations (``--alpha0``
omitted means alpha0 = alpha point by point).  ``--dimension 2`` gives the
closed forms for hard disks (default 3, hard spheres).  Human-readable output by
default; ``--json`` prints one JSON object per point, a JSON list for a grid;
every object carries ``dimension``.  A quantity with no 2-D form asked for with
``--dimension 2`` is given in words ("no 2-D form: ...") instead of a number.
"""

from __future__ import annotations

import itertools

import theory
from analysis.json_values import json_text
from theory._domain import check_positive, check_restitution

from .cli import UsageError
from .point_options import add_dimension_argument, parse_dimension

# A grid or a series this long is a typo (each point takes ~15 ms, and every value is printed).
MAX_POINTS = 100_000
MAX_TERMS = 100_000

HELP = "closed forms: beta, T0/T, <omega>, Omega, 1/(1-Omega), Sonine l_e/l0, MSD time scales"


def add_parser(subparsers):
    p = subparsers.add_parser("theory", help=HELP, description=__doc__.splitlines()[0])
    p.add_argument("--alpha", required=True, metavar="A",
                   help="gas-gas coefficient of restitution in (0, 1]; comma-separated for a grid")
    p.add_argument("--alpha0", metavar="A0",
                   help="tracer-gas coefficient of restitution in (0, 1] (default: = --alpha)")
    p.add_argument("--mass-ratio", default="1", metavar="M", help="m0/m > 0 (default 1)")
    p.add_argument("--size-ratio", default="1", metavar="S", help="sigma0/sigma > 0 (default 1)")
    add_dimension_argument(p)
    p.add_argument("--kappa", default=1.0, type=float, metavar="K",
                   help="<r^2>/(2 l0^2) for the random-walk l_e/l0 "
                        "(default 1; ~1.0506 for elastic spheres with m0=m)")
    p.add_argument("--chi", default=1.0, type=float,
                   help="gas-gas pair correlation at contact (default 1)")
    p.add_argument("--chi0", default=1.0, type=float,
                   help="tracer-gas pair correlation at contact (default 1)")
    p.add_argument("--terms", default=5, type=int, metavar="K",
                   help="number of collisional-series terms c_k = Omega^(k-1) to list (default 5)")
    p.add_argument("--quadrature", action="store_true",
                   help="also <omega> by the nested quadrature of Eq. (a15) (spheres only; slow)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=run)
    return p


def parse_list(option: str, text: str) -> list[float]:
    """'0.4,0.6' -> [0.4, 0.6]; a bad entry raises UsageError naming the option."""
    values = []
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            raise UsageError(f"{option}: empty entry in {text!r}")
        try:
            values.append(float(item))
        except ValueError:
            raise UsageError(f"{option}: {item!r} is not a number") from None
    return values


def grid_points(args) -> tuple[list[tuple[float, float, float, float]], bool]:
    """The (alpha, alpha0, m0/m, sigma0/sigma) points requested, and whether it is a grid."""
    alphas = parse_list("--alpha", args.alpha)
    check_restitution("--alpha", alphas)
    masses = parse_list("--mass-ratio", args.mass_ratio)
    check_positive("--mass-ratio", masses, "m0/m")
    sizes = parse_list("--size-ratio", args.size_ratio)
    check_positive("--size-ratio", sizes, "sigma0/sigma")
    check_positive("--kappa", args.kappa, "<r^2>/(2 l0^2)")
    check_positive("--chi", args.chi)
    check_positive("--chi0", args.chi0)
    if not 0 <= args.terms <= MAX_TERMS:
        raise UsageError(f"--terms must be in 0..{MAX_TERMS}; got {args.terms}")
    if args.alpha0 is None:
        pairs = [(a, a) for a in alphas]
        n_alpha0 = 1
    else:
        alpha0s = parse_list("--alpha0", args.alpha0)
        check_restitution("--alpha0", alpha0s)
        n_alpha0 = len(alpha0s)
    size = len(alphas) * n_alpha0 * len(masses) * len(sizes)
    if size > MAX_POINTS:
        raise UsageError(f"--alpha, --alpha0, --mass-ratio and --size-ratio span {size:,} points, "
                         f"more than {MAX_POINTS:,}: give shorter lists")
    if args.alpha0 is not None:
        pairs = list(itertools.product(alphas, alpha0s))
    points = [(a, a0, m, s) for (a, a0), m, s in itertools.product(pairs, masses, sizes)]
    is_grid = max(len(alphas), n_alpha0, len(masses), len(sizes)) > 1
    return points, is_grid


def point_record(a, a0, m, s, *, kappa=1.0, chi=1.0, chi0=1.0, terms=5, dimension=3,
                 quadrature=False) -> dict:
    """:func:`theory.point_summary`, with ``--quadrature`` the nested Eq. (a15) value as well."""
    rec = theory.point_summary(a, a0, m, s, kappa, chi=chi, chi0=chi0, terms=terms,
                               dimension=dimension)
    if quadrature:
        rec["mean_persistence_ratio_quadrature"] = _in_words_if_3d_only(
            theory.mean_persistence_ratio_quadrature, a, a0, m, s, chi=chi, chi0=chi0,
            dimension=dimension)
    return rec


def _in_words_if_3d_only(func, *args, **kwargs):
    """func's number, or the words of its NoTwoDimensionalForm ("no 2-D form: ...")."""
    try:
        return float(func(*args, **kwargs))
    except theory.NoTwoDimensionalForm as exc:
        return str(exc)


INVALID_WORDS = (
    "Omega >= 1: the collisional series sum_k Omega^(k-1) does not converge, so 1/(1-Omega), "
    "the persistence collisions and the random-walk l_e are undefined here "
    "(the theory does not apply)."
)


ANTI_PERSISTENT_WORDS = (
    "Omega < 0: successive free paths are anti-correlated (c_k alternates in sign), so there "
    "is no persistence time n~ (light tracers among disks).")


def _fmt(x, spec=".6g"):
    if isinstance(x, str):  # a quantity with no form in this dimension, in words
        return x
    return "undefined" if x is None else format(x, spec)


DIMENSION_WORDS = {2: "2 (hard disks)", 3: "3 (hard spheres)"}


def format_point(rec: dict) -> str:
    rows = [
        ("dimension", DIMENSION_WORDS[rec["dimension"]], ""),
        ("alpha, alpha0", f"{rec['alpha']:g}, {rec['alpha0']:g}", ""),
        ("m0/m, sigma0/sigma", f"{rec['mass_ratio']:g}, {rec['size_ratio']:g}", ""),
        ("beta = m0 T/(m T0)", _fmt(rec["beta"]), "Eq. ecubeta"),
        ("T0/T", _fmt(rec["temperature_ratio"]), "Eq. ecubeta"),
        ("Upsilon = nu0/nu", _fmt(rec["upsilon"]), "Eq. Upsilon-def"),
        ("<omega>", _fmt(rec["mean_persistence_ratio"]),
         "Eq. omegral" if rec["dimension"] == 3 else "App. A for disks (docs/theory.md)"),
        ("<v1/v2>", _fmt(rec["velocity_ratio"]), "Eq. vpvA"),
        ("Omega", _fmt(rec["perseverance"]),
         "Eq. (Omegafinal) of Yuste et al., arXiv:2505.02777"),
        ("Omega_LRR", _fmt(rec["perseverance_lrr"]), "Eq. xgralEB"),
        ("Omega_RRR", _fmt(rec["perseverance_rrr"]), "Eq. xgralEC"),
        ("n~ = -1/ln Omega", _fmt(rec["persistence_collisions"]), "Eq. tilden"),
        ("1/(1-Omega)", _fmt(rec["msd_per_collision"]), "Eq. ele2pa"),
    ]
    if "mean_persistence_ratio_quadrature" in rec:
        q = rec["mean_persistence_ratio_quadrature"]
        rows.append(("<omega> by quadrature", _fmt(q), "" if isinstance(q, str) else "Eq. a15"))
    if "collisional_series" in rec:
        rows.append((f"c_1..c_{len(rec['collisional_series'])}",
                     " ".join(f"{c:.4f}" for c in rec["collisional_series"]), "Eq. rbrkok"))
    rows += [
        (f"l_e/l0 random walk (kappa={rec['kappa']:g})", _fmt(rec["ell_e_random_walk"]),
         "Eq. ele2pb"),
        ("l_e/l0 first Sonine", _fmt(rec["ell_e_sonine1"]), "Eqs. ell2lambdaKTb (x m/m0), c1"),
        ("l_e/l0 second Sonine", _fmt(rec["ell_e_sonine2"]), "Eqs. ell2lambdaKTb (x m/m0), c4"),
        ("zeta* = zeta/nu", _fmt(rec["zeta_star"]), "Eq. c2"),
        ("tau0(0)/tau(0)", _fmt(rec["tau0"]), "Eq. nu0nu"),
        ("t_n~/tau(0)", _fmt(rec["t_persistence"]), "Sec. IV C"),
        ("t_zeta/tau(0)", "infinite (elastic)" if rec["t_zeta"] is None else _fmt(rec["t_zeta"]),
         "Eq. tzetatau0"),
    ]
    width = max(len(r[0]) for r in rows)
    vwidth = max(len(r[1]) for r in rows if len(r[1]) <= 40)  # words do not widen the column
    lines = [f"  {name:<{width}}  {value:<{vwidth}}  {eq}".rstrip() for name, value, eq in rows]
    if not rec["valid"]:
        lines.append("  " + INVALID_WORDS)
    elif rec["perseverance"] < 0.0:
        lines.append("  " + ANTI_PERSISTENT_WORDS)
    return "\n".join(lines)


GRID_COLUMNS = (
    ("alpha", "alpha", "g"), ("alpha0", "alpha0", "g"), ("m0/m", "mass_ratio", "g"),
    ("s0/s", "size_ratio", "g"), ("beta", "beta", ".5f"), ("T0/T", "temperature_ratio", ".5f"),
    ("Upsilon", "upsilon", ".5f"), ("<omega>", "mean_persistence_ratio", ".5f"),
    ("<v1/v2>", "velocity_ratio", ".5f"), ("Omega", "perseverance", ".5f"),
    ("Om_LRR", "perseverance_lrr", ".5f"), ("Om_RRR", "perseverance_rrr", ".5f"),
    ("n~", "persistence_collisions", ".4f"), ("1/(1-Om)", "msd_per_collision", ".4f"),
    ("le/l0 RW", "ell_e_random_walk", ".4f"), ("le/l0 S1", "ell_e_sonine1", ".4f"),
    ("le/l0 S2", "ell_e_sonine2", ".4f"),
)


QUADRATURE_COLUMN = ("<om> a15", "mean_persistence_ratio_quadrature", ".5f")


def _cell(x, spec):
    if isinstance(x, str):  # words: no form in this dimension (said once below the table)
        return "n/a"
    return "—" if x is None else format(x, spec)


def format_table(records: list[dict], columns=GRID_COLUMNS) -> str:
    cells = [[name for name, _, _ in columns]]
    for rec in records:
        cells.append([_cell(rec[key], spec) for _, key, spec in columns])
    widths = [max(len(row[i]) for row in cells) for i in range(len(columns))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def run(args) -> int:
    dimension = parse_dimension(args.dimension)
    points, is_grid = grid_points(args)
    records = [point_record(*p, kappa=args.kappa, chi=args.chi, chi0=args.chi0, terms=args.terms,
                            dimension=dimension, quadrature=args.quadrature)
               for p in points]
    if args.json:
        print(json_text(records if is_grid else records[0], indent=None if is_grid else 2))
        return 0
    if not is_grid:
        print(format_point(records[0]))
        return 0
    columns = GRID_COLUMNS + ((QUADRATURE_COLUMN,) if args.quadrature else ())
    print(f"dimension {DIMENSION_WORDS[dimension]}")
    print(format_table(records, columns))
    words = {r[k] for r in records for k in r if isinstance(r[k], str)}
    for w in sorted(words):
        print(f"\nn/a: {w}.")
    bad = [r for r in records if not r["valid"]]
    if bad:
        print(f"\n{len(bad)} of {len(records)} points have {INVALID_WORDS} Those rows show '—'.")
    print(f"\nl_e/l0: RW = sqrt(2 kappa/(1-Omega)) with kappa = {args.kappa:g} (Eq. ele2pb); "
          "S1, S2 = first/second Sonine (Eq. ell2lambdaKTb with the factor m/m0, "
          "see theory.sonine).")
    return 0
