"""Run-result files (HDF5): a file alone says what produced it.

Layout of a run file written by ``hcs-tracer dsmc|edmd --output run.h5``::

    /                    attrs: format="hcs-tracer-run", format_version, method,
                                package_version, created, seed, command,
                                parameters (JSON), units (JSON)
    /summary             attrs: summary (JSON: the --json object of the run)
    /replicas/000000     one group per finished replica: the analysis
                         accumulator's own save(), attrs: seed, scalars (JSON)

Replicas are written (and flushed) as they finish, so an interrupted run
keeps every finished replica; the summary is written last.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import sys

import h5py
import numpy as np

from analysis.json_values import attribute_text
from hcs_tracer import __version__

FORMAT = "hcs-tracer-run"
FORMAT_VERSION = 1

__all__ = ["RunFile", "read_run", "replica_store"]


class RunFile:
    """Writer for one run file; use as a context manager."""

    def __init__(self, path, *, method: str, parameters: dict, seed: int, units: dict,
                 command: str | None = None):
        self.path = str(path)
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
        self._f.flush()
        return g

    def set_summary(self, summary: dict):
        g = self._f.require_group("summary")
        g.attrs["summary"] = attribute_text(summary)
        self._f.flush()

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


def read_run(path) -> dict:
    """Everything a run file says, as plain Python objects (for ``inspect``)."""
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path} is not an hcs-tracer run file (no format={FORMAT!r} attribute)")
        out = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}
        for key in ("parameters", "units"):
            out[key] = json.loads(out[key])
        out["summary"] = json.loads(f["summary"].attrs["summary"]) if "summary" in f else None
        reps = []
        for name in sorted(f["replicas"]):
            g = f["replicas"][name]
            reps.append({"index": int(name), "seed": int(g.attrs["seed"]),
                         "scalars": json.loads(g.attrs["scalars"]),
                         "has_analysis": "analysis" in g})
        out["replicas"] = reps
        return out


@contextlib.contextmanager
def replica_store(output, *, method: str, parameters: dict, seed: int, replicas: int,
                  units: dict, command: str | None, write):
    """``(store, on_result)`` for :func:`hcs_tracer.replicas.run_replicas`.

    Each finished replica is written at once by ``write(store, index, seed,
    result)``, so an interrupted run keeps every finished replica.  With
    ``output=None`` nothing is written and both are ``None``.
    """
    if output is None:
        yield None, None
        return
    from hcs_tracer.replicas import replica_seeds

    seeds = replica_seeds(seed, replicas)
    with RunFile(output, method=method, parameters=parameters, seed=seed, units=units,
                 command=command) as store:
        yield store, lambda i, result: write(store, i, seeds[i], result)
