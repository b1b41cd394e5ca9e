import dataclasses as dc
import math

import pytest

from hpm.plant.parameters import Scenario, Simulation
from hpm.plant.ranges import Range, field_doc, field_range
from hpm.plant.errors import InputError, ScenarioError
from hpm.plant.scenario import load_scenario, validate_duration, validate_scenario
from hpm.plant.files import load_yaml_text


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


def test_numbers_as_people_write_them(tmp_path):
    path = tmp_path / "numbers.yaml"
    path.write_text("rig:\n  actuator: !CompressibleActuator\n    bulk_modulus_Pa: 7e8\n"
                    "  cylinder:\n    supply_pressure_Pa: 1.0e6\n"
                    "  valve:\n    bandwidth_hz: 1.0E2\nsimulation:\n  duration_s: 2.\n"
                    "  max_constraint_gap_m: 1e-4\n")
    s = load_scenario(path)
    assert s.rig.actuator.bulk_modulus_Pa == 7.0e8 and s.rig.cylinder.supply_pressure_Pa == 1.0e6
    assert s.rig.valve.bandwidth_hz == 100.0 and s.simulation.duration_s == 2.0
    assert s.simulation.max_constraint_gap_m == 1e-4


def test_yaml_12_scalars():
    data = load_yaml_text("a: 7e8\nb: 7.0e8\nc: 1.0e10\nd: 1:30\ne: yes\nf: 010\ng: 0o17\n"
                          "h: 0x1f\ni: .inf\nj: 2001-01-01\nk: ~\nl: True\nm: -.5\n", "t")
    assert data == {"a": 7e8, "b": 7e8, "c": 1e10, "d": "1:30", "e": "yes", "f": 10, "g": 15,
                    "h": 31, "i": math.inf, "j": "2001-01-01", "k": None, "l": True, "m": -0.5}
    assert all(type(data[k]) is float for k in "abcim") and type(data["f"]) is int


def test_duplicate_keys_are_named():
    with pytest.raises(InputError, match=r"field 'rig\.valve\.bandwidth_hz'.*line 4.*duplicate"):
        load_yaml_text("rig:\n  valve:\n    bandwidth_hz: 100\n    bandwidth_hz: 1\n", "t")


def test_alias_expansion_is_bounded_and_messages_short():
    bomb = "a: &a [" + ", ".join(["1"] * 10) + "]\n" + "".join(
        f"{chr(98 + k)}: &{chr(98 + k)} [" + ", ".join([f"*{chr(97 + k)}"] * 10) + "]\n"
        for k in range(6))  # 10 ** 7 values from about 300 bytes
    with pytest.raises(InputError) as err:
        load_yaml_text(bomb, "t")
    assert "expands to more than" in str(err.value) and len(str(err.value)) < 200


def test_empty_file_is_the_defaults(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("# only a comment\n")
    assert load_scenario(path) == Scenario(name="empty")


def test_every_field_declares_its_range_unit_and_description():
    import typing

    def walk(schema, prefix=""):
        hints = typing.get_type_hints(schema)
        for f in dc.fields(schema):
            tp = hints[f.name]
            if dc.is_dataclass(tp):
                yield from walk(tp, f"{prefix}{f.name}.")
            elif typing.get_origin(tp) is typing.Union:  # a tagged choice: each option's fields
                for option in typing.get_args(tp):
                    yield from walk(option, f"{prefix}{f.name}.")
            else:
                yield f"{prefix}{f.name}", f

    fields = dict(walk(Scenario))
    assert {"name", "rig.geometry.radius_m", "simulation.guard_interval_s",
            "rig.actuator.bulk_modulus_Pa", "rig.actuator.implicit_damping_share"} <= set(fields)
    for path, f in fields.items():
        assert isinstance(field_range(f), Range), path
        assert "unit" in f.metadata and field_doc(f), path
        assert len(field_doc(f)) <= 80, path


def test_message_quotes_the_declared_range():
    """The check and the declared range are one: the message is the range's text."""
    bad = dc.replace(Scenario(), simulation=dc.replace(Scenario().simulation, time_step_s=0.02))
    declared = next(f for f in dc.fields(Simulation) if f.name == "time_step_s")
    with pytest.raises(ScenarioError) as err:
        validate_scenario(bad)
    assert err.value.allowed == field_range(declared).describe("s") == \
        "must be a finite number in [1e-06, 0.01] s"


def test_bounds_relative_to_other_fields():
    s = Scenario()
    quick = dc.replace(s, simulation=dc.replace(s.simulation, time_step_s=0.0005,
                                                guard_interval_s=0.0005))
    validate_scenario(quick)  # one step is the shortest guard interval
    slow = dc.replace(s, simulation=dc.replace(s.simulation, guard_interval_s=0.0009))
    with pytest.raises(ScenarioError, match=r"guard_interval_s.*simulation\.time_step_s = 0\.001"):
        validate_scenario(slow)


def test_duration_of_at_least_one_sample():
    s = Scenario(name="paper")
    assert validate_duration(0.01, s) == 0.01 and validate_duration(3600, s) == 3600.0
    for bad in (0.004, 0.0, -1.0, math.nan, 3601.0):
        with pytest.raises(ScenarioError, match="controller.sample_period_s = 0.01"):
            validate_duration(bad, s)


def test_range_text():
    assert Range(0.0, 1.0, high_open=True).describe("1") == "must be a finite number in [0, 1)"
    assert Range(low=0.0, low_open=True).describe("m") == "must be a finite number in (0, inf) m"
    assert Range(-1.0, 1.0, length=3).describe("rad") == \
        "must be 3 finite numbers, each in [-1, 1] rad"
    assert not Range(0.0, 1.0).admits(True) and not Range(0.0, 1.0).admits(math.nan)
    assert Range(choices=("a", "b")).describe() == "must be one of ['a', 'b']"
