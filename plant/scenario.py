"""Scenario files: YAML loaded into :class:`hpm.plant.parameters.Scenario` and checked.

A scenario is checked before anything is built from it; each problem raises
:class:`ScenarioError` naming the file, the field, the value given and what is
allowed.
"""

from __future__ import annotations

import dataclasses as dc
import math
import typing
from pathlib import Path

import numpy as np
import yaml

from pydrake.common.yaml import yaml_load_typed

from hpm import data_path

from .parameters import CompressibleActuator, Scenario

__all__ = [
    "ScenarioError",
    "SCENARIO_DIR",
    "DEFAULT_SCENARIO",
    "load_scenario",
    "resolve_scenario_path",
    "validate_scenario",
    "check_document",
]

SCENARIO_DIR = data_path("scenarios")
DEFAULT_SCENARIO = SCENARIO_DIR / "paper.yaml"


class ScenarioError(ValueError):
    """A scenario that cannot be used: names the source, field, value and allowed range."""

    def __init__(self, source: str, field: str, value, allowed: str):
        self.source = source
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{source}: field '{field}' = {value!r}: {allowed}")


def resolve_scenario_path(name_or_path: str | Path | None) -> Path:
    """A path as given, or a bare name looked up in ``scenarios/`` (``paper``)."""
    if name_or_path is None:
        return DEFAULT_SCENARIO
    path = Path(name_or_path)
    if path.exists():
        return path
    candidate = SCENARIO_DIR / f"{name_or_path}.yaml"
    if candidate.exists():
        return candidate
    raise ScenarioError(str(name_or_path), "scenario", str(name_or_path),
                        f"no such file; give a path or one of "
                        f"{sorted(p.stem for p in SCENARIO_DIR.glob('*.yaml'))}")


def load_scenario(name_or_path: str | Path | None = None) -> Scenario:
    """Load and check a scenario file (default ``scenarios/paper.yaml``)."""
    path = resolve_scenario_path(name_or_path)
    source = str(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ScenarioError(source, "scenario", source, f"cannot be read ({err.strerror})") from None
    try:
        document = yaml.load(text, Loader=_TaggedLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "the document"
        raise ScenarioError(source, "document", where, f"is not valid YAML "
                            f"({getattr(err, 'problem', err)})") from None
    if document is None:
        document = {}
    check_document(document, Scenario, source)
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text)
    except Exception as err:  # Drake's loader raises RuntimeError/ValueError/TypeError
        raise _translate_yaml_error(source, err) from None
    if not scenario.name:
        scenario = dc.replace(scenario, name=path.stem)
    validate_scenario(scenario, source)
    return scenario


class Tagged(dict):
    """A mapping under a YAML tag (``!CompressibleActuator {...}``): the
    choice of a typed union field, as Drake's loader reads it."""

    def __init__(self, tag: str, mapping: dict):
        super().__init__(mapping)
        self.tag = tag


class _TaggedLoader(yaml.SafeLoader):
    pass


_TaggedLoader.add_multi_constructor(
    "!", lambda loader, suffix, node: Tagged(suffix, loader.construct_mapping(node, deep=True)
                                             if isinstance(node, yaml.MappingNode) else {}))


def _union_choice(tp, value, source: str, path: str):
    """The dataclass of union ``tp`` that ``value`` (tagged or not) chooses."""
    options = typing.get_args(tp)
    if not isinstance(value, Tagged):
        return options[0]
    for option in options:
        if option.__name__ == value.tag:
            return option
    raise ScenarioError(source, path, f"!{value.tag}", f"must be tagged one of "
                        f"{['!' + o.__name__ for o in options]}")


def _translate_yaml_error(source: str, err: Exception) -> ScenarioError:
    message = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    field = "document"
    if "were unknown to the schema" in message:
        # "The fields ['rr'] were unknown to the schema"
        start, end = message.find("["), message.find("]")
        field = message[start + 1:end].strip("'\" ") if start >= 0 else field
        return ScenarioError(source, field, "(present)", "unknown key; check the spelling "
                             "against plant/parameters.py")
    return ScenarioError(source, field, message, "the document must match the Scenario "
                         "schema in plant/parameters.py (types and nesting)")


def _type_name(tp) -> str:
    return {float: "a number", int: "a whole number", str: "a string", bool: "true or false"}.get(
        tp, getattr(tp, "__name__", str(tp)))


def check_document(document, schema, source: str, prefix: str = "") -> None:
    """Check a parsed YAML document against a dataclass schema: every key
    known, every value of its field's type (before Drake's loader, whose
    messages do not name the field)."""
    where = prefix.rstrip(".") or "document"
    if not isinstance(document, dict):
        raise ScenarioError(source, where, document, f"must be a mapping of the fields of "
                            f"{schema.__name__}")
    fields = {f.name: f for f in dc.fields(schema)}
    hints = typing.get_type_hints(schema)
    for key, value in document.items():
        path = f"{prefix}{key}"
        if key not in fields:
            raise ScenarioError(source, path, value, f"unknown key; {schema.__name__} has "
                                f"{sorted(fields)}")
        tp = hints[key]
        if typing.get_origin(tp) is typing.Union and all(map(dc.is_dataclass,
                                                             typing.get_args(tp))):
            check_document(value, _union_choice(tp, value, source, path), source, f"{path}.")
        elif dc.is_dataclass(tp):
            check_document(value, tp, source, f"{path}.")
        elif typing.get_origin(tp) is list:
            (item,) = typing.get_args(tp)
            if not isinstance(value, list) or not all(_is(v, item) for v in value):
                raise ScenarioError(source, path, value, f"must be a list of {_type_name(item)}s")
        elif not _is(value, tp):
            raise ScenarioError(source, path, value, f"must be {_type_name(tp)}")


def _is(value, tp) -> bool:
    if tp is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, tp)


def _checks(s: Scenario):
    """(field, value, ok, allowed) for every constraint a usable scenario meets."""
    g, rig, c = s.rig.geometry, s.rig, s.controller
    positive = "must be a finite number > 0"
    nonneg = "must be a finite number >= 0"

    def fin(x):
        return isinstance(x, (int, float)) and math.isfinite(x)

    def pos(x):
        return fin(x) and x > 0

    def non(x):
        return fin(x) and x >= 0

    yield "rig.geometry.radius_m", g.radius_m, pos(g.radius_m), positive
    yield ("rig.geometry.joint_angles_rad", g.joint_angles_rad,
           len(g.joint_angles_rad) == 3 and all(fin(a) for a in g.joint_angles_rad),
           "must be 3 finite angles [rad]")
    yield "rig.geometry.min_length_m", g.min_length_m, pos(g.min_length_m), positive
    yield ("rig.geometry.max_length_m", g.max_length_m,
           fin(g.max_length_m) and fin(g.min_length_m) and g.max_length_m > g.min_length_m,
           f"must be > rig.geometry.min_length_m = {g.min_length_m}")
    yield ("rig.geometry.min_abs_det_jacobian", g.min_abs_det_jacobian,
           non(g.min_abs_det_jacobian), nonneg)
    for name in ("mass_kg", "ixx_kg_m2", "iyy_kg_m2", "izz_kg_m2", "thickness_m"):
        value = getattr(rig.platform, name)
        yield f"rig.platform.{name}", value, pos(value), positive
    p = rig.platform
    if pos(p.ixx_kg_m2) and pos(p.iyy_kg_m2) and pos(p.izz_kg_m2):
        tri = (p.ixx_kg_m2 + p.iyy_kg_m2 >= p.izz_kg_m2 and p.iyy_kg_m2 + p.izz_kg_m2 >= p.ixx_kg_m2
               and p.izz_kg_m2 + p.ixx_kg_m2 >= p.iyy_kg_m2)
        yield ("rig.platform.izz_kg_m2", p.izz_kg_m2, tri,
               "principal moments must satisfy the triangle inequality")
    yield "rig.payload.mass_kg", rig.payload.mass_kg, non(rig.payload.mass_kg), nonneg
    yield "rig.payload.com_height_m", rig.payload.com_height_m, fin(rig.payload.com_height_m), \
        "must be a finite number [m]"
    yield ("rig.payload.size_m", rig.payload.size_m,
           len(rig.payload.size_m) == 3 and all(pos(x) for x in rig.payload.size_m),
           "must be 3 numbers > 0 [m]")
    for f in dc.fields(rig.leg):
        value = getattr(rig.leg, f.name)
        yield f"rig.leg.{f.name}", value, pos(value), positive
    yield ("rig.support.counterbalance_force_N", rig.support.counterbalance_force_N,
           fin(rig.support.counterbalance_force_N), "must be a finite number [N]")
    v = rig.valve
    for name, values in (("rig.valve.k1_V_per_mm_s", v.k1_V_per_mm_s),
                         ("rig.valve.k2_V_per_N", v.k2_V_per_N),
                         ("controller.k1_V_per_mm_s", c.k1_V_per_mm_s),
                         ("controller.k2_V_per_N", c.k2_V_per_N)):
        yield name, values, len(values) == 3 and all(pos(x) for x in values), \
            "must be 3 numbers > 0, one per cylinder"
    yield "rig.valve.command_limit_V", v.command_limit_V, pos(v.command_limit_V), positive
    yield "rig.valve.bandwidth_hz", v.bandwidth_hz, pos(v.bandwidth_hz), positive
    yield ("rig.valve.dead_zone_V", v.dead_zone_V,
           non(v.dead_zone_V) and v.dead_zone_V < v.command_limit_V,
           f"must be >= 0 and < rig.valve.command_limit_V = {v.command_limit_V}")
    cyl = rig.cylinder
    for name in ("bore_m", "supply_pressure_Pa"):
        value = getattr(cyl, name)
        yield f"rig.cylinder.{name}", value, pos(value), positive
    act = rig.actuator
    if isinstance(act, CompressibleActuator):
        for name in ("bulk_modulus_Pa", "hose_volume_m3"):
            value = getattr(act, name)
            yield f"rig.actuator.{name}", value, pos(value), positive
        yield ("rig.actuator.leakage_share", act.leakage_share,
               fin(act.leakage_share) and 0 <= act.leakage_share < 1, "must be in [0, 1)")
    else:
        share = act.implicit_damping_share
        yield ("rig.actuator.implicit_damping_share", share,
               fin(share) and 0.0 <= share <= 1.0, "must be in [0, 1]")
    fr = rig.friction
    yield "rig.friction.coulomb_N", fr.coulomb_N, non(fr.coulomb_N), nonneg
    yield "rig.friction.viscous_N_s_per_m", fr.viscous_N_s_per_m, non(fr.viscous_N_s_per_m), nonneg
    yield ("rig.friction.stiction_speed_m_per_s", fr.stiction_speed_m_per_s,
           pos(fr.stiction_speed_m_per_s), positive)
    se = rig.sensors
    yield "rig.sensors.sample_period_s", se.sample_period_s, pos(se.sample_period_s), positive
    yield "rig.sensors.quantization_m", se.quantization_m, non(se.quantization_m), nonneg
    yield "rig.sensors.noise_std_m", se.noise_std_m, non(se.noise_std_m), nonneg
    yield "rig.sensors.seed", se.seed, isinstance(se.seed, int) and se.seed >= 0, \
        "must be an integer >= 0"
    yield "controller.sample_period_s", c.sample_period_s, pos(c.sample_period_s), positive
    yield "controller.kp_per_s", c.kp_per_s, pos(c.kp_per_s), positive
    yield ("controller.mass_estimate_factor", c.mass_estimate_factor,
           pos(c.mass_estimate_factor), positive)
    yield "controller.ccpm.kv_per_s", c.ccpm.kv_per_s, non(c.ccpm.kv_per_s), nonneg
    yield "controller.ccpm.kiv_per_s2", c.ccpm.kiv_per_s2, non(c.ccpm.kiv_per_s2), nonneg
    yield ("controller.ccpm.integral_limit_m_s", c.ccpm.integral_limit_m_s,
           pos(c.ccpm.integral_limit_m_s), positive)
    yield ("controller.ccpm.contour_window_s", c.ccpm.contour_window_s,
           pos(c.ccpm.contour_window_s), positive)
    sim = s.simulation
    yield "simulation.time_step_s", sim.time_step_s, \
        pos(sim.time_step_s) and sim.time_step_s <= 0.01, "must be > 0 and <= 0.01 s"
    if pos(sim.time_step_s) and sim.time_step_s <= 0.01 and pos(c.sample_period_s):
        delay = c.computation_delay_s
        ratio = delay / sim.time_step_s if fin(delay) else -1.0
        yield ("controller.computation_delay_s", delay,
               fin(delay) and abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 2
               and delay < c.sample_period_s,
               f"must be a whole multiple (>= 2) of simulation.time_step_s = {sim.time_step_s} "
               f"and < controller.sample_period_s = {c.sample_period_s}")
    yield "simulation.duration_s", sim.duration_s, pos(sim.duration_s), positive
    yield ("simulation.max_constraint_gap_m", sim.max_constraint_gap_m,
           pos(sim.max_constraint_gap_m), positive)
    yield ("simulation.guard_interval_s", sim.guard_interval_s, pos(sim.guard_interval_s),
           positive)
    if pos(sim.time_step_s):
        for name, period in (("controller.sample_period_s", c.sample_period_s),
                             ("rig.sensors.sample_period_s", se.sample_period_s)):
            if pos(period):
                ratio = period / sim.time_step_s
                whole = abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1
                yield (name, period, whole,
                       f"must be a whole multiple of simulation.time_step_s = {sim.time_step_s}")
                if whole:
                    yield (name, period, _on_step_grid(period, sim.time_step_s, round(ratio)),
                           f"must put every sample instant k * {period} on the plant step grid "
                           f"(k * {round(ratio)}) * {sim.time_step_s} exactly in floating point, "
                           f"as 0.01 s does with steps of 2, 1, 0.5 or 0.25 ms")


def _on_step_grid(period: float, time_step: float, ratio: int, samples: int = 100_001) -> bool:
    """Drake times periodic events as ``k * period``: a sample instant one
    rounding error after the plant step it should share is handled after that
    step, and reads the state a step late. Checked over 1000 s at 100 Hz."""
    k = np.arange(samples, dtype=float)
    return bool(np.all(k * period == (k * ratio) * time_step))


def validate_scenario(scenario: Scenario, source: str = "<scenario>") -> Scenario:
    """Raise :class:`ScenarioError` on the first field that is not usable."""
    for field, value, ok, allowed in _checks(scenario):
        if not ok:
            raise ScenarioError(source, field, value, allowed)
    return scenario
