"""Random scenario documents: the loader gives a valid Scenario or a ScenarioError."""

import dataclasses as dc
import typing

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hpm.plant.parameters import Scenario
from hpm.plant.errors import ScenarioError
from hpm.plant.scenario import load_scenario, validate_scenario

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))


def _values_for(tp):
    """Values near the schema (right and wrong types) and junk."""
    if dc.is_dataclass(tp):
        return _documents(tp)
    if typing.get_origin(tp) is list:
        return st.one_of(st.lists(st.floats(-2, 2), max_size=4), scalars)
    if tp is float:
        return st.one_of(st.floats(-1e3, 1e3), st.floats(1e-4, 1.0), scalars)
    if tp is int:
        return st.one_of(st.integers(-3, 3), scalars)
    if tp is str:
        return st.one_of(st.sampled_from(["steady", "compressible", "primitives", "leaf", ""]), scalars)
    return scalars


def _documents(schema):
    hints = typing.get_type_hints(schema)
    known = {f.name: _values_for(hints[f.name]) for f in dc.fields(schema)}
    return st.one_of(
        st.fixed_dictionaries({}, optional=known),
        st.dictionaries(st.text(min_size=1, max_size=6), scalars, max_size=2),
        scalars,
    )


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(document=_documents(Scenario))
def test_loader_returns_scenario_or_scenario_error(tmp_path, document):
    path = tmp_path / "random.yaml"
    path.write_text(yaml.safe_dump(document))
    try:
        scenario = load_scenario(path)
    except ScenarioError as err:
        assert err.field and str(path) in str(err)
        return
    assert isinstance(scenario, Scenario)
    validate_scenario(scenario)  # what loads is valid


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(max_size=60))
def test_loader_on_arbitrary_text(tmp_path, text):
    path = tmp_path / "text.yaml"
    path.write_text(text)
    try:
        assert isinstance(load_scenario(path), Scenario)
    except ScenarioError:
        pass
