"""The study commands: ``reproduce``, ``sweep``, ``linearize``, ``tune``
and ``fit``. Each imports what it uses when it runs."""

from __future__ import annotations

import contextlib
from pathlib import Path

from ..errors import LinearisationError, UsageError
from . import arguments as a

__all__ = ["add_parsers"]


def add_parsers(sub) -> None:
    _add_reproduce(sub)
    _add_sweep(sub)
    _add_linearize(sub)
    _add_tune(sub)
    _add_fit(sub)


def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper reproduction: tables, figures, report")
    p.add_argument("--scenario", default=None, action="append",
                   help="scenario YAML or name; may be repeated (default: paper, fitted and realistic)")
    p.add_argument("--out", default="results", help="output folder (default results/)")
    p.add_argument("--duration", type=a.duration, default=None, help="seconds per run")
    p.add_argument("--jobs", type=a.jobs, default=None, help="parallel processes (default: cores)")
    p.add_argument("--resume", action="store_true", help="keep runs already finished")
    p.add_argument("--no-animation", action="store_true", help="skip animation.html")
    a.add_set(p)
    p.set_defaults(run=reproduce_command)


def _add_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="many runs of a sweep file: results.parquet, summary.html")
    p.add_argument("file", help="sweep YAML or a name in sweeps/ (e.g. monte_carlo)")
    p.add_argument("--samples", type=a.count("--samples", 1_000_000), default=None,
                   help="samples (default: the file's)")
    p.add_argument("--duration", type=a.duration, default=None, help="seconds per run")
    a.add_engine(p)
    p.add_argument("--runs-per-task", type=a.count("--runs-per-task", 1000), default=None,
                   metavar="N", help="runs per worker process before it is replaced "
                   "(default 20)")
    p.add_argument("--resume", action="store_true", help="keep the runs already in --out")
    p.add_argument("--out", required=True, help="output folder")
    a.add_set(p)
    p.set_defaults(run=sweep_command)


def _add_linearize(sub) -> None:
    p = sub.add_parser("linearize", help="linear loop at a pose: poles, Bode, margins per variant")
    a.add_scenario(p)
    p.add_argument("--pose", required=True, type=a.pose,
                   help="the pose in the rig's coordinates: z,alpha,beta (m, rad, rad) on the "
                        "paper's rig, x,y,z,roll,pitch,yaw (m, m, m, rad, rad, rad) on a free "
                        "platform")
    p.add_argument("--trajectory", default=None, type=a.trajectory_label,
                   help="path whose link-space tangent the CCPM's contour error is "
                        "linearised about: 1, 2, a motion's name (heave, roll_yaw, sway) or a "
                        "motion or waypoint YAML file (default: 1 on the paper's rig, heave "
                        "on any other)")
    p.add_argument("--path-time", type=a.bounded("--path-time", float, 0.0, 3600.0), default=0.0,
                   help="where on that path, s (default 0)")
    p.add_argument("--format", action="append", default=[], choices=("mat", "npz"),
                   help="also write the matrices as linear.mat (MATLAB) or linear.npz; "
                        "may be repeated")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(run=linearize_command)


def _add_tune(sub) -> None:
    p = sub.add_parser("tune", help="tune K_p, K_v, K_iv and the integral limit under margins")
    a.add_controller(p, "velocity, velocity_force (K_p only), ccpm, ccpm_force (or a-d)")
    a.add_trajectory(p, "the tuning path: 1, 2, a motion (heave, roll_yaw, sway) or a motion or "
                        "waypoint YAML file")
    a.add_scenario(p)
    p.add_argument("--duration", type=a.duration, default=None, help="seconds per run")
    p.add_argument("--seed", type=a.bounded("--seed", int, 0, 2**32 - 1), default=0,
                   help="seed of the search; the same seed gives the same tuning (default 0)")
    p.add_argument("--population", type=a.bounded("--population", int, 2, 50), default=5,
                   help="candidates per tuned gain in each generation (default 5)")
    p.add_argument("--generations", type=a.bounded("--generations", int, 0, 100), default=6,
                   help="generations after the initial population (default 6)")
    p.add_argument("--max-saturated-share", type=a.bounded("--max-saturated-share", float, 0, 1),
                   default=0.30, help="largest share of clipped valve samples (default 0.30)")
    p.add_argument("--min-gain-margin", type=a.bounded("--min-gain-margin", float, 0, 40),
                   default=6.0, metavar="DB", help="gain margin bound, dB (default 6)")
    p.add_argument("--min-phase-margin", type=a.bounded("--min-phase-margin", float, 0, 90),
                   default=40.0, metavar="DEG", help="phase margin bound, degrees (default 40)")
    p.add_argument("--check-poses", type=a.bounded("--check-poses", int, 0, 1000), default=50,
                   metavar="N", help="path points where the best candidates' margins are "
                   "checked again, beside the search's (default 50)")
    p.add_argument("--revert-tolerance", type=a.bounded("--revert-tolerance", float, 0, 1),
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
    p.add_argument("--samples", type=a.count("--samples", 100_000), default=None,
                   help="with --robust: samples (default: the sweep file's)")
    a.add_engine(p)
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(run=tune_command)


def _add_fit(sub) -> None:
    p = sub.add_parser("fit", help="fit the rig to measured targets: fitted.yaml, report.md")
    p.add_argument("--targets", required=True,
                   help="targets YAML or a name in targets/ (e.g. paper_table3)")
    p.add_argument("--candidates", default="candidates",
                   help="candidate parameters YAML or a name in targets/ (default candidates)")
    p.add_argument("--fit-on", required=True, metavar="SELECTION",
                   help="comma-separated: all, a controller (a-d), a trajectory (1, 2), "
                        "CONTROLLER:TRAJECTORY, calibration, relations; the rest is held out")
    a.add_engine(p)
    p.add_argument("--budget", type=a.bounded("--budget", int, 2, 100_000), default=300,
                   metavar="EVALS", help="candidate rigs the search may evaluate (default 300); "
                   "the analysis at the optimum adds up to 2 n + 9 for n parameters")
    p.add_argument("--seed", type=a.bounded("--seed", int, 0, 2**32 - 1), default=0,
                   help="seed of the search; the same seed gives the same fit (default 0)")
    p.add_argument("--ensemble", type=a.bounded("--ensemble", int, 0, 100_000), default=None,
                   metavar="N", help="rigs of the ensemble that gives every value its 90 %% "
                   "interval, each run on every target run (default: the targets file's "
                   "measurement_error.ensemble; 0: none)")
    p.add_argument("--resume", action="store_true",
                   help="continue the fit whose checkpoint is in --out")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(run=fit_command)


def reproduce_command(args) -> int:
    from hpm.plant.scenario import load_scenario

    from ..paper.reproduction import DEFAULT_SCENARIOS, reproduce

    scenarios = ([load_scenario(s, args.overrides) for s in args.scenario or DEFAULT_SCENARIOS]
                 if args.scenario or args.overrides else None)
    tables = reproduce(scenarios, args.out, duration=args.duration, jobs=args.jobs,
                       resume=args.resume, animation=not args.no_animation,
                       progress=a.show_progress(args))
    a.warn(args.prog, tables["warnings"])
    for name, claims in tables["verdicts"].items():
        summary = ", ".join(f"({k}) {v['verdict']}" for k, v in claims.items())
        print(f"{name}: claims {summary}")
    print(f"wrote {Path(args.out) / 'report.html'} and {Path(args.out) / 'tables.json'}")
    return 0


def sweep_command(args) -> int:
    from ..output.files import check_output_dir, locked_folder
    from ..sweep.engine import sweep
    from ..sweep.spec import load_sweep

    a.check_scheduler(args)
    spec = load_sweep(args.file, args.overrides).with_options(samples=args.samples,
                                                              duration_s=args.duration)
    check_output_dir(args.out)
    options = {} if args.runs_per_task is None else {"runs_per_task": args.runs_per_task}
    # The engine first: a scheduler that does not answer leaves no folder behind.
    with a.open_engine(args, **options) as executor, locked_folder(args.out):
        table = sweep(spec, executor, out=args.out, resume=args.resume,
                      progress=a.show_progress(args))
    statuses = table.column("status").to_pylist()
    failed = len(statuses) - statuses.count("ok")
    causes = sorted({s for s in statuses if s != "ok"})
    print(f"sweep '{spec.name}': {len(statuses)} runs, {failed} failed"
          f"{' (' + ', '.join(causes) + ')' if causes else ''} -> "
          f"{Path(args.out) / 'results.parquet'}, {Path(args.out) / 'summary.html'}")
    return 0


def default_linear_path(scenario) -> str:
    """The path ``hpm linearize`` takes the CCPM's tangent from when none is
    named: the paper's trajectory 1 on its rig, the heave motion on any other
    (it moves only ``z``, which every support leaves)."""
    from hpm.plant.parameters import Support

    return "1" if isinstance(scenario.rig.support, Support) else "heave"


def linearize_command(args) -> int:
    from hpm.systems.trajectories import check_rig_and_path
    from hpm.plant.scenario import load_scenario

    from ..design.linear import write_linear
    from ..design.plant_model import check_supported, path_tangent
    from ..output.files import check_output_dir

    scenario = load_scenario(args.scenario)
    a.check_pose_count(args.pose, scenario)
    trajectory = a.load_trajectory(args.trajectory or default_linear_path(scenario), scenario)
    check_rig_and_path(scenario, trajectory)  # the path gives the rig's coordinates
    check_output_dir(args.out)
    try:
        check_supported(scenario)
        tangent = path_tangent(trajectory, scenario.rig, args.path_time)
        result = write_linear(scenario, args.pose, tangent, args.out, formats=args.format)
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


def tune_command(args) -> int:
    from hpm.plant.scenario import load_scenario

    from ..design.tuning import TuneSettings, robust_spec, tune
    from ..design.tuning_report import write_tuning
    from ..output.files import check_output_dir

    scenario = load_scenario(args.scenario)
    trajectory = a.load_trajectory(args.trajectory, scenario)
    settings = TuneSettings(seed=args.seed, population=args.population,
                            generations=args.generations,
                            max_saturated_share=args.max_saturated_share,
                            min_gain_margin_db=args.min_gain_margin,
                            min_phase_margin_deg=args.min_phase_margin,
                            relative_margins=not args.absolute_margins,
                            check_poses=args.check_poses,
                            revert_tolerance=args.revert_tolerance)
    engine = [f for f in ("jobs", "dask_local", "scheduler", "dashboard", "samples",
                          "max_memory_per_run")
              if getattr(args, f) is not None]
    robust = None
    if args.robust is not None:
        from ..sweep.spec import load_sweep

        robust = load_sweep(args.robust).with_options(samples=args.samples)
        robust_spec(robust, args.controller, trajectory)  # refuses a sweep that varies gains
    elif engine:
        raise UsageError(f"--{engine[0].replace('_', '-')}: applies to a robust tuning only "
                         "(give --robust SWEEP)")
    check_output_dir(args.out)
    try:
        with (a.open_engine(args) if robust is not None else contextlib.nullcontext()) as ex:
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


def fit_command(args) -> int:
    from ..fit.candidates import load_candidates
    from ..fit.problem import FitProblem, FitSettings
    from ..fit.progress import FitProgress
    from ..fit.report import FIT_FILES, REPORT_FILES, write_fit
    from ..fit.search import fit
    from ..fit.targets import load_targets
    from ..output.files import check_output_dir, locked_folder

    a.check_scheduler(args)
    targets = load_targets(args.targets)
    candidates = load_candidates(args.candidates)
    problem = FitProblem(targets, candidates, args.fit_on)
    problem.check_trajectories()
    check_output_dir(args.out, replaceable=FIT_FILES)
    settings = FitSettings(budget=args.budget, seed=args.seed, ensemble=args.ensemble)
    settings.check()
    out = Path(args.out)

    # The objective the lines call "best": the sum of squared log residuals.
    progress = FitProgress() if a.show_progress(args) else None
    # The engine first: a scheduler that does not answer leaves no folder behind.
    with a.open_engine(args) as executor, locked_folder(out):
        for name in REPORT_FILES:  # an interrupted fit leaves no result that looks whole
            (out / name).unlink(missing_ok=True)
        with progress or contextlib.nullcontext():
            result = fit(problem, executor, settings, out=out, resume=args.resume,
                         progress=progress)
        summary = write_fit(result, out)
    members = result.ensemble.evaluations if result.ensemble is not None else 0
    total = result.evaluations + result.analysis_evaluations + members
    print(f"fit of '{targets.name}' on {args.fit_on}: {problem.objective_name} "
          f"{result.objective:.4g}; {total} evaluations ({result.evaluations} in the search, "
          f"{result.analysis_evaluations} at the optimum, {members} in the ensemble), "
          f"{summary['wall_time_per_evaluation_s']:.2f} s each; wrote {out / 'fitted.yaml'} "
          f"and {out / 'report.md'}")
    return 0


