"""Figures of runs, from their logs: one run's tracking, and several runs'
strokes, task-space motion and contour error side by side (like the paper's
Figs. 12 and 13)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hpm.diagrams.registry import controller_entry

from ..output.plots import pyplot, save_figure
from .log import RunLog
from .metrics import tracking_errors

__all__ = ["plot_tracking", "plot_strokes", "plot_task_space", "plot_contour"]


def _style(name: str) -> dict:
    """Colour and legend label of controller ``name``, from the registry."""
    entry = controller_entry(name)
    return {"color": entry.colour, "label": entry.label}


def _finish(plt, fig, axes_with_legend, bottom_axes, title, path) -> Path:
    # The legend below the plots, off the data.
    handles, labels = axes_with_legend.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize=8,
               frameon=False)
    for ax in bottom_axes:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    out = save_figure(fig, path, dpi=90)
    plt.close(fig)
    return out


def plot_strokes(logs: dict, path, title: str) -> Path:
    """Desired and actual strokes and their errors per cylinder, one line per controller."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True)
    first = next(iter(logs.values()))
    ref = first.columns("l1_ref_m", "l2_ref_m", "l3_ref_m") * 1e3
    for i in range(3):
        axes[i, 0].plot(first.t, ref[:, i], "k--", lw=1.2, label="desired")
        axes[i, 1].axhline(0.0, color="0.6", lw=0.6)
        for name, log in logs.items():
            act = log.columns("l1_m", "l2_m", "l3_m")[:, i] * 1e3
            axes[i, 0].plot(log.t, act, lw=1.0, **_style(name))
            axes[i, 1].plot(log.t, tracking_errors(log)[:, i] * 1e3, lw=1.0,
                            color=_style(name)["color"])
        axes[i, 0].set_ylabel(f"cylinder {i + 1} stroke [mm]")
        axes[i, 1].set_ylabel(f"cylinder {i + 1} error [mm]")
    return _finish(plt, fig, axes[0, 0], axes[-1], title, path)


def plot_task_space(logs: dict, path, title: str) -> Path:
    """z, alpha, beta: desired and actual for each controller."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    first = next(iter(logs.values()))
    names = (("z_ref_m", "z_m", "z [mm]", 1e3), ("alpha_ref_rad", "alpha_rad", "alpha [deg]",
                                                    np.degrees(1.0)),
             ("beta_ref_rad", "beta_rad", "beta [deg]", np.degrees(1.0)))
    for ax, (ref, act, label, scale) in zip(axes, names):
        ax.plot(first.t, first.column(ref) * scale, "k--", lw=1.2, label="desired")
        for name, log in logs.items():
            ax.plot(log.t, log.column(act) * scale, lw=1.0, **_style(name))
        ax.set_ylabel(label)
    return _finish(plt, fig, axes[0], axes[-1:], title, path)


def plot_contour(logs: dict, path, title: str) -> Path:
    """Length of the contour error and of the tracking error over time."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for name, log in logs.items():
        er = np.linalg.norm(log.columns("er1_m", "er2_m", "er3_m"), axis=1) * 1e3
        e = np.linalg.norm(tracking_errors(log), axis=1) * 1e3
        axes[0].plot(log.t, er, lw=1.0, **_style(name))
        axes[1].plot(log.t, e, lw=1.0, color=_style(name)["color"])
    axes[0].set_ylabel("|contour error E_r| [mm]")
    axes[1].set_ylabel("|tracking error E| [mm]")
    return _finish(plt, fig, axes[0], axes[-1:], title, path)


def plot_tracking(log: RunLog, path, title: str | None = None) -> Path:
    plt = pyplot()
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
    title = title or f"{log.controller}, trajectory {log.trajectory}, {log.scenario_label}"
    fig.suptitle(title)
    fig.tight_layout()
    out = save_figure(fig, path, dpi=110, metadata={"Title": title})
    plt.close(fig)
    return out
