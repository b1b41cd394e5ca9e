"""The paper's valve calibration (Section 5.2, eq. 30) on the simulated rig.

Constant-command runs under load: each run holds a constant valve command on
each cylinder from rest at the home pose; after the start-up transient the
stroke sensors give the piston velocity (least-squares slope of the readings)
and the chamber pressures the force (``A_p P_L``, the actuator's force
output). Runs with and without the 38.5 kg payload and with differential
commands make velocity and force vary independently. Per cylinder,
``u = k1 v + k2 F`` (eqs. 23, 30) is fitted by least squares over all runs.
The commands are chosen from the controller's current constants (the
experimenter's prior); the fit does not use them.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from hpm.diagrams.rig import add_rig
from hpm.plant.kinematics import inverse_kinematics
from hpm.plant.parameters import Scenario
from hpm.plant.valves import rig_valve

__all__ = ["CalibrationResult", "calibration_runs", "calibration_payloads", "run_calibration",
           "fit_constants", "deviation_notes", "TEST_MASS_SHARE"]

def _home(scenario: Scenario) -> np.ndarray:
    """Where the calibration runs from: the rig's home pose."""
    return np.array(scenario.rig.support.home_pose, float)


@dc.dataclass
class CalibrationResult:
    k1_V_per_mm_s: np.ndarray   # fitted, per cylinder
    k2_V_per_N: np.ndarray
    true_k1_V_per_mm_s: np.ndarray
    true_k2_V_per_N: np.ndarray
    commands_V: np.ndarray      # (runs, legs)
    velocities_m_s: np.ndarray  # (runs, legs)
    forces_N: np.ndarray        # (runs, legs)

    def relative_errors(self) -> tuple[np.ndarray, np.ndarray]:
        return (self.k1_V_per_mm_s / self.true_k1_V_per_mm_s - 1.0,
                self.k2_V_per_N / self.true_k2_V_per_N - 1.0)

    def table(self, paper_k1=None, paper_k2=None) -> str:
        """A Markdown table per leg: fitted, the rig's own, and the paper's
        constants where given (the paper's rig)."""
        e1, e2 = self.relative_errors()
        paper = paper_k1 is not None and len(paper_k1) == len(self.k1_V_per_mm_s)
        lines = ["cylinder | k1 fitted [V/(mm/s)] | k1 rig | " + ("k1 paper | " if paper else "")
                 + "k2 fitted [V/N] | k2 rig" + (" | k2 paper" if paper else ""),
                 "|".join(["---"] * (7 if paper else 5))]
        for i in range(len(self.k1_V_per_mm_s)):
            # Significant digits: a hexapod's k2 is a tenth of the paper's.
            k1 = [f"{self.k1_V_per_mm_s[i]:#.4g} ({e1[i]:+.2%})",
                  f"{self.true_k1_V_per_mm_s[i]:#.3g}"] + ([f"{paper_k1[i]:#.3g}"] if paper else [])
            k2 = [f"{self.k2_V_per_N[i]:#.4g} ({e2[i]:+.2%})",
                  f"{self.true_k2_V_per_N[i]:#.3g}"] + ([f"{paper_k2[i]:#.3g}"] if paper else [])
            lines.append(" | ".join([str(i + 1), *k1, *k2]))
        return "\n".join(lines)


# A fitted constant this far from the rig's is worth a word.
LARGE_DEVIATION = 0.10


def deviation_notes(result: CalibrationResult, scenario: Scenario) -> list[str]:
    """Why a fitted constant lies more than ``LARGE_DEVIATION`` from the rig's
    own: eq. 30 fits the steady law ``u = k1 v + k2 F``, and what in the rig
    departs from it ends up in the fitted constants."""
    e1, e2 = result.relative_errors()
    worst = max(np.max(np.abs(e1)), np.max(np.abs(e2)))
    if worst <= LARGE_DEVIATION:
        return []
    rig = scenario.rig
    causes = []
    if np.any(np.asarray(rig.valve.dead_zone_V) > 0.0):
        causes.append(f"a {_values(rig.valve.dead_zone_V)} V dead zone (no flow below it, so a "
                      f"given speed takes more volts: k1 reads high)")
    if np.any(np.asarray(rig.valve.null_offset_V) != 0.0):
        causes.append(f"a {_values(rig.valve.null_offset_V)} V null offset (flow at zero "
                      f"command, which the law through the origin cannot fit)")
    if (np.any(np.asarray(rig.friction.coulomb_N) > 0.0)
            or np.any(np.asarray(rig.friction.viscous_N_s_per_m) > 0.0)):
        causes.append(f"seal friction ({_values(rig.friction.coulomb_N)} N Coulomb, "
                      f"{_values(rig.friction.viscous_N_s_per_m)} N s/m viscous), which the "
                      f"force sensing counts but the law has no term for")
    if type(rig.actuator).__name__ == "CompressibleActuator":
        causes.append("the compressible actuator, whose force lags the spool and is "
                      "bounded by the supply pressure")
    elif type(rig.actuator).__name__ == "OrificeActuator":
        causes.append("the orifice law, whose flow per volt changes with the load")
    if rig.sensors.quantization_m > 0.0 or rig.sensors.noise_std_m > 0.0:
        causes.append("quantised and noisy stroke readings in the velocity fit")
    if not causes:
        causes.append("the end stops or saturated commands in some runs")
    return [f"fitted constants differ from the rig's by up to {worst:.0%}: the rig departs "
            f"from the steady law eq. 30 fits, through " + "; ".join(causes) + ". The fit "
            "is then the steady law closest to this rig's runs, not the rig's valve constants."]


def _values(value) -> str:
    """A scalar or per-cylinder value for a note: ``15`` or ``10/20/30``."""
    if isinstance(value, (list, tuple)):
        return "/".join(f"{v:g}" for v in value)
    return f"{value:g}"


# A rig without a payload is loaded for the calibration with a test mass of
# this share of its platform's (the paper's 38.5 kg is 4.5 times its platform):
# the loaded and unloaded runs then differ in force as the paper's do.
TEST_MASS_SHARE = 0.2


def calibration_payloads(scenario: Scenario) -> tuple[float, float]:
    """The payloads [kg] of the loaded and the unloaded runs: the rig's own
    and none, or for a rig without one a test mass (:data:`TEST_MASS_SHARE`
    of its platform's) and none."""
    rig = scenario.rig
    loaded = rig.payload.mass_kg if rig.payload.mass_kg > 0.0 else \
        TEST_MASS_SHARE * rig.platform.mass_kg
    return loaded, 0.0


def calibration_runs(scenario: Scenario):
    """(payload mass [kg], target speeds [m/s] per leg) of each run: every leg
    at each speed, and each leg at it with the others at minus half of it."""
    speeds = (-0.04, -0.02, 0.02, 0.04)
    legs = scenario.rig.legs
    runs = []
    for payload in calibration_payloads(scenario):
        for v in speeds:
            runs.append((payload, np.full(legs, v)))
            for i in range(legs):
                pattern = np.full(legs, -0.5 * v)
                pattern[i] = v
                runs.append((payload, pattern))
    return runs


def _one_run(scenario: Scenario, command, duration: float, window_start: float):
    builder = DiagramBuilder()
    rig = add_rig(builder, scenario)
    source = builder.AddNamedSystem("valve_command", ConstantVectorSource(command))
    builder.Connect(source.get_output_port(), rig.valve_command_input())
    period = scenario.rig.sensors.sample_period_s
    legs = scenario.rig.legs
    meas = builder.AddSystem(VectorLogSink(legs, period))
    force = builder.AddSystem(VectorLogSink(legs, period))
    state = rig.plant.get_state_output_port()
    plant_state = builder.AddSystem(VectorLogSink(state.size(), period))
    builder.Connect(rig.sensors.get_output_port_measured_lengths(), meas.get_input_port())
    builder.Connect(rig.actuator_force_output(), force.get_input_port())
    builder.Connect(state, plant_state.get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    home = _home(scenario)
    rig.set_platform_state(context, home)
    lengths = inverse_kinematics(home, scenario.rig)
    rig.sensors.set_initial_reading(rig.sensors.GetMyMutableContextFromRoot(context), lengths)
    simulator = Simulator(diagram, context)
    simulator.AdvanceTo(duration)
    m_log, f_log = meas.FindLog(context), force.FindLog(context)
    t, readings = m_log.sample_times(), m_log.data().T
    window = t >= window_start
    slope = np.polyfit(t[window], readings[window], 1)[0]
    tf = f_log.sample_times()
    rates = (plant_state.FindLog(context).data().T @ rig.model.stroke_selector().T)[:, legs:]
    forces = rig.cylinder_force(f_log.data().T, rates)
    return slope, forces[tf >= window_start].mean(axis=0)


def fit_constants(commands, velocities, forces):
    """Least squares ``u_i = k1_i v_i + k2_i F_i`` per leg; ``k1`` [V s/m], ``k2`` [V/N]."""
    legs = np.shape(commands)[1]
    k1, k2 = np.empty(legs), np.empty(legs)
    for i in range(legs):
        a = np.column_stack([velocities[:, i], forces[:, i]])
        (k1[i], k2[i]), *_ = np.linalg.lstsq(a, commands[:, i], rcond=None)
    return k1, k2


def run_calibration(scenario: Scenario, *, duration: float = 1.0,
                    window_start: float = 0.3, progress=None) -> CalibrationResult:
    """The calibration experiment on ``scenario``'s rig; ``progress(done,
    total)``, when given, is called after each constant-command run."""
    rig = scenario.rig
    nominal_k1 = np.asarray(scenario.controller.k1_V_per_mm_s) * 1e3
    nominal_k2 = np.asarray(scenario.controller.k2_V_per_N)
    commands, velocities, forces = [], [], []
    holding = {}
    runs = calibration_runs(scenario)
    for done, (payload, speeds) in enumerate(runs, start=1):
        loaded = dc.replace(scenario, rig=dc.replace(rig, payload=dc.replace(rig.payload,
                                                                          mass_kg=payload)))
        if payload not in holding:
            builder = DiagramBuilder()
            holding[payload] = add_rig(builder, loaded).static_equilibrium_forces(_home(loaded))
        command = nominal_k1 * speeds + nominal_k2 * holding[payload]
        v, f = _one_run(loaded, command, duration, window_start)
        commands.append(command)
        velocities.append(v)
        forces.append(f)
        if progress is not None:
            progress(done, len(runs))
    commands, velocities, forces = map(np.array, (commands, velocities, forces))
    k1, k2 = fit_constants(commands, velocities, forces)
    true = rig_valve(rig)
    return CalibrationResult(k1 * 1e-3, k2, np.array(true.k1_V_per_mm_s), np.array(true.k2),
                             commands, velocities, forces)
