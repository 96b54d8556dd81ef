"""Command-line options shared by the simulation sub-commands (``dsmc``, ``edmd``).

One parameter point (alpha, alpha0, m0/m, sigma0/sigma) and one run of R
independent replicas: the same names, defaults and checks for both simulators.
"""

from __future__ import annotations

import math

from .cli import INT64_MAX, UsageError, check_integer_range

__all__ = ["add_point_arguments", "add_run_arguments", "add_dimension_argument",
           "add_msd_times_argument", "parse_count", "parse_dimension", "parse_msd_times",
           "check_point_and_run", "check_workers"]

MSD_TIMES_PER_DECADE = 10     # default points per decade of --msd-times
MSD_TIMES_MAX_POINTS = 10_000  # more grid times than this is refused before any memory estimate
MSD_TIMES_UNIT = "the gas's mean free time tau(0) = 1/nu(0) at the time origin t = 0"


def parse_count(text: str, option: str = "--tracer-collisions") -> int:
    """'1e7' or '10000000' -> 10000000; anything else is a usage error naming the option."""
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{option}: {text!r} is not a number") from None
    if not math.isfinite(value) or value < 1 or value != int(value):
        raise UsageError(f"{option} must be a positive integer (e.g. 1e6); got {text!r}")
    if value > INT64_MAX:
        raise UsageError(f"{option} {text} is beyond the integer range (at most 2^63 - 1 = "
                         f"{INT64_MAX:.3e})")
    return int(value)


def parse_msd_times(text):
    """'T_MIN:T_MAX[:PER_DECADE]' -> the tuple of log-spaced times (None for None); anything
    malformed, non-positive, reversed or too dense is a usage error naming --msd-times."""
    if text is None:
        return None
    from analysis.accumulator import log_time_grid, log_time_points

    form = "--msd-times takes T_MIN:T_MAX[:PER_DECADE] (e.g. 1e-3:1e4 or 1e-3:1e4:5)"
    parts = str(text).split(":")
    if len(parts) not in (2, 3):
        raise UsageError(f"{form}; got {text!r}")
    try:
        t_min, t_max = float(parts[0]), float(parts[1])
        per = float(parts[2]) if len(parts) == 3 else MSD_TIMES_PER_DECADE
    except ValueError:
        raise UsageError(f"{form}; got {text!r}") from None
    if not (math.isfinite(t_min) and math.isfinite(t_max) and t_min > 0 and t_max > 0):
        raise UsageError(f"--msd-times: T_MIN and T_MAX must be finite times > 0 (units of "
                         f"tau(0)); got {text!r}")
    if t_max <= t_min:
        raise UsageError(f"--msd-times: T_MAX must exceed T_MIN; got {text!r}")
    if not (math.isfinite(per) and per >= 1 and per == int(per)):
        raise UsageError(f"--msd-times: PER_DECADE must be an integer >= 1; got {text!r}")
    n = log_time_points(t_min, t_max, int(per)) if per < 1e15 else math.inf
    if n > MSD_TIMES_MAX_POINTS:
        raise UsageError(f"--msd-times {text} is too dense: {n:.3g} times, at most "
                         f"{MSD_TIMES_MAX_POINTS} (every tracer keeps R^2 and N at each); "
                         f"lower PER_DECADE")
    return tuple(float(t) for t in log_time_grid(t_min, t_max, int(per)))


def add_msd_times_argument(p) -> None:
    p.add_argument("--msd-times", default=None, metavar="T_MIN:T_MAX[:PER_DECADE]",
                   help="also measure <R^2(t)> and <N(t)> from t = 0 on log-spaced physical HCS "
                        f"times, in units of {MSD_TIMES_UNIT} (PER_DECADE default "
                        f"{MSD_TIMES_PER_DECADE})")


def add_point_arguments(p) -> None:
    p.add_argument("--alpha", type=float, required=True, metavar="A",
                   help="gas-gas coefficient of normal restitution in (0, 1]")
    p.add_argument("--alpha0", type=float, metavar="A0",
                   help="tracer-gas coefficient of normal restitution in (0, 1] (default: = --alpha)")
    p.add_argument("--mass-ratio", type=float, default=1.0, metavar="M", help="m0/m > 0 (default 1)")
    p.add_argument("--size-ratio", type=float, default=1.0, metavar="S",
                   help="sigma0/sigma > 0 (default 1)")


def add_dimension_argument(p) -> None:
    """--dimension D: 3 (hard spheres, the default) or 2 (hard disks); see parse_dimension."""
    p.add_argument("--dimension", default="3", metavar="D",
                   help="3 for hard spheres (default), 2 for hard disks")


def parse_dimension(text) -> int:
    """'2' or '3' -> int; anything else raises UsageError naming --dimension."""
    from theory import check_dimension

    try:
        value = int(str(text).strip())
    except ValueError:
        value = text
    try:
        return check_dimension(value, "--dimension")
    except ValueError as exc:
        raise UsageError(str(exc)) from None


FORCE_HELP = ("replace output files that exist (each is replaced only once the new one is "
              "complete); without it an existing output is an error")


def add_run_arguments(p, *, default_collisions: str, collisions_help: str,
                      run_file: bool = True) -> None:
    """--tracer-collisions, --replicas, --seed, --workers, --json, --quiet, --force and (with
    ``run_file``) --output: one run of R replicas."""
    p.add_argument("--tracer-collisions", type=str, default=default_collisions, metavar="N",
                   help=collisions_help)
    p.add_argument("--replicas", type=int, default=10, metavar="R",
                   help="independent replicas (default 10)")
    p.add_argument("--seed", type=int, default=1, metavar="S", help="run seed (default 1)")
    p.add_argument("--workers", type=int, default=None, metavar="W",
                   help="worker processes (default: all cores)")
    if run_file:
        p.add_argument("--output", metavar="RUN.h5",
                       help="write an HDF5 run file (see hcs-tracer inspect); an interrupted "
                            "run leaves it with the finished replicas and no summary")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no notes before the run")


# Workers beyond a few per core only share the cores (and each holds a replica in memory).
WORKERS_PER_CORE = 4


def check_workers(workers) -> None:
    """--workers: None (all cores) or 1 .. WORKERS_PER_CORE x the cores this process may use."""
    from .pool import default_workers

    if workers is None:
        return
    cores = default_workers()
    if not 1 <= workers <= WORKERS_PER_CORE * cores:
        raise UsageError(f"--workers must be in 1..{WORKERS_PER_CORE * cores} ({WORKERS_PER_CORE} "
                         f"per core, {cores} core{'s' if cores != 1 else ''} here); got {workers}")


def check_point_and_run(args) -> float:
    """Check the options of add_point/run_arguments; returns alpha0 (default: alpha)."""
    check_integer_range(args)  # also for a sweep's points, which come from a TOML file
    if args.replicas < 1:
        raise UsageError(f"--replicas must be >= 1; got {args.replicas}")
    check_workers(args.workers)
    if args.seed < 0:
        raise UsageError(f"--seed must be a non-negative integer; got {args.seed}")
    alpha0 = args.alpha if args.alpha0 is None else args.alpha0
    for name, v in (("--alpha", args.alpha), ("--alpha0", alpha0)):
        if not (0.0 < v <= 1.0):
            raise UsageError(f"{name} (coefficient of normal restitution) must lie in (0, 1]; got {v:g}")
    for name, v in (("--mass-ratio", args.mass_ratio), ("--size-ratio", args.size_ratio)):
        if not (math.isfinite(v) and v > 0):
            raise UsageError(f"{name} must be a finite number > 0; got {v:g}")
    return alpha0
