"""Run-result files (HDF5): a file alone says what produced it, and whether it is intact.

Layout of a run file written by ``hcs-tracer dsmc|edmd --output run.h5``::

    /                    attrs: format="hcs-tracer-run", format_version, method,
                                package_version, created, seed, command,
                                parameters (JSON), units (JSON), status
                                ("complete" or "interrupted"), replicas_requested,
                                content_sha256
    /summary             attrs: summary (JSON: the --json object of the run)
                         datasets: the results below, pooled over the replicas,
                         with jackknife standard errors (``*_se``)
    /replicas/000000     one group per finished replica: the analysis
                         accumulator's own save() under ``analysis``, attrs:
                         seed, scalars (JSON); ``results``: the results below
                         of this replica alone (no ``*_se``)

The results, one labelled dataset each (attributes ``long_name`` and
``units``; ``c``, ``msd_window`` and ``msd_series`` have ``lag`` and
``msd_grid`` attached as HDF5 dimension scales)::

    lag (K,)                 k = 1 .. K
    c (K,)                   c_k = 2 <r_1 . r_k> / <r^2>
    ratios (K-1,)            c_{k+1} / c_k
    msd_grid (G,)            N, collisions per window
    msd_window (G,)          <R_N^2> / (N <r^2>) measured on windows of N collisions
    msd_series (G,)          the same from the c_k (finite-N sum)
    free_path_edges (B,)     free path histogram bin edges (run length unit)
    free_path_counts (B+1,)  counts: [0] below edges[0], [i] in [edges[i-1], edges[i]),
                             [B] from edges[B-1] on
    free_time_edges (B,), free_time_counts (B+1,)   the same for free times (run time unit)

The file is written under a temporary name (:mod:`hcs_tracer.outputs`) and
gets its name when the run ends: with the summary and ``status="complete"``,
or, if the run is interrupted or fails after some replicas finished, with
those replicas, no summary and ``status="interrupted"``; a run stopped before
its first replica finished leaves no file.  ``content_sha256`` is a SHA-256
digest of every attribute and dataset (:func:`content_digest`), written last
(:func:`seal`): a file damaged later, even in place at the same size, is
recognised (:func:`verify`) instead of giving wrong numbers.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import os
import sys

import h5py
import numpy as np

from analysis.json_values import attribute_text
from hcs_tracer import __version__

from .outputs import temporary_path

FORMAT = "hcs-tracer-run"
FORMAT_VERSION = 1
DIGEST = "content_sha256"

__all__ = ["RunFile", "read_run", "replica_store", "content_digest", "seal", "verify",
           "DamagedFile"]


class DamagedFile(ValueError):
    """A run file or sweep record that cannot be read back as written."""


class RunFile:
    """Writer for one run file; use as a context manager."""

    def __init__(self, path, *, method: str, parameters: dict, seed: int, units: dict,
                 command: str | None = None):
        self.path = str(path)
        self._units = dict(units)
        self._f = h5py.File(self.path, "w")
        a = self._f.attrs
        a["format"] = FORMAT
        a["format_version"] = FORMAT_VERSION
        a["method"] = method
        a["package_version"] = __version__
        a["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        a["seed"] = int(seed)
        a["command"] = command if command is not None else " ".join(sys.argv)
        a["parameters"] = attribute_text(parameters)
        a["units"] = attribute_text(units)
        self._f.create_group("replicas")
        self._f.flush()

    def add_replica(self, index: int, *, seed: int, accumulator=None, scalars: dict | None = None):
        g = self._f["replicas"].create_group(f"{index:06d}")
        g.attrs["seed"] = int(seed)
        g.attrs["scalars"] = attribute_text(scalars or {})
        if accumulator is not None:
            accumulator.save(g.create_group("analysis"))
            r = accumulator.to_dict()
            write_results(g.create_group("results"), r, self._units,
                          (r["free_path_bins"], r["free_path_hist"]),
                          (r["free_time_bins"], r["free_time_hist"]))
        self._f.flush()
        return g

    def set_summary(self, summary: dict):
        """The run's summary: its JSON text, and its results as datasets with the histograms
        summed over the replicas stored in this file."""
        g = self._f.require_group("summary")
        g.attrs["summary"] = attribute_text(summary)
        if "c" in summary:
            write_results(g, summary, self._units, *self._pooled_histograms())
        self._f.flush()

    def _pooled_histograms(self):
        hists = {}
        for name in sorted(self._f["replicas"]):
            a = self._f["replicas"][name].get("analysis")
            if a is None:
                continue
            for key, edges, counts in (("path", "path_edges", "path_hist"),
                                       ("time", "time_edges", "time_hist")):
                e, n = a[edges][()], a[counts][()]
                if key in hists:
                    n = n + hists[key][1]
                hists[key] = (e, n)
        return hists.get("path"), hists.get("time")

    @property
    def h5(self) -> h5py.File:
        return self._f

    def close(self):
        if self._f.id.valid:
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _digest_value(h, value) -> None:
    if isinstance(value, (bytes, str)):
        data = value.encode() if isinstance(value, str) else value
        kind = b"s"
    else:
        a = np.asarray(value)
        if a.dtype.kind in "OSU" or a.dtype.hasobject:  # strings, references (dimension scales)
            data, kind = repr(a.tolist()).encode(), b"o"
        else:
            data = a.dtype.str.encode() + repr(a.shape).encode() + np.ascontiguousarray(a).tobytes()
            kind = b"a"
    h.update(kind + len(data).to_bytes(8, "little") + data)


def content_digest(f: h5py.File) -> str:
    """SHA-256 of every attribute and dataset of an open HDF5 file, in name order (the root's
    ``content_sha256`` left out)."""
    h = hashlib.sha256()
    names = [""]
    f.visit(names.append)
    for name in sorted(names):
        obj = f[name] if name else f
        _digest_value(h, "/" + name)
        if isinstance(obj, h5py.Dataset):
            _digest_value(h, obj[()])
        for key in sorted(obj.attrs):
            if name == "" and key == DIGEST:
                continue
            _digest_value(h, key)
            _digest_value(h, obj.attrs[key])
    return h.hexdigest()


def seal(path) -> None:
    """Write the content digest of a finished file (the last thing written to it)."""
    with h5py.File(path, "r+") as f:
        f.attrs[DIGEST] = content_digest(f)


def verify(f: h5py.File, path) -> bool:
    """True if the open file ``f`` matches its digest, False if it has none (written by an
    older hcs-tracer); raises :class:`DamagedFile` naming ``path`` if it does not match."""
    want = f.attrs.get(DIGEST)
    if want is None:
        return False
    if isinstance(want, bytes):
        want = want.decode()
    if content_digest(f) != want:
        raise DamagedFile(f"{path} is damaged: its content no longer matches the checksum "
                          "written with it")
    return True


# name: (long_name, unit: a key of the run's units or "1" for pure numbers)
RESULTS = {
    "lag": ("k, lag in collisions", "1"),
    "c": ("c_k = 2 <r_1 . r_k> / <r^2>, the collisional series", "1"),
    "ratios": ("c_{k+1} / c_k for k = 1 .. K-1", "1"),
    "msd_grid": ("N, collisions per window", "1"),
    "msd_window": ("<R_N^2> / (N <r^2>), MSD per collision on windows of N collisions", "1"),
    "msd_series": ("MSD per collision at N from the c_k (finite-N sum)", "1"),
    "free_path_edges": ("free path histogram bin edges", "length"),
    "free_path_counts": ("free paths per bin: [0] below edges[0], [i] in [edges[i-1], "
                         "edges[i]), [B] from edges[B-1] on", "1"),
    "free_time_edges": ("free time histogram bin edges", "time"),
    "free_time_counts": ("free times per bin: [0] below edges[0], [i] in [edges[i-1], "
                         "edges[i]), [B] from edges[B-1] on", "1"),
}
_ESTIMATES = ("c", "ratios", "msd_window", "msd_series")


def _floats(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=np.float64)


def write_results(group: h5py.Group, results: dict, units: dict, path_hist=None,
                  time_hist=None) -> None:
    """The arrays of ``results`` (a summary or an accumulator's ``to_dict()``: ``c``,
    ``ratios``, ``msd_grid``, ``msd_window``, ``msd_series`` and their ``*_se`` when present)
    and the histograms ``(edges, counts)`` as labelled datasets of ``group`` (RESULTS)."""
    data = {"lag": np.arange(1, len(results["c"]) + 1, dtype=np.int64),
            "msd_grid": np.asarray(results["msd_grid"], dtype=np.int64)}
    for name in _ESTIMATES:
        data[name] = _floats(results[name])
        if results.get(name + "_se") is not None:
            data[name + "_se"] = _floats(results[name + "_se"])
    for key, hist in (("free_path", path_hist), ("free_time", time_hist)):
        if hist is not None:
            data[key + "_edges"] = np.asarray(hist[0], dtype=np.float64)
            data[key + "_counts"] = np.asarray(hist[1], dtype=np.int64)
    for name, value in data.items():
        if name in group:
            del group[name]
        d = group.create_dataset(name, data=value)
        base = name[:-3] if name.endswith("_se") else name
        long_name, unit = RESULTS[base]
        d.attrs["long_name"] = ("standard error of " if base != name else "") + long_name
        d.attrs["units"] = unit if unit == "1" else str(units.get(unit, unit))
    group["lag"].make_scale("k")
    group["msd_grid"].make_scale("N")
    for name in data:
        if name in ("c", "c_se"):
            group[name].dims[0].attach_scale(group["lag"])
        elif name.startswith(("msd_window", "msd_series")):
            group[name].dims[0].attach_scale(group["msd_grid"])


def read_results(group: h5py.Group) -> dict:
    """The labelled datasets of ``group`` written by :func:`write_results`:
    ``{name: {"long_name", "units", "values"}}`` (values as lists)."""
    out = {}
    for name in group:
        d = group[name]
        if isinstance(d, h5py.Dataset) and "long_name" in d.attrs:
            out[name] = {"long_name": str(d.attrs["long_name"]), "units": str(d.attrs["units"]),
                         "values": d[()].tolist()}
    return out


# What a file must hold to be read as a run file
_ROOT_ATTRIBUTES = ("format_version", "method", "package_version", "seed", "parameters", "units")


def read_run(path) -> dict:
    """Everything a run file says, as plain Python objects (for ``inspect``): the root
    attributes (a sweep record's ``replicas`` attribute as ``point_replicas``), ``summary``
    (the JSON object, or None before the run finished),
    ``summary_results`` (:func:`read_results` of ``/summary``) and ``replicas`` (index, seed,
    scalars, ``has_analysis``, ``results``).  A file that is not a run file, or only looks like
    one (a group or attribute missing, a JSON text that does not parse), raises ValueError in
    one line naming the file and what is wrong."""
    from analysis.files import open_hdf5

    with open_hdf5(path, "an hcs-tracer run file") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path} is an HDF5 file but not an hcs-tracer run file "
                             f"(no format={FORMAT!r} attribute)")
        missing = [f"attribute {k}" for k in _ROOT_ATTRIBUTES if k not in f.attrs]
        if not isinstance(f.get("replicas"), h5py.Group):
            missing.append("group /replicas")
        if missing:
            raise ValueError(f"{path} is marked as an hcs-tracer run file but lacks "
                             f"{', '.join(missing)}: it is damaged or was not written by "
                             "hcs-tracer")
        where = "/"
        try:
            out = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}
            if "replicas" in out:  # a sweep record: the point's replica count (R)
                out["point_replicas"] = out.pop("replicas")
            for key in ("parameters", "units"):
                where = f"attribute {key}"
                out[key] = json.loads(out[key])
            where = "/summary"
            s = f.get("summary")
            out["summary"] = json.loads(s.attrs["summary"]) if s is not None else None
            out["summary_results"] = read_results(s) if s is not None else {}
            reps = []
            for name in sorted(f["replicas"]):
                where = f"/replicas/{name}"
                g = f["replicas"][name]
                reps.append({"index": int(name), "seed": int(g.attrs["seed"]),
                             "scalars": json.loads(g.attrs["scalars"]),
                             "has_analysis": "analysis" in g,
                             "results": read_results(g["results"]) if "results" in g else {}})
            out["replicas"] = reps
        except (KeyError, ValueError, TypeError, OSError, RuntimeError, AttributeError) as exc:
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"{path}: {where} of this run file is missing or unreadable "
                             f"({text}); the file is damaged or was not written by hcs-tracer"
                             ) from None
        # last: a file that reads but no longer holds what was written (damaged in place)
        try:
            verify(f, path)
        except DamagedFile:
            raise
        except Exception as exc:  # whatever damaged data makes h5py raise while it is read
            raise DamagedFile(f"{path} is damaged ({exc})") from None
        return out


@contextlib.contextmanager
def replica_store(output, *, method: str, parameters: dict, seed: int, replicas: int,
                  units: dict, command: str | None, write):
    """``(store, on_result)`` for :func:`hcs_tracer.pool.run_replicas`.

    Each finished replica is written at once by ``write(store, index, seed,
    result)`` into the temporary file; the run file gets its name when the block
    ends (see the module docstring: complete, interrupted with the finished
    replicas, or no file at all).  With ``output=None`` nothing is written and
    both are ``None``.
    """
    if output is None:
        yield None, None
        return
    from hcs_tracer.pool import replica_seeds

    seeds = replica_seeds(seed, replicas)
    tmp = temporary_path(output)
    try:
        with RunFile(tmp, method=method, parameters=parameters, seed=seed, units=units,
                     command=command) as store:
            store.h5.attrs["replicas_requested"] = int(replicas)
            store.h5.attrs["status"] = "interrupted"
            written = set()

            def on_result(i, result):
                write(store, i, seeds[i], result)
                written.add(f"{i:06d}")

            try:
                yield store, on_result
            except BaseException as exc:
                kept = 0
                if store.h5.id.valid:
                    for name in set(store.h5["replicas"]) - written:  # cut short while written
                        del store.h5["replicas"][name]
                    kept = len(written)
                store.close()
                if kept:
                    seal(tmp)
                    os.replace(tmp, output)
                    exc.add_note(f"{output} keeps the {kept} finished replica"
                                 f"{'s' if kept != 1 else ''} of {replicas} (no summary)")
                raise
            store.h5.attrs["status"] = "complete"
        seal(tmp)
        os.replace(tmp, output)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
