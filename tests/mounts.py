"""A small tmpfs mounted for one test: a real read-only or nearly full file system.

Root ignores permission bits, so these are the file systems a root test can neither write to
(``ro``) nor fill beyond a few kB (``size=1m``).  Where mounting is not allowed the test is
skipped.
"""

import contextlib
import subprocess

import pytest


@contextlib.contextmanager
def tmpfs(directory, options: str):
    """Mount a tmpfs with ``options`` (e.g. "ro,size=64k") on ``directory`` for the block."""
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(directory)],
                           capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        r = None
    if r is None or r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs ({options}) here")
    try:
        yield directory
    finally:
        subprocess.run(["umount", str(directory)], capture_output=True, timeout=30)
