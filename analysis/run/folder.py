"""The folder of one run: ``log.csv``, ``metrics.json``, ``tracking.png`` and
the drawings of the Diagram that ran, ``diagram.svg`` (the Fig. 9 blocks) and
``diagram_drake.svg`` (Drake's own graph).

A run's folder is written whole into a temporary folder and renamed into
place (:func:`hpm.analysis.output.files.atomic_folder`): it holds all its
files or is absent. Its ``metrics.json`` keeps the limits the run was judged
against (the valve's command range and the end stops), so that a run read
back is judged against its own rig's.
"""

from __future__ import annotations

import contextlib

import json
from pathlib import Path

import numpy as np
import yaml

from ..errors import RunFormatError
from ..output.drawing import render_graphviz
from ..output.files import atomic_folder, atomic_write_json, atomic_write_text
from .figures import plot_tracking
from .log import LEG_COLUMNS, LOG_COLUMNS, RunLog, log_columns
from .metrics import run_metrics

__all__ = ["FORMAT_VERSION", "RUN_FILES", "TRAJECTORY_FILE", "PARTIAL_LOG", "write_log_csv",
           "read_log_csv",
           "write_run", "write_partial_run", "run_is_whole", "read_run"]

# Version of a run folder's layout, in its metrics.json. 1: before the log
# had u{i}_cmd_V (no version field); 2: with them; 3: with the limits the
# run was judged against (command_limit_V, stroke_limits_m).
FORMAT_VERSION = 3
# What runs before format 3 were judged against: the paper rig's limits.
_PAPER_LIMITS = {"command_limit_V": 10.0, "stroke_limits_m": (0.5, 0.9)}
_CMD = ("u1_cmd_V", "u2_cmd_V", "u3_cmd_V")
RUN_FILES = ("log.csv", "metrics.json", "tracking.png", "diagram.svg", "diagram_drake.svg",
             "scenario.yaml")
# A waypoint path's file, beside the run that followed it.
TRAJECTORY_FILE = "trajectory.yaml"
# What a run stopped by a guard leaves instead.
PARTIAL_LOG = "log.partial.csv"


def write_log_csv(log: RunLog, path) -> Path:
    lines = [",".join(log.names)]
    lines += [",".join(f"{v:.10g}" for v in row) for row in log.data]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def read_log_csv(path) -> tuple[list[str], np.ndarray]:
    path = Path(path)
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _here(function, *args):
    result = function(*args)
    return lambda: result


def write_run(log: RunLog, out_dir, extra: dict | None = None, *, submit=_here) -> dict:
    """Write the run's files as folder ``out_dir``, replacing an earlier one
    whole; returns the metrics (with ``extra`` entries added: the command
    line names ``command``).

    Beside the log, metrics and drawings the folder holds what runs it
    again: ``scenario.yaml`` (the scenario the run used, every value, and
    what it changed), the trajectory (its label, and for a waypoint path its
    file ``trajectory.yaml``) and the ``hpm`` version, in ``metrics.json``."""
    from hpm import __version__

    document = None if log.path is None else log.path.document()
    metrics = {"format_version": FORMAT_VERSION, **run_metrics(log),
               "command_limit_V": log.command_limit_V,
               "stroke_limits_m": list(log.stroke_limits_m), "changes": list(log.changes),
               "trajectory_file": TRAJECTORY_FILE if document else None,
               "hpm_version": __version__, **(extra or {})}
    with atomic_folder(out_dir) as tmp:
        # The figure first: with a FigureProcess it is drawn while the rest is
        # written, and is done before the folder is kept or removed.
        figure = submit(plot_tracking, log, tmp / "tracking.png", f"{log.controller}, "
                        f"trajectory {log.trajectory}, {log.scenario_label}")
        try:
            write_log_csv(log, tmp / "log.csv")
            for source, name in ((log.figure_dot, "diagram.svg"),
                                 (log.diagram_dot, "diagram_drake.svg")):
                if source:
                    render_graphviz(source, tmp / name)
            if log.resolved_scenario is not None:
                atomic_write_text(tmp / "scenario.yaml", _scenario_text(log))
            if document:
                atomic_write_text(tmp / TRAJECTORY_FILE,
                                  yaml.safe_dump(document, sort_keys=False))
            atomic_write_json(tmp / "metrics.json", metrics)
        except BaseException:
            with contextlib.suppress(Exception):
                figure()
            raise
        figure()
    return metrics


def _scenario_text(log: RunLog) -> str:
    from pydrake.common.yaml import yaml_dump_typed

    trajectory = TRAJECTORY_FILE if log.path is not None and log.path.document() else \
        log.trajectory
    return (f"# The scenario this run used, every value. `hpm simulate --controller "
            f"{log.controller} --trajectory {trajectory} --scenario scenario.yaml` (in this "
            f"folder) runs it again.\n" + yaml_dump_typed(log.resolved_scenario))


def write_partial_run(log: RunLog, out_dir) -> Path:
    """A stopped run: folder ``out_dir`` with only ``log.partial.csv``."""
    with atomic_folder(out_dir) as tmp:
        write_log_csv(log, tmp / PARTIAL_LOG)
    return Path(out_dir) / PARTIAL_LOG


def run_is_whole(folder) -> bool:
    """True when ``folder`` holds every file of a run, each non-empty, and
    its metrics.json reads."""
    folder = Path(folder)
    try:
        if not all((folder / name).stat().st_size > 0 for name in RUN_FILES):
            return False
        return isinstance(json.loads((folder / "metrics.json").read_text()), dict)
    except (OSError, ValueError):
        return False


def read_run(folder) -> RunLog:
    """A run written by :func:`write_run`, read back with the limits it was
    judged against. Folders of format 1 (no ``u_cmd`` columns) are read with
    those columns NaN, folders before format 3 with the paper rig's limits
    (those they were judged against); a folder of a newer format, or
    incomplete, raises :class:`~hpm.analysis.errors.RunFormatError`."""
    folder = Path(folder)
    try:
        metrics = json.loads((folder / "metrics.json").read_text())
        header, data = read_log_csv(folder / "log.csv")
    except (OSError, ValueError) as err:
        raise RunFormatError(f"{folder}: not a complete run folder (metrics.json and log.csv "
                             f"readable): {err}") from None
    version = metrics.get("format_version", 1)
    if not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
        raise RunFormatError(f"{folder}: run format {version!r} is not one this hpm reads "
                             f"(1 to {FORMAT_VERSION}); read it with the hpm that wrote it")
    if version == 1:
        old = [c for c in LOG_COLUMNS if c not in _CMD]
        if header != old:
            raise RunFormatError(f"{folder / 'log.csv'}: columns {header} are not those of "
                                 f"run format 1")
        full = np.full((len(data), len(LOG_COLUMNS)), np.nan)
        full[:, [LOG_COLUMNS.index(c) for c in old]] = data
        header, data = list(LOG_COLUMNS), full
    names = _known_columns(header)
    if names is None:
        raise RunFormatError(f"{folder / 'log.csv'}: columns {header[:12]}... are not a run "
                             f"log's (t_s, the pose of a rig's coordinates, then "
                             f"{', '.join(LEG_COLUMNS)} per leg)")
    limits = _PAPER_LIMITS if version < 3 else {
        "command_limit_V": float(metrics["command_limit_V"]),
        "stroke_limits_m": tuple(_limit(v) for v in metrics["stroke_limits_m"])}
    return RunLog(metrics["controller"], metrics["trajectory"], metrics["scenario"],
                  metrics["duration_s"], data, changes=tuple(metrics.get("changes", ())),
                  names=names, plant=metrics.get("plant_model", "MultibodyPlant"), **limits)


def _limit(value):
    """An end stop [m]: one for all legs, or a list per leg."""
    return [float(v) for v in value] if isinstance(value, list) else float(value)


def _known_columns(header: list) -> tuple | None:
    """``header`` as :func:`log_columns` of one of the supports' coordinates
    and its legs, or None when it is none of those."""
    from hpm.plant.parameters import COORDINATES

    for coordinates in COORDINATES.values():
        names, units = zip(*coordinates)
        k = len(names)
        legs = (len(header) - 1 - 2 * k) // len(LEG_COLUMNS)
        if legs >= 1 and list(log_columns(names, units, legs)) == header:
            return tuple(header)
    return None
