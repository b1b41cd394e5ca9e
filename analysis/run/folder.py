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
import io
import json
from pathlib import Path

import numpy as np
import yaml

from hpm.plant.errors import excerpt, summary, summary_words
from hpm.plant.files import read_text_file
from hpm.plant.ranges import is_finite_number

from ..errors import RunFormatError
from ..output.drawing import render_graphviz
from ..output.files import atomic_folder, atomic_write_json, atomic_write_text
from .figures import plot_tracking
from .log import LEG_COLUMNS, LOG_COLUMNS, RunLog, log_columns
from .metrics import run_metrics

__all__ = ["FORMAT_VERSION", "RUN_FILES", "TRAJECTORY_FILE", "PARTIAL_LOG", "write_log_csv",
           "read_log_csv", "read_log_table",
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
# The largest log read back: 3600 s at 100 Hz is 360 001 rows of 31 values of
# at most 18 characters, about 200 MB.
MAX_LOG_BYTES = 256 * 2**20


def write_log_csv(log: RunLog, path, header: dict | None = None) -> Path:
    """The log as CSV; ``header`` entries go first as ``# key: value`` lines
    (what a rig's log names: its rig, controller and trajectory)."""
    lines = [f"# {k}: {v}" for k, v in (header or {}).items()]
    lines += [",".join(log.names)]
    lines += [",".join(f"{v:.10g}" for v in row) for row in log.data]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def read_log_csv(path, max_bytes: int | None = None) -> tuple[list[str], np.ndarray]:
    """A log's header and rows, read by the one reader (a regular UTF-8 file
    of at most ``max_bytes``, default :data:`MAX_LOG_BYTES`); every row must
    have the header's values, each a number. Raises :class:`RunFormatError`."""
    _, header, data = read_log_table(path, max_bytes, comments=False)
    return header, data


def read_log_table(path, max_bytes: int | None = None, *,
                   comments: bool = True) -> tuple[dict, list[str], np.ndarray]:
    """A log's leading ``# key: value`` lines (with ``comments``; a rig's
    log names its rig, controller and trajectory there), its header and its
    rows, as :func:`read_log_csv` reads them."""
    path = Path(path)
    text = read_text_file(path, "log.csv", max_bytes or MAX_LOG_BYTES, error=RunFormatError)
    lines = text.splitlines()
    meta: dict = {}
    skip = 0
    while comments and skip < len(lines) and lines[skip].startswith("#"):
        key, colon, value = lines[skip][1:].partition(":")
        if not colon or not key.strip():
            raise RunFormatError(str(path), f"line {skip + 1}", excerpt(lines[skip], 60),
                                 "a comment line before the header must be '# key: value'")
        if key.strip() in meta:
            raise RunFormatError(str(path), f"line {skip + 1}", excerpt(lines[skip], 60),
                                 f"names '{key.strip()}' a second time")
        meta[key.strip()] = value.strip()
        skip += 1
    if skip >= len(lines) or not lines[skip].strip():
        raise RunFormatError(str(path), "header", summary(None), "must start with a header "
                             "line naming the columns")
    header = [name.strip() for name in lines[skip].split(",")]
    body = lines[skip:]
    if not any(line.strip() for line in body[1:]):
        return meta, header, np.empty((0, len(header)))
    try:
        data = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", skiprows=1, ndmin=2,
                          comments=None)
    except ValueError:  # a row cut short, a word for a number: say which
        _refuse_row(path, header, body[1:])
        raise
    if data.size and data.shape[1] != len(header):
        _refuse_row(path, header, body[1:])
    return meta, header, data.reshape(-1, len(header))


def _refuse_row(path: Path, header, rows) -> None:
    """Raise :class:`RunFormatError` naming the first row that is not the
    header's numbers."""
    for k, line in enumerate(rows, start=1):
        cells = line.split(",")
        if len(cells) != len(header):
            raise RunFormatError(str(path), f"row {k}", f"{len(cells)} values",
                                 f"must have the header's {len(header)}")
        for name, cell in zip(header, cells):
            try:
                float(cell)
            except ValueError:
                raise RunFormatError(str(path), f"row {k}, {name}", cell,
                                     "must be a number") from None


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


def _refuse_constant(name):
    raise ValueError(f"{name} is not JSON")


def _read_metrics(folder: Path) -> dict:
    """metrics.json, strict JSON (no NaN), a mapping with the run's identity
    and, from format 3, the limits it was judged against."""
    path = folder / "metrics.json"
    text = read_text_file(path, "metrics.json", error=RunFormatError)
    try:
        metrics = json.loads(text, parse_constant=_refuse_constant)
    except ValueError as err:
        raise RunFormatError(str(path), "document", excerpt(str(err), 80),
                             "is not strict JSON") from None
    if not isinstance(metrics, dict):
        raise RunFormatError(str(path), "document", summary(metrics), "must be a mapping")
    version = metrics.get("format_version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or \
            not 1 <= version <= FORMAT_VERSION:
        raise RunFormatError(str(path), "format_version", version, f"run format {version!r} "
                             f"is not one this hpm reads (1 to {FORMAT_VERSION}); read it with "
                             "the hpm that wrote it")
    checks = [(name, _is_label, "must name the run: a line of printable text")
              for name in ("controller", "trajectory", "scenario")]
    checks.append(("duration_s", lambda v: is_finite_number(v) and 0 < v <= 3600,
                   "must be the run's length, a number of seconds in (0, 3600]"))
    if version >= 3:
        checks += [("command_limit_V", lambda v: is_finite_number(v) and v > 0,
                    "must be the valve's command limit, a number of volts > 0"),
                   ("stroke_limits_m", _are_end_stops,
                    "must be the end stops [low, high] in metres, 0 <= low < high, each a "
                    "number or one per leg")]
    checks.append(("changes", lambda v: v is None or isinstance(v, list)
                   and all(isinstance(c, str) and len(c) <= 2000 for c in v),
                   "must be the scenario's changes, a list of KEY=VALUE strings"))
    for name, ok, allowed in checks:
        if not ok(metrics.get(name)):
            raise RunFormatError(str(path), name, metrics.get(name), allowed)
    return {**metrics, "format_version": version}


def _are_end_stops(value) -> bool:
    """``[low, high]``, each a number or one per leg, ``0 <= low < high``."""
    if not (isinstance(value, list) and len(value) == 2):
        return False
    sides = []
    for side in value:
        if is_finite_number(side):
            sides.append(np.float64(side))
        elif isinstance(side, list) and side and all(map(is_finite_number, side)):
            sides.append(np.asarray(side, float))
        else:
            return False
    low, high = sides
    if low.ndim and high.ndim and len(low) != len(high):
        return False
    return bool(np.all(low >= 0) and np.all(low < high))


def _is_label(value) -> bool:
    return isinstance(value, str) and 0 < len(value) <= 200 and value.isprintable()


def _check_log(path: Path, header, data, metrics: dict) -> None:
    """The log of a whole run: the columns of its format, two rows at least,
    every value finite, times from 0 rising to the run's length."""
    if metrics["format_version"] == 1:
        columns = [c for c in LOG_COLUMNS if c not in _CMD]
        if header != columns:
            raise RunFormatError(str(path), "header", excerpt(",".join(header), 80),
                                 f"must be the {len(columns)} columns of run format 1 "
                                 f"({columns[0]}, ..., {columns[-1]})")
    elif _known_columns(header) is None:
        raise RunFormatError(str(path), "header", excerpt(",".join(header), 80),
                             f"must be a run log's columns: t_s, the desired pose and the pose "
                             f"in a rig's coordinates, then {', '.join(LEG_COLUMNS)} per leg")
    else:  # from format 3 the end stops may be one per leg, as many as the log has
        stops = metrics.get("stroke_limits_m")
        legs = (len(header) - 1 - 2 * ((header.index("l1_ref_m") - 1) // 2)) \
            // len(LEG_COLUMNS)
        if isinstance(stops, list) and any(isinstance(v, list) and len(v) != legs
                                           for v in stops):
            raise RunFormatError(str(path.parent / "metrics.json"), "stroke_limits_m", stops,
                                 f"must give one end stop per leg of the log's {legs}")
    if len(data) < 2:
        raise RunFormatError(str(path), "rows", len(data), "a run's log has 2 rows at least")
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        row, column = bad[0]
        raise RunFormatError(str(path), f"row {row + 1}, {header[column]}",
                             float(data[row, column]), "must be a finite number")
    t = data[:, 0]
    period = float(np.median(np.diff(t)))
    if abs(t[0]) > 1e-9 or np.any(np.diff(t) <= 0) or \
            not -1e-9 <= metrics["duration_s"] - t[-1] < period + 1e-9:
        raise RunFormatError(str(path), "t_s", f"{t[0]:g} .. {t[-1]:g} s", f"must rise from 0 "
                             f"to the run's duration_s = {metrics['duration_s']:g} s: the log "
                             "is not whole")


def read_run(folder) -> RunLog:
    """A run written by :func:`write_run`, read back with the limits it was
    judged against, each file checked as a resumed run is (whole, of its
    format and columns, every value finite). Folders of format 1 (no
    ``u_cmd`` columns) are read with those columns NaN, folders before
    format 3 with the paper rig's limits (those they were judged against);
    a folder of a newer format, or one that is not whole, raises
    :class:`~hpm.analysis.errors.RunFormatError` naming the file and field."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFormatError(str(folder), "run folder", summary_words(
            "nothing" if not folder.exists() else "a file"), "must be a run's folder")
    metrics = _read_metrics(folder)
    header, data = read_log_csv(folder / "log.csv")
    _check_log(folder / "log.csv", header, data, metrics)
    version = metrics["format_version"]
    if version == 1:
        full = np.full((len(data), len(LOG_COLUMNS)), np.nan)
        full[:, [LOG_COLUMNS.index(c) for c in header]] = data
        header, data = list(LOG_COLUMNS), full
    limits = _PAPER_LIMITS if version < 3 else {
        "command_limit_V": float(metrics["command_limit_V"]),
        "stroke_limits_m": tuple(_limit(v) for v in metrics["stroke_limits_m"])}
    return RunLog(metrics["controller"], metrics["trajectory"], metrics["scenario"],
                  float(metrics["duration_s"]), data,
                  changes=tuple(metrics.get("changes") or ()), names=tuple(header),
                  plant=metrics.get("plant_model", "MultibodyPlant"), **limits)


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
