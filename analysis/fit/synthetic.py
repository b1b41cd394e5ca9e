"""Logs of a synthetic rig: a candidates file's rig with chosen values,
run as the rig computer would run it, its stroke readings noisy, written as
the logs and targets file a real rig's would be. What a fit on them
recovers, against the values that made them, says what such logs can
identify before a rig is instrumented."""

from __future__ import annotations

from pathlib import Path

import yaml

from hpm.plant.scenario import apply_overrides, scenario_from_document

from ..errors import FitError
from .candidates import Candidates
from .targets import Targets

__all__ = ["write_synthetic_logs"]

# The columns a synthetic log keeps: what a rig's computer records.
_KEPT = ("l{i}_ref_m", "l{i}_meas_m", "u{i}_cmd_V")


def write_synthetic_logs(candidates: Candidates, truth: dict, runs, duration_s: float,
                         noise_mm: float, out, *, executor, seed: int = 0,
                         name: str = "synthetic_logs", ensemble: int = 0,
                         command_noise_V: float | None = None, truth_set=(),
                         targets_file: str = "targets.yaml", description: str = "") -> Path:
    """Run the rig ``truth`` (candidate key -> value) with the rig
    computer's derived constants (its own eq. 30 calibration) for each
    ``(controller, trajectory)`` of ``runs`` (1, 2, a waypoint file, a
    motion), ``duration_s`` long, with
    stroke sensor noise of sd ``noise_mm`` in the loop (the controller sees
    it; each run its own seed from ``seed``); write each log as
    ``out/logs/CONTROLLER_TRAJECTORY.csv`` (a rig's columns and header) and
    ``out/targets_file`` naming them. ``truth_set`` (KEY, VALUE) pairs
    change the candidates' scenario for the synthetic rig alone (another
    plant model: the logs then differ from the fitted model by more than
    its parameters). Returns the targets file."""
    import dataclasses as dc

    from hpm.systems.motions import resolve_path

    from ..output.files import atomic_write_text
    from ..run.folder import write_log_csv
    from ..run.simulation import simulate
    from .evaluation import Evaluator
    from .problem import FitProblem
    from .reading import short_name

    out = Path(out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    if truth_set:
        candidates = dc.replace(candidates, document=apply_overrides(
            candidates.document, list(dict(truth_set).items()), "truth_set"))
    # the truth's calibration alone: no target is read
    evaluator = Evaluator(FitProblem(Targets("truth", "", "", (), (), {}), candidates, "all"),
                          executor)
    evaluator([truth], runs=[])
    cal = evaluator.cache.calibrations
    if not cal or any(v["status"] != "ok" for v in cal.values()):
        raise FitError(f"the synthetic rig's calibration failed: "
                       f"{[v['message'] for v in cal.values()]}")
    document, _ = evaluator.rig_scenario(truth)
    entries = []
    for k, (controller, trajectory) in enumerate(runs):
        noisy = apply_overrides(document, [("rig.sensors.noise_std_m", noise_mm * 1e-3),
                                           ("rig.sensors.seed", seed + k)], "synthetic rig")
        scenario = scenario_from_document(noisy, "synthetic rig", candidates.scenario_name)
        log = simulate(controller, resolve_path(trajectory, scenario), scenario,
                       duration_s + 0.5 * scenario.rig.sensors.sample_period_s)
        legs = log.legs
        keep = ["t_s"] + [t.format(i=i) for t in _KEPT for i in range(1, legs + 1)]
        log.data = log.data[:, [log.names.index(c) for c in keep]]
        log.names = tuple(keep)
        named = str(trajectory)
        if named.endswith((".yaml", ".yml")):  # a file: named from the log's folder on
            named = str(Path(named).resolve())
        file = out / "logs" / f"{short_name(log.controller)}_{Path(named).stem}.csv"
        write_log_csv(log, file, {"rig": candidates.scenario_name,
                                  "controller": short_name(log.controller),
                                  "trajectory": named,
                                  "source": f"synthetic rig, sensor noise {noise_mm:g} mm, "
                                            f"seed {seed + k}"})
        entries.append({"file": f"logs/{file.name}"})
    noise = {"stroke_mm": float(noise_mm), "source": "the synthetic rig's sensor noise"}
    if command_noise_V is not None:
        noise["command_V"] = float(command_noise_V)
    doc = {"name": name,
           "description": description or f"Logs of a synthetic '{candidates.scenario_name}' "
                          "rig with " + ", ".join(f"{k} = {v:g}" for k, v in truth.items()),
           "measurement_error": {"ensemble": int(ensemble)},
           "logs": {"noise": noise, "runs": entries}}
    return atomic_write_text(out / targets_file, yaml.safe_dump(doc, sort_keys=False,
                                                                width=88))
