"""The hexapod study of docs/hexapod.md, regenerated from its runs.

Every number of docs/hexapod.md comes from here, through the functions the
``hpm`` commands call (``simulate()`` for ``hpm simulate``, the feasibility
analysis of ``hpm feasibility``, the sweep engine of ``hpm sweep``):

- the four controllers on the reference hexapod's three motions (10 s each):
  each leg's IAE (eq. 31 on the true stroke) and the platform's errors in its
  own coordinates (mm, mrad); the same with a heavy payload on the platform;
- what each motion asks of the legs against their limits, both payloads;
- a Monte Carlo sweep of the hexapod's uncertainty set
  (``sweeps/hexapod_monte_carlo.yaml``: platform mass +-20 %, its centre of
  mass +-5 cm, leg friction, the valves' calibration).

Writes ``docs/hexapod/study.json``, the figures beside it and
``docs/hexapod.md`` (rendered from the JSON by :func:`render`, so the page
says what the runs gave).

Run: ``python -m hpm.analysis.cli.launch docs/hexapod_study.py`` (about 17
minutes on this 2-core machine beside other work, 13 of them the sweep;
``--samples`` sets the sweep's size, ``--render-only`` draws the figures and
the page again from the JSON).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "hexapod"
PAGE = ROOT / "docs" / "hexapod.md"
MOTIONS = ("heave", "roll_yaw", "sway")
CONTROLLERS = ("velocity", "velocity_force", "ccpm", "ccpm_force")
LETTERS = dict(zip(CONTROLLERS, "abcd"))
DURATION_S = 10.0
SWEEP = "hexapod_monte_carlo"
# Enough samples for the 5 and 95 % points to be more than the extremes; on
# the reduced plant 480 runs take a few minutes on 2 cores.
SAMPLES = 40
# A second platform load as heavy as the platform itself: a 250 kg block
# 0.8 x 0.8 x 0.3 m (steel plate and fixtures of a heavy specimen), its centre
# of mass 0.25 m above the joint plane.
HEAVY = {"rig.payload.mass_kg": 250.0, "rig.payload.size_m": [0.8, 0.8, 0.3],
         "rig.payload.com_height_m": 0.25}
# The heavy payload with the controller's model of every mass 20 % light:
# what computed force gives when it does not know the load it carries.
LIGHT_MODEL = {"controller.mass_estimate_factor": 0.8}
FORCE_CONTROLLERS = ("velocity_force", "ccpm_force")
# A run starts at rest where a motion starts moving (sway at 0.2 m/s): the
# largest error is then the start's; past this the loop has settled.
SETTLED_S = 1.0
# The paper's default rig: (a)'s summed IAE over (b)'s on trajectories 1 and
# 2, from README's table of `hpm reproduce` (273.1 / 0.87, 291.9 / 25.0 mm s).
PAPER_RATIO = {"1": 273.1 / 0.87, "2": 291.9 / 25.0}


def _scenarios():
    from hpm.plant.scenario import load_scenario, with_changes

    base = load_scenario("hexapod")
    heavy = with_changes(base, HEAVY, "the heavy payload")
    return {"nominal": base, "heavy": heavy,
            "heavy_light_model": with_changes(heavy, LIGHT_MODEL, "the light model")}


def _task_errors(log) -> dict:
    """The platform's tracking error in each of its coordinates
    (:func:`~hpm.analysis.run.metrics.pose_errors`): largest magnitude,
    largest after the start's transient (:data:`SETTLED_S`) and eq. 31's
    integral (:func:`~hpm.analysis.run.metrics.pose_iae`), in mm and mrad (s)."""
    from hpm.analysis.run.metrics import pose_errors, pose_iae

    error = np.abs(pose_errors(log)) * 1e3
    integral = pose_iae(log) * 1e3
    names = [c.removesuffix("_m").removesuffix("_rad") for c in log.pose_columns]
    units = ["mm" if c.endswith("_m") else "mrad" for c in log.pose_columns]
    settled = log.t >= SETTLED_S
    return {name: {"unit": unit, "max": float(error[:, i].max()),
                   "max_after_1s": float(error[settled, i].max()),
                   "integral": float(integral[i])}
            for i, (name, unit) in enumerate(zip(names, units))}


def loop_runs(scenarios) -> dict:
    """Each controller on each motion for both payloads."""
    from hpm.analysis.run.metrics import run_metrics
    from hpm.analysis.run.simulation import simulate
    from hpm.systems.motions import resolve_path

    runs = {}
    for load, scenario in scenarios.items():
        controllers = FORCE_CONTROLLERS if load == "heavy_light_model" else CONTROLLERS
        for motion in MOTIONS:
            trajectory = resolve_path(motion, scenario)
            for controller in controllers:
                start = time.perf_counter()
                log = simulate(controller, trajectory, scenario, DURATION_S)
                m = run_metrics(log)
                runs[f"{load}/{motion}/{controller}"] = {
                    "iae_mm_s": list(map(float, m["iae_mm_s"])),
                    "iae_sum_mm_s": float(np.sum(m["iae_mm_s"])),
                    "max_abs_error_mm": list(map(float, m["max_abs_error_mm"])),
                    "contour_iae_mm_s": float(m["contour_iae_mm_s"]),
                    "max_abs_command_V": list(map(float, m["max_abs_command_V"])),
                    "saturated_share": list(map(float, m["saturated_share"])),
                    "end_stop_contact": list(map(bool, m["end_stop_contact"])),
                    "task_errors": _task_errors(log),
                    "seconds": time.perf_counter() - start,
                }
                print(f"{load:8s} {motion:9s} {controller:15s} "
                      f"IAE sum {runs[f'{load}/{motion}/{controller}']['iae_sum_mm_s']:.3f} mm s",
                      file=sys.stderr)
    return runs


def feasibility(scenarios) -> dict:
    """Each motion's peaks against the legs' limits (``hpm feasibility``)."""
    from hpm.analysis.run.feasibility import first_binding, required_motion
    from hpm.analysis.run.feasibility_report import feasibility_summary
    from hpm.systems.motions import resolve_path

    out = {}
    for load in ("nominal", "heavy"):
        scenario = scenarios[load]
        for motion in MOTIONS:
            req = required_motion(resolve_path(motion, scenario), scenario, DURATION_S)
            summary = feasibility_summary(req, first_binding(req))
            legs = summary["legs"]
            shares = {key: max(leg[key]["share"] for leg in legs)
                      for key in ("force_N", "flow_m3_s", "pressure_Pa", "command_V")}
            stroke = min(min(leg["length_m"]["min"] - leg["length_m"]["stroke"][0],
                             leg["length_m"]["stroke"][1] - leg["length_m"]["max"])
                         for leg in legs)
            out[f"{load}/{motion}"] = {
                "largest_share": shares, "stroke_margin_m": float(stroke),
                "peak_force_N": max(abs(leg["force_N"]["peak"]) for leg in legs),
                "peak_rate_m_s": max(abs(leg["rate_m_s"]["peak"]) for leg in legs),
                "binding": summary["first_binding"]}
    return out


def monte_carlo(samples: int, out: Path) -> dict:
    """The uncertainty sweep, on the reduced plant (within 4.3e-6 of the
    MultibodyPlant's IAE on these motions, README): each controller's summed
    IAE over its samples per motion."""
    from hpm.analysis.sweep.engine import sweep
    from hpm.analysis.sweep.results import read_results
    from hpm.analysis.sweep.spec import load_sweep

    overrides = [("simulation.plant", _reduced_tag())]
    spec = dc.replace(load_sweep(SWEEP, overrides), samples=samples)
    start = time.perf_counter()
    sweep(spec, out=out / "sweep", progress=True, summary=False)
    return summarise_sweep(read_results(out / "sweep"), spec.samples,
                           time.perf_counter() - start)


def summarise_sweep(frame, samples: int, seconds: float, legs: int = 6) -> dict:
    """Each controller's summed IAE per motion over the sweep's samples:
    median, 5 and 95 % points, and the largest saturated share."""
    result = {"samples": samples, "runs": len(frame), "seconds": seconds,
              "failed": int((frame["status"] != "ok").sum()), "by_run": {}}
    frame = frame[frame["status"] == "ok"].copy()
    frame["iae_sum"] = sum(frame[f"iae_mm_s_{i}"] for i in range(1, legs + 1))
    saturated = [f"saturated_share_{i}" for i in range(1, legs + 1)]
    for (motion, controller), group in frame.groupby(["trajectory", "controller"]):
        values = group["iae_sum"].to_numpy()
        result["by_run"][f"{motion}/{controller}"] = {
            "n": int(len(values)), "median": float(np.median(values)),
            "p05": float(np.percentile(values, 5)), "p95": float(np.percentile(values, 95)),
            "max_saturated_share": float(group[saturated].to_numpy().max())}
    return result


def _reduced_tag():
    from hpm.plant.files import Tagged

    return Tagged("ReducedPlant", {})


def figures(study: dict, out: Path) -> None:
    from hpm.analysis.output.plots import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    width = 0.2
    for ax, motion in zip(axes, MOTIONS):
        for j, controller in enumerate(CONTROLLERS):
            iae = study["runs"][f"nominal/{motion}/{controller}"]["iae_mm_s"]
            ax.bar(np.arange(1, 7) + (j - 1.5) * width, iae, width,
                   label=f"({LETTERS[controller]}) {controller}")
        ax.set_title(motion)
        ax.set_xlabel("leg")
        ax.set_yscale("log")
        ax.grid(True, axis="y", which="both", alpha=0.3)
    axes[0].set_ylabel("IAE [mm s]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8)
    fig.suptitle("Each leg's IAE, reference hexapod, 10 s")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    save_figure(fig, out / "iae_per_leg.png", dpi=100)
    plt.close(fig)

    mc = study["monte_carlo"]["by_run"]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    labels, positions = [], []
    for k, motion in enumerate(MOTIONS):
        for j, controller in enumerate(CONTROLLERS):
            entry = mc.get(f"{motion}/{controller}")
            if entry is None:
                continue
            x = k * 5 + j
            ax.errorbar([x], [entry["median"]],
                        yerr=[[entry["median"] - entry["p05"]], [entry["p95"] - entry["median"]]],
                        fmt="o", color=f"C{j}", capsize=3)
            labels.append(f"{motion}\n({LETTERS[controller]})")
            positions.append(x)
    ax.set_xticks(positions, labels, fontsize=7)
    ax.set_yscale("log")
    ax.set_ylabel("summed IAE [mm s]")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.set_title(f"Monte Carlo, {study['monte_carlo']['samples']} samples: median and 5-95 %")
    fig.tight_layout()
    save_figure(fig, out / "monte_carlo.png", dpi=100)
    plt.close(fig)


def _span(values, fmt=".1f") -> str:
    """``a-b``, or ``a`` where the two agree at the shown precision."""
    low, high = format(min(values), fmt), format(max(values), fmt)
    return low if low == high else f"{low}-{high}"


def _against_paper(ratios) -> str:
    """Where the hexapod's gains lie against the paper's two."""
    one, two = PAPER_RATIO["1"], PAPER_RATIO["2"]
    where = ("below both of the paper's" if max(ratios) < two else
             "between the paper's two" if min(ratios) > two and max(ratios) < one else
             "about the paper's trajectory 2 and far below its trajectory 1")
    return f"{_span(ratios)}x, {where}"


def _ratio(runs, load, motion, slow="velocity", fast="velocity_force"):
    return runs[f"{load}/{motion}/{slow}"]["iae_sum_mm_s"] / \
        runs[f"{load}/{motion}/{fast}"]["iae_sum_mm_s"]


def render(study: dict) -> str:
    """docs/hexapod.md from the study's numbers."""
    runs, feas, mc = study["runs"], study["feasibility"], study["monte_carlo"]
    lines = [
        "# A study of the reference hexapod",
        "",
        "<!-- Generated by docs/hexapod_study.py from docs/hexapod/study.json: do not edit. -->",
        "",
        "The reference hexapod (`scenarios/hexapod.yaml`: a 250 kg platform on six 50 mm",
        "cylinders, 100 bar, 40 l/min valves) under the four controllers on its three reference",
        f"motions (`scenarios/motions`, {DURATION_S:g} s), with its own payload and with a heavy one",
        "(a 250 kg block, 0.8 x 0.8 x 0.3 m, centre of mass 0.25 m above the joint plane:",
        "`--set rig.payload.mass_kg=250 --set rig.payload.size_m=[0.8,0.8,0.3]",
        "--set rig.payload.com_height_m=0.25`). Every number here is regenerated by",
        "`python -m hpm.analysis.cli.launch docs/hexapod_study.py`, which runs what",
        "`hpm simulate --scenario hexapod --controller C --trajectory M --duration 10`,",
        "`hpm feasibility --scenario hexapod --trajectory M` and",
        f"`hpm sweep {SWEEP} --samples {mc['samples']} --set simulation.plant=!ReducedPlant` run.",
        "",
        "## What the motions ask of the legs",
        "",
        "The largest share of each limit any leg reaches (force against the stall force A P_s,",
        "flow against the valve's at full command, load pressure against the supply, the",
        "feedforward command of eq. 23 against its range), and the least stroke left:",
        "",
        "| payload | motion | force | flow | pressure | command | stroke left [mm] | peak force [N] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for load in ("nominal", "heavy"):
        for motion in MOTIONS:
            f = feas[f"{load}/{motion}"]
            s = f["largest_share"]
            lines.append(
                f"| {load} | `{motion}` | {100 * s['force_N']:.1f} % | {100 * s['flow_m3_s']:.1f} % "
                f"| {100 * s['pressure_Pa']:.1f} % | {100 * s['command_V']:.1f} % "
                f"| {1e3 * f['stroke_margin_m']:.0f} | {f['peak_force_N']:.0f} |")
    bound = [k for k, f in feas.items() if f["binding"]]
    lines += ["", "No limit binds on any motion with either payload." if not bound else
              f"A limit binds on {', '.join(bound)}: see `feasibility.json` of those runs.", ""]

    lines += ["## Tracking: each leg's IAE and the platform's errors", "",
              "Summed IAE of the six legs [mm s] (eq. 31 on the true strokes) and the largest",
              "leg's; the platform's IAE in each of its coordinates (mm s; mrad s for the",
              "angles) and its largest error after the first second (mm, mrad; a run starts at",
              "rest where the motion already moves, `sway` at 0.2 m/s, so the largest error of",
              "all is the start's, in `study.json`):", "",
              "| payload | motion | controller | summed IAE | largest leg | IAE x, y, z "
              "| IAE roll, pitch, yaw | largest after 1 s: x, y, z | roll, pitch, yaw "
              "| valve saturated |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    linear, angular = ("x", "y", "z"), ("roll", "pitch", "yaw")
    for load in ("nominal", "heavy"):
        for motion in MOTIONS:
            for controller in CONTROLLERS:
                r = runs[f"{load}/{motion}/{controller}"]
                e = r["task_errors"]

                def cells(names, key):
                    return ", ".join(f"{e[c][key]:.2f}" for c in names)

                lines.append(
                    f"| {load} | `{motion}` | ({LETTERS[controller]}) | {r['iae_sum_mm_s']:.2f} "
                    f"| {max(r['iae_mm_s']):.2f} | {cells(linear, 'integral')} "
                    f"| {cells(angular, 'integral')} | {cells(linear, 'max_after_1s')} "
                    f"| {cells(angular, 'max_after_1s')} | {100 * max(r['saturated_share']):.1f} % |")
    lines += ["", "Each leg's IAE [mm s]:", "",
              "| payload | motion | controller | leg 1 | leg 2 | leg 3 | leg 4 | leg 5 | leg 6 |",
              "|---|---|---|---|---|---|---|---|---|"]
    for load in ("nominal", "heavy"):
        for motion in MOTIONS:
            for controller in CONTROLLERS:
                iae = runs[f"{load}/{motion}/{controller}"]["iae_mm_s"]
                lines.append(f"| {load} | `{motion}` | ({LETTERS[controller]}) | "
                             + " | ".join(f"{v:.3f}" for v in iae) + " |")
    lines += ["", "![each leg's IAE](hexapod/iae_per_leg.png)", "",
              "With the heavy payload and the controller's model of every mass 20 % light",
              "(`--set controller.mass_estimate_factor=0.8`): computed force carrying a load it",
              "does not fully know. Summed IAE [mm s]:", "",
              "| motion | (b) model right | (b) model 20 % light | (d) model right "
              "| (d) model 20 % light | (a) |", "|---|---|---|---|---|---|"]
    for motion in MOTIONS:
        b, d = (runs[f"heavy/{motion}/{c}"]["iae_sum_mm_s"] for c in FORCE_CONTROLLERS)
        b_l, d_l = (runs[f"heavy_light_model/{motion}/{c}"]["iae_sum_mm_s"]
                    for c in FORCE_CONTROLLERS)
        a = runs[f"heavy/{motion}/velocity"]["iae_sum_mm_s"]
        lines.append(f"| `{motion}` | {b:.2f} | {b_l:.2f} | {d:.2f} | {d_l:.2f} | {a:.2f} |")
    lines.append("")

    nominal = [_ratio(runs, "nominal", m) for m in MOTIONS]
    heavy = [_ratio(runs, "heavy", m) for m in MOTIONS]
    steady = [runs[f"heavy/{m}/velocity"]["iae_sum_mm_s"]
              / runs[f"nominal/{m}/velocity"]["iae_sum_mm_s"] for m in MOTIONS]
    ccpm = [_ratio(runs, "nominal", m, "velocity", "ccpm") for m in MOTIONS]
    lines += [
        "## Monte Carlo over the hexapod's uncertainty",
        "",
        f"`sweeps/{SWEEP}.yaml` over `scenarios/uncertainty/hexapod.yaml` (the platform's mass",
        "+-20 % and its centre of mass +-5 cm among them), "
        f"{mc['samples']} samples, {mc['runs']} runs ({mc['failed']} failed) in "
        f"{mc['seconds'] / 60:.1f} min on this 2-core machine, on the reduced plant",
        "(`simulation.plant: !ReducedPlant`, within 4.3e-6 of the MultibodyPlant's IAE on these",
        "motions: `pytest tests/diagrams/test_reduced_loops.py`). Summed IAE [mm s], median and",
        "5-95 % of the samples:",
        "",
        "| motion | (a) | (b) | (c) | (d) | largest saturated share |",
        "|---|---|---|---|---|---|",
    ]
    for motion in MOTIONS:
        cells, sat = [], 0.0
        for controller in CONTROLLERS:
            entry = mc["by_run"].get(f"{motion}/{controller}")
            if entry is None:
                cells.append("-")
                continue
            cells.append(f"{entry['median']:.2f} ({entry['p05']:.2f}-{entry['p95']:.2f})")
            sat = max(sat, entry["max_saturated_share"])
        lines.append(f"| `{motion}` | " + " | ".join(cells) + f" | {100 * sat:.1f} % |")
    lines += ["", "![Monte Carlo](hexapod/monte_carlo.png)", ""]

    spread_a = [mc["by_run"][f"{m}/velocity"]["p95"] / mc["by_run"][f"{m}/velocity"]["p05"]
                for m in MOTIONS if f"{m}/velocity" in mc["by_run"]]
    spread_b = [mc["by_run"][f"{m}/velocity_force"]["p95"]
                / mc["by_run"][f"{m}/velocity_force"]["p05"]
                for m in MOTIONS if f"{m}/velocity_force" in mc["by_run"]]
    light = [runs[f"heavy_light_model/{m}/velocity_force"]["iae_sum_mm_s"]
             / runs[f"heavy/{m}/velocity_force"]["iae_sum_mm_s"] for m in MOTIONS]
    light_vs_a = [runs[f"heavy/{m}/velocity"]["iae_sum_mm_s"]
                  / runs[f"heavy_light_model/{m}/velocity_force"]["iae_sum_mm_s"]
                  for m in MOTIONS]
    more = all(_ratio(runs, "heavy", m) > _ratio(runs, "nominal", m) for m in MOTIONS)
    best_d = all(runs[f"nominal/{m}/ccpm_force"]["iae_sum_mm_s"]
                 <= min(runs[f"nominal/{m}/{c}"]["iae_sum_mm_s"] for c in CONTROLLERS)
                 for m in MOTIONS)
    limits_hold = not any(any(r["saturated_share"]) or any(r["end_stop_contact"])
                          for r in runs.values())
    headline = ("Computed force pays off on the hexapod, and more with a heavy payload."
                if more else "Computed force pays off on the hexapod; a heavy payload does not "
                "raise its gain on every motion.")
    lines += [
        "## What to conclude",
        "",
        f"- **{headline}** It lowers the summed IAE {min(nominal):.1f}-{max(nominal):.1f} times",
        f"  with the platform's own load and {min(heavy):.1f}-{max(heavy):.1f} times with the "
        "250 kg payload",
        "  (" + ", ".join(f"`{m}` {a:.1f} -> {b:.1f}" for m, a, b in zip(MOTIONS, nominal, heavy))
        + "). Velocity control's error is mostly the",
        "  steady error that carries the weight, `k2 F / (k1 K_p)` (eqs. 23, 25): doubling the",
        f"  platform's mass multiplies (a)'s summed IAE {_span(steady, '.2f')} times, and "
        "computed force takes that away.",
        f"- **Against the paper's rig**, where computed force lowers the summed IAE "
        f"{PAPER_RATIO['1']:.0f} times on",
        f"  trajectory 1 and {PAPER_RATIO['2']:.0f} times on trajectory 2 (`hpm reproduce`): "
        "the hexapod's gain is",
        f"  {_against_paper(nominal)}, with its own load; with the heavy payload",
        f"  {_against_paper(heavy)}.",
        f"- **CCPM alone** lowers (a)'s summed IAE {min(ccpm):.1f}-{max(ccpm):.1f} times; "
        + ("with computed force (d) is the best controller on every motion here."
           if best_d else "(d) is not the best controller on every motion: see the table."),
        f"- **Uncertainty:** over the Monte Carlo samples (a)'s summed IAE spreads "
        f"{min(spread_a):.2f}-{max(spread_a):.2f}x",
        f"  (95 % over 5 % point) and (b)'s {min(spread_b):.2f}-{max(spread_b):.2f}x. In the "
        "sweep the controller's model",
        "  is the sampled rig's own (its masses and centre of mass known exactly), so what",
        "  moves (b) is the valves' calibration and the legs' friction; a model that does not",
        f"  know the load is the table above: with its masses 20 % light (b)'s summed IAE is "
        f"{min(light):.1f}-{max(light):.1f}x",
        "  what it is with the model right, still "
        f"{min(light_vs_a):.1f}-{max(light_vs_a):.1f}x below velocity control's.",
        ("- **Limits:** no valve saturates and no leg touches an end stop in these runs; "
         if limits_hold else "- **Limits:** a valve saturates or a leg touches an end stop in "
         "a run above (see the table); "),
        "  the motions ask at most "
        f"{100 * max(f['largest_share']['command_V'] for f in feas.values()):.1f} % of the "
        "command range as feedforward.",
        "",
        "Against us: (b)'s and (d)'s errors here are small (a tenth of a millimetre) and the",
        "plant's first-order time stepping moves them by 2.4-2.8 % when the 1 ms step is halved",
        "(`python -m hpm.analysis.cli.launch benchmarks/hexapod.py`); the ratios above carry that",
        "uncertainty.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=SAMPLES,
                   help=f"Monte Carlo samples (default {SAMPLES})")
    p.add_argument("--out", default=str(OUT))
    p.add_argument("--page", default=str(PAGE))
    p.add_argument("--render-only", action="store_true")
    p.add_argument("--keep-sweep", action="store_true",
                   help="summarise the sweep already in OUT/sweep (and its time from "
                        "OUT/study.json) instead of running it again")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.render_only:
        study = json.loads((out / "study.json").read_text())
    else:
        scenarios = _scenarios()
        start = time.perf_counter()
        study = {"duration_s": DURATION_S, "heavy_payload": HEAVY,
                 "feasibility": feasibility(scenarios), "runs": loop_runs(scenarios)}
        if args.keep_sweep:
            from hpm.analysis.sweep.results import read_results

            before = json.loads((out / "study.json").read_text())["monte_carlo"]
            study["monte_carlo"] = summarise_sweep(read_results(out / "sweep"),
                                                   before["samples"], before["seconds"])
        else:
            study["monte_carlo"] = monte_carlo(args.samples, out)
        study["seconds"] = time.perf_counter() - start
        from hpm.analysis.output.files import atomic_write_text, strict_json

        atomic_write_text(out / "study.json", strict_json(study) + "\n")
    figures(study, out)
    from hpm.analysis.output.files import atomic_write_text

    atomic_write_text(Path(args.page), render(study))
    print(f"wrote {args.page} and {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
