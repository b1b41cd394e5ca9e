"""Workspace summary of the paper's trajectories on a rig: desired strokes,
margins to the stroke limits and singularity, and the static holding forces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hpm.plant.kinematics import workspace_margins
from hpm.plant.scenario import load_scenario
from hpm.systems.trajectories import PaperTrajectory

from ..output.files import atomic_write_json
from ..output.plots import pyplot, save_figure

__all__ = ["workspace_summary", "write_workspace_report"]


def workspace_summary(scenario, duration: float | None = None, samples: int = 1001) -> dict:
    from pydrake.systems.framework import DiagramBuilder

    from hpm.plant.multibody import add_rig_plant, static_equilibrium_forces

    duration = scenario.simulation.duration_s if duration is None else duration
    t = np.linspace(0.0, duration, samples)
    model = add_rig_plant(DiagramBuilder(), scenario.rig, scenario.simulation.time_step_s)
    context = model.plant.CreateDefaultContext()
    home = np.array(scenario.rig.support.home_pose, float)
    out = {"scenario": scenario.name, "duration_s": duration,
           "home_holding_force_N": static_equilibrium_forces(model, home, context).tolist(),
           "trajectories": {}}
    for number in (1, 2):
        q, _, _ = PaperTrajectory(number).evaluate(t)
        margins = workspace_margins(q, scenario.rig)
        forces = np.array([static_equilibrium_forces(model, qi, context) for qi in q[::50]])
        out["trajectories"][str(number)] = {
            "t_s": t.tolist(),
            "lengths_m": margins["lengths"].tolist(),
            "min_length_m": margins["lengths"].min(axis=0).tolist(),
            "max_length_m": margins["lengths"].max(axis=0).tolist(),
            "min_det_jacobian": float(margins["det_jacobian"].min()),
            "holding_force_range_N": [forces.min(axis=0).tolist(), forces.max(axis=0).tolist()],
        }
    return out


def write_workspace_report(scenario_path, out_dir) -> Path:
    plt = pyplot()
    scenario = load_scenario(scenario_path)
    summary = workspace_summary(scenario)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, (number, data) in zip(axes, summary["trajectories"].items()):
        lengths = np.array(data["lengths_m"]) * 1e3
        for i in range(3):
            ax.plot(data["t_s"], lengths[:, i], label=f"cylinder {i + 1}")
        ax.set_ylabel("desired length [mm]")
        ax.set_title(f"trajectory {number}")
        ax.legend(loc="upper left")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    save_figure(fig, out / f"workspace_{scenario.name}.png")
    plt.close(fig)
    brief = {k: v for k, v in summary.items() if k != "trajectories"}
    brief["trajectories"] = {n: {k: v for k, v in d.items() if k not in ("t_s", "lengths_m")}
                             for n, d in summary["trajectories"].items()}
    path = out / f"workspace_{scenario.name}.json"
    atomic_write_json(path, brief)
    return path
