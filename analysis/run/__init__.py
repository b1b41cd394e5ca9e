"""One run: simulate a controller on a path, its log and metrics, the run
folder (written whole, read back with its own limits), comparisons, the
3-D animation, the valve calibration, and what a motion asks of the rig
against its limits (its feasibility, without simulating)."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".simulation": ["simulate", "run_log", "check_trajectory", "RunGuard"],
    ".log": ["RunLog", "LOG_COLUMNS"],
    ".metrics": ["run_metrics", "tracking_errors", "iae_mm_s", "contour_iae_mm_s",
                 "max_abs_error_mm", "rms_command_V", "saturated_share", "end_stop_contact"],
    ".feasibility": ["required_motion", "first_binding", "binding_line", "run_duration",
                     "Requirement", "trajectory_warnings", "run_warnings",
                     "desired_command_share"],
    ".feasibility_report": ["write_feasibility", "feasibility_figure", "FEASIBILITY_FILES"],
    ".folder": ["write_run", "read_run", "run_is_whole", "RUN_FILES"],
    ".figures": ["plot_tracking", "plot_strokes", "plot_task_space", "plot_contour"],
    ".compare": ["compare_runs"],
    ".animation": ["animate"],
    ".calibration": ["run_calibration", "CalibrationResult"],
    ".diagram": ["render_diagram", "diagram_graphviz"],
})
