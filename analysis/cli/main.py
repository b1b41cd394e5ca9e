"""The ``hpm`` command line: a thin layer over the analysis subpackages.

Every input is checked, and every output shown to be creatable, before any
simulation starts; a bad one ends the command with exit status 2 and one line
naming the field or path, the value and what is allowed. A run stopped by a
guard exits 3, as does ``hpm feasibility`` for a motion beyond a limit of the
rig; a file that cannot be written 1, SIGINT 130 and SIGTERM 143, each with
one line on stderr. Warnings (a path the valves cannot follow, a
run spent saturated or on an end stop) go to stderr and keep exit status 0.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import sys

from hpm.plant.errors import InputError, KinematicsError, TrajectoryError

from ..errors import (FitError, LinearisationError, OutputError, ReproductionError,
                      SimulationError, UsageError)
from ..execution.signals import Terminated, stop_on_signals
from ..output.figure_process import FigureProcess
from . import run_commands, study_commands

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


class _VersionAction(argparse.Action):
    """``--version``: the version and the heap allocator in use, then exit."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print the version and the heap allocator in use, and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from ..execution.allocator import version_text

        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    # -q / -v before or after the command: `hpm -q simulate ...`, `hpm simulate -q ...`.
    common = argparse.ArgumentParser(add_help=False)
    talk = common.add_mutually_exclusive_group()
    talk.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                      help="print errors and warnings only: no progress, no summary")
    talk.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                      help="also print Drake's own messages (Meshcat's address, solver notes)")
    parser = _Parser(prog="hpm", description="Hydraulic parallel manipulator on Drake.",
                     parents=[common])
    parser.add_argument("--version", action=_VersionAction,
                        help="print the version and the memory allocator in use")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                metavar="COMMAND")
    add_parser = sub.add_parser

    def add_with_common(name, **kw):
        return add_parser(name, parents=[common], **kw)

    sub.add_parser = add_with_common
    run_commands.add_parsers(sub)
    study_commands.add_parsers(sub)
    return parser


# Commands whose figures are drawn beside the run (hpm.analysis.output.figure_process).
_DRAWING_COMMANDS = ("simulate",)


def main(argv=None) -> int:
    words = sys.argv[1:] if argv is None else list(argv)
    # Forked first, while this process is small and has one thread: it
    # imports matplotlib as the parser imports Drake.
    figures = FigureProcess(start=bool(words) and words[0] in _DRAWING_COMMANDS
                            and not {"-h", "--help"} & set(words))
    try:
        return _main(argv, figures)
    finally:
        figures.close()


def _main(argv, figures) -> int:
    parser = build_parser()
    command = "hpm"
    try:
        with stop_on_signals() as caught:
            try:
                args = parser.parse_args(argv)
                args.figures = figures
                command = args.prog = f"hpm {args.command}"
                args.command_line = ["hpm", *(sys.argv[1:] if argv is None else argv)]
                args.quiet = getattr(args, "quiet", False)
                args.verbose = getattr(args, "verbose", False)
                # Drake's messages (Meshcat's "listening at ...") only when asked for.
                logging.getLogger("drake").setLevel(logging.INFO if args.verbose
                                                    else logging.WARNING)
                with contextlib.redirect_stdout(io.StringIO()) if args.quiet else \
                        contextlib.nullcontext():
                    code = args.run(args)
            except Exception:
                if caught.signum is None:
                    raise
                raise caught.exception() from None  # reported by a binding as another error
            if caught.signum is not None:  # swallowed by a binding
                raise caught.exception()
            return code
    except BaseException as err:
        return _report(command, err)


def _report(command: str, err: BaseException) -> int:
    """The one line on stderr and the exit status for ``err``."""
    if isinstance(err, (InputError, KinematicsError, TrajectoryError, UsageError,
                        ReproductionError, OutputError, FitError, LinearisationError)):
        print(f"{command}: error: {_one_line(err)}", file=sys.stderr)
        return 2
    if isinstance(err, SimulationError):
        print(f"{command}: error: {_one_line(err)}", file=sys.stderr)
        return 3
    if isinstance(err, OSError):  # a full disk, a folder made read-only meanwhile
        where = f" {err.filename}" if err.filename else ""
        print(f"{command}: error: cannot write{where}: {err.strerror or err}; nothing of this "
              "run was kept", file=sys.stderr)
        return 1
    if isinstance(err, KeyboardInterrupt):
        print(f"{command}: interrupted by SIGINT; no partial result is left", file=sys.stderr)
        return 130
    if isinstance(err, Terminated):
        print(f"{command}: terminated by SIGTERM; no partial result is left", file=sys.stderr)
        return 143
    raise err


def _one_line(err: Exception) -> str:
    text = " ".join(str(err).split())
    return text if len(text) <= 270 else text[:267] + "..."


if __name__ == "__main__":
    sys.exit(main())
