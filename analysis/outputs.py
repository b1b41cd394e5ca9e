"""Files of one run: ``log.csv``, ``metrics.json``, ``tracking.png`` and the
drawings of the Diagram that ran, ``diagram.svg`` (the Fig. 9 blocks) and
``diagram_drake.svg`` (Drake's own graph).

A run's folder is written whole into a temporary folder and renamed into
place (:func:`hpm.analysis.io.atomic_folder`): it holds all its files or is
absent.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .io import atomic_folder, atomic_write_text, save_figure, strict_json
from .metrics import run_metrics, tracking_errors
from .simulate import LOG_COLUMNS, RunLog

__all__ = ["FORMAT_VERSION", "RunFormatError", "RUN_FILES", "PARTIAL_LOG", "write_log_csv",
           "read_log_csv", "write_run", "write_partial_run", "run_is_whole", "read_run",
           "plot_tracking"]

# Version of a run folder's layout, in its metrics.json. 1: before the log
# had u{i}_cmd_V (no version field); 2: with them.
FORMAT_VERSION = 2
_CMD = ("u1_cmd_V", "u2_cmd_V", "u3_cmd_V")
RUN_FILES = ("log.csv", "metrics.json", "tracking.png", "diagram.svg", "diagram_drake.svg")
# What a run stopped by a guard leaves instead.
PARTIAL_LOG = "log.partial.csv"


class RunFormatError(ValueError):
    """A run folder that cannot be read: names the folder and what is wrong."""


def write_log_csv(log: RunLog, path) -> Path:
    lines = [",".join(LOG_COLUMNS)]
    lines += [",".join(f"{v:.10g}" for v in row) for row in log.data]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def read_log_csv(path) -> tuple[list[str], np.ndarray]:
    path = Path(path)
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def plot_tracking(log: RunLog, path, title: str | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log.t
    ref = log.columns("l1_ref_m", "l2_ref_m", "l3_ref_m") * 1e3
    act = log.columns("l1_m", "l2_m", "l3_m") * 1e3
    err = tracking_errors(log) * 1e3
    fig, axes = plt.subplots(3, 2, figsize=(11, 7.5), sharex=True)
    for i in range(3):
        ax = axes[i, 0]
        ax.plot(t, ref[:, i], "k--", lw=1, label="desired")
        ax.plot(t, act[:, i], lw=1.2, label="actual")
        ax.set_ylabel(f"cylinder {i + 1} [mm]")
        axes[i, 1].plot(t, err[:, i], lw=1)
        axes[i, 1].set_ylabel(f"error {i + 1} [mm]")
        axes[i, 1].axhline(0, color="0.6", lw=0.5)
    axes[0, 0].legend(loc="upper left")
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    fig.suptitle(title or f"{log.controller}, trajectory {log.trajectory}, {log.scenario}")
    fig.tight_layout()
    out = save_figure(fig, path, dpi=110)
    plt.close(fig)
    return out


def write_run(log: RunLog, out_dir, extra: dict | None = None) -> dict:
    """Write the run's files as folder ``out_dir``, replacing an earlier one
    whole; returns the metrics (with ``extra`` entries added)."""
    metrics = {"format_version": FORMAT_VERSION, **run_metrics(log), **(extra or {})}
    with atomic_folder(out_dir) as tmp:
        write_log_csv(log, tmp / "log.csv")
        plot_tracking(log, tmp / "tracking.png")
        from .render import render_graphviz

        for source, name in ((log.figure_dot, "diagram.svg"),
                             (log.diagram_dot, "diagram_drake.svg")):
            if source:
                render_graphviz(source, tmp / name)
        atomic_write_text(tmp / "metrics.json", strict_json(metrics))
    return metrics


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
    """A run written by :func:`write_run`, read back. Folders of format 1
    (no ``u_cmd`` columns) are read with those columns NaN; a folder of a
    newer format, or incomplete, raises :class:`RunFormatError`."""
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
    if header != list(LOG_COLUMNS):
        raise RunFormatError(f"{folder / 'log.csv'}: columns {header} are not "
                             f"{list(LOG_COLUMNS)}")
    return RunLog(metrics["controller"], metrics["trajectory"], metrics["scenario"],
                  metrics["duration_s"], data)
