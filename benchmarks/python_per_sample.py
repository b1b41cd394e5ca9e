"""The Python that runs per controller sample, block by block, under cProfile.

Simulates each closed loop (10 s by default) with cProfile switched on
inside ``Simulator.AdvanceTo`` only, and reports for every Python callback
that Drake calls (an output's calc, a discrete update) its calls and its time
per sample (CPU time), inclusive of what it calls, grouped by the Fig. 9
block whose module defines it, and how the contour block's searches
ended (by the certificate's look-up, by the bounds on the window's nodes, or
in the window search), and the CPU time of the log's contour errors that
``simulate()`` forms after the run. cProfile adds its own cost to every Python call, so the
times are an upper bound and mainly compare blocks and versions; the
instruction counts (``instructions.py``) are the load-independent figure.
Writes benchmarks/python_per_sample.json.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import hpm.analysis.run.simulation as simulate_module  # noqa: E402
import hpm.diagrams.variants as variants  # noqa: E402
import hpm.systems.contour as contour  # noqa: E402
from hpm.systems.tables import QuinticPath  # noqa: E402
from hpm.analysis.output.files import atomic_write_text  # noqa: E402
from hpm.diagrams.variants import CONTROLLERS  # noqa: E402
from hpm.plant.scenario import load_scenario  # noqa: E402

# The module that defines a callback names its block.
BLOCKS = {"contour.py": "contour_error", "ccpm.py": "ccpm",
          "precomputed.py": "inverse_kinematics, inverse_dynamics",
          "sensors.py": "stroke_sensors", "hydraulics.py": "hydraulic_actuator",
          "valve_law.py": "valve_law"}


def profile_run(controller: str, trajectory: int, scenario, duration: float) -> dict:
    """Per block: ``{"calls_per_sample", "us_per_sample", "callbacks"}`` for
    one run; the callbacks are the Python functions Drake called (from
    ``AdvanceTo``, or from an ``Eval`` inside another callback)."""
    # CPU time of this thread: on a shared machine the time the process
    # waits for a core would otherwise land in whichever call it waits in.
    profiler = cProfile.Profile(time.thread_time)

    running = [False]

    class ProfiledSimulator(variants.Simulator):
        def AdvanceTo(self, t):
            running[0] = True
            profiler.enable()
            try:
                return super().AdvanceTo(t)
            finally:
                profiler.disable()
                running[0] = False

    # How the contour block's searches end, inside the run (the log's own
    # contour errors are computed after it): by the look-up, by the bounds
    # on the window's nodes, or in the window search.
    searches = {"searches": 0, "by_bounds": 0, "window_search": 0}
    counted = {"_nearest_point_and_value": "searches", "_nearest_in_window": "window_search"}
    originals = {name: getattr(contour, name) for name in counted}
    certified = QuinticPath.certified_newton

    def counting(name, function):
        def call(*args, **kw):
            result = function(*args, **kw)
            if running[0]:
                searches[counted[name]] += 1
            return result
        return call

    def certified_counting(*args, **kw):
        result = certified(*args, **kw)
        if running[0] and result is not None and result[3] == 2:  # proved by the bounds
            searches["by_bounds"] += 1
        return result

    original = variants.Simulator  # what loop.make_simulator() builds
    variants.Simulator = ProfiledSimulator
    QuinticPath.certified_newton = certified_counting
    for name, function in originals.items():
        setattr(contour, name, counting(name, function))
    try:
        log = simulate_module.simulate(controller, trajectory, scenario, duration)
    finally:
        variants.Simulator = original
        QuinticPath.certified_newton = certified
        for name, function in originals.items():
            setattr(contour, name, function)
    samples = duration / scenario.controller.sample_period_s
    stats = pstats.Stats(profiler).stats

    def block_of(function):
        return BLOCKS.get(Path(function[0]).name, Path(function[0]).name)

    def from_drake(caller):  # a built-in of pydrake: AdvanceTo, or an Eval inside a callback
        return caller[0] == "~" and "pydrake" in caller[2]

    blocks = {}
    for function, (_, _, _, _, callers) in stats.items():
        if function[0] == "~" or not any(from_drake(c) for c in callers):
            continue
        calls = sum(callers[c][1] for c in callers if from_drake(c))
        seconds = sum(callers[c][3] for c in callers if from_drake(c))
        entry = blocks.setdefault(block_of(function), {"calls_per_sample": 0.0,
                                                       "us_per_sample": 0.0, "callbacks": {}})
        entry["calls_per_sample"] += calls / samples
        entry["us_per_sample"] += 1e6 * seconds / samples
        entry["callbacks"][f"{Path(function[0]).name}:{function[1]}({function[2]})"] = {
            "calls_per_sample": calls / samples, "us_per_sample": 1e6 * seconds / samples}
        # Called from an Eval inside another block's callback: that callback's
        # time includes it; count it once, here (the caller spending the most
        # in that Eval is taken to be the one).
        for caller in callers:
            if from_drake(caller) and not caller[2].endswith("AdvanceTo>"):
                outer = max((f for f in stats[caller][4] if f[0] != "~"),
                            key=lambda f: stats[caller][4][f][3], default=None)
                if outer is not None:
                    nested = blocks.setdefault(block_of(outer), {
                        "calls_per_sample": 0.0, "us_per_sample": 0.0, "callbacks": {}})
                    nested["us_per_sample"] -= 1e6 * callers[caller][3] / samples
    if searches["searches"]:
        blocks["contour_error"]["searches"] = searches
    # After the run: the log's contour errors of every row, as simulate() forms them.
    start = time.thread_time()
    contour.contour_errors(simulate_module.resolve_trajectory(trajectory), scenario.rig,
                           log.t, log.columns("l1_m", "l2_m", "l3_m"),
                           scenario.controller.ccpm.contour_window_s)
    blocks["logged_contour_errors"] = {"ms_per_run": 1e3 * (time.thread_time() - start)}
    return blocks


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3, help="best of, per block")
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "python_per_sample.json"))
    args = parser.parse_args(argv)
    scenario = load_scenario("paper")
    simulate_module.simulate(args.controllers[0], 1, scenario, 0.1)  # imports, first-run costs
    results = {"duration_s": args.duration, "repeats": args.repeats, "runs": {}}
    for controller in args.controllers:
        for trajectory in (1, 2):
            runs = [profile_run(controller, trajectory, scenario, args.duration)
                    for _ in range(args.repeats)]
            best = {block: min((run[block] for run in runs if block in run),
                               key=lambda entry: entry.get("us_per_sample", entry.get("ms_per_run")))
                    for block in runs[0]}
            logged = best.pop("logged_contour_errors")
            key = f"{controller}/{trajectory}"
            results["runs"][key] = best
            results.setdefault("logged_contour_errors_ms", {})[key] = logged["ms_per_run"]
            total = sum(entry["us_per_sample"] for entry in best.values())
            print(f"{key}: {total:.1f} us of Python per sample (under cProfile); the log's "
                  f"contour errors after the run {logged['ms_per_run']:.1f} ms")
            if "searches" in best.get("contour_error", {}):
                found = best["contour_error"]["searches"]
                print(f"  contour searches: {found['searches']}, proved by the nodes' bounds "
                      f"{found['by_bounds']}, window searches {found['window_search']}")
            for block, entry in sorted(best.items(), key=lambda item: -item[1]["us_per_sample"]):
                print(f"  {block:38s} {entry['calls_per_sample']:4.1f} calls "
                      f"{entry['us_per_sample']:7.1f} us")
    atomic_write_text(args.out, json.dumps(results, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
