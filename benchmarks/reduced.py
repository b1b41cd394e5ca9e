"""The reduced plant (``simulation.plant: !ReducedPlant``) beside the
MultibodyPlant, each pair timed back to back in one run, best of the repeats.

    python -m hpm.analysis.cli.launch benchmarks/reduced.py             # loops and floors
    python -m hpm.analysis.cli.launch benchmarks/reduced.py --studies   # and the studies

Targets: ``simulate()`` of (b) on trajectory 2 for 10 s on the reduced plant
at most 0.25x its time on the MultibodyPlant; the plant alone moving (its
compiled block driven open loop along trajectory 2 by the valve commands of
the computed forces) at most 0.05x the bare MultibodyPlant moving (bench.py's
floor); the hexapod's closed loop at most 0.15x its MultibodyPlant run. With
``--studies``: a fit evaluation (the calibration and the runs of a fit on
(a)), the 1000-run Monte Carlo sweep (sweeps/monte_carlo.yaml, 125 samples, 2
workers) and the fit on (a) (benchmarks/fit.py's, budget 300, 2 workers) on
each plant. Writes benchmarks/reduced_results.json and prints a table.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench import moving_plant_seconds  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.primitives import TrajectorySource  # noqa: E402
from pydrake.trajectories import PiecewisePolynomial  # noqa: E402

from hpm.analysis.output.files import atomic_write_text, strict_json  # noqa: E402
from hpm.analysis.run.simulation import simulate  # noqa: E402
from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics  # noqa: E402
from hpm.plant.files import Tagged  # noqa: E402
from hpm.plant.kinematics import inverse_kinematics, length_rates  # noqa: E402
from hpm.plant.scenario import load_scenario, with_changes  # noqa: E402
from hpm.systems import reduced_plant  # noqa: E402
from hpm.systems.hydraulics import rig_actuator_constants  # noqa: E402
from hpm.systems.motions import resolve_path  # noqa: E402
from hpm.systems.trajectories import resolve_trajectory  # noqa: E402

LIMITS = {"paper_b2_simulate": 0.25, "plant_alone_moving": 0.05, "hexapod_closed_loop": 0.15}
MOTIONS = ("heave", "roll_yaw", "sway")


def reduced(scenario):
    return with_changes(scenario, {"simulation.plant": Tagged("ReducedPlant", {})})


class KernelClock:
    """Wall time inside the block's compiled call and in its Python update,
    summed, while ``with`` lasts."""

    def __init__(self):
        self.kernel_s = self.update_s = 0.0
        self.calls = self.steps = 0

    def __enter__(self):
        kernel, update = reduced_plant.advance, reduced_plant.ReducedRigPlant._advance

        def timed_kernel(*args):
            start = time.perf_counter()
            out = kernel(*args)
            self.kernel_s += time.perf_counter() - start
            self.calls += 1
            self.steps += args[7]
            return out

        def timed_update(block, context, state):
            start = time.perf_counter()
            update(block, context, state)
            self.update_s += time.perf_counter() - start

        self._saved = kernel, update
        reduced_plant.advance, reduced_plant.ReducedRigPlant._advance = timed_kernel, timed_update
        return self

    def __exit__(self, *exc):
        reduced_plant.advance, reduced_plant.ReducedRigPlant._advance = self._saved


def _pair(run_multibody, run_reduced, repeats):
    """Both timed ``repeats`` times back to back: each side's runs and the
    ratios of each pair."""
    sides = {"multibody": [], "reduced": []}
    for _ in range(repeats):
        sides["multibody"].append(run_multibody())
        sides["reduced"].append(run_reduced())
    return sides


def _timings(log, clock=None) -> dict:
    t = dict(log.timings)
    t["post_s"] = t["total_s"] - t["build_s"] - t["advance_s"]
    if clock is not None:
        t.update(kernel_s=clock.kernel_s, block_update_s=clock.update_s, kernel_calls=clock.calls,
                 plant_steps=clock.steps)
    return t


def bench_paper_b2(repeats: int, duration: float) -> dict:
    scenario = load_scenario("paper")
    fast = reduced(scenario)

    def multibody():
        return _timings(simulate("b", 2, scenario, duration))

    def compiled():
        with KernelClock() as clock:
            log = simulate("b", 2, fast, duration)
        return _timings(log, clock)

    simulate("b", 2, fast, 0.1)  # the kernels loaded, as in any process after its first run
    sides = _pair(multibody, compiled, repeats)
    best = {side: min(runs, key=lambda t: t["total_s"]) for side, runs in sides.items()}
    red, mbp = best["reduced"], best["multibody"]
    steps = red["plant_steps"]
    return {
        "runs": sides, "best": best,
        "ratio_total": red["total_s"] / mbp["total_s"],
        "ratio_total_median_of_pairs": float(np.median(
            [r["total_s"] / m["total_s"] for r, m in zip(sides["reduced"], sides["multibody"])])),
        "ratio_advance": red["advance_s"] / mbp["advance_s"],
        "kernel_us_per_plant_step": 1e6 * red["kernel_s"] / steps,
        "block_python_us_per_sample": 1e6 * (red["block_update_s"] - red["kernel_s"])
        / red["kernel_calls"],
        "multibody_advance_us_per_plant_step": 1e6 * mbp["advance_s"] / (duration / 1e-3),
        "limit": LIMITS["paper_b2_simulate"],
        "met": red["total_s"] / mbp["total_s"] <= LIMITS["paper_b2_simulate"],
    }


def reduced_moving_seconds(scenario, duration: float, trajectory=2) -> tuple[float, float]:
    """The reduced plant's block alone moving along ``trajectory``, open loop:
    at each command instant the valve command of the exact computed force
    and the desired stroke rate (``u = k2 F + k1 l_dot``, eq. 24 without
    feedback), from Drake's TrajectorySource (zero-order hold); no controller
    or sensor blocks. Returns (wall time of ``AdvanceTo``, the strokes'
    distance from the path at the end [m])."""
    rig, c = scenario.rig, scenario.controller
    period, delay = c.sample_period_s, c.computation_delay_s
    path = resolve_trajectory(trajectory)
    times = np.arange(int(round(duration / period)) + 1) * period + delay
    q, q_dot, q_ddot = path.evaluate(times)
    constants = rig_actuator_constants(rig)
    commands = (constants.k2 * inverse_dynamics(RigDynamicsModel.from_rig(rig), q, q_dot, q_ddot)
                + constants.k1 * length_rates(q, q_dot, rig))
    builder = DiagramBuilder()
    model = reduced_plant.add_reduced_plant(builder, scenario, constants,
                                            scenario.simulation.time_step_s)
    block = model.plant
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        np.concatenate([[0.0], times]), np.vstack([commands[:1], commands]).T)))
    builder.Connect(source.get_output_port(), block.get_input_port_valve_command())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    q0, qd0, _ = path.evaluate(0.0)
    block.set_platform_state(block.GetMyMutableContextFromRoot(context), q0, qd0)
    block.configure_initial_command(commands[0])
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    seconds = time.perf_counter() - start
    lengths = (model.stroke_selector() @ block.GetPositionsAndVelocities(
        block.GetMyContextFromRoot(context)))[:rig.legs]
    return seconds, float(np.max(np.abs(lengths - inverse_kinematics(path.evaluate(duration)[0],
                                                                     rig))))


def bench_plant_alone(repeats: int, duration: float) -> dict:
    scenario = load_scenario("paper")
    fast = reduced(scenario)
    reduced_moving_seconds(fast, 0.1)
    sides = _pair(lambda: moving_plant_seconds(scenario, duration, 1, 2),
                  lambda: reduced_moving_seconds(fast, duration), repeats)
    best = {side: min(s for s, _ in runs) for side, runs in sides.items()}
    return {"runs": sides, "best_s": best, "ratio": best["reduced"] / best["multibody"],
            "ratio_median_of_pairs": float(np.median(
                [r[0] / m[0] for r, m in zip(sides["reduced"], sides["multibody"])])),
            "reduced_us_per_plant_step": 1e6 * best["reduced"] / (duration / 1e-3),
            "limit": LIMITS["plant_alone_moving"],
            "met": best["reduced"] / best["multibody"] <= LIMITS["plant_alone_moving"]}


def bench_hexapod(repeats: int, duration: float) -> dict:
    scenario = load_scenario("hexapod")
    fast = reduced(scenario)
    simulate("velocity", resolve_path("heave", scenario), fast, 0.1)
    out = {}
    for motion in MOTIONS:
        path = resolve_path(motion, scenario)
        for controller in ("velocity", "velocity_force"):
            def run(rig, controller=controller, path=path):
                return _timings(simulate(controller, path, rig, duration))

            sides = _pair(lambda: run(scenario), lambda: run(fast), repeats)
            best = {side: {key: min(t[key] for t in runs) for key in ("advance_s", "total_s")}
                    for side, runs in sides.items()}
            out[f"{controller}/{motion}"] = {
                "runs": sides, "best": best,
                "ratio_advance": best["reduced"]["advance_s"] / best["multibody"]["advance_s"],
                "ratio_total": best["reduced"]["total_s"] / best["multibody"]["total_s"]}
    worst = max(v["ratio_advance"] for v in out.values())
    return {"variants": out, "worst_ratio_advance": worst,
            "worst_ratio_total": max(v["ratio_total"] for v in out.values()),
            "limit": LIMITS["hexapod_closed_loop"], "met": worst <= LIMITS["hexapod_closed_loop"]}


def _fit_problem(plant: str):
    import dataclasses as dc

    from hpm.analysis.fit.candidates import load_candidates
    from hpm.analysis.fit.problem import FitProblem
    from hpm.analysis.fit.targets import load_targets
    from hpm.plant.scenario import apply_overrides

    candidates = load_candidates("candidates")
    if plant == "reduced":
        candidates = dc.replace(candidates, document=apply_overrides(
            candidates.document, {"simulation.plant": Tagged("ReducedPlant", {})}))
    return FitProblem(load_targets("paper_table3"), candidates, "a")


def bench_fit_evaluation(repeats: int) -> dict:
    """One candidate (the fit's start) evaluated as the fit evaluates it:
    its eq. 30 calibration and the runs the fit on (a) needs, in this
    process."""
    from hpm.analysis.fit.evaluation import Evaluator

    out = {}
    for plant in ("multibody", "reduced"):
        problem = _fit_problem(plant)
        values = problem.values(problem.start())
        walls = []
        for _ in range(repeats):
            with cf.ThreadPoolExecutor(1) as executor:
                start = time.perf_counter()
                (evaluation,) = Evaluator(problem, executor)([values])
                walls.append(time.perf_counter() - start)
        out[plant] = {"each_s": walls, "best_s": min(walls), "runs": len(problem.fit_runs),
                      "iae": {f"{c}/{t}": v for (c, t), v in evaluation.iae.items()}}
    out["ratio"] = out["reduced"]["best_s"] / out["multibody"]["best_s"]
    return out


def bench_monte_carlo(samples: int) -> dict:
    """sweeps/monte_carlo.yaml with ``samples`` samples (8 runs each) on two
    worker processes, on each plant."""
    from hpm.analysis.execution.executors import ProcessExecutor
    from hpm.analysis.sweep.engine import sweep
    from hpm.analysis.sweep.spec import load_sweep

    text = (ROOT / "sweeps" / "monte_carlo.yaml").read_text().replace(
        "samples: 20", f"samples: {samples}")
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        for plant in ("multibody", "reduced"):
            body = text if plant == "multibody" else text.replace(
                "set:\n", "set:\n  simulation.plant: !ReducedPlant {}\n")
            path = Path(folder) / f"monte_carlo_{plant}.yaml"
            path.write_text(body)
            spec = load_sweep(path)
            start = time.perf_counter()
            with ProcessExecutor(2) as executor:
                table = sweep(spec, executor, out=Path(folder) / plant, summary=False)
            rows = table.to_pylist()
            out[plant] = {"runs": len(rows), "wall_s": time.perf_counter() - start,
                          "ok": sum(r["status"] == "ok" for r in rows),
                          "run_wall_median_s": float(np.median([r["wall_time_s"] for r in rows])),
                          "iae_mm_s_1": [r.get("iae_mm_s_1") for r in rows]}
    a, b = (np.array(out[p]["iae_mm_s_1"], float) for p in ("multibody", "reduced"))
    out["ratio"] = out["reduced"]["wall_s"] / out["multibody"]["wall_s"]
    out["iae_1_largest_relative_difference"] = float(np.nanmax(np.abs(b - a) / a))
    return out


def bench_fit(budget: int) -> dict:
    from fit import bench_fit as timed_fit

    out = {}
    for plant in ("multibody", "reduced"):
        with tempfile.TemporaryDirectory() as folder:
            # the search and the analysis at its optimum; no ensemble, whose
            # members would double the evaluations
            result = timed_fit(budget, 2, 0, Path(folder), problem=_fit_problem(plant),
                               plant=plant, ensemble=0)
        out[plant] = {k: result[k] for k in ("wall_s", "evaluations", "analysis_evaluations",
                                             "wall_per_evaluation_s", "objective",
                                             "calibration_share", "parameters")}
    out["ratio"] = out["reduced"]["wall_s"] / out["multibody"]["wall_s"]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--studies", action="store_true",
                        help="also the fit evaluation, the Monte Carlo sweep and the fit")
    parser.add_argument("--samples", type=int, default=125,
                        help="Monte Carlo samples, 8 runs each (default 125: 1000 runs)")
    parser.add_argument("--budget", type=int, default=300, help="the fit's evaluations")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "reduced_results.json"))
    args = parser.parse_args(argv)
    results = {"when": time.strftime("%Y-%m-%d %H:%M"), "load_average_start": os.getloadavg(),
               "duration_s": args.duration, "repeats": args.repeats}
    results["paper_b2"] = bench_paper_b2(args.repeats, args.duration)
    results["plant_alone_moving"] = bench_plant_alone(args.repeats, args.duration)
    results["hexapod"] = bench_hexapod(args.repeats, args.duration)
    if args.studies:
        results["fit_evaluation"] = bench_fit_evaluation(args.repeats)
        results["monte_carlo"] = bench_monte_carlo(args.samples)
        results["fit"] = bench_fit(args.budget)
    results["load_average_end"] = os.getloadavg()
    atomic_write_text(args.out, strict_json(results))
    _print(results)
    return 0


def _print(results: dict) -> None:
    p = results["paper_b2"]
    m, r = p["best"]["multibody"], p["best"]["reduced"]
    print(f"(b) on trajectory 2, {results['duration_s']:g} s, best of {results['repeats']}:")
    for name, t in (("MultibodyPlant", m), ("ReducedPlant", r)):
        print(f"  {name:15s} total {t['total_s']:.3f} s = build {t['build_s']:.3f} + advance "
              f"{t['advance_s']:.3f} + log {t['post_s']:.3f}")
    print(f"  ratio {p['ratio_total']:.3f} (median of pairs {p['ratio_total_median_of_pairs']:.3f}; "
          f"limit {p['limit']}); the compiled call {p['kernel_us_per_plant_step']:.2f} us per "
          f"plant step, the block's Python {p['block_python_us_per_sample']:.1f} us per sample")
    a = results["plant_alone_moving"]
    print(f"plant alone moving: MultibodyPlant {a['best_s']['multibody']:.3f} s, reduced "
          f"{a['best_s']['reduced']:.4f} s ({a['reduced_us_per_plant_step']:.2f} us per step): "
          f"{a['ratio']:.4f} (limit {a['limit']})")
    h = results["hexapod"]
    for key, v in h["variants"].items():
        print(f"hexapod {key:24s} advance {v['best']['multibody']['advance_s']:.3f} / "
              f"{v['best']['reduced']['advance_s']:.3f} s = {v['ratio_advance']:.3f}, total "
              f"{v['ratio_total']:.3f}")
    for key in ("fit_evaluation", "monte_carlo", "fit"):
        if key in results:
            s = results[key]
            print(f"{key}: ratio {s['ratio']:.3f} "
                  + json.dumps({p: s[p].get("best_s", s[p].get("wall_s"))
                                for p in ("multibody", "reduced")}))


if __name__ == "__main__":
    sys.exit(main())
