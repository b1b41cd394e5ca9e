"""The main job: the paper's experiments on each scenario, its tables and
claims, figures, diagrams, a report and a 3-D animation.

Layout of the output folder::

    <out>/<scenario>/scenario.yaml           the scenario the runs used
    <out>/<scenario>/<controller>_<traj>/    log.csv, metrics.json, tracking.png
    <out>/figures/*.png  <out>/diagrams/*.svg
    <out>/tables.json  <out>/report.md  <out>/report.html  <out>/animation.html

Each run is written into a hidden ``.partial`` folder and renamed when whole,
so an interrupted reproduction leaves no run folder that looks complete;
``resume`` keeps the runs already finished, with all their files, for the
same scenario and duration. A folder holding another scenario's results is
never overwritten, and one reproduction at a time writes to an output folder
(a second is refused at once).
"""

from __future__ import annotations

import dataclasses as dc
import hashlib
import json
import re
import shutil
import sys
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from hpm.diagrams.registry import controller_entry, controllers
from hpm.plant.parameters import Scenario
from hpm.plant.scenario import (
    DEFAULT_SCENARIO,
    SCENARIO_DIR,
    ScenarioError,
    excerpt,
    load_scenario,
    read_text_file,
    validate_duration,
    validate_scenario,
)

from .claims import PAPER_TABLE3, PAPER_TABLE4_TEXT, verdicts
from .document import Document
from .experiments import TRAJECTORIES, run_cases
from .feasibility import run_warnings, trajectory_warnings
from .io import (
    OutputError,
    atomic_write_text,
    check_output_dir,
    locked_folder,
    remove_partials,
    strict_json,
)
from .outputs import run_is_whole, write_run
from .simulate import simulate

__all__ = ["DEFAULT_SCENARIOS", "scenario_digest", "reproduce", "assumptions", "ReproductionError"]

# The paper's rig as published, the rig fitted to its Table 3, and a
# hand-picked set of imperfections.
DEFAULT_SCENARIOS = (DEFAULT_SCENARIO, SCENARIO_DIR / "fitted.yaml", SCENARIO_DIR / "realistic.yaml")
# Table 4's statements as relations between runs, checked on every scenario.
RELATION_TARGETS = "paper_table3"
SUMMARY_FILES = ("tables.json", "report.md", "report.html", "animation.html")


def _label(controller: str) -> str:
    return controller_entry(controller).label


class ReproductionError(RuntimeError):
    """The output folder cannot take this reproduction."""


def scenario_digest(scenario: Scenario) -> str:
    return hashlib.sha256(yaml_dump_typed(scenario).encode()).hexdigest()[:16]


def _run_folder(out: Path, scenario: Scenario, controller: str, trajectory: str) -> Path:
    return out / scenario.name / f"{controller}_{trajectory}"


def _finished(folder: Path, digest: str, duration: float) -> bool:
    if not run_is_whole(folder):
        return False
    metrics = json.loads((folder / "metrics.json").read_text())
    return metrics.get("scenario_digest") == digest and metrics.get("duration_s") == duration


def _check_folder(out: Path, scenario: Scenario, digest: str) -> None:
    """Refuse ``out/<name>`` when it holds another scenario's results."""
    folder = out / scenario.name
    stamp = folder / "scenario.yaml"
    if stamp.exists() or stamp.is_symlink():
        text = read_text_file(stamp, field="scenario.yaml")
        match = re.search(r"^# digest: (\w+)", text, re.M)
        if match is None or match.group(1) != digest:
            raise ReproductionError(
                f"{folder} holds results of another scenario named '{scenario.name}' "
                f"(digest {match.group(1) if match else 'unknown'}, this one {digest}); "
                "choose another --out or remove that folder")


def _claim_folder(out: Path, scenario: Scenario, digest: str) -> None:
    """Mark ``out/<name>`` as this scenario's."""
    folder = out / scenario.name
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / "scenario.yaml", f"# digest: {digest}\n" + yaml_dump_typed(scenario))


def _run_case_into(case):
    """Worker: simulate one case and write it whole into its run folder."""
    scenario, controller, trajectory, duration, folder, digest = case
    log = simulate(controller, trajectory, scenario, duration)
    write_run(log, folder, extra={"scenario_digest": digest})
    return log


def assumptions() -> list[tuple[str, str]]:
    """(field, reason) for every ``ASSUMPTION`` in plant/parameters.py."""
    import hpm.plant.parameters as parameters

    lines = Path(parameters.__file__).read_text().splitlines()
    out, comment, cls = [], [], ""
    for line in lines:
        stripped = line.strip()
        if stripped.startswith("class "):
            cls = stripped.split()[1].split("(")[0].rstrip(":")
        if stripped.startswith("#"):
            comment.append(stripped.lstrip("# ").strip())
            continue
        field = re.match(r"(\w+): [\w\[\], |.]+ = ", stripped)
        text = " ".join(comment)
        if field and "ASSUMPTION" in text:
            reason = text[text.index("ASSUMPTION"):].removeprefix("ASSUMPTION").lstrip(": ")
            out.append((f"{cls}.{field.group(1)}", reason))
        comment = []
    for name, cls in vars(parameters).items():
        doc = " ".join((getattr(cls, "__doc__", None) or "").split()) if isinstance(cls, type) else ""
        if dc.is_dataclass(cls) and "ASSUMPTION" in doc:
            out.append((name, doc[doc.index("ASSUMPTION"):].removeprefix("ASSUMPTION").lstrip(": ")))
    return out


def reproduce(scenarios=None, out="results", *, duration: float | None = None,
              jobs: int | None = None, resume: bool = False, progress: bool = True,
              animation: bool = True) -> dict:
    """Run everything and write the report; returns ``tables``.

    Parameters
    ----------
    scenarios
        Scenarios or their files (default: paper, fitted and realistic).
    out
        The output folder; locked against a second writer while this runs.
    duration
        Simulated time per run [s] (default: each scenario's).
    jobs
        Parallel processes (default: the cores, at most 8).
    resume
        Keep the runs already finished whole for the same scenario and duration.
    """
    out = Path(out)
    # A Scenario made in code is checked too: its name becomes a folder.
    loaded = [validate_scenario(s, f"scenario '{excerpt(s.name)}'") if isinstance(s, Scenario)
              else load_scenario(s) for s in (scenarios or DEFAULT_SCENARIOS)]
    names = [s.name for s in loaded]
    if len(set(names)) != len(names):
        raise ScenarioError("--scenario", "name", names,
                            "each scenario of one reproduction needs its own name")
    if "" in names:
        raise ScenarioError("<scenario>", "name", "", "a reproduction's scenarios need names")
    durations = [validate_duration(s.simulation.duration_s if duration is None else duration, s)
                 for s in loaded]
    check_output_dir(out)
    # What the reproduction will write must not already be something else.
    for name in [*names, "figures", "diagrams"]:
        if (out / name).exists() and not (out / name).is_dir():
            raise OutputError(f"--out = {str(out)!r}: {out / name} exists and is not a folder")
    for name in SUMMARY_FILES:
        if (out / name).is_dir():
            raise OutputError(f"--out = {str(out)!r}: {out / name} is a folder")
    with locked_folder(out):
        return _reproduce_locked(loaded, durations, out, jobs=jobs, resume=resume,
                                 progress=progress, animation=animation)


def _reproduce_locked(loaded, durations, out: Path, *, jobs, resume, progress, animation):
    names = [s.name for s in loaded]
    digests = [scenario_digest(scenario) for scenario in loaded]
    for scenario, digest in zip(loaded, digests):
        _check_folder(out, scenario, digest)
    # Summaries of an earlier reproduction would look current while this one
    # runs: remove them first; they are written again at the end.
    for name in SUMMARY_FILES:
        (out / name).unlink(missing_ok=True)
    cases = []
    for scenario, digest, run_duration in zip(loaded, digests, durations):
        _claim_folder(out, scenario, digest)
        remove_partials(out / scenario.name)  # left by a killed reproduction
        for trajectory in TRAJECTORIES:
            for controller in controllers():
                folder = _run_folder(out, scenario, controller, trajectory)
                if resume and _finished(folder, digest, run_duration):
                    continue
                cases.append((scenario, controller, trajectory, run_duration, folder, digest))
    try:
        run_cases(cases, jobs=jobs, progress=progress, worker=_run_case_into)
    finally:  # workers stopped mid-write leave their temporary folders
        for scenario in loaded:
            remove_partials(out / scenario.name)

    tables = {"duration_s": {}, "iae_mm_s": {}, "contour_iae_mm_s": {}, "warnings": []}
    logs = {}
    from hpm.systems.trajectories import PaperTrajectory

    from .outputs import read_run

    for scenario, run_duration in zip(loaded, durations):
        name = scenario.name
        tables["iae_mm_s"][name] = {t: {} for t in TRAJECTORIES}
        tables["contour_iae_mm_s"][name] = {t: {} for t in TRAJECTORIES}
        for trajectory in TRAJECTORIES:
            tables["warnings"] += trajectory_warnings(PaperTrajectory(int(trajectory)), scenario,
                                                      run_duration)
            for controller in controllers():
                folder = _run_folder(out, scenario, controller, trajectory)
                metrics = json.loads((folder / "metrics.json").read_text())
                tables["iae_mm_s"][name][trajectory][controller] = metrics["iae_mm_s"]
                tables["contour_iae_mm_s"][name][trajectory][controller] = metrics["contour_iae_mm_s"]
                tables["duration_s"][name] = metrics["duration_s"]
                logs[name, trajectory, controller] = read_run(folder)
                tables["warnings"] += run_warnings(metrics, logs[name, trajectory, controller])
    tables["verdicts"] = {name: verdicts(tables["iae_mm_s"][name]) for name in names}
    from .targets import load_targets

    relations = load_targets(RELATION_TARGETS).relations
    tables["relations"] = {name: relation_checks(tables["iae_mm_s"][name], relations)
                           for name in names}
    try:
        if progress and sys.stderr.isatty():  # the figures and the animation take seconds
            print("writing the report, its figures and the animation ...", file=sys.stderr)
        _write_report(out, loaded, tables, logs, animation=animation)
        # tables.json last: the reproduction is complete when it exists.
        atomic_write_text(out / "tables.json", strict_json(tables))
    except BaseException:  # a signal or a full disk: no report of a half-written set
        for name in SUMMARY_FILES:
            (out / name).unlink(missing_ok=True)
        raise
    return tables


def relation_checks(iae: dict, relations) -> list[dict]:
    """``relations`` (Table 4's statements: those of ``targets/paper_table3.yaml``)
    judged on one scenario's ``iae[trajectory][controller]``."""
    runs = {(c, t): values for t, by_controller in iae.items()
            for c, values in by_controller.items()}
    checks = []
    for relation in relations:
        ratio = relation.ratio(runs)
        checks.append({"name": relation.name, "statement": relation.statement(),
                       "ratio": ratio, "holds": relation.holds(ratio),
                       "source": relation.source})
    return checks


def _fmt(values, digits=2):
    return [f"{v:.{digits}f}" for v in values]


def _write_report(out: Path, scenarios, tables, logs, *, animation: bool) -> None:
    from .figures import plot_contour, plot_strokes, plot_task_space

    figures, diagrams = out / "figures", out / "diagrams"
    figures.mkdir(exist_ok=True)
    diagrams.mkdir(exist_ok=True)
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
        name = scenario.name
        iae = tables["iae_mm_s"][name]
        doc.heading(f"Scenario '{name}'")
        doc.heading("Table 3: velocity control with and without computed force", 3)
        rows = []
        for traj in TRAJECTORIES:
            for controller in ("velocity", "velocity_force"):
                ours = iae[traj][controller]
                paper = PAPER_TABLE3[traj][controller]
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
            for controller in ("ccpm", "ccpm_force"):
                rows.append([traj, _label(controller), *_fmt(iae[traj][controller]),
                             f"{tables['contour_iae_mm_s'][name][traj][controller]:.2f}"])
            ratio = np.divide(iae[traj]["ccpm_force"], iae[traj]["ccpm"])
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
        for traj in TRAJECTORIES:
            runs = {c: logs[name, traj, c] for c in controllers()}
            for tag, pair in (("fig12", ("velocity", "velocity_force")),
                              ("fig13", ("ccpm", "ccpm_force"))):
                path = plot_strokes({c: runs[c] for c in pair},
                                    figures / f"{name}_{tag}_trajectory{traj}.png",
                                    f"{name}, trajectory {traj}: {_label(pair[0])} and {_label(pair[1])}")
                doc.image(path, f"Strokes and errors, trajectory {traj}, "
                                f"{_label(pair[0])} and {_label(pair[1])} (like Fig. "
                                f"{tag[-2:]})")
            doc.image(plot_task_space(runs, figures / f"{name}_task_trajectory{traj}.png",
                                      f"{name}, trajectory {traj}: task space"),
                      f"Task space z, alpha, beta, trajectory {traj}")
            doc.image(plot_contour(runs, figures / f"{name}_contour_trajectory{traj}.png",
                                   f"{name}, trajectory {traj}: contour and tracking error"),
                      f"Contour and tracking error, trajectory {traj}")
    if tables["warnings"]:
        doc.heading("Warnings")
        doc.paragraph("Runs that finished but could not do all that was asked: more than 5 % "
                      "of their samples with the valve command at its limit, or a cylinder on "
                      "an end stop.")
        doc.bullets(tables["warnings"])
    doc.heading("The control systems (Fig. 9) as the Drake Diagrams that ran")
    for controller in controllers():
        # The drawing kept by the run itself, not a diagram built again.
        path = diagrams / f"{controller}.svg"
        shutil.copyfile(_run_folder(out, scenarios[0], controller, TRAJECTORIES[0])
                        / "diagram.svg", path)
        doc.image(path, f"{_label(controller)}: diagram '{controller}'")
    if animation:
        from .animate import animate

        scenario = scenarios[0]
        duration = tables["duration_s"][scenario.name]
        animate("ccpm_force", "2", scenario, out / "animation.html", duration)
        doc.heading("Animation")
        doc.paragraph("Controller (d) on trajectory 2, scenario "
                      f"'{scenario.name}', with the desired (black) and actual (orange) paths of "
                      "the platform joints (drag to rotate).")
        doc.links([("animation.html", "animation.html")])
    doc.heading("Files")
    doc.paragraph("Each run's folder holds its log (log.csv), metrics (metrics.json), "
                  "tracking figure and the drawings of the Diagram that ran (diagram.svg, "
                  "diagram_drake.svg).")
    doc.links([(f"{s.name}: {_label(c)}, trajectory {t}",
                _run_folder(Path("."), s, c, t).as_posix() + "/")
               for s in scenarios for t in TRAJECTORIES for c in controllers()]
              + [(f"diagram of {_label(c)}", f"diagrams/{c}.svg") for c in controllers()])
    doc.heading("Assumptions the rig rests on")
    doc.bullets(f"{field}: {reason}" for field, reason in assumptions())
    for scenario in scenarios[1:]:
        doc.paragraph(f"Scenario '{scenario.name}' differs from the paper rig as set in "
                      f"scenarios/{scenario.name}.yaml.")
    atomic_write_text(out / "report.md", doc.markdown())
    atomic_write_text(out / "report.html", doc.html())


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
