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
    """Desired and actual strokes and their errors per leg, one line per controller."""
    plt = pyplot()
    first = next(iter(logs.values()))
    legs = first.legs
    fig, axes = plt.subplots(legs, 2, figsize=(12, 2.2 + 1.9 * legs), sharex=True,
                             squeeze=False)
    ref = first.per_leg("l{i}_ref_m") * 1e3
    for i in range(legs):
        axes[i, 0].plot(first.t, ref[:, i], "k--", lw=1.2, label="desired")
        axes[i, 1].axhline(0.0, color="0.6", lw=0.6)
        for name, log in logs.items():
            act = log.per_leg("l{i}_m")[:, i] * 1e3
            axes[i, 0].plot(log.t, act, lw=1.0, **_style(name))
            axes[i, 1].plot(log.t, tracking_errors(log)[:, i] * 1e3, lw=1.0,
                            color=_style(name)["color"])
        axes[i, 0].set_ylabel(f"cylinder {i + 1} stroke [mm]")
        axes[i, 1].set_ylabel(f"cylinder {i + 1} error [mm]")
    return _finish(plt, fig, axes[0, 0], axes[-1], title, path)


def _shown(column: str):
    """A pose column's axis label and scale: metres as mm, radians as degrees."""
    name, unit = column.rsplit("_", 1)
    return (f"{name} [mm]", 1e3) if unit == "m" else (f"{name} [deg]", float(np.degrees(1.0)))


def plot_task_space(logs: dict, path, title: str) -> Path:
    """The rig's coordinates (z, alpha, beta on the paper's): desired and
    actual for each controller."""
    plt = pyplot()
    first = next(iter(logs.values()))
    columns = list(zip(first.desired_pose_columns, first.pose_columns))
    fig, axes = plt.subplots(len(columns), 1, figsize=(10, 1.5 + 2.0 * len(columns)),
                             sharex=True, squeeze=False)
    axes = axes[:, 0]
    for ax, (ref, act) in zip(axes, columns):
        label, scale = _shown(act)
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
        er = np.linalg.norm(log.per_leg("er{i}_m"), axis=1) * 1e3
        e = np.linalg.norm(tracking_errors(log), axis=1) * 1e3
        axes[0].plot(log.t, er, lw=1.0, **_style(name))
        axes[1].plot(log.t, e, lw=1.0, color=_style(name)["color"])
    axes[0].set_ylabel("|contour error E_r| [mm]")
    axes[1].set_ylabel("|tracking error E| [mm]")
    return _finish(plt, fig, axes[0], axes[-1:], title, path)


def plot_tracking(log: RunLog, path, title: str | None = None) -> Path:
    """One run's strokes and errors: a row per leg up to three legs; for more,
    every leg's stroke, error and valve command on three shared plots, a
    colour per leg."""
    plt = pyplot()
    t = log.t
    ref, act = log.per_leg("l{i}_ref_m") * 1e3, log.per_leg("l{i}_m") * 1e3
    err = tracking_errors(log) * 1e3
    if log.legs <= 3:
        fig, axes = plt.subplots(log.legs, 2, figsize=(11, 7.5), sharex=True, squeeze=False)
        for i in range(log.legs):
            ax = axes[i, 0]
            ax.plot(t, ref[:, i], "k--", lw=1, label="desired")
            ax.plot(t, act[:, i], lw=1.2, label="actual")
            ax.set_ylabel(f"cylinder {i + 1} [mm]")
            axes[i, 1].plot(t, err[:, i], lw=1)
            axes[i, 1].set_ylabel(f"error {i + 1} [mm]")
            axes[i, 1].axhline(0, color="0.6", lw=0.5)
        axes[0, 0].legend(loc="upper left")
        bottom = axes[-1]
    else:
        bottom = _tracking_of_many_legs(plt, log, t, ref, act, err)
        fig = bottom[0].figure
    for ax in bottom:
        ax.set_xlabel("t [s]")
    title = title or f"{log.controller}, trajectory {log.trajectory}, {log.scenario_label}"
    fig.suptitle(title)
    fig.tight_layout()
    out = save_figure(fig, path, dpi=110, metadata={"Title": title})
    plt.close(fig)
    return out


def _tracking_of_many_legs(plt, log: RunLog, t, ref, act, err):
    """Strokes (desired dashed), errors and valve commands of every leg: the
    bottom axes."""
    fig, axes = plt.subplots(3, 1, figsize=(11, 9), sharex=True)
    colours = plt.get_cmap("tab10")
    command = log.per_leg("u{i}_V")
    for i in range(log.legs):
        colour = colours(i % 10)
        axes[0].plot(t, ref[:, i], "--", color=colour, lw=0.9)
        axes[0].plot(t, act[:, i], color=colour, lw=1.1, label=f"leg {i + 1}")
        axes[1].plot(t, err[:, i], color=colour, lw=1.0)
        axes[2].plot(t, command[:, i], color=colour, lw=1.0)
    axes[1].axhline(0, color="0.6", lw=0.5)
    for limit in (-log.command_limit_V, log.command_limit_V):
        axes[2].axhline(limit, color="0.4", lw=0.6, ls=":")
    axes[0].set_ylabel("length [mm] (desired dashed)")
    axes[1].set_ylabel("error l_ref - l [mm]")
    axes[2].set_ylabel("valve command [V]")
    axes[0].legend(loc="upper left", ncol=min(log.legs, 6), fontsize=8)
    return axes[-1:]
