import dataclasses as dc

import pytest

from hpm.plant.parameters import Scenario
from hpm.plant.scenario import ScenarioError, load_scenario, validate_scenario


def test_paper_yaml_is_the_defaults():
    assert load_scenario("paper") == Scenario(name="paper")
    assert load_scenario() == Scenario(name="paper")


def test_literal_scenario_has_no_counterbalance():
    s = load_scenario("paper_literal")
    assert s.rig.support.counterbalance_force_N == 0.0
    assert dc.replace(s.rig, support=Scenario().rig.support) == Scenario().rig


def test_unknown_key_is_named(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("rig:\n  geometry:\n    radius_mm: 400\n")
    with pytest.raises(ScenarioError, match="radius_mm") as err:
        load_scenario(path)
    assert str(path) in str(err.value)


def test_stroke_limits_in_wrong_order_are_named():
    s = Scenario()
    bad = dc.replace(s, rig=dc.replace(s.rig, geometry=dc.replace(s.rig.geometry, max_length_m=0.4)))
    with pytest.raises(ScenarioError, match=r"rig\.geometry\.max_length_m.*0\.4.*min_length_m"):
        validate_scenario(bad)
