"""Scenarios: YAML loaded into :class:`hpm.plant.parameters.Scenario` and checked.

A scenario is checked before anything is built from it; each problem raises
:class:`~hpm.plant.errors.ScenarioError` naming the file, the field, the
value given and what is allowed. Files are read by :mod:`hpm.plant.files`.
Each field's allowed range is declared beside it in
:mod:`hpm.plant.parameters`.

Overrides by dotted key (``rig.friction.coulomb_N=15``,
``controller.k1_V_per_mm_s[0]=0.021``) are another document laid on the
file's before it is checked (:func:`apply_overrides`), so a value set from
the command line or by a sweep gets the same checks and messages as one
written in the file.
"""

from __future__ import annotations

import copy
import dataclasses as dc
import re
import types
import typing
from pathlib import Path

import numpy as np

from hpm import data_path

from .errors import ScenarioError, excerpt
from .files import Tagged, load_yaml_text, read_yaml_file, resolve_data_file
from .loads import calibration_loads, stall_force
from .parameters import (CircleGeometry, Geometry, GeometryModel, OrificeActuator, PointGeometry,
                         Scenario, SteadyActuator, per_leg)
from .ranges import field_range, field_unit
from .valves import linear_valve

__all__ = [
    "SCENARIO_DIR",
    "DEFAULT_SCENARIO",
    "load_scenario",
    "load_scenario_document",
    "resolve_scenario_path",
    "scenario_from_document",
    "validate_scenario",
    "validate_duration",
    "check_document",
    "check_section",
    "with_changes",
    "scenario_document",
    "parse_key",
    "parse_assignment",
    "apply_overrides",
    "base_value",
    "field_type",
]

SCENARIO_DIR = data_path("scenarios")
DEFAULT_SCENARIO = SCENARIO_DIR / "paper.yaml"


def resolve_scenario_path(name_or_path: str | Path | None, *, here: Path | None = None) -> Path:
    """A path as given (or relative to ``here``), or a bare name looked up in
    ``scenarios/`` (``paper``); None is the default scenario."""
    if name_or_path is None:
        return DEFAULT_SCENARIO
    return resolve_data_file(name_or_path, SCENARIO_DIR, "scenario", error=ScenarioError,
                             here=here)


def _union_choice(tp, value, source: str, path: str):
    """The dataclass of the union ``tp`` that ``value`` chooses: by its tag,
    or the union's first when untagged."""
    options = typing.get_args(tp)
    if not isinstance(value, Tagged):
        return options[0]
    for option in options:
        if option.__name__ == value.tag:
            return option
    raise ScenarioError(source, path, f"!{excerpt(value.tag, 40)}", f"must be tagged one of "
                        f"{['!' + o.__name__ for o in options]}")


def _is_dataclass_union(tp) -> bool:
    return typing.get_origin(tp) is typing.Union and all(map(dc.is_dataclass,
                                                             typing.get_args(tp)))


def _is_number_or_list(tp) -> bool:
    """A :data:`~hpm.plant.parameters.PerLeg` field: a list of numbers or one number."""
    return typing.get_origin(tp) is types.UnionType and set(typing.get_args(tp)) == {
        list[float], float}


def _is_points(tp) -> bool:
    """A :data:`~hpm.plant.parameters.Points` field: rows of numbers."""
    return tp == list[list[float]]


def _document_legs(document) -> int:
    """The number of legs a (maybe unchecked) scenario document's geometry
    has: the length of the list that lays its legs out, or the default's."""
    rig = document.get("rig") if isinstance(document, dict) else None
    geometry = rig.get("geometry") if isinstance(rig, dict) else None
    schema = Geometry
    if isinstance(geometry, Tagged):
        schema = next((g for g in typing.get_args(GeometryModel) if g.__name__ == geometry.tag),
                      Geometry)
    default = schema()
    name = {Geometry: "joint_angles_rad", CircleGeometry: "base_angles_deg",
            PointGeometry: "base_points_m"}[schema]
    given = geometry.get(name) if isinstance(geometry, dict) else None
    return len(given) if isinstance(given, list) and given else default.legs



def load_scenario(name_or_path: str | Path | None = None, overrides=()) -> Scenario:
    """Load and check a scenario file (default ``scenarios/paper.yaml``).

    Parameters
    ----------
    name_or_path
        A path, or the stem of a file in ``scenarios/`` (``"realistic"``).
    overrides
        ``{"rig.friction.coulomb_N": 15.0}`` or pairs, set in the file's
        document before it is checked (:func:`apply_overrides`).

    Returns
    -------
    Scenario
        Checked; its ``name`` is the file's stem when the file gives none.
    """
    document, path = load_scenario_document(name_or_path, overrides)
    if overrides:
        document = _noted(document, overrides)
    return scenario_from_document(document, str(path), default_name=path.stem)


def with_changes(scenario: Scenario, changes, source: str = "with_changes") -> Scenario:
    """``scenario`` with ``changes`` set, checked as a scenario file is: the
    one way to change a rig in Python (scenarios are frozen values).

    Parameters
    ----------
    scenario : Scenario
    changes : mapping or iterable of (key, value)
        Dotted keys as ``--set`` takes them (``{"rig.cylinder.bore_m": 0.03}``,
        ``{"controller.k1_V_per_mm_s[0]": 0.021}``), values in the units the
        key names.
    source : str
        What messages call the changes.

    Returns
    -------
    Scenario
        A new scenario; its ``changes`` list the assignments after any it had.

    Raises
    ------
    ScenarioError
        Naming ``source``, the field, the value and what is allowed, exactly
        as the same value in a scenario file is refused.
    """
    document = apply_overrides(scenario_document(scenario), changes, source)
    return scenario_from_document(_noted(document, changes), source,
                                  default_name=scenario.name)


def scenario_document(obj) -> dict:
    """The plain document of a parameter dataclass (a :class:`Scenario` or
    any part of it): every field, a union's choice under its tag, lists and
    numbers as they are, so that :func:`scenario_from_document` gives it back
    equal. A field holding something else is kept as it is, for the checks
    to name."""
    document = {}
    for f in dc.fields(obj):
        value = getattr(obj, f.name)
        if dc.is_dataclass(value) and not isinstance(value, type):
            inner = scenario_document(value)
            document[f.name] = (Tagged(type(value).__name__, inner)
                                if _is_dataclass_union(typing.get_type_hints(type(obj))[f.name])
                                else inner)
        else:
            document[f.name] = copy.deepcopy(value)
    return document


def _noted(document: dict, changes) -> dict:
    """``document`` with ``changes`` appended to its ``changes`` list."""
    items = changes.items() if isinstance(changes, dict) else changes
    noted = [f"{key}={_brief(value)}" for key, value in items]
    document = dict(document or {})
    before = document.get("changes", [])
    document["changes"] = (list(before) if isinstance(before, list) else before) + noted
    return document


def _brief(value) -> str:
    """A value as an assignment shows it: ``40``, ``[0.02, 0.019]``, ``!OrificeActuator``."""
    if isinstance(value, Tagged):
        return f"!{value.tag}" + (f" {excerpt(dict(value), 300)}" if value else "")
    return excerpt(value, 400) if not isinstance(value, (int, float, str)) else str(value)


def load_scenario_document(name_or_path: str | Path | None = None, overrides=(), *,
                           here: Path | None = None, source: str = "--set"):
    """A scenario file's plain document with ``overrides`` laid on it, not yet
    checked, and the file's path: ``(document, path)``. ``here`` is the
    folder of a file that names this one; ``source`` what the overrides'
    messages call them."""
    path = resolve_scenario_path(name_or_path, here=here)
    document = read_yaml_file(path, error=ScenarioError)
    if overrides:
        document = apply_overrides(document, overrides, f"{path} {source}")
    return document, path


def scenario_from_document(document, source: str, default_name: str = "") -> Scenario:
    """A checked :class:`Scenario` from plain data (``None`` or a mapping
    of the fields to change from the defaults)."""
    if document is None:
        document = {}
    check_document(document, Scenario, source)
    scenario = _build(Scenario, document)
    if not scenario.name:
        if not (default_name and re.fullmatch(field_range(_field(Scenario, "name")).pattern,
                                              default_name)):
            raise ScenarioError(source, "name", default_name,
                                "the file's stem is not a usable name; set 'name' to one of "
                                "letters, digits, '_', '.', '-'")
        scenario = dc.replace(scenario, name=default_name)
    return validate_scenario(scenario, source)



def _field(schema, name: str) -> dc.Field:
    return next(f for f in dc.fields(schema) if f.name == name)


def _build(schema, document: dict):
    """``schema`` with the defaults replaced by the (checked) document's values."""
    hints = typing.get_type_hints(schema)
    values = {}
    for key, value in document.items():
        tp = hints[key]
        if _is_dataclass_union(tp):
            values[key] = _build(_union_choice(tp, value, "", key), value)
        elif dc.is_dataclass(tp):
            values[key] = _build(tp, value)
        elif _is_number_or_list(tp):
            values[key] = [float(v) for v in value] if isinstance(value, list) else float(value)
        elif _is_points(tp):
            values[key] = [[float(v) for v in row] for row in value]
        elif typing.get_origin(tp) is list:
            (item,) = typing.get_args(tp)
            values[key] = [item(v) for v in value]
        else:
            values[key] = tp(value)
    return schema(**values)


def _type_name(tp) -> str:
    return {float: "a number", int: "a whole number", str: "a string", bool: "true or false"}.get(
        tp, getattr(tp, "__name__", str(tp)))


def check_document(document, schema, source: str, prefix: str = "") -> None:
    """Check a parsed YAML document against a dataclass schema: every key
    known, every value of its field's type."""
    where = prefix.rstrip(".") or "document"
    if not isinstance(document, dict):
        raise ScenarioError(source, where, document, f"must be a mapping of the fields of "
                            f"{schema.__name__}")
    fields = {f.name: f for f in dc.fields(schema)}
    hints = typing.get_type_hints(schema)
    for key, value in document.items():
        path = f"{prefix}{key}"
        if key not in fields:
            raise ScenarioError(source, excerpt(path, 80), value,
                                f"unknown key; {schema.__name__} has {sorted(fields)}")
        tp = hints[key]
        if _is_dataclass_union(tp):
            check_document(value, _union_choice(tp, value, source, path), source, f"{path}.")
        elif dc.is_dataclass(tp):
            check_document(value, tp, source, f"{path}.")
        elif _is_number_or_list(tp):
            if not (_is(value, float) or isinstance(value, list)
                    and all(_is(v, float) for v in value)):
                raise ScenarioError(source, path, value, "must be a number or a list of numbers")
        elif _is_points(tp):
            if not (isinstance(value, list) and all(
                    isinstance(row, list) and all(_is(v, float) for v in row) for row in value)):
                raise ScenarioError(source, path, value, "must be a list of points, each a list "
                                    "of numbers [x, y, z]")
        elif typing.get_origin(tp) is list:
            (item,) = typing.get_args(tp)
            if not isinstance(value, list) or not all(_is(v, item) for v in value):
                raise ScenarioError(source, path, value, f"must be a list of "
                                    f"{_type_name(item).removeprefix('a ')}s")
        elif not _is(value, tp):
            raise ScenarioError(source, path, value, f"must be {_type_name(tp)}")


def _is(value, tp) -> bool:
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        try:
            float(value)
        except OverflowError:  # an integer beyond any float
            return False
        return True
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, tp)


def _ranged_fields(obj, prefix: str = ""):
    """(path, value, field) of every field with a declared range."""
    for f in dc.fields(obj):
        value = getattr(obj, f.name)
        if dc.is_dataclass(value):
            yield from _ranged_fields(value, f"{prefix}{f.name}.")
        elif field_range(f) is not None:
            yield f"{prefix}{f.name}", value, f


def _resolver(scenario: Scenario):
    def resolve(path: str) -> float:
        value = scenario
        for part in path.split("."):
            value = getattr(value, part)
        return value

    return resolve


def _range_checks(scenario: Scenario):
    """Each field against its declared range: fields bounded by numbers
    first, then those bounded by other fields (which are valid by then)."""
    resolve = _resolver(scenario)
    ranged = list(_ranged_fields(scenario))
    relative = [item for item in ranged
                if isinstance(field_range(item[2]).low, str)
                or isinstance(field_range(item[2]).high, str)]
    for path, value, f in [i for i in ranged if i not in relative] + relative:
        rng = field_range(f)
        ok = rng.admits_value(value, resolve)
        if f.type in ("int", int) and ok:
            ok = isinstance(value, int) and not isinstance(value, bool)
        yield path, value, ok, rng.describe(field_unit(f), resolve)


def _checks(s: Scenario):
    """(field, value, ok, allowed) for every constraint a usable scenario
    meets: the declared ranges, then the relations between fields."""
    yield from _leg_count_checks(s.rig)
    yield from _range_checks(s)
    p, c, sim = s.rig.platform, s.controller, s.simulation
    inertia = np.array([[p.ixx_kg_m2, p.ixy_kg_m2, p.ixz_kg_m2],
                        [p.ixy_kg_m2, p.iyy_kg_m2, p.iyz_kg_m2],
                        [p.ixz_kg_m2, p.iyz_kg_m2, p.izz_kg_m2]])
    moments = np.linalg.eigvalsh(inertia)
    tri = bool(moments[0] > 0 and moments[0] + moments[1] >= moments[2] * (1 - 1e-12))
    yield ("rig.platform.izz_kg_m2", p.izz_kg_m2, tri,
           "principal moments must satisfy the triangle inequality")
    yield from _layout_checks(s.rig)
    yield from _orifice_checks(s)
    yield from _explicit_damping_checks(s)
    delay = c.computation_delay_s
    ratio = delay / sim.time_step_s
    yield ("controller.computation_delay_s", delay,
           abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 2,
           f"must be a whole multiple (>= 2) of simulation.time_step_s = {sim.time_step_s} "
           f"and < controller.sample_period_s = {c.sample_period_s}")
    for name, period in (("controller.sample_period_s", c.sample_period_s),
                         ("rig.sensors.sample_period_s", s.rig.sensors.sample_period_s)):
        ratio = period / sim.time_step_s
        whole = abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1
        yield (name, period, whole,
               f"must be a whole multiple of simulation.time_step_s = {sim.time_step_s}")
        if whole:
            yield (name, period, _on_step_grid(period, sim.time_step_s, round(ratio)),
                   f"must put every sample instant k * {period} on the plant step grid "
                   f"(k * {round(ratio)}) * {sim.time_step_s} exactly in floating point, "
                   f"as 0.01 s does with steps of 2, 1, 0.5 or 0.25 ms")


def _layout_field(rig) -> str:
    """The field that lays the legs out (where a wrong count is named)."""
    return "rig.geometry." + {Geometry: "joint_angles_rad", CircleGeometry: "base_angles_deg",
                              PointGeometry: "base_points_m"}[type(rig.geometry)]


def _leg_count_checks(rig):
    """At least three legs, as many as the support leaves coordinates."""
    legs, field = rig.legs, _layout_field(rig)
    yield field, legs, legs >= 3, "must lay out at least 3 legs"
    names = ", ".join(rig.coordinates)
    support = ("the paper's support (a vertical slider and a gimbal)"
               if type(rig.support).__name__ == "Support" else "a free platform (!NoSupport)")
    yield (field, legs, len(rig.coordinates) == legs,
           f"lays out {legs} legs, where rig.support, {support}, leaves {len(rig.coordinates)} "
           f"coordinates ({names}): one leg each")


# Two joints nearer than this are one joint: legs must not share one.
_JOINT_SPACING_M = 1e-3


def _layout_checks(rig):
    """Joints apart, universal axes usable, every leg within its stroke at
    home, the home pose away from a singularity."""
    from .kinematics import Mechanism, inverse_kinematics, leg_vectors, singularity

    m = Mechanism(rig)
    field = _layout_field(rig)
    for name, points in (("base", m.base), ("platform", m.platform)):
        gaps = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
        gaps[np.diag_indices(len(points))] = np.inf
        i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
        yield (field if name == "base" or isinstance(rig.geometry, Geometry) else
               field.replace("base", "platform"), excerpt(np.round(points, 4).tolist(), 60),
               bool(gaps[i, j] >= _JOINT_SPACING_M),
               f"legs {min(i, j) + 1} and {max(i, j) + 1} share a {name} joint "
               f"({gaps[i, j] * 1e3:.3g} mm apart; joints must be at least "
               f"{_JOINT_SPACING_M * 1e3:g} mm apart)")
    _, legs = leg_vectors(m.home, m)
    given = np.array(rig.geometry.universal_axes, float).reshape(-1, 3)
    for i, axis in enumerate(given):
        norm = np.linalg.norm(axis)
        across = np.linalg.norm(np.cross(axis, legs[i])) / (norm * np.linalg.norm(legs[i])) \
            if norm > 0 else 0.0
        yield (f"rig.geometry.universal_axes[{i}]", axis.tolist(), bool(across > 0.05),
               "must be a direction at least 3 degrees away from the leg at home")
    lengths = inverse_kinematics(m.home, m)
    outside = np.flatnonzero((lengths < m.min_lengths) | (lengths > m.max_lengths))
    k = int(outside[0]) if outside.size else 0
    yield ("rig.support.home_pose", rig.support.home_pose, outside.size == 0,
           f"puts leg {k + 1} at {lengths[k]:.4f} m, outside its stroke "
           f"[{m.min_lengths[k]:g}, {m.max_lengths[k]:g}] m")
    bad, value, text = singularity(m.home, m)
    yield "rig.support.home_pose", rig.support.home_pose, not bool(bad), f"is singular: {text(value)}"


def _explicit_damping_checks(s: Scenario):
    """The steady law's damping ``k1 / k2 + b`` the plant does not take
    implicitly acts on the speed the step starts from: on a leg's rod (the
    lightest body on its stroke) that explicit step is stable only while
    ``share x damping x step / rod mass`` stays below 2; at most 1 is
    allowed, the rest must be implicit."""
    rig = s.rig
    if not isinstance(rig.actuator, SteadyActuator):
        return
    legs = rig.legs
    law = linear_valve(rig.valve, rig.cylinder, legs)
    if len(law.k1) != legs or len(law.k2) != legs:
        return  # refused already, by the lists' lengths
    coulomb = np.any(np.asarray(per_leg(rig.friction.coulomb_N, legs)) > 0.0)
    # With Coulomb friction the law is not linear in the speed: all of it is explicit.
    explicit = 1.0 if coulomb else 1.0 - rig.actuator.implicit_damping_share
    damping = law.k1 / law.k2 + np.asarray(per_leg(rig.friction.viscous_N_s_per_m, legs))
    rods = np.asarray(per_leg(rig.leg.piston_mass_kg, legs))
    ratio = explicit * damping * s.simulation.time_step_s / rods
    k = int(np.argmax(ratio))
    needed = 1.0 - rods[k] / (damping[k] * s.simulation.time_step_s)
    yield ("rig.actuator.implicit_damping_share", rig.actuator.implicit_damping_share,
           bool(ratio[k] <= 1.0),
           f"leaves {explicit * damping[k]:.4g} N s/m of the valve law's damping (k1/k2 + "
           f"viscous) explicit on leg {k + 1}, whose {rods[k]:g} kg rod it drives unstable at "
           f"the {s.simulation.time_step_s:g} s step (share x damping x step / rod mass = "
           f"{ratio[k]:.3g}, at most 1 allowed): "
           + ("with rig.friction.coulomb_N > 0 none of it is implicit; the compressible or "
              "orifice model takes such a valve" if coulomb else
              f"it must be at least {needed:.3f}"))


def _orifice_checks(s: Scenario):
    """The orifice law's constants come from calibration loads that must lie
    inside the valve's stall force ``A_p P_s``."""
    rig = s.rig
    if not isinstance(rig.actuator, OrificeActuator):
        return
    # The loads are those the actuator's constants are derived from.
    loads, stall = calibration_loads(rig), stall_force(rig.cylinder)
    worst = float(np.max(np.abs(loads)))
    yield ("rig.actuator.calibration_payload_kg", rig.actuator.calibration_payload_kg,
           worst < stall,
           f"gives level holding loads up to {worst:.1f} N, which must stay below the "
           f"stall force A_p P_s = {stall:.1f} N of rig.cylinder (bore_m, supply_pressure_Pa)")


def _on_step_grid(period: float, time_step: float, ratio: int, samples: int = 100_001) -> bool:
    """Drake times periodic events as ``k * period``: a sample instant one
    rounding error after the plant step it should share is handled after that
    step, and reads the state a step late. Checked over 1000 s at 100 Hz."""
    k = np.arange(samples, dtype=float)
    return bool(np.all(k * period == (k * ratio) * time_step))


def validate_scenario(scenario: Scenario, source: str = "<scenario>") -> Scenario:
    """Raise :class:`ScenarioError` on the first field that is not usable:
    the same checks, and messages, as a scenario file gets, for a scenario
    however it was made (in Python with ``dataclasses.replace`` included)."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(source, "scenario", scenario, "must be a Scenario")
    check_document(scenario_document(scenario), Scenario, source)
    for field, value, ok, allowed in _checks(scenario):
        if not ok:
            raise ScenarioError(source, field, value, allowed)
    return scenario


def check_section(section, prefix: str, source: str = "<block>"):
    """A part of a scenario handed to a block on its own (``controller``,
    ``rig.sensors``): each field of its type and within the bounds that do
    not name another part of the scenario; raises :class:`ScenarioError`
    naming ``prefix.field``. Returns ``section``."""
    schema = type(section)
    check_document(scenario_document(section), schema, source, f"{prefix}.")
    for path, value, f in _ranged_fields(section, f"{prefix}."):
        rng = field_range(f)
        if isinstance(rng.low, str) or isinstance(rng.high, str):
            continue
        ok = rng.admits_value(value)
        if f.type in ("int", int) and ok:
            ok = isinstance(value, int) and not isinstance(value, bool)
        if not ok:
            raise ScenarioError(source, path, value, rng.describe(field_unit(f)))
    return section


def validate_duration(duration: float, scenario: Scenario, source: str = "--duration") -> float:
    """A run's duration [s]: at least one controller sample, at most the
    bound of ``simulation.duration_s``; raises :class:`ScenarioError`."""
    f = _field(type(scenario.simulation), "duration_s")
    rng = field_range(f)
    resolve = _resolver(scenario)
    if not rng.admits(duration, resolve):
        raise ScenarioError(source, "duration", duration,
                            rng.describe(field_unit(f), resolve)
                            + f" (scenario '{scenario.name}')")
    return float(duration)


# --- overrides by dotted key -------------------------------------------------------

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def parse_key(key: str, source: str = "--set") -> list[tuple[str, list[int]]]:
    """``"a.b[0]"`` -> ``[("a", []), ("b", [0])]``."""
    if not isinstance(key, str) or not key:
        raise ScenarioError(source, "key", key, "must be a dotted scenario key such as "
                     "rig.friction.coulomb_N or controller.k1_V_per_mm_s[0]")
    parts = []
    for segment in key.split("."):
        match = _SEGMENT.match(segment)
        if not match:
            raise ScenarioError(source, key, segment, "each part of a key must be a field name, "
                         "optionally followed by [index]")
        parts.append((match.group(1), [int(i) for i in re.findall(r"\d+", match.group(2))]))
    return parts


def parse_assignment(text: str, source: str = "--set") -> tuple[str, object]:
    """``"KEY=VALUE"`` -> ``(key, value)``; the value is read as YAML
    (``15``, ``compressible``, ``[0.02, 0.019, 0.02]``), and ``1e-3`` as a number."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ScenarioError(source, "--set", text, "must be KEY=VALUE, e.g. rig.friction.coulomb_N=15")
    key = key.strip()
    try:
        value = load_yaml_text(raw, source, error=ScenarioError) if raw.strip() else None
    except ScenarioError as err:
        raise ScenarioError(source, key, raw, err.allowed) from None
    if isinstance(value, str):
        try:  # a number however it is spelt
            value = float(value)
        except ValueError:
            pass
    parse_key(key, source)
    return key, value


def _walk(parts, key, value, source, document=None):
    """Yield (name, indices, field type, default, union member) for each part
    of ``key``; a field that is a union of dataclasses (``rig.actuator``) is
    entered as the member ``document`` holds there (by its tag), else the
    first that has the next part's field. A per-leg field's default is given
    as one value per leg of the document's rig (one number stands for all)."""
    schema, default = Scenario, Scenario()
    node = document if isinstance(document, dict) else {}
    legs = _document_legs(document)
    for depth, (name, indices) in enumerate(parts):
        if schema is None:
            prefix = ".".join(n for n, _ in parts[:depth])
            raise ScenarioError(source, key, value, f"'{prefix}' has no fields")
        fields = {f.name for f in dc.fields(schema)}
        where = ".".join(n for n, _ in parts[:depth + 1])
        if name not in fields:
            raise ScenarioError(source, where, value, f"unknown key; {schema.__name__} has "
                         f"{sorted(fields)}")
        tp = typing.get_type_hints(schema)[name]
        field_default = getattr(default, name)
        here = node.get(name) if isinstance(node, dict) else None
        if _is_number_or_list(tp) and indices:
            field_default = per_leg(field_default, legs)
        member = None
        if _is_dataclass_union(tp) and not indices and depth + 1 < len(parts):
            member = _member(tp, here, parts[depth + 1][0])
            if member is None:
                raise ScenarioError(source, key, value, f"unknown key; no choice of '{where}' "
                                    f"has a field '{parts[depth + 1][0]}'")
            if not isinstance(field_default, member):
                field_default = member()
        yield name, indices, tp, field_default, member
        node = here
        if indices:
            schema = None
        elif member is not None:
            schema, default = member, field_default
        elif dc.is_dataclass(tp):
            schema, default = tp, field_default
        else:
            schema = None


def _member(tp, node, following: str):
    """The choice of union ``tp`` a key enters: the one ``node`` is tagged
    with when that has the field ``following``, else the first that has it."""
    options = [m for m in typing.get_args(tp) if following in {f.name for f in dc.fields(m)}]
    if isinstance(node, Tagged):
        tagged = next((m for m in options if m.__name__ == node.tag), None)
        if tagged is not None:
            return tagged
    return options[0] if options else None


def base_value(document: dict, key: str, source: str = "<scenario>"):
    """The value ``key`` has in ``document``, or the schema's default where
    the document leaves it out."""
    parts = parse_key(key, source)
    node, value = document, None
    for name, indices, tp, field_default, _ in _walk(parts, key, "(read)", source, document):
        value = node.get(name, field_default) if isinstance(node, dict) else field_default
        if indices and _is_number_or_list(tp) and not isinstance(value, list):
            value = per_leg(value, _document_legs(document)) if _is_float(value) else value
        for i in indices:
            value = _index(value, i, key, "(read)", source)
        node = value
    if dc.is_dataclass(value):
        value = dc.asdict(value)
    return copy.deepcopy(value)


def field_type(key: str, source: str = "<scenario>"):
    """The type a value set at ``key`` must have: ``float`` for
    ``rig.friction.coulomb_N`` (one number for the three cylinders, or
    ``[1]`` for one) and for ``controller.k1_V_per_mm_s[0]``."""
    *_, (name, indices, tp, _, _) = _walk(parse_key(key, source), key, "(type)", source)
    if _is_number_or_list(tp):
        return float
    for _ in indices:
        args = typing.get_args(tp)
        tp = args[0] if args else object
    return tp


def _is_float(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _index(sequence, i, key, value, source):
    if not isinstance(sequence, list):
        raise ScenarioError(source, key, value, "an index needs a list field")
    if not 0 <= i < len(sequence):
        raise ScenarioError(source, key, value, f"index {i} out of range; the list has "
                     f"{len(sequence)} items")
    return sequence[i]


def apply_overrides(document: dict | None, overrides, source: str = "--set") -> dict:
    """A copy of a scenario's YAML document with overrides set.

    Parameters
    ----------
    document : dict or None
        The parsed scenario file (left unchanged); keys it leaves out take the
        defaults of :class:`~hpm.plant.parameters.Scenario`, so an index into
        a list the file omits starts from the default list.
    overrides : mapping or iterable of (key, value)
        ``"rig.friction.coulomb_N"`` -> 15.0, ``"controller.k1_V_per_mm_s[0]"``
        -> 0.021 (values in the units the key names).
    source : str
        Named in errors.

    Returns
    -------
    dict
        The new document. Its values are checked when it is loaded
        (:func:`~hpm.plant.scenario.scenario_from_document`), with the file's
        messages; a key or index that is not in the schema raises
        :class:`~hpm.plant.scenario.ScenarioError` here.
    """
    document = copy.deepcopy(document) if document is not None else {}
    items = overrides.items() if isinstance(overrides, dict) else overrides
    for key, value in items:
        parts = parse_key(key, source)
        walked = list(_walk(parts, key, value, source, document))
        node = document
        for depth, (name, indices, tp, field_default, member) in enumerate(walked):
            last = depth == len(walked) - 1
            if not isinstance(node, dict):
                raise ScenarioError(source, key, value, "the document does not have a mapping here")
            if not indices:
                if last:
                    node[name] = copy.deepcopy(value)
                elif member is not None and node.get(name) is None:
                    node = node.setdefault(name, Tagged(member.__name__, {}))
                else:
                    node = node.setdefault(name, {})
                continue
            sequence = node.get(name)
            if sequence is None:
                sequence = list(copy.deepcopy(field_default))
                node[name] = sequence
            elif _is_number_or_list(tp) and _is_float(sequence):
                # One number for every leg: set one of them.
                sequence = per_leg(sequence, _document_legs(document))
                node[name] = sequence
            for i in indices[:-1]:
                sequence = _index(sequence, i, key, value, source)
            _index(sequence, indices[-1], key, value, source)
            sequence[indices[-1]] = copy.deepcopy(value)
    return document

