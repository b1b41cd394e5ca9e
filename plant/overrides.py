"""Scenario overrides by dotted key: ``rig.friction.coulomb_N=15``,
``controller.k1_V_per_mm_s[0]=0.021``.

Overrides are applied to a scenario's YAML document before it is loaded, so a
value set from the command line or by a sweep is checked by the same code and
gets the same messages as one written in the file.
"""

from __future__ import annotations

import copy
import dataclasses as dc
import re
import typing

from .parameters import Scenario, per_cylinder
from .scenario import ScenarioError, Tagged, _is_dataclass_union, _is_number_or_list, load_yaml_text

__all__ = ["parse_key", "parse_assignment", "apply_overrides", "base_value", "field_type"]

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def _error(source, field, value, allowed):
    return ScenarioError(source, field, value, allowed)


def parse_key(key: str, source: str = "--set") -> list[tuple[str, list[int]]]:
    """``"a.b[0]"`` -> ``[("a", []), ("b", [0])]``."""
    if not isinstance(key, str) or not key:
        raise _error(source, "key", key, "must be a dotted scenario key such as "
                     "rig.friction.coulomb_N or controller.k1_V_per_mm_s[0]")
    parts = []
    for segment in key.split("."):
        match = _SEGMENT.match(segment)
        if not match:
            raise _error(source, key, segment, "each part of a key must be a field name, "
                         "optionally followed by [index]")
        parts.append((match.group(1), [int(i) for i in re.findall(r"\d+", match.group(2))]))
    return parts


def parse_assignment(text: str, source: str = "--set") -> tuple[str, object]:
    """``"KEY=VALUE"`` -> ``(key, value)``; the value is read as YAML
    (``15``, ``compressible``, ``[0.02, 0.019, 0.02]``), and ``1e-3`` as a number."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise _error(source, "--set", text, "must be KEY=VALUE, e.g. rig.friction.coulomb_N=15")
    key = key.strip()
    try:
        value = load_yaml_text(raw, source) if raw.strip() else None
    except ScenarioError as err:
        raise _error(source, key, raw, err.allowed) from None
    if isinstance(value, str):
        try:  # a number however it is spelt
            value = float(value)
        except ValueError:
            pass
    parse_key(key, source)
    return key, value


def _walk(parts, key, value, source):
    """Yield (name, indices, field type, default, union member) for each part
    of ``key``; a field that is a union of dataclasses (``rig.actuator``) is
    entered as the member that has the next part's field. A per-cylinder
    field's default is given as its three values (one number stands for all)."""
    schema, default = Scenario, Scenario()
    for depth, (name, indices) in enumerate(parts):
        if schema is None:
            prefix = ".".join(n for n, _ in parts[:depth])
            raise _error(source, key, value, f"'{prefix}' has no fields")
        fields = {f.name for f in dc.fields(schema)}
        where = ".".join(n for n, _ in parts[:depth + 1])
        if name not in fields:
            raise _error(source, where, value, f"unknown key; {schema.__name__} has "
                         f"{sorted(fields)}")
        tp = typing.get_type_hints(schema)[name]
        field_default = getattr(default, name)
        if _is_number_or_list(tp) and indices:
            field_default = per_cylinder(field_default)
        member = None
        if _is_dataclass_union(tp) and not indices and depth + 1 < len(parts):
            following = parts[depth + 1][0]
            member = next((m for m in typing.get_args(tp)
                           if following in {f.name for f in dc.fields(m)}), None)
            if member is None:
                raise _error(source, key, value, f"no choice of '{where}' has a field "
                             f"'{following}'")
            if not isinstance(field_default, member):
                field_default = member()
        yield name, indices, tp, field_default, member
        if indices:
            schema = None
        elif member is not None:
            schema, default = member, field_default
        elif dc.is_dataclass(tp):
            schema, default = tp, field_default
        else:
            schema = None


def base_value(document: dict, key: str, source: str = "<scenario>"):
    """The value ``key`` has in ``document``, or the schema's default where
    the document leaves it out."""
    parts = parse_key(key, source)
    node, value = document, None
    for name, indices, tp, field_default, _ in _walk(parts, key, "(read)", source):
        value = node.get(name, field_default) if isinstance(node, dict) else field_default
        if indices and _is_number_or_list(tp) and not isinstance(value, list):
            value = per_cylinder(value) if _is_float(value) else value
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
        raise _error(source, key, value, "an index needs a list field")
    if not 0 <= i < len(sequence):
        raise _error(source, key, value, f"index {i} out of range; the list has "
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
        walked = list(_walk(parts, key, value, source))
        node = document
        for depth, (name, indices, tp, field_default, member) in enumerate(walked):
            last = depth == len(walked) - 1
            if not isinstance(node, dict):
                raise _error(source, key, value, "the document does not have a mapping here")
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
                # One number for the three cylinders: set one of them.
                sequence = per_cylinder(sequence)
                node[name] = sequence
            for i in indices[:-1]:
                sequence = _index(sequence, i, key, value, source)
            _index(sequence, indices[-1], key, value, source)
            sequence[indices[-1]] = copy.deepcopy(value)
    return document

