"""The ``hpm`` command's entry point, and ``python -m hpm.analysis.cli.launch
ARGS...``: start anew once on the heap allocator
:mod:`hpm.analysis.execution.allocator` chooses, then run the command line
(or ``python ARGS...``)."""

from __future__ import annotations

import os
import sys

__all__ = ["main"]

# Importing this module imports nothing more, so that the ``hpm`` command is
# inside main()'s handling of Ctrl-C at once; only Python's own start-up
# (site and its .pth files) comes before.


def _stopping():
    """The signals held off while the interpreter starts anew (a blocked
    signal stays pending across execve) and let through once they can be
    answered: a Ctrl-C while Python starts up is then one line."""
    import signal

    return {signal.SIGINT, signal.SIGTERM}


def _launch(argv: list[str], prog: str) -> bool:
    """Start anew as ``argv`` on the chosen allocator unless this process runs
    on it already, then settle; False, after one line on stderr, when the
    choice cannot be honoured."""
    from hpm.analysis.errors import AllocatorError
    from hpm.analysis.execution.allocator import environment, settle

    try:
        env, restart = environment()
    except AllocatorError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return False
    import signal

    if restart:
        signal.pthread_sigmask(signal.SIG_BLOCK, _stopping())
        try:
            os.execve(sys.executable, argv, env)
        except OSError:  # carry on as started
            pass
    settle(env)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _stopping())  # one held off arrives here
    return True


def _interrupted(prog: str) -> int:
    print(f"{prog}: interrupted by SIGINT; no partial result is left", file=sys.stderr)
    return 130


def _terminated(signum, frame):
    """SIGTERM before the command's own handlers (and after them)."""
    print("hpm: terminated by SIGTERM; no partial result is left", file=sys.stderr)
    raise SystemExit(143)


def main() -> int:
    """The ``hpm`` command: start anew once on the chosen allocator, then run
    :func:`hpm.analysis.cli.main.main`."""
    try:
        import signal

        if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
            signal.signal(signal.SIGTERM, _terminated)
        if not _launch([sys.executable, *sys.orig_argv[1:]], "hpm"):
            return 2
        from hpm.analysis.cli.main import main as cli_main

        return cli_main()
    except KeyboardInterrupt:  # in the start-up, before the command's own handlers
        return _interrupted("hpm")


def _run(args: list[str]) -> int:
    """``python -m hpm.analysis.cli.launch ARGS...``: ``python ARGS...`` (``-m
    MODULE ...``, ``-c CODE ...`` or ``SCRIPT ...``) on the chosen allocator.
    The interpreter starts anew once, through this module again, and runs ARGS
    in-process once settled."""
    if not args or (args[0].startswith("-") and args[0] not in ("-m", "-c")) or (
            args[0] in ("-m", "-c") and len(args) < 2):
        print("usage: python -m hpm.analysis.cli.launch (-m MODULE | -c CODE | SCRIPT) [ARGS...]",
              file=sys.stderr)
        return 2
    try:
        if not _launch([sys.executable, "-m", "hpm.analysis.cli.launch", *args],
                       "hpm.analysis.cli.launch"):
            return 2
    except KeyboardInterrupt:
        return _interrupted("hpm.analysis.cli.launch")
    import runpy
    import types
    from pathlib import Path

    main_module = types.ModuleType("__main__")
    if args[0] == "-m":
        sys.argv = [args[1], *args[2:]]
        runpy.run_module(args[1], run_name="__main__", alter_sys=True)
    elif args[0] == "-c":
        # A real __main__ module, so functions defined in CODE pickle by name.
        sys.argv = ["-c", *args[2:]]
        sys.modules["__main__"] = main_module
        exec(compile(args[1], "<string>", "exec"), main_module.__dict__)
    else:
        sys.argv = list(args)
        sys.path[0] = str(Path(args[0]).resolve().parent)
        runpy.run_path(args[0], run_name="__main__")
    return 0


if __name__ == "__main__":
    sys.exit(_run(sys.argv[1:]))
