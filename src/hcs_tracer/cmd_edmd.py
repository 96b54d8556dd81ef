"""``hcs-tracer edmd``: event-driven MD of the HCS with tracers, one point.

Runs ``--replicas`` independent event-driven simulations of inelastic hard
spheres in a periodic cube (``--dimension 2``: hard disks in a periodic square)
(velocities rescaled now and then, physical HCS time kept) and reports the same measures as ``hcs-tracer dsmc``: c_k,
c_{k+1}/c_k, MSD per collision, free paths, velocity ratios, T0/T and a2 with
jackknife standard errors, plus the EDMD diagnostics (pressure, collision
frequency, cooling rate, clustering).  Same ``--seed``: bit-identical results.
"""

from __future__ import annotations

import math
import sys
import warnings

from .cli import UsageError, in_option_names
from .point_options import (add_dimension_argument, add_msd_times_argument, add_point_arguments,
                            add_run_arguments, check_point_and_run, parse_count, parse_dimension,
                            parse_msd_times)

HELP = "event-driven MD of the HCS with tracers: the DSMC measures from a different dynamics"


def add_parser(subparsers):
    p = subparsers.add_parser("edmd", help=HELP, description=__doc__.splitlines()[0])
    add_point_arguments(p)
    add_dimension_argument(p)
    add_run_arguments(p, default_collisions="1e6",
                      collisions_help="requested tracer collisions over all replicas (default 1e6); "
                                      "each tracer counts exactly Q = per-replica // tracers of them")
    p.add_argument("--particles", type=int, default=4000, metavar="N",
                   help="spheres (disks) in the box per replica: gas + real tracers "
                        "(default 4000)")
    p.add_argument("--density", type=float, default=0.01, metavar="n",
                   help="gas number density n sigma^d: n sigma^3 for spheres, n sigma^2 (per "
                        "unit area) for disks (default 0.01)")
    p.add_argument("--tracer-model", choices=("test", "real"), default=None,
                   help="test: test particles the gas does not feel (default for a tracer unlike "
                        "the gas); real: tracer spheres in the box (default for the equal tracer: "
                        "then every gas particle is a tracer)")
    count = p.add_mutually_exclusive_group()
    count.add_argument("--tracers", type=int, default=None, metavar="N_T",
                       help="tracers per replica (test: test particles; real: tracer spheres "
                            "among the N)")
    count.add_argument("--tracer-fraction", type=float, default=None, metavar="x",
                       help="tracers as a fraction: test, per gas sphere (default 1); real, of "
                            "the N spheres (default 0.01; not used for the equal tracer)")
    p.add_argument("--trajectory", metavar="OUT.h5md",
                   help="H5MD trajectory of replica 0 (open with edmd.io.universe)")
    p.add_argument("--frame-interval", type=float, default=None, metavar="DT",
                   help="time between trajectory frames (required with --trajectory)")
    p.add_argument("--frame-clock", choices=("md", "physical"), default="md",
                   help="--frame-interval in MD time (default) or physical HCS time")
    p.add_argument("--collision-log", metavar="LOG.h5",
                   help="HDF5 log of the counted tracer collisions of replica 0")
    p.add_argument("--log-tracers", type=int, default=None, metavar="K",
                   help="log only tracers 0..K-1 (default all)")
    g = p.add_argument_group("simulation options")
    g.add_argument("--equilibration", "--transient", type=float, default=10.0, metavar="C",
                   dest="equilibration",
                   help="collisions per sphere of the box (with test particles: gas collisions "
                        "per gas sphere) discarded before counting (default 10)")
    g.add_argument("--cell-size", type=float, default=None, metavar="W",
                   help="cell edge in sigma (default: ~1/4 particle per cell, >= contact distance)")
    g.add_argument("--rescale-fraction", type=float, default=0.5, metavar="F",
                   help="rescale velocities when the kinetic energy drops below F of the "
                        "reference (default 0.5)")
    g.add_argument("--tc", type=float, default=0.0, metavar="T_C",
                   help="TC model: a collision is elastic if either particle collided less than "
                        "T_C mean free times (at the reference temperature) before (default 0: off)")
    g.add_argument("--allow-unstable", action="store_true",
                   help="run even if the box exceeds the shear-instability size L_c")
    g.add_argument("--max-lag", type=int, default=None, metavar="K",
                   help="lags k = 1..K of <r1.rk> (default: from Omega, 16..64)")
    g.add_argument("--msd-max-collisions", type=int, default=None, metavar="N",
                   help="largest MSD window (default 2K)")
    add_msd_times_argument(g)
    p.set_defaults(run=run)
    return p


# EDMDParameters fields that are options of the same name: their messages name the option
OPTION_FIELDS = ("particles", "density", "tracers", "tracer_fraction", "tracer_model",
                 "tracer_collisions", "equilibration", "cell_size", "rescale_fraction", "tc",
                 "max_lag", "msd_max_collisions", "msd_times")


def build_parameters(args):
    """EDMDParameters from parsed arguments (ValueError names the option)."""
    from edmd import EDMDParameters, default_max_lag

    alpha0 = check_point_and_run(args)
    dimension = parse_dimension(args.dimension)
    if not (math.isfinite(args.density) and args.density > 0):
        raise UsageError(f"--density (n sigma^{dimension}) must be a finite number > 0; got "
                         f"{args.density:g}")
    if args.particles < 2:
        raise UsageError(f"--particles must be >= 2; got {args.particles}")
    if args.trajectory is not None and not (args.frame_interval and args.frame_interval > 0):
        raise UsageError("--trajectory needs --frame-interval DT > 0 (MD time, or physical time "
                         "with --frame-clock physical)")
    if args.log_tracers is not None and args.log_tracers < 1:
        raise UsageError(f"--log-tracers must be >= 1; got {args.log_tracers}")
    msd_times = parse_msd_times(getattr(args, "msd_times", None))
    total = parse_count(args.tracer_collisions)
    per_replica = -(-total // args.replicas)
    max_lag = args.max_lag if args.max_lag is not None else default_max_lag(
        args.alpha, alpha0, args.mass_ratio, args.size_ratio, dimension=dimension)
    if max_lag < 1:
        raise UsageError(f"--max-lag must be >= 1; got {max_lag}")
    msd = args.msd_max_collisions if args.msd_max_collisions is not None else 2 * max_lag
    if msd < 1:
        raise UsageError(f"--msd-max-collisions must be >= 1; got {msd}")
    fields = dict(density=args.density, tracer_collisions=per_replica,
                  equilibration=args.equilibration, cell_size=args.cell_size,
                  rescale_fraction=args.rescale_fraction, tc=args.tc,
                  allow_unstable=args.allow_unstable, max_lag=max_lag, msd_max_collisions=msd,
                  msd_times=msd_times, dimension=dimension)
    try:
        if args.tracers is None:
            params = EDMDParameters.from_fraction(
                args.alpha, alpha0, args.mass_ratio, args.size_ratio, particles=args.particles,
                tracer_fraction=args.tracer_fraction, tracer_model=args.tracer_model, **fields)
        else:
            params = _with_tracer_count(args, alpha0, fields)
    except ValueError as exc:
        text = str(exc).replace("gas_particles", "particles")
        count = "--tracers"
        if args.tracer_fraction is not None:  # the count came from the fraction
            text = text.replace("tracers=", f"tracer_fraction={args.tracer_fraction:g} gives "
                                            "tracers=", 1)
            count = "--tracer-fraction"
        text = text.replace("use fewer tracers", f"use a smaller {count}")
        raise UsageError(in_option_names(text, OPTION_FIELDS)) from None
    if params.collisions_per_tracer < 1:
        raise UsageError(f"--tracer-collisions {total} over {args.replicas} replicas gives less than "
                         f"one collision per tracer ({params.tracers} tracers per replica): ask "
                         f"for at least {params.tracers * args.replicas}")
    check_physical_time(params)
    return params, total


def _with_tracer_count(args, alpha0, fields):
    """EDMDParameters for --tracers N_T: N_T test particles beside --particles gas spheres, or
    N_T of the --particles spheres real tracers."""
    from edmd import EDMDParameters

    if args.tracers < 1:
        raise UsageError(f"--tracers must be >= 1; got {args.tracers}")
    equal = args.mass_ratio == 1 and args.size_ratio == 1 and alpha0 == args.alpha
    model = args.tracer_model or ("real" if equal else "test")
    gas = args.particles
    if model == "real" and not equal:
        gas = args.particles - args.tracers
        if gas < 2:
            raise UsageError(f"--tracers {args.tracers} leaves fewer than 2 gas spheres of the "
                             f"--particles {args.particles}: use fewer tracers or more particles")
    return EDMDParameters(args.alpha, alpha0, args.mass_ratio, args.size_ratio,
                          gas_particles=gas, tracers=args.tracers, tracer_model=model, **fields)


def run(args) -> int:
    from edmd import ClusteringWarning, expected_collisions

    from .budget import check_memory, check_run_time
    from .outputs import check_outputs
    from .points import edmd_point
    from analysis.json_values import json_text

    params, total = build_parameters(args)
    log_tracers = None if args.log_tracers is None else list(range(min(args.log_tracers,
                                                                       params.tracers)))
    outputs = check_outputs({"--output": args.output, "--trajectory": args.trajectory,
                             "--collision-log": args.collision_log}, force=args.force)
    check_file_sizes(params, args, outputs, quiet=args.quiet)
    check_memory([("edmd", params, args.replicas)], workers=args.workers)
    check_run_time([("edmd", expected_collisions(params), args.replicas)], workers=args.workers,
                   quiet=args.quiet, what="hcs-tracer edmd", kept_in=args.output)
    with warnings.catch_warnings():
        if args.quiet or args.json:
            warnings.simplefilter("ignore", ClusteringWarning)
        out = edmd_point(params, args.replicas, args.seed, workers=args.workers, quiet=args.quiet,
                         output=args.output, command=" ".join(["hcs-tracer"] + sys.argv[1:]),
                         tracer_collisions_requested=total, trajectory=args.trajectory,
                         frame_interval=args.frame_interval, frame_clock=args.frame_clock,
                         collision_log=args.collision_log, log_tracers=log_tracers)
    if args.json:
        print(json_text(out))
        return 0
    print(format_summary(out))
    return 0


# Bytes on disk of one trajectory frame per particle (position and velocity float64, image
# int32) and of one collision-log row (tracer int64, two times, position, v_pre, v_post).
FRAME_BYTES_PER_PARTICLE = 3 * 8 + 3 * 8 + 3 * 4
LOG_ROW_BYTES = 8 + 8 + 8 + 3 * 8 + 3 * 8 + 3 * 8
ANNOUNCE_BYTES = 1e9


def counted_collisions_per_particle(params) -> float:
    """Collisions per sphere of the box of one replica after its transient, estimated (2 C/N, C
    from :func:`edmd.simulation.expected_counted_collisions`: test particles' collisions do
    not cool the gas and are not counted)."""
    from edmd.simulation import expected_counted_collisions

    return 2.0 * expected_counted_collisions(params) / params.particles


def check_physical_time(params) -> None:
    """The physical HCS time of a replica must stay a finite float.

    After s collisions per particle the gas has cooled by exp(-zeta s) (zeta: the cooling rate
    per collision, theory.cooling_rate_sonine), and the MD run, rescaled to its reference
    temperature, keeps the physical time's scale factor lambda, lambda^2 ~ exp(zeta s).  Beyond
    zeta s ~ 709 (edmd.parameters.LOG_FLOAT_MAX) that overflows: refused before the run instead
    of failing at its end.  The time run of ``--msd-times`` comes before the counted run
    (edmd.parameters.time_run_collisions)."""
    import theory
    from edmd.parameters import LOG_FLOAT_MAX, time_run_collisions

    zeta = float(theory.cooling_rate_sonine(params.alpha, dimension=params.dimension))
    timed = 0.0 if params.msd_times is None else time_run_collisions(params)
    s = params.equilibration + timed + counted_collisions_per_particle(params)
    if zeta * s > LOG_FLOAT_MAX:
        fix = ("ask for fewer collisions per replica (more --replicas, fewer "
               "--tracer-collisions, or more --particles)")
        if timed:
            fix += " or a smaller T_MAX of --msd-times"
        raise UsageError(
            f"--tracer-collisions: about {s:.3g} collisions per particle per replica cool the gas "
            f"by exp(-{zeta * s:.3g}), beyond what a float holds (the physical time's scale "
            f"overflows after ~{LOG_FLOAT_MAX / zeta:.0f} collisions per particle at alpha = "
            f"{params.alpha:g}): {fix}")


def trajectory_frames(params, frame_interval: float, frame_clock: str) -> float:
    """Frames of replica 0's trajectory, estimated: its production run's MD or physical time
    over ``frame_interval``.

    A particle's Maxwellian mean free time is tau at the reference temperature and at most
    tau/sqrt(F) between velocity rescalings (F = --rescale-fraction), over the counted run's
    collisions (:func:`counted_collisions_per_particle`).  Physical HCS time stretches as the
    gas cools, T ~ exp(-zeta s) after s collisions per particle (:func:`check_physical_time`),
    so it grows like the integral of exp(zeta s / 2) ds (Haff's law in collision units).
    """
    import theory

    p = params
    counted = counted_collisions_per_particle(p)
    tau = p.mean_free_time / math.sqrt(p.rescale_fraction)
    zeta = float(theory.cooling_rate_sonine(p.alpha, dimension=p.dimension))
    if frame_clock == "md" or zeta <= 0:
        return 1.0 + counted * tau / frame_interval
    try:
        stretch = 2.0 / zeta * (math.exp(zeta * (p.equilibration + counted) / 2)
                                - math.exp(zeta * p.equilibration / 2))
    except OverflowError:
        return math.inf
    return 1.0 + stretch * tau / frame_interval


def check_file_sizes(params, args, outputs: dict, *, quiet: bool) -> None:
    """Refuse a trajectory or collision log that would not fit on its disk; say it when it
    will be large (``outputs``: the checked paths of :func:`hcs_tracer.outputs.check_outputs`)."""
    import shutil

    sizes = {}
    if "--trajectory" in outputs:
        frames = trajectory_frames(params, args.frame_interval, args.frame_clock)
        spheres = params.particles + params.test_particles
        sizes["--trajectory"] = (frames * spheres * FRAME_BYTES_PER_PARTICLE,
                                 f"about {frames:.3g} frames", "a larger --frame-interval")
    if "--collision-log" in outputs:
        logged = params.tracers if args.log_tracers is None else min(args.log_tracers,
                                                                        params.tracers)
        rows = (params.tracer_discard + params.collisions_per_tracer) * logged
        sizes["--collision-log"] = (rows * LOG_ROW_BYTES, f"{rows:,} rows",
                                    "fewer --log-tracers or --tracer-collisions")
    for option, (size, what, fix) in sizes.items():
        path = outputs[option]
        free = shutil.disk_usage(path.parent).free
        if size > free:
            raise UsageError(f"{option} {str(path)!r} would take {_bytes(size)} ({what}), more "
                             f"than the {_bytes(free)} free there: use {fix}")
        if size > ANNOUNCE_BYTES and not quiet:
            print(f"hcs-tracer edmd: {option} {path} will take {_bytes(size)} ({what})",
                  file=sys.stderr)


def _bytes(n: float) -> str:
    if not math.isfinite(n):
        return "unbounded space"
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


# EDMD rows beyond the ones both simulators share (hcs_tracer.report.COMMON_ROWS)
EDMD_ROWS = (
    ("zeta/nu per collision", "cooling_rate", "cooling_rate_counted"),
    ("nu/nu_Maxwell (gas, chi)", "gas_collision_frequency_ratio", None),
    ("P/(n T)", "compressibility_factor", None),
    ("max shear amplitude", "max_shear_amplitude", None),
    ("stopping overhead", "stopping_overhead", None),
)


def format_summary(out: dict, terms: int = 5) -> str:
    from .report import format_summary as _format

    d = out.get("dimension", 3)
    header = [
        f"EDMD  {'hard disks, ' if d == 2 else ''}alpha={out['alpha']:g} "
        f"alpha0={out['alpha0']:g} m0/m={out['mass_ratio']:g} "
        f"sigma0/sigma={out['size_ratio']:g}  seed={out['seed']}",
        f"  {out['replicas']} replicas, {out['tracer_collisions']:,} counted tracer collisions "
        f"({out.get('collisions_per_tracer', '?')} per tracer); "
        f"N={out['particles']} ({out['tracers']} {out.get('tracer_model', 'real')} tracers), "
        f"n sigma^{d}={out['density']:g}, "
        f"L={out['box_length']:.1f} (L_c={out['critical_length']:.1f}), cell {out['cell_size']:.2f}",
    ]
    footer = []
    if out.get("clustering_warning"):
        footer.append("  WARNING: the gas became inhomogeneous (see max shear amplitude)")
    footer.append(f"  wall {out['wall_seconds']:.1f} s, {out['collisions_per_second'] / 1e3:.0f} k "
                  f"collisions/s and {out['events_per_second'] / 1e6:.2f} M events/s per core; "
                  f"physical time {out.get('physical_time', float('nan')):.4g}")
    return _format(out, header, EDMD_ROWS, footer, terms)
