"""Human-readable summaries of a simulation point (``hcs-tracer dsmc|edmd`` without ``--json``).

Both simulators produce the same summary keys (the analysis layer's
``ReplicaEnsemble.to_dict()`` plus simulator scalars and a ``theory`` record),
so one formatter serves both; a simulator adds its header and extra rows.
"""

from __future__ import annotations

import math
import textwrap

__all__ = ["plus_minus", "format_summary", "msd_time_rows", "series_note", "wrapped",
           "COMMON_ROWS"]

# (label, summary key, key of the theory record to print beside it or None)
COMMON_ROWS = (
    ("MSD per collision (sum c_k)", "msd_per_collision", "msd_per_collision"),
    ("<r> (ell)", "mean_free_path", None),
    ("<r^2> (ell^2)", "mean_square_free_path", None),
    ("kappa = <r^2>/(2<r>^2)", "kappa", None),
    ("<omega>", "mean_persistence_ratio", "mean_persistence_ratio"),
    # Eq. (vpvA) estimates vbar0(t)/vbar0(t + tau0), i.e. <v1>/<v2>, not the
    # per-collision <v1/v2> (paper, Fig. v1overv2): the theory goes beside the former.
    ("<v1/v2> (per collision)", "velocity_ratio", None),
    ("<v1>/<v2>", "mean_velocity_ratio", "velocity_ratio"),
    ("T0/T", "temperature_ratio", "temperature_ratio"),
    ("a2 (gas)", "a2", "a2"),
    ("nu0/nu (counted)", "collision_frequency_ratio", "upsilon"),
)


def plus_minus(value, error, spec: str = ".4f") -> str:
    """'v ± e', 'v' without a finite error, 'undefined' without a finite value."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "undefined"
    if error is None or (isinstance(error, float) and not math.isfinite(error)):
        return format(value, spec)
    return f"{format(value, spec)} ± {format(error, spec)}"


def format_summary(out: dict, header: list[str], extra_rows=(), footer: list[str] = (),
                   terms: int = 5) -> str:
    """The ratios c_{k+1}/c_k next to Omega, then the common and the extra rows."""
    th = out.get("theory") or {}
    lines = list(header) + ["", "  k   c_{k+1}/c_k            theory Omega"]
    omega = th.get("perseverance")
    for k in range(min(terms, len(out["ratios"]))):
        lines.append(f"  {k + 1}   {plus_minus(out['ratios'][k], out['ratios_se'][k])}     "
                     f"{'' if omega is None else format(omega, '.4f')}")
    lines.append("")
    for label, key, tkey in tuple(COMMON_ROWS) + tuple(extra_rows):
        if key not in out:
            continue
        theory_value = th.get(tkey) if tkey else None
        beside = "" if theory_value is None else f"   theory {theory_value:.4f}"
        if key == "mean_velocity_ratio" and theory_value is not None:
            beside += " (Eq. vpvA)"
        lines.append(f"  {label:<28} {plus_minus(out.get(key), out.get(key + '_se'))}{beside}")
    lines.append("")
    lines += msd_time_rows(out)
    note = series_note(out)
    if note:
        lines += wrapped("warning: " + note) + [""]
    lines.extend(footer)
    return "\n".join(lines)


def msd_time_rows(out: dict, rows: int = 6) -> list[str]:
    """A few rows of <R^2(t)> and <N(t)> (``--msd-times``), [] without them."""
    grid = out.get("msd_time_grid")
    if not grid:
        return []
    lines = ["  t/tau(0)     <R^2(t)> (ell^2)          <N(t)>"]
    for i in sorted({round(j * (len(grid) - 1) / (rows - 1)) for j in range(rows)}):
        r2 = plus_minus(out["msd_time"][i], out["msd_time_se"][i], ".4g")
        n = plus_minus(out["collisions_time"][i], out["collisions_time_se"][i], ".4g")
        lines.append(f"  {grid[i]:<12.4g} {r2:<25} {n}")
    return lines + [""]


def wrapped(text, width=100) -> list[str]:
    """A note as indented lines of at most ``width`` characters."""
    # no breaks at hyphens: an option such as --max-lag stays in one piece
    return textwrap.wrap(text, width=width, initial_indent="  ", subsequent_indent="    ",
                         break_on_hyphens=False)


def series_note(out: dict, who: str = "") -> str:
    """One sentence if the measured series has not decayed by k = K ('' if it has)."""
    if out.get("msd_per_collision_converged", True):
        return ""
    rem = out.get("series_remainder")
    left = ("its terms do not decay" if rem is None or rem == math.inf else
            f"its terms beyond K, continued geometrically, would add about {rem:.3g}")
    whose = who + "'s" if who else "the"
    return (f"{whose} collisional series has not decayed "
            f"by k = K = {out.get('max_lag')}: c_K = "
            f"{plus_minus(out.get('series_tail'), out.get('series_tail_se'))}, and {left}, more "
            f"than the error bar of the MSD per collision. That is the sum up to K only, a lower "
            f"bound: rerun with a larger --max-lag (if c_(k+1)/c_k stays near 1 or above, "
            f"Omega >= 1 and the MSD per collision is not finite).")
