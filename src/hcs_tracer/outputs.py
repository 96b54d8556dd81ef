"""Output files of the commands: checked before any work, written whole or not at all.

Every file a command writes (``--output``, ``--trajectory``, ``--collision-log``,
``--plot``, a sweep's records and summaries) is checked before the first
simulation starts (:func:`check_outputs`: its directory exists and takes a new
file, it is not a directory, no two options name one file, an existing file
is replaced only with ``--force``), then written under a temporary name in the
same directory (:func:`temporary_path`, ``.NAME.<pid>.tmp``) and renamed onto
its name when complete (a rename within a directory is atomic).  So an
interrupted or failed command leaves the old file or a complete new one, never
half a file.  A temporary left by a process that was killed outright (SIGKILL,
power loss) carries that process's pid; it is removed the next time its file
is written (:func:`remove_stale_temporaries`).
"""

from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path

from .cli import UsageError

__all__ = ["check_outputs", "check_directory", "temporary_path", "written_atomically",
           "remove_stale_temporaries", "probe_writable"]


def temporary_path(path, pid: int | None = None) -> Path:
    """Where ``path`` is written until it is complete: a hidden name beside it, with our pid."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid() if pid is None else pid}.tmp")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_temporaries(path) -> list[Path]:
    """Remove the temporaries of ``path`` left by processes that no longer run; returns them."""
    path = Path(path)
    pattern = re.compile(rf"\.{re.escape(path.name)}\.(\d+)\.tmp")
    removed = []
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        m = pattern.fullmatch(entry.name)
        if m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
            with contextlib.suppress(FileNotFoundError):
                entry.unlink()
                removed.append(entry)
    return removed


def probe_writable(directory, what: str) -> None:
    """Create and remove a file in ``directory``: the one check that sees a read-only file
    system, missing permissions (``os.access`` says yes to root) and the like alike."""
    probe = Path(directory) / f".hcs-tracer-probe.{os.getpid()}.tmp"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise UsageError(f"{what}: cannot create a file in {str(directory)!r} "
                         f"({exc.strerror}): choose a writable directory") from None
    os.close(fd)
    probe.unlink()


def check_directory(option: str, directory, *, create: bool = False) -> Path:
    """A directory a command writes into (a sweep store): it is one, or (``create``) its nearest
    existing ancestor is a writable directory.  Returns the path."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise UsageError(f"{option} {str(directory)!r} is a file, not a directory: give a "
                         "directory name (or move the file away)")
    if directory.is_dir():
        probe_writable(directory, f"{option} {str(directory)!r}")
        return directory
    if not create:
        raise UsageError(f"{option}: directory {str(directory)!r} does not exist")
    ancestor = directory.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UsageError(f"{option} {str(directory)!r}: {str(ancestor)!r} is a file, not a "
                         "directory")
    probe_writable(ancestor, f"{option} {str(directory)!r}")
    return directory


def check_outputs(outputs: dict, *, force: bool = False) -> dict:
    """Check the output files of one command before it starts: {option: path or None}.

    Each path must name a file (not a directory) in an existing directory that takes a new
    file; an existing file is refused unless ``force`` (it is then replaced when the new one
    is complete); no two options may name the same file.  Raises UsageError naming the
    option; returns {option: Path} of the given ones.
    """
    checked, seen = {}, {}
    for option, path in outputs.items():
        if path is None:
            continue
        text = str(path)
        p = Path(text)
        if text.endswith(os.sep) or p.is_dir():
            raise UsageError(f"{option} {text!r} is a directory: give a file name")
        parent = p.parent
        if not parent.exists():
            raise UsageError(f"{option} {text!r}: directory {str(parent)!r} does not exist")
        if not parent.is_dir():
            raise UsageError(f"{option} {text!r}: {str(parent)!r} is not a directory")
        if p.exists() or p.is_symlink():
            if p.exists() and not p.is_file():
                raise UsageError(f"{option} {text!r} exists and is not a regular file: give "
                                 "another name")
            if not force:
                raise UsageError(f"{option} {text!r} exists: give another name, or --force to "
                                 "replace it (it is replaced only once the new file is complete)")
        probe_writable(parent, f"{option} {text!r}")
        real = os.path.realpath(p)
        if real in seen:
            raise UsageError(f"{seen[real]} and {option} name the same file {text!r}: give each "
                             "its own name")
        seen[real] = option
        remove_stale_temporaries(p)
        checked[option] = p
    return checked


@contextlib.contextmanager
def written_atomically(path):
    """``with written_atomically(path) as tmp:`` write ``tmp``; it becomes ``path`` when the
    block ends normally and is removed when it does not."""
    path = Path(path)
    tmp = temporary_path(path)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
