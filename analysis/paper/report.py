"""The reproduction's report: ``report.md`` and the self-contained
``report.html`` with the paper's Tables 3 and 4 against this run, the claims
judged, the figures, the Diagrams that ran, the animation and the
assumptions the rig rests on."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hpm.diagrams.registry import controller_entry, controllers
from hpm.plant.parameters import Scenario
from hpm.plant.ranges import assumptions

from ..output.document import Document
from ..output.files import atomic_write_bytes, atomic_write_text
from ..run.figures import plot_contour, plot_strokes, plot_task_space
from .claims import PAPER_TABLE4_TEXT, paper_table3
from .experiments import TRAJECTORIES, paper_pairs, run_folder

__all__ = ["write_report"]


def _label(controller: str) -> str:
    return controller_entry(controller).label


def _fmt(values, digits=2):
    return [f"{v:.{digits}f}" for v in values]


def write_report(out: Path, scenarios, tables, logs, *, animation: bool) -> None:
    """``report.md`` and ``report.html`` in ``out``, the figures in
    ``out/figures``, the Diagrams that ran in ``out/diagrams``."""
    (out / "figures").mkdir(exist_ok=True)
    (out / "diagrams").mkdir(exist_ok=True)
    doc = Document("Force computation and continuous path tracking: reproduction", out)
    durations = ", ".join(f"{n}: {d:g} s" for n, d in tables["duration_s"].items())
    doc.paragraph("Every number below is computed by this run from its own simulations "
                  f"(durations {durations}); the paper's are its Table 3 (experiment 1), read "
                  "back from the published text. IAE is eq. 31, the sum of |e| * 10 ms per "
                  "cylinder, in mm s, with the tracking error e = l_ref - l: positive when a "
                  "cylinder is shorter than desired. Contour IAE is the same sum of the length "
                  "of the contour error, the vector from the measured lengths to the nearest "
                  "point of the desired link-space path.")
    for scenario in scenarios:
        _scenario_section(doc, out, scenario, tables, logs)
    if tables["warnings"]:
        doc.heading("Warnings")
        doc.paragraph("Runs that finished but could not do all that was asked: more than 5 % "
                      "of their samples with the valve command at its limit, or a cylinder on "
                      "an end stop.")
        doc.bullets(tables["warnings"])
    doc.heading("The control systems (Fig. 9) as the Drake Diagrams that ran")
    for controller in controllers():
        # The drawing kept by the run itself, not a diagram built again.
        path = out / "diagrams" / f"{controller}.svg"
        atomic_write_bytes(path, (run_folder(out, scenarios[0], controller, TRAJECTORIES[0])
                                  / "diagram.svg").read_bytes())
        doc.image(path, f"{_label(controller)}: diagram '{controller}'")
    if animation:
        _animation_section(doc, out, scenarios[0], tables)
    _files_section(doc, scenarios)
    doc.heading("Assumptions the rig rests on")
    doc.bullets(f"{field}: {reason}" for field, reason in assumptions(Scenario))
    for scenario in scenarios[1:]:
        doc.paragraph(f"Scenario '{scenario.name}' differs from the paper rig as set in "
                      f"scenarios/{scenario.name}.yaml.")
    atomic_write_text(out / "report.md", doc.markdown())
    atomic_write_text(out / "report.html", doc.html())


def _scenario_section(doc: Document, out: Path, scenario, tables, logs) -> None:
    name = scenario.name
    iae = tables["iae_mm_s"][name]
    without, with_ccpm = paper_pairs()
    doc.heading(f"Scenario '{name}'")
    doc.heading("Table 3: velocity control with and without computed force", 3)
    table3 = paper_table3()
    rows = []
    for traj in TRAJECTORIES:
        for controller in without:
            ours, paper = iae[traj][controller], table3[traj][controller]
            rows.append([traj, _label(controller), *_fmt(ours), *_fmt(paper, 1),
                         *_fmt(np.divide(ours, paper))])
    doc.table(["trajectory", "controller", "cyl 1", "cyl 2", "cyl 3", "paper 1", "paper 2",
               "paper 3", "ratio 1", "ratio 2", "ratio 3"], rows)
    doc.paragraph("cyl 1-3: this run's IAE per cylinder [mm s]; paper 1-3: the paper's "
                  "measured IAE; ratio 1-3: this run's over the paper's (1: the paper's "
                  "error; below 1: the model tracks better than the rig did).")
    doc.heading("Table 4: CCPM with and without computed force", 3)
    rows = []
    for traj in TRAJECTORIES:
        for controller in with_ccpm:
            rows.append([traj, _label(controller), *_fmt(iae[traj][controller]),
                         f"{tables['contour_iae_mm_s'][name][traj][controller]:.2f}"])
        ratio = np.divide(iae[traj][with_ccpm[1]], iae[traj][with_ccpm[0]])
        rows.append([traj, "(d) / (c)", *_fmt(ratio), ""])
    doc.table(["trajectory", "controller", "cyl 1", "cyl 2", "cyl 3", "contour IAE"], rows)
    doc.paragraph("cyl 1-3: IAE per cylinder, contour IAE [mm s]; (d) / (c): the IAE "
                  "with computed force over that without, per cylinder (below 1: "
                  "computed force helped). " + PAPER_TABLE4_TEXT)
    doc.heading("Contour error", 3)
    doc.table(["trajectory"] + [_label(c) for c in controllers()],
              [[traj] + _fmt([tables["contour_iae_mm_s"][name][traj][c] for c in controllers()])
               for traj in TRAJECTORIES])
    doc.heading("The paper's claims, judged on this run", 3)
    for key, v in tables["verdicts"][name].items():
        doc.verdict(key, v["claim"], v["verdict"], _claim_detail(key, v))
    doc.heading("Table 4's statements as relations, judged on this run", 3)
    doc.table(["relation", "statement", "this run", "holds", "the paper's words"],
              [[r["name"], r["statement"], f"{r['ratio']:.2f}",
                "yes" if r["holds"] else "no", r["source"]]
               for r in tables["relations"][name]])
    _figure_section(doc, out, name, logs)


def _figure_section(doc: Document, out: Path, name: str, logs) -> None:
    figures = out / "figures"
    for traj in TRAJECTORIES:
        runs = {c: logs[name, traj, c] for c in controllers()}
        for tag, pair in zip(("fig12", "fig13"), paper_pairs()):
            path = plot_strokes({c: runs[c] for c in pair},
                                figures / f"{name}_{tag}_trajectory{traj}.png",
                                f"{name}, trajectory {traj}: {_label(pair[0])} and "
                                f"{_label(pair[1])}")
            doc.image(path, f"Strokes and errors, trajectory {traj}, "
                            f"{_label(pair[0])} and {_label(pair[1])} (like Fig. {tag[-2:]})")
        doc.image(plot_task_space(runs, figures / f"{name}_task_trajectory{traj}.png",
                                  f"{name}, trajectory {traj}: task space"),
                  f"Task space z, alpha, beta, trajectory {traj}")
        doc.image(plot_contour(runs, figures / f"{name}_contour_trajectory{traj}.png",
                               f"{name}, trajectory {traj}: contour and tracking error"),
                  f"Contour and tracking error, trajectory {traj}")


def _animation_section(doc: Document, out: Path, scenario, tables) -> None:
    from ..run.animation import animate

    controller = paper_pairs()[1][1]
    animate(controller, "2", scenario, out / "animation.html",
            tables["duration_s"][scenario.name])
    doc.heading("Animation")
    doc.paragraph(f"Controller {_label(controller)} on trajectory 2, scenario "
                  f"'{scenario.name}', with the desired (black) and actual (orange) paths of "
                  "the platform joints (drag to rotate).")
    doc.links([("animation.html", "animation.html")])


def _files_section(doc: Document, scenarios) -> None:
    doc.heading("Files")
    doc.paragraph("Each run's folder holds its log (log.csv), metrics (metrics.json), "
                  "tracking figure and the drawings of the Diagram that ran (diagram.svg, "
                  "diagram_drake.svg).")
    doc.links([(f"{s.name}: {_label(c)}, trajectory {t}",
                run_folder(Path("."), s, c, t).as_posix() + "/")
               for s in scenarios for t in TRAJECTORIES for c in controllers()]
              + [(f"diagram of {_label(c)}", f"diagrams/{c}.svg") for c in controllers()])


def _claim_detail(key: str, v: dict) -> str:
    if key == "i":
        parts = [f"{_label(c)}: {e['trajectory_1_mm_s']:.1f} vs {e['trajectory_2_mm_s']:.1f}"
                 for c, e in v["evidence"].items()]
        return "Total IAE, trajectory 1 vs 2: " + "; ".join(parts) + "."
    if key == "ii":
        e = v["evidence"]
        return ("Total IAE reduction by computed force: trajectory 1 "
                f"{e['1']['relative_reduction']:.1%}, trajectory 2 "
                f"{e['2']['relative_reduction']:.1%}.")
    ratios = v["evidence"]["ccpm_force_over_ccpm"]
    return ("IAE ratio (d)/(c) per cylinder: trajectory 1 "
            + ", ".join(f"{r:.2f}" for r in ratios["1"]) + "; trajectory 2 "
            + ", ".join(f"{r:.2f}" for r in ratios["2"]) + ".")
