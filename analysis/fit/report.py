"""What ``hpm fit`` writes: the fitted scenario, the report and its figures.

- ``fitted.yaml``: the whole scenario of the fitted rig with its rig
  computer's derived constants, each fitted or derived value under a comment
  giving its provenance; ``hpm simulate --scenario fitted.yaml`` runs it
  (its ``simulation.duration_s`` is the fitted run length).
- ``report.md`` with ``bars.png`` (measured against model), ``parameters.png``
  (fitted values within their bounds), ``singular_values.png`` and
  ``profile.png`` (identifiability).
- ``fit.json``: the same numbers for programs.
- ``evaluations.parquet``: every evaluation (:mod:`hpm.analysis.fit.store`);
  the tables of ``report.md`` and ``fit.json`` are computed from it alone
  (:func:`hpm.analysis.fit.tables.store_tables`).
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np

from ..output.files import atomic_write_json, atomic_write_text, json_ready
from ..output.plots import pyplot, save_figure
from .identifiability import DETERMINED_SD
from .reading import TARGETS_DIR
from .search import EVALUATIONS, FitResult
from .tables import store_tables

__all__ = ["fitted_yaml", "fit_summary", "write_fit", "FIT_FILES", "REPORT_FILES"]

REPORT_FILES = ("fitted.yaml", "report.md", "fit.json", "bars.png", "parameters.png",
                "singular_values.png", "profile.png", "log_residuals.png")
# Everything a fit folder may hold: the outputs and the search's own files.
FIT_FILES = REPORT_FILES + ("checkpoint.pkl", EVALUATIONS)


def _shown(source: str) -> str:
    """A shipped file as its path in the project (``targets/...``), others as given."""
    try:
        return Path(source).resolve().relative_to(TARGETS_DIR.parent).as_posix()
    except ValueError:
        return source


def _g(x, digits: int = 4) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        f"{x:.{digits}g}"


def _provenance(result: FitResult) -> dict:
    """Dotted key (list items by their list's key) -> comment lines."""
    problem = result.problem
    c = problem.candidates
    values = problem.values(result.best_unit)
    notes: dict[str, list[str]] = {}
    for p in problem.parameters:
        base = p.key.split("[")[0]
        index = f"[{p.key.split('[')[1]}" if "[" in p.key else ""
        start = f", start {p.start:.6g}" if p.start != values[p.key] else ", at its start"
        notes.setdefault(base, []).append(
            f"fitted{index}: {values[p.key]:.6g} in [{p.low:g}, {p.high:g}] ({p.scale}{start}) "
            f"on {problem.fit_on}")
    from hpm.plant.scenario import apply_overrides, scenario_from_document

    from .candidates import support_force

    rig_support = support_force(scenario_from_document(
        apply_overrides(c.document, values.items(), c.source), c.source, c.scenario_name))
    notes["controller.k1_V_per_mm_s"] = [
        f"derived: eq. 30 calibration run on this rig ({len(_runs())} constant-command runs of "
        f"{c.calibration_duration_s:g} s, slope from {c.calibration_window_start_s:g} s)"]
    notes["controller.k2_V_per_N"] = list(notes["controller.k1_V_per_mm_s"])
    notes["controller.counterbalance_error_N"] = [
        f"derived: the authors' support model, {c.controller_counterbalance_N:g} N (about 100 N "
        f"per cylinder), less this rig's {rig_support:.6g} N"]
    notes["controller.mass_estimate_factor"] = ["derived: Table 1's CAD masses, the rig's own"]
    return notes


def _runs():
    from hpm.plant.parameters import Scenario

    from ..run.calibration import calibration_runs

    return calibration_runs(Scenario())


def fitted_yaml(result: FitResult) -> str:
    """The fitted scenario as YAML, comments above each fitted or derived key.

    Raises ``ValueError`` when the optimum has no calibration (every
    candidate failed)."""
    from pydrake.common.yaml import yaml_dump_typed

    from hpm.plant.scenario import scenario_from_document

    if result.rig_document is None:
        raise ValueError("the optimum has no calibrated constants: no candidate could be run")
    problem = result.problem
    c = problem.candidates
    name = f"{c.scenario_name}_fitted"
    scenario = scenario_from_document(result.rig_document, c.source, c.scenario_name)
    text = yaml_dump_typed(dc.replace(scenario, name=name))
    notes = _provenance(result)
    for key in c.fixed:
        notes.setdefault(key, []).append(f"set by {Path(c.source).name}")
    lines = [
        f"# The rig fitted by `hpm fit` to {Path(problem.targets.source).name} "
        f"('{problem.targets.name}') on {problem.fit_on}:",
        f"# {len(problem.fitted_scalars)} values, {len(problem.fitted_relations)} relations "
        f"and {len(problem.fitted_logs)} logs fitted, {problem.objective_name} "
        f"{result.objective:.4g}, {result.evaluations} evaluations (seed {result.settings.seed}).",
        f"# Candidates: {Path(c.source).name} on the '{c.scenario_name}' scenario. "
        "`hpm simulate --scenario` this file runs the fitted rig;",
        "# its simulation.duration_s is the run length the fit used"
        + (" (a log's run is as long as the log)." if problem.targets.logs else "."),
    ]
    lines += _held_out_comment(result)
    stack: list[tuple[int, str]] = []
    for line in text.splitlines():
        stripped = line.lstrip(" ")
        indent = len(line) - len(stripped)
        key = stripped.split(":", 1)[0]
        while stack and stack[-1][0] >= indent:
            stack.pop()
        path = ".".join([k for _, k in stack] + [key])
        for note in notes.get(path, []):
            lines.append(" " * indent + "# " + note)
        lines.append(line)
        if stripped.endswith(":") or ": !" in stripped:
            stack.append((indent, key))
    return "\n".join(lines) + "\n"


def _held_out_comment(result: FitResult) -> list:
    """Header lines: each held-out value inside or outside the ensemble's
    90 % interval (with the measurement error), and the interval's width;
    without an ensemble, that this rig's values are one rig's."""
    problem, ens = result.problem, result.ensemble
    fitted = set(problem.fitted)
    held = [("value:" + t.label, t.label, t.value) for t in problem.targets.values
            if t not in fitted]
    held += [("ratio:" + r.label, r.label, r.value) for r in problem.ratios
             if not r.fitted(fitted)]
    if not held:
        return []
    if ens is None:
        return ["# Held-out values: no ensemble was drawn (--ensemble 0), so this rig's are "
                "one rig's, with no interval."]
    lines = [f"# Held out, against the 90 % interval of an ensemble of {ens.size} rigs "
             f"(effective size {ens.effective_size:.1f}, error {ens.error_sd:.3g} in log: "
             f"measurement {ens.measurement_sd:g}, misfit {ens.model_sd:.3g}):"]
    for column, label, measured in held:
        s = ens.summary.get(column)
        if s is None or not math.isfinite(s["predictive_low"]):
            lines.append(f"#   {label}: measured {measured:.4g}, no interval (runs failed)")
            continue
        low, high = s["predictive_low"], s["predictive_high"]
        where = "inside" if low <= measured <= high else "outside"
        lines.append(f"#   {label}: measured {measured:.4g} {where} {low:.4g} .. {high:.4g} "
                     f"({high / low:.2f}x wide)")
    return lines


def _start_and_fitted(result: FitResult, read) -> tuple:
    """``read(evaluation)`` at the start and at the optimum (nan where not evaluated)."""
    return tuple(read(ev) if ev is not None else math.nan for ev in (result.start, result.full))


def _target_rows(result: FitResult) -> list[dict]:
    problem = result.problem
    fitted = set(problem.fitted)
    rows = []
    for t in problem.targets.values:
        start, model = _start_and_fitted(result, lambda ev: ev.model_value(t))
        residual = math.log(model / t.value) if math.isfinite(model) and model > 0 else None
        rows.append({"label": t.label, "kind": t.kind, "controller": t.controller,
                     "trajectory": t.trajectory, "cylinder": t.cylinder, "unit": t.unit,
                     "measured": t.value, "start": float(start), "model": float(model),
                     "log_residual": residual,
                     "error": None if residual is None else model / t.value - 1.0,
                     "fitted": t in fitted})
    return rows


def _relation_rows(result: FitResult) -> list[dict]:
    problem = result.problem
    fitted = set(problem.fitted_relations)
    rows = []
    for r in problem.targets.relations:
        start, ratio = _start_and_fitted(result, lambda ev: ev.ratio(r))
        rows.append({"name": r.name, "statement": r.statement(), "source": r.source,
                     "start": float(start), "model": float(ratio),
                     "holds": bool(r.holds(ratio)), "held_at_start": bool(r.holds(start)),
                     "fitted": r in fitted})
    return rows


def fit_summary(result: FitResult, tables: dict | None = None) -> dict:
    """The fit as plain data, as ``fit.json`` holds it (None where a value
    could not be had); ``tables``: :func:`store_tables` of its store (else
    the targets and reach from the result alone)."""
    problem = result.problem
    values = problem.values(result.best_unit)
    parameters = []
    for p, u in zip(problem.parameters, result.best_unit):
        parameters.append({"key": p.key, "value": values[p.key], "start": p.start,
                           "low": p.low, "high": p.high, "scale": p.scale, "step": p.step,
                           "unit_position": float(p.to_unit(values[p.key])),
                           "at_bound": bool(p.to_unit(values[p.key]) < 1e-3
                                            or p.to_unit(values[p.key]) > 1 - 1e-3),
                           "reason": p.reason})
    rows = _target_rows(result) if tables is None else tables["targets_table"]
    held = [r for r in rows if not r["fitted"] and r["log_residual"] is not None]
    fitted = [r for r in rows if r["fitted"] and r["log_residual"] is not None]
    content = {
        "targets": _shown(problem.targets.source), "candidates": _shown(problem.candidates.source),
        "fit_on": problem.fit_on, "seed": result.settings.seed,
        "budget": result.settings.budget, "evaluations": result.evaluations,
        "analysis_evaluations": result.analysis_evaluations,
        "candidates_simulated": result.computed, "generations": result.generations,
        "restarts": result.restarts,
        "wall_time_s": result.wall_s,
        "wall_time_per_evaluation_s": result.wall_s / max(1, result.evaluations
                                                          + result.analysis_evaluations),
        "objective": result.objective,
        "rms_log_residual_fitted": _rms([r["log_residual"] for r in fitted]),
        "rms_log_residual_held_out": _rms([r["log_residual"] for r in held]),
        "parameters": parameters, "derived": result.derived,
        "targets_table": rows, "relations": _relation_rows(result),
        "failures_at_optimum": {str(k): v for k, v in (result.full.failures.items()
                                                        if result.full else [])},
        "history": [{"phase": h[0], "generation": h[1], "objective": h[3], "unit": h[2]}
                    for h in result.history],
    }
    if tables is not None:
        content.update({k: v for k, v in tables.items() if k != "targets_table"})
        ens = result.ensemble
        if ens is not None:
            content["ensemble"].update(
                evaluations=ens.evaluations, surrogate_rms=ens.surrogate.rms,
                surrogate_points=ens.surrogate.points, surrogate_quadratic=ens.surrogate.quadratic,
                chain_steps=result.settings.chain_steps, recheck=ens.recheck)
    elif result.reach is not None:
        content["reach"] = result.reach
    if problem.targets.logs:
        content["logs"] = log_rows(result)
    ident = result.identifiability
    if ident is not None:
        content["identifiability"] = _identifiability_content(result, ident)
        if result.profile:
            content["converged"] = min(result.profile["objective"]) >= result.objective
    return json_ready(content)


def _identifiability_content(result: FitResult, ident) -> dict:
    problem = result.problem
    many = problem.sample_residuals > 0
    return {
        # a log's samples: the residual blocks, and J^T J for the Jacobian
        "residuals": problem.residual_labels, "parameters": ident.names,
        "jacobian": None if many else ident.jacobian.tolist(),
        "gram": (ident.jacobian.T @ ident.jacobian).tolist() if many else None,
        "determined": ident.determined,
        "relative_sd": None if ident.relative_sd is None else ident.relative_sd.tolist(),
        "singular_values": ident.singular_values.tolist(),
        "directions": ident.directions.tolist(), "null": ident.null,
        "spread": ident.spread.tolist(), "worst": ident.names[ident.worst],
        "sensitivity": ident.sensitivity.tolist(),
        "determined_share": ident.determined_share.tolist(), "profile": result.profile}


def log_rows(result: FitResult) -> list[dict]:
    """Each measured log at the optimum: per leg the RMS of its reading
    residuals in noise sds (and of the commands'), the largest reading
    residual [mm], and how far the model's desired lengths are from the log's."""
    rows = []
    fitted = set(map(id, result.problem.fitted_logs))
    for log in result.problem.targets.logs:
        s = (result.full.series if result.full else {}).get(log.run)
        row = {"label": log.label, "file": _shown(log.file), "fitted": id(log) in fitted,
               "rows": len(log.t), "legs": log.legs, "stroke_sd_mm": log.stroke_sd_m * 1e3,
               "command_sd_V": log.command_sd_V, "rms_reading_sd": None,
               "max_reading_mm": None, "rms_command_sd": None, "ref_error_mm": None}
        if s is not None:
            z = log.reading_residuals(s["reading"])
            row.update(rms_reading_sd=np.sqrt(np.mean(z ** 2, axis=0)).tolist(),
                       max_reading_mm=(np.max(np.abs(z), axis=0) * log.stroke_sd_m * 1e3)
                       .tolist(), ref_error_mm=1e3 * float(s["ref_error_m"]))
            if log.command is not None:
                zc = log.command_residuals(s["command"])
                row["rms_command_sd"] = np.sqrt(np.mean(zc ** 2, axis=0)).tolist()
        rows.append(row)
    return rows


def _log_lines(summary: dict) -> list:
    rows = summary.get("logs")
    if not rows:
        return []
    lines = ["", "## Measured logs", "",
             "Each log's readings against the fitted model's on its trajectory and length: "
             "per leg the RMS residual in sds of the stated noise (1: the model is as close "
             "as the noise allows), the largest residual, and the largest difference "
             "between the model's desired lengths and the log's (not 0: the log is not of "
             "this trajectory on this rig's geometry).", "",
             "![reading residuals per leg](log_residuals.png)", "",
             "| log | | rows | noise [mm] | RMS residual / noise, per leg | largest [mm] | "
             "desired lengths off by [mm] |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        def legs(values, digits=3):
            return "-" if values is None else " / ".join(_g(v, digits) for v in values)

        lines.append(f"| {r['label']} (`{r['file']}`) | {'fitted' if r['fitted'] else 'held out'}"
                     f" | {r['rows']} | {_g(r['stroke_sd_mm'], 3)} | {legs(r['rms_reading_sd'])}"
                     f" | {legs(r['max_reading_mm'])} | {_g(r['ref_error_mm'], 3)} |")
    return lines


def _log_figure(plt, result: FitResult, path: Path) -> None:
    logs = [log for log in result.problem.targets.logs
            if result.full is not None and log.run in result.full.series]
    if not logs:
        return
    legs = max(log.legs for log in logs)
    fig, axes = plt.subplots(len(logs), 1, figsize=(8, 1.9 * len(logs) + 0.6), sharex=True,
                             squeeze=False)
    fitted = set(map(id, result.problem.fitted_logs))
    for ax, log in zip(axes[:, 0], logs):
        # measured - model [mm]
        off = -1e3 * log.stroke_sd_m * log.reading_residuals(result.full.series[log.run]["reading"])
        for i in range(log.legs):
            ax.plot(log.t[1:], off[:, i], lw=0.6, label=f"leg {i + 1}")
        band = 2e3 * log.stroke_sd_m
        ax.axhspan(-band, band, color="0.85", zorder=0, label="+-2 noise sd")
        ax.set_ylabel("measured -\nmodel [mm]", fontsize=8)
        ax.set_title(f"{log.label} ({'fitted' if id(log) in fitted else 'held out'})",
                     fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=min(legs + 1, 7), loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _rms(values):
    values = [v for v in values if v is not None]
    return float(np.sqrt(np.mean(np.square(values)))) if values else None


def _report(result: FitResult, summary: dict) -> str:
    problem = result.problem
    s = result.settings
    per_eval = summary["wall_time_per_evaluation_s"]
    lines = [
        f"# Fit: {problem.targets.name} on {problem.fit_on}", "",
        f"Targets `{_shown(problem.targets.source)}`, candidates "
        f"`{_shown(problem.candidates.source)}` "
        f"({len(problem.parameters)} parameters on the '{problem.candidates.scenario_name}' "
        f"scenario). {_residuals_said(problem)} CMA-ES (seed {s.seed}) then a "
        f"bounded least-squares polish: {result.evaluations} evaluations in "
        f"{result.generations} generation{'' if result.generations == 1 else 's'} "
        f"(budget {s.budget}), "
        f"{result.analysis_evaluations} more for the analysis at the optimum; "
        + (f"the analysis found a better rig than the search {result.restarts} "
           f"time{'s' if result.restarts > 1 else ''} and the polish restarted from it "
           "(counted in the evaluations); " if result.restarts else "") +
        f"{summary['wall_time_s']:.0f} s wall, {per_eval:.2f} s per evaluation. "
        f"{problem.objective_name[:1].upper()}{problem.objective_name[1:]} "
        f"{result.objective:.4g} (RMS of the values' log residuals: "
        f"{_g(summary['rms_log_residual_fitted'], 3)} fitted, "
        f"{_g(summary['rms_log_residual_held_out'], 3)} held out).", "",
        "Each candidate rig's controller keeps what the paper's authors had, derived: "
        "k1, k2 from the eq. 30 calibration on that rig, Table 1's masses, the support "
        f"model of {problem.candidates.controller_counterbalance_N:g} N.", "",
        "## Fitted parameters", "",
        "![fitted values within their bounds](parameters.png)", "",
        "| parameter | start | fitted | bounds | scale | position |", "|---|---|---|---|---|---|"]
    lines += _parameter_lines(result, summary)
    lines += _target_lines(summary)
    held = [r for r in summary["targets_table"] if not r["fitted"]]
    if held:
        lines += ["", "Held-out prediction error (values not fitted on): "
                  + ", ".join(f"{r['label']} {r['error']:+.0%}" if r["error"] is not None
                              else f"{r['label']} (failed)" for r in held) + "."]
    lines += _ratio_lines(summary)
    lines += _prediction_lines(summary)
    lines += _log_lines(summary)
    lines += _saturation_lines(summary)
    lines += _relation_lines(summary)
    if summary["failures_at_optimum"]:
        lines += ["", "Failed at the optimum: " + "; ".join(
            f"{k}: {v}" for k, v in summary["failures_at_optimum"].items())]
    if summary.get("reach"):
        lines += _reach_lines(result, summary)
    ident = result.identifiability
    if ident is not None:
        lines += _identifiability_lines(result, ident)
    lines += ["", "## Why these ranges", ""]
    for p in summary["parameters"]:
        lines.append(f"- `{p['key']}`: {p['reason']}")
    return "\n".join(lines) + "\n"


def _residuals_said(problem) -> str:
    said = (f"Residuals `log(model / measured)`; {len(problem.fitted_scalars)} values and "
            f"{len(problem.fitted_relations)} relations fitted.")
    if problem.fitted_logs:
        said += (f" And {problem.sample_residuals} samples of "
                 f"{len(problem.fitted_logs)} measured logs "
                 f"({', '.join(log.label for log in problem.fitted_logs)}): `(model - "
                 f"measured) / noise sd` of each reading (and command where its noise is "
                 f"given), times the measurement error's {problem.targets.log_sd:g}, so that "
                 "a sample off by its noise weighs as a value off by its error.")
    return said


def _target_lines(summary: dict) -> list:
    lines = []
    lines += ["", "## Targets", "", "![measured against model](bars.png)", "",
              "An IAE target integrates what its `integrates` says: `reading` (eq. 31 on the "
              "rig's own stroke readings, e_k = l_ref(t_k) - the reading taken at t_k, the "
              "default) or `true_stroke`; the model side computes the same. The last column "
              "but one is the optimum's IAE on the true stroke, a second metric the fit does "
              "not use.", "",
              "| target | integrates | measured | start | fitted model | error | log residual "
              "| | true stroke |", "|---|---|---|---|---|---|---|---|---|"]
    for r in summary["targets_table"]:
        error = "-" if r["error"] is None else f"{r['error']:+.1%}"
        lines.append(f"| {r['label']} [{r['unit']}] | {r.get('metric') or '-'} | "
                     f"{_g(r['measured'], 6)} | "
                     f"{_g(r['start'], 4)} | {_g(r['model'], 4)} | {error} | "
                     f"{_g(r['log_residual'], 3)} | {'fitted' if r['fitted'] else 'held out'} | "
                     f"{_g(r.get('model_true_stroke'), 4)} |")
    return lines


def _parameter_lines(result: FitResult, summary: dict) -> list:
    lines = []
    for p in summary["parameters"]:
        flag = " (at a bound)" if p["at_bound"] else ""
        lines.append(f"| `{p['key']}` | {_g(p['start'], 5)} | {_g(p['value'], 5)} | "
                     f"[{p['low']:g}, {p['high']:g}] | {p['scale']} | "
                     f"{p['unit_position']:.0%}{flag} |")
    if result.derived:
        d = result.derived
        lines += ["", "Derived for the fitted rig: k1 = "
                  + ", ".join(f"{v:.5f}" for v in d["controller.k1_V_per_mm_s"])
                  + " V/(mm/s), k2 = " + ", ".join(f"{v:.5f}" for v in d["controller.k2_V_per_N"])
                  + f" V/N, counterbalance error {d['controller.counterbalance_error_N']:+.1f} N."]
    return lines


def _ratio_lines(summary: dict) -> list:
    rows = summary.get("ratios_table")
    if not rows:
        return []
    lines = ["", "## Duration-free ratios", "",
             "IAE grows about in proportion to the run length, which the paper does not "
             "give; the ratio of one cylinder's IAE under two controllers, or on two "
             "trajectories, does not. Not in the objective (each is a difference of two log "
             "residuals that are); fitted when both its values are.", "",
             "| ratio | measured | fitted model | error | |", "|---|---|---|---|---|"]
    for r in rows:
        error = "-" if r["error"] is None else f"{r['error']:+.1%}"
        lines.append(f"| {r['label']} | {_g(r['measured'], 4)} | {_g(r['model'], 4)} | "
                     f"{error} | {'fitted' if r['fitted'] else 'held out'} |")
    return lines


def _prediction_lines(summary: dict) -> list:
    ens, rows = summary.get("ensemble"), summary.get("predictions_table")
    if not ens or not rows:
        return []
    held = [r for r in rows if not r["fitted"]]
    inside = sum(1 for r in held if r["inside"])
    recheck = ens.get("recheck") or {}
    worst = recheck.get("max_relative_difference")
    lines = ["", "## Predictions with intervals (the ensemble)", "",
             f"{ens['size']} rigs drawn by MCMC (emcee, {ens.get('chain_steps', '-')} steps) "
             "on a surrogate of the fitted log residuals (quadratic in the unit coordinates, "
             f"fitted to {ens.get('surrogate_points', '-')} evaluations, RMS error "
             f"{_g(ens.get('surrogate_rms'), 3)}), each run on every target run and "
             "importance-weighted by its real residuals; error in log N(0, sd^2), sd "
             f"{ens['error_sd']:.3g}: the measurement's {ens['measurement_sd']:g} and the "
             f"model's misfit (the optimum's RMS log residual) {ens['model_sd']:.3g} "
             "together; uniform prior over the bounds, seed "
             f"{ens['seed']}. Effective sample size {ens['effective_size']:.1f} of "
             f"{ens['size']}; {ens.get('evaluations', '-')} evaluations beyond the fit"
             + (f"; {len(recheck.get('members', []))} members run again from nothing differ "
                f"from their stored values by at most {worst:.1e} (relative)"
                if worst is not None else "") + ".", "",
             "Each value: the member nearest the weighted median, the rigs' 90 % interval, "
             "and the 90 % interval with the measurement error added (a ratio's: both its "
             "values'), which a measured value is judged against (inside or outside, and the interval's width high / low).",
             "", "| value | measured | median member | rigs' 90 % | with measurement error "
             "| measured | width | |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        where = "-" if r["inside"] is None else ("inside" if r["inside"] else "**outside**")
        lines.append(f"| {r['label']} | {_g(r['measured'], 4)} | {_g(r['value'], 4)} | "
                     f"{_g(r['low'], 4)} .. {_g(r['high'], 4)} | "
                     f"{_g(r['predictive_low'], 4)} .. {_g(r['predictive_high'], 4)} | "
                     f"{where} | {_g(r['width'], 3)}x | "
                     f"{'fitted' if r['fitted'] else 'held out'} |")
    if held:
        lines += ["", f"Held out: {inside} of {len(held)} measured values inside their "
                  "interval."]
    lines += ["", "The parameters over the ensemble (the run length, shared by every target "
              "run, is a nuisance parameter: its spread is in every interval above):", "",
              "| parameter | bounds | median member | 90 % of the rigs |", "|---|---|---|---|"]
    for p in summary.get("ensemble_parameters", []):
        lines.append(f"| `{p['key']}` | [{p['low_bound']:g}, {p['high_bound']:g}] | "
                     f"{_g(p['value'], 5)} | {_g(p['low'], 5)} .. {_g(p['high'], 5)} |")
    if ens["effective_size"] < 10:
        lines += ["", f"The effective sample size is {ens['effective_size']:.1f}: the "
                  "surrogate's posterior is far from the real one, and these intervals rest on "
                  "a few rigs; they are narrower than the real posterior's would be."]
    return lines


def _saturation_lines(summary: dict) -> list:
    rows = summary.get("saturation_table")
    if not rows:
        return []
    lines = ["", "## Valve saturation and end stops", "",
             "Per target run and cylinder: the share of samples whose valve command lay "
             "beyond the valve's range, and whether the cylinder touched an end stop, at the "
             "optimum; over the ensemble the weighted mean share and the weight of the "
             "members that touched.", "",
             "| run | cylinder | saturated (optimum) | end stop (optimum) | saturated "
             "(ensemble) | end stop (ensemble) |", "|---|---|---|---|---|---|"]

    def share(x):
        return "-" if x is None else f"{x:.1%}"

    for r in rows:
        stop = "-" if r["end_stop_contact"] is None else ("yes" if r["end_stop_contact"]
                                                          else "no")
        lines.append(f"| {r['controller']} on {r['trajectory']} | {r['cylinder']} | "
                     f"{share(r['saturated_share'])} | {stop} | "
                     f"{share(r['ensemble_saturated_share'])} | "
                     f"{share(r['ensemble_end_stop_weight'])} |")
    return lines


def _relation_lines(summary: dict) -> list:
    if not summary["relations"]:
        return []
    lines = ["", "## Relations", "", "| relation | statement | start | fitted model | holds | |",
             "|---|---|---|---|---|---|"]
    for r in summary["relations"]:
        lines.append(f"| {r['name']} | {r['statement']} | {_g(r['start'], 3)} | "
                     f"{_g(r['model'], 3)} | {'yes' if r['holds'] else 'no'} | "
                     f"{'fitted' if r['fitted'] else 'held out'} |")
    return lines


def _reach_lines(result: FitResult, summary: dict) -> list:
    reach = summary["reach"]
    band = reach[0]["band"]
    errors = {r["label"]: r["error"] for r in summary["targets_table"]}
    lines = ["", "## What the search reached", "",
             f"Each fitted value over the {len(result.history)} candidates the search "
             f"evaluated: the range of its error, how many candidates gave it within "
             f"±{band:.0%}, and the least objective among those, with how many of the other "
             f"fitted values were within ±{band:.0%} there (the optimum's objective is "
             f"{result.objective:.4g}). A value the optimum misses that the search reached only "
             "at a far worse objective is one these candidates cannot give together with "
             "the others.", "",
             "| value | error at the optimum | searched range | within | least objective "
             "there | others within there |", "|---|---|---|---|---|---|"]
    for r in reach:
        error = errors.get(r["label"])
        shown = "-" if error is None else f"{error:+.0%}"
        spread = ("-" if r["min_error"] is None
                  else f"{r['min_error']:+.0%} .. {r['max_error']:+.0%}")
        least = "-" if r["best_objective_within"] is None else _g(r["best_objective_within"], 4)
        others = "-" if r["others_within_there"] is None else str(r["others_within_there"])
        lines.append(f"| {r['label']} | {shown} | {spread} | {r['within']} of "
                     f"{r['searched']} | {least} | {others} |")
    return lines


def _identifiability_lines(result: FitResult, ident) -> list:
    s = result.settings
    sv = ident.singular_values
    m, n = ident.jacobian.shape
    shown = min(m, n)
    lines = ["", "## Identifiability", "",
             f"Jacobian of the {m} fitted residuals against the {n} parameters' unit "
             "coordinates (0 at the lower bound, 1 at the upper; in log where the scale is "
             f"log), central differences of {s.jacobian_step:g} at the optimum. A direction "
             "whose singular value is below 1 % of the largest moves the residuals by less "
             "than 1 % of what the best-determined one does: the data cannot tell it from no "
             f"change. {ident.rank} of {n} directions are determined"
             + (f"; with {m} residuals at most {m} can be, whatever the data." if n > m else "."),
             "", "![singular values](singular_values.png)", "",
             "| k | singular value | / largest | direction (components >= 25 % of its largest) |",
             "|---|---|---|---|"]
    for k in range(shown):
        combo = ", ".join(f"{v:+.2f} `{name}`" for name, v in ident.combination(k))
        mark = " (cannot be told apart)" if k in ident.null else ""
        ratio = f"{sv[k] / sv[0]:.2e}" if sv[0] > 0 else "-"
        lines.append(f"| {k + 1} | {sv[k]:.3g} | {ratio}{mark} | {combo} |")
    lines += ["", "Per parameter: how far the residuals move over its whole range (the norm "
              "of its Jacobian column), and the share of its axis that lies in the determined "
              "directions (1: the data fix it, alone or in a combination; 0: nothing measured "
              "moves with it).", "", "| parameter | residual change over its range | "
              "determined share |", "|---|---|---|"]
    for name, change, share in zip(ident.names, ident.sensitivity, ident.determined_share):
        lines.append(f"| `{name}` | {change:.3g} | {share:.2f} |")
    named = [name for name in ident.names if name not in ident.determined]
    if ident.relative_sd is not None:
        lines += ["", f"Determined (the linearised posterior sd, with the error model of the "
                  f"ensemble and the bounds as a uniform prior, at most {DETERMINED_SD:.0%} of "
                  "the value): " + (", ".join(
                      f"`{n}` ({sd:.2%})" for n, sd in zip(ident.names, ident.relative_sd)
                      if n in ident.determined) or "none") + "; not determined: "
                  + (", ".join(f"`{n}` ({sd:.2g})" for n, sd in zip(
                      ident.names, ident.relative_sd) if n in named) or "none") + "."]
    blind = [name for name, share in zip(ident.names, ident.determined_share) if share < 0.1]
    if blind:
        lines += ["", "Not determined by these targets at all: "
                  + ", ".join(f"`{name}`" for name in blind) + "."]
    if result.profile:
        pr = result.profile
        lines += ["", f"Worst determined: `{pr['parameter']}` (by the linearised model a "
                  f"change of {0.01 * ident.spread[ident.worst]:.2%} of its range moves the "
                  "log residuals by 0.01, the most of any parameter). Its profile: the "
                  "objective with it held on a grid across its bounds and the other "
                  "parameters re-fitted by the linearised model.", "",
                  "![profile of the worst-determined parameter](profile.png)", "",
                  "| value | objective | linear prediction |", "|---|---|---|"]
        for v, f, g in zip(pr["values"], pr["objective"], pr["predicted"]):
            lines.append(f"| {v:.5g} | {f:.4g} | {g:.4g} |")
        best = min(pr["objective"])
        if best < result.objective:
            lines += ["", f"The profile's points reach {best:.4g}, below the search's "
                      f"{result.objective:.4g}: the search had not converged. A larger "
                      "`--budget` with `--resume` continues it."]
    return lines


def _figures(result: FitResult, summary: dict, out: Path) -> None:
    plt = pyplot()
    _bars(plt, result, summary, out / "bars.png")
    _parameter_positions(plt, result, summary, out / "parameters.png")
    _log_figure(plt, result, out / "log_residuals.png")
    if result.identifiability is not None:
        _identifiability_figures(plt, result, out)


def _bars(plt, result: FitResult, summary: dict, path: Path) -> None:
    rows = summary["targets_table"]
    groups = {}
    for r in rows:
        groups.setdefault(r["kind"] if r["kind"] != "iae" else "iae", []).append(r)
    panels = [("iae", "IAE [mm s]", True), ("k1", "k1 [V/(mm/s)]", False),
              ("k2", "k2 [V/N]", False)]
    panels = [p for p in panels if p[0] in groups]
    widths = [max(3, len(groups[k])) for k, _, _ in panels]
    fig, axes = plt.subplots(1, len(panels), figsize=(2.2 + 0.55 * sum(widths), 4.2),
                             gridspec_kw={"width_ratios": widths}, squeeze=False)
    for ax, (kind, label, log) in zip(axes[0], panels):
        items = groups[kind]
        x = np.arange(len(items))
        ax.bar(x - 0.27, [r["measured"] for r in items], 0.27, label="measured", color="0.35")
        ax.bar(x, [r["start"] or 0 for r in items], 0.27, label="model, start", color="0.75")
        ax.bar(x + 0.27, [r["model"] or 0 for r in items], 0.27, label="model, fitted",
               color=["tab:blue" if r["fitted"] else "tab:orange" for r in items])
        ax.set_xticks(x, [r["label"] for r in items], rotation=60, fontsize=8)
        ax.set_ylabel(label)
        if log:
            ax.set_yscale("log")
        ax.grid(alpha=0.3, axis="y")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, [*labels[:2], "model, fitted (blue: fitted on, orange: held out)"],
               loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(f"{result.problem.targets.name}: measured and model")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _parameter_positions(plt, result: FitResult, summary: dict, path: Path) -> None:
    params = summary["parameters"]
    fig, ax = plt.subplots(figsize=(7.5, 0.38 * len(params) + 1.2))
    y = np.arange(len(params))[::-1]
    ax.barh(y, [1.0] * len(params), color="0.92", edgecolor="0.6")
    ax.scatter([result.problem.parameters[i].to_unit(p["start"]) for i, p in enumerate(params)],
               y, marker="|", s=200, color="0.4", label="start")
    ax.scatter([p["unit_position"] for p in params], y, color="tab:blue", zorder=3,
               label="fitted")
    ax.set_yticks(y, [f"{p['key']} = {p['value']:.4g}" for p in params], fontsize=8)
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("position within bounds (log scale where the candidate is)")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _identifiability_figures(plt, result: FitResult, out: Path) -> None:
    ident = result.identifiability
    fig, ax = plt.subplots(figsize=(6, 3.6))
    sv = np.maximum(ident.singular_values, 1e-12)
    ax.semilogy(np.arange(1, len(sv) + 1), sv, "o-")
    ax.axhline(sv[0] * 1e-2, color="tab:red", ls="--", lw=1, label="1 % of the largest")
    ax.set_xlabel("k")
    ax.set_ylabel("singular value of the log-residual Jacobian")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, out / "singular_values.png", dpi=110)
    plt.close(fig)

    pr = result.profile
    if pr:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        ax.plot(pr["values"], pr["objective"], "o-", label="model")
        ax.plot(pr["values"], pr["predicted"], "--", color="0.5", label="linearised")
        best = result.problem.values(result.best_unit)[pr["parameter"]]
        ax.axvline(best, color="tab:blue", lw=1, label="fitted")
        ax.axhline(result.objective, color="tab:red", ls=":", lw=1,
                   label="the search's optimum")
        ax.set_xlabel(pr["parameter"])
        ax.set_ylabel("sum of squared log residuals")
        if result.problem.parameters[ident.worst].scale == "log":
            ax.set_xscale("log")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        save_figure(fig, out / "profile.png", dpi=110)
        plt.close(fig)


def write_fit(result: FitResult, out) -> dict:
    """Write ``fit.json``, the figures, ``report.md`` and ``fitted.yaml``
    (last) into ``out``; returns the summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    store = result.store
    if store is not None:
        if store.path is None or store.path.resolve() != (out / EVALUATIONS).resolve():
            store.path = out / EVALUATIONS
            store.flush(force=True)
        summary = fit_summary(result, store_tables(store.path))
    else:
        summary = fit_summary(result)
    text = fitted_yaml(result)
    atomic_write_json(out / "fit.json", summary)
    _figures(result, summary, out)
    atomic_write_text(out / "report.md", _report(result, summary))
    atomic_write_text(out / "fitted.yaml", text)
    return summary
