"""The paper's tables and claims (Section 5, as read back from the published text), and verdicts computed from a run's IAE.

``tables[scenario][trajectory][controller] = [c1, c2, c3]`` in mm s.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PAPER_TABLE3", "PAPER_TABLE4_TEXT", "CLAIMS", "verdicts", "table_rows"]

# Table 3 (experiment 1), read back from the garbled text (Section 5, as read back from the published text).
PAPER_TABLE3 = {
    "1": {"velocity": [41.0597, 46.7235, 47.2582], "velocity_force": [39.8707, 43.7352, 24.9348]},
    "2": {"velocity": [162.8768, 202.9674, 88.6916], "velocity_force": [97.3378, 176.5577, 83.3361]},
}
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
    controllers = sorted(t["1"])
    out = {}
    per = {c: {"trajectory_1_mm_s": _total(t, "1", c), "trajectory_2_mm_s": _total(t, "2", c)}
           for c in controllers}
    holds = all(v["trajectory_2_mm_s"] > v["trajectory_1_mm_s"] for v in per.values())
    out["i"] = {"claim": CLAIMS["i"], "verdict": "holds" if holds else "fails", "evidence": per}

    reduction = {}
    for traj in ("1", "2"):
        a, b = _total(t, traj, "velocity"), _total(t, traj, "velocity_force")
        reduction[traj] = {"velocity_mm_s": a, "velocity_force_mm_s": b,
                           "relative_reduction": (a - b) / a}
    reduces = all(r["relative_reduction"] > 0 for r in reduction.values())
    more_on_fast = reduction["2"]["relative_reduction"] > reduction["1"]["relative_reduction"]
    out["ii"] = {"claim": CLAIMS["ii"],
                 "verdict": "holds" if reduces and more_on_fast else "fails",
                 "reduces_on_both": reduces, "more_on_trajectory_2": more_on_fast,
                 "evidence": reduction}

    ratios = {traj: (np.array(t[traj]["ccpm_force"]) / np.array(t[traj]["ccpm"])).tolist()
              for traj in ("1", "2")}
    flat = np.concatenate([ratios["1"], ratios["2"]])
    helps, hurts = bool(np.any(flat < 1.0)), bool(np.any(flat > 1.0))
    out["iii"] = {"claim": CLAIMS["iii"], "verdict": "holds" if helps and hurts else "fails",
                  "helps_somewhere": helps, "hurts_somewhere": hurts,
                  "evidence": {"ccpm_force_over_ccpm": ratios}}
    return out


def table_rows(tables_of_scenario: dict, controllers, with_paper: bool):
    """Rows (trajectory, controller, ours[3], paper[3] or None, ratio[3] or None)."""
    rows = []
    for traj in ("1", "2"):
        for controller in controllers:
            ours = list(tables_of_scenario[traj][controller])
            paper = PAPER_TABLE3.get(traj, {}).get(controller) if with_paper else None
            ratio = None if paper is None else [o / p for o, p in zip(ours, paper)]
            rows.append((traj, controller, ours, paper, ratio))
    return rows
