"""The command line's argument types and shared options: each turns a bad
value into one line naming the option, the value and what is allowed. Light
to import: nothing here loads Drake or numpy."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys

from ..errors import UsageError

__all__ = ["duration", "controller", "jobs", "trajectory_label", "assignment", "count",
           "bounded", "pose", "check_pose_count", "add_engine", "add_controller", "add_trajectory", "add_set",
           "add_scenario", "check_scheduler", "open_engine", "show_progress", "progress",
           "load_trajectory", "warn", "MEMORY_CAP_MIB"]

# --max-memory-per-run [MiB]: a worker that imported Drake holds about 0.4 GiB
# before its first run, so a cap below 0.5 GiB would stop every run.
MEMORY_CAP_MIB = (512, 2**20)


def duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--duration = {text!r}: must be a number of seconds") from None
    if not (math.isfinite(value) and 0 < value <= 3600):
        raise argparse.ArgumentTypeError(f"--duration = {text!r}: must be in (0, 3600] s")
    return value


def controller(text: str) -> str:
    from hpm.diagrams.registry import controller_name

    try:
        return controller_name(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--jobs = {text!r}: must be a whole number") from None
    if not 1 <= value <= 64:
        raise argparse.ArgumentTypeError(f"--jobs = {text!r}: must be in [1, 64]")
    return value


def trajectory_label(text: str) -> str:
    from hpm import data_path

    motions = sorted(p.stem for p in data_path("scenarios", "motions").glob("*.yaml"))
    if text in ("1", "2") or text.endswith((".yaml", ".yml")) or text in motions:
        return text
    raise argparse.ArgumentTypeError(
        f"--trajectory = {text!r}: must be 1, 2, a motion ({', '.join(motions)}) or a waypoint "
        "or motion file *.yaml")


def assignment(text: str):
    from hpm.plant.errors import ScenarioError
    from hpm.plant.scenario import parse_assignment

    try:
        return parse_assignment(text)
    except ScenarioError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def count(flag: str, high: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} = {text!r}: must be a whole number") from None
        if not 1 <= value <= high:
            raise argparse.ArgumentTypeError(f"{flag} = {text!r}: must be in [1, {high}]")
        return value
    return parse


def bounded(name: str, kind, low, high):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be a number") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be in [{low}, {high}]")
        return value
    return parse


def pose(text: str):
    """Comma-separated finite numbers; their count is checked against the
    rig's coordinates once the scenario is read (:func:`check_pose_count`)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"--pose = {text!r}: must be finite numbers separated "
                                         "by commas, one per coordinate of the rig")
    return values


def check_pose_count(values, scenario) -> None:
    """``--pose`` has one number per coordinate of ``scenario``'s rig."""
    from hpm.plant.kinematics import mechanism

    rig = mechanism(scenario.rig)
    if len(values) != rig.dof:
        raise UsageError(f"--pose = {','.join(f'{v:g}' for v in values)!r}: scenario "
                         f"{scenario.name!r} needs {rig.dof} numbers {','.join(rig.coordinates)} "
                         f"({', '.join(rig.units)})")


def add_engine(p) -> None:
    """Where the runs execute: ``--jobs``, ``--dask-local`` or ``--scheduler``."""
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--jobs", type=jobs, default=None,
                        help="local worker processes (the default engine; default: cores)")
    engine.add_argument("--dask-local", type=count("--dask-local", 64), default=None,
                        metavar="N", help="a Dask LocalCluster of N worker processes")
    engine.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="an existing Dask cluster, tcp://HOST:PORT")
    p.add_argument("--max-memory-per-run", type=bounded("--max-memory-per-run", int,
                                                         *MEMORY_CAP_MIB),
                   default=None, metavar="MIB",
                   help="resident memory a worker may reach while it runs; beyond it the run "
                        "is stopped and recorded as failed (default: 80%% of the machine's "
                        "memory, or its container's limit, shared by the workers, or a Dask "
                        "worker's own limit)")
    p.add_argument("--dashboard", nargs="?", const=DASHBOARD, default=None, metavar="ADDR",
                   type=dashboard_address,
                   help=f"with --dask-local: serve Dask's dashboard at ADDR (default {DASHBOARD}; "
                        "HOST:PORT, port 0 for any free one); with --scheduler: print the "
                        "cluster's own")


# Loopback unless an address is given: the dashboard shows (and can stop) the work.
DASHBOARD = "127.0.0.1:8787"


def dashboard_address(text: str) -> str:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise argparse.ArgumentTypeError(f"--dashboard = {text!r}: must be HOST:PORT, the "
                                         "port in [0, 65535]")
    return text


def add_controller(p, help="a registered controller or its alias (a-d)") -> None:
    p.add_argument("--controller", required=True, type=controller, help=help)


def add_trajectory(p, help="1, 2, a motion's name (heave, roll_yaw, sway) or a motion or "
                           "waypoint YAML file") -> None:
    p.add_argument("--trajectory", required=True, type=trajectory_label, help=help)


def add_set(p) -> None:
    p.add_argument("--set", dest="overrides", action="append", type=assignment, default=[],
                   metavar="KEY=VALUE", help="override a scenario field, e.g. "
                   "rig.friction.coulomb_N=15 or controller.k1_V_per_mm_s[0]=0.021; "
                   "may be repeated")


def add_scenario(p) -> None:
    p.add_argument("--scenario", default=None,
                   help="scenario YAML or a name in scenarios/ (default: paper)")


def check_scheduler(args) -> None:
    """The engine options of :func:`add_engine`, checked before anything runs:
    ``--scheduler`` must be ``tcp://HOST:PORT`` (or ``tls://``) where
    something answers, within the time a scheduler has to (a closed port is
    refused at once, not waited on)."""
    if getattr(args, "dashboard", None) is not None and args.dask_local is None \
            and args.scheduler is None:
        raise UsageError("--dashboard: needs --dask-local N or --scheduler ADDRESS (Dask's "
                         "dashboard; local worker processes have none)")
    if args.scheduler is None:
        return
    import socket
    from urllib.parse import urlsplit

    from ..errors import EngineError
    from ..execution.executors import SCHEDULER_TIMEOUT_S

    parts = urlsplit(args.scheduler)
    try:
        port = parts.port
    except ValueError:  # not a number, or beyond 65535
        port = None
    if parts.scheme not in ("tcp", "tls") or not parts.hostname or port is None:
        raise UsageError(f"--scheduler = {args.scheduler!r}: must be tcp://HOST:PORT")
    try:
        socket.create_connection((parts.hostname, port), timeout=SCHEDULER_TIMEOUT_S).close()
    except OSError as err:
        raise EngineError(f"--scheduler = {args.scheduler!r}: nothing answers there "
                          f"({err.strerror or type(err).__name__})") from None


def open_engine(args, **options):
    """The executor :func:`add_engine`'s options ask for, as a context manager."""
    from ..execution.executors import open_executor

    check_scheduler(args)
    return open_executor(jobs=args.jobs, dask_local=args.dask_local, scheduler=args.scheduler,
                         max_memory_MiB=args.max_memory_per_run,
                         dashboard=getattr(args, "dashboard", None), **options)


def show_progress(args) -> bool:
    """Progress is shown on a terminal, or anywhere with ``--progress``; never
    with ``-q``. A bar written to a file is one line of carriage returns."""
    return bool(getattr(args, "progress", False)
                or not args.quiet and sys.stderr.isatty())


@contextlib.contextmanager
def progress(args, total: float, unit: str, desc: str):
    """A progress bar where :func:`show_progress` says: yields ``update(done,
    total)``; elsewhere a no-op."""
    if not show_progress(args):
        yield lambda done, total: None
        return
    from ..output.progress import progress_bar

    with progress_bar(total=total, unit=unit, desc=desc, leave=False) as bar:
        def update(done, total):
            bar.update(done - bar.n)

        yield update


def load_trajectory(text: str, scenario=None):
    """The trajectory ``--trajectory`` names, its file read as every input is;
    a motion placed about ``scenario``'s home (:mod:`hpm.systems.motions`)."""
    from hpm.systems.motions import resolve_path

    return resolve_path(text, scenario, field="--trajectory")


def warn(command: str, lines) -> None:
    for line in lines:
        print(f"{command}: warning: {line}", file=sys.stderr)
