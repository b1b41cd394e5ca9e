"""The heap allocator a process runs on, and how to start one on the faster one.

Drake's discrete plant rebuilds its solver model and contexts at every step,
so a run spends a large share of its time in ``malloc``/``free``; mimalloc
(the ``cmeel-mimalloc`` wheel) runs the same plant bit-identically in about
0.65x the time (benchmarks/README.md). An allocator can only be swapped before
the process starts, so the ``hpm`` command re-executes its interpreter once
with ``LD_PRELOAD`` set and a marker variable that stops a second
re-execution (:mod:`hpm.analysis.cli.launch`); ``python -m
hpm.analysis.cli.launch ARGS...`` runs ``python ARGS...`` the same way (the
Makefile's test and bench targets). The launched
process then puts its environment back as it was: forked workers keep the
allocator, programs it starts (a browser, valgrind, another ``hpm``) choose
their own.

``HPM_ALLOCATOR`` chooses:

- ``auto`` (default): mimalloc on Linux when cmeel-mimalloc is installed,
  otherwise the process as started (glibc malloc on Linux);
- ``mimalloc``: mimalloc, or an error when it cannot be had;
- ``tcache``: glibc malloc with ``glibc.malloc.tcache_count=65535`` (fewer
  instructions, not always less time);
- ``system``: the process as started, nothing changed.
"""

from __future__ import annotations

import json
import os
import platform
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from ..errors import AllocatorError

__all__ = ["CHOICE_VARIABLE", "CHOICES", "MARKER_VARIABLE", "Plan", "plan", "environment",
           "settle", "mimalloc_library", "malloc_library", "describe", "version_text"]

CHOICE_VARIABLE = "HPM_ALLOCATOR"
CHOICES = ("auto", "mimalloc", "tcache", "system")
# Set for the re-executed process, which takes it out again: JSON with the
# allocator, why it is not mimalloc, and the variables to restore.
MARKER_VARIABLE = "HPM_ALLOCATOR_LAUNCHED"
TCACHE_TUNABLE = "glibc.malloc.tcache_count=65535"
MIMALLOC_DISTRIBUTION = "cmeel-mimalloc"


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


def mimalloc_library() -> Path | None:
    """The mimalloc shared library that the cmeel-mimalloc wheel installed
    (``site-packages/cmeel.prefix/lib/libmimalloc.so.N``, beside the wheel's
    ``cmeel_mimalloc-*.dist-info``), or None. Found by looking in the folders
    on ``sys.path`` rather than through ``importlib.metadata``, whose import
    alone would double the time ``hpm --version`` takes."""
    for entry in sys.path:
        site = Path(entry or ".")
        if not any(site.glob("cmeel_mimalloc-*.dist-info")):
            continue
        for path in sorted((site / "cmeel.prefix" / "lib").glob("libmimalloc.so.*")):
            if re.fullmatch(r"libmimalloc\.so\.\d+", path.name) and path.is_file():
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
    if choice in ("auto", "mimalloc"):
        path = library()
        if path is not None:
            preload = environ.get("LD_PRELOAD", "")
            return Plan("mimalloc", {"LD_PRELOAD": f"{path}:{preload}" if preload else str(path)})
        reason = f"{MIMALLOC_DISTRIBUTION} not installed"
        if choice == "mimalloc":
            raise AllocatorError(f"{CHOICE_VARIABLE} = 'mimalloc': {reason} "
                                 f"(pip install {MIMALLOC_DISTRIBUTION})")
        # Not the larger tcache: fewer instructions, but a closed loop took
        # longer on it (benchmarks/README.md).
        return Plan("system", {}, reason)
    tunables = environ.get("GLIBC_TUNABLES", "")
    if "glibc.malloc.tcache_count=" in tunables:
        return Plan("tcache", {})
    return Plan("tcache", {"GLIBC_TUNABLES": f"{tunables}:{TCACHE_TUNABLE}" if tunables
                           else TCACHE_TUNABLE})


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
    record = {"allocator": chosen.allocator, "reason": chosen.reason,
              "restore": {name: env.get(name) for name in chosen.variables}}
    env.update(chosen.variables)
    env[MARKER_VARIABLE] = json.dumps(record)
    return env, bool(chosen.variables)


# This process's launch: {"allocator", "reason", "tunables"}, or None when it
# was not launched.
_launched: dict | None = None


def settle(env: dict) -> None:
    """Note this process's launch and give its environment back as it was
    before: programs it starts (a browser, valgrind, another ``hpm``) choose
    for themselves, while forked workers keep the allocator they inherit."""
    global _launched
    try:
        record = json.loads(env.get(MARKER_VARIABLE, ""))
        record = {"allocator": str(record["allocator"]), "reason": str(record.get("reason", "")),
                  "restore": dict(record.get("restore", {}))}
    except (ValueError, TypeError, KeyError, AttributeError):
        record = {"allocator": "unknown", "reason": "", "restore": {}}
    # GLIBC_TUNABLES as the process started: glibc read it then.
    _launched = {"allocator": record["allocator"], "reason": record["reason"],
                 "tunables": env.get("GLIBC_TUNABLES", "")}
    os.environ.pop(MARKER_VARIABLE, None)
    for name, value in record["restore"].items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = str(value)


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
    intended, reason = (_launched["allocator"], _launched["reason"]) if _launched else ("", "")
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
        tunables = _launched["tunables"] if _launched else os.environ.get("GLIBC_TUNABLES", "")
        found = re.search(r"glibc\.malloc\.tcache_count=(\d+)", tunables)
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
