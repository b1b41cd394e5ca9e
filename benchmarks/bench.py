"""Speed of the closed loops against the bare plant, and step convergence.

Writes benchmarks/results.json and prints a table. Run with ``make bench``.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.primitives import ConstantVectorSource  # noqa: E402

from analysis.experiments import run_grid  # noqa: E402
from analysis.io import atomic_write_text  # noqa: E402
from analysis.metrics import iae_mm_s  # noqa: E402
from analysis.simulate import simulate  # noqa: E402
from diagrams.variants import CONTROLLERS  # noqa: E402
from plant.multibody import add_rig_plant, set_platform_state, static_equilibrium_forces  # noqa: E402
from plant.scenario import load_scenario  # noqa: E402
from systems.trajectories import PaperTrajectory  # noqa: E402


def bare_plant_seconds(scenario, duration: float, repeats: int = 3) -> float:
    """The same MultibodyPlant, step and duration, driven by constant forces."""
    best = np.inf
    for _ in range(repeats):
        builder = DiagramBuilder()
        model = add_rig_plant(builder, scenario.rig, scenario.simulation.time_step_s)
        q0 = PaperTrajectory(1).evaluate(0.0)[0]
        forces = static_equilibrium_forces(model, q0)
        source = builder.AddSystem(ConstantVectorSource(forces))
        builder.Connect(source.get_output_port(), model.plant.get_actuation_input_port())
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        set_platform_state(model, model.plant.GetMyContextFromRoot(context), q0)
        simulator = Simulator(diagram, context)
        simulator.Initialize()
        start = time.perf_counter()
        simulator.AdvanceTo(duration)
        best = min(best, time.perf_counter() - start)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results.json"))
    args = parser.parse_args(argv)
    scenario = load_scenario("paper")
    duration = args.duration
    bare = bare_plant_seconds(scenario, duration, args.repeats)
    variants = {}
    for controller in CONTROLLERS:
        for trajectory in (1, 2):
            runs = [simulate(controller, trajectory, scenario, duration) for _ in range(args.repeats)]
            advance = min(r.timings["advance_s"] for r in runs)
            total = min(r.timings["total_s"] for r in runs)
            variants[f"{controller}/{trajectory}"] = {
                "advance_s": advance, "total_s": total,
                "real_time_factor": duration / advance,
                "ratio_to_bare": advance / bare, "total_ratio_to_bare": total / bare}
    # Actuator fidelity: the same closed loop with each actuator model.
    import dataclasses as dc

    fidelity = {}
    for label, model, realisation in (("steady", "steady", "primitives"),
                                      ("steady_leaf", "steady", "leaf"),
                                      ("compressible", "compressible", "leaf")):
        variant = dc.replace(scenario, rig=dc.replace(scenario.rig, cylinder=dc.replace(
            scenario.rig.cylinder, model=model)), simulation=dc.replace(
            scenario.simulation, actuator_realisation=realisation))
        fidelity[label] = min(simulate("velocity_force", 1, variant, duration).timings["total_s"]
                              for _ in range(args.repeats))
    fidelity["compressible_over_steady"] = fidelity["compressible"] / fidelity["steady"]

    half = dc.replace(scenario, simulation=dc.replace(
        scenario.simulation, time_step_s=scenario.simulation.time_step_s / 2))
    convergence = {}
    for controller in CONTROLLERS:
        for trajectory in (1, 2):
            full = iae_mm_s(simulate(controller, trajectory, scenario, duration))
            halved = iae_mm_s(simulate(controller, trajectory, half, duration))
            convergence[f"{controller}/{trajectory}"] = {
                "iae_mm_s": full.tolist(), "iae_half_step_mm_s": halved.tolist(),
                "max_relative_change": float(np.max(np.abs(halved - full) / np.abs(full))),
                "max_absolute_change_mm_s": float(np.max(np.abs(halved - full)))}
    # The reproduction's eight default runs, in parallel, without reports.
    start = time.perf_counter()
    run_grid(scenario, duration=duration)
    grid_seconds = time.perf_counter() - start
    peak_mib = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                   resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024.0
    results = {
        "duration_s": duration, "time_step_s": scenario.simulation.time_step_s,
        "bare_plant_s": bare, "bare_real_time_factor": duration / bare,
        "variants": variants, "actuator_fidelity_s": fidelity, "step_convergence": convergence,
        "eight_runs_wall_s": grid_seconds, "peak_memory_MiB": peak_mib,
    }
    atomic_write_text(args.out, json.dumps(results, indent=2))
    print(f"bare plant: {bare:.3f} s for {duration:g} s ({duration / bare:.1f}x real time)")
    print("variant/trajectory      advance [s]  RTF   ratio  total [s]  total ratio")
    for key, v in variants.items():
        print(f"{key:22s}  {v['advance_s']:10.3f}  {v['real_time_factor']:4.1f}  {v['ratio_to_bare']:5.2f}"
              f"  {v['total_s']:9.3f}  {v['total_ratio_to_bare']:5.2f}")
    print(f"velocity_force/1 with the steady actuator {fidelity['steady']:.3f} s (as a LeafSystem "
          f"{fidelity['steady_leaf']:.3f} s), compressible {fidelity['compressible']:.3f} s: "
          f"{fidelity['compressible_over_steady']:.2f}x")
    print("IAE change with the plant step halved (max over cylinders):")
    for key, v in convergence.items():
        print(f"  {key:22s} {v['max_relative_change']:7.3%}  ({v['max_absolute_change_mm_s']:.3f} mm s)")
    print(f"eight default runs: {grid_seconds:.2f} s wall, peak memory {peak_mib:.0f} MiB")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
