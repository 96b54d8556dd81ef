"""``hcs-tracer`` command line: one sub-command per module ``hcs_tracer.cmd_<name>``.

Each sub-command module defines ``add_parser(subparsers)`` (registering its
arguments and ``set_defaults(run=...)``) and a ``run(args) -> int``.  Invalid
input anywhere raises ``ValueError`` (or :class:`UsageError`); the dispatcher
turns it into a one-line message on stderr and exit status 2, never a
traceback.  A simulation that fails physically (``edmd``'s inelastic collapse or
overlap errors, whose messages say what to change) gives one line and status 1.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

# Sub-commands in the order ``--help`` lists them.  A module that is not
# there yet is skipped, so the CLI works while the package grows.
SUBCOMMANDS = ("theory", "dsmc", "edmd", "compare", "sweep", "inspect", "demo")


class UsageError(ValueError):
    """Bad command-line input: reported in one line, exit status 2."""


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


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "run", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args) or 0)
    except ValueError as exc:  # includes UsageError
        print(f"hcs-tracer {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        # a simulation that failed physically (inelastic collapse, overlap): its message says
        # what to change (--tc, alpha, density); one line and status 1, not a traceback
        if not _is_simulation_failure(exc):
            raise
        print(f"hcs-tracer {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # e.g. `hcs-tracer theory --json | head`: not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print(f"hcs-tracer {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
