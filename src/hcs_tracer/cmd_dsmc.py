"""``hcs-tracer dsmc``: thermostatted homogeneous DSMC of the HCS with tracers, one point.

Runs ``--replicas`` independent replicas in parallel processes and reports
the collisional series c_k, the ratios c_{k+1}/c_k, the MSD per collision,
free paths, velocity ratios, T0/T and a2 of the gas with jackknife standard
errors over the replicas.  Same ``--seed`` gives bit-identical results for
any ``--workers``.
"""

from __future__ import annotations

import sys

from .cli import UsageError, in_option_names
from .point_options import (add_dimension_argument, add_msd_times_argument,
                            add_point_arguments, add_run_arguments, check_point_and_run,
                            parse_count, parse_dimension, parse_msd_times)

HELP = "DSMC of the HCS with tracer particles: c_k, ratios, MSD, T0/T, a2 with standard errors"


def add_parser(subparsers):
    p = subparsers.add_parser("dsmc", help=HELP, description=__doc__.splitlines()[0])
    add_point_arguments(p)
    add_dimension_argument(p)
    add_run_arguments(p, default_collisions="1e7",
                      collisions_help="counted (post-equilibration) tracer collisions over all "
                                      "replicas (default 1e7); every tracer counts the same "
                                      "number, N // (R x tracers), so the total done (reported) "
                                      "can be slightly less")
    g = p.add_argument_group("simulation options")
    g.add_argument("--gas-particles", type=int, default=None, metavar="N",
                   help="gas particles per replica (default 20000)")
    g.add_argument("--tracers", type=int, default=None, metavar="N",
                   help="tracers per replica (default: automatic, up to 50000)")
    g.add_argument("--max-lag", type=int, default=None, metavar="K",
                   help="lags k = 1..K of <r1.rk> (default: from Omega, 16..192)")
    g.add_argument("--msd-max-collisions", type=int, default=None, metavar="N",
                   help="largest MSD window (default 2K, at most 256)")
    g.add_argument("--equilibration", type=float, default=None, metavar="C",
                   help="gas-only transient in collisions per gas particle (default 30)")
    g.add_argument("--tracer-equilibration", type=float, default=None, metavar="C",
                   help="then gas+tracer transient in collisions per tracer (default 10 max(1, m0/m))")
    g.add_argument("--dt", type=float, default=None, metavar="DT",
                   help="0 = exact event stream (default); > 0: time-stepped variant with steps of "
                        "DT mean free times (convergence studies only)")
    add_msd_times_argument(g)
    p.set_defaults(run=run)
    return p


# DSMCParameters fields given by the simulation options (None = the simulator's default)
OPTIONS = ("gas_particles", "tracers", "max_lag", "msd_max_collisions", "equilibration",
           "tracer_equilibration", "dt", "msd_times")


def build_parameters(args):
    """(DSMCParameters, requested tracer collisions, options) from parsed arguments
    (``options``: the DSMCParameters fields the command sets, ``dimension`` among them).

    Every check of the command (a UsageError names the option), so ``hcs-tracer
    sweep`` refuses a point for the same reasons ``hcs-tracer dsmc`` would.
    """
    from dsmc import point_parameters

    alpha0 = check_point_and_run(args)
    options = {name: getattr(args, name, None) for name in OPTIONS}
    options["msd_times"] = parse_msd_times(options["msd_times"])
    for name, v in options.items():
        if v is not None and name not in ("dt", "equilibration", "tracer_equilibration",
                                          "msd_times") and v <= 0:
            raise UsageError(f"--{name.replace('_', '-')} must be >= 1; got {v}")
    total = parse_count(args.tracer_collisions)
    options["dimension"] = parse_dimension(args.dimension)
    try:
        params = point_parameters(args.alpha, alpha0, args.mass_ratio, args.size_ratio,
                                  tracer_collisions=total, replicas=args.replicas, **options)
    except ValueError as exc:
        raise UsageError(in_option_names(str(exc), (*OPTIONS, "tracer_collisions", "mass_ratio",
                                                    "size_ratio"))) from None
    return params, total, options


def run(args) -> int:
    from hcs_tracer.points import dsmc_point, dsmc_task

    from analysis.json_values import json_text

    from .budget import check_memory, check_run_time
    from .outputs import check_outputs

    params, total, options = build_parameters(args)
    check_outputs({"--output": args.output}, force=args.force)
    task, _ = dsmc_task(params, total, args.replicas)
    check_memory([("dsmc", params, args.replicas)], workers=args.workers)
    check_run_time([("dsmc", task.expected_work(), args.replicas)], workers=args.workers,
                   quiet=args.quiet, what="hcs-tracer dsmc", kept_in=args.output)
    out = dsmc_point(params.alpha, params.alpha0, params.mass_ratio, params.size_ratio,
                     tracer_collisions=total, replicas=args.replicas, seed=args.seed,
                     workers=args.workers, quiet=args.quiet, output=args.output,
                     command=" ".join(["hcs-tracer"] + sys.argv[1:]), **options)
    if args.json:
        print(json_text(out))
        return 0
    print(format_summary(out))
    return 0


def format_summary(out: dict, terms: int = 5) -> str:
    from .report import format_summary as _format

    header = [
        f"DSMC  {'hard disks, ' if out['dimension'] == 2 else ''}alpha={out['alpha']:g} "
        f"alpha0={out['alpha0']:g} m0/m={out['mass_ratio']:g} "
        f"sigma0/sigma={out['size_ratio']:g}  seed={out['seed']}",
        f"  {out['replicas']} replicas, {out['tracer_collisions']:,} counted tracer collisions, "
        f"{out['parameters']['gas_particles']} gas particles, {out['parameters']['tracers']} tracers "
        f"per replica, K={out['parameters']['max_lag']}",
    ]
    footer = [f"  wall {out['wall_seconds']:.1f} s, {out['collisions_per_second'] / 1e6:.2f} M "
              f"collisions/s per core (gas + tracer)"]
    return _format(out, header, (), footer, terms)
