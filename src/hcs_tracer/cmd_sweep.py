"""``hcs-tracer sweep``: many DSMC or EDMD points from one TOML file, resumable.

Runs every replica of every grid point as an independent task (a local
process pool, or a Dask cluster with ``--scheduler``), writes one record per
(point, replica) to the store as tasks finish and a summary per point
(``summary.json``, ``summary.csv``) once all its replicas are there.  Run it
again and it recomputes nothing that finished: each point gives exactly what
``hcs-tracer dsmc|edmd`` gives with the same options and seed.
"""

from __future__ import annotations

import sys
import warnings

from .cli import UsageError
from .report import plus_minus

HELP = "many points from a TOML file (grid of dsmc|edmd options), resumable, local or Dask"


def add_parser(subparsers):
    p = subparsers.add_parser("sweep", help=HELP, description=__doc__.splitlines()[0])
    p.add_argument("config", metavar="CONFIG.toml",
                   help="method = 'dsmc'|'edmd', [grid] of lists, scalar options, store = 'DIR'")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler (e.g. tcp://host:8786): run the tasks on that cluster "
                        "(needs pip install 'hcs-tracer[distributed]')")
    p.add_argument("--workers", type=int, default=None, metavar="W",
                   help="local worker processes (default: all cores; not with --scheduler)")
    p.add_argument("--json", action="store_true", help="print the list of point summaries")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)
    return p


def _client(address):
    """A ``distributed.Client`` for ``--scheduler`` (UsageError if dask.distributed is missing)."""
    try:
        from distributed import Client
    except ImportError:
        raise UsageError("--scheduler needs dask.distributed: pip install "
                         "'hcs-tracer[distributed]'") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise UsageError(f"--scheduler {address}: cannot connect ({exc})") from None


def run(args) -> int:
    from analysis.json_values import json_text
    from .point_options import check_workers
    from .sweep import load_config, run_sweep

    check_workers(args.workers)
    if args.workers is not None and args.scheduler is not None:
        raise UsageError("--workers is for the local pool; with --scheduler the cluster's "
                         "workers run the tasks")
    sweep = load_config(args.config, quiet=args.quiet)
    client = _client(args.scheduler) if args.scheduler is not None else None
    command = " ".join(["hcs-tracer"] + sys.argv[1:])
    try:
        with warnings.catch_warnings():
            if sweep.method == "edmd" and (args.quiet or args.json):
                from edmd import ClusteringWarning

                warnings.simplefilter("ignore", ClusteringWarning)
            out = run_sweep(sweep, workers=args.workers, client=client, quiet=args.quiet,
                            command=command)
    finally:
        if client is not None:
            client.close()
    if args.json:
        print(json_text(out["summaries"]))
        return 0
    print(format_table(sweep, out))
    return 0


def format_table(sweep, out: dict) -> str:
    """One line per point: its grid values, c2/c1 and c3/c2 ± SE, MSD per collision ± SE, Omega."""
    from .sweep import csv_row

    lines = [f"sweep  {sweep.method}, {len(sweep.points)} points, {out['tasks']} tasks "
             f"({out['computed']} run now, {out['tasks'] - out['computed']} already in the store); "
             f"store {sweep.store}", ""]
    keys = sweep.grid_keys or ["alpha"]
    head = "  ".join(f"{k:>10}" for k in keys)
    lines.append(f"  {head}  {'c2/c1':>17}  {'c3/c2':>17}  {'MSD per collision':>17}  "
                 f"{'theory Omega':>12}")
    for point, s in zip(sweep.points, out["summaries"]):
        row = csv_row(sweep, point, s)
        values = "  ".join(f"{_cell(row.get(k, point.grid.get(k))):>10}" for k in keys)
        cols = [plus_minus(row[f"c{k + 1}/c{k}"], row[f"c{k + 1}/c{k}_se"]) for k in (1, 2)]
        cols.append(plus_minus(row["msd_per_collision"], row["msd_per_collision_se"]))
        omega = row["omega_theory"]
        lines.append(f"  {values}  {cols[0]:>17}  {cols[1]:>17}  {cols[2]:>17}  "
                     f"{'' if omega is None else format(omega, '.4f'):>12}")
    lines += ["", f"  summaries: {sweep.store / 'summary.json'}, {sweep.store / 'summary.csv'}"]
    return "\n".join(lines)


def _cell(v) -> str:
    return format(v, "g") if isinstance(v, float) else str(v)
