"""numpy values as JSON, once for every package's output.

Two forms, for two readers:

- :func:`jsonable` / :func:`json_text` for JSON that any parser reads: arrays become
  lists and a non-finite number becomes ``None`` (``null``); the results' ``to_dict()``,
  the command line's ``--json`` and the sweep's summaries use it.
- :func:`attribute_text` for the JSON text kept in HDF5 attributes (parameters, units,
  scalars), which this package reads back itself: NaN and inf are kept as they are.
"""

from __future__ import annotations

import json

import numpy as np

__all__ = ["jsonable", "json_text", "attribute_text"]


def jsonable(obj):
    """Plain-Python copy for json.dumps(allow_nan=False): arrays -> lists, NaN/inf -> None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if np.isfinite(f) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def json_text(obj, indent=None) -> str:
    """Strict JSON text of ``obj`` (what ``--json`` prints): NaN and inf as ``null``."""
    return json.dumps(jsonable(obj), allow_nan=False, indent=indent)


def _json_default(obj):
    """``json.dumps(default=...)`` for numpy scalars and arrays (non-finite values kept)."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def attribute_text(obj) -> str:
    """JSON text of ``obj`` for an HDF5 attribute (keys sorted; NaN and inf kept)."""
    return json.dumps(obj, default=_json_default, allow_nan=True, sort_keys=True)
