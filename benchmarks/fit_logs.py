"""Identification from logs: a synthetic rig with eight parameters moved
from the paper's, its logs fitted, its held-out runs predicted.

    python -m hpm.analysis.cli.launch benchmarks/fit_logs.py               # the benchmark
    python -m hpm.analysis.cli.launch benchmarks/fit_logs.py --budget 60   # a short one

The synthetic rig is ``targets/logs/synthetic_rig.yaml``'s: the paper's with
the eight parameters of ``targets/candidates_logs.yaml`` moved from the
defaults, its rig computer calibrated on it by eq. 30 as the authors did,
run on the MultibodyPlant for 10 s under velocity control (a) and
computed force (b) on trajectories 1 and 2 with stroke sensor noise of 0.05
mm in the loop (each run its own seed). Its logs (made here as
``examples/example_logs.py`` makes the shipped ones), with a rig computer's
columns, are the targets; the fit (on the compiled reduced plant, 2 local
workers) is on the (a) logs' samples, the (b) logs held out.

Reported (``benchmarks/fit_logs_results.json``, the table in
``benchmarks/README.md``): the wall time (target: at most 60 minutes), each
parameter's fitted value against the truth and whether the identifiability
analysis calls it determined (target: each determined one within 5 %), each
held-out (b) IAE's prediction and 90 % interval against the log's (target:
within 10 % and inside), the floor the noise puts on an IAE (the (b) IAEs
must be at least five times it), the residuals' RMS per log in noise sds.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path


HERE = Path(__file__).resolve().parent



def _example():
    """examples/example_logs.py: the synthetic rig's recipe and its writer."""
    import runpy

    return runpy.run_path(str(HERE.parent / "examples" / "example_logs.py"))


def reduced_candidates(out: Path) -> Path:
    """targets/candidates_logs.yaml on the compiled reduced plant, in ``out``."""
    from hpm.analysis.fit.reading import TARGETS_DIR

    text = (TARGETS_DIR / "candidates_logs.yaml").read_text()
    head, tail = text.split("\ncontroller:\n", 1)
    path = out / "candidates_logs_reduced.yaml"
    path.write_text(head + "\nset:\n  simulation.plant: !ReducedPlant {}\ncontroller:\n" + tail)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=600)
    parser.add_argument("--ensemble", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path("/tmp/hpm_fit_logs"))
    parser.add_argument("--results", type=Path, default=HERE / "fit_logs_results.json")
    args = parser.parse_args(argv)

    from hpm.analysis.execution.executors import ProcessExecutor
    from hpm.analysis.fit.candidates import load_candidates
    from hpm.analysis.fit.problem import FitProblem, FitSettings
    from hpm.analysis.fit.report import write_fit
    from hpm.analysis.fit.search import fit
    from hpm.analysis.fit.targets import load_targets

    args.out.mkdir(parents=True, exist_ok=True)
    candidates = load_candidates(reduced_candidates(args.out))
    example = _example()
    recipe = example["recipe"]()
    pool = ProcessExecutor(2)
    start = time.perf_counter()
    try:
        # the synthetic rig's logs, made here as examples/example_logs.py makes the shipped ones
        targets_path = example["write"](args.out, pool, recipe, ensemble=args.ensemble,
                                        candidates=candidates)
        logs_s = time.perf_counter() - start
        problem = FitProblem(load_targets(targets_path), candidates, "a")
        settings = FitSettings(budget=args.budget, seed=0, ensemble=args.ensemble)
        result = fit(problem, pool, settings, out=args.out / "fit")
        summary = write_fit(result, args.out / "fit")
    finally:
        pool.shutdown()
    wall = time.perf_counter() - start
    report = _results(recipe, summary, wall, logs_s)
    args.results.write_text(json.dumps(report, indent=1) + "\n")
    _print(report)
    return 0 if report["met"]["all"] else 1


def _results(recipe: dict, summary, wall: float, logs_s: float) -> dict:
    ident = summary["identifiability"]
    fitted = {p["key"]: p["value"] for p in summary["parameters"]}
    intervals = {p["key"]: (p["low"], p["high"]) for p in summary["ensemble_parameters"]}
    parameters = []
    for key, true in recipe["truth"].items():
        j = ident["parameters"].index(key)
        parameters.append({"key": key, "truth": true, "fitted": fitted[key],
                           "error": fitted[key] / true - 1.0,
                           "determined": key in ident["determined"],
                           "relative_sd": ident["relative_sd"][j],
                           "determined_share": ident["determined_share"][j],
                           "interval_90": intervals[key]})
    held = []
    for r in summary["predictions_table"]:
        if r["label"].startswith("b") and "/" not in r["label"]:
            held.append({"label": r["label"], "measured": r["measured"], "predicted": r["value"],
                         "error": r["value"] / r["measured"] - 1.0,
                         "interval_90": [r["predictive_low"], r["predictive_high"]],
                         "inside": r["inside"]})
    rows = round(recipe["duration_s"] / 0.01) + 1
    floor = recipe["noise_mm"] * math.sqrt(2 / math.pi) * (rows - 2) * 0.01
    met = {"time": wall <= 3600.0,
           "determined_within_5pc": all(abs(p["error"]) <= 0.05 for p in parameters
                                        if p["determined"]),
           "held_out_within_10pc": all(abs(h["error"]) <= 0.10 for h in held),
           "held_out_inside": all(h["inside"] for h in held),
           "held_out_above_5x_floor": all(h["measured"] >= 5 * floor for h in held)}
    met["all"] = all(met.values())
    return {"date": time.strftime("%Y-%m-%d %H:%M"), "machine": platform.node(),
            "python": sys.version.split()[0], "budget": summary["budget"],
            "ensemble": summary["ensemble"]["size"],
            "effective_size": summary["ensemble"]["effective_size"],
            "sample_scale": summary["ensemble"].get("sample_scale"),
            "truth_plant": recipe["plant"], "duration_s": recipe["duration_s"],
            "noise_mm": recipe["noise_mm"], "wall_s": wall, "logs_s": logs_s,
            "evaluations": summary["evaluations"],
            "analysis_evaluations": summary["analysis_evaluations"],
            "ensemble_evaluations": summary["ensemble"].get("evaluations"),
            "noise_floor_mm_s": floor, "parameters": parameters, "held_out": held,
            "logs": [{k: r[k] for k in ("label", "fitted", "rms_reading_sd", "max_reading_mm")}
                     for r in summary["logs"]],
            "singular_values": ident["singular_values"], "met": met}


def _print(report: dict) -> None:
    print(f"wall {report['wall_s'] / 60:.1f} min ({report['evaluations']} + "
          f"{report['analysis_evaluations']} evaluations), effective size "
          f"{report['effective_size']:.1f} of {report['ensemble']}")
    for p in report["parameters"]:
        lo, hi = p["interval_90"]
        print(f"  {p['key']:38s} truth {p['truth']:<8g} fitted {p['fitted']:<10.5g} "
              f"{p['error']:+.2%}  90 % {lo:.4g}-{hi:.4g}  "
              f"{'determined' if p['determined'] else 'not determined'} "
              f"(linearised sd {p['relative_sd']:.2%})")
    print(f"  noise floor on an IAE {report['noise_floor_mm_s']:.3f} mm s")
    for h in report["held_out"]:
        lo, hi = h["interval_90"]
        print(f"  {h['label']}: measured {h['measured']:.4g}, predicted {h['predicted']:.4g} "
              f"({h['error']:+.2%}), 90 % {lo:.4g}-{hi:.4g} {'inside' if h['inside'] else 'OUT'}")
    print("  met:", report["met"])


if __name__ == "__main__":
    sys.exit(main())
