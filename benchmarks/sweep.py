"""Sweep throughput and memory: runs of 10 s of the default rig on local
processes (1 and 2 workers) and on a Dask LocalCluster of 2 workers.

    python benchmarks/sweep.py                 # the full benchmark: 1000 runs
    python benchmarks/sweep.py --runs 40       # a reduced one, to check the script

The sweep varies the payload and the controller's calibration constants of
the default rig (``paper``) around their values, so every run differs while
each has the default rig's structure and cost; every controller runs on both
trajectories. Targets: ``--runs`` runs with 2 workers in at most 12 minutes
(8 on the allocator ``hpm`` starts on);
2 workers at least 1.8x the throughput of 1; Dask within 10 % of the process
pool; every worker process under 1 GiB at its peak. Beside them, two
independent one-worker sweeps run side by side in their own processes: what
this machine gives two workers at once, against which the pool's two
workers are measured too. Results go to
``benchmarks/sweep_results.json``; the figures and their history to
``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent

SWEEP = {
    "name": "bench",
    "scenario": "paper",
    "parameters": {
        "rig.payload.mass_kg": {"distribution": "uniform", "low": -0.1, "high": 0.1,
                                "relative": True},
        **{f"controller.k{n}_{unit}[{i}]": {"distribution": "normal", "std": 0.03,
                                             "low": -0.06, "high": 0.06, "relative": True}
           for n, unit in ((1, "V_per_mm_s"), (2, "V_per_N")) for i in range(3)},
    },
    "controllers": ["velocity", "velocity_force", "ccpm", "ccpm_force"],
    "trajectories": [1, 2],
    "duration_s": 10.0,
    "seed": 1,
}


def _sweep_file(folder: Path, name: str, runs: int) -> Path:
    """The benchmark's sweep with ``runs`` runs (eight a sample), as a file."""
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump({**SWEEP, "samples": math.ceil(runs / 8)}))
    return path


def _children_cpu_s() -> float:
    """CPU time of every child process ended and waited for so far [s]."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _phase(open_executor, spec, runs: int, out: Path, during=None) -> dict:
    """:func:`_timed` on the executor ``open_executor()`` opens, with the CPU
    per run of every process it started (start-up included);
    ``during(executor)`` adds figures read before it closes."""
    cpu = _children_cpu_s()
    with open_executor() as executor:
        timing = _timed(spec, executor, runs, out)
        if during is not None:
            timing.update(during(executor))
    timing["cpu_s_per_run"] = (_children_cpu_s() - cpu) / runs
    return timing


def _timed(spec, executor, runs: int, out: Path) -> dict:
    from hpm.analysis.sweep.engine import sweep

    start = time.perf_counter()
    table = sweep(spec, executor, out=out, progress=True, summary=False)
    wall = time.perf_counter() - start
    rows = table.to_pylist()[:runs]
    assert len(rows) == runs, (len(rows), runs)
    failed = sum(r["status"] != "ok" for r in rows)
    return {
        "runs": len(rows),
        "failed": failed,
        "wall_s": wall,
        "runs_per_s": len(rows) / wall,
        "run_wall_median_s": sorted(r["wall_time_s"] for r in rows)[len(rows) // 2],
        "worker_peak_rss_MiB": max(r["worker_peak_rss_MiB"] for r in rows),
    }


def _combined(halves: list) -> dict:
    """The halves of one worker's timing as one (medians of all their runs
    are not kept, so the run median is the halves' mean)."""
    runs = sum(h["runs"] for h in halves)
    wall = sum(h["wall_s"] for h in halves)
    return {"runs": runs, "failed": sum(h["failed"] for h in halves), "wall_s": wall,
            "runs_per_s": runs / wall,
            "run_wall_median_s": float(np.mean([h["run_wall_median_s"] for h in halves])),
            "worker_peak_rss_MiB": max(h["worker_peak_rss_MiB"] for h in halves),
            "cpu_s_per_run": sum(h["cpu_s_per_run"] * h["runs"] for h in halves) / runs,
            "halves": halves}


def _single_worker_side(spec_path: str, out: str) -> int:
    """One side of the paired single workers: load the sweep, wait for the
    parent's go on stdin, run it on one worker, print the timing as JSON."""
    from hpm.analysis.execution.executors import ProcessExecutor
    from hpm.analysis.sweep.spec import load_sweep

    import hpm.analysis.sweep.engine  # noqa: F401  (imported before the go, as in the parent)

    spec = load_sweep(spec_path)
    runs = spec.samples * len(spec.controllers) * len(spec.trajectories)
    print("ready", flush=True)
    sys.stdin.readline()
    print(json.dumps(_phase(lambda: ProcessExecutor(1), spec, runs, Path(out))))
    return 0


def _paired_single_workers(path: Path, folder: Path) -> dict:
    """Two independent one-worker sweeps of the sweep file ``path`` side by
    side, each in its own process (no shared pool, parent or scheduler): what
    the machine gives two such workers at once, the ceiling for a two-worker
    engine."""
    import subprocess

    command = [sys.executable, "-m", "hpm.analysis.cli.launch", str(Path(__file__).resolve()),
               "--single-worker-side", str(path)]
    sides = [subprocess.Popen(command + [str(folder / f"paired_{i}")], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True) for i in (0, 1)]
    for side in sides:  # both have imported the project and wait for the go
        if side.stdout.readline().strip() != "ready":
            raise RuntimeError("a paired single worker did not start")
    start = time.perf_counter()
    for side in sides:
        side.stdin.write("go\n")
        side.stdin.flush()
    outputs = [side.communicate()[0] for side in sides]
    wall = time.perf_counter() - start
    if any(side.returncode for side in sides):
        raise RuntimeError(f"a paired single worker failed: {outputs}")
    timings = [json.loads(out.strip().splitlines()[-1]) for out in outputs]
    total = sum(t["runs"] for t in timings)
    return {"runs": total, "wall_s": wall, "runs_per_s": total / wall,
            "cpu_s_per_run": sum(t["cpu_s_per_run"] * t["runs"] for t in timings) / total,
            "sides": timings}


def _dask_worker_rss(client) -> float:
    import psutil

    return max(client.run(lambda: psutil.Process().memory_info().rss / 2**20).values())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs with 2 workers and on Dask")
    parser.add_argument("--single-runs", type=int, default=None,
                        help="runs with 1 worker, half before and half after the 2 workers "
                             "(default: a tenth of --runs, at least 16)")
    parser.add_argument("--out", default=str(HERE / "sweep_results.json"))
    parser.add_argument("--single-worker-side", nargs=2, metavar=("SWEEP", "OUT"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.single_worker_side:
        return _single_worker_side(*args.single_worker_side)
    single = args.single_runs or max(16, args.runs // 10)
    runs = math.ceil(args.runs / 8) * 8
    half = math.ceil(single / 16) * 8  # runs in each half of the one-worker timing

    from hpm.analysis.execution.executors import ProcessExecutor, local_cluster
    from hpm.analysis.sweep.spec import load_sweep

    results = {"machine": {"cores": len(os.sched_getaffinity(0)), "python": platform.python_version(),
                           "load_average_at_start": os.getloadavg()}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec = load_sweep(_sweep_file(tmp, "bench", runs))
        spec_single = spec.with_options(samples=half // 8)
        # CPU per run (all processes, start-up included) is what a loaded
        # machine changes least: wall times on a shared one are not figures.
        # One worker is timed in two halves, before and after the two
        # workers (A B A): a machine that drifts over the benchmark moves
        # both sides of the 2-over-1 ratio alike.
        first = _phase(lambda: ProcessExecutor(1), spec_single, half, tmp / "p1_0")
        results["processes_2"] = _phase(lambda: ProcessExecutor(2), spec, runs, tmp / "p2")
        second = _phase(lambda: ProcessExecutor(1), spec_single, half, tmp / "p1_1")
        results["processes_1"] = _combined([first, second])
        results["paired_single_workers"] = _paired_single_workers(
            _sweep_file(tmp, "paired", half), tmp)
        results["dask_2"] = _phase(
            lambda: local_cluster(2), spec, runs, tmp / "dask",
            during=lambda executor: {"dask_worker_rss_MiB": _dask_worker_rss(executor.client)})
    p1, p2, dk = results["processes_1"], results["processes_2"], results["dask_2"]
    minutes_per_1000 = p2["wall_s"] / p2["runs"] * 1000 / 60
    results["load_average_at_end"] = os.getloadavg()
    results["targets"] = {
        "minutes_for_1000_runs_2_workers": minutes_per_1000,
        "within_12_minutes": minutes_per_1000 <= 12.0,
        "within_8_minutes": minutes_per_1000 <= 8.0,
        "speedup_2_over_1": p2["runs_per_s"] / p1["runs_per_s"],
        "speedup_at_least_1.8": p2["runs_per_s"] / p1["runs_per_s"] >= 1.8,
        # What the machine allows two workers: two independent ones side by side.
        "paired_single_workers_over_1": results["paired_single_workers"]["runs_per_s"]
        / p1["runs_per_s"],
        "processes_2_over_paired_single_workers": p2["runs_per_s"]
        / results["paired_single_workers"]["runs_per_s"],
        "dask_over_processes": dk["runs_per_s"] / p2["runs_per_s"],
        "dask_within_10_percent": dk["runs_per_s"] >= 0.9 * p2["runs_per_s"],
        "dask_cpu_per_run_over_processes": dk["cpu_s_per_run"] / p2["cpu_s_per_run"],
        "peak_worker_MiB": max(p1["worker_peak_rss_MiB"], p2["worker_peak_rss_MiB"],
                               dk["worker_peak_rss_MiB"], dk["dask_worker_rss_MiB"]),
        "workers_under_1_GiB": max(p1["worker_peak_rss_MiB"], p2["worker_peak_rss_MiB"],
                                   dk["worker_peak_rss_MiB"], dk["dask_worker_rss_MiB"]) < 1024,
    }
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    json.dump(results, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
