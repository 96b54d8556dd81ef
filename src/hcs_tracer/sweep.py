"""Many parameter points, replica by replica, resumable: what ``hcs-tracer sweep`` runs.

A sweep is a TOML file (:func:`load_config`): the simulator (``method``), a
``[grid]`` of lists whose Cartesian product are the points or a list of
``[[points]]`` tables (each point's own options, for points that are no
product, e.g. the rows of a table), scalars for every other option of
``hcs-tracer dsmc|edmd`` (same names with ``_``, same defaults, same checks;
a point's own value replaces the scalar) and the result ``store`` (a directory).

Each *task* is one replica of one point, run by the same picklable replica
task and with the same replica seed as ``hcs-tracer dsmc|edmd`` at that point
(:mod:`hcs_tracer.points`).  Each finished task writes one *record*: a run
file (:class:`hcs_tracer.store.RunFile`, readable by ``hcs-tracer inspect``)
holding that single replica, written under a temporary name and renamed, so a
killed sweep never leaves half a record.  Started again, a sweep skips every
task whose record exists and was made with the same parameters, seed and
package version, and refuses a record made otherwise (never reuses it
silently).  When all records of a point exist, its summary (the ``hcs-tracer
dsmc|edmd --json`` object, computed from the records as read back, so a
resumed sweep gives the same numbers as an uninterrupted one) goes into
``summary.json`` and ``summary.csv`` of the store.

Every record carries a checksum of its content (:func:`hcs_tracer.store.seal`):
a record that cannot be read back as written (truncated, damaged in place,
not a record) stops the sweep before it runs anything, with one line naming
the file; deleting it makes the sweep recompute that task alone.

Several processes may run one sweep on one store at once (on one machine or
on a shared file system), and no task is computed twice: a process claims a
task just before it starts it, by an exclusive ``flock`` on the task's claim
file (``.replica-0000.h5.claim`` beside the record), holds the claim until the
record is written, and skips a task another process holds (it waits for it at
the end and reads its record).  The kernel releases a dead process's claims,
so a task whose process was killed is taken over.

Store layout::

    STORE/<grid point>/replica-0000.h5   one record per (point, replica)
    STORE/summary.json                    [point summary, ...] of the complete points
    STORE/summary.csv                     one row per complete point
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import fcntl
import functools
import importlib
import itertools
import json
import os
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from analysis.json_values import attribute_text, json_text
from hcs_tracer import __version__

from .cli import UsageError, _Parser
from .outputs import check_directory, remove_stale_temporaries, written_atomically
from .pool import SKIP, replica_seeds, run_tasks, run_tasks_dask
from .store import FORMAT, DamagedFile, RunFile, seal, verify

__all__ = ["Sweep", "SweepPoint", "load_config", "run_sweep", "CSV_RATIOS"]

METHODS = ("dsmc", "edmd")
SWEEP_KEYS = ("method", "grid", "points", "store")
# Options of hcs-tracer dsmc|edmd that are not a property of a point: how one
# command runs and reports (set on the sweep's own command line or meaningless
# here), and EDMD's per-run files of replica 0 (a sweep keeps only records).
NOT_POINT_OPTIONS = ("help", "workers", "json", "quiet", "force", "output", "trajectory",
                     "frame_interval", "frame_clock", "collision_log", "log_tracers")
CSV_RATIOS = 4  # c2/c1 ... c5/c4, as hcs-tracer compare
RECORD_NAME = "replica-{:04d}.h5"
_DIMENSION_WORDS = {2: "hard disks (dimension 2)", 3: "hard spheres (dimension 3)"}
_RECORD = re.compile(r"replica-(\d{4,})\.h5")


@dataclass
class SweepPoint:
    """One point of the grid: its parameters, replica task and record directory."""

    name: str                 # directory of its records: the grid coordinates
    grid: dict                # the grid values of this point (config names)
    method: str
    params: object            # DSMCParameters | EDMDParameters
    tracer_collisions: int    # requested over all replicas, as --tracer-collisions
    replicas: int
    seed: int                 # the run seed of hcs-tracer dsmc|edmd --seed
    task: object              # picklable task(replica, seed, progress)
    units_per_replica: float  # progress-bar units of one replica (collisions of any kind, estimated)

    @functools.cached_property
    def seeds(self) -> list[int]:
        return replica_seeds(self.seed, self.replicas)

    def identity(self) -> dict:
        """What a record of this point must say to be reused (besides replica and its seed)."""
        return {"method": self.method, "package_version": __version__, "seed": self.seed,
                "replicas": self.replicas, "tracer_collisions_requested": self.tracer_collisions,
                # as a record holds them: the text RunFile writes, read back
                "parameters": json.loads(attribute_text(self.params.to_dict()))}


@dataclass
class Sweep:
    config: Path
    method: str
    store: Path
    grid_keys: list
    points: list = field(default_factory=list)

    def record_path(self, point: SweepPoint, replica: int) -> Path:
        return self.store / point.name / RECORD_NAME.format(replica)


# ------------------------------------------------------------------ config
def _point_parser(method: str):
    """The ``hcs-tracer <method>`` parser and command module: the options a point takes."""
    module = importlib.import_module(f"hcs_tracer.cmd_{method}")
    sub = _Parser(prog="hcs-tracer").add_subparsers(parser_class=_Parser)
    return module, module.add_parser(sub)


def _coerce(key: str, value, action):
    """A TOML value as the command's option would parse it; UsageError naming the key."""
    if isinstance(value, (list, dict)):
        raise UsageError(f"{key} must be a single value here (lists go in [grid]); got {value!r}")
    if action.nargs == 0:  # a flag (store_true)
        if not isinstance(value, bool):
            raise UsageError(f"{key} must be true or false; got {value!r}")
        return value
    if isinstance(value, bool):
        raise UsageError(f"{key} must be a number; got {value!r}")
    if action.type is int:
        if not isinstance(value, int):
            raise UsageError(f"{key} must be an integer; got {value!r}")
    elif action.type is float:
        if not isinstance(value, (int, float)):
            raise UsageError(f"{key} must be a number; got {value!r}")
        value = float(value)
    elif isinstance(value, float) and value.is_integer():  # a count such as 1e7 (parse_count)
        value = str(int(value))
    elif isinstance(value, (int, float)):
        value = str(value)
    elif not isinstance(value, str):
        raise UsageError(f"{key}: unsupported value {value!r}")
    if action.choices is not None and value not in action.choices:
        raise UsageError(f"{key} must be one of {', '.join(map(str, action.choices))}; got {value!r}")
    return value


def _grid_label(value) -> str:
    # repr keeps every digit of a float, so two grid values never share a directory
    return repr(value) if isinstance(value, float) else str(value)


def _option_names_to_keys(message: str, keys) -> str:
    """'--max-lag must be ...' -> 'max_lag must be ...': the config says max_lag."""
    def key(m):
        name = m.group(1).replace("-", "_")
        return name if name in keys else m.group(0)

    return re.sub(r"--([a-z][a-z0-9-]*)", key, message)


def load_config(path, *, quiet: bool = True) -> Sweep:
    """Parse and check a sweep file; every point is built (no simulation run).

    Raises UsageError (exit 2) with one line naming the offending key.  Unless ``quiet``, a
    grid of many points (~2 ms each) shows a progress bar while it is checked.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            cfg = tomllib.load(fh)
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{path}: not valid TOML: {exc}") from None
    method = cfg.get("method")
    if method not in METHODS:
        raise UsageError(f"{path}: method must be one of {', '.join(map(repr, METHODS))}; "
                         f"got {method!r}")
    module, parser = _point_parser(method)
    actions = {a.dest: a for a in parser._actions if a.dest not in NOT_POINT_OPTIONS}
    grid = cfg.get("grid", {})
    if not isinstance(grid, dict):
        raise UsageError(f"{path}: grid must be a table ([grid]) of lists")
    listed = _listed_points(path, cfg, grid)
    scalars = {k: v for k, v in cfg.items() if k not in SWEEP_KEYS}
    for key in list(scalars) + list(grid) + [k for _, p in listed for k in p]:
        if key not in actions:
            where = "grid." if key in grid else ("points." if key not in scalars else "")
            raise UsageError(f"{path}: unknown key {where}{key} for method {method!r} "
                             f"(known: {', '.join(sorted(actions))})")
        if key in grid and key in scalars:
            raise UsageError(f"{path}: {key} is given both as a scalar and in [grid]")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise UsageError(f"{path}: grid.{key} must be a non-empty list; got {values!r}")
        values[:] = [_coerce_or_raise(path, f"grid.{key}", v, actions[key]) for v in values]
        if len(set(map(_grid_label, values))) != len(values):
            raise UsageError(f"{path}: grid.{key} lists a value twice: {values!r}")
    for key, value in scalars.items():
        scalars[key] = _coerce_or_raise(path, key, value, actions[key])
    for i, (_, point) in enumerate(listed):
        for key in point:
            point[key] = _coerce_or_raise(path, f"points[{i}].{key}", point[key], actions[key])
    for key, action in actions.items():
        if action.required and key not in grid and key not in scalars and \
                not (listed and all(key in p for _, p in listed)):
            raise UsageError(f"{path}: {key} is required (in [grid], in every [[points]] "
                             "or as a scalar)")
    store = cfg.get("store", f"{path.stem}.sweep")
    if not isinstance(store, str) or not store:
        raise UsageError(f"{path}: store must be a directory name; got {store!r}")
    store = Path(store) if Path(store).is_absolute() else path.parent / store

    defaults = {dest: a.default for dest, a in actions.items()}
    defaults.update({k: None for k in NOT_POINT_OPTIONS if k != "help"})
    sweep = Sweep(config=path, method=method, store=store, grid_keys=list(grid))
    if listed:
        sweep.grid_keys = sorted({k for _, p in listed for k in p})
        named = [(name or _point_name(p), p) for name, p in listed]
        names = [n for n, _ in named]
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            raise UsageError(f"{path}: two [[points]] share the name {twice[0]!r} (give each "
                             "point other options or its own name)")
    else:
        named = [(_point_name(dict(zip(grid, combo))), dict(zip(grid, combo)))
                 for combo in itertools.product(*grid.values())]
    with _checking(len(named), quiet, f"checking {path.name}", " points") as bar:
        for name, point_grid in named:
            args = argparse.Namespace(**(defaults | scalars | point_grid))
            try:
                sweep.points.append(_build_point(method, module, args, name, point_grid))
            except ValueError as exc:
                at = f" (point {name})" if point_grid else ""
                raise UsageError(f"{path}{at}: {_option_names_to_keys(str(exc), actions)}") \
                    from None
            bar.update(1)
    return sweep


def _point_name(values: dict) -> str:
    """A point's record directory: its own option values, ``key=value`` joined by commas."""
    return ",".join(f"{k}={_grid_label(v)}" for k, v in values.items()) or "point"


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._=,+-]*")


def _listed_points(path, cfg, grid) -> list[tuple]:
    """The ``[[points]]`` tables of a sweep file, checked for shape, as (name or None, its
    options without the name); [] without."""
    listed = cfg.get("points")
    if listed is None:
        return []
    if grid:
        raise UsageError(f"{path}: give [grid] or [[points]], not both")
    if not isinstance(listed, list) or not listed or not all(isinstance(p, dict)
                                                             for p in listed):
        raise UsageError(f"{path}: points must be a non-empty list of tables ([[points]])")
    for i, p in enumerate(listed):
        name = p.get("name")
        if name is not None and not (isinstance(name, str) and _NAME.fullmatch(name)):
            raise UsageError(f"{path}: points[{i}].name must be a directory name (letters, "
                             f"digits, ._=,+-); got {name!r}")
    return [(p.get("name"), {k: v for k, v in p.items() if k != "name"}) for p in listed]


def _coerce_or_raise(path, key, value, action):
    try:
        return _coerce(key, value, action)
    except UsageError as exc:
        raise UsageError(f"{path}: {exc}") from None


def _build_point(method, module, args, name, grid) -> SweepPoint:
    """The point the command ``hcs-tracer <method>`` would run with these options."""
    from .budget import check_run_time
    from .points import dsmc_task, edmd_task

    if method == "dsmc":
        params, total, _ = module.build_parameters(args)
        task, units = dsmc_task(params, total, args.replicas)
    else:
        params, total = module.build_parameters(args)
        task, units = edmd_task(params, args.replicas)
    # one replica beyond the ceiling is refused here, naming the point
    check_run_time([(method, units / args.replicas, 1)], workers=1, quiet=True, what="a task",
                   resumable=True)
    return SweepPoint(name=name, grid=grid, method=method, params=params, tracer_collisions=total,
                      replicas=args.replicas, seed=args.seed, task=task,
                      units_per_replica=units / args.replicas)


# ------------------------------------------------------------------ records
def _unreadable(path, exc) -> DamagedFile:
    why = str(exc) if isinstance(exc, DamagedFile) else f"{path} is unreadable ({exc})"
    return DamagedFile(f"record {why}; delete it to recompute it")


def record_done(path: Path, point: SweepPoint, replica: int) -> bool:
    """True if the record exists, is intact and was made by this task; False if absent.

    A damaged record (unreadable, or content that no longer matches its checksum)
    raises :class:`DamagedFile`, and a record made with other parameters (among them the
    dimension: one that has none was made for spheres), seed or package version
    ValueError: reusing it would mix two different sweeps.
    """
    import h5py

    if not path.exists():
        return False
    want = point.identity()
    try:
        with h5py.File(path, "r") as f:
            a = f.attrs
            if a.get("format") != FORMAT:
                raise ValueError("not an hcs-tracer run file")
            if not verify(f, path):
                raise ValueError("it has no checksum")
            got = {"method": a.get("method"), "package_version": a.get("package_version"),
                   "seed": int(a.get("seed", -1)), "replicas": int(a.get("replicas", -1)),
                   "tracer_collisions_requested": int(a.get("tracer_collisions_requested", -1)),
                   "parameters": json.loads(a.get("parameters", "null"))}
            group = f.get(f"replicas/{replica:06d}")
            got["replica_seed"] = None if group is None else int(group.attrs["seed"])
    except Exception as exc:  # whatever a damaged file makes h5py raise: one line, the file
        raise _unreadable(path, exc) from None
    want["replica_seed"] = point.seeds[replica]
    if isinstance(got["parameters"], dict) and "dimension" in want["parameters"]:
        # a record written before the key existed holds hard spheres
        got["parameters"].setdefault("dimension", 3)
        d_got, d_want = got["parameters"]["dimension"], want["parameters"]["dimension"]
        if d_got != d_want:
            raise ValueError(f"record {path} was made for {_DIMENSION_WORDS.get(d_got, d_got)}, "
                             f"this sweep asks for {_DIMENSION_WORDS.get(d_want, d_want)}: use "
                             "another store, or delete the record to recompute it")
    differ = [k for k in want if got[k] != want[k]]
    if "parameters" in differ:
        keys = sorted(k for k in set(want["parameters"]) | set(got["parameters"] or {})
                      if (got["parameters"] or {}).get(k) != want["parameters"].get(k))
        differ[differ.index("parameters")] = "parameters (" + ", ".join(keys) + ")"
    if differ:
        raise ValueError(f"record {path} was made with other {', '.join(differ)} than this sweep "
                         f"asks for: use another store, or delete the record to recompute it")
    return True


def write_record(path: Path, point: SweepPoint, replica: int, result, command: str) -> None:
    """One finished task as a record, atomically (temporary file, sealed, then renamed)."""
    from .points import run_units, write_replica

    units = run_units(point.method, point.params)
    path.parent.mkdir(parents=True, exist_ok=True)
    with written_atomically(path) as tmp:
        with RunFile(tmp, method=point.method, parameters=point.params.to_dict(), seed=point.seed,
                     units=units, command=command) as f:
            f.h5.attrs["replicas"] = point.replicas
            f.h5.attrs["tracer_collisions_requested"] = point.tracer_collisions
            write_replica(f, replica, point.seeds[replica], result)
        seal(tmp)


class TaskClaims:
    """The claim hook of :func:`hcs_tracer.pool.run_tasks` for a sweep's jobs: an exclusive
    ``flock`` on the task's claim file, held until its record is written (the kernel drops it
    when the process dies).  ``finished_elsewhere(j)`` is called for a job another process has
    completed meanwhile."""

    def __init__(self, sweep, jobs, finished_elsewhere):
        self._sweep = sweep
        self._jobs = jobs
        self._finished_elsewhere = finished_elsewhere

    @staticmethod
    def claim_path(record: Path) -> Path:
        return record.with_name(f".{record.name}.claim")

    def __call__(self, j):
        point, replica = self._jobs[j]
        record = self._sweep.record_path(point, replica)
        claim = self.claim_path(record)
        record.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(claim, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                return None
            try:  # the claim file must still be the one at its name (a releaser unlinks it)
                same = os.path.samestat(os.fstat(fd), os.stat(claim))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        if record_done(record, point, replica):
            self._release(claim, fd)
            self._finished_elsewhere(j)
            return SKIP
        remove_stale_temporaries(record)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return functools.partial(self._release, claim, fd)

    @staticmethod
    def _release(claim: Path, fd: int) -> None:
        with contextlib.suppress(FileNotFoundError):
            claim.unlink()  # while still held: no one else holds this file now
        os.close(fd)


def point_summary(sweep: Sweep, point: SweepPoint) -> dict:
    """The ``hcs-tracer dsmc|edmd --json`` object of a point, from its records."""
    import h5py

    from . import points

    results = []
    for i in range(point.replicas):
        path = sweep.record_path(point, i)
        try:
            with h5py.File(path, "r") as f:
                verify(f, path)
                results.append(points.read_replica(f[f"replicas/{i:06d}"]))
        except Exception as exc:  # as in record_done
            raise _unreadable(path, exc) from None
    # the replicas ran at different times (maybe on different machines): their summed run
    # time stands for the wall time of the point
    return points.summarise_point(point.method, point.params, results, point.seed,
                                  point.tracer_collisions)


def _summary_key(method, seed, parameters) -> tuple:
    """A point as summary.json and its records both name it (parameters as strict JSON)."""
    from analysis.json_values import jsonable

    return (method, seed, json.dumps(jsonable(parameters), sort_keys=True))


def describe_store(path) -> dict:
    """What a sweep store holds, from its files alone (``hcs-tracer inspect STORE/``).

    A point is a directory with at least one record (a point no task has finished for
    leaves no trace: the store does not list the sweep's grid).  Per point: ``replicas``
    (R, from the records), ``done`` and ``missing`` replica indices, ``unreadable`` records
    (with why); ``complete`` once all R are there.  ``summary``: whether ``summary.json`` exists,
    which complete points it lacks, which points it lists that are not complete, and
    ``up_to_date`` (it lists exactly the complete points and is newer than their records).
    A directory with neither records nor ``summary.json`` raises ValueError.
    """
    import h5py

    root = Path(path)
    if not root.is_dir():
        raise ValueError(f"{root} is not a directory")
    points, temporary = [], []
    for sub in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        records = {int(m.group(1)): sub / m.group(0) for m in
                   (_RECORD.fullmatch(f.name) for f in sub.iterdir()) if m}
        temporary += [str(f) for f in sub.iterdir() if f.name.startswith(".")
                      and f.name.endswith(".tmp")]
        if not records:
            continue
        point = {"name": sub.name, "replicas": None, "method": None, "seed": None,
                 "parameters": None, "done": [], "unreadable": {}}
        newest = 0.0
        for index, rec in sorted(records.items()):
            try:
                with h5py.File(rec, "r") as f:
                    a = f.attrs
                    if a.get("format") != FORMAT:
                        raise ValueError("not an hcs-tracer run file")
                    verify(f, rec)  # damaged in place: not done
                    point["replicas"] = point["replicas"] or int(a["replicas"])
                    point["method"] = point["method"] or str(a["method"])
                    point["seed"] = int(a["seed"]) if point["seed"] is None else point["seed"]
                    if point["parameters"] is None:
                        point["parameters"] = json.loads(a["parameters"])
                    if f"replicas/{index:06d}" not in f:
                        raise ValueError(f"holds no replica {index}")
            except Exception as exc:  # whatever a damaged file makes h5py raise
                point["unreadable"][rec.name] = str(exc).splitlines()[0] if str(exc) else \
                    type(exc).__name__
                continue
            point["done"].append(index)
            newest = max(newest, rec.stat().st_mtime)
        r = point["replicas"]
        point["missing"] = sorted(set(range(r)) - set(point["done"])) if r else None
        point["complete"] = bool(r) and not point["missing"]
        point["newest_record"] = newest
        points.append(point)
    summary_path = root / "summary.json"
    if not points and not summary_path.exists():
        raise ValueError(f"{root} is a directory but not a sweep store (no "
                         f"<point>/{RECORD_NAME.format(0)} records and no summary.json)")
    summary = {"exists": summary_path.exists(), "csv_exists": (root / "summary.csv").exists(),
               "points": 0, "not_summarised": [], "not_complete": [], "up_to_date": False}
    if summary["exists"]:
        try:
            listed = json.loads(summary_path.read_text())
            keys = {_summary_key(s["method"], s["seed"], s["parameters"]) for s in listed}
        except (OSError, ValueError, TypeError, KeyError) as exc:
            raise ValueError(f"{summary_path} is not a sweep summary ({exc}); delete it and run "
                             "the sweep again to rewrite it") from None
        mtime = summary_path.stat().st_mtime
        known = set()
        for p in points:
            key = _summary_key(p["method"], p["seed"], p["parameters"])
            known.add(key)
            p["summarised"] = key in keys
            if p["complete"] and not p["summarised"]:
                summary["not_summarised"].append(p["name"])
            if p["summarised"] and not p["complete"]:
                summary["not_complete"].append(p["name"])
        summary["points"] = len(keys)
        summary["unknown_points"] = len(keys - known)
        summary["older_than_records"] = [p["name"] for p in points
                                         if p["complete"] and p["newest_record"] > mtime]
        summary["up_to_date"] = not (summary["not_summarised"] or summary["not_complete"]
                                     or summary["unknown_points"]
                                     or summary["older_than_records"])
    for p in points:
        p.setdefault("summarised", False)
        del p["newest_record"]
    return {"kind": "sweep store", "path": str(root), "points": points,
            "records": sum(len(p["done"]) for p in points),
            "records_missing": sum(len(p["missing"] or []) for p in points),
            "unreadable": sum(len(p["unreadable"]) for p in points),
            "temporary_files": temporary, "summary": summary}


# ------------------------------------------------------------------ summaries
def csv_row(sweep: Sweep, point: SweepPoint, s: dict) -> dict:
    """One summary.csv row: the point, c_{k+1}/c_k and the MSD per collision ± SE, theory Omega,
    the dimension."""
    row = {"method": s["method"], "alpha": s["alpha"], "alpha0": s["alpha0"],
           "mass_ratio": s["mass_ratio"], "size_ratio": s["size_ratio"]}
    row.update({k: v for k, v in point.grid.items() if k not in row})
    row.update({"seed": s["seed"], "replicas": s["replicas"],
                "tracer_collisions": s["tracer_collisions"]})
    for k in range(1, CSV_RATIOS + 1):
        inside = k - 1 < len(s["ratios"])
        row[f"c{k + 1}/c{k}"] = s["ratios"][k - 1] if inside else None
        row[f"c{k + 1}/c{k}_se"] = s["ratios_se"][k - 1] if inside else None
    row["msd_per_collision"] = s["msd_per_collision"]
    row["msd_per_collision_se"] = s["msd_per_collision_se"]
    row["omega_theory"] = s["theory"].get("perseverance")
    row["msd_per_collision_theory"] = s["theory"].get("msd_per_collision")
    row["dimension"] = s["dimension"]   # last, unless it is a grid key
    return row


def write_summaries(sweep: Sweep, summaries: dict) -> None:
    """summary.json and summary.csv of the complete points (grid order), each written atomically."""
    done = [p for p in sweep.points if p.name in summaries]
    sweep.store.mkdir(parents=True, exist_ok=True)
    text = json_text([summaries[p.name] for p in done], indent=1)
    with written_atomically(sweep.store / "summary.json") as tmp:
        tmp.write_text(text + "\n")
    rows = [csv_row(sweep, p, summaries[p.name]) for p in done]
    with written_atomically(sweep.store / "summary.csv") as tmp:
        with open(tmp, "w", newline="") as fh:
            if rows:
                # listed points may set different options: one column per option of any point
                w = csv.DictWriter(fh, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
                w.writeheader()
                w.writerows(rows)


def _checking(total: int, quiet: bool, desc: str, unit: str):
    """A progress bar for checking many points or records (each takes a few ms)."""
    from tqdm.auto import tqdm

    tqdm.monitor_interval = 0  # no monitor thread (see hcs_tracer.pool._progress_bar)
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr,
                disable=quiet or total < 200, leave=False, mininterval=0.5)


# ------------------------------------------------------------------ run
def run_sweep(sweep: Sweep, *, workers=None, client=None, quiet=False, command="") -> dict:
    """Run every task without a matching record; returns counts and the point summaries.

    ``client``: a ``distributed.Client`` (tasks on the cluster, records written
    here); otherwise a local process pool of ``workers``.  A point's summary is
    written as soon as its last record is, so an interrupted sweep loses
    nothing that finished.  Other processes may run the same sweep on the same
    store at once (see the module docstring): ``computed`` counts the tasks run here.
    """
    from .budget import check_memory, check_run_time
    from .points import UNIT, compile_kernels

    check_directory("store", sweep.store, create=True)
    for name in ("summary.json", "summary.csv"):
        remove_stale_temporaries(sweep.store / name)
    # check every existing record before running anything: a foreign or damaged record is an
    # error now
    jobs, owners, missing = [], [], {}
    with _checking(sum(p.replicas for p in sweep.points), quiet, "checking the store",
                   " records") as bar:
        for point in sweep.points:
            for i, seed in enumerate(point.seeds):
                if not record_done(sweep.record_path(point, i), point, i):
                    jobs.append((point.task, i, seed))
                    owners.append(point)
                    missing[point.name] = missing.get(point.name, 0) + 1
                bar.update(1)
    summaries = {}
    for point in sweep.points:
        if point.name not in missing:
            summaries[point.name] = point_summary(sweep, point)
    write_summaries(sweep, summaries)
    computed = [0]

    def one_less(point):
        missing[point.name] -= 1
        if missing[point.name] == 0:
            summaries[point.name] = point_summary(sweep, point)
            write_summaries(sweep, summaries)

    def on_result(j, result):
        point, replica = owners[j], jobs[j][1]
        write_record(sweep.record_path(point, replica), point, replica, result, command)
        computed[0] += 1
        one_less(point)

    claims = TaskClaims(sweep, [(owners[j], job[1]) for j, job in enumerate(jobs)],
                        lambda j: one_less(owners[j]))
    desc = f"sweep {sweep.method}"
    if jobs:
        threads = None if client is None else sum(client.nthreads().values())
        if client is None:  # the points' replicas share the local workers
            check_memory([(p.method, p.params, len(jobs)) for p in {id(p): p for p in owners}
                          .values()], workers=workers)
        check_run_time([(p.method, p.units_per_replica, 1) for p in owners],
                       workers=threads or workers, quiet=quiet, resumable=True,
                       what=f"hcs-tracer sweep {sweep.config}")
    if client is not None:
        run_tasks_dask(client, jobs, desc=desc, quiet=quiet, on_result=on_result, claim=claims)
    elif jobs:
        which = {}
        if sweep.method == "edmd":
            which["tracer_models"] = tuple(sorted({p.params.tracer_model for p in owners}))
        compile_kernels(sweep.method, quiet=quiet, **which)
        run_tasks(jobs, workers=workers, desc=desc, quiet=quiet, on_result=on_result,
                  units=[p.units_per_replica for p in owners], claim=claims, unit=UNIT)
    return {"tasks": sum(p.replicas for p in sweep.points), "computed": computed[0],
            "summaries": [summaries[p.name] for p in sweep.points]}
