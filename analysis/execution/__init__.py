"""Where runs execute: the heap allocator a process starts on, worker
processes (an Executor forking a process per task, a list of cases run on
it, a Dask cluster) and the signals that stop them."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".allocator": ["describe", "environment", "plan", "version_text"],
    ".signals": ["Terminated", "stop_on_signals"],
    ".workers": ["default_jobs", "prepare_workers"],
    ".pool": ["run_cases", "simulate_case"],
    ".executors": ["ProcessExecutor", "DaskExecutor", "WorkerDied", "local_cluster",
                   "open_executor", "run_isolated"],
})
