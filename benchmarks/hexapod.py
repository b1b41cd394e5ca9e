"""The reference hexapod's closed loops against its bare plant, and step
convergence.

For each reference motion (``heave``, ``roll_yaw``, ``sway``, 10 s at 1 ms)
each controller's run is timed right after its floor, the hexapod's bare
``MultibodyPlant`` moving open loop along the same motion (bench.py's
``moving_plant_seconds``: the exact computed forces plus the valve damping the
plant applies, from Drake's own TrajectorySource), and the ratio is taken
within each pair; the median over the repeats is reported with the best of
each. Then every run again with the plant step halved: the largest change of
a leg's IAE. Writes benchmarks/hexapod_results.json and prints a table.

Run: ``python -m hpm.analysis.cli.launch benchmarks/hexapod.py [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench import moving_plant_seconds  # noqa: E402

from hpm.analysis.output.files import atomic_write_text  # noqa: E402
from hpm.analysis.run.metrics import iae_mm_s, run_metrics  # noqa: E402
from hpm.analysis.run.simulation import simulate  # noqa: E402
from hpm.diagrams.variants import CONTROLLERS  # noqa: E402
from hpm.plant.scenario import load_scenario  # noqa: E402
from hpm.systems.motions import resolve_path  # noqa: E402

MOTIONS = ("heave", "roll_yaw", "sway")
# Velocity control within 1.3x the moving plant, CCPM (its contour search
# on the six-dimensional length path) within 1.4x; no leg's IAE moved more
# than 1 % by halving the step.
LIMITS = {"velocity": 1.3, "velocity_force": 1.3, "ccpm": 1.4, "ccpm_force": 1.4}
STEP_CHANGE = 0.01


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "hexapod_results.json"))
    args = parser.parse_args(argv)
    scenario = load_scenario("hexapod")
    duration = args.duration
    paths = {name: resolve_path(name, scenario) for name in MOTIONS}
    keys = [(m, c) for m in MOTIONS for c in CONTROLLERS]
    advance = {k: [] for k in keys}
    total = {k: [] for k in keys}
    floor = {k: [] for k in keys}
    runs = {}
    for _ in range(args.repeats):
        for key in keys:
            motion, controller = key
            floor[key].append(moving_plant_seconds(scenario, duration, 1, paths[motion])[0])
            log = simulate(controller, paths[motion], scenario, duration)
            advance[key].append(log.timings["advance_s"])
            total[key].append(log.timings["total_s"])
            runs[key] = log
    half = dc.replace(scenario, simulation=dc.replace(
        scenario.simulation, time_step_s=scenario.simulation.time_step_s / 2))
    variants = {}
    for key in keys:
        motion, controller = key
        log = runs[key]
        full = iae_mm_s(log)
        halved = iae_mm_s(simulate(controller, paths[motion], half, duration))
        ratios = list(np.divide(advance[key], floor[key]))
        metrics = run_metrics(log)
        variants[f"{controller}/{motion}"] = {
            "advance_s": min(advance[key]), "total_s": min(total[key]),
            "floor_s": min(floor[key]), "advance_each_s": advance[key],
            "floor_each_s": floor[key], "ratio_to_moving_each": ratios,
            "ratio_to_moving": float(np.median(ratios)),
            "ratio_of_best_to_moving": min(advance[key]) / min(floor[key]),
            "limit": LIMITS[controller], "met": float(np.median(ratios)) <= LIMITS[controller],
            "iae_mm_s": full.tolist(), "iae_half_step_mm_s": halved.tolist(),
            "iae_sum_mm_s": float(np.sum(full)),
            "max_relative_change": float(np.max(np.abs(halved - full) / np.abs(full))),
            "saturated_share": metrics["saturated_share"],
            "max_abs_error_mm": metrics["max_abs_error_mm"]}
    worst_step = max(variants, key=lambda k: variants[k]["max_relative_change"])
    results = {"duration_s": duration, "time_step_s": scenario.simulation.time_step_s,
               "repeats": args.repeats, "variants": variants,
               "targets": {
                   "ratios": {k: {"limit": v["limit"], "median": v["ratio_to_moving"],
                                  "met": v["met"]} for k, v in variants.items()},
                   "step halved changes IAE <= 1 %": {
                       "worst": variants[worst_step]["max_relative_change"],
                       "variant": worst_step,
                       "met": variants[worst_step]["max_relative_change"] <= STEP_CHANGE}}}
    atomic_write_text(args.out, json.dumps(results, indent=2))
    print(f"hexapod, {duration:g} s at {scenario.simulation.time_step_s * 1e3:g} ms, best of "
          f"{args.repeats}; x moving is the median over the repeats of each run over the "
          "moving plant timed just before it")
    print("controller/motion      advance [s]  floor [s]  x moving (each)        limit  "
          "total [s]  IAE sum [mm s]  step/2")
    for key, v in variants.items():
        each = " ".join(f"{r:.2f}" for r in v["ratio_to_moving_each"])
        print(f"{key:22s} {v['advance_s']:10.3f}  {v['floor_s']:9.3f}  "
              f"{v['ratio_to_moving']:5.2f} ({each})  {v['limit']:5.1f}{'' if v['met'] else '!'}  "
              f"{v['total_s']:9.3f}  {v['iae_sum_mm_s']:14.2f}  {v['max_relative_change']:6.3%}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
