"""``hcs-tracer`` command line: one sub-command per module ``hcs_tracer.cmd_<name>``.

Each sub-command module defines ``add_parser(subparsers)`` (registering its
arguments and ``set_defaults(run=...)``) and a ``run(args) -> int``.  Every
failure ends in one line on stderr, never a traceback, and an exit status:

* 2: invalid input anywhere (``ValueError``, :class:`UsageError`: an option out
  of range, too large for memory or for any sane run time, an output path that
  cannot be written or exists without ``--force``, a damaged record), or the
  machine ran out of memory (``MemoryError``);
* 1: a run that failed on its way: a simulation that failed physically
  (``edmd``'s inelastic collapse or overlap errors, whose messages say what to
  change), a worker process killed (e.g. by the out-of-memory killer), a file
  that could not be written (disk full);
* 130 after Ctrl-C (SIGINT), 143 after SIGTERM, 129 after SIGHUP: the run
  stops cleanly, workers end, no file is left half-written (see
  :mod:`hcs_tracer.outputs`), and the line says what was kept.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import re
import signal
import sys

# Sub-commands in the order ``--help`` lists them.  A module that is not
# there yet is skipped, so the CLI works while the package grows.
SUBCOMMANDS = ("theory", "dsmc", "edmd", "compare", "sweep", "inspect", "demo")


# Integers the kernels and files hold: int64.
INT64_MAX = 2**63 - 1


class UsageError(ValueError):
    """Bad command-line input: reported in one line, exit status 2."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised in the main thread so that the run ends as after Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _terminate(signum, frame):
    for sig in _ENDING_SIGNALS:  # one is enough: let the clean-up finish
        with contextlib.suppress(ValueError, OSError):
            signal.signal(sig, signal.SIG_IGN)
    raise Terminated(signum)


_ENDING_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def signals_end_the_run():
    """SIGTERM and SIGHUP raise :class:`Terminated` while the block runs (a signal already
    ignored, as under ``nohup``, stays ignored); the previous handlers come back after."""
    previous = {}
    for sig in _ENDING_SIGNALS:
        try:
            if signal.getsignal(sig) is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, _terminate)
        except ValueError:  # not the main thread: signals stay as they are
            break
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def check_integer_range(args) -> None:
    """Every integer option within int64 (what the kernels and the files hold)."""
    for name, value in vars(args).items():
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > INT64_MAX:
            raise UsageError(f"--{name.replace('_', '-')} {value} is beyond the integer range "
                             f"(at most 2^63 - 1 = {INT64_MAX})")


def in_option_names(message: str, fields) -> str:
    """A parameter dataclass's message in the command line's words: ``fields`` (dataclass field
    names, each the option ``--field-name``) become their options where they lead the message or
    contain an underscore (``max_lag`` -> ``--max-lag``).  A plain word such as ``tracers`` is
    left alone inside the text, where it is prose ("2 replicas x 200 tracers")."""
    def option(m):
        return "--" + m.group(0).replace("_", "-")

    names = sorted(fields, key=len, reverse=True)   # longest first: msd_max_collisions, not max
    joined = "|".join(map(re.escape, names))
    message = re.sub(rf"^({joined})\b", option, message)
    underscored = "|".join(re.escape(n) for n in names if "_" in n)
    if underscored:
        # not after "-" (already an option) or a letter / "_" (part of a longer name)
        message = re.sub(rf"(?<![-\w])({underscored})\b", option, message)
    return message


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: also one line, status 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from hcs_tracer import __version__

    parser = _Parser(
        prog="hcs-tracer",
        description="Tracer diffusion in a freely cooling granular gas (HCS): closed forms of "
        "the perseverance theory, homogeneous DSMC and event-driven MD.",
    )
    parser.add_argument("--version", action="version", version=f"hcs-tracer {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"hcs_tracer.cmd_{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"hcs_tracer.cmd_{name}":
                continue
            raise
        module.add_parser(sub)
    return parser


def _is_simulation_failure(exc: BaseException) -> bool:
    edmd_simulation = sys.modules.get("edmd.simulation")  # only a run that imported it can raise them
    if edmd_simulation is None:
        return False
    return isinstance(exc, (edmd_simulation.InelasticCollapseError, edmd_simulation.OverlapError))


def _line(exc: BaseException, text: str | None = None) -> str:
    """The message of ``exc`` with its notes (e.g. what an interrupted run kept), on one line."""
    parts = [str(exc) if text is None else text] + list(getattr(exc, "__notes__", ()))
    return "; ".join(p for p in parts if p).replace("\n", " ")


_SIGNAL_STATUS = {signal.SIGTERM: 143, signal.SIGHUP: 129}


def main(argv=None) -> int:
    say = "hcs-tracer"
    try:
        with signals_end_the_run():  # from the start: imports take a second or two
            parser = build_parser()
            args = parser.parse_args(argv)
            if getattr(args, "run", None) is None:
                parser.print_help()
                return 2
            say = f"hcs-tracer {args.command}"
            return _run(args, say)
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Terminated) else signal.SIGINT
        how = "interrupted" if signum == signal.SIGINT else \
            f"interrupted by {signal.Signals(signum).name}"
        print(f"{say}: {_line(exc, how)}", file=sys.stderr)
        return _SIGNAL_STATUS.get(signum, 130)


def _run(args, say) -> int:
    from .pool import WorkerDied

    try:
        check_integer_range(args)
        return int(args.run(args) or 0)
    except ValueError as exc:  # includes UsageError
        print(f"{say}: error: {_line(exc)}", file=sys.stderr)
        return 2
    except (MemoryError, OverflowError) as exc:
        # the options are checked against memory and the int64 range before a run starts;
        # this is the last resort (e.g. memory taken by other programs meanwhile)
        what = "out of memory" if isinstance(exc, MemoryError) else f"a number is too large ({exc})"
        print(f"{say}: error: {_line(exc, what)}: ask for a smaller system (fewer particles, "
              "tracers or replicas, a smaller --max-lag) or fewer --workers", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        # a simulation that failed physically (inelastic collapse, overlap): its message says
        # what to change (--tc, alpha, density); a worker killed under the run: one line, status 1
        if not (_is_simulation_failure(exc) or isinstance(exc, WorkerDied)):
            raise
        print(f"{say}: error: {_line(exc)}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # e.g. `hcs-tracer theory --json | head`: not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a file that could not be written or read on the way (disk full)
        print(f"{say}: error: {_line(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
