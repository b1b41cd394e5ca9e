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

import hashlib
import json
import re
import sys
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from hpm.diagrams.registry import controllers
from hpm.plant.errors import ScenarioError, excerpt
from hpm.plant.files import read_text_file
from hpm.plant.parameters import Scenario
from hpm.plant.scenario import (DEFAULT_SCENARIO, SCENARIO_DIR, load_scenario,
                                validate_duration, validate_scenario)
from hpm.systems.trajectories import PaperTrajectory

from ..errors import OutputError, ReproductionError
from ..execution.pool import run_cases
from ..fit.targets import load_targets
from ..output.files import (atomic_write_json, atomic_write_text, check_output_dir,
                            locked_folder, remove_partials)
from ..run.feasibility import run_warnings, trajectory_warnings
from ..run.folder import read_run, run_is_whole, write_run
from ..run.simulation import check_trajectory, simulate
from .claims import PAPER_TARGETS, verdicts
from .experiments import TRAJECTORIES, run_folder
from .report import write_report

__all__ = ["DEFAULT_SCENARIOS", "SUMMARY_FILES", "scenario_digest", "reproduce", "relation_checks"]

# The paper's rig as published, the rig fitted to its Table 3, and a
# hand-picked set of imperfections.
DEFAULT_SCENARIOS = (DEFAULT_SCENARIO, SCENARIO_DIR / "fitted.yaml", SCENARIO_DIR / "realistic.yaml")
SUMMARY_FILES = ("tables.json", "report.md", "report.html", "animation.html")


def scenario_digest(scenario: Scenario) -> str:
    return hashlib.sha256(yaml_dump_typed(scenario).encode()).hexdigest()[:16]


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


def reproduce(scenarios=None, out="results", *, duration: float | None = None,
              jobs: int | None = None, resume: bool = False, progress: bool | None = None,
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
    progress
        A progress bar on stderr; None: when it is a terminal.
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
    for scenario, run_duration in zip(loaded, durations):  # before any folder is made
        for trajectory in TRAJECTORIES:
            check_trajectory(PaperTrajectory(int(trajectory)), scenario, run_duration)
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
                folder = run_folder(out, scenario, controller, trajectory)
                if resume and _finished(folder, digest, run_duration):
                    continue
                cases.append((scenario, controller, trajectory, run_duration, folder, digest))
    try:
        run_cases(cases, _run_case_into, jobs=jobs, progress=progress)
    finally:  # workers stopped mid-write leave their temporary folders
        for scenario in loaded:
            remove_partials(out / scenario.name)
    tables, logs = _tables(out, loaded, durations)
    try:
        if progress or progress is None and sys.stderr.isatty():  # the figures take seconds
            print("writing the report, its figures and the animation ...", file=sys.stderr)
        write_report(out, loaded, tables, logs, animation=animation)
        # tables.json last: the reproduction is complete when it exists.
        atomic_write_json(out / "tables.json", tables)
    except BaseException:  # a signal or a full disk: no report of a half-written set
        for name in SUMMARY_FILES:
            (out / name).unlink(missing_ok=True)
        raise
    return tables


def _tables(out: Path, loaded, durations):
    """The reproduction's tables, read from its run folders, and their logs."""
    tables = {"duration_s": {}, "iae_mm_s": {}, "contour_iae_mm_s": {}, "warnings": []}
    logs = {}
    for scenario, run_duration in zip(loaded, durations):
        name = scenario.name
        tables["iae_mm_s"][name] = {t: {} for t in TRAJECTORIES}
        tables["contour_iae_mm_s"][name] = {t: {} for t in TRAJECTORIES}
        for trajectory in TRAJECTORIES:
            tables["warnings"] += trajectory_warnings(PaperTrajectory(int(trajectory)), scenario,
                                                      run_duration)
            for controller in controllers():
                folder = run_folder(out, scenario, controller, trajectory)
                metrics = json.loads((folder / "metrics.json").read_text())
                tables["iae_mm_s"][name][trajectory][controller] = metrics["iae_mm_s"]
                tables["contour_iae_mm_s"][name][trajectory][controller] = \
                    metrics["contour_iae_mm_s"]
                tables["duration_s"][name] = metrics["duration_s"]
                logs[name, trajectory, controller] = read_run(folder)
                tables["warnings"] += run_warnings(metrics, logs[name, trajectory, controller])
    names = [s.name for s in loaded]
    tables["verdicts"] = {name: verdicts(tables["iae_mm_s"][name]) for name in names}
    relations = load_targets(PAPER_TARGETS).relations
    tables["relations"] = {name: relation_checks(tables["iae_mm_s"][name], relations)
                           for name in names}
    return tables, logs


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
