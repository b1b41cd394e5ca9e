"""Start ``hpm``, or any Python command, on the faster heap allocator.

Drake's discrete plant rebuilds its solver model and contexts at every step,
so a run spends a large share of its time in ``malloc``/``free``; mimalloc
(the ``cmeel-mimalloc`` wheel) runs the same plant bit-identically in about
0.6x the time (benchmarks/README.md). An allocator is only swapped before the
process starts, so the ``hpm`` command re-executes its interpreter once with
``LD_PRELOAD`` set and a marker variable that stops a second re-execution;
``python -m hpm.analysis.launch ARGS...`` runs ``python ARGS...`` the same way
(the Makefile's test and bench targets). Forked workers inherit the allocator.

``HPM_ALLOCATOR`` chooses:

- ``auto`` (default): mimalloc on Linux when cmeel-mimalloc is installed,
  otherwise glibc malloc with a larger per-thread cache (``tcache``), or the
  system's allocator off Linux;
- ``mimalloc``: mimalloc, or an error when it cannot be had;
- ``tcache``: glibc malloc with ``glibc.malloc.tcache_count=65535``;
- ``system``: the process as started, nothing changed.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

__all__ = ["CHOICE_VARIABLE", "CHOICES", "AllocatorError", "Plan", "plan", "environment", "mimalloc_library",
           "malloc_library", "describe", "version_text", "VersionAction", "main"]

CHOICE_VARIABLE = "HPM_ALLOCATOR"
CHOICES = ("auto", "mimalloc", "tcache", "system")
# Set in the environment of the re-executed process: "<allocator>" or
# "<allocator>: <why not the first choice>".
MARKER_VARIABLE = "HPM_ALLOCATOR_LAUNCHED"
TCACHE_TUNABLE = "glibc.malloc.tcache_count=65535"
MIMALLOC_DISTRIBUTION = "cmeel-mimalloc"


class AllocatorError(ValueError):
    """An allocator choice that cannot be honoured."""


@dataclass(frozen=True)
class Plan:
    """What to start the process on.

    Attributes
    ----------
    allocator : str
        ``"mimalloc"``, ``"tcache"`` or ``"system"``.
    variables : dict
        Environment variables to set before the process starts; empty when the
        process can run as it is.
    reason : str
        Why this is not mimalloc, or ``""``.
    """

    allocator: str
    variables: dict
    reason: str = ""

    def marker(self) -> str:
        return f"{self.allocator}: {self.reason}" if self.reason else self.allocator


def mimalloc_library() -> Path | None:
    """The mimalloc shared library that the cmeel-mimalloc wheel installed
    (``site-packages/cmeel.prefix/lib/libmimalloc.so.N``), or None."""
    try:
        dist = metadata.distribution(MIMALLOC_DISTRIBUTION)
    except metadata.PackageNotFoundError:
        return None
    for file in dist.files or ():
        if re.fullmatch(r"cmeel\.prefix/lib/libmimalloc\.so\.\d+", file.as_posix()):
            path = Path(dist.locate_file(file))
            if path.is_file():
                return path
    return None


def plan(environ=None, *, system: str | None = None, library=mimalloc_library) -> Plan:
    """The allocator to start on, from ``HPM_ALLOCATOR`` in ``environ``.

    Parameters
    ----------
    environ : mapping, optional
        The environment (default: this process's).
    system : str, optional
        ``sys.platform`` (default: this one's).
    library : callable
        Returns the mimalloc library's path or None.

    Raises
    ------
    AllocatorError
        ``HPM_ALLOCATOR`` is not one of :data:`CHOICES`, or is ``mimalloc``
        where it cannot be had.
    """
    environ = os.environ if environ is None else environ
    system = sys.platform if system is None else system
    choice = environ.get(CHOICE_VARIABLE, "").strip().lower() or "auto"
    if choice not in CHOICES:
        raise AllocatorError(f"{CHOICE_VARIABLE} = {environ[CHOICE_VARIABLE]!r}: must be one of "
                             f"{', '.join(CHOICES)}")
    if choice == "system":
        return Plan("system", {}, f"{CHOICE_VARIABLE}=system")
    if not system.startswith("linux"):
        if choice != "auto":
            raise AllocatorError(f"{CHOICE_VARIABLE} = {choice!r}: needs Linux, this is {system}")
        return Plan("system", {}, f"not Linux ({system})")
    reason = ""
    if choice in ("auto", "mimalloc"):
        path = library()
        if path is not None:
            preload = environ.get("LD_PRELOAD", "")
            return Plan("mimalloc", {"LD_PRELOAD": f"{path}:{preload}" if preload else str(path)})
        reason = f"{MIMALLOC_DISTRIBUTION} not installed"
        if choice == "mimalloc":
            raise AllocatorError(f"{CHOICE_VARIABLE} = 'mimalloc': {reason} "
                                 f"(pip install {MIMALLOC_DISTRIBUTION})")
    tunables = environ.get("GLIBC_TUNABLES", "")
    if "glibc.malloc.tcache_count=" in tunables:
        return Plan("tcache", {}, reason)
    return Plan("tcache", {"GLIBC_TUNABLES": f"{tunables}:{TCACHE_TUNABLE}" if tunables
                           else TCACHE_TUNABLE}, reason)


def environment(environ=None) -> tuple[dict, bool]:
    """The environment to run a command in on the allocator ``environ`` (default:
    this process's) chooses, and whether the interpreter must start anew for it.

    Raises
    ------
    AllocatorError
        As :func:`plan`.
    """
    env = dict(os.environ if environ is None else environ)
    if MARKER_VARIABLE in env:
        return env, False
    chosen = plan(env)
    env.update(chosen.variables)
    env[MARKER_VARIABLE] = chosen.marker()
    return env, bool(chosen.variables)


def malloc_library() -> Path | None:
    """The file this process's ``malloc`` comes from (read from
    /proc/self/maps), or None where that cannot be told."""
    import ctypes

    try:
        address = ctypes.cast(ctypes.CDLL(None).malloc, ctypes.c_void_p).value
        with open("/proc/self/maps") as maps:
            for line in maps:
                fields = line.split(maxsplit=5)
                low, high = (int(x, 16) for x in fields[0].split("-"))
                if low <= address < high and len(fields) == 6:
                    return Path(fields[5].strip())
    except (OSError, AttributeError, ValueError):
        pass
    return None


def describe() -> str:
    """The heap allocator this process runs on, as ``--version`` prints it,
    e.g. ``mimalloc 3.4.3 from cmeel-mimalloc`` or ``glibc 2.36 malloc with
    tcache_count=65535; HPM_ALLOCATOR=tcache``."""
    path = malloc_library()
    intended, _, reason = os.environ.get(MARKER_VARIABLE, "").partition(": ")
    if path is None:
        text = "the system's malloc"
    elif path.name.startswith("libmimalloc"):
        import ctypes

        number = ctypes.CDLL(str(path)).mi_version()  # major, 2 digits minor, 2 digits patch
        ours = mimalloc_library()
        where = (f"from {MIMALLOC_DISTRIBUTION}" if ours is not None and ours.resolve()
                 == path.resolve() else f"from {path}")
        text = f"mimalloc {number // 10000}.{number // 100 % 100}.{number % 100} {where}"
    elif path.name.startswith("libc.so"):
        text = f"glibc {platform.libc_ver()[1]} malloc".replace("  ", " ")
        found = re.search(r"glibc\.malloc\.tcache_count=(\d+)", os.environ.get("GLIBC_TUNABLES", ""))
        if found:
            text += f" with tcache_count={found.group(1)}"
        if intended == "mimalloc":
            reason = "mimalloc did not preload"
    else:
        text = f"{path.name} from {path.parent}"
    return f"{text}; {reason}" if reason else text


def version_text() -> str:
    """``hpm <version> (allocator: <describe()>)``."""
    from hpm import __version__

    return f"hpm {__version__} (allocator: {describe()})"


class VersionAction(argparse.Action):
    """``--version``: print :func:`version_text` and exit."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print the version and the heap allocator in use, and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit()


def main() -> int:
    """The ``hpm`` command: re-execute once on the chosen allocator, then run
    :func:`hpm.analysis.cli.main`."""
    try:
        env, restart = environment()
    except AllocatorError as err:
        print(f"hpm: error: {err}", file=sys.stderr)
        return 2
    if restart:
        try:
            os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)
        except OSError:  # carry on as started
            pass
    os.environ[MARKER_VARIABLE] = env[MARKER_VARIABLE]
    from .cli import main as cli_main

    return cli_main()


def _run(args: list[str]) -> int:
    """``python -m hpm.analysis.launch ARGS...``: ``python ARGS...`` on the
    chosen allocator."""
    if not args:
        print("usage: python -m hpm.analysis.launch ARGS...  (runs python ARGS... on the "
              f"allocator {CHOICE_VARIABLE} chooses)", file=sys.stderr)
        return 2
    try:
        env, _ = environment()
    except AllocatorError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    os.execve(sys.executable, [sys.executable, *args], env)
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(_run(sys.argv[1:]))
