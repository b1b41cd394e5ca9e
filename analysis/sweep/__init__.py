"""Sweeps and Monte Carlo: sweep files (a base scenario, the parameters to
vary and how), the engine that runs them on any executor, the results table
(one Parquet row per run) and its summary."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".spec": ["load_sweep", "SweepSpec", "Parameter", "Run", "DISTRIBUTIONS"],
    ".engine": ["sweep", "run_batch"],
    ".results": ["read_results", "read_table", "results_equal", "RESULTS", "PARTIAL", "STATUSES",
                 "TIMING_COLUMNS", "ID_COLUMNS"],
    ".summary": ["write_summary", "sensitivity", "quantiles"],
})
