"""The ``hpm`` command line: a thin layer over :mod:`analysis`.

Every input is checked, and every output shown to be creatable, before any
simulation starts; a bad one ends the command with exit status 2 and one line
naming the field or path, the value and what is allowed. A run stopped by a
guard exits 3, a file that cannot be written 1, SIGINT 130 and SIGTERM 143,
each with one line on stderr. Warnings (a path the valves cannot follow, a
run spent saturated or on an end stop) go to stderr and keep exit status 0.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import math
import sys
from pathlib import Path

from hpm.plant.kinematics import KinematicsError
from hpm.plant.scenario import (
    ScenarioError,
    load_scenario,
    load_yaml_text,
    read_text_file,
    validate_duration,
)
from hpm.systems.trajectories import TrajectoryError

from .experiments import Terminated, stop_on_signals
from .fit import FitError
from .io import OutputError, check_output_dir, check_output_file, strict_json
from .launch import VersionAction
from .reproduce import ReproductionError
from .simulate import SimulationError

__all__ = ["main", "build_parser", "UsageError"]


class UsageError(ValueError):
    """A command-line argument that cannot be used."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def _duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--duration = {text!r}: must be a number of seconds") from None
    if not (math.isfinite(value) and 0 < value <= 3600):
        raise argparse.ArgumentTypeError(f"--duration = {text!r}: must be in (0, 3600] s")
    return value


def _controller(text: str) -> str:
    from hpm.diagrams.variants import controller_name

    try:
        return controller_name(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--jobs = {text!r}: must be a whole number") from None
    if not 1 <= value <= 64:
        raise argparse.ArgumentTypeError(f"--jobs = {text!r}: must be in [1, 64]")
    return value


def _trajectory(text: str) -> str:
    if text in ("1", "2"):
        return text
    if text.endswith((".yaml", ".yml")):
        return text
    raise argparse.ArgumentTypeError(
        f"--trajectory = {text!r}: must be 1, 2 or a waypoint file *.yaml")


def _assignment(text: str):
    from hpm.plant.overrides import parse_assignment

    try:
        return parse_assignment(text)
    except ScenarioError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _count(flag: str, high: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} = {text!r}: must be a whole number") from None
        if not 1 <= value <= high:
            raise argparse.ArgumentTypeError(f"{flag} = {text!r}: must be in [1, {high}]")
        return value
    return parse


def _engine_args(p):
    """Where the runs execute: ``--jobs``, ``--dask-local`` or ``--scheduler``."""
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--jobs", type=_jobs, default=None,
                        help="local worker processes (the default engine; default: cores)")
    engine.add_argument("--dask-local", type=_count("--dask-local", 64), default=None,
                        metavar="N", help="a Dask LocalCluster of N worker processes")
    engine.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="an existing Dask cluster, tcp://HOST:PORT")


def _check_scheduler(args) -> None:
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://")):
        raise UsageError(f"--scheduler = {args.scheduler!r}: must be tcp://HOST:PORT")


def _open_engine(args):
    """The executor ``_engine_args`` asked for, as a context manager."""
    from hpm.analysis.sweep_engines import open_executor

    _check_scheduler(args)
    size = getattr(args, "runs_per_task", None)
    return open_executor(jobs=args.jobs, dask_local=args.dask_local, scheduler=args.scheduler,
                         **({} if size is None else {"runs_per_task": size}))


def _controller_arg(p, help="a registered controller or its alias (a-d)"):
    p.add_argument("--controller", required=True, type=_controller, help=help)


def _trajectory_arg(p, help="1, 2, or a waypoint YAML file"):
    p.add_argument("--trajectory", required=True, type=_trajectory, help=help)


def build_parser() -> argparse.ArgumentParser:
    # -q / -v before or after the command: `hpm -q simulate ...`, `hpm simulate -q ...`.
    common = argparse.ArgumentParser(add_help=False)
    talk = common.add_mutually_exclusive_group()
    talk.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                      help="print errors and warnings only: no progress, no summary")
    talk.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                      help="also print Drake's own messages (Meshcat's address, solver notes)")
    parser = _Parser(prog="hpm", description="Hydraulic parallel manipulator on Drake.",
                     parents=[common])
    parser.add_argument("--version", action=VersionAction,
                        help="print the version and the memory allocator in use")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                metavar="COMMAND")
    _add_parser = sub.add_parser

    def add_parser(name, **kw):
        return _add_parser(name, parents=[common], **kw)

    sub.add_parser = add_parser

    def set_arg(p):
        p.add_argument("--set", dest="overrides", action="append", type=_assignment, default=[],
                       metavar="KEY=VALUE", help="override a scenario field, e.g. "
                       "rig.friction.coulomb_N=15 or controller.k1_V_per_mm_s[0]=0.021; "
                       "may be repeated")

    def scenario_arg(p):
        p.add_argument("--scenario", default=None,
                       help="scenario YAML or a name in scenarios/ (default: paper)")

    p = sub.add_parser("simulate", help="one closed-loop run: log.csv, metrics.json, tracking.png")
    _controller_arg(p)
    _trajectory_arg(p)
    scenario_arg(p)
    p.add_argument("--duration", type=_duration, default=None, help="seconds (default: scenario's)")
    p.add_argument("--out", required=True, help="output folder")
    set_arg(p)
    p.set_defaults(run=_cmd_simulate)

    p = sub.add_parser("diagram", help="render a controller variant's Diagram")
    _controller_arg(p)
    scenario_arg(p)
    p.add_argument("--out", required=True, help="FILE.svg, FILE.png or FILE.pdf")
    p.add_argument("--style", choices=("figure", "drake"), default="figure",
                   help="figure: the Fig. 9 blocks and their signals (default); "
                        "drake: Drake's own graph of every system and port")
    p.set_defaults(run=_cmd_diagram)

    p = sub.add_parser("calibrate", help="the paper's valve calibration on the simulated rig")
    scenario_arg(p)
    p.add_argument("--out", default=None, help="optional JSON file for the fitted constants")
    p.set_defaults(run=_cmd_calibrate)

    p = sub.add_parser("workspace", help="desired strokes, margins and holding forces")
    scenario_arg(p)
    p.add_argument("--out", default="results", help="output folder")
    p.set_defaults(run=_cmd_workspace)

    p = sub.add_parser("compare", help="overlay several runs and list their metrics in a table")
    p.add_argument("runs", nargs="+", help="run folders (from hpm simulate or hpm reproduce)")
    p.add_argument("--out", required=True, help="output folder: compare.png, metrics.csv, "
                                                "compare.md")
    p.set_defaults(run=_cmd_compare)

    p = sub.add_parser("reproduce", help="the paper reproduction: tables, figures, report")
    p.add_argument("--scenario", default=None, action="append",
                   help="scenario YAML or name; may be repeated (default: paper, fitted and realistic)")
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.add_argument("--duration", type=_duration, default=None, help="seconds per run")
    p.add_argument("--jobs", type=_jobs, default=None, help="parallel processes (default: cores)")
    p.add_argument("--resume", action="store_true", help="keep runs already finished")
    p.add_argument("--no-animation", action="store_true", help="skip animation.html")
    set_arg(p)
    p.set_defaults(run=_cmd_reproduce)

    p = sub.add_parser("sweep", help="many runs of a sweep file: results.parquet, summary.html")
    p.add_argument("file", help="sweep YAML or a name in sweeps/ (e.g. monte_carlo)")
    p.add_argument("--samples", type=_count("--samples", 1_000_000), default=None,
                   help="samples (default: the file's)")
    p.add_argument("--duration", type=_duration, default=None, help="seconds per run")
    _engine_args(p)
    p.add_argument("--runs-per-task", type=_count("--runs-per-task", 1000), default=None,
                   metavar="N", help="runs per worker process before it is replaced "
                   "(default 20)")
    p.add_argument("--resume", action="store_true", help="keep the runs already in --out")
    p.add_argument("--out", required=True, help="output folder")
    set_arg(p)
    p.set_defaults(run=_cmd_sweep)

    p = sub.add_parser("animate", help="a 3-D animation of one run as self-contained HTML")
    _controller_arg(p)
    _trajectory_arg(p)
    scenario_arg(p)
    p.add_argument("--duration", type=_duration, default=None,
                   help="seconds (default: scenario's)")
    p.add_argument("--out", required=True, help="FILE.html")
    p.set_defaults(run=_cmd_animate)
    _add_control_design(sub, scenario_arg)
    _add_fit(sub)
    return parser


@contextlib.contextmanager
def _progress(args, total: float, unit: str, desc: str):
    """A progress bar on a terminal (not with -q): yields ``update(done,
    total)``; elsewhere a no-op."""
    if args.quiet or not sys.stderr.isatty():
        yield lambda done, total: None
        return
    from tqdm import tqdm

    with tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, leave=False) as bar:
        def update(done, total):
            bar.update(done - bar.n)

        yield update


def _load_trajectory(text: str):
    from hpm.systems.trajectories import PaperTrajectory, load_waypoints

    if text in ("1", "2"):
        return PaperTrajectory(int(text))
    if not (Path(text).exists() or Path(text).is_symlink()):
        raise TrajectoryError(f"--trajectory = {text!r}: no such file")
    # The scenario loader's checks first: a regular, small UTF-8 file of
    # plain YAML without duplicate keys.
    load_yaml_text(read_text_file(text, field="--trajectory"), text)
    return load_waypoints(text)


def _warn(command: str, lines) -> None:
    for line in lines:
        print(f"{command}: warning: {line}", file=sys.stderr)


def _cmd_simulate(args) -> int:
    from hpm.analysis.feasibility import run_warnings, trajectory_warnings
    from hpm.analysis.outputs import PARTIAL_LOG, RUN_FILES, write_partial_run, write_run
    from hpm.analysis.simulate import check_trajectory, simulate

    scenario = load_scenario(args.scenario, args.overrides)
    trajectory = _load_trajectory(args.trajectory)
    duration = validate_duration(args.duration or scenario.simulation.duration_s, scenario)
    check_output_dir(args.out, replaceable=RUN_FILES + (PARTIAL_LOG,))
    check_trajectory(trajectory, scenario, duration)  # a refusal before any warning
    _warn(args.prog, trajectory_warnings(trajectory, scenario, duration))
    try:  # simulate() checks the whole path before it builds anything
        with _progress(args, duration, "s", "simulated") as update:
            log = simulate(args.controller, trajectory, scenario, duration, progress=update)
    except SimulationError as err:
        partial = write_partial_run(err.partial_log, args.out)
        raise SimulationError(err.time, f"{err.what} (log up to then in {partial})",
                              err.partial_log) from None
    metrics = write_run(log, args.out)
    iae = ", ".join(f"{v:.2f}" for v in metrics["iae_mm_s"])
    print(f"{args.controller} on trajectory {trajectory.name} ({scenario.name}, {duration:g} s): "
          f"IAE [{iae}] mm s, contour IAE {metrics['contour_iae_mm_s']:.2f} mm s -> {args.out}")
    _warn(args.prog, run_warnings(metrics, log))
    return 0


def _cmd_diagram(args) -> int:
    from hpm.analysis.render import FORMATS, render_diagram

    if Path(args.out).suffix.lstrip(".").lower() not in FORMATS:
        raise UsageError(f"--out = {args.out!r}: must end in .svg, .png or .pdf")
    scenario = load_scenario(args.scenario)
    check_output_file(args.out)
    print(f"wrote {render_diagram(args.controller, scenario, args.out, args.style)}")
    return 0


def _cmd_compare(args) -> int:
    from hpm.analysis.compare import compare_runs
    from hpm.analysis.outputs import RunFormatError

    if len(args.runs) < 2:
        raise UsageError(f"runs: {len(args.runs)} given; compare needs at least 2 run folders")
    check_output_dir(args.out)
    try:
        written = compare_runs(args.runs, args.out)
    except RunFormatError as err:
        raise UsageError(str(err)) from None
    print(f"wrote {written['figure']}, {written['table']}, {written['report']}")
    return 0


def _cmd_calibrate(args) -> int:
    from hpm.analysis.calibration import calibration_runs, deviation_notes, run_calibration
    from hpm.analysis.io import atomic_write_text
    from hpm.plant.parameters import Valve

    scenario = load_scenario(args.scenario)
    if args.out:
        check_output_file(args.out)
    with _progress(args, len(calibration_runs(scenario)), "run", "calibration") as update:
        result = run_calibration(scenario, progress=update)
    paper = Valve()
    print(f"valve calibration on '{scenario.name}' ({len(result.commands_V)} constant-command runs)")
    print(result.table(paper.k1_V_per_mm_s, paper.k2_V_per_N))
    for note in deviation_notes(result, scenario):
        print(f"note: {note}")
    if args.out:
        atomic_write_text(args.out, strict_json({
            "scenario": scenario.name,
            "k1_V_per_mm_s": result.k1_V_per_mm_s.tolist(),
            "k2_V_per_N": result.k2_V_per_N.tolist(),
            "rig_k1_V_per_mm_s": result.true_k1_V_per_mm_s.tolist(),
            "rig_k2_V_per_N": result.true_k2_V_per_N.tolist(),
        }))
    return 0


def _cmd_workspace(args) -> int:
    from hpm.analysis.workspace import write_workspace_report

    load_scenario(args.scenario)
    check_output_dir(args.out)
    print(f"wrote {write_workspace_report(args.scenario, args.out)}")
    return 0


def _cmd_reproduce(args) -> int:
    from hpm.analysis.reproduce import DEFAULT_SCENARIOS, reproduce

    scenarios = ([load_scenario(s, args.overrides) for s in args.scenario or DEFAULT_SCENARIOS]
                 if args.scenario or args.overrides else None)
    tables = reproduce(scenarios, args.out, duration=args.duration, jobs=args.jobs,
                       resume=args.resume, animation=not args.no_animation,
                       progress=not args.quiet)
    _warn(args.prog, tables["warnings"])
    for name, claims in tables["verdicts"].items():
        summary = ", ".join(f"({k}) {v['verdict']}" for k, v in claims.items())
        print(f"{name}: claims {summary}")
    print(f"wrote {Path(args.out) / 'report.html'} and {Path(args.out) / 'tables.json'}")
    return 0


def _cmd_sweep(args) -> int:
    from hpm.analysis.sweep import ResultsError, sweep
    from hpm.analysis.sweep_engines import open_executor
    from hpm.analysis.sweep_spec import load_sweep

    spec = load_sweep(args.file, args.overrides).with_options(samples=args.samples,
                                                              duration_s=args.duration)
    _check_scheduler(args)
    options = {} if args.runs_per_task is None else {"runs_per_task": args.runs_per_task}
    try:
        with open_executor(jobs=args.jobs, dask_local=args.dask_local,
                           scheduler=args.scheduler, **options) as executor:
            table = sweep(spec, executor, out=args.out, resume=args.resume,
                          progress=not args.quiet)
    except ResultsError as err:
        raise UsageError(str(err)) from None
    statuses = table.column("status").to_pylist()
    failed = len(statuses) - statuses.count("ok")
    print(f"sweep '{spec.name}': {len(statuses)} runs, {failed} failed -> "
          f"{Path(args.out) / 'results.parquet'}, {Path(args.out) / 'summary.html'}")
    return 0


def _cmd_animate(args) -> int:
    from hpm.analysis.animate import animate

    if not args.out.endswith(".html"):
        raise UsageError(f"--out = {args.out!r}: must end in .html")
    scenario = load_scenario(args.scenario)
    trajectory = _load_trajectory(args.trajectory)
    duration = validate_duration(args.duration or scenario.simulation.duration_s, scenario)
    check_output_file(args.out)
    path, _ = animate(args.controller, trajectory, scenario, args.out, duration)
    print(f"wrote {path}")
    return 0


def _pose(text: str):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"--pose = {text!r}: must be z,alpha,beta (m, rad, rad)")
    return values


def _bounded(name: str, kind, low, high):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be a number") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be in [{low}, {high}]")
        return value
    return parse


def _add_control_design(sub, scenario_arg):
    """``hpm linearize`` and ``hpm tune`` (:mod:`hpm.analysis.linear`, :mod:`hpm.analysis.tune`)."""
    p = sub.add_parser("linearize", help="linear loop at a pose: poles, Bode, margins per variant")
    scenario_arg(p)
    p.add_argument("--pose", required=True, type=_pose, help="z,alpha,beta in m, rad, rad")
    p.add_argument("--trajectory", default="1", type=_trajectory,
                   help="path whose link-space tangent the CCPM's contour error is "
                        "linearised about (default 1)")
    p.add_argument("--path-time", type=_bounded("--path-time", float, 0.0, 3600.0), default=0.0,
                   help="where on that path, s (default 0)")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(run=_cmd_linearize)

    p = sub.add_parser("tune", help="tune K_p, K_v, K_iv and the integral limit under margins")
    _controller_arg(p, "velocity, velocity_force (K_p only), ccpm, ccpm_force (or a-d)")
    _trajectory_arg(p, "the tuning path: 1, 2, or a waypoint YAML file")
    scenario_arg(p)
    p.add_argument("--duration", type=_duration, default=None, help="seconds per run")
    p.add_argument("--seed", type=_bounded("--seed", int, 0, 2**32 - 1), default=0,
                   help="seed of the search; the same seed gives the same tuning (default 0)")
    p.add_argument("--population", type=_bounded("--population", int, 2, 50), default=5,
                   help="candidates per tuned gain in each generation (default 5)")
    p.add_argument("--generations", type=_bounded("--generations", int, 0, 100), default=6,
                   help="generations after the initial population (default 6)")
    p.add_argument("--max-saturated-share", type=_bounded("--max-saturated-share", float, 0, 1),
                   default=0.30, help="largest share of clipped valve samples (default 0.30)")
    p.add_argument("--min-gain-margin", type=_bounded("--min-gain-margin", float, 0, 40),
                   default=6.0, metavar="DB", help="gain margin bound, dB (default 6)")
    p.add_argument("--min-phase-margin", type=_bounded("--min-phase-margin", float, 0, 90),
                   default=40.0, metavar="DEG", help="phase margin bound, degrees (default 40)")
    p.add_argument("--check-poses", type=_bounded("--check-poses", int, 0, 1000), default=50,
                   metavar="N", help="path points where the best candidates' margins are "
                   "checked again, beside the search's (default 50)")
    p.add_argument("--revert-tolerance", type=_bounded("--revert-tolerance", float, 0, 1),
                   default=0.01, metavar="SHARE",
                   help="after the search, set back to its default each gain whose change buys "
                        "less than this share of the objective (default 0.01; 0: keep the "
                        "search's best)")
    p.add_argument("--absolute-margins", action="store_true",
                   help="keep the margin bounds even where the scenario's own gains miss them "
                        "(default: such a bound becomes the defaults' own worst margin)")
    p.add_argument("--robust", default=None, metavar="SWEEP",
                   help="sweep YAML or a name in sweeps/ (e.g. monte_carlo): minimise mean + 1 "
                        "std over its Monte-Carlo samples, the same for every candidate; "
                        "margins stay the nominal rig's")
    p.add_argument("--samples", type=_count("--samples", 100_000), default=None,
                   help="with --robust: samples (default: the sweep file's)")
    _engine_args(p)
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(run=_cmd_tune)


def _cmd_linearize(args) -> int:
    from hpm.analysis.linear import LinearisationError, path_tangent, write_linear

    scenario = load_scenario(args.scenario)
    trajectory = _load_trajectory(args.trajectory)
    try:
        tangent = path_tangent(trajectory, scenario.rig.geometry, args.path_time)
        result = write_linear(scenario, args.pose, tangent, args.out)
    except LinearisationError as err:
        raise UsageError(str(err)) from None
    unstable = [p for p in result["open_loop_poles_rad_s"] if p[0] > 1e-6]
    print(f"open loop at {args.pose}: {len(unstable)} unstable poles "
          f"{[round(p[0], 3) for p in unstable]} rad/s")
    for name, v in result["variants"].items():
        print(f"{name}: GM {[round(g, 1) for g in v['gain_margin_db']]} dB, PM "
              f"{[round(p, 1) for p in v['phase_margin_deg']]} deg, bandwidth "
              f"{[round(b, 2) for b in v['bandwidth_hz']]} Hz, closed loop "
              f"{'stable' if v['stable'] else 'UNSTABLE'}")
    print(f"wrote {Path(args.out) / 'linear.json'}")
    return 0


def _cmd_tune(args) -> int:
    from hpm.analysis.linear import LinearisationError
    from hpm.analysis.tune import TuneSettings, tune, write_tuning

    scenario = load_scenario(args.scenario)
    trajectory = _load_trajectory(args.trajectory)
    settings = TuneSettings(seed=args.seed, population=args.population,
                            generations=args.generations,
                            max_saturated_share=args.max_saturated_share,
                            min_gain_margin_db=args.min_gain_margin,
                            min_phase_margin_deg=args.min_phase_margin,
                            relative_margins=not args.absolute_margins,
                            check_poses=args.check_poses,
                            revert_tolerance=args.revert_tolerance)
    engine = [f for f in ("jobs", "dask_local", "scheduler", "samples")
              if getattr(args, f) is not None]
    robust = None
    if args.robust is not None:
        from hpm.analysis.sweep_spec import load_sweep
        from hpm.analysis.tune import robust_spec

        robust = load_sweep(args.robust).with_options(samples=args.samples)
        robust_spec(robust, args.controller, trajectory)  # refuses a sweep that varies gains
    elif engine:
        raise UsageError(f"--{engine[0].replace('_', '-')}: applies to a robust tuning only "
                         "(give --robust SWEEP)")
    check_output_dir(args.out)
    try:
        with (_open_engine(args) if robust is not None else contextlib.nullcontext()) as ex:
            result = tune(args.controller, trajectory, scenario, duration=args.duration,
                          settings=settings, robust=robust, executor=ex)
    except LinearisationError as err:
        raise UsageError(str(err)) from None
    write_tuning(result, args.out)
    b = result.bounds
    print(f"objective {result.default.objective:.2f} (default) -> {result.best.objective:.2f} "
          f"(tuned, {len(result.history)} candidates) under GM >= {b.gain_margin_db:.2f} dB, "
          f"PM >= {b.phase_margin_deg:.2f} deg ({b.reason}); wrote "
          f"{Path(args.out) / 'tuned.yaml'}")
    return 0


def _add_fit(sub):
    """``hpm fit`` (:mod:`hpm.analysis.fit`)."""
    p = sub.add_parser("fit", help="fit the rig to measured targets: fitted.yaml, report.md")
    p.add_argument("--targets", required=True,
                   help="targets YAML or a name in targets/ (e.g. paper_table3)")
    p.add_argument("--candidates", default="candidates",
                   help="candidate parameters YAML or a name in targets/ (default candidates)")
    p.add_argument("--fit-on", required=True, metavar="SELECTION",
                   help="comma-separated: all, a controller (a-d), a trajectory (1, 2), "
                        "CONTROLLER:TRAJECTORY, calibration, relations; the rest is held out")
    _engine_args(p)
    p.add_argument("--budget", type=_bounded("--budget", int, 2, 100_000), default=300,
                   metavar="EVALS", help="candidate rigs the search may evaluate (default 300); "
                   "the analysis at the optimum adds up to 2 n + 9 for n parameters")
    p.add_argument("--seed", type=_bounded("--seed", int, 0, 2**32 - 1), default=0,
                   help="seed of the search; the same seed gives the same fit (default 0)")
    p.add_argument("--resume", action="store_true",
                   help="continue the fit whose checkpoint is in --out")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(run=_cmd_fit)


def _cmd_fit(args) -> int:
    from hpm.analysis.fit import FitProblem, FitSettings, fit
    from hpm.analysis.fit_report import FIT_FILES, REPORT_FILES, write_fit
    from hpm.analysis.io import locked_folder
    from hpm.analysis.sweep_engines import open_executor
    from hpm.analysis.targets import load_candidates, load_targets

    targets = load_targets(args.targets)
    candidates = load_candidates(args.candidates)
    problem = FitProblem(targets, candidates, args.fit_on)
    problem.check_trajectories()
    _check_scheduler(args)
    check_output_dir(args.out, replaceable=FIT_FILES)
    settings = FitSettings(budget=args.budget, seed=args.seed)
    settings.check()
    out = Path(args.out)

    def report(phase, generation, evaluations, best):
        if not args.quiet:
            print(f"{phase} {generation}: {evaluations} evaluations, best sum of squared log "
                  f"residuals {best:.4g}", file=sys.stderr, flush=True)

    with locked_folder(out):
        for name in REPORT_FILES:  # an interrupted fit leaves no result that looks whole
            (out / name).unlink(missing_ok=True)
        with open_executor(jobs=args.jobs, dask_local=args.dask_local,
                           scheduler=args.scheduler) as executor:
            result = fit(problem, executor, settings, out=out, resume=args.resume,
                         on_generation=report)
        summary = write_fit(result, out)
    print(f"fit of '{targets.name}' on {args.fit_on}: sum of squared log residuals "
          f"{result.objective:.4g} after {result.evaluations} evaluations "
          f"({summary['wall_time_per_evaluation_s']:.2f} s each); wrote {out / 'fitted.yaml'} "
          f"and {out / 'report.md'}")
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    command = "hpm"
    try:
        with stop_on_signals() as caught:
            try:
                args = parser.parse_args(argv)
                command = args.prog = f"hpm {args.command}"
                args.quiet = getattr(args, "quiet", False)
                args.verbose = getattr(args, "verbose", False)
                # Drake's messages (Meshcat's "listening at ...") only when asked for.
                logging.getLogger("drake").setLevel(logging.INFO if args.verbose
                                                    else logging.WARNING)
                with contextlib.redirect_stdout(io.StringIO()) if args.quiet else \
                        contextlib.nullcontext():
                    code = args.run(args)
            except Exception:
                if caught.signum is None:
                    raise
                raise caught.exception() from None  # reported by a binding as another error
            if caught.signum is not None:  # swallowed by a binding
                raise caught.exception()
            return code
    except (ScenarioError, KinematicsError, TrajectoryError, UsageError, ReproductionError,
            OutputError, FitError) as err:
        print(f"{command}: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except SimulationError as err:
        print(f"{command}: error: {_one_line(err)}", file=sys.stderr)
        return 3
    except OSError as err:  # a full disk, a folder made read-only meanwhile
        where = f" {err.filename}" if err.filename else ""
        print(f"{command}: error: cannot write{where}: {err.strerror or err}; nothing of this "
              "run was kept", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{command}: interrupted by SIGINT; no partial result is left", file=sys.stderr)
        return 130
    except Terminated:
        print(f"{command}: terminated by SIGTERM; no partial result is left", file=sys.stderr)
        return 143


def _one_line(err: Exception) -> str:
    text = " ".join(str(err).split())
    return text if len(text) <= 270 else text[:267] + "..."


if __name__ == "__main__":
    sys.exit(main())
