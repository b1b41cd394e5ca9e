"""The commands about one run: ``simulate``, ``diagram``, ``compare``,
``calibrate``, ``feasibility`` and ``animate``. Each imports what it uses when
it runs."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import OutputError, RunFormatError, SimulationError, UsageError
from . import arguments as a

__all__ = ["add_parsers"]


def add_parsers(sub) -> None:
    p = sub.add_parser("simulate", help="one closed-loop run: log.csv, metrics.json, tracking.png")
    _add_run(p, "output folder")
    a.add_set(p)
    p.add_argument("--force", action="store_true",
                   help="replace the run already in --out (otherwise refused)")
    p.set_defaults(run=simulate_command)

    p = sub.add_parser("diagram", help="render a controller variant's Diagram")
    a.add_controller(p)
    a.add_scenario(p)
    p.add_argument("--out", required=True, help="FILE.svg, FILE.png or FILE.pdf")
    p.add_argument("--style", choices=("figure", "drake"), default="figure",
                   help="figure: the Fig. 9 blocks and their signals (default); "
                        "drake: Drake's own graph of every system and port")
    p.set_defaults(run=diagram_command)

    p = sub.add_parser("calibrate", help="the paper's valve calibration on the simulated rig")
    a.add_scenario(p)
    p.add_argument("--out", default=None, help="optional JSON file for the fitted constants")
    p.set_defaults(run=calibrate_command)

    p = sub.add_parser("feasibility", help="what a motion asks of each leg against its limits, "
                                           "without simulating: required.csv, feasibility.json, "
                                           "feasibility.png; exit 3 when a limit does not hold")
    a.add_scenario(p)
    a.add_trajectory(p)
    a.add_set(p)
    p.add_argument("--duration", type=a.duration, default=None,
                   help="seconds (default: the motion's, else the scenario's)")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(run=feasibility_command)

    p = sub.add_parser("compare", help="overlay several runs and list their metrics in a table")
    p.add_argument("runs", nargs="+", help="run folders (from hpm simulate or hpm reproduce)")
    p.add_argument("--out", required=True, help="output folder: compare.png, metrics.csv, "
                                                "compare.md")
    p.set_defaults(run=compare_command)

    p = sub.add_parser("animate", help="a 3-D animation of one run as self-contained HTML")
    _add_run(p, "FILE.html")
    p.set_defaults(run=animate_command)


def _add_run(p, out_help: str) -> None:
    """What names one run: controller, trajectory, scenario, duration, and --out."""
    a.add_controller(p)
    a.add_trajectory(p)
    a.add_scenario(p)
    p.add_argument("--duration", type=a.duration, default=None,
                   help="seconds (default: the motion's, else the scenario's)")
    p.add_argument("--out", required=True, help=out_help)


def simulate_command(args) -> int:
    from hpm.plant.scenario import load_scenario, validate_duration

    from ..output.files import check_output_dir
    from ..run.feasibility import run_duration, run_warnings, trajectory_warnings
    from ..run.folder import PARTIAL_LOG, RUN_FILES, TRAJECTORY_FILE, write_partial_run, write_run
    from ..run.simulation import check_trajectory, simulate

    scenario = load_scenario(args.scenario, args.overrides)
    trajectory = a.load_trajectory(args.trajectory, scenario)
    duration = validate_duration(run_duration(trajectory, scenario, args.duration), scenario)
    check_output_dir(args.out, replaceable=RUN_FILES + (TRAJECTORY_FILE, PARTIAL_LOG))
    if not args.force and Path(args.out).is_dir() and any(Path(args.out).iterdir()):
        raise OutputError(f"--out = {args.out!r}: holds a run already; give --force to replace "
                          "it, or another folder")
    check_trajectory(trajectory, scenario, duration)  # a refusal before any warning
    a.warn(args.prog, trajectory_warnings(trajectory, scenario, duration))
    try:  # simulate() checks the whole path before it builds anything
        with a.progress(args, duration, "s", "simulated") as update:
            log = simulate(args.controller, trajectory, scenario, duration, progress=update)
    except SimulationError as err:
        partial = write_partial_run(err.partial_log, args.out)
        raise SimulationError(err.time, f"{err.what} (log up to then in {partial})",
                              err.partial_log) from None
    metrics = write_run(log, args.out, extra={"command": args.command_line},
                        submit=args.figures.submit)
    iae = ", ".join(f"{v:.2f}" for v in metrics["iae_mm_s"])
    print(f"{args.controller} on trajectory {trajectory.name} ({log.scenario_label}, "
          f"{duration:g} s): "
          f"IAE [{iae}] mm s, contour IAE {metrics['contour_iae_mm_s']:.2f} mm s -> {args.out}")
    a.warn(args.prog, run_warnings(metrics, log))
    return 0


def diagram_command(args) -> int:
    from hpm.plant.scenario import load_scenario

    from ..output.drawing import FORMATS
    from ..output.files import check_output_file
    from ..run.diagram import render_diagram

    if Path(args.out).suffix.lstrip(".").lower() not in FORMATS:
        raise UsageError(f"--out = {args.out!r}: must end in .svg, .png or .pdf")
    scenario = load_scenario(args.scenario)
    check_output_file(args.out)
    print(f"wrote {render_diagram(args.controller, scenario, args.out, args.style)}")
    return 0


def compare_command(args) -> int:
    from ..output.files import check_output_dir
    from ..run.compare import compare_runs

    if len(args.runs) < 2:
        raise UsageError(f"runs: {len(args.runs)} given; compare needs at least 2 run folders")
    check_output_dir(args.out)
    try:
        written = compare_runs(args.runs, args.out)
    except RunFormatError as err:
        raise UsageError(str(err)) from None
    print(f"wrote {written['figure']}, {written['table']}, {written['report']}")
    return 0


def calibrate_command(args) -> int:
    from hpm.plant.parameters import Valve
    from hpm.plant.scenario import load_scenario

    from ..output.files import atomic_write_json, check_output_file
    from ..run.calibration import calibration_runs, deviation_notes, run_calibration

    scenario = load_scenario(args.scenario)
    if args.out:
        check_output_file(args.out)
    with a.progress(args, len(calibration_runs(scenario)), "run", "calibration") as update:
        result = run_calibration(scenario, progress=update)
    paper = Valve()
    print(f"valve calibration on '{scenario.name}' ({len(result.commands_V)} constant-command runs)")
    print(result.table(paper.k1_V_per_mm_s, paper.k2_V_per_N))
    for note in deviation_notes(result, scenario):
        print(f"note: {note}")
    if args.out:
        atomic_write_json(args.out, {
            "scenario": scenario.name,
            "k1_V_per_mm_s": result.k1_V_per_mm_s.tolist(),
            "k2_V_per_N": result.k2_V_per_N.tolist(),
            "rig_k1_V_per_mm_s": result.true_k1_V_per_mm_s.tolist(),
            "rig_k2_V_per_N": result.true_k2_V_per_N.tolist(),
        })
    return 0


def feasibility_command(args) -> int:
    from hpm.plant.scenario import load_scenario, validate_duration

    from ..output.files import check_output_dir
    from ..run.feasibility import binding_line, required_motion, run_duration
    from ..run.feasibility_report import FEASIBILITY_FILES, write_feasibility

    scenario = load_scenario(args.scenario, args.overrides)
    trajectory = a.load_trajectory(args.trajectory, scenario)
    duration = validate_duration(run_duration(trajectory, scenario, args.duration), scenario)
    check_output_dir(args.out, replaceable=FEASIBILITY_FILES)
    requirement = required_motion(trajectory, scenario, duration)
    summary, binding = write_feasibility(requirement, args.out)
    print(f"trajectory {trajectory.name} on {scenario.name} ({duration:g} s, "
          f"{summary['samples']} samples; friction excluded): peaks as shares of their limits")
    for leg in summary["legs"]:
        print(f"leg {leg['leg']}: length {leg['length_m']['min']:.4f}-"
              f"{leg['length_m']['max']:.4f} m in {leg['length_m']['stroke']} m, "
              + ", ".join(f"{name} {leg[key]['share']:.0%}" for name, key in (
                  ("force and pressure", "force_N"), ("flow", "flow_m3_s"),
                  ("command", "command_V"))))
    print(f"wrote {', '.join(str(Path(args.out) / f) for f in FEASIBILITY_FILES)}")
    if binding is not None:
        print(f"{args.prog}: {binding_line(requirement, binding)}", file=sys.stderr)
        return 3
    return 0


def animate_command(args) -> int:
    from hpm.plant.scenario import load_scenario, validate_duration

    from ..output.files import check_output_file
    from ..run.animation import animate
    from ..run.feasibility import run_duration

    if not args.out.endswith(".html"):
        raise UsageError(f"--out = {args.out!r}: must end in .html")
    scenario = load_scenario(args.scenario)
    trajectory = a.load_trajectory(args.trajectory, scenario)
    duration = validate_duration(run_duration(trajectory, scenario, args.duration), scenario)
    check_output_file(args.out)
    path, _ = animate(args.controller, trajectory, scenario, args.out, duration)
    print(f"wrote {path}")
    return 0
