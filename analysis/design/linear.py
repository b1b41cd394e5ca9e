"""The control loop linearised at a pose (``hpm linearize``): the rig's
linear model (:mod:`hpm.analysis.design.plant_model`) closed per variant
with its linear part, margins per cylinder (:mod:`hpm.analysis.design.margins`),
the closed loop's poles and bandwidth, written as ``linear.json`` and Bode
figures. Computed force is a feedforward: variants (b) and (d) share the
loops of (a) and (c).
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import control
import numpy as np

from hpm.diagrams.registry import controller_entry
from hpm.diagrams.variants import CONTROLLERS
from hpm.plant.parameters import Scenario

from ..output.files import atomic_path, atomic_write_json
from ..output.plots import pyplot, save_figure
from .margins import (bandwidth_hz, continuous_poles, joint_gain_margin_db,
                      loop_at_input, loop_margins)
from .plant_model import RigLinearModel, controller_model, rig_linear_model

__all__ = ["LinearModels", "linear_models", "loop_summary", "variant_analysis",
           "linear_analysis", "write_linear", "FORMATS"]

# Files of the matrices beside linear.json: MATLAB's, numpy's.
FORMATS = ("mat", "npz")


@dc.dataclass
class LinearModels:
    """The rig's loops at a pose as python-control objects.

    ``rig``: the :class:`RigLinearModel` (its ``sampled`` system: valve
    command [V] -> measured stroke [m] at the controller's period, delay and
    holds included; ``valve``: the same at the plant step). Per variant:
    ``controllers[name]`` (tracking error [m] -> valve command [V]),
    ``loops[name][i]`` (the SISO loop broken at valve ``i``'s command, the
    others closed: ``K G`` seen there, for margins) and
    ``closed_loops[name]`` (stroke setpoint -> stroke, unity feedback)."""

    rig: RigLinearModel
    controllers: dict
    loops: dict
    closed_loops: dict

    @property
    def plant(self) -> control.StateSpace:
        return self.rig.sampled


def linear_models(scenario: Scenario, pose, tangent, *, method: str = "auto") -> LinearModels:
    """The loops of every variant at ``pose`` (the rig's coordinates) as
    python-control objects; ``tangent`` (one per leg) is the link-space path
    direction the CCPM's contour error is linearised about. Computed force is
    a feedforward: (b) and (d) have the loops of (a) and (c)."""
    rig = rig_linear_model(scenario, pose, method=method)
    controllers, loops, closed = {}, {}, {}
    for name in CONTROLLERS:
        controllers[name] = controller_model(scenario, ccpm=controller_entry(name).has("ccpm"),
                                             tangent=tangent)
        loops[name], closed[name] = _loops(rig, controllers[name])
    return LinearModels(rig, controllers, loops, closed)


def _loops(model: RigLinearModel, controller: control.StateSpace):
    """Each cylinder's loop broken at its valve command (``K G`` seen there,
    the others closed) and the closed loop (stroke setpoint -> stroke)."""
    loop = control.series(model.sampled, controller)
    closed = control.feedback(control.series(controller, model.sampled),
                              np.eye(model.sampled.noutputs))
    return [loop_at_input(loop, i) for i in range(loop.ninputs)], closed


def _matrices(system: control.StateSpace) -> dict:
    return {"A": system.A, "B": system.B, "C": system.C, "D": system.D, "dt": system.dt}


def _pairs(values) -> list:
    return [[float(v.real), float(v.imag)] for v in sorted(np.asarray(values, complex),
                                                           key=lambda v: (v.real, v.imag))]


def loop_summary(model: RigLinearModel, controller: control.StateSpace) -> dict:
    """Margins per cylinder (the loop broken at its valve command, the
    others closed) and whether the closed loop is stable."""
    loops, closed = _loops(model, controller)
    poles = closed.poles()
    cylinders = [loop_margins(loop) for loop in loops]
    return {
        "stable": bool(np.all(np.abs(poles) < 1.0)),
        "gain_margin_db": [c["gain_margin_db"] for c in cylinders],
        "phase_margin_deg": [c["phase_margin_deg"] for c in cylinders],
        "cylinders": cylinders,
        "closed_loop": closed,
        "poles": poles,
    }


def variant_analysis(model: RigLinearModel, controller: control.StateSpace) -> dict:
    """:func:`loop_summary` with the closed loop's poles [rad/s, as
    ``ln(z) / T``], its bandwidth per cylinder [Hz] and the joint gain
    margin [dB] (:func:`joint_gain_margin_db`)."""
    summary = loop_summary(model, controller)
    closed = summary.pop("closed_loop")
    poles = summary.pop("poles")
    bandwidths = [bandwidth_hz(closed[i, i]) for i in range(closed.noutputs)]
    for cylinder, bandwidth in zip(summary["cylinders"], bandwidths):
        cylinder["bandwidth_hz"] = bandwidth
    return {
        "closed_loop_poles_rad_s": _pairs(continuous_poles(poles, model.period)),
        **summary,
        "bandwidth_hz": bandwidths,
        "joint_gain_margin_db": joint_gain_margin_db(control.series(controller, model.sampled)),
    }


def linear_analysis(scenario: Scenario, pose, tangent, *, method: str = "auto") -> dict:
    """The rig's linear model at ``pose`` and each variant's loop; ``tangent``
    (one per leg) is the link-space path direction the CCPM's contour error is
    linearised about. Returns the content of ``linear.json`` (with each
    model's matrices) plus the python-control objects (``"models"``, a
    :class:`LinearModels`), which :func:`write_linear` drops."""
    models = linear_models(scenario, pose, tangent, method=method)
    model = models.rig
    plant = model.plant
    result = {
        "scenario": scenario.name,
        "pose": plant.pose.tolist(),
        "tangent": np.asarray(tangent, float).tolist(),
        "linearisation": plant.method,
        "time_step_s": plant.time_step,
        "sample_period_s": model.period,
        "computation_delay_s": model.delay,
        "equilibrium_force_N": plant.equilibrium_force.tolist(),
        "equilibrium_command_V": plant.equilibrium_command.tolist(),
        "equilibrium_residual": plant.equilibrium_residual,
        "open_loop_poles_rad_s": _pairs(continuous_poles(model.valve.poles(), plant.time_step)),
        "variants": {},
    }
    analyses = {}
    for name in CONTROLLERS:
        ccpm = controller_entry(name).has("ccpm")
        if ccpm not in analyses:  # computed force is feedforward: same loop
            analyses[ccpm] = variant_analysis(model, models.controllers[name])
        result["variants"][name] = analyses[ccpm]
    result["matrices"] = {
        "plant": _matrices(model.sampled), "valve_to_stroke": _matrices(model.valve),
        "controllers": {n: _matrices(k) for n, k in models.controllers.items()},
        "loops": {n: [_matrices(loop) for loop in loops] for n, loops in models.loops.items()}}
    result["models"] = models
    return result


# Legs per row of a Bode figure: six legs take two rows of three.
BODE_COLUMNS = 3


def _bode_figure(model: RigLinearModel, controllers: dict, path: Path, *, closed: bool):
    """Gain and phase per leg, ``BODE_COLUMNS`` legs to a row pair."""
    plt = pyplot()
    frequencies = np.logspace(-1, math.log10(0.5 / model.period), 400)
    z = np.exp(2j * math.pi * frequencies * model.period)
    legs = model.sampled.ninputs
    columns = min(legs, BODE_COLUMNS)
    groups = -(-legs // columns)
    fig, axes = plt.subplots(2 * groups, columns, figsize=(4 * columns, 3 * 2 * groups),
                             sharex=True, squeeze=False)

    def gain_phase(i):
        return axes[2 * (i // columns), i % columns], axes[2 * (i // columns) + 1, i % columns]

    for name in ("velocity", "ccpm"):
        controller = controllers[name]
        if closed:
            system = control.feedback(control.series(controller, model.sampled), np.eye(legs))
            responses = [system[i, i](z) for i in range(legs)]
        else:
            loop = control.series(model.sampled, controller)
            responses = [loop_at_input(loop, i)(z) for i in range(legs)]
        for i, response in enumerate(responses):
            response = np.asarray(response).reshape(-1)
            gain, phase = gain_phase(i)
            gain.semilogx(frequencies, 20 * np.log10(np.abs(response)), label=name)
            phase.semilogx(frequencies, np.degrees(np.unwrap(np.angle(response))), label=name)
    for i in range(legs, groups * columns):  # the last row pair's empty places
        for ax in gain_phase(i):
            ax.set_visible(False)
        gain_phase(i - columns)[1].xaxis.set_tick_params(labelbottom=True)
    for i in range(legs):
        gain, phase = gain_phase(i)
        gain.set_title(f"cylinder {i + 1}")
        if i + columns >= legs:  # the lowest in its column: the shared axis' labels
            phase.set_xlabel("frequency [Hz]")
        for ax in (gain, phase):
            ax.grid(True, which="both", alpha=0.3)
        gain.axhline(0.0 if not closed else -3.0, color="grey", lw=0.5)
        if i % columns == 0:
            gain.set_ylabel("gain [dB]")
            phase.set_ylabel("phase [deg]")
    axes[0, 0].legend()
    what = "closed loop (stroke setpoint to stroke)" if closed else "loop at the valve command"
    fig.suptitle(f"{what}, pose {np.round(model.plant.pose, 3).tolist()}; (b), (d) as (a), (c)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def write_linear(scenario: Scenario, pose, tangent, out, formats=()) -> dict:
    """Run :func:`linear_analysis` and write ``out/linear.json`` (an
    infinite margin as null; the models' matrices under ``matrices``),
    ``out/bode_loop.png``, ``out/bode_closed_loop.png`` and, for each of
    ``formats`` (:data:`FORMATS`), the matrices as ``linear.mat`` (MATLAB)
    or ``linear.npz``; returns the analysis (with the python-control
    objects under ``"models"``, as :func:`linear_analysis`)."""
    result = linear_analysis(scenario, pose, tangent)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    models = result.pop("models")
    _bode_figure(models.rig, models.controllers, out / "bode_loop.png", closed=False)
    _bode_figure(models.rig, models.controllers, out / "bode_closed_loop.png", closed=True)
    arrays = _flat_matrices(result["matrices"])
    for fmt in formats:
        _write_arrays(out / f"linear.{fmt}", arrays)
    atomic_write_json(out / "linear.json", result)
    return {**result, "models": models}


def _flat_matrices(matrices: dict, prefix: str = "") -> dict:
    """``{"plant_A": ..., "loops_velocity_1_B": ...}``: one array per name."""
    flat = {}
    for key, value in matrices.items():
        if isinstance(value, dict):
            flat.update(_flat_matrices(value, f"{prefix}{key}_"))
        elif isinstance(value, list):
            for i, item in enumerate(value, start=1):
                flat.update(_flat_matrices(item, f"{prefix}{key}_{i}_"))
        else:
            flat[f"{prefix}{key}"] = np.atleast_2d(np.asarray(value, float))
    return flat


def _write_arrays(path: Path, arrays: dict) -> None:
    with atomic_path(path) as tmp:
        if path.suffix == ".mat":
            import scipy.io

            scipy.io.savemat(tmp, arrays)
        else:
            with open(tmp, "wb") as f:  # savez adds .npz to a name, not to a file
                np.savez(f, **arrays)
