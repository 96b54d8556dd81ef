"""``hcs-tracer inspect PATH``: what a file or a sweep store holds.

PATH is a run file (``hcs-tracer dsmc|edmd --output``, or a sweep record), an
H5MD trajectory (``hcs-tracer edmd --trajectory``), a collision log
(``--collision-log``) or a sweep store directory.  Human summary by default;
``--json`` prints everything as one JSON object; ``--plot FILE.png`` draws the
picture of a trajectory (:func:`edmd.inspection.plot_run`).  Anything else, or
a file that only looks like one of these, exits with status 2 and one line.
"""

from __future__ import annotations

import math
import os

from .cli import UsageError
from .point_options import FORCE_HELP

HELP = ("what a file holds: run file, H5MD trajectory (--plot: its picture), collision log, "
        "or sweep store")

# Results shown in the human summary of a run file, in this order, when the run has them.
_SCALARS = ("msd_per_collision", "mean_free_path", "mean_square_free_path", "kappa",
            "mean_persistence_ratio", "velocity_ratio", "mean_velocity_ratio",
            "temperature_ratio", "a2", "collision_frequency_ratio")


def add_parser(subparsers):
    p = subparsers.add_parser("inspect", help=HELP, description=__doc__.splitlines()[0])
    p.add_argument("path", metavar="PATH",
                   help="run file (--output), trajectory (--trajectory), collision log "
                        "(--collision-log) or sweep store directory")
    p.add_argument("--json", action="store_true", help="everything as one JSON object")
    p.add_argument("--plot", metavar="FILE.png",
                   help="trajectories only: one figure of the run (tracer paths with their "
                        "collisions, speed distributions, temperature against Haff's law, MSD)")
    p.add_argument("--tracers", type=int, default=4, metavar="K",
                   help="tracer paths drawn by --plot (default 4)")
    p.add_argument("--collision-log", metavar="LOG.h5",
                   help="with --plot: mark the logged collisions (default: the frames at which a "
                        "tracer's velocity direction changed)")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.set_defaults(run=run)
    return p


def examine(path) -> dict:
    """What ``path`` is and holds (the ``--json`` object); ValueError in one line otherwise."""
    from analysis.files import open_hdf5
    from edmd import io

    from .store import FORMAT, read_run

    path = os.fspath(path)
    if os.path.isdir(path):
        from .sweep import describe_store

        return describe_store(path)
    with open_hdf5(path, "an hcs-tracer run file, trajectory or collision log") as f:
        fmt = f.attrs.get("format")
        fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
        trajectory = io.is_trajectory(f)
    if fmt == FORMAT:
        info = read_run(path)
        info["kind"] = "run file"
        return info
    if fmt == "hcs-tracer-collision-log":
        return io.read_collision_log_metadata(path)
    if trajectory:
        return io.describe(path)
    raise ValueError(f"{path} is an HDF5 file but not an hcs-tracer run file, trajectory or "
                     "collision log (no format attribute, no /h5md group)")


def run(args) -> int:
    from analysis.json_values import json_text

    if args.tracers < 1:
        raise UsageError(f"--tracers must be >= 1; got {args.tracers}")
    if args.plot is not None:
        from .cmd_compare import check_plot_path
        from .outputs import check_outputs

        fmt = check_plot_path(args.plot)
        if os.path.abspath(args.plot) == os.path.abspath(args.path):
            raise UsageError(f"--plot {args.plot} is the file to inspect: name another file")
        check_outputs({"--plot": args.plot}, force=args.force)
    elif args.collision_log is not None:
        raise UsageError("--collision-log marks collisions in the picture: use it with --plot")
    try:
        info = examine(args.path)
        if args.plot is not None:
            if info["kind"] != "trajectory":
                raise UsageError(f"--plot draws an H5MD trajectory (hcs-tracer edmd "
                                 f"--trajectory); {args.path} is a {info['kind']}")
            if args.collision_log is not None:
                from edmd.io import read_collision_log_metadata

                read_collision_log_metadata(args.collision_log)  # one line if it is not one
            from edmd.inspection import plot_run

            from .outputs import written_atomically

            figure = plot_run(args.path, tracers=args.tracers, collision_log=args.collision_log)
            with written_atomically(args.plot) as tmp:  # whole or not at all
                figure.savefig(tmp, dpi=90, format=fmt,
                               **({"pil_kwargs": {"optimize": True}} if fmt == "png" else {}))
            info["picture"] = args.plot
    except (KeyError, OSError, RuntimeError, TypeError, IndexError) as exc:
        # a reader met something no check foresaw: still one line, naming the file
        raise UsageError(f"{args.path}: unreadable ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''}); the file is damaged "
                         "or was not written by hcs-tracer") from None
    if args.json:
        print(json_text(info))
        return 0
    text = {"run file": format_run, "trajectory": format_trajectory,
            "collision log": format_collision_log, "sweep store": format_store}[info["kind"]]
    print(text(info, args.path))
    if args.plot is not None:
        print(f"  picture         {args.plot}")
    return 0


def _num(v, e=None):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "undefined"
    if isinstance(v, (int,)) and not isinstance(v, bool):
        return f"{v}"
    s = f"{v:.6g}" if isinstance(v, float) else str(v)
    if e is not None and isinstance(e, float) and math.isfinite(e):
        s += f" ± {e:.2g}"
    return s


def _provenance(info: dict) -> list:
    lines = [f"  package version {info.get('package_version')}",
             f"  created         {info.get('created')}",
             f"  command         {info.get('command')}",
             "  parameters"]
    for k, v in (info.get("parameters") or {}).items():
        lines.append(f"    {k:<22} {v}")
    lines.append("  units")
    for k, v in (info.get("units") or {}).items():
        lines.append(f"    {k:<22} {v}")
    return lines


def format_run(info: dict, path: str = "") -> str:
    lines = [f"{path}: hcs-tracer run file (format {info.get('format_version')})",
             f"  method          {info.get('method')}",
             f"  seed            {info.get('seed')}"] + _provenance(info)
    reps = info.get("replicas") or []
    lines.append(f"  replicas        {len(reps)} stored"
                 + (f" (seeds {reps[0]['seed']} ...)" if reps else ""))
    s = info.get("summary")
    data = info.get("summary_results") or {}
    if not s:
        if "point_replicas" in info and len(reps) == 1:  # a sweep record: one task, one replica
            rep = reps[0]
            lines.append(f"  sweep record    replica {rep['index']} of the point's "
                         f"{info['point_replicas']}; the point's summary is in the store's "
                         "summary.json")
            ratios = rep.get("results", {}).get("ratios", {}).get("values", [])
            for k in range(min(5, len(ratios))):
                lines.append(f"    c{k + 2}/c{k + 1}                  {_num(ratios[k])}"
                             "  (this replica)")
        else:
            asked = info.get("replicas_requested")
            of = f" after {len(reps)} of {asked} replicas" if asked else " before it finished"
            lines.append(f"  summary         none (run interrupted{of})")
        for rep in reps[:1]:
            if rep.get("results"):
                lines += _datasets(rep["results"], f"/replicas/{rep['index']:06d}/results")
        return "\n".join(lines)
    lines.append(f"  results ({s.get('replicas')} replicas, {s.get('tracer_collisions')} counted "
                 "tracer collisions; ± one standard error)")
    if "ratios" in data:  # the labelled datasets of /summary
        ratios, ses = data["ratios"]["values"], data.get("ratios_se", {}).get("values", [])
    else:  # a file written before the summary had datasets
        ratios, ses = s.get("ratios") or [], s.get("ratios_se") or []
    for k in range(min(5, len(ratios))):
        se = ses[k] if k < len(ses) else None
        lines.append(f"    c{k + 2}/c{k + 1}                  {_num(ratios[k], se)}")
    for key in _SCALARS:
        if key in s:
            lines.append(f"    {key:<22} {_num(s[key], s.get(key + '_se'))}")
    th = s.get("theory") or {}
    if "perseverance" in th:
        lines.append(f"    theory Omega           {_num(th['perseverance'])}")
    if "wall_seconds" in s:
        lines.append(f"    wall seconds           {_num(s['wall_seconds'])}")
    if data:
        lines += _datasets(data, "/summary")
    return "\n".join(lines)


def _datasets(data: dict, where: str) -> list:
    lines = [f"  datasets in {where} (name, length, meaning [units; none: a pure number])"]
    for name, d in data.items():
        n = len(d["values"]) if isinstance(d["values"], list) else 1
        unit = "" if d["units"] == "1" else f" [{d['units']}]"
        lines.append(f"    {name:<18} {n:>5}  {d['long_name']}{unit}")
    return lines


def _span(pair) -> str:
    return "none" if not pair else f"{pair[0]:.6g} … {pair[1]:.6g}"


def _status_line(info: dict, held: str) -> str:
    status = info.get("status")
    if info.get("complete"):
        return "  status          complete (the writer closed it at the end of the run)"
    if status == "writing":
        return (f"  status          CUT SHORT: the writer never closed it (killed, or still "
                f"running); {held} readable")
    return f"  status          {status}; {held} readable"


def format_trajectory(info: dict, path: str = "") -> str:
    creator = info.get("creator") or {}
    version = ".".join(map(str, info.get("h5md_version") or [])) or "?"
    lines = [f"{path}: H5MD {version} trajectory written by {creator.get('name', '?')} "
             f"{creator.get('version', '')}".rstrip(),
             _status_line(info, f"{info['frames']} whole frames")]
    if info.get("frames_partial"):
        lines.append("                  (one more frame was being written; it is left out)")
    lines += [f"  frames          {info['frames']}",
              f"  MD time         {_span(info.get('md_time'))}",
              f"  HCS time        {_span(info.get('physical_time'))}"]
    groups = ", ".join(
        f"{g['name']} {g['count']} (mass {'/'.join(f'{m:g}' for m in g['masses'])}, "
        f"radius {'/'.join(f'{r:g}' for r in g['radii'])})" for g in info["species"])
    lines.append(f"  particles       {info['particles']}: {groups}")
    box = info["box"]
    edge = f"{box[0]:.6g}" if len(set(box)) == 1 else " x ".join(f"{b:.6g}" for b in box)
    lc = info.get("critical_length")
    lines.append(f"  box             L = {edge} sigma"
                 + (f" = {info['box_over_critical_length']:.3g} L_c (L_c = {lc:.4g} sigma, "
                    "shear instability)" if lc else ""))
    lines.append(f"  seed            {info.get('seed')} (this replica's)")
    return "\n".join(lines + _provenance(info))


def format_collision_log(info: dict, path: str = "") -> str:
    tracers = info.get("tracers")
    logged = "all" if tracers is None else f"{len(tracers)} ({', '.join(map(str, tracers[:8]))}" \
        f"{' ...' if len(tracers) > 8 else ''})"
    lines = [f"{path}: hcs-tracer collision log (tracer-gas collisions of replica 0)",
             _status_line(info, f"{info['n_rows']} rows"),
             f"  rows            {info['n_rows']}",
             f"  tracers logged  {logged}",
             f"  MD time         {_span(info.get('md_time'))}",
             f"  HCS time        {_span(info.get('physical_time'))}",
             f"  seed            {info.get('seed')} (this replica's)"]
    return "\n".join(lines + _provenance(info))


def format_store(info: dict, path: str = "") -> str:
    pts = info["points"]
    methods = sorted({p["method"] for p in pts if p["method"]})
    lines = [f"{path}: sweep store ({', '.join(methods) or 'no readable records'}), "
             f"{len(pts)} point(s) with records; {info['records']} replica records, "
             f"{info['records_missing']} missing"
             + (f", {info['unreadable']} unreadable" if info["unreadable"] else "")]
    width = max([len("point")] + [len(p["name"]) for p in pts])
    lines.append(f"  {'point':<{width}}  replicas  done  missing         in summary")
    for p in pts:
        missing = p["missing"]
        miss = "?" if missing is None else (", ".join(map(str, missing[:6]))
                                             + (" ..." if len(missing) > 6 else "") or "-")
        lines.append(f"  {p['name']:<{width}}  {_num(p['replicas']):>8}  {len(p['done']):>4}  "
                     f"{miss:<14}  {'yes' if p['summarised'] else 'no'}")
        for name, why in p["unreadable"].items():
            lines.append(f"    unreadable {name}: {why}")
    s = info["summary"]
    complete = sum(p["complete"] for p in pts)
    if not s["exists"]:
        lines.append(f"  summary.json    none yet ({complete} complete point(s))")
    elif s["up_to_date"]:
        lines.append(f"  summary.json    up to date: the {s['points']} complete point(s)")
    else:
        why = []
        if s["not_summarised"]:
            why.append(f"lacks complete point(s) {', '.join(s['not_summarised'])}")
        if s["not_complete"]:
            why.append(f"lists point(s) now incomplete: {', '.join(s['not_complete'])}")
        if s.get("unknown_points"):
            why.append(f"lists {s['unknown_points']} point(s) with no records here")
        if s.get("older_than_records"):
            why.append(f"is older than the records of {', '.join(s['older_than_records'])}")
        lines.append(f"  summary.json    OUT OF DATE: {'; '.join(why)} (run the sweep again: it "
                     "recomputes nothing that is stored and rewrites the summaries)")
    if info["temporary_files"]:
        lines.append(f"  {len(info['temporary_files'])} temporary file(s): a sweep is running, or "
                     "one was killed while writing a record")
    return "\n".join(lines)
