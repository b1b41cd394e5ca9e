"""The paper's reproduction (``hpm reproduce``): its experiments (every
controller on both trajectories), its Table 3 and claims, the tables judged
on each scenario, and the report."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".experiments": ["TRAJECTORIES", "grid_cases", "run_grid"],
    ".claims": ["paper_table3", "verdicts", "CLAIMS"],
    ".reproduction": ["reproduce", "DEFAULT_SCENARIOS", "scenario_digest", "relation_checks"],
})
