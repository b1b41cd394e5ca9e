"""What ``hpm tune`` writes: ``tuned.yaml`` (the nominal scenario with the
tuned gains, last, so that a folder holding it holds a whole tuning),
``tuning.json``, ``report.md`` and ``pareto.png``."""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

from hpm.diagrams.registry import controller_entry

from ..output.files import atomic_write_json, atomic_write_text, json_ready
from ..output.plots import pyplot, save_figure
from .tuning import MarginBounds, TuneResult, labelled, pareto_front

__all__ = ["write_tuning"]


def _pareto_figure(result: TuneResult, path: Path):
    plt = pyplot()
    points = [ev for ev in result.history if ev.feasible]
    front = pareto_front(result.history)
    fig, ax = plt.subplots(figsize=(7, 5))
    if points:
        scatter = ax.scatter([p.tracking_iae_mm_s for p in points],
                             [p.contour_iae_mm_s for p in points],
                             c=[p.valve_effort_V for p in points], cmap="viridis", s=18)
        fig.colorbar(scatter, ax=ax, label="valve effort, RMS command [V]")
    ax.scatter([p.tracking_iae_mm_s for p in front], [p.contour_iae_mm_s for p in front],
               facecolors="none", edgecolors="k", s=60, label="Pareto front (3 objectives)")
    default_label = "default" if result.default.feasible else "default (outside the bounds)"
    for ev, marker, label in ((result.default, "s", default_label), (result.best, "*", "tuned")):
        ax.scatter([ev.tracking_iae_mm_s], [ev.contour_iae_mm_s], marker=marker, s=140,
                   color="tab:red", edgecolors="k", label=label, zorder=3)
    ax.set_xlabel("tracking IAE, mean of cylinders [mm s]")
    ax.set_ylabel("contour IAE [mm s]")
    ax.set_title(f"{result.controller} on trajectory {result.trajectory}: feasible candidates")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _report(result: TuneResult) -> str:
    s = result.settings
    d, b = result.default, result.best
    robust = result.robust
    if robust is None:
        what = (f"Objective: {s.tracking_weight:g} x mean tracking IAE + {s.contour_weight:g} x "
                "contour IAE [mm s], one run per candidate")
        rigs = f"on the rig '{result.scenario.name}'"
    else:
        what = (f"Objective: mean + 1 standard deviation (ddof 1) over {robust.samples} "
                f"Monte-Carlo samples of sweep '{robust.name}' (seed {robust.seed}, the same "
                f"samples for every candidate) of {s.tracking_weight:g} x mean tracking IAE + "
                f"{s.contour_weight:g} x contour IAE [mm s]")
        rigs = f"on the samples of '{robust.name}' (base scenario '{robust.scenario_name}')"
    bounds = result.bounds or MarginBounds(s.min_gain_margin_db, s.min_phase_margin_deg)
    poses = result.checked.get("tuned", {}).get("poses", s.margin_poses)
    lines = [f"# Tuning: {result.controller} on trajectory {result.trajectory} "
             f"({result.scenario.name})", "",
             f"{what}. Runs of {result.duration_s:g} s {rigs}; saturated share <= "
             f"{s.max_saturated_share:.0%}{' on the nominal rig' if robust else ''}. "
             f"Differential evolution, seed {s.seed}, {len(result.history)} candidates.", "",
             f"Margin bounds used: gain margin >= {bounds.gain_margin_db:.2f} dB, phase margin "
             f">= {bounds.phase_margin_deg:.2f} deg ({bounds.reason}"
             + ("" if bounds.reason == "as asked" else
                f"; asked {s.min_gain_margin_db:g} dB, {s.min_phase_margin_deg:g} deg")
             + "), for every cylinder's loop (broken at its valve command, the others closed) "
             f"on the nominal rig '{result.scenario.name}' at {poses} path points"
             + (", the contour error linearised about the path's tangent at each."
                if controller_entry(result.controller).has("ccpm") else "."), "",
             "| | " + " | ".join(d.gains) + " | objective | tracking IAE | contour IAE | "
             "GM [dB] | PM [deg] | saturated | feasible |",
             "|---|" + "---|" * (len(d.gains) + 7)]
    lines += _gain_rows(result)
    if result.checked:
        lines += ["", "Worst margins along the path: " + "; ".join(
            f"{label} {v['gain_margin_db']:.2f} dB at {v['gain_margin_time_s']:.2f} s, "
            f"{v['phase_margin_deg']:.2f} deg at {v['phase_margin_time_s']:.2f} s"
            for label, v in result.checked.items()) + "."]
        lines += ["", "Each cylinder's worst margins along the path (cylinder 1 first): " + "; ".join(
            f"{label} GM {_listed(v['gain_margin_db_per_leg'])} dB, PM "
            f"{_listed(v['phase_margin_deg_per_leg'])} deg"
            for label, v in result.checked.items()) + "."]
    if robust is not None:
        lines += ["", f"Objective over the samples, mean + std: default {d.objective_mean:.2f} + "
                  f"{d.objective_std:.2f}, tuned {b.objective_mean:.2f} + {b.objective_std:.2f}."]
    if result.reverted:
        lines += ["", f"Gain changes of the search's best that bought less than "
                  f"{s.revert_tolerance:.1%} of its objective went back to their defaults "
                  "(one at a time, cheapest first, the bounds kept): " + ", ".join(
                      f"{gain} (objective {value:.3f})" for gain, value in result.reverted)
                  + "."]
    if b is d:
        lines += ["", "No candidate within the bounds beat the defaults: they stand."
                  if not result.reverted else "The tuned gains are the defaults."]
    lines += ["", f"Held-out runs (same objective, {rigs}):", "",
              "| trajectory | default | tuned | change |", "|---|---|---|---|"]
    lines += [f"| {row['trajectory']} | {row['default'].objective:.2f} | "
              f"{row['tuned'].objective:.2f} | {row['change']:+.1%} |" for row in result.held_out]
    return "\n".join(lines) + "\n"


def _listed(values) -> str:
    return "[" + ", ".join(f"{v:.1f}" for v in values) + "]"


def _gain_rows(result: TuneResult) -> list:
    """One table row per labelled gain set: its gains, figures and margins."""
    rows = []
    for label, ev in labelled(result):
        c = result.checked.get(label, {})
        gm, pm = c.get("gain_margin_db", ev.gain_margin_db), c.get("phase_margin_deg",
                                                                    ev.phase_margin_deg)
        rows.append(f"| {label} | " + " | ".join(f"{v:.4g}" for v in ev.gains.values())
                    + f" | {ev.objective:.2f} | {ev.tracking_iae_mm_s:.2f} | "
                    f"{ev.contour_iae_mm_s:.2f} | {gm:.1f} | {pm:.1f} | "
                    f"{ev.saturated_share:.1%} | {'yes' if ev.feasible else 'no'} |")
    return rows


def write_tuning(result: TuneResult, out) -> dict:
    """``out/pareto.png``, ``out/tuning.json``, ``out/report.md`` and, last,
    ``out/tuned.yaml`` (the nominal scenario with the tuned gains): a folder
    holding ``tuned.yaml`` holds a whole tuning. Returns the JSON's content."""
    from pydrake.common.yaml import yaml_dump_typed

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tuned.yaml").unlink(missing_ok=True)  # an earlier tuning's, until this one is whole
    tuned = result.tuned_scenario()
    tuned = dc.replace(tuned, name=f"{result.scenario.name}_tuned_{result.controller}")
    _pareto_figure(result, out / "pareto.png")
    content = {
        "controller": result.controller,
        "trajectory": result.trajectory,
        "scenario": result.scenario.name,
        "settings": dc.asdict(result.settings),
        "duration_s": result.duration_s,
        "robust": None if result.robust is None else {
            "sweep": result.robust.name, "source": result.robust.source,
            "samples": result.robust.samples, "seed": result.robust.seed,
            "scenario": result.robust.scenario_name,
            "parameters": [p.key for p in result.robust.parameters],
            "objective": "mean + 1 std (ddof 1) of the samples' objectives",
            "margins": f"on the nominal rig '{result.scenario.name}'"},
        "default": dc.asdict(result.default),
        "tuned": dc.asdict(result.best),
        "searched": None if result.searched is None else dc.asdict(result.searched),
        "reverted": [{"gain": gain, "objective": value} for gain, value in result.reverted],
        "margin_bounds": None if result.bounds is None else dc.asdict(result.bounds),
        "checked_margins": result.checked,
        "pareto_front": [dc.asdict(ev) for ev in pareto_front(result.history)],
        "held_out": [{"trajectory": row["trajectory"], "default": dc.asdict(row["default"]),
                      "tuned": dc.asdict(row["tuned"]),
                      "change": row["change"]}
                     for row in result.held_out],
        "candidates": [dc.asdict(ev) for ev in result.history],
    }
    content = json_ready(content)
    atomic_write_json(out / "tuning.json", content)
    atomic_write_text(out / "report.md", _report(result))
    # Last: a folder with tuned.yaml is a whole tuning.
    atomic_write_text(out / "tuned.yaml", yaml_dump_typed(tuned))
    return content
