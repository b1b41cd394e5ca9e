"""The paper's experiments: every controller on both trajectories."""

from __future__ import annotations

from pathlib import Path

from hpm.diagrams.registry import controller_entry, controllers
from hpm.diagrams.variants import CONTROLLERS
from hpm.plant.parameters import Scenario

from ..execution.pool import run_cases, simulate_case

__all__ = ["TRAJECTORIES", "paper_pairs", "grid_cases", "run_grid", "run_folder"]

TRAJECTORIES = ("1", "2")


def paper_pairs() -> tuple[tuple[str, str], tuple[str, str]]:
    """The paper's controllers in its two experiments, each without and with
    computed force: ``((a), (b))`` without the CCPM, ``((c), (d))`` with it."""
    def pair(ccpm: bool):
        return tuple(c for c in CONTROLLERS if controller_entry(c).has("ccpm") == ccpm)

    return pair(False), pair(True)


def grid_cases(scenario: Scenario, duration: float | None = None):
    """(scenario, controller, trajectory, duration) of every registered
    controller on both trajectories (the paper's eight runs and any more)."""
    return [(scenario, controller, trajectory, duration)
            for trajectory in TRAJECTORIES for controller in controllers()]


def run_grid(scenario: Scenario, *, duration: float | None = None, jobs: int | None = None,
             progress: bool = False) -> dict:
    """The eight runs of ``scenario``: ``{(controller, trajectory): RunLog}``."""
    cases = grid_cases(scenario, duration)
    logs = run_cases(cases, simulate_case, jobs=jobs, progress=progress)
    return {(case[1], case[2]): log for case, log in zip(cases, logs)}


def run_folder(out: Path, scenario: Scenario, controller: str, trajectory: str) -> Path:
    """The folder of one run of the reproduction in ``out``."""
    return out / scenario.name / f"{controller}_{trajectory}"
