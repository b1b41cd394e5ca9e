"""Scenarios are values: a field cannot be assigned, and a rig changed in
Python is refused exactly as the same value in a scenario file is, whether
it is changed through ``with_changes`` or with ``dataclasses.replace`` and
then handed to ``simulate()``."""

from __future__ import annotations

import dataclasses as dc
import typing

import pytest

from hpm.analysis.run import simulate
from hpm.plant.errors import ScenarioError
from hpm.plant.files import Tagged, load_yaml_text
from hpm.plant.parameters import Scenario
from hpm.plant.scenario import (field_type, load_scenario, scenario_from_document,
                                validate_scenario, with_changes)

from test_bad_inputs import NUMBERS, RANGES, SCENARIOS, _yaml_at

PAPER = load_scenario("paper")


def _leaves(document, schema=Scenario, prefix=""):
    """``(dotted key, value)`` of every value a YAML document sets: it enters
    the mappings of sections (a tagged one as its tag, then its fields), and
    a mapping where a value belongs is that value."""
    hints = typing.get_type_hints(schema)
    for key, value in document.items():
        path, tp = f"{prefix}{key}", hints.get(key)
        members = typing.get_args(tp) if typing.get_origin(tp) is typing.Union else ()
        if isinstance(value, Tagged) and members:
            member = next((m for m in members if m.__name__ == value.tag), None)
            yield path, Tagged(value.tag, {})
            if member is not None:
                yield from _leaves(value, member, f"{path}.")
        elif isinstance(value, dict) and dc.is_dataclass(tp):
            yield from _leaves(value, tp, f"{path}.")
        elif isinstance(value, dict) and members and all(map(dc.is_dataclass, members)):
            yield from _leaves(value, members[0], f"{path}.")  # untagged: the first choice
        else:
            yield path, value


def _value_cases():
    """The table's cases that set values (out of range, wrong type, wrong
    length) rather than unknown keys, tags or YAML syntax."""
    cases = [(case, text) for case, text, _ in SCENARIOS + NUMBERS]
    cases += [(case, _yaml_at(field, value)) for case, field, value in RANGES]
    kept = []
    for case, text in cases:
        try:
            document = load_yaml_text(text, "case")
            leaves = list(_leaves(document))
            for key, _ in leaves:
                field_type(key)
            scenario_from_document(document, "case", "case")
        except ScenarioError as err:
            structural = err.allowed.startswith(("unknown key", "must be tagged"))
            if err.field in dict(leaves) and not structural:
                kept.append(pytest.param(document, leaves, id=case))
        except (ValueError, AttributeError, TypeError):
            pass
    return kept


CASES = _value_cases()


def _replaced(obj, path: str, value):
    """``obj`` with the field at dotted ``path`` replaced by ``dataclasses.replace``;
    a tagged value chooses the union's member."""
    name, _, rest = path.partition(".")
    if not rest:
        if isinstance(value, Tagged):
            hints = typing.get_type_hints(type(obj))
            member = next(m for m in typing.get_args(hints[name]) if m.__name__ == value.tag)
            current = getattr(obj, name)
            value = current if isinstance(current, member) else member()
        return dc.replace(obj, **{name: value})
    return dc.replace(obj, **{name: _replaced(getattr(obj, name), rest, value)})


def _refusal(call):
    """``(field, value, allowed)`` of the refusal; numbers as floats (a
    file's 0 is loaded as 0.0, Python's stays 0)."""
    with pytest.raises(ScenarioError) as err:
        call()
    return err.value.field, _plain(err.value.value), err.value.allowed


def _plain(value):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return repr(value)


def test_the_table_has_value_cases_of_every_kind():
    ids = [c.id for c in CASES]
    assert len(CASES) >= 100
    assert {"wrong type", "negative mass", "two k1 values", "fractional seed",
            "NaN mass", "true is no number"} <= set(ids)


@pytest.mark.parametrize("document, leaves", CASES)
def test_python_changes_are_refused_as_the_file_is(document, leaves):
    in_file = _refusal(lambda: scenario_from_document(document, "case", "case"))
    through_call = _refusal(lambda: with_changes(PAPER, leaves, "case"))
    assert through_call == in_file
    replaced = PAPER
    for key, value in leaves:
        replaced = _replaced(replaced, key, value)
    assert _refusal(lambda: validate_scenario(replaced, "case")) == in_file
    assert _refusal(lambda: simulate("a", 1, replaced, 0.05)) == in_file


def test_a_scenario_field_cannot_be_assigned():
    for obj, name in ((PAPER, "name"), (PAPER.rig, "valve"), (PAPER.rig.cylinder, "bore_m"),
                      (PAPER.controller.ccpm, "kv_per_s")):
        with pytest.raises(dc.FrozenInstanceError):
            setattr(obj, name, getattr(obj, name))


def test_with_changes_gives_the_scenario_a_file_would():
    changed = with_changes(PAPER, {"rig.cylinder.bore_m": 0.03,
                                   "controller.k1_V_per_mm_s[1]": 0.02})
    assert changed.rig.cylinder.bore_m == 0.03
    assert changed.controller.k1_V_per_mm_s == [0.0206, 0.02, 0.0202]
    assert changed.changes == ["rig.cylinder.bore_m=0.03", "controller.k1_V_per_mm_s[1]=0.02"]
    assert changed == load_scenario("paper", {"rig.cylinder.bore_m": 0.03,
                                              "controller.k1_V_per_mm_s[1]": 0.02})
    assert with_changes(PAPER, {}) == PAPER
