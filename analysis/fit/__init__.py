"""Fitting the model's rig to measurements (``hpm fit``): targets files (what
was measured), candidates files (what may vary), the evaluation of candidate
rigs and their store (``evaluations.parquet``), the search, the
identifiability at the optimum, the ensemble of rigs consistent with the
fit, and the report."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".targets": ["load_targets", "select_targets", "Target", "Relation", "Targets", "Ratio",
                 "duration_free_ratios"],
    ".candidates": ["load_candidates", "Candidate", "Candidates"],
    ".problem": ["FitProblem", "FitSettings"],
    ".evaluation": ["CandidateEvaluation", "Evaluator", "EvaluationStore", "run_target",
                    "reading_iae_mm_s"],
    ".store": ["read_store"],
    ".ensemble": ["Ensemble", "summarise", "weighted_quantile"],
    ".identifiability": ["identifiability", "jacobian", "linearised_profile", "Identifiability"],
    ".search": ["fit", "FitResult", "search_reach", "CHECKPOINT", "EVALUATIONS"],
    ".progress": ["FitProgress"],
    ".report": ["write_fit", "fitted_yaml", "fit_summary", "FIT_FILES", "REPORT_FILES"],
})
