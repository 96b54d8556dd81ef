"""Command-line options shared by the simulation sub-commands (``dsmc``, ``edmd``).

One parameter point (alpha, alpha0, m0/m, sigma0/sigma) and one run of R
independent replicas: the same names, defaults and checks for both simulators.
"""

from __future__ import annotations

import math

from .cli import INT64_MAX, UsageError, check_integer_range

__all__ = ["add_point_arguments", "add_run_arguments", "parse_count", "check_point_and_run",
           "check_workers"]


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


def add_point_arguments(p) -> None:
    p.add_argument("--alpha", type=float, required=True, metavar="A",
                   help="gas-gas coefficient of normal restitution in (0, 1]")
    p.add_argument("--alpha0", type=float, metavar="A0",
                   help="tracer-gas coefficient of normal restitution in (0, 1] (default: = --alpha)")
    p.add_argument("--mass-ratio", type=float, default=1.0, metavar="M", help="m0/m > 0 (default 1)")
    p.add_argument("--size-ratio", type=float, default=1.0, metavar="S",
                   help="sigma0/sigma > 0 (default 1)")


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
