"""Several runs side by side: strokes, errors and valve commands overlaid,
and a table of their metrics (``hpm compare``)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ..output.files import atomic_write_json, atomic_write_text
from ..output.plots import pyplot, save_figure
from .folder import read_run
from .metrics import run_metrics, tracking_errors

__all__ = ["compare_runs", "metric_columns", "METRIC_COLUMNS"]


def metric_columns(legs: int = 3) -> list:
    """The table's ``(column, metric key, leg index or None)``: each leg's IAE,
    then the contour IAE, the largest error, the largest clipped share and
    any end-stop contact."""
    return ([(f"iae_{i + 1}_mm_s", "iae_mm_s", i) for i in range(legs)]
            + [("contour_iae_mm_s", "contour_iae_mm_s", None),
               ("max_abs_error_mm", "max_abs_error_mm", "max"),
               ("saturated_share_max", "saturated_share", "max"),
               ("end_stop_contact", "end_stop_contact", "any")])


# The paper rig's three cylinders.
METRIC_COLUMNS = metric_columns()


def _label(folder: Path, log) -> str:
    return (f"{folder.name}: {log.controller}, trajectory {log.trajectory}, {log.scenario_label}, "
            f"{log.plant}")


def compare_runs(folders, out) -> dict:
    """Overlay the runs in ``folders`` and write a table of their metrics into ``out``:
    ``compare.png``, ``metrics.csv``, ``compare.md`` and ``compare.json``.
    Each run's metrics are recomputed from its log against the limits its
    own folder records. Returns the paths.

    Parameters
    ----------
    folders : list of path
        Run folders written by ``hpm simulate`` or ``hpm reproduce``.
    out : path
        Output folder, created if absent.
    """
    folders = [Path(f) for f in folders]
    if len(folders) < 2:
        raise ValueError(f"compare needs at least 2 run folders, got {len(folders)}")
    logs = [read_run(folder) for folder in folders]
    legs = {log.legs for log in logs}
    if len(legs) > 1:
        raise ValueError(f"compare needs runs of rigs with as many legs; these have "
                         f"{sorted(legs)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figure = _overlay(folders, logs, out / "compare.png")
    rows = [_metric_row(folder, log) for folder, log in zip(folders, logs)]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    table = atomic_write_text(out / "metrics.csv", buffer.getvalue())
    header = list(rows[0])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(f"{r[h]:.4g}" if isinstance(r[h], float) else str(r[h])
                                for h in header) + " |" for r in rows]
    note = ("IAE per cylinder (eq. 31) and contour IAE in mm s, the largest tracking error in "
            "mm, the largest share of samples any cylinder's command was clipped at the valve's "
            "limit, and whether any cylinder reached an end stop; recomputed from each run's "
            "log against the limits its folder records.")
    report = atomic_write_text(out / "compare.md", "# Runs compared\n\n" + note + "\n\n"
                               + "\n".join(lines) + "\n\n![runs](compare.png)\n")
    atomic_write_json(out / "compare.json", rows)
    return {"figure": figure, "table": table, "report": report}


def _overlay(folders, logs, path) -> Path:
    """Strokes, errors and valve commands of every run, one row per cylinder
    (as many as the rig has legs)."""
    plt = pyplot()
    legs = logs[0].legs
    fig, axes = plt.subplots(legs, 3, figsize=(15, 2.5 + 2.0 * legs), sharex=True,
                             squeeze=False)
    for row in range(legs):
        reference = logs[0].columns(f"l{row + 1}_ref_m")[:, 0] * 1e3
        axes[row, 0].plot(logs[0].t, reference, "k--", lw=1.0, label="desired (first run)")
        axes[row, 1].axhline(0.0, color="0.6", lw=0.6)
        for folder, log in zip(folders, logs):
            label = _label(folder, log)
            axes[row, 0].plot(log.t, log.column(f"l{row + 1}_m") * 1e3, lw=1.0, label=label)
            axes[row, 1].plot(log.t, tracking_errors(log)[:, row] * 1e3, lw=1.0)
            axes[row, 2].plot(log.t, log.column(f"u{row + 1}_V"), lw=1.0)
        axes[row, 0].set_ylabel(f"cylinder {row + 1} stroke [mm]")
        axes[row, 1].set_ylabel("error l_ref - l [mm]")
        axes[row, 2].set_ylabel("valve command [V]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 3), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0.6 / fig.get_figheight(), 1, 1))  # 0.6 in for the legend
    figure = save_figure(fig, path, dpi=100)
    plt.close(fig)
    return figure


def _metric_row(folder: Path, log) -> dict:
    metrics = run_metrics(log)
    row = {"run": str(folder), "controller": log.controller, "trajectory": log.trajectory,
           "scenario": log.scenario_label, "plant_model": log.plant}
    for column, key, index in metric_columns(log.legs):
        if index == "any":
            row[column] = bool(np.any(metrics[key]))
            continue
        value = np.asarray(metrics[key], float)
        row[column] = float(np.nanmax(value) if index == "max"
                            else value if index is None else value[index])
    return row
