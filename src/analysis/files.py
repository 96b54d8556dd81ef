"""What every output file of the package shares: the version it records, and how it is opened.

Here rather than in ``hcs_tracer`` so that the simulators' file writers (``edmd.io``) use it
without importing the application package above them.
"""

from __future__ import annotations

import os
from importlib.metadata import PackageNotFoundError, version

import h5py

__all__ = ["package_version", "open_hdf5"]

DISTRIBUTION = "hcs-tracer"


def package_version() -> str:
    """The installed version of the ``hcs-tracer`` distribution; ``"0+unknown"`` when the code
    runs from a source tree that is not installed."""
    try:
        return version(DISTRIBUTION)
    except PackageNotFoundError:
        return "0+unknown"


def open_hdf5(path, what: str = "an HDF5 file") -> h5py.File:
    """``h5py.File(path, "r")``, or ValueError in one line saying why it cannot be read
    (missing, a directory, empty, truncated, not HDF5); ``what`` names the expected file."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise ValueError(f"{path} does not exist")
    if os.path.isdir(path):
        raise ValueError(f"{path} is a directory, not {what}")
    if os.path.getsize(path) == 0:
        raise ValueError(f"{path} is empty (0 bytes), not {what}")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        text = str(exc)
        if "truncated file" in text:
            raise ValueError(f"{path} is a truncated HDF5 file (shorter than its header says: "
                             f"a copy or download that stopped early?), not {what}") from None
        if "signature not found" in text:
            raise ValueError(f"{path} is not an HDF5 file, not {what}") from None
        raise ValueError(f"{path} cannot be opened as {what} ({text})") from None
