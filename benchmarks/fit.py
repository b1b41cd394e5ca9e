"""The fit of the model to the paper's Table 3 on velocity control (a), its
ensemble's intervals for what it holds out, and what the eq. 30 calibration
costs in it.

    python -m hpm.analysis.cli.launch benchmarks/fit.py                    # the benchmark: budget 300
    python -m hpm.analysis.cli.launch benchmarks/fit.py --fit-on a,b       # calibration held out
    python -m hpm.analysis.cli.launch benchmarks/fit.py --plant multibody  # on the MultibodyPlant
    python -m hpm.analysis.cli.launch benchmarks/fit.py --budget 80        # a short fit
    python -m hpm.analysis.cli.launch benchmarks/fit.py --calibration 8    # short calibration runs
                                                                       # against full ones

The fit is ``hpm fit --targets paper_table3 --fit-on a`` (the six IAE values
of controller (a) on both trajectories, the shipped candidates; with
``--plant reduced``, the default, on the compiled reduced plant, written to
the fit folder as ``candidates_reduced.yaml``) on 2 local workers, then the
ensemble the targets file asks for. Target: at most 60 minutes on the
2-core machine. Reported: the evaluations (optimiser, analysis, ensemble),
wall time and CPU time per evaluation, the share of a worker's time spent in
the calibration, every residual, the ensemble's size and effective size,
each held-out value's interval and whether the measured value is inside, and
whether the intervals hold the values of the rigs in ``--compare`` (default
the shipped ``scenarios/fitted.yaml``'s, from ``docs/fit/2026-12-15/ab/fit.json``, and
the earlier fit on (a), ``docs/fit/2026-12-15/a/fit.json``), run here as the targets read.

``--calibration N`` draws N candidate rigs (seeded, uniform over the
candidates' bounds), calibrates each with full runs (1 s, slope from 0.3 s)
and with the candidates file's short ones, and compares the constants and
the IAE of (a) on both trajectories run with each. Results go to
``benchmarks/fit_results.json``; the figures and their history to
``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FULL_CALIBRATION = (1.0, 0.3)  # run_calibration's own defaults [s]


def _cpu_s() -> float:
    """CPU time of this process and of its ended children [s]."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def reduced_candidates(out: Path) -> Path:
    """The shipped candidates on the compiled reduced plant, written to ``out``."""
    from hpm.analysis.fit.reading import TARGETS_DIR

    text = (TARGETS_DIR / "candidates.yaml").read_text()
    marker = "set:\n"
    head, tail = text.split(marker, 1)
    path = out / "candidates_reduced.yaml"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(head + marker + "  # The compiled reduced plant (plant/reduced.py): the "
                    "MultibodyPlant's IAE within 6e-5\n  # relative on the stored runs, about "
                    "9x faster.\n  simulation.plant: !ReducedPlant {}\n" + tail)
    return path


def compare_rigs(problem, executor, tables: dict, paths) -> list:
    """Each rig of ``paths`` (fit.json files: their fitted parameters) run on
    every run a measured value reads, as the targets read, and whether the
    intervals of ``tables`` (:func:`hpm.analysis.fit.tables.store_tables` of
    the fit) hold its values."""
    from hpm.analysis.fit.evaluation import Evaluator

    intervals = {("ratio:" if r["kind"] == "ratio" else "value:") + r["label"]: r
                 for r in tables.get("predictions_table", [])}
    out = []
    for path in paths:
        fitted = {p["key"]: p["value"] for p in json.loads(Path(path).read_text())["parameters"]}
        values = {k: fitted[k] for k in problem.names if k in fitted}
        (ev,) = Evaluator(problem, executor)([values], problem.value_runs)
        rows = []
        for column, v in problem.model_values(ev).items():
            s = intervals.get(column)
            if s is None:
                continue
            rows.append({"value": column, "rig": v, "fitted": s["fitted"],
                         "low": s["low"], "high": s["high"],
                         "predictive_low": s["predictive_low"],
                         "predictive_high": s["predictive_high"],
                         "inside_rigs": bool(s["low"] <= v <= s["high"]),
                         "inside": bool(s["predictive_low"] <= v <= s["predictive_high"])})
        out.append({"rig": str(path), "failures": {str(k): v for k, v in ev.failures.items()},
                    "values": rows})
    return out


def compare_fit(out: Path, fit_on: str, jobs: int, compare) -> list:
    """:func:`compare_rigs` against the ensemble of the whole fit in ``out``."""
    from hpm.analysis.execution.executors import open_executor
    from hpm.analysis.fit.candidates import load_candidates
    from hpm.analysis.fit.problem import FitProblem
    from hpm.analysis.fit.search import EVALUATIONS
    from hpm.analysis.fit.tables import store_tables
    from hpm.analysis.fit.targets import load_targets

    problem = FitProblem(load_targets("paper_table3"),
                         load_candidates(out / "candidates_reduced.yaml"), fit_on)
    with open_executor(jobs=jobs) as executor:
        return compare_rigs(problem, executor, store_tables(out / EVALUATIONS), compare)


def bench_fit(budget: int, jobs: int, seed: int, out: Path, problem=None, fit_on: str = "a",
              plant: str = "reduced", compare=(), ensemble: int | None = None,
              resume: bool = False) -> dict:
    """The fit on ``fit_on`` (``problem``: a FitProblem, default the shipped
    candidates on ``plant``), timed, with its ensemble."""
    from hpm.analysis.fit.search import EVALUATIONS, fit
    from hpm.analysis.fit.problem import FitProblem, FitSettings
    from hpm.analysis.fit.report import write_fit
    from hpm.analysis.fit.store import read_store
    from hpm.analysis.execution.executors import open_executor
    from hpm.analysis.fit.candidates import load_candidates
    from hpm.analysis.fit.targets import load_targets

    if problem is None:
        candidates = load_candidates(reduced_candidates(out) if plant == "reduced"
                                     else "candidates")
        problem = FitProblem(load_targets("paper_table3"), candidates, fit_on)
    problem.check_trajectories()
    start, cpu = time.perf_counter(), _cpu_s()

    def report(phase, generation, evaluations, best):
        print(f"{phase} {generation}: {evaluations} evaluations, best {best:.4g} "
              f"({time.perf_counter() - start:.0f} s)", file=sys.stderr, flush=True)

    with open_executor(jobs=jobs) as executor:
        result = fit(problem, executor, FitSettings(budget=budget, seed=seed, ensemble=ensemble),
                     out=out, on_generation=report, resume=resume)
        summary = write_fit(result, out)
        wall, cpu = time.perf_counter() - start, _cpu_s() - cpu
    compared = (compare_fit(out, problem.fit_on, jobs, compare)
                if plant == "reduced" and compare else [])
    ensemble_evaluations = result.ensemble.evaluations if result.ensemble else 0
    evaluations = result.evaluations + result.analysis_evaluations + ensemble_evaluations
    items, _ = read_store(out / EVALUATIONS)
    calibration = [i["wall_time_s"] for i in items if i["kind"] == "calibration"]
    runs = [i["wall_time_s"] for i in items if i["kind"] == "run"]
    predictions = summary.get("predictions_table", [])
    held = [r for r in predictions if not r["fitted"]]
    return {
        "command": f"benchmarks/fit.py --fit-on {problem.fit_on} --budget {budget} "
                   f"--jobs {jobs} --seed {seed} --plant {plant}"
                   + ("" if ensemble is None else f" --ensemble {ensemble}"),
        "budget": budget, "jobs": jobs, "seed": seed, "fit_on": problem.fit_on,
        "plant": plant,
        "evaluations": result.evaluations, "analysis_evaluations": result.analysis_evaluations,
        "ensemble_evaluations": ensemble_evaluations,
        "ensemble": summary.get("ensemble"),
        "held_out_inside": sum(1 for r in held if r["inside"]), "held_out": len(held),
        "predictions": predictions, "saturation": summary.get("saturation_table"),
        "ratios": summary.get("ratios_table"), "compared": compared,
        "candidates_simulated": result.computed, "generations": result.generations,
        "cma_stopped": result.stopped,
        "wall_s": wall, "wall_per_evaluation_s": wall / evaluations,
        "cpu_s": cpu, "cpu_per_evaluation_s": cpu / evaluations,
        "calibrations": len(calibration), "runs": len(runs),
        "calibration_worker_s_total": sum(calibration), "runs_worker_s_total": sum(runs),
        "calibration_share": sum(calibration) / (sum(calibration) + sum(runs)),
        "objective": result.objective,
        "rms_log_residual_fitted": summary["rms_log_residual_fitted"],
        "rms_log_residual_held_out": summary["rms_log_residual_held_out"],
        "targets": [{k: r[k] for k in ("label", "measured", "start", "model", "log_residual",
                                        "fitted")} for r in summary["targets_table"]],
        "relations": [{k: r[k] for k in ("name", "model", "holds")}
                      for r in summary["relations"]],
        "parameters": {p["key"]: p["value"] for p in summary["parameters"]},
        "target_met": wall <= 60 * 60,
    }


def _calibrate_pair(job):
    """One rig: both calibrations and (a) on both trajectories with each."""
    from hpm.analysis.run.calibration import run_calibration
    from hpm.analysis.run.metrics import iae_mm_s
    from hpm.analysis.errors import SimulationError
    from hpm.analysis.run.simulation import simulate
    from hpm.plant.scenario import apply_overrides
    from hpm.plant.scenario import scenario_from_document

    document, values, name, (short, window) = job
    scenario = scenario_from_document(apply_overrides(document, values.items()), "bench", name)
    out = {}
    for label, (duration, start) in (("full", FULL_CALIBRATION), ("short", (short, window))):
        t0 = time.perf_counter()
        cal = run_calibration(scenario, duration=duration, window_start=start)
        out[f"{label}_wall_s"] = time.perf_counter() - t0
        out[label] = {"k1": cal.k1_V_per_mm_s.tolist(), "k2": cal.k2_V_per_N.tolist()}
        controlled = scenario_from_document(apply_overrides(document, {
            **values, "controller.k1_V_per_mm_s": out[label]["k1"],
            "controller.k2_V_per_N": out[label]["k2"]}.items()), "bench", name)
        for trajectory in (1, 2):
            try:
                iae = iae_mm_s(simulate("velocity", trajectory, controlled)).tolist()
            except (SimulationError, ValueError) as err:
                iae = str(err)
            out[f"{label}_iae_{trajectory}"] = iae
    return out


def bench_calibration(count: int, jobs: int, seed: int) -> dict:
    from hpm.analysis.execution.executors import open_executor
    from hpm.analysis.fit.candidates import load_candidates

    candidates = load_candidates("candidates")
    rng = np.random.default_rng(seed)
    rigs = []
    for _ in range(count):
        u = rng.random(len(candidates.parameters))
        # the shipped run length, so the IAE compares the same runs
        rigs.append({p.key: p.from_unit(x) for p, x in zip(candidates.parameters, u)
                     if p.key != "simulation.duration_s"})
    settings = (candidates.calibration_duration_s, candidates.calibration_window_start_s)
    start = time.perf_counter()
    with open_executor(jobs=jobs, runs_per_task=1) as executor:
        futures = [executor.submit(_calibrate_pair, (candidates.document, values,
                                                     candidates.scenario_name, settings))
                   for values in rigs]
        results = [f.result() for f in futures]
    k_dev, iae_dev = [], []
    for r in results:
        for key in ("k1", "k2"):
            k_dev.append(np.max(np.abs(np.array(r["short"][key]) / np.array(r["full"][key])
                                       - 1.0)))
        for trajectory in (1, 2):
            a, b = r[f"full_iae_{trajectory}"], r[f"short_iae_{trajectory}"]
            if isinstance(a, list) and isinstance(b, list):
                iae_dev.append(np.max(np.abs(np.array(b) / np.array(a) - 1.0)))
    return {
        "rigs": count, "seed": seed, "full": FULL_CALIBRATION, "short": settings,
        "wall_s": time.perf_counter() - start,
        "full_wall_median_s": float(np.median([r["full_wall_s"] for r in results])),
        "short_wall_median_s": float(np.median([r["short_wall_s"] for r in results])),
        "k_relative_deviation_max": float(np.max(k_dev)),
        "k_relative_deviation_median": float(np.median(k_dev)),
        "iae_relative_deviation_max": float(np.max(iae_dev)) if iae_dev else None,
        "iae_relative_deviation_median": float(np.median(iae_dev)) if iae_dev else None,
        "iae_compared": len(iae_dev),
        "rig_values": rigs, "results": results,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=300, help="fit evaluations (default 300)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the fit (default 0)")
    parser.add_argument("--calibration", type=int, default=0, metavar="N",
                        help="only compare short and full calibration runs on N rigs")
    parser.add_argument("--out", default=None, help="fit folder (default a temporary one)")
    parser.add_argument("--fit-on", default="a", help="what is fitted (default a)")
    parser.add_argument("--compare-only", action="store_true",
                        help="only run the --compare rigs against the whole fit in --out")
    parser.add_argument("--resume", action="store_true",
                        help="continue the fit in --out (its evaluations are not run again)")
    parser.add_argument("--ensemble", type=int, default=None,
                        help="ensemble members (default the targets file's)")
    parser.add_argument("--plant", choices=("reduced", "multibody"), default="reduced",
                        help="the plant model the candidates run on (default reduced)")
    parser.add_argument("--compare", nargs="*", default=[
        str(HERE.parent / "docs" / "fit" / "2026-12-15" / "ab" / "fit.json"),
        str(HERE.parent / "docs" / "fit" / "2026-12-15" / "a" / "fit.json")],
                        help="fit.json files whose rigs the intervals are checked against")
    parser.add_argument("--results", default=str(HERE / "fit_results.json"),
                        help="JSON file the results are merged into")
    args = parser.parse_args(argv)
    results_path = Path(args.results)
    results = json.loads(results_path.read_text()) if results_path.exists() else {}
    machine = {"when": time.strftime("%Y-%m-%d %H:%M"), "load_average_start": os.getloadavg(),
               "cpus": os.cpu_count(), "python": platform.python_version()}
    if args.compare_only:
        phase = {"compared": compare_fit(Path(args.out), args.fit_on, args.jobs, args.compare),
                 "out": args.out}
        key = f"compare_{args.fit_on.replace(',', '')}"
    elif args.calibration:
        phase = bench_calibration(args.calibration, args.jobs, args.seed + 2008)
        key = "calibration"
    else:
        import tempfile

        out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="hpm-fit-bench-"))
        phase = bench_fit(args.budget, args.jobs, args.seed, out, fit_on=args.fit_on,
                          plant=args.plant, compare=args.compare, ensemble=args.ensemble,
                          resume=args.resume)
        phase["out"] = str(out)
        key = f"fit_{args.fit_on.replace(',', '')}" + ("" if args.budget >= 300 else "_short")
    phase["machine"] = {**machine, "load_average_end": os.getloadavg()}
    results[key] = phase
    from hpm.analysis.output.files import atomic_write_text, strict_json

    atomic_write_text(results_path, strict_json(results))
    shown = {k: v for k, v in phase.items() if k not in ("targets", "results", "rig_values",
                                                          "predictions", "saturation",
                                                          "compared", "ratios")}
    print(json.dumps(shown, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
