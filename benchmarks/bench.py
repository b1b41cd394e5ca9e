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
from pydrake.trajectories import PiecewisePolynomial  # noqa: E402
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource  # noqa: E402

from hpm.analysis.paper.experiments import run_grid  # noqa: E402
from hpm.analysis.output.files import atomic_write_text  # noqa: E402
from hpm.analysis.run.metrics import iae_mm_s  # noqa: E402
from hpm.analysis.run.simulation import simulate  # noqa: E402
from hpm.diagrams.rig import implicit_damping  # noqa: E402
from hpm.diagrams.variants import CONTROLLERS  # noqa: E402
from hpm.plant.dynamics import RigDynamicsModel, inverse_dynamics  # noqa: E402
from hpm.plant.kinematics import inverse_kinematics, length_rates  # noqa: E402
from hpm.plant.multibody import (  # noqa: E402
    add_rig_plant, set_platform_state, static_equilibrium_forces, stroke_state)
from hpm.plant.scenario import load_scenario  # noqa: E402
from hpm.systems.trajectories import PaperTrajectory, resolve_trajectory  # noqa: E402


def _advance_seconds(builder, model, duration: float, q0, q_dot0=None):
    """Build, start the platform at ``(q0, q_dot0)`` and time ``AdvanceTo(duration)``:
    ``(wall seconds, plant context)``."""
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = model.plant.GetMyContextFromRoot(context)
    set_platform_state(model, plant_context, q0, q_dot0)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    return time.perf_counter() - start, plant_context


# The floors under constant forces start at rest at trajectory 1's first pose.
FLOOR_POSE = PaperTrajectory(1).evaluate(0.0)[0]
# The drifting floor rises through this share of the stroke left above its
# start over the run: it moves for the whole run and stays off the end stops.
DRIFT_SHARE = 0.3


def bare_plant_seconds(scenario, duration: float, repeats: int = 3, *,
                       drift: bool = False) -> tuple[float, np.ndarray]:
    """The same MultibodyPlant (with the valve damping SAP applies), step and
    duration, driven by constant forces: those that hold it at rest at
    trajectory 1's start, or with ``drift`` those plus the damping force of
    a steady rise (``DRIFT_SHARE`` of the stroke above the start over the
    run), so it moves at a nearly steady speed under constant forces.
    Returns (best wall time, stroke lengths at the end [m])."""
    _, damping = implicit_damping(scenario)
    q0 = FLOOR_POSE
    if drift:
        if damping is None:
            raise ValueError("the drifting floor needs the damping the plant applies "
                             "(the steady actuator without Coulomb friction, "
                             "rig.actuator.implicit_damping_share > 0)")
        rate = DRIFT_SHARE * (scenario.rig.geometry.max_length_m
                              - np.max(inverse_kinematics(q0, scenario.rig))) / duration
    best = np.inf
    for _ in range(repeats):
        builder = DiagramBuilder()
        model = add_rig_plant(builder, scenario.rig, scenario.simulation.time_step_s,
                              stroke_damping=damping)
        forces = static_equilibrium_forces(model, q0)
        if drift:
            forces = forces + damping * rate
        source = builder.AddSystem(ConstantVectorSource(forces))
        builder.Connect(source.get_output_port(), model.plant.get_actuation_input_port())
        seconds, plant_context = _advance_seconds(builder, model, duration, q0)
        best = min(best, seconds)
    return best, stroke_state(model, plant_context)[0]


def moving_plant_seconds(scenario, duration: float, repeats: int = 3,
                         trajectory=1) -> tuple[float, float]:
    """The same MultibodyPlant moving along ``trajectory`` (1, 2 or any
    :class:`~hpm.systems.trajectories.Trajectory` of the rig), open loop: the
    exact computed forces plus, against the damping the plant applies, that
    damping at the desired stroke rates, from Drake's own TrajectorySource
    (C++, first-order hold at the plant step). No controller or actuator systems. The solve costs more
    on a moving plant than on a resting one (the constant-force floor):
    SAP's Newton iterations. Returns (best wall time, worst stroke error [m])."""
    rig = scenario.rig
    dt = scenario.simulation.time_step_s
    _, damping = implicit_damping(scenario)
    times = np.arange(int(round(duration / dt)) + 1) * dt
    q, q_dot, q_ddot = resolve_trajectory(trajectory).evaluate(times)
    forces = inverse_dynamics(RigDynamicsModel.from_rig(rig), q, q_dot, q_ddot)
    lengths = inverse_kinematics(q, rig)
    if damping is not None:
        forces = forces + damping * length_rates(q, q_dot, rig)
    best, error = np.inf, 0.0
    for _ in range(repeats):
        builder = DiagramBuilder()
        model = add_rig_plant(builder, rig, dt, stroke_damping=damping)
        plant = model.plant
        force = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, forces.T)))
        builder.Connect(force.get_output_port(), plant.get_actuation_input_port())
        seconds, plant_context = _advance_seconds(builder, model, duration, q[0], q_dot[0])
        best = min(best, seconds)
        error = np.max(np.abs(stroke_state(model, plant_context)[0] - lengths[-1]))
    return best, float(error)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results.json"))
    args = parser.parse_args(argv)
    scenario = load_scenario("paper")
    duration = args.duration
    # The reproduction's eight default runs, in parallel, without reports;
    # best of the repeats like every other figure here, all of them kept.
    # First, while this process is small: its workers are forked from it.
    grid_walls = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        run_grid(scenario, duration=duration)
        grid_walls.append(time.perf_counter() - start)
    grid_seconds = min(grid_walls)
    peak_mib = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                   resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024.0
    # This VM's speed drifts by tens of percent over seconds to minutes, so
    # each closed loop is timed right after its three floors (the plant at
    # rest, drifting under constant forces, and moving open loop along the
    # same trajectory) and the ratios are taken within each set; the median
    # over the repeats is reported with the best of each.
    keys = [f"{c}/{t}" for c in CONTROLLERS for t in (1, 2)]
    floor_names = ("rest", "drifting", "moving")
    walls = {k: [] for k in keys}
    totals = {k: [] for k in keys}
    floor_walls = {k: {f: [] for f in floor_names} for k in keys}
    errors = {}
    for _ in range(args.repeats):
        for key in keys:
            controller, trajectory = key.split("/")
            timed = floor_walls[key]
            timed["rest"].append(bare_plant_seconds(scenario, duration, 1)[0])
            seconds, drift_lengths = bare_plant_seconds(scenario, duration, 1, drift=True)
            timed["drifting"].append(seconds)
            floor, errors[int(trajectory)] = moving_plant_seconds(scenario, duration, 1,
                                                                  int(trajectory))
            timed["moving"].append(floor)
            run = simulate(controller, int(trajectory), scenario, duration)
            walls[key].append(run.timings["advance_s"])
            totals[key].append(run.timings["total_s"])
    best_floor = {f: min(w for k in keys for w in floor_walls[k][f]) for f in ("rest", "drifting")}
    moving = {t: min(w for k in keys if k.endswith(f"/{t}") for w in floor_walls[k]["moving"])
              for t in (1, 2)}
    variants = {}
    for key in keys:
        advance, total = min(walls[key]), min(totals[key])
        # Best over best of equally many runs: the variant's and the floors
        # timed just before each of them (a least of more runs is lower).
        best = {name: min(floor_walls[key][name]) for name in floor_names}
        v = {"advance_s": advance, "total_s": total, "real_time_factor": duration / advance,
             "advance_each_s": walls[key], "floor_each_s": floor_walls[key]}
        for name in floor_names:
            each = list(np.divide(walls[key], floor_walls[key][name]))
            v[f"ratio_to_{name}_each"] = each
            v[f"ratio_to_{name}"] = float(np.median(each))
            v[f"ratio_of_best_to_{name}"] = advance / best[name]
        v["total_ratio_to_moving"] = total / best["moving"]
        variants[key] = v
    # The floors against each other, within each set.
    def floor_ratio(above, below, trajectories=(1, 2)):
        return float(np.median([a / b for k in keys if int(k.split("/")[1]) in trajectories
                                for a, b in zip(floor_walls[k][above], floor_walls[k][below])]))

    floor_ratios = {"drifting/rest": floor_ratio("drifting", "rest")}
    for t in (1, 2):
        floor_ratios[f"moving {t}/rest"] = floor_ratio("moving", "rest", (t,))
        floor_ratios[f"moving {t}/drifting"] = floor_ratio("moving", "drifting", (t,))
    # Actuator fidelity: the same closed loop with each actuator model.
    import dataclasses as dc

    fidelity = {}
    from hpm.plant.parameters import CompressibleActuator, SteadyActuator

    for label, actuator in (("steady", SteadyActuator()), ("compressible", CompressibleActuator())):
        variant = dc.replace(scenario, rig=dc.replace(scenario.rig, actuator=actuator))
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
    targets = _targets(variants, convergence, grid_seconds, peak_mib)
    results = {
        "duration_s": duration, "time_step_s": scenario.simulation.time_step_s,
        "repeats": args.repeats, "bare_plant_s": best_floor["rest"],
        "bare_real_time_factor": duration / best_floor["rest"],
        "drifting_plant_s": best_floor["drifting"], "drift_share_of_stroke": DRIFT_SHARE,
        "drifting_start_lengths_m": inverse_kinematics(FLOOR_POSE, scenario.rig).tolist(),
        "drifting_end_lengths_m": drift_lengths.tolist(),
        "moving_plant_s": {str(t): v for t, v in moving.items()},
        "floor_ratios_median": floor_ratios,
        "moving_plant_final_error_m": {str(t): v for t, v in errors.items()},
        "variants": variants, "actuator_fidelity_s": fidelity, "step_convergence": convergence,
        "eight_runs_wall_s": grid_seconds, "eight_runs_each_s": grid_walls,
        "peak_memory_MiB": peak_mib, "targets": targets,
    }
    atomic_write_text(args.out, json.dumps(results, indent=2))
    rest, drifting = best_floor["rest"], best_floor["drifting"]
    print(f"bare plant at rest (constant forces): {rest:.3f} s for {duration:g} s "
          f"({duration / rest:.1f}x real time)")
    rise = 1e3 * (np.array(results["drifting_end_lengths_m"])
                  - results["drifting_start_lengths_m"])
    print(f"bare plant drifting under constant forces (cylinders {', '.join(f'{r:+.0f}' for r in rise)}"
          f" mm over the run): {drifting:.3f} s ({duration / drifting:.1f}x real time)")
    for t, floor in moving.items():
        print(f"bare plant moving along trajectory {t} (open-loop computed forces): {floor:.3f} s "
              f"({duration / floor:.1f}x real time, {errors[t] * 1e3:.2f} mm off at the end)")
    print("floors against each other, median over the sets: " + ", ".join(
        f"{name} {ratio:.2f}x" for name, ratio in floor_ratios.items()))
    print(f"closed loops, best of {args.repeats}; x floor is the median over the repeats of "
          "each run over the floor timed just before it")
    print("variant/trajectory      advance [s]  RTF   best/best  x moving (each)"
          "                 x drifting  x at rest  total [s]")
    for key, v in variants.items():
        each = " ".join(f"{r:.2f}" for r in v["ratio_to_moving_each"])
        print(f"{key:22s}  {v['advance_s']:10.3f}  {v['real_time_factor']:4.1f}  "
              f"{v['ratio_of_best_to_moving']:9.2f}  {v['ratio_to_moving']:5.2f} ({each})  "
              f"{v['ratio_to_drifting']:10.2f}  {v['ratio_to_rest']:9.2f}  {v['total_s']:9.3f}")
    print(f"velocity_force/1 with the steady actuator {fidelity['steady']:.3f} s (as a LeafSystem "
          f"{fidelity['compressible_over_steady']:.2f}x")
    print("IAE change with the plant step halved (max over cylinders):")
    for key, v in convergence.items():
        print(f"  {key:22s} {v['max_relative_change']:7.3%}  ({v['max_absolute_change_mm_s']:.3f} mm s)")
    print(f"eight default runs: {grid_seconds:.2f} s wall (best of "
          f"{', '.join(f'{w:.2f}' for w in grid_walls)}), peak memory {peak_mib:.0f} MiB")
    print("targets:")
    for name, target in targets.items():
        print(f"  {name:34s} {'met' if target['met'] else 'NOT met':7s}  {target['measured']}")
    print(f"wrote {args.out}")
    return 0


def _worst(variants: dict, field: str) -> dict:
    key = max(variants, key=lambda k: variants[k][field])
    return {"value": variants[key][field], "variant": key}


# The speed targets: every variant within 1.3x the bare plant, the eight
# default runs in 3.5 s and 2 GiB, no IAE changed by more than 1 % by halving
# the step. A ratio target is met when the worst variant's median over the
# paired repeats is within it; the worst best-over-best is reported beside it.
RATIO_LIMIT, EIGHT_RUNS_S, PEAK_MIB, STEP_CHANGE = 1.3, 3.5, 2048.0, 0.01


def _targets(variants: dict, convergence: dict, grid_seconds: float, peak_mib: float) -> dict:
    targets = {}
    for name, floor in (("within 1.3x the plant at rest", "rest"),
                        ("within 1.3x the plant drifting", "drifting"),
                        ("within 1.3x the plant moving", "moving")):
        worst = _worst(variants, f"ratio_to_{floor}")
        worst_best = _worst(variants, f"ratio_of_best_to_{floor}")
        targets[name] = {
            "limit": RATIO_LIMIT, "worst_median_of_pairs": worst, "worst_best_over_best": worst_best,
            "met": worst["value"] <= RATIO_LIMIT,
            "measured": (f"worst {worst['value']:.2f}x ({worst['variant']}) as the median of "
                         f"pairs, {worst_best['value']:.2f}x ({worst_best['variant']}) best over "
                         "best")}
    step = max(convergence, key=lambda k: convergence[k]["max_relative_change"])
    change = convergence[step]["max_relative_change"]
    targets["step halved changes IAE <= 1 %"] = {
        "limit": STEP_CHANGE, "worst": {"value": change, "variant": step},
        "met": change <= STEP_CHANGE, "measured": f"worst {change:.3%} ({step})"}
    targets["eight runs <= 3.5 s, < 2 GiB"] = {
        "limit_s": EIGHT_RUNS_S, "limit_MiB": PEAK_MIB, "wall_s": grid_seconds,
        "peak_MiB": peak_mib, "met": grid_seconds <= EIGHT_RUNS_S and peak_mib < PEAK_MIB,
        "measured": f"{grid_seconds:.2f} s, {peak_mib:.0f} MiB"}
    return targets


if __name__ == "__main__":
    sys.exit(main())
