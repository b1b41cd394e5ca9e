"""docs/scenario.md is generated from the parameter dataclasses and kept in sync."""

import dataclasses as dc
from pathlib import Path

import pytest

from hpm.analysis.errors import ScenarioReferenceError as ReferenceError
from hpm.analysis.output.reference import reference_markdown, reference_rows
from hpm.plant.ranges import param

ROOT = Path(__file__).resolve().parents[2]


def test_the_committed_reference_is_what_the_dataclasses_say():
    committed = (ROOT / "docs" / "scenario.md").read_text()
    assert committed == reference_markdown(), (
        "docs/scenario.md is stale: run python -m hpm.analysis.output.reference")


def test_every_key_is_documented_with_unit_default_and_range():
    rows = {row[0]: row for row in reference_rows()}
    for key in ("rig.valve.k1_V_per_mm_s", "simulation.guard_interval_s",
                "rig.actuator.bulk_modulus_Pa", "rig.actuator.implicit_damping_share",
                "rig.actuator: !CompressibleActuator", "controller.ccpm.kv_per_s"):
        assert key in rows, key
    key, unit, default, allowed, doc = rows["rig.valve.k1_V_per_mm_s"]
    assert unit == "V/(mm/s)" and default == "[0.0206, 0.0191, 0.0202]"
    assert allowed.startswith("one finite number per leg") and "eq. 23" in doc


def test_a_field_added_without_its_documentation_fails():
    @dc.dataclass
    class Part:
        documented: float = param(1.0, unit="m", low=0.0, doc="a documented length")
        bare: float = 2.0

    @dc.dataclass
    class Whole:
        part: Part = dc.field(default_factory=Part)

    with pytest.raises(ReferenceError, match=r"Part\.bare \(part\.bare\) has no doc, unit, range"):
        reference_rows(Whole, assumed=set())
