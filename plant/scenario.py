"""Scenario files: YAML loaded into :class:`hpm.plant.parameters.Scenario` and checked.

A scenario is checked before anything is built from it; each problem raises
:class:`ScenarioError` naming the file, the field, the value given and what is
allowed. Files are read as a careful user would expect and a careless or
hostile one cannot abuse: regular files of at most :data:`MAX_FILE_BYTES`,
UTF-8, YAML 1.2 scalars (``7e8`` is a number, ``1:30`` a string), no
duplicate keys, bounded nesting and alias expansion. Each field's allowed
range is declared beside it in :mod:`hpm.plant.parameters`.
"""

from __future__ import annotations

import dataclasses as dc
import math
import os
import re
import stat
import types
import typing
from pathlib import Path

import numpy as np
import yaml

from hpm import data_path

from .parameters import Scenario
from .ranges import field_range, field_unit

__all__ = [
    "ScenarioError",
    "SCENARIO_DIR",
    "DEFAULT_SCENARIO",
    "MAX_FILE_BYTES",
    "load_scenario",
    "resolve_scenario_path",
    "read_text_file",
    "load_yaml_text",
    "scenario_from_document",
    "validate_scenario",
    "validate_duration",
    "check_document",
    "excerpt",
]

SCENARIO_DIR = data_path("scenarios")
DEFAULT_SCENARIO = SCENARIO_DIR / "paper.yaml"
# A full scenario is about 2 KiB; 256 KiB parses in well under a second.
MAX_FILE_BYTES = 256 * 1024
MAX_DEPTH = 32  # nesting of collections, aliases expanded
MAX_NODES = 20_000  # nodes of a document, aliases expanded
EXCERPT_CHARS = 60


def excerpt(value, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters; large or deep values are
    summarised without being printed whole."""
    if isinstance(value, (dict, list)) and len(value) > limit:
        return f"<{type(value).__name__} of {len(value)} items>"
    try:
        text = _short_repr(value)
    except RecursionError:
        return f"<deeply nested {type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _short_repr(value) -> str:
    import reprlib

    short = reprlib.Repr()
    short.maxlevel, short.maxdict, short.maxlist, short.maxstring = 3, 6, 6, EXCERPT_CHARS
    short.maxother = EXCERPT_CHARS
    return short.repr(value)


class ScenarioError(ValueError):
    """A scenario that cannot be used: names the source, field, value and allowed range."""

    def __init__(self, source: str, field: str, value, allowed: str):
        self.source = source
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{source}: field '{field}' = {excerpt(value)}: {allowed}")


def resolve_scenario_path(name_or_path: str | Path | None) -> Path:
    """A path as given, or a bare name looked up in ``scenarios/`` (``paper``)."""
    if name_or_path is None:
        return DEFAULT_SCENARIO
    path = Path(name_or_path)
    if path.exists() or path.is_symlink():
        return path
    if re.fullmatch(r"[A-Za-z0-9_.-]+", str(name_or_path)):
        candidate = SCENARIO_DIR / f"{name_or_path}.yaml"
        if candidate.exists():
            return candidate
    raise ScenarioError(str(name_or_path), "scenario", str(name_or_path),
                        f"no such file; give a path or one of "
                        f"{sorted(p.stem for p in SCENARIO_DIR.glob('*.yaml'))}")


def read_text_file(path: str | Path, field: str = "file",
                   max_bytes: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``.

    Parameters
    ----------
    path
        The file.
    field
        What messages call it (``file``, ``--trajectory``).
    max_bytes
        The largest size accepted [bytes].

    Returns
    -------
    str
        The text, without a UTF-8 byte-order mark.

    Raises
    ------
    ScenarioError
        For anything else: a folder, a device, a FIFO (opened without
        blocking), a larger file, bytes that are not UTF-8 (UTF-16 included).
    """
    source = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise ScenarioError(source, field, source, f"cannot be read ({err.strerror})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(source, field, source, "is not a regular file")
        if info.st_size > max_bytes:
            raise ScenarioError(source, field, f"{info.st_size} bytes",
                                f"is larger than the {max_bytes} bytes a scenario may have")
        chunks, size = [], 0
        while size <= max_bytes:
            chunk = os.read(fd, max_bytes + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as err:
        raise ScenarioError(source, field, source, f"cannot be read ({err.strerror})") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > max_bytes:
        raise ScenarioError(source, field, f"more than {max_bytes} bytes",
                            f"is larger than the {max_bytes} bytes a scenario may have")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(source, field, f"byte 0x{data[err.start]:02x} at offset {err.start}",
                            "is not UTF-8 text; save the file as UTF-8") from None
    return text.removeprefix("\ufeff")


class _Refused(Exception):
    """A document the loader will not expand: ``field`` and what is wrong."""

    def __init__(self, field: str, value, allowed: str):
        super().__init__(allowed)
        self.field, self.value, self.allowed = field, value, allowed


def _mark(node_or_mark) -> str:
    mark = getattr(node_or_mark, "start_mark", node_or_mark)
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark else "the document"


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with the YAML 1.2 core schema's scalars (``7e8``
    and ``1.0e10`` are numbers; no sexagesimal ``1:30``, no ``yes``/``on``
    booleans, no octal ``010``, no timestamps, no merge keys) and bounded
    nesting and size."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent, index):
        self._depth += 1
        self._nodes += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused("document", _mark(self.peek_event()),
                               f"nests deeper than {MAX_DEPTH} levels")
            if self._nodes > MAX_NODES:
                raise _Refused("document", _mark(self.peek_event()),
                               f"has more than {MAX_NODES} values")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_yaml_int(self, node):
        text = self.construct_scalar(node)
        try:
            if re.fullmatch(r"0o[0-7]+", text):
                return int(text[2:], 8)
            if re.fullmatch(r"0x[0-9a-fA-F]+", text):
                return int(text[2:], 16)
            return int(text, 10)
        except ValueError:
            raise yaml.constructor.ConstructorError(
                None, None, f"{excerpt(text)} is not an integer", node.start_mark) from None

    def construct_yaml_float(self, node):
        text = self.construct_scalar(node)
        special = {".inf": math.inf, "+.inf": math.inf, "-.inf": -math.inf, ".nan": math.nan}
        if text.lower() in special:
            return special[text.lower()]
        try:
            return float(text)
        except ValueError:
            raise yaml.constructor.ConstructorError(
                None, None, f"{excerpt(text)} is not a number", node.start_mark) from None

    def construct_yaml_bool(self, node):
        return self.construct_scalar(node).lower() == "true"


_Loader.yaml_implicit_resolvers = {}
for _tag, _pattern, _first in (
        ("bool", r"true|True|TRUE|false|False|FALSE", "tTfF"),
        ("int", r"[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+", "-+0123456789"),
        ("float", r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?"
                  r"|[-+]?\.(inf|Inf|INF)|\.(nan|NaN|NAN)", "-+.0123456789"),
        ("null", r"~|null|Null|NULL|", ["~", "n", "N", ""])):
    _Loader.add_implicit_resolver(f"tag:yaml.org,2002:{_tag}", re.compile(rf"^(?:{_pattern})$"),
                                  list(_first))
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_constructor("tag:yaml.org,2002:float", _Loader.construct_yaml_float)
_Loader.add_constructor("tag:yaml.org,2002:bool", _Loader.construct_yaml_bool)


def _inspect(root) -> None:
    """Refuse duplicate keys, self-reference and aliases that expand past
    :data:`MAX_DEPTH` or :data:`MAX_NODES` (a few hundred bytes of nested
    aliases can stand for gigabytes)."""
    memo, active = {}, set()

    def walk(node, depth, path):
        if depth > MAX_DEPTH:
            raise _Refused(path or "document", _mark(node),
                           f"nests deeper than {MAX_DEPTH} levels (aliases expanded)")
        key = id(node)
        if key in active:
            raise _Refused(path or "document", _mark(node), "an alias refers to its own node")
        if key in memo:
            size, height = memo[key]
            if depth + height > MAX_DEPTH:
                raise _Refused(path or "document", _mark(node),
                               f"nests deeper than {MAX_DEPTH} levels (aliases expanded)")
            return size, height
        active.add(key)
        size, height = 1, 0
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, value_node in node.value:
                name = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
                child = f"{path}.{name}" if path and name is not None else (name or path)
                if name is not None:
                    if name in seen:
                        raise _Refused(child, _mark(key_node), "duplicate key; give each key once")
                    seen.add(name)
                for part in (key_node, value_node):
                    s, h = walk(part, depth + 1, child)
                    size, height = size + s, max(height, h + 1)
                    if size > MAX_NODES:
                        raise _Refused(path or "document", _mark(node),
                                       f"expands to more than {MAX_NODES} values (aliases)")
        elif isinstance(node, yaml.SequenceNode):
            for k, item in enumerate(node.value):
                s, h = walk(item, depth + 1, f"{path}[{k}]")
                size, height = size + s, max(height, h + 1)
                if size > MAX_NODES:
                    raise _Refused(path or "document", _mark(node),
                                   f"expands to more than {MAX_NODES} values (aliases)")
        active.discard(key)
        memo[key] = (size, height)
        return size, height

    walk(root, 0, "")


class Tagged(dict):
    """A mapping under a YAML tag (``!CompressibleActuator {...}``): the
    choice of a field that is a union of dataclasses, as Drake's YAML reads
    one (``yaml_dump_typed`` writes it so)."""

    def __init__(self, tag: str, mapping=()):
        super().__init__(mapping)
        self.tag = tag


def _construct_tagged(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        return Tagged(suffix, loader.construct_mapping(node, deep=True))
    if isinstance(node, yaml.ScalarNode) and node.value == "":
        return Tagged(suffix)
    raise _Refused("document", _mark(node), f"!{excerpt(suffix, 40)} must tag a mapping")


_Loader.add_multi_constructor("!", _construct_tagged)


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
    """A :data:`~hpm.plant.parameters.PerCylinder` field: a list of numbers or one number."""
    return typing.get_origin(tp) is types.UnionType and set(typing.get_args(tp)) == {
        list[float], float}


def load_yaml_text(text: str, source: str = "<text>"):
    """Plain Python data (dicts, lists, numbers, strings) from YAML ``text``.

    Parameters
    ----------
    text
        One YAML document: YAML 1.2 core scalars, no duplicate keys, nesting
        and alias expansion within :data:`MAX_DEPTH` and :data:`MAX_NODES`.
    source
        What messages call the text (a file name, ``--set``).

    Returns
    -------
    object
        The data; ``None`` for an empty document (or only comments).

    Raises
    ------
    ScenarioError
        Naming ``source``, the field or position, and what is wrong.
    """
    try:
        loader = _Loader(text)
    except yaml.YAMLError as err:  # a character YAML does not allow
        raise ScenarioError(source, "document", _mark(getattr(err, "problem_mark", None)),
                            f"is not valid YAML ({excerpt(str(err), 120)})") from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _inspect(node)
        return loader.construct_document(node)
    except _Refused as err:
        raise ScenarioError(source, err.field, err.value, err.allowed) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ScenarioError(source, "document", _mark(mark) if mark else "the document",
                            f"is not valid YAML ({excerpt(problem, 120)})") from None
    except (ValueError, TypeError, OverflowError) as err:  # an explicit tag's value
        raise ScenarioError(source, "document", "a tagged value",
                            f"cannot be read ({excerpt(str(err), 120)})") from None
    finally:
        loader.dispose()


def load_scenario(name_or_path: str | Path | None = None, overrides=()) -> Scenario:
    """Load and check a scenario file (default ``scenarios/paper.yaml``).

    Parameters
    ----------
    name_or_path
        A path, or the stem of a file in ``scenarios/`` (``"realistic"``).
    overrides
        ``{"rig.friction.coulomb_N": 15.0}`` or pairs, set in the file's
        document before it is checked (:mod:`hpm.plant.overrides`).

    Returns
    -------
    Scenario
        Checked; its ``name`` is the file's stem when the file gives none.
    """
    path = resolve_scenario_path(name_or_path)
    source = str(path)
    document = load_yaml_text(read_text_file(path), source)
    if overrides:
        from .overrides import apply_overrides

        document = apply_overrides(document, overrides, f"{source} --set")
    return scenario_from_document(document, source, default_name=path.stem)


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
    yield from _range_checks(s)
    p, c, sim = s.rig.platform, s.controller, s.simulation
    tri = (p.ixx_kg_m2 + p.iyy_kg_m2 >= p.izz_kg_m2 and p.iyy_kg_m2 + p.izz_kg_m2 >= p.ixx_kg_m2
           and p.izz_kg_m2 + p.ixx_kg_m2 >= p.iyy_kg_m2)
    yield ("rig.platform.izz_kg_m2", p.izz_kg_m2, tri,
           "principal moments must satisfy the triangle inequality")
    yield from _orifice_checks(s)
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


def _orifice_checks(s: Scenario):
    """The orifice law's constants come from calibration loads that must lie
    inside the valve's stall force ``A_p P_s``."""
    from .parameters import OrificeActuator

    rig = s.rig
    if not isinstance(rig.actuator, OrificeActuator):
        return
    # The loads are those the actuator's constants are derived from.
    from hpm.systems.hydraulics import calibration_loads, stall_force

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
    """Raise :class:`ScenarioError` on the first field that is not usable."""
    for field, value, ok, allowed in _checks(scenario):
        if not ok:
            raise ScenarioError(source, field, value, allowed)
    return scenario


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
