"""The paper's tables and claims (Section 5, as read back from the published
text), and verdicts computed from a run's IAE.

Table 3 is read from ``targets/paper_table3.yaml``, the file ``hpm fit``
matches: ``paper_table3()[trajectory][controller] = [c1, c2, c3]`` in mm s,
as the reproduction's ``tables[scenario][trajectory][controller]``.
"""

from __future__ import annotations

import functools

import numpy as np

from ..fit.targets import load_targets
from .experiments import paper_pairs

__all__ = ["PAPER_TARGETS", "paper_table3", "PAPER_TABLE4_TEXT", "CLAIMS", "verdicts"]

# The paper's measurements as targets: Table 3 and Table 4's relations.
PAPER_TARGETS = "paper_table3"


@functools.cache
def paper_table3() -> dict:
    """Table 3 (experiment 1): ``{trajectory: {controller: [c1, c2, c3]}}`` [mm s]."""
    table: dict = {}
    for t in load_targets(PAPER_TARGETS).values:
        if t.kind == "iae":
            row = table.setdefault(t.trajectory, {}).setdefault(t.controller, [None] * 3)
            row[t.cylinder - 1] = t.value
    return table
PAPER_TABLE4_TEXT = ("Table 4 (controllers c and d) is lost from the text; it says that on "
                     "trajectory 1 force computation under CCPM improved cylinder 1 markedly "
                     "while cylinders 2 and 3 got worse (cylinder 3: 1.86 times), and that on "
                     "trajectory 2 it gave a mild improvement.")

CLAIMS = {
    "i": "Trajectory 2 errors exceed trajectory 1 errors.",
    "ii": "Force computation reduces the tracking error, more so on the faster trajectory.",
    "iii": "With CCPM, force computation may help or hurt depending on the trajectory.",
}


def _total(tables, trajectory, controller) -> float:
    return float(np.sum(tables[trajectory][controller]))


def verdicts(tables_of_scenario: dict) -> dict:
    """Each claim's verdict (``holds``/``fails``) with the numbers it rests on.

    (i) for every controller, total IAE of trajectory 2 > trajectory 1;
    (ii) velocity_force < velocity in total IAE on both trajectories, and the
    relative reduction is larger on trajectory 2;
    (iii) under CCPM the computed force lowers the IAE of some cylinder and
    raises that of another (on one trajectory or across the two).
    """
    t = tables_of_scenario
    without, with_ccpm = paper_pairs()
    controllers = sorted(t["1"])
    out = {}
    per = {c: {"trajectory_1_mm_s": _total(t, "1", c), "trajectory_2_mm_s": _total(t, "2", c)}
           for c in controllers}
    holds = all(v["trajectory_2_mm_s"] > v["trajectory_1_mm_s"] for v in per.values())
    out["i"] = {"claim": CLAIMS["i"], "verdict": "holds" if holds else "fails", "evidence": per}

    reduction = {}
    for traj in ("1", "2"):
        a, b = (_total(t, traj, c) for c in without)
        reduction[traj] = {"velocity_mm_s": a, "velocity_force_mm_s": b,
                           "relative_reduction": (a - b) / a}
    reduces = all(r["relative_reduction"] > 0 for r in reduction.values())
    more_on_fast = reduction["2"]["relative_reduction"] > reduction["1"]["relative_reduction"]
    out["ii"] = {"claim": CLAIMS["ii"],
                 "verdict": "holds" if reduces and more_on_fast else "fails",
                 "reduces_on_both": reduces, "more_on_trajectory_2": more_on_fast,
                 "evidence": reduction}

    ratios = {traj: (np.array(t[traj][with_ccpm[1]]) / np.array(t[traj][with_ccpm[0]])).tolist()
              for traj in ("1", "2")}
    flat = np.concatenate([ratios["1"], ratios["2"]])
    helps, hurts = bool(np.any(flat < 1.0)), bool(np.any(flat > 1.0))
    out["iii"] = {"claim": CLAIMS["iii"], "verdict": "holds" if helps and hurts else "fails",
                  "helps_somewhere": helps, "hurts_somewhere": hurts,
                  "evidence": {"ccpm_force_over_ccpm": ratios}}
    return out
