"""A controller that kills its own worker on purpose, registered from outside
the package (``HPM_CONTROLLER_MODULES=faulty_controller``): velocity control,
except on the rigs ``HPM_FAULTS`` names, where the worker dies while the
diagram is built. The library has no hook for this: the faults are the
plugin's, as a crash in a user's own controller would be.

``HPM_FAULTS`` is JSON: the ``repr`` of a run's ``rig.friction.coulomb_N``
-> the fault, one of

- ``kill``: SIGKILL to itself;
- ``segv``: a read at address 0 (SIGSEGV);
- ``abort``: ``os.abort()`` (SIGABRT);
- ``memory``: a runaway allocation, until the memory watchdog stops it;
- ``lose_worker_once``: SIGKILL to its parent, the Dask worker that started
  this process (on Dask only), once: a file in ``HPM_FAULTS_ONCE`` marks it
  done;
- ``lose_worker``: the same, every time.
"""

import ctypes
import json
import os
import signal
import time

from hpm.diagrams.registry import ControllerEntry, register_controller
from hpm.diagrams.variants import VELOCITY_BLOCKS, build_loop

NAME = "faulty_velocity"
FAULTS_VARIABLE = "HPM_FAULTS"
ONCE_VARIABLE = "HPM_FAULTS_ONCE"
# The runaway allocation: blocks of this many bytes, each written, until
# the watchdog stops the process; past GIVE_UP_MIB it raises instead, so that a
# watchdog that does not act fails the test rather than the machine.
BLOCK_BYTES = 64 * 2**20
GIVE_UP_MIB = 6 * 1024


def _resident_MiB() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _run_away():
    blocks = []
    while _resident_MiB() < GIVE_UP_MIB:
        blocks.append(b"\x01" * BLOCK_BYTES)
        time.sleep(0.01)
    raise RuntimeError(f"no watchdog stopped this run at {_resident_MiB():.0f} MiB")


def _lose_worker():
    os.kill(os.getppid(), signal.SIGKILL)
    time.sleep(60)  # ended with its worker (its parent-death signal)


def _lose_worker_once():
    marker = os.path.join(os.environ[ONCE_VARIABLE], "worker_lost")
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:  # done once: this attempt runs
        return
    _lose_worker()


FAULTS = {
    "kill": lambda: os.kill(os.getpid(), signal.SIGKILL),
    "segv": lambda: ctypes.string_at(0),
    "abort": os.abort,
    "memory": _run_away,
    "lose_worker_once": _lose_worker_once,
    "lose_worker": _lose_worker,
}


def build_faulty(trajectory, scenario, **options):
    faults = json.loads(os.environ.get(FAULTS_VARIABLE, "{}"))
    fault = faults.get(repr(scenario.rig.friction.coulomb_N))
    if fault is not None:
        FAULTS[fault]()
    return build_loop(NAME, trajectory, scenario, with_force=False, with_ccpm=False, **options)


register_controller(ControllerEntry(NAME, "velocity, with faults on purpose", "tab:gray",
                                    VELOCITY_BLOCKS, build_faulty))
