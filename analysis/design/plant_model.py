"""The rig's linear model at a pose: plant by Drake, the rest in python-control.

Drake linearises the plant's 1 ms step (``Linearize`` on the discrete
MultibodyPlant with SAP, at the pose, at rest, under its static-equilibrium
cylinder forces; by central differences of the same step where automatic
differentiation is refused). Of its modes the rig's own are kept, ``2 k``
for its ``k`` coordinates, and the ball constraints' compliance in SAP is
split off by a block-diagonal Schur decomposition.

The rig's own modes are those whose eigenvectors lie in the motions the
constraints allow: the span of ``(Phi dq, Phi dv)``, ``Phi`` the map from the
rig's coordinate rates to the plant's joint rates (joints in m and rad, lever
arms near 1 m). Each unit eigenvector's distance from that span is its
constraint content; the ``2 k`` of least content are kept, and a pose where
the next is not :data:`CONSTRAINT_SEPARATION` times the largest kept is
refused. A split by speed alone fails on a rig whose valve damping is large
against its masses: on the paper's rig the constraint modes sit at ``|z|``
2e-4 and 0.5 and the rig's six at 0.97-1.0 (content 1e-7 against 0.7), but
on the reference hexapod (48.7 kN s/m per leg on 250 kg) six of its twelve
lie at ``|z|`` 0.47-0.91 (-759 to -90 rad/s), among SAP's constraint modes
at 0.50 (-693 rad/s); a cut at ``|z|`` 0.6 dropped three of them and changed
the force-to-stroke response by 3.4 % at 10 Hz. The twelve kept there
(content at most 9e-3, the next 7e-2) are the reduced plant's
(:mod:`hpm.plant.reduced`, rigid constraints, the rig's own coordinates) to
1.1 %. What the split leaves out is SAP's constraint compliance, which shows
where the damping forces are large: there the force-to-stroke response is
the full step's to 0.4 % at 10 Hz and 2.6 % at 50 Hz (largest error over the
largest entry). python-control then assembles the rest of the loop:

- the steady valve law read as a plant, ``F = x_v / k2 - (k1 / k2 + b) v``
  (eq. 23): the share of its damping the plant applies implicitly is inside
  the linearised step, the rest is closed here on the start-of-step speed;
- the spool, ``tau x_v' = u - x_v``, exact at the plant step;
- the computer's delay and the 10 ms sampling: the command computed from the
  samples at ``t_k`` reaches the spool at ``t_k + delay`` and is held until
  the next one (the D/A hold); the sensors read the lengths at ``t_k`` (their
  sample-and-hold).

The result is the N x N model (N legs) from valve command [V] to measured
stroke [m] at the controller's period, closed per variant with its linear part: the
valve law's ``k1 K_p`` (eq. 25) and, for the CCPM, ``K_v`` and ``K_iv`` on
the contour error linearised at a path point, ``E_r = (I - t t^T) e`` with
``t`` the link-space path's unit tangent (eq. 29). Computed force is a
feedforward: variants (b) and (d) share the loops of (a) and (c).
"""

from __future__ import annotations

import dataclasses as dc
import math

import control
import numpy as np
import scipy.linalg
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Linearize

from hpm.plant.kinematics import inverse_kinematics, mechanism, singularity
from hpm.plant.multibody import (add_rig_plant, set_platform_state, static_equilibrium_forces,
                                 velocity_map)
from hpm.plant.parameters import Scenario, SteadyActuator
from hpm.systems.contour import link_space_path
from hpm.systems.hydraulics import damping_coefficient, plant_damping, rig_actuator_constants

from ..errors import LinearisationError

__all__ = [
    "CONSTRAINT_SEPARATION",
    "PlantLinearisation",
    "RigLinearModel",
    "holding_command",
    "check_supported",
    "check_pose",
    "linearize_plant",
    "valve_to_stroke",
    "sample_with_delay",
    "rig_linear_model",
    "controller_model",
    "path_tangent",
]

# The least constraint content among the dropped modes over the most among
# the kept must be at least this; else the rig's modes do not split from the
# constraints' and the pose is refused. The paper's rig has 6e6 at (0.70,
# 0.05, -0.04), the reference hexapod 7.4-7.7 along its reference motions.
CONSTRAINT_SEPARATION = 3.0


@dc.dataclass
class PlantLinearisation:
    """The plant's step linearised at a pose, reduced to the rig's own modes.

    ``system``: discrete at ``time_step`` [s], input the cylinder forces'
    deviation [N] (N), outputs the stroke speeds [m/s] (N) then lengths [m]
    (N). ``equilibrium_force`` [N] holds the pose; ``equilibrium_command``
    [V] is the valve command that gives it.
    """

    pose: np.ndarray
    time_step: float
    system: control.StateSpace
    equilibrium_force: np.ndarray
    equilibrium_command: np.ndarray
    method: str
    # |x[n+1] - x[n]| at the equilibrium [state units]: how still it is.
    equilibrium_residual: float
    # Eigenvalues of the step split off as constraint modes.
    fast_eigenvalues: np.ndarray
    # Share of the valve law's damping inside the step (SAP, implicit).
    implicit_damping: np.ndarray


@dc.dataclass
class RigLinearModel:
    """The rig's linear models at one pose.

    ``valve``: valve command [V] -> stroke [m] at the plant step (spool,
    steady law, plant). ``sampled``: valve command -> measured stroke at the
    controller's period, with the computation delay and both holds.
    """

    plant: PlantLinearisation
    valve: control.StateSpace
    sampled: control.StateSpace
    period: float
    delay: float


def holding_command(constants, force) -> np.ndarray:
    """The valve command [V] that holds the cylinder ``force`` [N] at rest
    under the steady law ``F = dead_zone(x_v + o) / k2`` (null offset ``o``,
    the dead zone's slope 1 beyond it): ``k2 F + sign(F) d - o``."""
    force = np.asarray(force, float)
    return constants.k2 * force + np.sign(force) * constants.dead_zone - constants.null_offset


def check_supported(scenario: Scenario):
    rig = scenario.rig
    if not isinstance(rig.actuator, SteadyActuator):
        raise LinearisationError(
            f"rig.actuator = !{type(rig.actuator).__name__}: the linear analysis needs the "
            "steady valve law, !SteadyActuator")
    if np.any(np.asarray(rig.friction.coulomb_N) != 0.0):
        raise LinearisationError(
            f"rig.friction.coulomb_N = {rig.friction.coulomb_N!r}: Coulomb friction has no "
            "slope at rest; the linear analysis needs 0")
    c = scenario.controller
    if not math.isclose(rig.sensors.sample_period_s, c.sample_period_s):
        raise LinearisationError(
            f"rig.sensors.sample_period_s = {rig.sensors.sample_period_s!r}: the linear loop "
            f"needs the controller's period {c.sample_period_s}")


def check_pose(pose, scenario: Scenario) -> np.ndarray:
    rig = mechanism(scenario.rig)
    pose = np.asarray(pose, float).reshape(-1)
    if pose.shape != (rig.dof,) or not np.all(np.isfinite(pose)):
        names = ", ".join(f"{n} [{u}]" for n, u in zip(rig.coordinates, rig.units))
        raise LinearisationError(f"pose = {pose.tolist()!r}: must be {rig.dof} finite numbers "
                                 f"{names}")
    lengths = inverse_kinematics(pose, rig)
    if np.any(lengths <= rig.min_lengths) or np.any(lengths >= rig.max_lengths):
        raise LinearisationError(
            f"pose = {pose.tolist()!r}: cylinder lengths {np.round(lengths, 4).tolist()} m must "
            f"lie inside the stroke ({_shown(rig.min_lengths)}, {_shown(rig.max_lengths)}) m")
    singular, margin, says = singularity(pose, rig)
    if singular:
        raise LinearisationError(f"pose = {pose.tolist()!r}: {says(margin)}")
    return pose


def _labels(prefix: str, legs: int) -> list:
    """``[prefix1, ..., prefixN]``: one signal name per leg."""
    return [f"{prefix}{i}" for i in range(1, legs + 1)]


def _shown(values):
    """One number where every leg has it, else the list."""
    return f"{values[0]:g}" if np.all(values == values[0]) else np.round(values, 4).tolist()


def _damping_split(scenario: Scenario):
    """``(implicit, explicit)`` damping [N s/m] per cylinder: the share SAP
    applies at the end-of-step speed and the share on the start-of-step
    speed, as the rig's actuator realises it (:func:`plant_damping`)."""
    constants = rig_actuator_constants(scenario.rig)
    total = damping_coefficient(constants)
    implicit = plant_damping(scenario.rig.actuator, constants)["stroke_damping"]
    implicit = np.zeros(scenario.rig.legs) if implicit is None else np.asarray(implicit, float)
    return implicit, total - implicit


def _plant_diagram(scenario: Scenario, implicit):
    builder = DiagramBuilder()
    model = add_rig_plant(builder, scenario.rig, scenario.simulation.time_step_s,
                          stroke_damping=implicit if np.any(implicit > 0.0) else None)
    builder.ExportInput(model.plant.get_actuation_input_port(), "actuator_force")
    builder.ExportOutput(model.plant.get_state_output_port(), "state")
    return builder.Build(), model


def _finite_difference_step(diagram, context, force, relative: float = 1e-6):
    """``(A, B)`` of the step ``x[n+1] = f(x[n], F[n])`` by central differences."""
    x0 = context.get_discrete_state_vector().CopyToVector()
    port = diagram.get_input_port(0)

    def step(x, f):
        context.SetDiscreteState(x)
        port.FixValue(context, f)
        return diagram.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()

    def differentiate(f, point):
        columns = []
        for j in range(len(point)):
            h = relative * max(1.0, abs(point[j]))
            plus, minus = point.copy(), point.copy()
            plus[j] += h
            minus[j] -= h
            columns.append((f(plus) - f(minus)) / (2.0 * h))
        return np.column_stack(columns)

    a = differentiate(lambda x: step(x, force), x0)
    b = differentiate(lambda f: step(x0, f), np.asarray(force, float))
    step(x0, force)  # leave the context as it was
    return a, b


def constraint_content(a, phi) -> tuple[np.ndarray, np.ndarray]:
    """``(eigenvalues, content)`` of the plant step ``a`` (state ``[q; v]``,
    ``nq = nv``): each unit eigenvector's distance from the span of
    ``(Phi dq, Phi dv)``, the motions the constraints allow (``phi`` (nv, k))."""
    eigenvalues, vectors = np.linalg.eig(a)
    zero = np.zeros_like(phi)
    allowed, _ = np.linalg.qr(np.block([[phi, zero], [zero, phi]]))
    vectors = vectors / np.linalg.norm(vectors, axis=0)
    content = np.linalg.norm(vectors - allowed @ (allowed.T @ vectors), axis=0)
    return eigenvalues, content


def _rig_modes(a, b, c, phi, pose):
    """Block-diagonalise ``a`` (real Schur form, the rig's own ``2 k`` modes
    first, then a Sylvester equation) and keep the rig's block: ``(a_s, b_s,
    c_s, the constraint modes' eigenvalues)``."""
    eigenvalues, content = constraint_content(a, phi)
    count = 2 * phi.shape[1]
    order = np.argsort(content, kind="stable")
    kept, dropped = content[order[count - 1]], content[order[count]]
    if not dropped >= CONSTRAINT_SEPARATION * kept:
        raise LinearisationError(
            f"pose = {np.asarray(pose).tolist()!r}: the rig's {count} modes do not split from "
            f"the constraints' (constraint content {kept:.2g} kept against {dropped:.2g} "
            f"dropped, needs a ratio of {CONSTRAINT_SEPARATION:g})")
    chosen = np.zeros(len(eigenvalues), bool)
    chosen[order[:count]] = True

    def rig_mode(re, im):  # the nearest eigenvalue of the full set is a kept one
        return bool(chosen[np.argmin(np.abs(eigenvalues - (re + 1j * im)))])

    t, u, n_slow = scipy.linalg.schur(a, output="real", sort=rig_mode)
    if n_slow != count:
        raise LinearisationError(
            f"pose = {np.asarray(pose).tolist()!r}: a mode of the rig shares its eigenvalue "
            "with a constraint mode; the split is undefined there")
    a11, a12, a22 = t[:n_slow, :n_slow], t[:n_slow, n_slow:], t[n_slow:, n_slow:]
    # [I X; 0 I] decouples the blocks: a11 X - X a22 = -a12.
    x = scipy.linalg.solve_sylvester(a11, -a22, -a12)
    bt, ct = u.T @ b, c @ u
    b_slow = bt[:n_slow] - x @ bt[n_slow:]
    return a11, b_slow, ct[:, :n_slow], np.linalg.eigvals(a22)


def linearize_plant(scenario: Scenario, pose, *, method: str = "auto") -> PlantLinearisation:
    """The plant's step linearised at ``pose`` (the rig's coordinates,
    :func:`hpm.plant.kinematics.mechanism`: ``z, alpha, beta`` on the
    paper's support, ``x, y, z, roll, pitch, yaw`` on a free platform).

    Parameters
    ----------
    scenario : Scenario
        The rig; its ``simulation.time_step_s`` [s] is the step.
    pose : array_like (k,)
        Platform pose, held at rest by its static-equilibrium forces.
    method : {"auto", "autodiff", "finite_difference"}
        ``auto`` uses Drake's ``Linearize`` (automatic differentiation) and
        falls back to central differences of the step where the step
        refuses AutoDiffXd.

    Returns
    -------
    PlantLinearisation
        Cylinder force [N] -> stroke speeds [m/s] and lengths [m].
    """
    if method not in ("auto", "autodiff", "finite_difference"):
        raise LinearisationError(
            f"method = {method!r}: must be 'auto', 'autodiff' or 'finite_difference'")
    check_supported(scenario)
    pose = check_pose(pose, scenario)
    rig = scenario.rig
    implicit, _ = _damping_split(scenario)
    diagram, model = _plant_diagram(scenario, implicit)
    context = diagram.CreateDefaultContext()
    plant_context = model.plant.GetMyMutableContextFromRoot(context)
    set_platform_state(model, plant_context, pose)
    force = static_equilibrium_forces(model, pose)
    constants = rig_actuator_constants(rig)
    command = holding_command(constants, force)
    if np.any(np.abs(command) >= constants.command_limit):
        i = int(np.argmax(np.abs(command)))
        raise LinearisationError(
            f"pose = {pose.tolist()!r}: holding it needs {command[i]:.2f} V on cylinder {i + 1}, "
            f"at or past rig.valve.command_limit_V = {constants.command_limit}; the valve "
            "saturates there and has no slope")
    diagram.get_input_port(0).FixValue(context, force)
    x0 = context.get_discrete_state_vector().CopyToVector()
    used = "autodiff" if method in ("auto", "autodiff") else "finite_difference"
    if used == "autodiff":
        try:
            linear = Linearize(diagram, context, equilibrium_check_tolerance=math.inf)
            a, b = linear.A(), linear.B()
        except RuntimeError:
            if method == "autodiff":
                raise
            used = "finite_difference"
    if used == "finite_difference":
        a, b = _finite_difference_step(diagram, context, force)
    residual = float(np.linalg.norm(
        diagram.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector() - x0))
    legs = rig.legs
    selector = model.stroke_selector()
    c = np.vstack([selector[legs:], selector[:legs]])
    phi = velocity_map(model, model.plant.CreateDefaultContext(), pose)
    a_s, b_s, c_s, fast = _rig_modes(a, b, c, phi, pose)
    dt = scenario.simulation.time_step_s
    names = dict(inputs=_labels("F", legs), outputs=_labels("v", legs) + _labels("l", legs))
    system = control.ss(a_s, b_s, c_s, np.zeros((2 * legs, legs)), dt, **names)
    return PlantLinearisation(pose, dt, system, force, command, used, residual, fast, implicit)


def valve_to_stroke(scenario: Scenario, plant: PlantLinearisation) -> control.StateSpace:
    """Valve command [V] -> stroke [m] at the plant step: the spool (exact
    first order), the steady law's force ``x_v / k2`` and the share of its
    damping the plant does not apply itself, fed back on the start-of-step
    speed, then the plant."""
    rig = scenario.rig
    c = rig_actuator_constants(rig)
    dt = plant.time_step
    decay = math.exp(-dt / c.spool_tau)
    legs = rig.legs
    eye = np.eye(legs)
    spool = control.ss(decay * eye, (1.0 - decay) * eye, np.diag(1.0 / c.k2), 0.0 * eye, dt)
    _, explicit = _damping_split(scenario)
    damping = np.hstack([np.diag(explicit), np.zeros((legs, legs))])
    damped = control.feedback(plant.system, damping)
    valve = control.series(spool, damped)[legs:, :]
    valve.set_inputs(_labels("u", legs))
    valve.set_outputs(_labels("l", legs))
    return valve


def _steps(duration: float, dt: float, what: str) -> int:
    n = duration / dt
    if abs(n - round(n)) > 1e-6:
        raise LinearisationError(f"{what} = {duration!r} s: must be a whole number of plant "
                                 f"steps ({dt} s)")
    return int(round(n))


def sample_with_delay(system: control.StateSpace, period: float,
                      delay: float) -> control.StateSpace:
    """``system`` (discrete, strictly proper) seen by a computer sampling its
    output every ``period`` [s] and holding each command from ``delay`` [s]
    after its sample until the next command arrives.

    The first ``m`` steps of each period still run on the previous command,
    ``m`` the first step at or after the command is due (the computer's work
    lands half a step before it): one state per input holds it.
    """
    dt = system.dt
    n = _steps(period, dt, "controller.sample_period_s")
    if not 0.0 <= delay < period:
        raise LinearisationError(
            f"controller.computation_delay_s = {delay!r}: must be in [0, {period}) s")
    m = int(math.ceil(delay / dt - 0.5 - 1e-9))
    a, b, c = system.A, system.B, system.C
    if np.any(system.D != 0.0):
        raise LinearisationError("sample_with_delay needs a strictly proper system")
    powers = [np.eye(a.shape[0])]
    for _ in range(n):
        powers.append(a @ powers[-1])
    # Inputs at steps j = 0..n-1 reach x[n] through a^(n-1-j) b.
    new = sum((powers[n - 1 - j] @ b for j in range(m, n)), np.zeros_like(b))
    old = sum((powers[n - 1 - j] @ b for j in range(m)), np.zeros_like(b))
    nx, nu = a.shape[0], b.shape[1]
    a_k = np.block([[powers[n], old], [np.zeros((nu, nx)), np.zeros((nu, nu))]])
    b_k = np.vstack([new, np.eye(nu)])
    c_k = np.hstack([c, np.zeros((c.shape[0], nu))])
    return control.ss(a_k, b_k, c_k, np.zeros((c.shape[0], nu)), period,
                      inputs=system.input_labels, outputs=system.output_labels)


def rig_linear_model(scenario: Scenario, pose, *, method: str = "auto") -> RigLinearModel:
    """:func:`linearize_plant`, :func:`valve_to_stroke` and
    :func:`sample_with_delay` at the controller's period and delay."""
    plant = linearize_plant(scenario, pose, method=method)
    valve = valve_to_stroke(scenario, plant)
    c = scenario.controller
    sampled = sample_with_delay(valve, c.sample_period_s, c.computation_delay_s)
    return RigLinearModel(plant, valve, sampled, c.sample_period_s, c.computation_delay_s)


def path_tangent(trajectory, rig, s: float) -> np.ndarray:
    """Unit tangent of the link-space path ``P_d(s)`` at path time ``s`` [s]."""
    _, derivative, _ = link_space_path(trajectory, rig)(np.array([float(s)]))
    derivative = np.asarray(derivative, float).reshape(-1)
    norm = np.linalg.norm(derivative)
    if not norm > 0.0:
        raise LinearisationError(f"path time = {s!r} s: the path stands still there; "
                                 "its tangent is undefined")
    return derivative / norm


def controller_model(scenario: Scenario, *, ccpm: bool, tangent=None, kp=None, kv=None,
                     kiv=None) -> control.StateSpace:
    """The variant's linear part, tracking error ``e`` [m] -> valve command [V],
    at the controller's period.

    ``u = k1 (K_p e + K_v E_r + K_iv int E_r)`` (eqs. 25, 29) with
    ``E_r = N N^T e``, ``N`` an orthonormal basis of the plane normal to the
    path's unit ``tangent`` (``I - t t^T = N N^T``). The integral runs over
    the samples before this one (forward Euler, as the CCPM block holds
    it) and only in that plane: the component along ``t`` never moves.
    Gains default to the scenario's: ``kp`` [1/s], ``kv`` [1/s], ``kiv``
    [1/s^2].
    """
    c = scenario.controller
    period = c.sample_period_s
    kp = c.kp_per_s if kp is None else kp
    k1 = np.diag(np.asarray(c.k1_V_per_mm_s, float) * 1e3)
    legs = k1.shape[0]
    names = dict(inputs=_labels("e", legs), outputs=_labels("u", legs))
    if not ccpm:
        return control.ss([], [], [], k1 * kp, period, **names)
    kv = c.ccpm.kv_per_s if kv is None else kv
    kiv = c.ccpm.kiv_per_s2 if kiv is None else kiv
    t = np.asarray(tangent, float).reshape(-1)
    if t.shape != (legs,):
        raise LinearisationError(f"tangent = {t.tolist()!r}: must have one entry per leg "
                                 f"({legs})")
    t = t / np.linalg.norm(t)
    normal = scipy.linalg.null_space(t[None, :])  # legs x (legs - 1)
    return control.ss(np.eye(legs - 1), period * normal.T, kiv * k1 @ normal,
                      k1 @ (kp * np.eye(legs) + kv * normal @ normal.T), period, **names)
